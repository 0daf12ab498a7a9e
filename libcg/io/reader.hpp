// The seam of the reading stage: every trajectory format implements Reader.
#pragma once

#include "core/error.hpp"
#include "core/frame.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace cg::io {

/// Options a user can give any reader.
struct ReadOptions {
    /// MD time step: time = step * dt for formats without a time (LAMMPS dumps without ITEM:
    /// TIME); the mapping also puts step * dt in place of stored times (float32 in xtc and trr).
    std::optional<double> timestep;
    std::string particle_group; ///< H5MD: the particles group to read (empty: the first)
    WarningHandler warn;        ///< receives warnings (truncated file, ...); may be empty
    /// lammps-run (in-situ): the MD steps between frames, and LAMMPS's command-line arguments.
    std::size_t lammps_every = 0;
    std::size_t lammps_from_run = 1; ///< the first of the input's run commands to sample (1-based)
    std::vector<std::string> lammps_args;
};

/// What a format stores, known once the first frame is read.
struct FileInfo {
    std::string units; ///< a named unit system when the file names one (LAMMPS "lj", "real", ...)
    /// Units of the stored quantities, as H5MD writes them ("nm", "ps", "nm ps-1"); empty if
    /// unknown.
    std::string length_unit, time_unit, velocity_unit, force_unit;
    /// Sets the four units of a GROMACS file (nm, ps).
    void set_gromacs_units();
    /// Sets the four units from a LAMMPS unit style, when it is one with dimensions.
    void set_lammps_units(const std::string& style);
};

/// Part of the index of a file's frames, made by a scan of its own bytes: the frames that start
/// in [from, to) (Reader::index_part), so that several threads or ranks count the frames of one
/// file at once. Joined in order they give the index one scan from the start makes; where they
/// do not meet as that scan's frames would, the count is made again by one scan.
struct IndexPart {
    bool ok = false;                 ///< false: the part could not be scanned alone
    std::uint64_t from = 0, end = 0; ///< the first frame's start; the next frame's (or the end)
    std::int64_t lines = 0;          ///< lines in [from, end)
    std::size_t natoms = 0;          ///< of its frames (every frame has as many)
    std::int64_t first_step = 0, last_step = 0;
    std::size_t complete = 0; ///< complete frames; the marks hold one more when the last is cut off
    std::vector<std::uint64_t> offsets;     ///< of each frame's first line
    std::vector<std::int64_t> line_numbers; ///< of each frame's first line, 1 at `from`
    std::vector<double> times;              ///< each frame's, as its header gives it (NaN: none)
};

class Reader {
  public:
    virtual ~Reader() = default;

    /// Canonical name of the format ("lammps-dump", "xtc", ...).
    virtual std::string format() const = 0;
    const std::string& path() const { return path_; }
    /// The file that holds frame `index` of the trajectory and its index there, for messages (a
    /// run in parts: the part's; else this file and `index`).
    virtual std::pair<std::string, std::size_t> locate(std::size_t index) { return {path_, index}; }

    /// Reads the next frame into `frame` (reusing its storage). Returns false at the end of the
    /// trajectory, also when the last frame is cut off (a warning names the frame and byte).
    /// Throws FormatError for malformed content.
    virtual bool next(Frame& frame) = 0;

    /// Skips the next frame without decoding more than its size. Returns false at the end.
    virtual bool skip();

    /// Reads up to `max` next frames into frames[0..n) (growing the vector if needed) and returns
    /// n, 0 at the end. Formats that can decode frames independently do so on several threads
    /// (OpenMP); the result is the same as n calls of next().
    virtual std::size_t next_batch(std::vector<Frame>& frames, std::size_t max);

    /// Number of complete frames; may scan the file once (the offsets are kept for seek).
    virtual std::size_t frame_count() = 0;

    /// The time frame `index` has as next() gives it, from the index frame_count() made (the
    /// frame headers), without reading the frame; nullopt where the reader cannot tell so.
    virtual std::optional<double> indexed_time(std::size_t) { return std::nullopt; }

    /// The count in parts (io::count_in_parts; ranks under mpirun): the start of the first frame
    /// at or after byte `byte` (0 for 0), found by searching the bytes for a frame's first line,
    /// or the file's size where none follows; nullopt where the format is not counted in parts.
    virtual std::optional<std::uint64_t> part_start(std::uint64_t) { return std::nullopt; }
    /// Scans the frames from `from` (a part_start) on while they start before `to`; safe to call
    /// from several threads at once.
    virtual IndexPart index_part(std::uint64_t, std::uint64_t) { return {}; }
    /// Takes the parts (in file order, from byte 0) as the index frame_count() would make; false
    /// where they do not meet as one scan's frames would (nothing is taken).
    virtual bool join_index(const std::vector<IndexPart>&) { return false; }

