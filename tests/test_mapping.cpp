// Mapping frames to CG variables: one hand-checkable frame per kind, unwrapping, and tables.
#include "helpers.hpp"

#include "io/table.hpp"
#include "mapping/variables.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace cg;

namespace {

// Two frames, box 10, 4 atoms: molecule 1 = atoms 1 (mass 1) and 2 (mass 3) straddling the x
// boundary; molecule 2 = atoms 3, 4. Frame 2: atom 1 crossed the boundary (image flag -1 -> 0).
const char* dump = R"(ITEM: TIMESTEP
0
ITEM: NUMBER OF ATOMS
4
ITEM: BOX BOUNDS pp pp pp
0 10
0 10
0 10
ITEM: ATOMS id mol mass x y z vx vy vz ix iy iz
2 1 3 0.5 5 5 1 0 0 0 0 0
1 1 1 9.5 5 5 -1 2 0 -1 0 0
3 2 1 2 2 2 0 0 1 0 0 0
4 2 1 2 2 6 0 0 -1 0 0 0
ITEM: TIMESTEP
10
ITEM: NUMBER OF ATOMS
4
ITEM: BOX BOUNDS pp pp pp
0 10
0 10
0 10
ITEM: ATOMS id mol mass x y z vx vy vz ix iy iz
1 1 1 0.2 5 5 -1 2 0 0 0 0
2 1 3 0.6 5 5 1 0 0 0 0 0
3 2 1 2 2 2.5 0 0 1 0 0 0
4 2 1 2 2 5.5 0 0 -1 0 0 0
)";

std::string make_dump() {
    std::string path = test::scratch("mapping.dump");
    test::write_file(path, dump);
    return path;
}

mapping::Series map(const mapping::VariableSpec& spec) {
    auto r = io::open(make_dump());
    return mapping::map_trajectory(*r, {}, spec);
}

} // namespace

TEST(Mapping, PositionsUnwrappedByImagesWithVelocities) {
    mapping::VariableSpec spec;
    spec.select = "id 1";
    spec.components = "xy";
    auto s = map(spec);
    ASSERT_EQ(s.frames, 2u);
    ASSERT_EQ(s.dim, 2u);
    EXPECT_DOUBLE_EQ(s.at(0, 0, 0), -0.5); // 9.5 - 10
    EXPECT_DOUBLE_EQ(s.at(1, 0, 0), 0.2);
    EXPECT_DOUBLE_EQ(s.rate_at(0, 0, 1), 2.0);
    EXPECT_EQ(s.unwrapping, "image flags");
    EXPECT_EQ(s.xdot_route, "exact (velocities)");
    // The same by continuity: 9.5 -> 0.2 is a step of +0.7 through the boundary.
    spec.unwrap = "continuity";
    auto c = map(spec);
    EXPECT_DOUBLE_EQ(c.at(0, 0, 0), 9.5);
    EXPECT_NEAR(c.at(1, 0, 0), 10.2, 1e-12);
    spec.unwrap = "none";
    EXPECT_DOUBLE_EQ(map(spec).at(1, 0, 0), 0.2);
}

TEST(Mapping, CentreOfMassOfEachMolecule) {
    mapping::VariableSpec spec;
    spec.kind = "com";
    spec.per_molecule = true;
    spec.components = "xz";
    auto s = map(spec);
    ASSERT_EQ(s.replicas, 2u);
    // Molecule 1 at frame 0: (1 * -0.5 + 3 * 0.5) / 4 = 0.25, velocity (1 * -1 + 3 * 1) / 4 = 0.5.
    EXPECT_DOUBLE_EQ(s.at(0, 0, 0), 0.25);
    EXPECT_DOUBLE_EQ(s.rate_at(0, 0, 0), 0.5);
    // Molecule 2: z = (2 + 6) / 2 = 4, vz = 0.
    EXPECT_DOUBLE_EQ(s.at(0, 1, 1), 4.0);
    EXPECT_DOUBLE_EQ(s.rate_at(0, 1, 1), 0.0);
    EXPECT_DOUBLE_EQ(s.at(1, 0, 0), (0.2 + 3 * 0.6) / 4);
}

TEST(Mapping, DistanceAndItsRate) {
    mapping::VariableSpec spec;
    spec.kind = "distance";
    spec.select = "id 3";
    spec.select_b = "id 4";
    auto s = map(spec);
    EXPECT_DOUBLE_EQ(s.at(0, 0, 0), 4.0);
    EXPECT_DOUBLE_EQ(s.at(1, 0, 0), 3.0);
    // e = +z, dv = vB - vA = -2: the distance shrinks at rate 2.
    EXPECT_DOUBLE_EQ(s.rate_at(0, 0, 0), -2.0);
    // Across the boundary: atoms 1 and 2 are 1.0 apart through it (minimum image), not 9.
    spec.select = "id 1";
    spec.select_b = "id 2";
    spec.unwrap = "none";
    EXPECT_DOUBLE_EQ(map(spec).at(0, 0, 0), 1.0);
}

TEST(Mapping, SelectionErrorsNameTheProblem) {
    mapping::VariableSpec spec;
    spec.select = "type 7";
    try {
        map(spec);
        FAIL();
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("no atom types"), std::string::npos) << e.what();
    }
    spec.select = "id 99";
    EXPECT_THROW(map(spec), InputError);
    spec.select = "mol 1";
    spec.kind = "com";
    auto s = map(spec); // masses come from the dump's mass column
    EXPECT_DOUBLE_EQ(s.at(0, 0, 0), 0.25);
}

TEST(Mapping, TableColumnsAndFiniteDifferences) {
    auto t = io::read_table(test::data("lj-pressure.ave"));
    auto s = mapping::map_columns(t, {"c_press[4]", "c_press[5]"}, true, 0.005);
    ASSERT_EQ(s.dim, 2u);
    ASSERT_EQ(s.frames, 2001u);
    ASSERT_TRUE(s.dt);
    EXPECT_DOUBLE_EQ(*s.dt, 0.005);
    double expect = (t.column("c_press[4]")[11] - t.column("c_press[4]")[9]) / 0.01;
    EXPECT_NEAR(s.rate_at(10, 0, 0), expect, 1e-9);
    EXPECT_NE(s.xdot_route.find("finite difference"), std::string::npos);
    // NaN in a column names its row.
    std::string path = test::scratch("nan.ave");
    std::string text = test::slurp(test::data("lj-pressure.ave"));
    text.replace(text.find("\n7 ") + 3, 9, "nan      ");
    test::write_file(path, text);
    try {
        mapping::map_columns(io::read_table(path), {"c_press[4]"}, false);
        FAIL();
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("row 8"), std::string::npos) << e.what();
    }
}
