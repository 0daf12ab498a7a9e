// H5MD 1.1 trajectories through the HDF5 C API: reading (any particle group, time-dependent or
// fixed box, step/time as datasets or fixed intervals, float32 or float64, 2-D or 3-D) and
// writing (what the simulator and `cg convert` produce; MDAnalysis reads it back).
#pragma once

#include "io/reader.hpp"

#include <memory>
#include <string_view>

namespace cg::io {

std::unique_ptr<Reader> open_h5md(const std::string& path, ReadOptions options);
bool sniff_h5md(std::string_view head);

struct H5mdWriteOptions {
    /// particles/<group>; MDAnalysis 2.4 finds the atom count only under "trajectory".
    std::string group = "trajectory";
    std::string creator = "cg";
    std::string author = "N/A";
    std::string length_unit, time_unit, velocity_unit, force_unit; ///< empty: no unit attribute
    int dimension = 3;                                             ///< 2 writes only x and y
};

/// Writes frames to a new H5MD file: position (and velocity, force, image, per-particle extras
/// as present in the first frame) as time-dependent elements sharing one step and one time
/// dataset, the box as time-dependent edges. Fields must be the same in every frame.
class H5mdWriter {
  public:
    /// Creates (or truncates) `path`. Throws FileError.
    H5mdWriter(const std::string& path, H5mdWriteOptions options = {});
    ~H5mdWriter();
    H5mdWriter(const H5mdWriter&) = delete;
    H5mdWriter& operator=(const H5mdWriter&) = delete;

    /// Appends one frame. Throws InputError when its atoms or fields differ from the first frame's.
    void write(const Frame& frame);
    /// Writes everything so far to disk: the file is complete and readable up to here, also if
    /// the process is killed afterwards. Throws FileError.
    void flush();
    /// Flushes and closes the file (the destructor does it too, without throwing).
    void close();

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

} // namespace cg::io
