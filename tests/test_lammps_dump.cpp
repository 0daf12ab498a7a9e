// LAMMPS dump reader: against the bundled real runs (data-small/in.lj, in.triclinic) and against
// every malformed-input path.
#include "helpers.hpp"

#include "io/reader.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <tuple>

using namespace cg;
using cg::test::data;
using cg::test::read_all;
using cg::test::scratch;
using cg::test::slurp;
using cg::test::write_file;

namespace {

// The byte offset where frame `k` of a dump starts (count of "ITEM: TIMESTEP" lines).
std::size_t frame_start(const std::string& text, int k) {
    std::size_t pos = 0;
    for (int i = 0; i <= k; ++i) {
        pos = text.find("ITEM: TIMESTEP", i == 0 ? 0 : pos + 1);
        if (pos == std::string::npos) return pos;
    }
    return pos;
}

std::string error_of(const std::string& path) {
    try {
        read_all(path);
    } catch (const Error& e) {
        return e.what();
    }
    return "";
}

} // namespace

TEST(LammpsDump, ReadsTheBundledRun) {
    auto frames = read_all(data("lj.dump"));
    ASSERT_EQ(frames.size(), 51u);
    const Frame& f = frames[0];
    EXPECT_EQ(f.natoms, 256u);
    EXPECT_EQ(f.step, 0);
    EXPECT_FALSE(f.time.has_value()) << "a dump without ITEM: TIME has no time";
    EXPECT_EQ(frames[50].step, 2000);
    ASSERT_TRUE(f.has_velocities());
    ASSERT_TRUE(f.has_images());
    ASSERT_NE(f.extra("c_pe"), nullptr);
    // Ids come out sorted although LAMMPS wrote them in storage order.
    for (std::size_t i = 0; i < f.natoms; ++i)
        ASSERT_EQ(f.ids[i], static_cast<std::int64_t>(i + 1));
    // The first atom line of the file is "4 1 0.00454478 0.675129 0.713573 -0.751102 0.885562
    // -0.193605 0 0 0 -6.1128".
    EXPECT_DOUBLE_EQ(f.positions[3 * 3 + 0], 0.00454478);
    EXPECT_DOUBLE_EQ(f.positions[3 * 3 + 1], 0.675129);
    EXPECT_DOUBLE_EQ(f.velocities[3 * 3 + 2], -0.193605);
    EXPECT_DOUBLE_EQ((*f.extra("c_pe"))[3], -6.1128);
    ASSERT_TRUE(f.box);
    EXPECT_TRUE(f.box->is_orthogonal());
    EXPECT_DOUBLE_EQ(f.box->matrix[0], 6.7183847655300291);
}

TEST(LammpsDump, ScaledAtomStyleMatchesCustomStyleOfTheSameRun) {
    // lj-atom.dump (xs ys zs every 400 steps, %g precision) and lj.dump (x y z every 40 steps)
    // come from the same run: frame k of the first is frame 10k of the second.
    auto atom = read_all(data("lj-atom.dump"));
    auto custom = read_all(data("lj.dump"));
    ASSERT_EQ(atom.size(), 6u);
    for (std::size_t k = 0; k < atom.size(); ++k) {
        const Frame& a = atom[k];
        const Frame& c = custom[10 * k];
        ASSERT_EQ(a.step, c.step);
        ASSERT_TRUE(a.time);
        EXPECT_DOUBLE_EQ(*a.time,
                         20.0 + 2.0 * static_cast<double>(k)); // ITEM: TIME, after reset_timestep
        for (std::size_t i = 0; i < 3 * a.natoms; ++i) {
            double L = a.box->matrix[0];
            double d =
                std::remainder(a.positions[i] - c.positions[i], L); // 0 and L are the same place
            // Both columns carry 6 significant digits (%g): each is off by at most 5e-6 of its
            // magnitude (xs can exceed 1 between re-neighbourings).
            double tol = 5e-6 * (std::abs(a.positions[i]) + std::abs(c.positions[i])) + 1e-12;
            ASSERT_LT(std::abs(d), tol) << "frame " << k << " value " << i;
        }
    }
}

