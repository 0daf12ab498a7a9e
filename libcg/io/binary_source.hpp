// A memory-mapped binary file with bounds-checked, big-endian (XDR) reads.
#pragma once

#include "io/mapped_file.hpp"

#include <cstdint>
#include <cstring>
#include <string>

namespace cg::io {

class BinarySource {
  public:
    /// Maps `path` read-only. Throws FileError.
    explicit BinarySource(const std::string& path)
        : path_(path), map_(path), data_(reinterpret_cast<const unsigned char*>(map_.data())),
          size_(map_.size()) {}
    BinarySource(const BinarySource&) = delete;
    BinarySource& operator=(const BinarySource&) = delete;

    const std::string& path() const { return path_; }
    std::uint64_t size() const { return size_; }
    std::uint64_t offset() const { return pos_; }
    std::uint64_t remaining() const { return size_ - pos_; }
    void seek(std::uint64_t offset) {
        map_.check_intact();
        pos_ = offset <= size_ ? offset : size_;
        map_.moved_to(pos_);
    }
    /// Throws FileError when the file shrank since it was mapped.
    void check_intact() const { map_.check_intact(); }
    const unsigned char* data() const { return data_; }

    /// Hands mapped pages before `offset` back to the kernel (bounded resident memory while a
    /// large file streams through).
    void release_before(std::uint64_t offset) { map_.release_before(offset); }

    /// False (and the position is unchanged) when fewer than n bytes remain.
    bool has(std::uint64_t n) const { return n <= size_ - pos_; }

    // Unchecked reads: call has() first.
    std::uint32_t u32() {
        std::uint32_t v;
        std::memcpy(&v, data_ + pos_, 4);
        pos_ += 4;
        return __builtin_bswap32(v);
    }
    std::int32_t i32() { return static_cast<std::int32_t>(u32()); }
    std::uint64_t u64() {
        std::uint64_t v;
        std::memcpy(&v, data_ + pos_, 8);
        pos_ += 8;
        return __builtin_bswap64(v);
    }
    float f32() {
        std::uint32_t u = u32();
        float f;
        std::memcpy(&f, &u, 4);
        return f;
    }
    double f64() {
        std::uint64_t u = u64();
        double d;
        std::memcpy(&d, &u, 8);
        return d;
    }
    const unsigned char* bytes(std::uint64_t n) {
        const unsigned char* p = data_ + pos_;
        pos_ += n;
        return p;
    }

  private:
    std::string path_;
    MappedFile map_;
    const unsigned char* data_ = nullptr;
    std::uint64_t size_ = 0;
    std::uint64_t pos_ = 0;
};

} // namespace cg::io
