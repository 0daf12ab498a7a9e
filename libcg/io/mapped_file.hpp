// A file mapped read-only into memory, for readers that stream through it: pages already read
// are handed back to the kernel as the reader moves on, so resident memory stays bounded.
#pragma once

#include <cstdint>
#include <string>

namespace cg::io {

class MappedFile {
  public:
    /// Maps `path` (a regular file; an empty one maps to nothing). Throws FileError.
    explicit MappedFile(const std::string& path);
    ~MappedFile();
    MappedFile(const MappedFile&) = delete;
    MappedFile& operator=(const MappedFile&) = delete;

    const char* data() const { return static_cast<const char*>(map_); }
    std::uint64_t size() const { return size_; }
    /// Hands the pages before `offset` back (every 64 MiB of progress); they are read again if
    /// the reader returns there.
    void release_before(std::uint64_t offset);
    /// Tells the mapping that the reader moved back to `offset` (after a seek).
    void moved_to(std::uint64_t offset);
    /// Throws FileError when the file is now shorter than when it was mapped (another program
    /// rewrote or truncated it): reading its pages past the new end would kill the process
    /// (SIGBUS). The readers check at each frame and seek.
    void check_intact() const;

  private:
    std::string path_;
    int fd_ = -1;
    void* map_ = nullptr;
    std::uint64_t size_ = 0;
    std::uint64_t released_ = 0;
};

} // namespace cg::io
