#include "io/mapped_file.hpp"

#include "core/error.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

namespace cg::io {

MappedFile::MappedFile(const std::string& path) : path_(path) {
    int fd = ::open(path.c_str(), O_RDONLY);
    if (fd < 0) throw FileError(path, std::string("cannot open: ") + std::strerror(errno));
    struct stat st {};
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        ::close(fd);
        throw FileError(path, "not a regular file");
    }
    size_ = static_cast<std::uint64_t>(st.st_size);
    if (size_ > 0) {
        map_ = mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd, 0);
        if (map_ == MAP_FAILED) {
            map_ = nullptr;
            ::close(fd);
            throw FileError(path, std::string("cannot map: ") + std::strerror(errno));
        }
        madvise(map_, size_, MADV_SEQUENTIAL);
    }
    fd_ = fd; // kept open: check_intact asks it for the file's size now
}

MappedFile::~MappedFile() {
    if (map_) munmap(map_, size_);
    if (fd_ >= 0) ::close(fd_);
}

void MappedFile::check_intact() const {
    struct stat st {};
    if (fd_ >= 0 && fstat(fd_, &st) == 0 && static_cast<std::uint64_t>(st.st_size) < size_)
        throw FileError(path_, "the file shrank from " + std::to_string(size_) + " to " +
                                   std::to_string(st.st_size) +
                                   " bytes while it was being read (another program rewrote or "
                                   "truncated it): open it again");
}

void MappedFile::release_before(std::uint64_t offset) {
    constexpr std::uint64_t chunk = std::uint64_t{64} << 20;
    if (!map_ || offset < released_ + chunk) return;
    const auto page = static_cast<std::uint64_t>(sysconf(_SC_PAGESIZE));
    const std::uint64_t end = std::min(offset, size_) / page * page;
    madvise(static_cast<char*>(map_) + released_, end - released_, MADV_DONTNEED);
    released_ = end;
}

void MappedFile::moved_to(std::uint64_t offset) {
    const auto page = static_cast<std::uint64_t>(sysconf(_SC_PAGESIZE));
    released_ = std::min(released_, offset / page * page);
}

} // namespace cg::io
