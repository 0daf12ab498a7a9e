#include "io/binary_reader.hpp"

#include <fmt/format.h>

namespace cg::io {

BinaryFrameReader::BinaryFrameReader(const std::string& path, ReadOptions options)
    : Reader(path, std::move(options)), src_(path) {}

bool BinaryFrameReader::advance(Frame* frame) {
    if (truncated_) return false;
    src_.check_intact();
    std::uint64_t start = src_.offset();
    if (src_.remaining() == 0) {
        index_.resize(position_);
        index_complete_ = true;
        return false;
    }
    auto size = frame_size(start);
    if (start == 0 && (!size || *size > src_.size())) // nothing of the file can be read
        throw FormatError(Place{path_, 0, -1, 0},
                          fmt::format("no complete {} frame: the file ({} bytes) is of another "
                                      "kind, or it is cut off within its first frame",
                                      format(), src_.size()));
    if (!size || *size > src_.size() - start) {
        if (!truncated_ && frame)
            warn(fmt::format(
                "{}: frame {} is cut off; it starts at byte {} and the file ends at byte {} — "
                "read {} complete frames",
                path_, position_, start, src_.size(), position_));
        truncated_ = true;
        index_.resize(position_);
        index_complete_ = true;
        src_.seek(start);
        return false;
    }
    if (position_ == index_.size()) index_.push_back(start);
    if (frame) decode(start, *frame);
    src_.seek(start + *size);
    src_.release_before(start);
    ++position_;
    return true;
}

bool BinaryFrameReader::next(Frame& frame) {
    return advance(&frame);
}

bool BinaryFrameReader::skip() {
    return advance(nullptr);
}

std::size_t BinaryFrameReader::frame_count() {
    if (!index_complete_) {
        auto saved = src_.offset();
        auto saved_pos = position_;
        if (!index_.empty()) {
            position_ = index_.size() - 1;
            src_.seek(index_.back());
        }
        while (advance(nullptr)) {
        }
        truncated_ = false; // warned about when next() reaches it
        src_.seek(saved);
        position_ = saved_pos;
    }
    return index_.size();
}

std::optional<double> BinaryFrameReader::indexed_time(std::size_t index) {
    if (!index_complete_ || index >= index_.size()) return std::nullopt;
    return header_time(index_[index]);
}

void BinaryFrameReader::seek(std::size_t index) {
    if (index >= index_.size() && index >= frame_count())
        throw InputError(fmt::format("{}: frame {} requested, the file has {} frames", path_, index,
                                     index_.size()));
    src_.seek(index_[index]);
    position_ = index;
    truncated_ = false;
}

} // namespace cg::io