TEST(LammpsDump, GzipUnwrappedMatchesWrappedPlusImages) {
    auto unwrapped = read_all(data("lj-unwrapped.dump.gz"));
    auto wrapped = read_all(data("lj.dump"));
    ASSERT_EQ(unwrapped.size(), wrapped.size());
    for (std::size_t k = 0; k < wrapped.size(); ++k) {
        const Frame& u = unwrapped[k];
        const Frame& w = wrapped[k];
        EXPECT_FALSE(u.wrapped);
        double L = w.box->matrix[0];
        for (std::size_t i = 0; i < 3 * w.natoms; ++i) {
            double expect = w.positions[i] + L * w.images[i];
            // Both columns carry 6 significant digits.
            ASSERT_NEAR(u.positions[i], expect, 1e-5 * std::max(1.0, std::abs(expect)));
            ASSERT_EQ(u.velocities[i], w.velocities[i]);
        }
    }
}

TEST(LammpsDump, TriclinicBoxAndScaledCoordinatesAgree) {
    auto frames = read_all(data("triclinic.dump"));
    ASSERT_EQ(frames.size(), 6u);
    for (const Frame& f : frames) {
        ASSERT_TRUE(f.box);
        ASSERT_FALSE(f.box->is_orthogonal());
        const auto& m = f.box->matrix;
        const auto& o = f.box->origin;
        const auto& xs = *f.extra("xs");
        const auto& ys = *f.extra("ys");
        const auto& zs = *f.extra("zs");
        ASSERT_TRUE(f.has_forces());
        ASSERT_EQ(f.molecules.size(), f.natoms);
        for (std::size_t i = 0; i < f.natoms; ++i) {
            double x = o[0] + xs[i] * m[0] + ys[i] * m[3] + zs[i] * m[6];
            double y = o[1] + ys[i] * m[4] + zs[i] * m[7];
            double z = o[2] + zs[i] * m[8];
            // 6 significant digits on each of x and xs.
            ASSERT_NEAR(f.positions[3 * i + 0], x, 2e-5);
            ASSERT_NEAR(f.positions[3 * i + 1], y, 2e-5);
            ASSERT_NEAR(f.positions[3 * i + 2], z, 2e-5);
        }
    }
}

TEST(LammpsDump, TimeFromTimestepOption) {
    io::ReadOptions o;
    o.timestep = 0.005;
    auto r = io::open(data("lj.dump"), "", o);
    Frame f;
    ASSERT_TRUE(r->skip());
    ASSERT_TRUE(r->next(f));
    ASSERT_TRUE(f.time);
    EXPECT_DOUBLE_EQ(*f.time, 40 * 0.005);
}

TEST(LammpsDump, BatchesGiveWhatSingleFramesGive) {
    // Batches of 7 reuse their headers from batch to batch: every frame's time must still be its
    // own (a stale time once made every batch after the first repeat the first batch's times).
    io::ReadOptions o;
    o.timestep = 0.005;
    auto one = io::open(data("lj.dump"), "", o);
    auto many = io::open(data("lj.dump"), "", o);
    std::vector<Frame> batch;
    Frame f;
    std::size_t k = 0;
    while (std::size_t n = many->next_batch(batch, 7))
        for (std::size_t i = 0; i < n; ++i, ++k) {
            ASSERT_TRUE(one->next(f));
            ASSERT_TRUE(batch[i].time) << k;
            EXPECT_EQ(*batch[i].time, *f.time) << k;
            EXPECT_EQ(batch[i].step, f.step) << k;
            EXPECT_EQ(batch[i].positions, f.positions) << k;
        }
    EXPECT_EQ(k, 51u);
    EXPECT_FALSE(one->next(f));
}

