// xtc frame: int magic (1995; 2023 for frames whose byte count needs 64 bits), int natoms,
// int step, float time, float box[3][3], int natoms again, then either 3*natoms plain floats
// (natoms <= 9) or: float precision, int minint[3], int maxint[3], int smallidx, int nbytes
// (int64 with magic 2023), nbytes of bit stream padded to a multiple of 4.
#include "io/xtc.hpp"

#include "io/binary_reader.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>

namespace cg::io {

namespace xtc {

namespace {

// The table of sizes the compression steps through (about 2^(i/3)); part of the format.
constexpr std::array<std::int32_t, 73> magicints = {
    0,        0,        0,       0,       0,       0,       0,       0,       0,       8,
    10,       12,       16,      20,      25,      32,      40,      50,      64,      80,
    101,      128,      161,     203,     256,     322,     406,     512,     645,     812,
    1024,     1290,     1625,    2048,    2580,    3250,    4096,    5060,    6501,    8192,
    10321,    13003,    16384,   20642,   26007,   32768,   41285,   52015,   65536,   82570,
    104031,   131072,   165140,  208063,  262144,  330280,  416127,  524287,  660561,  832255,
    1048576,  1321122,  1664510, 2097152, 2642245, 3329021, 4194304, 5284491, 6658042, 8388607,
    10568983, 13316085, 16777216};
// Three packed integers can need up to 96 bits; GCC's 128-bit integer holds them.
__extension__ typedef unsigned __int128 uint128;

constexpr int firstidx = 9;
constexpr int lastidx = static_cast<int>(magicints.size()) - 1;

// Bits are read most significant first, as libxdrf's receivebits does.
class BitReader {
  public:
    BitReader(const unsigned char* data, std::size_t n) : data_(data), n_(n) {}
    bool ok() const { return ok_; }

    std::uint32_t bits(int nbits) {
        std::uint64_t num = 0;
        const std::uint64_t mask = (std::uint64_t{1} << nbits) - 1;
        while (nbits >= 8) {
            last_byte_ = (last_byte_ << 8) | byte();
            num |= static_cast<std::uint64_t>(last_byte_ >> last_bits_) << (nbits - 8);
            nbits -= 8;
        }
        if (nbits > 0) {
            if (static_cast<int>(last_bits_) < nbits) {
                last_bits_ += 8;
                last_byte_ = (last_byte_ << 8) | byte();
            }
            last_bits_ -= static_cast<unsigned>(nbits);
            num |= (last_byte_ >> last_bits_) & ((1u << nbits) - 1);
        }
        return static_cast<std::uint32_t>(num & mask);
    }

    // Three integers packed in mixed radix `sizes` within `nbits` bits (receiveints).
    void ints(int nbits, const std::uint32_t sizes[3], std::int32_t out[3]) {
        uint128 big = 0;
        int shift = 0;
        while (nbits > 8) {
            big |= static_cast<uint128>(bits(8)) << shift;
            shift += 8;
            nbits -= 8;
        }
        if (nbits > 0) big |= static_cast<uint128>(bits(nbits)) << shift;
        out[2] = static_cast<std::int32_t>(big % sizes[2]);
        big /= sizes[2];
        out[1] = static_cast<std::int32_t>(big % sizes[1]);
        big /= sizes[1];
        if (big >= sizes[0]) ok_ = false;
        out[0] = static_cast<std::int32_t>(big);
    }