    /// Makes the next call of next() return frame `index` (0-based). Throws InputError when
    /// index >= frame_count(). Compressed streams seek by reading from the start.
    virtual void seek(std::size_t index) = 0;

    /// Index of the frame the next call of next() returns.
    std::size_t position() const { return position_; }

    /// True when frames come only in order and are not counted ahead (a LAMMPS run in-situ):
    /// a selection then skips to its first frame instead of seeking.
    virtual bool in_order_only() const { return false; }

    /// Bytes of the file read so far and the file's size, for progress lines and size estimates;
    /// {0, 0} where unknown (compressed streams).
    struct Progress {
        std::uint64_t done = 0, total = 0;
    };
    virtual Progress progress() const { return {}; }

    const FileInfo& info() const { return info_; }
    const ReadOptions& options() const { return options_; }

  protected:
    explicit Reader(std::string path, ReadOptions options)
        : path_(std::move(path)), options_(std::move(options)) {}
    void warn(const std::string& message) const {
        if (options_.warn) options_.warn(message);
    }

    std::string path_;
    ReadOptions options_;
    FileInfo info_;
    std::size_t position_ = 0;
};

/// Throws FileError when `path` is not a regular file (a folder, a FIFO: cg reads files more than
/// once) or is empty.
void require_regular_file(const std::string& path);

/// Opens `path`, choosing the format from `format` when given, else from the file's name and
/// first bytes. Throws FileError (cannot open) or InputError (unknown format, with the nearest
/// known name as a suggestion).
std::unique_ptr<Reader> open(const std::string& path, const std::string& format = {},
                             ReadOptions options = {});

/// Which frames to visit: [begin, end) with a stride, by index, or by time when the reader has
/// times. Unset bounds mean the whole trajectory.
struct FrameSelection {
    std::optional<std::size_t> begin, end;
    std::size_t stride = 1;
    std::optional<double> time_begin, time_end;
};

/// Whether a frame's time t is before the bound of a selection by time, or after it, to the
/// precision t was stored with: a time that is a float32 (xtc, trr, most H5MD files) is compared
/// with the bound rounded to a float32, so that --time-begin 1.05 takes the frame stored as
/// 1.0499999523 (what `cg info` shows as 1.05); a double within 4 roundings of the bound is at
/// it (step 115 x 0.005 is 0.5750000000000001, at --time-end 0.575).
inline bool before_time(double t, double bound) {
    if (static_cast<double>(static_cast<float>(t)) == t)
        return t < static_cast<double>(static_cast<float>(bound));
    return t < bound - 4 * std::numeric_limits<double>::epsilon() *
                           std::max(std::abs(t), std::abs(bound));
}
inline bool after_time(double t, double bound) {
    return before_time(-t, -bound); // the rounding to a float32 is symmetric
}

/// A selection by time made one by index (begin, end, stride): the frames SelectedFrames takes,
/// found from the reader's index of frame times (Reader::indexed_time) without reading them.
/// nullopt where a time of the frames from `begin` to `end` is not known that way, or where the
/// times decrease; the selection as it is when it has no time.
std::optional<FrameSelection> by_index(Reader& reader, const FrameSelection& selection);

/// Counts the frames of `reader` in `parts` parts of its bytes, scanned at once on the threads
/// (OpenMP): Reader::part_start, index_part, join_index. False where the reader is not counted in
/// parts or the parts did not join (frame_count() then scans the file whole).
bool count_in_parts(Reader& reader, std::size_t parts);
/// The bytes each part scans, from the first frames `starts` of the parts (part k's: the first
/// frame at or after byte size k / parts): part k scans [from[k], to[k]); a part whose first
/// frame is the part before's, or none, is empty (from == to).
struct PartRanges {
    std::vector<std::uint64_t> from, to;
};
PartRanges part_ranges(const std::vector<std::uint64_t>& starts, std::uint64_t size);

/// Visits the selected frames of `reader` in order; returns false when there are no more.
/// Uses seek and skip, so unselected frames are not decoded. Without a stride, frames are read
/// ahead in batches (Reader::next_batch, which formats that can decode frames independently run
/// on several threads): the reader's position is then ahead of the frame last returned.
class SelectedFrames {
  public:
    SelectedFrames(Reader& reader, FrameSelection selection);
    bool next(Frame& frame);
    /// Index in the file of the frame the last call of next() returned.
    std::size_t index() const { return index_; }

  private:
    bool next_one(Frame& frame);
    std::size_t batch_size(std::size_t first, std::size_t natoms) const;
    Reader& reader_;
    FrameSelection sel_;
    bool started_ = false;
    /// Looking for the first frame at or after time_begin: frame by frame, the stride counting
    /// from the frame found.
    bool searching_ = false;
    std::size_t index_ = 0;
    std::vector<Frame> ahead_;
    std::size_t ahead_next_ = 0, ahead_count_ = 0, ahead_first_ = 0;
    bool at_end_ = false;
};

} // namespace cg::io
