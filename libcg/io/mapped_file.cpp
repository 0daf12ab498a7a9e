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

MappedFile::MappedFile(const std::string& path) {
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
    ::close(fd);
}

MappedFile::~MappedFile() {
    if (map_) munmap(map_, size_);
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