  private:
    std::uint32_t byte() {
        if (pos_ >= n_) {
            ok_ = false;
            return 0;
        }
        return data_[pos_++];
    }
    const unsigned char* data_;
    std::size_t n_, pos_ = 0;
    std::uint32_t last_bits_ = 0, last_byte_ = 0;
    bool ok_ = true;
};

int bits_for(std::uint32_t size) { // sizeofint
    int bits = 0;
    std::uint64_t num = 1;
    while (size >= num && bits < 32) {
        ++bits;
        num <<= 1;
    }
    return bits;
}

int bits_for_product(const std::uint32_t sizes[3]) { // sizeofints: bit length of the product
    uint128 p = static_cast<uint128>(sizes[0]) * sizes[1] * sizes[2];
    int bits = 0;
    while (p > 0) {
        ++bits;
        p >>= 1;
    }
    return bits;
}

} // namespace

bool decode_coordinates(const unsigned char* data, std::size_t nbytes, std::size_t natoms,
                        float precision, const std::int32_t minint[3], const std::int32_t maxint[3],
                        std::int32_t smallidx, float* out) {
    if (smallidx < firstidx || smallidx > lastidx || !(precision > 0)) return false;
    std::uint32_t sizeint[3];
    int bitsizeint[3] = {0, 0, 0};
    bool large = false;
    for (int k = 0; k < 3; ++k) {
        std::int64_t range = static_cast<std::int64_t>(maxint[k]) - minint[k] + 1;
        if (range <= 0 || range > 0xffffffffLL) return false;
        sizeint[k] = static_cast<std::uint32_t>(range);
        if (sizeint[k] > 0xffffff) large = true;
    }
    int bitsize = 0;
    if (large)
        for (int k = 0; k < 3; ++k)
            bitsizeint[k] = bits_for(sizeint[k]);
    else
        bitsize = bits_for_product(sizeint);

    int smaller = magicints[std::max(firstidx, smallidx - 1)] / 2;
    int smallnum = magicints[smallidx] / 2;
    std::uint32_t sizesmall[3];
    sizesmall[0] = sizesmall[1] = sizesmall[2] = static_cast<std::uint32_t>(magicints[smallidx]);
    // libxdrf multiplies by a float inverse; doing the same keeps the result bit for bit.
    const float inv_precision = static_cast<float>(1.0 / precision);

    BitReader in(data, nbytes);
    std::size_t i = 0;
    int run = 0;
    float* p = out;
    auto put = [&](const std::int32_t c[3]) {
        for (int k = 0; k < 3; ++k)
            *p++ = static_cast<float>(c[k]) * inv_precision;
    };
    while (i < natoms) {
        std::int32_t thiscoord[3], prevcoord[3];
        if (large)
            for (int k = 0; k < 3; ++k)
                thiscoord[k] = static_cast<std::int32_t>(in.bits(bitsizeint[k]));
        else
            in.ints(bitsize, sizeint, thiscoord);
        ++i;
        for (int k = 0; k < 3; ++k) {
            thiscoord[k] =
                static_cast<std::int32_t>(static_cast<std::int64_t>(thiscoord[k]) + minint[k]);
            prevcoord[k] = thiscoord[k];
        }
        int is_smaller = 0;
        if (in.bits(1)) {
            run = static_cast<int>(in.bits(5));
            is_smaller = run % 3;
            run -= is_smaller;
            --is_smaller;
        }
        if (run > 0) {
            if (i + static_cast<std::size_t>(run / 3) > natoms) return false;
            for (int k = 0; k < run; k += 3) {
                in.ints(smallidx, sizesmall, thiscoord);
                ++i;
                for (int d = 0; d < 3; ++d)
                    thiscoord[d] += prevcoord[d] - smallnum;
                if (k == 0) {
                    // The first two atoms of a run are stored swapped (water compresses better).
                    for (int d = 0; d < 3; ++d)
                        std::swap(thiscoord[d], prevcoord[d]);
                    put(prevcoord);
                } else {
                    for (int d = 0; d < 3; ++d)
                        prevcoord[d] = thiscoord[d];
                }
                put(thiscoord);
            }
        } else {
            put(thiscoord);
        }
        smallidx += is_smaller;
        if (smallidx < firstidx || smallidx > lastidx) return false;
        if (is_smaller < 0) {
            smallnum = smaller;
            smaller = smallidx > firstidx ? magicints[smallidx - 1] / 2 : 0;
        } else if (is_smaller > 0) {
            smaller = smallnum;
            smallnum = magicints[smallidx] / 2;
        }
        sizesmall[0] = sizesmall[1] = sizesmall[2] =
            static_cast<std::uint32_t>(magicints[smallidx]);
        if (!in.ok()) return false;
    }
    return in.ok();
}

} // namespace xtc

namespace {

constexpr std::int32_t xtc_magic = 1995;
constexpr std::int32_t xtc_magic_large = 2023;
constexpr std::uint64_t header_bytes = 4 * 4 + 9 * 4 + 4; // magic natoms step time box natoms

class XtcReader final : public BinaryFrameReader {
  public:
    XtcReader(const std::string& path, ReadOptions options)
        : BinaryFrameReader(path, std::move(options)) {
        info_.set_gromacs_units();
    }
    std::string format() const override { return "xtc"; }