TEST(LammpsDump, SeekCountAndSelection) {
    auto r = io::open(data("lj.dump"));
    EXPECT_EQ(r->frame_count(), 51u);
    Frame f;
    r->seek(37);
    ASSERT_TRUE(r->next(f));
    EXPECT_EQ(f.step, 37 * 40);
    r->seek(3);
    ASSERT_TRUE(r->next(f));
    EXPECT_EQ(f.step, 3 * 40);
    EXPECT_THROW(r->seek(51), InputError);

    io::FrameSelection sel;
    sel.begin = 5;
    sel.end = 20;
    sel.stride = 4;
    io::SelectedFrames frames(*r, sel);
    std::vector<std::int64_t> steps;
    while (frames.next(f))
        steps.push_back(f.step / 40);
    EXPECT_EQ(steps, (std::vector<std::int64_t>{5, 9, 13, 17}));

    auto gz = io::open(data("lj-unwrapped.dump.gz"));
    gz->seek(50);
    ASSERT_TRUE(gz->next(f));
    EXPECT_EQ(f.step, 2000);
    gz->seek(1);
    ASSERT_TRUE(gz->next(f));
    EXPECT_EQ(f.step, 40);
}

TEST(LammpsDumpErrors, CutOffRunIsReadToItsLastCompleteFrame) {
    std::string text = slurp(data("lj.dump"));
    std::size_t start = frame_start(text, 10);
    for (std::size_t cut : {start + 5, start + 200, start + 1000, frame_start(text, 11) - 3}) {
        std::string path = scratch("cut.dump");
        write_file(path, text.substr(0, cut));
        std::vector<std::string> warnings;
        auto frames = read_all(path, &warnings);
        EXPECT_EQ(frames.size(), 10u) << "cut at byte " << cut;
        ASSERT_EQ(warnings.size(), 1u);
        EXPECT_NE(warnings[0].find("frame 10"), std::string::npos) << warnings[0];
        EXPECT_NE(warnings[0].find("byte " + std::to_string(start)), std::string::npos)
            << warnings[0];
        auto r = io::open(path);
        EXPECT_EQ(r->frame_count(), 10u);
    }
}

TEST(LammpsDumpErrors, MalformedContentNamesTheLine) {
    std::string text = slurp(data("lj.dump"));
    std::size_t start = frame_start(text, 2);
    // The line number of the first atom line of frame 2: 9 header lines + 256 atoms per frame.
    const int line = 2 * 265 + 10;
    auto with = [&](const std::string& from, const std::string& to, std::size_t at) {
        std::string t = text;
        auto p = t.find(from, at);
        t.replace(p, from.size(), to);
        std::string path = scratch("bad.dump");
        write_file(path, t);
        return error_of(path);
    };
    std::size_t atoms = text.find("ITEM: ATOMS", start);
    std::size_t first_atom = text.find('\n', atoms) + 1;
    std::size_t second_space = text.find(' ', text.find(' ', first_atom) + 1);
    std::string garbled = with(" ", " 0.1x2", second_space);
    EXPECT_NE(garbled.find("line " + std::to_string(line)), std::string::npos) << garbled;
    EXPECT_NE(garbled.find("frame 2"), std::string::npos) << garbled;
    EXPECT_NE(garbled.find("'0.1x2"), std::string::npos) << garbled;

    std::string nan = with(" ", " nan ", second_space);
    EXPECT_NE(nan.find("finite"), std::string::npos) << nan;

    std::size_t eol = text.find('\n', first_atom);
    std::string extra = with("\n", " 7\n", eol);
    EXPECT_NE(extra.find("more values"), std::string::npos) << extra;

    std::size_t last_space = text.rfind(' ', eol);
    std::string fewer = with(text.substr(last_space, eol - last_space + 1), "\n", last_space);
    EXPECT_NE(fewer.find("values"), std::string::npos) << fewer;
    EXPECT_NE(fewer.find("line " + std::to_string(line)), std::string::npos) << fewer;

    std::string count = with("256", "255", text.find("NUMBER OF ATOMS", start));
    EXPECT_NE(count.find("atom count changes"), std::string::npos) << count;

    std::string step = with("\n80\n", "\n10\n", start);
    EXPECT_NE(step.find("must not decrease"), std::string::npos) << step;

    std::string item = with("ITEM: NUMBER OF ATOMS", "ITEM: NUMBER OF ATOMZ", start);
    EXPECT_NE(item.find("unknown item"), std::string::npos) << item;
}

