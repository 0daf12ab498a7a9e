#include "io/text_source.hpp"

#include "core/error.hpp"

#include <cerrno>
#include <sys/stat.h>
#include <zlib.h>

#include <fstream>

#ifdef __SSE2__
#include <emmintrin.h>
#endif

namespace cg::io {

namespace {
constexpr std::size_t gz_chunk = std::size_t(4) << 20;

bool is_gzip(const std::string& head) {
    return head.size() >= 2 && static_cast<unsigned char>(head[0]) == 0x1f &&
           static_cast<unsigned char>(head[1]) == 0x8b;
}
} // namespace

std::string TextSource::head(const std::string& path, std::size_t n) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw FileError(path, std::string("cannot open: ") + std::strerror(errno));
    std::string s(n, '\0');
    in.read(s.data(), static_cast<std::streamsize>(n));
    s.resize(static_cast<std::size_t>(in.gcount()));
    return s;
}

TextSource::TextSource(const std::string& path) : path_(path) {
    if (is_gzip(head(path, 2))) {
        gz_ = gzopen(path.c_str(), "rb");
        if (!gz_) throw FileError(path, "cannot open gzip stream");
        gzbuffer(gz_, 1 << 20);
        struct stat st {};
        if (stat(path.c_str(), &st) == 0) file_size_ = static_cast<std::uint64_t>(st.st_size);
        buf_.resize(gz_chunk);
        buf_begin_ = pos_ = end_ = line_start_ = buf_.data();
        return;
    }
    map_ = std::make_unique<MappedFile>(path);
    buf_begin_ = pos_ = line_start_ = map_->data();
    end_ = buf_begin_ + map_->size();
    eof_ = true;
}

TextSource::~TextSource() {
    if (gz_) gzclose(gz_);
}

bool TextSource::refill() {
    if (!gz_ || eof_) return false;
    // Keep the unfinished line at the front of the buffer; grow for very long lines.
    std::size_t keep = static_cast<std::size_t>(end_ - pos_);
    std::size_t consumed = static_cast<std::size_t>(pos_ - buf_begin_);
    if (keep > buf_.size() / 2) buf_.resize(buf_.size() * 2);
    char* data = buf_.data();
    std::memmove(data, pos_, keep);
    base_ += consumed;
    int got = gzread(gz_, data + keep, static_cast<unsigned>(buf_.size() - keep));
    if (got < 0) {
        int err = 0;
        const char* msg = gzerror(gz_, &err);
        throw FormatError(Place{path_, -1, -1, static_cast<std::int64_t>(base_ + keep)},
                          std::string("gzip stream is corrupt: ") + msg);
    }
    if (got == 0) eof_ = true;
    buf_begin_ = pos_ = line_start_ = data;
    end_ = data + keep + got;
    return got > 0;
}

namespace {

// The position just after the n-th '\n' in [p, e), or nullptr when there are fewer; `seen` gets
// the number found. 64 bytes per step with SSE2 compares: line skipping runs at memory speed.
const char* after_newlines(const char* p, const char* e, std::size_t n, std::size_t& seen) {
    seen = 0;
    if (n == 0) return p;
#ifdef __SSE2__
    const __m128i nl = _mm_set1_epi8('\n');
    while (e - p >= 64) {
        auto mask16 = [&](int k) {
            __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 16 * k));
            return static_cast<std::uint64_t>(
                static_cast<std::uint32_t>(_mm_movemask_epi8(_mm_cmpeq_epi8(v, nl))));
        };
        std::uint64_t m = mask16(0) | (mask16(1) << 16) | (mask16(2) << 32) | (mask16(3) << 48);
        auto c = static_cast<std::size_t>(__builtin_popcountll(m));
        if (seen + c >= n) {
            for (std::size_t k = seen + 1; k < n; ++k)
                m &= m - 1; // drop all but the n-th
            seen = n;
            return p + __builtin_ctzll(m) + 1;
        }
        seen += c;
        p += 64;
    }
#endif
    while (p < e) {
        const char* q =
            static_cast<const char*>(std::memchr(p, '\n', static_cast<std::size_t>(e - p)));
        if (!q) break;
        p = q + 1;
        if (++seen == n) return p;
    }
    return nullptr;
}

} // namespace

std::size_t TextSource::skip_lines(std::size_t n) {
    std::size_t done = 0;
    while (done < n) {
        std::size_t seen = 0;
        const char* q = after_newlines(pos_, end_, n - done, seen);
        if (q) {
            // The last line skipped starts after the newline before q's.
            const char* b = q - 1;
            while (b > pos_ && b[-1] != '\n')
                --b;
            line_start_ = b;
            pos_ = q;
            done += seen;
            line_number_ += static_cast<std::int64_t>(seen);
            last_line_complete_ = true;
            break;
        }
        // Fewer newlines than wanted in the buffer: take them and refill.
        if (seen) {
            const char* last = static_cast<const char*>(
                ::memrchr(pos_, '\n', static_cast<std::size_t>(end_ - pos_)));
            const char* b = last;
            while (b > pos_ && b[-1] != '\n')
                --b;
            line_start_ = b;
            pos_ = last + 1;
            done += seen;
            line_number_ += static_cast<std::int64_t>(seen);
            last_line_complete_ = true;
        }
        if (!refill()) {
            if (pos_ != end_) {
                line_start_ = pos_;
                pos_ = end_;
                ++done;
                ++line_number_;
                last_line_complete_ = false;
            }
            break;
        }
    }
    return done;
}

void TextSource::release_before(std::uint64_t offset) {
    if (map_) map_->release_before(offset);
}

void TextSource::seek(std::uint64_t offset, std::int64_t line_number) {
    line_number_ = line_number - 1;
    if (!gz_) {
        map_->check_intact();
        pos_ = line_start_ = buf_begin_ + std::min<std::uint64_t>(offset, map_->size());
        map_->moved_to(offset);
        return;
    }
    if (offset >= base_ && offset <= base_ + static_cast<std::uint64_t>(end_ - buf_begin_)) {
        pos_ = line_start_ = buf_begin_ + (offset - base_);
        return;
    }
    // gzseek decompresses from the start (or forward) to reach the offset.
    if (gzseek(gz_, static_cast<z_off_t>(offset), SEEK_SET) < 0)
        throw FileError(path_, "cannot seek in gzip stream");
    eof_ = false;
    base_ = offset;
    buf_begin_ = pos_ = end_ = line_start_ = buf_.data();
}

} // namespace cg::io