  protected:
    std::optional<std::uint64_t> frame_size(std::uint64_t start) override {
        if (!src_.has(header_bytes)) return std::nullopt;
        std::int32_t magic = src_.i32();
        if (magic != xtc_magic && magic != xtc_magic_large)
            throw FormatError(
                place(start),
                fmt::format("not an xtc frame: magic number {}, expected {}", magic, xtc_magic));
        std::int32_t natoms = src_.i32();
        src_.seek(start + header_bytes - 4);
        std::int32_t natoms2 = src_.i32();
        if (natoms < 0 || natoms != natoms2)
            throw FormatError(place(start),
                              fmt::format("inconsistent atom counts {} and {}", natoms, natoms2));
        check_natoms(static_cast<std::size_t>(natoms), start);
        if (natoms <= 9) return header_bytes + 12 * static_cast<std::uint64_t>(natoms);
        const std::uint64_t fixed = 4 + 12 + 12 + 4 + (magic == xtc_magic_large ? 8 : 4);
        if (!src_.has(fixed)) return std::nullopt;
        src_.seek(start + header_bytes + fixed - (magic == xtc_magic_large ? 8 : 4));
        std::uint64_t nbytes = magic == xtc_magic_large ? src_.u64() : src_.u32();
        // Every atom takes at least one bit of the stream (three packed coordinates, >= 9 bits in
        // a run): a larger count is corruption, caught before memory is allocated for it.
        if (static_cast<std::uint64_t>(natoms) > 8 * nbytes)
            throw FormatError(
                place(start),
                fmt::format("{} atoms cannot fit in {} compressed bytes", natoms, nbytes));
        if (nbytes > src_.size()) return std::nullopt;
        return header_bytes + fixed + ((nbytes + 3) & ~std::uint64_t{3});
    }

    std::optional<double> header_time(std::uint64_t start) override {
        const std::uint64_t saved = src_.offset();
        src_.seek(start + 12); // magic, natoms, step
        const float t = src_.f32();
        src_.seek(saved);
        return t;
    }

    void decode(std::uint64_t start, Frame& f) override {
        src_.seek(start);
        const std::int32_t magic = src_.i32();
        const auto natoms = static_cast<std::size_t>(src_.i32());
        f.clear();
        f.natoms = natoms;
        f.step = src_.i32();
        float t = src_.f32();
        f.time = t;
        Box box;
        for (int k = 0; k < 9; ++k)
            box.matrix[k] = src_.f32();
        f.box = box;
        src_.i32();
        coords_.resize(3 * natoms);
        if (natoms <= 9) {
            for (auto& c : coords_)
                c = src_.f32();
        } else {
            float precision = src_.f32();
            std::int32_t minint[3], maxint[3];
            for (auto& v : minint)
                v = src_.i32();
            for (auto& v : maxint)
                v = src_.i32();
            std::int32_t smallidx = src_.i32();
            std::uint64_t nbytes = magic == xtc_magic_large ? src_.u64() : src_.u32();
            std::uint64_t at = src_.offset();
            if (!xtc::decode_coordinates(src_.bytes(nbytes), nbytes, natoms, precision, minint,
                                         maxint, smallidx, coords_.data()))
                throw FormatError(
                    place(at),
                    "corrupt xtc coordinate data (the compressed stream is inconsistent)");
            f.precision = precision;
        }
        f.positions.assign(coords_.begin(), coords_.end());
        for (double x : f.positions)
            if (!std::isfinite(x)) throw FormatError(place(start), "coordinate is not finite");
    }

  private:
    void check_natoms(std::size_t n, std::uint64_t start) {
        if (natoms0_ < 0)
            natoms0_ = static_cast<std::int64_t>(n);
        else if (static_cast<std::int64_t>(n) != natoms0_)
            throw FormatError(place(start),
                              fmt::format("the atom count changes from {} to {}", natoms0_, n));
    }
    std::vector<float> coords_;
    std::int64_t natoms0_ = -1;
};

} // namespace

bool sniff_xtc(std::string_view head) {
    if (head.size() < 4) return false;
    auto b = reinterpret_cast<const unsigned char*>(head.data());
    std::uint32_t magic = (std::uint32_t{b[0]} << 24) | (std::uint32_t{b[1]} << 16) |
                          (std::uint32_t{b[2]} << 8) | b[3];
    return magic == 1995 || magic == 2023;
}

std::unique_ptr<Reader> open_xtc(const std::string& path, ReadOptions options) {
    return std::make_unique<XtcReader>(path, std::move(options));
}

} // namespace cg::io
