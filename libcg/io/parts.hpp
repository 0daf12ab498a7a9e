// A run split across files (restarts, parts written one after another) read as one trajectory:
// the parts in the order given, their joins checked when the reader is opened.
#pragma once

#include "io/reader.hpp"

#include <memory>
#include <string>
#include <vector>

namespace cg::io {

/// Opens `paths` (each in its own format, `format` when given) as one trajectory. At each join
/// the last frame of a part and the first of the next must hold the same number of atoms, and
/// the steps (else the times) must go on:
///  - the first frame of a part repeating the last one of the part before (same step: LAMMPS and
///    GROMACS write the restart's frame again) is read once, with a warning;
///  - a part that starts before the one before it ends (an overlap, or parts out of order) is an
///    InputError naming both files;
///  - a gap (a join wider than the frame spacing of the part before) is a warning: the frames are
///    then unevenly spaced, which the time-correlation estimators refuse.
/// One path opens that file as io::open does.
std::unique_ptr<Reader> open_parts(const std::vector<std::string>& paths,
                                   const std::string& format = {}, ReadOptions options = {});

} // namespace cg::io
