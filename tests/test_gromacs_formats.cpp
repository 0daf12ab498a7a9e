// xtc, trr and gro: the bundled conversions of the LAMMPS run agree with the dump, and damaged
// files give errors that name the byte (binary) or line (text), or are read to the last whole
// frame.
#include "helpers.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

using namespace cg;
using test::data;
using test::read_all;

namespace {

// MDAnalysis wrote these from lj.dump, taking sigma as 1 angstrom and sigma/tau as 1 angstrom/ps.
void expect_matches_dump(const std::vector<Frame>& frames, double position_tol, bool velocities) {
    auto dump = read_all(data("lj.dump"));
    ASSERT_EQ(frames.size(), dump.size());
    for (std::size_t k = 0; k < dump.size(); ++k) {
        ASSERT_EQ(frames[k].natoms, dump[k].natoms);
        EXPECT_NEAR(frames[k].box->matrix[0], 0.1 * dump[k].box->matrix[0], 1e-6);
        for (std::size_t i = 0; i < 3 * dump[k].natoms; ++i) {
            ASSERT_NEAR(frames[k].positions[i], 0.1 * dump[k].positions[i], position_tol)
                << "frame " << k;
            if (velocities) {
                ASSERT_NEAR(frames[k].velocities[i], 0.1 * dump[k].velocities[i], 1e-6);
            }
        }
    }
}

std::string damaged(const std::string& name, const std::string& text, const std::string& suffix) {
    std::string path = test::scratch(name + suffix);
    test::write_file(path, text);
    return path;
}

template <class E> std::string error_of(const std::string& path) {
    try {
        read_all(path);
    } catch (const E& e) {
        return e.what();
    }
    return "(no error)";
}

void put_be32(std::string& s, std::size_t at, std::uint32_t v) {
    for (int b = 0; b < 4; ++b)
        s[at + static_cast<std::size_t>(b)] = static_cast<char>((v >> (24 - 8 * b)) & 0xff);
}

} // namespace

TEST(Gromacs, TrrXtcGroAgreeWithTheDump) {
    // trr holds floats: 0.1 * x loses nothing beyond float rounding of values below 1 nm.
    expect_matches_dump(read_all(data("lj.trr")), 1e-7, true);
    // xtc at precision 1000: within half of 0.001 nm.
    expect_matches_dump(read_all(data("lj.xtc")), 0.0005 + 1e-7, false);
    auto gro = read_all(data("lj.gro"));
    ASSERT_EQ(gro.size(), 1u);
    ASSERT_EQ(gro[0].natoms, 256u);
    EXPECT_EQ(gro[0].names[0], "LJ");
    auto dump = read_all(data("lj.dump"));
    for (std::size_t i = 0; i < 3 * gro[0].natoms; ++i) {
        ASSERT_NEAR(gro[0].positions[i], 0.1 * dump[0].positions[i], 0.0005 + 1e-9);    // %8.3f
        ASSERT_NEAR(gro[0].velocities[i], 0.1 * dump[0].velocities[i], 0.00005 + 1e-9); // %8.4f
    }
}

TEST(Gromacs, CutOffBinaryFilesReadToTheLastWholeFrame) {
    for (const char* name : {"lj.xtc", "lj.trr"}) {
        std::string text = test::slurp(data(name));
        // Cut near frame 20 (xtc frames differ in size, so it is 19 or 20 whole frames).
        std::size_t size = text.size();
        auto path = damaged("cut-", text.substr(0, size * 20 / 51 + 37), name);
        std::vector<std::string> warnings;
        auto frames = read_all(path, &warnings);
        EXPECT_GE(frames.size(), 19u) << name;
        EXPECT_LE(frames.size(), 20u) << name;
        ASSERT_EQ(warnings.size(), 1u) << name;
        EXPECT_NE(warnings[0].find("frame " + std::to_string(frames.size()) + " is cut off"),
                  std::string::npos)
            << warnings[0];
        EXPECT_EQ(io::open(path)->frame_count(), frames.size());
    }
}

