// Line access to a text file, plain (memory-mapped) or gzip-compressed (streamed through a
// bounded buffer). Byte offsets are positions in the uncompressed text.
#pragma once

#include "core/error.hpp"
#include "io/mapped_file.hpp"

#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

typedef struct gzFile_s* gzFile;

namespace cg::io {

class TextSource {
  public:
    /// Opens `path`; gzip is recognised by its magic bytes. Throws FileError.
    explicit TextSource(const std::string& path);
    ~TextSource();
    TextSource(const TextSource&) = delete;
    TextSource& operator=(const TextSource&) = delete;

    /// Next line without its '\n' (and '\r'); false at the end of the data. The view stays valid
    /// until the next call.
    bool next_line(std::string_view& line) {
        for (;;) {
            const char* nl = pos_ < end_
                                 ? static_cast<const char*>(std::memchr(pos_, '\n', end_ - pos_))
                                 : nullptr;
            if (nl) {
                line = std::string_view(pos_, nl - pos_);
                if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
                line_start_ = pos_;
                pos_ = nl + 1;
                ++line_number_;
                last_line_complete_ = true;
                return true;
            }
            if (!refill()) {
                if (pos_ == end_) return false;
                line = std::string_view(pos_, end_ - pos_);
                line_start_ = pos_;
                pos_ = end_;
                ++line_number_;
                last_line_complete_ = false;
                return true;
            }
        }
    }

    /// Skips up to n lines; returns how many were skipped (fewer at the end of the data).
    std::size_t skip_lines(std::size_t n);

    /// Offset of the next line to be returned.
    std::uint64_t offset() const { return base_ + static_cast<std::uint64_t>(pos_ - buf_begin_); }
    /// Offset of the line last returned.
    std::uint64_t line_offset() const {
        return base_ + static_cast<std::uint64_t>(line_start_ - buf_begin_);
    }
    /// 1-based number of the line last returned.
    std::int64_t line_number() const { return line_number_; }
    /// False when the last line returned ended at the end of the data without a newline.
    bool last_line_complete() const { return last_line_complete_; }

    /// The place of the line last returned (for errors), in frame `frame` (-1: none).
    Place place(std::int64_t frame = -1) const {
        return Place{path_, frame, line_number_, static_cast<std::int64_t>(line_offset())};
    }

    /// Throws FileError when the (memory-mapped) file shrank since it was opened.
    void check_intact() const {
        if (map_) map_->check_intact();
    }

    /// Moves to `offset`, which must be the start of a line whose number is `line_number`.
    void seek(std::uint64_t offset, std::int64_t line_number);

    /// Tells the kernel the mapped pages before `offset` are no longer needed, so that resident
    /// memory stays bounded while a large file streams through (they are re-read on a seek back).
    void release_before(std::uint64_t offset);

    bool compressed() const { return gz_ != nullptr; }
    /// An upper bound of the text's size in bytes: the file size, or for gzip the compressed size
    /// times deflate's largest ratio (1032). Used to reject impossible counts before allocating.
    std::uint64_t max_text_size() const { return gz_ ? 1032 * file_size_ + 64 : map_->size(); }
    /// The whole file when it is memory-mapped (offsets index it directly), else nullptr.
    const char* mapped_data() const { return map_ ? map_->data() : nullptr; }
    const std::string& path() const { return path_; }
    /// First bytes of the file as stored (for format detection).
    static std::string head(const std::string& path, std::size_t n);

  private:
    bool refill();

    std::string path_;
    gzFile gz_ = nullptr;
    std::unique_ptr<MappedFile> map_; // plain files
    std::uint64_t file_size_ = 0;
    std::vector<char> buf_; // gzip only
    const char* buf_begin_ = nullptr;
    const char* pos_ = nullptr;
    const char* end_ = nullptr;
    const char* line_start_ = nullptr;
    std::uint64_t base_ = 0;       // offset of buf_begin_
    std::int64_t line_number_ = 0; // lines returned so far
    bool eof_ = false;             // gzip stream exhausted
    bool last_line_complete_ = true;
};

} // namespace cg::io
