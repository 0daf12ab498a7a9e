#include "io/mapped_file.hpp"

#include "core/error.hpp"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <fcntl.h>
#include <mutex>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

namespace cg::io {

namespace {

// The live mappings, for the SIGBUS handler: a file cut shorter between two checks (check_intact)
// kills the process on its next page past the new end. The handler names the file and exits
// with status 1, as cg's other errors do, instead of dying without a word. Slots are claimed by
// compare-and-swap (readers open files on several threads when they count in parts).
struct Slot {
    std::atomic<const void*> begin{nullptr};
    std::uint64_t size = 0;
    char path[512] = {};
};
constexpr std::size_t slots = 64;
Slot live[slots];
const char claiming = 0; // a slot's begin while its size and name are written

void say(const char* text) {
    for (std::size_t n = std::strlen(text); n > 0;) {
        const ssize_t w = ::write(STDERR_FILENO, text, n);
        if (w <= 0) return;
        text += w, n -= static_cast<std::size_t>(w);
    }
}

void on_sigbus(int, siginfo_t* info, void*) {
    const auto* at = static_cast<const char*>(info ? info->si_addr : nullptr);
    const char* path = nullptr;
    for (auto& s : live) {
        const auto* b = static_cast<const char*>(s.begin.load());
        if (b && b != &claiming && at >= b && at < b + s.size) path = s.path;
    }
    say("cg: error: ");
    say(path ? path : "a file cg was reading");
    say(": the file became shorter while cg read it (another program rewrote or truncated it): "
        "run cg again on the file as it is now\n");
    _exit(1);
}

void watch(const void* begin, std::uint64_t size, const std::string& path) {
    static std::once_flag installed;
    std::call_once(installed, [] {
        struct sigaction sa {};
        sa.sa_sigaction = on_sigbus;
        sa.sa_flags = SA_SIGINFO;
        sigemptyset(&sa.sa_mask);
        sigaction(SIGBUS, &sa, nullptr);
    });
    for (auto& s : live) {
        const void* none = nullptr;
        if (s.begin.compare_exchange_strong(none, &claiming)) {
            // Claimed: its size and name, then the address that makes it live.
            s.size = size;
            const std::size_t n = std::min(path.size(), sizeof(s.path) - 1);
            std::memcpy(s.path, path.data(), n);
            s.path[n] = '\0';
            s.begin.store(begin);
            return;
        }
    }
}

void unwatch(const void* begin) {
    for (auto& s : live) {
        const void* b = begin;
        if (s.begin.compare_exchange_strong(b, nullptr)) return;
    }
}

} // namespace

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
        watch(map_, size_, path_);
    }
    fd_ = fd; // kept open: check_intact asks it for the file's size now
}

MappedFile::~MappedFile() {
    if (map_) unwatch(map_), munmap(map_, size_);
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
