// cg's own xtc/trr decoders against libgromacs (the code gmx dump and gmx check use), bit for bit,
// on files that libgromacs writes here: many atom counts, precisions and coordinate ranges,
// including the compression's edge cases (<= 9 atoms stored plain, ranges beyond 2^24 that switch
// to per-axis bit sizes, runs of close atoms, a coordinate range of one). Built twice: against
// libgromacs (single precision) and libgromacs_d (double-precision trr).
#include "helpers.hpp"

#include "io/reader.hpp"

#include <gromacs/fileio/oenv.h>
#include <gromacs/fileio/trxio.h>
#include <gromacs/trajectory/trajectoryframe.h>
#include <gromacs/utility/smalloc.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

using namespace cg;

namespace {

struct Case {
    const char* name;
    int natoms;
    real precision;
    double extent;  // coordinates spread over [-extent/2, extent/2] (plus an offset)
    double cluster; // > 0: atoms come in groups of three within this distance (water-like)
    int frames;
};

// Writes `c` with libgromacs, returns the path.
std::string write_with_gromacs(const Case& c, const char* ext, bool velocities, unsigned seed) {
    std::string path = test::scratch(std::string(c.name) + (GMX_DOUBLE ? "_d." : ".") + ext);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-0.5, 0.5);
    t_trxstatus* out = open_trx(path.c_str(), "w");
    std::vector<rvec> x(static_cast<std::size_t>(c.natoms)), v(static_cast<std::size_t>(c.natoms));
    for (int k = 0; k < c.frames; ++k) {
        for (int i = 0; i < c.natoms; ++i) {
            for (int d = 0; d < 3; ++d) {
                double base = (c.cluster > 0 && i % 3 != 0)
                                  ? x[static_cast<std::size_t>(i - i % 3)][d] + c.cluster * u(rng)
                                  : c.extent * u(rng) + 0.1 * c.extent;
                x[static_cast<std::size_t>(i)][d] = static_cast<real>(base);
                v[static_cast<std::size_t>(i)][d] = static_cast<real>(u(rng) * 3);
            }
        }
        t_trxframe fr;
        clear_trxframe(&fr, TRUE);
        fr.natoms = c.natoms;
        fr.bStep = TRUE;
        fr.step = 1000 * k + 7;
        fr.bTime = TRUE;
        fr.time = static_cast<real>(0.25 * k + 1.5);
        fr.bPrec = TRUE;
        fr.prec = c.precision;
        fr.bX = TRUE;
        fr.x = x.data();
        fr.bV = velocities ? TRUE : FALSE;
        fr.v = v.data();
        fr.bBox = TRUE;
        for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b)
                fr.box[a][b] = static_cast<real>(a == b ? c.extent : (a > b ? 0.1 * (a + b) : 0));
        write_trxframe(out, &fr, nullptr);
    }
    close_trx(out);
    return path;
}

// Reads the file with libgromacs and with cg and requires identical numbers.
void compare(const std::string& path, int expected_frames) {
    gmx_output_env_t* oenv = nullptr;
    output_env_init_default(&oenv);
    t_trxstatus* status = nullptr;
    t_trxframe gfr;
    ASSERT_TRUE(
        read_first_frame(oenv, &status, path.c_str(), &gfr, TRX_READ_X | TRX_READ_V | TRX_READ_F));
    auto reader = io::open(path);
    Frame f;
    int n = 0;
    do {
        ASSERT_TRUE(reader->next(f)) << path << ": cg ends at frame " << n;
        ASSERT_EQ(static_cast<int>(f.natoms), gfr.natoms);
        EXPECT_EQ(f.step, gfr.step);
        ASSERT_TRUE(f.time);
        EXPECT_EQ(static_cast<real>(*f.time), gfr.time);
        ASSERT_TRUE(f.box);
        for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b)
                EXPECT_EQ(static_cast<real>(f.box->matrix[3 * a + b]), gfr.box[a][b]);
        if (gfr.bPrec && gfr.natoms > 9) {
            ASSERT_TRUE(f.precision);
            EXPECT_EQ(static_cast<real>(*f.precision), gfr.prec);
        }
        auto same = [&](const std::vector<double>& mine, const rvec* theirs, const char* what) {
            ASSERT_EQ(mine.size(), 3u * static_cast<std::size_t>(gfr.natoms)) << what;
            for (int i = 0; i < gfr.natoms; ++i)
                for (int d = 0; d < 3; ++d) {
                    real a = static_cast<real>(mine[static_cast<std::size_t>(3 * i + d)]);
                    // Bit for bit: the same real, and the double is that real exactly.
                    ASSERT_EQ(std::memcmp(&a, &theirs[i][d], sizeof(real)), 0)
                        << path << " frame " << n << " " << what << " atom " << i << " axis " << d
                        << ": cg " << mine[static_cast<std::size_t>(3 * i + d)] << ", gromacs "
                        << theirs[i][d];
                    ASSERT_EQ(static_cast<double>(a), mine[static_cast<std::size_t>(3 * i + d)]);
                }
        };
        same(f.positions, gfr.x, "x");
        if (gfr.bV)
            same(f.velocities, gfr.v, "v");
        else
            EXPECT_FALSE(f.has_velocities());
        if (gfr.bF) same(f.forces, gfr.f, "f");
        ++n;
    } while (read_next_frame(oenv, status, &gfr));
    EXPECT_FALSE(reader->next(f)) << "cg finds more frames than libgromacs";
    EXPECT_EQ(n, expected_frames);
    close_trx(status);
    done_frame(&gfr);
    output_env_done(oenv);
}

const Case cases[] = {
    {"one_atom", 1, 1000, 3, 0, 3},
    {"nine_atoms", 9, 1000, 3, 0, 3}, // the largest count stored uncompressed
    {"ten_atoms", 10, 1000, 3, 0, 3}, // the smallest compressed
    {"few_low_precision", 11, 10, 2, 0, 4},
    {"liquid", 3000, 1000, 5, 0, 3},
    {"water_like_runs", 3000, 1000, 5, 0.1, 3}, // runs of close atoms, changing smallidx
    {"tight_runs", 999, 1000, 4, 0.004, 3},
    {"high_precision", 500, 1e6, 30, 0.05, 2},   // ranges beyond 2^24: per-axis bit sizes
    {"large_coordinates", 400, 1000, 2e4, 0, 2}, // 2e7 nm * 1000 > 2^24 as well
    {"huge_box_runs", 600, 1000, 3e4, 0.2, 2},
    {"flat", 50, 1000, 0, 0, 2}, // every coordinate the same
};

} // namespace

#if !GMX_DOUBLE // xtc is single precision whatever the build
TEST(GromacsOracle, XtcBitForBit) {
    unsigned seed = 1;
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        compare(write_with_gromacs(c, "xtc", false, seed++), c.frames);
    }
    compare(test::data("lj.xtc"), 51);
}
#endif

TEST(GromacsOracle, TrrBitForBit) {
    unsigned seed = 100;
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        compare(write_with_gromacs(c, "trr", true, seed++), c.frames);
    }
    if (!GMX_DOUBLE) compare(test::data("lj.trr"), 51);
}