TEST(Gromacs, DamagedBinaryHeadersNameTheByte) {
    std::string xtc = test::slurp(data("lj.xtc"));
    // Frame 1 starts where frame 0 ends: find it from the compressed byte count of frame 0.
    std::uint32_t nbytes = (std::uint32_t(static_cast<unsigned char>(xtc[88])) << 24) |
                           (std::uint32_t(static_cast<unsigned char>(xtc[89])) << 16) |
                           (std::uint32_t(static_cast<unsigned char>(xtc[90])) << 8) |
                           std::uint32_t(static_cast<unsigned char>(xtc[91]));
    std::size_t frame1 = 92 + ((nbytes + 3) & ~3u);
    std::string bad = xtc;
    put_be32(bad, frame1, 1234);
    auto msg = error_of<FormatError>(damaged("magic", bad, ".xtc"));
    EXPECT_NE(msg.find("frame 1, byte " + std::to_string(frame1)), std::string::npos) << msg;
    EXPECT_NE(msg.find("magic number 1234"), std::string::npos) << msg;

    bad = xtc;
    put_be32(bad, 4, 255); // first atom count disagrees with the second
    msg = error_of<FormatError>(damaged("natoms", bad, ".xtc"));
    EXPECT_NE(msg.find("inconsistent atom counts"), std::string::npos) << msg;

    bad = xtc;
    put_be32(bad, 84, 200); // smallidx out of the table
    msg = error_of<FormatError>(damaged("smallidx", bad, ".xtc"));
    EXPECT_NE(msg.find("corrupt xtc"), std::string::npos) << msg;

    bad = xtc;
    put_be32(bad, 88, 40); // too few compressed bytes for 256 atoms: the stream ends early
    msg = error_of<FormatError>(damaged("nbytes", bad, ".xtc"));
    EXPECT_NE(msg.find("frame 0"), std::string::npos) << msg;

    std::string trr = test::slurp(data("lj.trr"));
    bad = trr;
    bad[15] = 'Y'; // the version string
    msg = error_of<FormatError>(damaged("version", bad, ".trr"));
    EXPECT_NE(msg.find("GMX_trn_file"), std::string::npos) << msg;
    bad = trr;
    put_be32(bad, 24 + 4 * 7, 17); // x_size that no precision explains
    msg = error_of<FormatError>(damaged("xsize", bad, ".trr"));
    EXPECT_NE(msg.find("byte 0"), std::string::npos) << msg;

    // A file of another kind read as xtc.
    try {
        auto rr = io::open(data("lj.dump"), "xtc");
        Frame f;
        rr->next(f);
        FAIL();
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("not an xtc frame"), std::string::npos) << e.what();
    }
}

TEST(Gromacs, DamagedGroNamesTheLine) {
    std::string gro = test::slurp(data("lj.gro"));
    std::string bad = gro;
    auto line4 =
        bad.find('\n', bad.find('\n', bad.find('\n') + 1) + 1) + 1; // 4th line: second atom
    bad.replace(line4 + 22, 3, "x.y");
    auto msg = error_of<FormatError>(damaged("coord", bad, ".gro"));
    EXPECT_NE(msg.find("line 4"), std::string::npos) << msg;
    EXPECT_NE(msg.find("columns 21-28"), std::string::npos) << msg;

    std::vector<std::string> warnings;
    auto frames = read_all(damaged("cut", gro.substr(0, gro.size() / 2), ".gro"), &warnings);
    EXPECT_TRUE(frames.empty());
    EXPECT_EQ(warnings.size(), 1u);

    // Two frames with a time in the title, as gmx trjconv writes them.
    std::string two = "t= 1.5 step= 30\n" + gro.substr(gro.find('\n') + 1) + "t= 2.5 step= 50\n" +
                      gro.substr(gro.find('\n') + 1);
    frames = read_all(damaged("two", two, ".gro"));
    ASSERT_EQ(frames.size(), 2u);
    EXPECT_EQ(frames[1].step, 50);
    EXPECT_DOUBLE_EQ(*frames[1].time, 2.5);
}
