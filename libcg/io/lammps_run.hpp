// In-situ analysis: a LAMMPS input run inside cg (Debian's liblammps), its state taken every N
// steps as the frames of a trajectory (format "lammps-run") or as the rows of a table of global
// quantities, so that no dump is written.
//
// How the input is run: its commands are given to LAMMPS one by one; each top-level `run M` is
// run as pieces that end on the steps to sample (a multiple of N, as a dump's steps are), each
// with the whole run's `start`/`stop` (ramped fixes see one run) and `pre no post no` after the
// first (LAMMPS's own `run ... every` does the same). At the end of a piece the state is the
// end-of-step state a dump writes: positions, velocities and forces of step t (a `fix external`
// callback would see the velocities of half a step earlier).
#pragma once

#include "io/reader.hpp"
#include "io/table.hpp"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace cg::io {

/// One command of a LAMMPS input: continuation lines joined, comments removed, `include`d files
/// expanded in place.
struct LammpsCommand {
    std::string text;
    std::string file;
    std::size_t line = 0; ///< 1-based, in `file`
    std::string word;     ///< the command's first word ("run", "fix", ...)
};

/// Reads the commands of a LAMMPS input. Throws FileError (cannot open; an include that cannot be
/// opened names the line), InputError for what cannot be run piece by piece (`jump` loops, an
/// include with a variable in its name, `run ... every`), naming the file and line.
std::vector<LammpsCommand> read_lammps_input(const std::string& path);

/// True when cg was built with liblammps (in-situ analysis available).
bool lammps_available();

struct LammpsRunOptions {
    std::size_t every = 0; ///< MD steps between samples (required, >= 1)
    std::size_t from_run =
        1; ///< the input's runs before this one (1-based) are run whole, unsampled
    std::vector<std::string> args;          ///< LAMMPS command-line arguments ("-var T 1.5")
    std::vector<std::string> global_values; ///< table rows: c_ID[i], v_name, f_ID[i] or thermo
                                            ///< keywords (pxy, temp, ...)
    WarningHandler warn;
};

/// Runs `path` in LAMMPS and returns the global values every `every` steps as a table: columns
/// "TimeStep", "Time" (LAMMPS's own time), then the values named. Throws InputError as
/// read_lammps_input does; an error of LAMMPS's own ends the process with LAMMPS's message (this
/// LAMMPS has no exceptions), cg adding which command of the input it was.
Table run_lammps_table(const std::string& path, const LammpsRunOptions& options);

/// Thrown by the in-situ reader's frame_count() where the number of frames cannot be known
/// before the run (a later run's steps from a variable, a reset_timestep between runs).
struct FramesNotKnownAhead : InputError {
    using InputError::InputError;
};

/// The reader of format "lammps-run": `path` is a LAMMPS input; ReadOptions::lammps_every,
/// lammps_from_run and lammps_args say how to run it. Frames come as LAMMPS makes them, in
/// order (seek() throws InputError). frame_count(), before the first frame, runs the input to
/// its first sampled run and counts the frames to come where they can be known (else throws
/// FramesNotKnownAhead, and the frames can still be read).
std::unique_ptr<Reader> open_lammps_run(const std::string& path, ReadOptions options);

} // namespace cg::io
