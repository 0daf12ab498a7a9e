// trr frame (GROMACS trrio): int magic 1993, int 13, string "GMX_trn_file" (int length 12 and 12
// bytes), ints ir_size e_size box_size vir_size pres_size top_size sym_size x_size v_size f_size
// natoms step nre, reals t lambda, then box, virial, pressure (3x3 each), x, v, f (natoms x 3)
// as present. A real is 4 or 8 bytes: the sizes tell which.
#include "io/trr.hpp"

#include "io/binary_reader.hpp"

#include <fmt/format.h>

#include <cmath>

namespace cg::io {

namespace {

constexpr std::int32_t trr_magic = 1993;
constexpr std::uint64_t int_header = 4 + 4 + 4 + 12 + 13 * 4; // magic, slen, len, text, 13 ints

struct TrrHeader {
    std::int32_t box, vir, pres, x, v, f, natoms, step;
    std::uint32_t real = 4;
};

class TrrReader final : public BinaryFrameReader {
  public:
    TrrReader(const std::string& path, ReadOptions options)
        : BinaryFrameReader(path, std::move(options)) {
        info_.set_gromacs_units();
    }
    std::string format() const override { return "trr"; }

  protected:
    std::optional<std::uint64_t> frame_size(std::uint64_t start) override {
        TrrHeader h;
        if (!read_header(start, h)) return std::nullopt;
        return int_header + 2 * h.real + static_cast<std::uint64_t>(h.box) + h.vir + h.pres + h.x +
               h.v + h.f;
    }

    void decode(std::uint64_t start, Frame& f) override {
        TrrHeader h;
        read_header(start, h);
        f.clear();
        f.natoms = static_cast<std::size_t>(h.natoms);
        f.step = h.step;
        double t = h.real == 8 ? src_.f64() : src_.f32();
        (h.real == 8) ? (void)src_.f64() : (void)src_.f32(); // lambda
        f.time = t;
        auto reals = [&](std::size_t n, auto&& sink) {
            for (std::size_t k = 0; k < n; ++k)
                sink(k, h.real == 8 ? src_.f64() : static_cast<double>(src_.f32()));
        };
        if (h.box) {
            Box b;
            reals(9, [&](std::size_t k, double v) { b.matrix[k] = v; });
            f.box = b;
        }
        src_.seek(src_.offset() + static_cast<std::uint64_t>(h.vir) + h.pres);
        auto vec = [&](std::int32_t size, std::vector<double>& out, const char* what) {
            if (!size) return;
            std::uint64_t at = src_.offset();
            out.resize(3 * f.natoms);
            reals(out.size(), [&](std::size_t k, double v) { out[k] = v; });
            for (double v : out)
                if (!std::isfinite(v))
                    throw FormatError(place(at), fmt::format("a {} value is not finite", what));
        };
        vec(h.x, f.positions, "position");
        vec(h.v, f.velocities, "velocity");
        vec(h.f, f.forces, "force");
    }

    std::optional<double> header_time(std::uint64_t start) override {
        const std::uint64_t saved = src_.offset();
        TrrHeader h;
        read_header(start, h);
        const double t = h.real == 8 ? src_.f64() : src_.f32();
        src_.seek(saved);
        return t;
    }

  private:
    bool read_header(std::uint64_t start, TrrHeader& h) {
        src_.seek(start);
        if (!src_.has(int_header)) return false;
        std::int32_t magic = src_.i32();
        if (magic != trr_magic)
            throw FormatError(
                place(start),
                fmt::format("not a trr frame: magic number {}, expected {}", magic, trr_magic));
        std::int32_t slen = src_.i32(), len = src_.i32();
        const unsigned char* text = src_.bytes(12);
        if (slen != 13 || len != 12 ||
            std::string_view(reinterpret_cast<const char*>(text), 12) != "GMX_trn_file")
            throw FormatError(place(start + 4),
                              "not a trr frame: the version string is not GMX_trn_file");
        std::int32_t s[13];
        for (auto& v : s)
            v = src_.i32();
        h.box = s[2], h.vir = s[3], h.pres = s[4], h.x = s[7], h.v = s[8], h.f = s[9],
        h.natoms = s[10], h.step = s[11];
        for (int k : {0, 1, 5, 6})
            if (s[k] != 0)
                throw FormatError(
                    place(start),
                    "trr frame with input-record, energy or topology blocks: not supported");
        for (int k = 0; k < 11; ++k)
            if (s[k] < 0) throw FormatError(place(start), "negative block size in trr header");
        const std::uint64_t n3 = 3 * static_cast<std::uint64_t>(h.natoms);
        std::uint64_t real = h.box       ? static_cast<std::uint64_t>(h.box) / 9
                             : h.x && n3 ? static_cast<std::uint64_t>(h.x) / n3
                             : h.v && n3 ? static_cast<std::uint64_t>(h.v) / n3
                             : h.f && n3 ? static_cast<std::uint64_t>(h.f) / n3
                                         : 4;
        if (real != 4 && real != 8)
            throw FormatError(place(start), "cannot tell single from double precision");
        h.real = static_cast<std::uint32_t>(real);
        auto check = [&](std::int32_t size, std::uint64_t count, const char* what) {
            if (size && static_cast<std::uint64_t>(size) != count * real)
                throw FormatError(place(start),
                                  fmt::format("trr {} block has {} bytes, expected {}", what, size,
                                              count * real));
        };
        check(h.box, 9, "box");
        check(h.vir, 9, "virial");
        check(h.pres, 9, "pressure");
        check(h.x, n3, "position");
        check(h.v, n3, "velocity");
        check(h.f, n3, "force");
        if (natoms0_ < 0)
            natoms0_ = h.natoms;
        else if (h.natoms != natoms0_)
            throw FormatError(place(start), fmt::format("the atom count changes from {} to {}",
                                                        natoms0_, h.natoms));
        return src_.has(2 * real);
    }
    std::int32_t natoms0_ = -1;
};

} // namespace

bool sniff_trr(std::string_view head) {
    return head.size() >= 24 && head.substr(12, 12) == "GMX_trn_file";
}

std::unique_ptr<Reader> open_trr(const std::string& path, ReadOptions options) {
    return std::make_unique<TrrReader>(path, std::move(options));
}

} // namespace cg::io
