// Shared frame bookkeeping for binary trajectory formats whose frame sizes follow from their
// headers (xtc, trr): offsets index, seek, skip without decoding, and cut-off detection.
#pragma once

#include "io/binary_source.hpp"
#include "io/reader.hpp"

#include <optional>

namespace cg::io {

class BinaryFrameReader : public Reader {
  public:
    bool next(Frame& frame) override;
    bool skip() override;
    std::size_t frame_count() override;
    std::optional<double> indexed_time(std::size_t index) override;
    void seek(std::size_t index) override;
    Progress progress() const override { return {src_.offset(), src_.size()}; }

  protected:
    BinaryFrameReader(const std::string& path, ReadOptions options);

    /// Reads the header of the frame at the source's position and returns the frame's total size
    /// in bytes, or nullopt when the file ends inside the header. Throws FormatError when the
    /// header is not one of the format's.
    virtual std::optional<std::uint64_t> frame_size(std::uint64_t start) = 0;
    /// Decodes the whole frame that starts at `start` (its size is known to fit in the file).
    virtual void decode(std::uint64_t start, Frame& frame) = 0;
    /// The time in the header of the frame that starts at `start`, as decode() gives it; the
    /// source's position is left where it was.
    virtual std::optional<double> header_time(std::uint64_t) { return std::nullopt; }

    Place place(std::uint64_t byte) const {
        return Place{path_, static_cast<std::int64_t>(position_), -1,
                     static_cast<std::int64_t>(byte)};
    }

    BinarySource src_;

  private:
    bool advance(Frame* frame);

    std::vector<std::uint64_t> index_;
    bool index_complete_ = false;
    bool truncated_ = false;
};

} // namespace cg::io