TEST(LammpsDumpErrors, FileOfAnotherKind) {
    std::string msg;
    try {
        read_all(data("lj.data"), nullptr, "lammps-dump");
    } catch (const FormatError& e) {
        msg = e.what();
    }
    EXPECT_NE(msg.find("lj.data"), std::string::npos) << msg;
    EXPECT_NE(msg.find("line 1"), std::string::npos) << msg;
}

TEST(LammpsDumpErrors, EmptyAndMissingFiles) {
    std::string path = scratch("empty.dump");
    write_file(path, "");
    // An empty file is refused (it is no trajectory of 0 frames: a run that wrote nothing).
    EXPECT_THROW(io::open(path, "lammps-dump"), FileError);
    EXPECT_THROW(io::open(scratch("does-not-exist.dump")), FileError);
}

TEST(LammpsDump, SelectionByTime) {
    // lj-atom.dump has ITEM: TIME 20, 22, ..., 30.
    auto r = io::open(data("lj-atom.dump"));
    io::FrameSelection sel;
    sel.time_begin = 21.0;
    sel.time_end = 28.0;
    io::SelectedFrames frames(*r, sel);
    Frame f;
    std::vector<double> times;
    while (frames.next(f))
        times.push_back(*f.time);
    EXPECT_EQ(times, (std::vector<double>{22, 24, 26, 28}));
    // Without times in the file, a time window is an error, not an empty selection.
    auto plain = io::open(data("lj.dump"));
    io::SelectedFrames bad(*plain, sel);
    EXPECT_THROW(bad.next(f), InputError);
}

