// Round trips of cg's own writers (issue 16): results through HDF5 (read_hdf5 gives back every
// column, label, scalar, info and warning, NaN included) and JSON (NaN as null), and frames
// through the H5MD writer and reader (positions, velocities, forces, images, ids, box, step,
// time, units, a 2-D file).
#include "core/error.hpp"
#include "core/frame.hpp"
#include "io/h5md.hpp"
#include "io/reader.hpp"
#include "results/writers.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <string>

using namespace cg;

namespace {

std::string scratch(const std::string& name) {
    const std::filesystem::path dir = std::filesystem::path(CG_TEST_TMP) / "writers";
    std::filesystem::create_directories(dir);
    return (dir / name).string();
}

results::Result sample(const std::string& kind) {
    results::Result r;
    r.kind = kind;
    r.variable = "position x of 'all'";
    r.add_column("x", {0.5, 1.5, 2.5});
    r.add_column("density", {0.1, std::numeric_limits<double>::quiet_NaN(), 0.3});
    r.add_column("density_error", {0.01, 0.02, std::numeric_limits<double>::infinity()});
    r.labels.emplace_back("flag", std::vector<std::string>{"ok", "empty", "under-sampled"});
    r.scalars.emplace_back("tau_int_frames", 3.25);
    r.scalars.emplace_back("missing", std::numeric_limits<double>::quiet_NaN());
    r.info.emplace_back("binning", "dense");
    r.warnings.push_back("a warning with \"quotes\" and unicode: Ω");
    return r;
}

} // namespace

TEST(Writers, ResultsSurviveHdf5) {
    const auto a = sample("histogram"), b = sample("drift");
    results::Provenance p;
    p.command = "omega";
    p.options = nlohmann::json{{"--bins", "3"}};
    const std::string path = scratch("round.h5");
    results::write_hdf5({a, b}, p, path);
    const auto back = results::read_hdf5(path);
    ASSERT_EQ(back.size(), 2u);
    for (std::size_t k = 0; k < 2; ++k) {
        const auto& want = k ? b : a;
        const auto& got = back[k];
        EXPECT_EQ(got.kind, want.kind);
        EXPECT_EQ(got.variable, want.variable);
        ASSERT_EQ(got.columns.size(), want.columns.size());
        for (std::size_t c = 0; c < want.columns.size(); ++c) {
            EXPECT_EQ(got.columns[c].first, want.columns[c].first) << "column order";
            for (std::size_t i = 0; i < 3; ++i) {
                const double u = want.columns[c].second[i], v = got.columns[c].second[i];
                if (std::isnan(u))
                    EXPECT_TRUE(std::isnan(v));
                else
                    EXPECT_EQ(u, v);
            }
        }
        EXPECT_EQ(got.label("flag"), want.label("flag"));
        EXPECT_EQ(got.scalar("tau_int_frames"), 3.25);
        EXPECT_TRUE(std::isnan(got.scalar("missing")));
        EXPECT_EQ(got.note("binning"), "dense");
        EXPECT_EQ(got.warnings, want.warnings);
    }
}

TEST(Writers, JsonWritesNanAsNull) {
    const auto j = results::to_json(sample("histogram"));
    EXPECT_TRUE(j["columns"]["density"][1].is_null());
    EXPECT_TRUE(j["scalars"]["missing"].is_null());
    EXPECT_EQ(j["columns"]["flag"][2], "under-sampled");
    EXPECT_EQ(j["info"]["binning"], "dense");
    // The text parses back as JSON.
    EXPECT_NO_THROW(nlohmann::json::parse(j.dump()));
}

TEST(Writers, ReadingWhatIsNotAResultsFileIsAnError) {
    const std::string path = scratch("not-results.h5");
    {
        io::H5mdWriter w(path);
        Frame f;
        f.natoms = 1, f.ids = {1}, f.positions = {0, 0, 0}, f.box = Box::orthogonal(1, 1, 1);
        f.step = 0, f.time = 0.0;
        w.write(f);
    }
    EXPECT_THROW(results::read_hdf5(path), Error);
    EXPECT_THROW(results::read_hdf5(scratch("absent.h5")), Error);
}

TEST(Writers, FramesSurviveH5md) {
    const std::string path = scratch("round.h5md");
    io::H5mdWriteOptions o;
    o.length_unit = "nm", o.time_unit = "ps";
    std::vector<Frame> frames(3);
    for (std::size_t k = 0; k < frames.size(); ++k) {
        Frame& f = frames[k];
        f.natoms = 4;
        f.step = static_cast<std::int64_t>(10 * k);
        f.time = 0.02 * static_cast<double>(k);
        f.ids = {1, 2, 3, 4};
        f.types = {1, 1, 2, 2};
        f.box = Box::orthogonal(3, 4, 5 + 0.1 * static_cast<double>(k));
        for (std::size_t i = 0; i < 12; ++i) {
            f.positions.push_back(0.1 * static_cast<double>(i + k));
            f.velocities.push_back(-0.2 * static_cast<double>(i));
            f.forces.push_back(1e-3 * static_cast<double>(i * i));
            f.images.push_back(static_cast<std::int32_t>(i % 3) - 1);
        }
    }
    {
        io::H5mdWriter w(path, o);
        for (const auto& f : frames)
            w.write(f);
    }
    auto r = io::open(path);
    ASSERT_EQ(r->frame_count(), 3u);
    EXPECT_EQ(r->info().length_unit, "nm");
    EXPECT_EQ(r->info().time_unit, "ps");
    Frame g;
    for (const auto& f : frames) {
        ASSERT_TRUE(r->next(g));
        EXPECT_EQ(g.step, f.step);
        ASSERT_TRUE(g.time.has_value());
        EXPECT_DOUBLE_EQ(*g.time, *f.time);
        EXPECT_EQ(g.ids, f.ids);
        EXPECT_EQ(g.positions, f.positions);
        EXPECT_EQ(g.velocities, f.velocities);
        EXPECT_EQ(g.forces, f.forces);
        EXPECT_EQ(g.images, f.images);
        ASSERT_TRUE(g.box.has_value());
        EXPECT_EQ(g.box->matrix, f.box->matrix);
    }
    EXPECT_FALSE(r->next(g));
    // A frame with other fields than the first is refused.
    io::H5mdWriter w(scratch("mixed.h5md"));
    w.write(frames[0]);
    Frame h = frames[1];
    h.velocities.clear();
    EXPECT_THROW(w.write(h), InputError);
}

TEST(Writers, TwoDimensionalH5mdKeepsXAndY) {
    const std::string path = scratch("flat.h5md");
    io::H5mdWriteOptions o;
    o.dimension = 2;
    Frame f;
    f.natoms = 2, f.step = 0, f.time = 0.0, f.ids = {1, 2};
    f.positions = {0.5, 1.5, 0.0, 2.5, 3.5, 0.0};
    f.box = Box::orthogonal(4, 4, 1);
    {
        io::H5mdWriter w(path, o);
        w.write(f);
    }
    auto r = io::open(path);
    Frame g;
    ASSERT_TRUE(r->next(g));
    EXPECT_DOUBLE_EQ(g.positions[0], 0.5);
    EXPECT_DOUBLE_EQ(g.positions[1], 1.5);
    EXPECT_DOUBLE_EQ(g.positions[3], 2.5);
    EXPECT_DOUBLE_EQ(g.positions[4], 3.5);
    EXPECT_DOUBLE_EQ(g.positions[2], 0.0);
}