// The count in parts (threads, ranks under mpirun) gives the index of one scan from the start:
// the same frames, times and places, for any number of parts (more parts than frames too), on
// LAMMPS's own files and on the shapes scripts make (blank lines between frames, CRLF, a run cut
// off); where it cannot (an item spelt another way, a frame short of an atom) it says so, and
// the count from the start is what the reader gives.
TEST(LammpsDump, CountInPartsGivesTheIndexOfOneScan) {
    const std::string lj = slurp(data("lj.dump"));
    auto with_crlf = [](const std::string& t) {
        std::string out;
        for (char c : t) {
            if (c == '\n') out += '\r';
            out += c;
        }
        return out;
    };
    std::string blank_lines = lj;
    for (std::size_t p = frame_start(blank_lines, 1); p != std::string::npos;
         p = blank_lines.find("ITEM: TIMESTEP", p + 20))
        blank_lines.insert(p, "\n  \n");
    // A bad atom line late in the file: the index is not disturbed (the count skips atom lines),
    // and the error, when the frame is read, names the same line.
    std::string bad_atom = lj;
    const std::size_t bad_line = bad_atom.find('\n', frame_start(bad_atom, 44) + 300) + 1;
    bad_atom.replace(bad_line, bad_atom.find('\n', bad_line) - bad_line, "4 1 0.1 zz 0.2");
    const std::vector<std::pair<std::string, std::string>> files{
        {"lj", lj},
        {"atom", slurp(data("lj-atom.dump"))}, // ITEM: UNITS and ITEM: TIME before the step
        {"triclinic", slurp(data("triclinic.dump"))},
        {"crlf", with_crlf(lj)},
        {"blank", blank_lines},
        {"cut", lj.substr(0, frame_start(lj, 30) + 777)},
        {"cut-header", lj.substr(0, frame_start(lj, 50) + 20)},
        {"bad-atom", bad_atom},
    };
    for (const auto& [name, text] : files) {
        const std::string path = scratch(name + ".dump");
        write_file(path, text);
        auto one = io::open(path);
        const std::size_t n = one->frame_count();
        for (std::size_t parts : {2u, 3u, 5u, 8u, 13u, 64u}) {
            io::ReadOptions o;
            auto r = io::open(path, "", o);
            ASSERT_TRUE(io::count_in_parts(*r, parts)) << name << ", " << parts << " parts";
            ASSERT_EQ(r->frame_count(), n) << name << ", " << parts << " parts";
            for (std::size_t k = 0; k < n; ++k)
                ASSERT_EQ(r->indexed_time(k), one->indexed_time(k)) << name << " frame " << k;
            for (std::size_t k : {std::size_t{0}, n / 3, std::size_t{44}, n - 2, n - 1}) {
                if (k >= n) continue;
                Frame a, b;
                std::string ea, eb;
                try {
                    one->seek(k);
                    one->next(a);
                } catch (const Error& e) {
                    ea = e.what();
                }
                try {
                    r->seek(k);
                    r->next(b);
                } catch (const Error& e) {
                    eb = e.what();
                }
                ASSERT_EQ(ea, eb) << name << " frame " << k;
                EXPECT_EQ(a.step, b.step) << name << " frame " << k;
                EXPECT_EQ(a.positions, b.positions) << name << " frame " << k;
            }
        }
        if (name == "bad-atom") {
            one->seek(44);
            Frame f;
            try {
                one->next(f);
                ADD_FAILURE() << "the bad atom line was read";
            } catch (const FormatError& e) {
                EXPECT_NE(std::string(e.what()).find("zz"), std::string::npos) << e.what();
            }
        }
    }
    // Where the parts do not meet as one scan's frames would, the count is not taken from them,
    // and frame_count() scans from the start (and says what is wrong).
    std::string short_frame = lj; // frame 40 lacks an atom line: the scan stops with an error
    short_frame.erase(frame_start(short_frame, 40) + 400,
                      short_frame.find('\n', frame_start(short_frame, 40) + 400) -
                          (frame_start(short_frame, 40) + 400) + 1);
    for (std::size_t parts : {2u, 3u, 4u, 7u}) {
        const std::string path = scratch("short.dump");
        write_file(path, short_frame);
        auto r = io::open(path);
        EXPECT_FALSE(io::count_in_parts(*r, parts)) << parts << " parts";
        EXPECT_THROW(r->frame_count(), FormatError);
    }
    // An atom line that reads ITEM: TIMESTEP (the count skips atom lines unread; the frame is
    // refused when read), just after the middle byte: the second part's search takes it for a
    // frame, and the first part, reading on, does not meet it. A frame's item spelt another way
    // ("ITEM:  TIMESTEP") is passed by the search, and the part before reads it as one scan would.
    std::size_t odd = 0;
    while (frame_start(lj, static_cast<int>(odd) + 1) <= lj.size() / 2)
        ++odd;
    std::string odd_line = lj;
    const std::size_t at = odd_line.find('\n', lj.size() / 2) + 1;
    ASSERT_GT(at, frame_start(lj, static_cast<int>(odd)) + 400);
    ASSERT_LT(at + 200, frame_start(lj, static_cast<int>(odd) + 1));
    odd_line.replace(at, odd_line.find('\n', at) - at, "ITEM: TIMESTEP");
    std::string odd_item = lj;
    odd_item.replace(frame_start(odd_item, static_cast<int>(odd) + 1), 14, "ITEM:  TIMESTEP");
    for (const auto& [name, text, joins] : std::vector<std::tuple<std::string, std::string, bool>>{
             {"odd-line", odd_line, false}, {"odd-item", odd_item, true}}) {
        const std::string path = scratch(name + ".dump");
        write_file(path, text);
        auto r = io::open(path);
        EXPECT_EQ(io::count_in_parts(*r, 2), joins) << name;
        EXPECT_EQ(r->frame_count(), 51u) << name;
    }
}
