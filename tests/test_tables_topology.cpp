// Time-series tables (xvg, ave/time) and topologies (LAMMPS data, gro, tpr, ndx) on the bundled
// files, whose values are checked against the trajectories of the same run.
#include "helpers.hpp"

#include "io/table.hpp"
#include "io/topology.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace cg;
using test::data;

TEST(Tables, XvgColumnsByLegendMatchTheTrajectory) {
    // gmx traj -ox of atoms 1-3 from lj.trr: columns are "atom 1 X" ... in nm, time in ps.
    auto t = io::read_table(data("lj-coords.xvg"));
    EXPECT_EQ(t.format, "xvg");
    ASSERT_EQ(t.names.size(), 10u);
    ASSERT_EQ(t.rows(), 51u);
    EXPECT_EQ(t.names[0], "Time");
    EXPECT_EQ(t.units[0], "ps");
    EXPECT_EQ(t.units[4], "nm");
    ASSERT_TRUE(t.time_column);
    auto frames = test::read_all(data("lj.trr"));
    const auto& y2 = t.column("atom 2 Y");
    for (std::size_t k = 0; k < frames.size(); ++k) {
        // gmx traj prints with %g (6 significant digits).
        ASSERT_NEAR(y2[k], frames[k].positions[3 * 1 + 1], 5e-6 * std::abs(y2[k]) + 1e-9);
        ASSERT_DOUBLE_EQ(t.column("time")[k], *frames[k].time); // case-insensitive name
    }
    EXPECT_EQ(&t.column("5"), &t.columns[4]); // 1-based column number
    try {
        t.column("atom 2 W");
        FAIL();
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("did you mean 'atom 2 X'"), std::string::npos)
            << e.what();
    }
}

TEST(Tables, AveTimeScalarAndVectorModes) {
    auto p = io::read_table(data("lj-pressure.ave"));
    EXPECT_EQ(p.format, "lammps-ave-time");
    ASSERT_EQ(p.rows(), 2001u); // every step of a 2000-step run
    EXPECT_EQ(p.names,
              (std::vector<std::string>{"TimeStep", "c_press[4]", "c_press[5]", "c_press[6]"}));
    EXPECT_EQ(p.column("TimeStep")[1234], 1234.0);
    EXPECT_DOUBLE_EQ(p.column("c_press[4]")[0], -0.230933); // the file's first row

    auto rdf = io::read_table(data("lj-rdf.ave"));
    ASSERT_EQ(rdf.rows(), 21u);                            // every 100 steps
    ASSERT_EQ(rdf.names.size(), 1u + 20 * 3);              // 20 bins x (r, g, coordination)
    EXPECT_DOUBLE_EQ(rdf.column("c_rdf[1]@1")[0], 0.0625); // bin centre 2.5/20/2
    // g(r) tends to 1 beyond the first shells: the last bin at r = 2.44 sigma.
    EXPECT_NEAR(rdf.column("c_rdf[2]@20")[20], 1.0, 0.3);
}

TEST(Tables, DamagedTablesNameTheLine) {
    std::string text = test::slurp(data("lj-pressure.ave"));
    std::string path = test::scratch("bad.ave");
    std::string bad = text;
    bad.replace(bad.find("\n5 ") + 3, 1, "?");
    test::write_file(path, bad);
    try {
        io::read_table(path);
        FAIL();
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("line 8"), std::string::npos) << e.what();
    }
    test::write_file(path, text.substr(0, text.size() - 5));
    std::vector<std::string> warnings;
    auto t = io::read_table(path, "", [&](const std::string& w) { warnings.push_back(w); });
    EXPECT_EQ(t.rows(), 2000u);
    ASSERT_EQ(warnings.size(), 1u);
    EXPECT_NE(warnings[0].find("cut off"), std::string::npos);
}

TEST(Tables, CsvWithAHeaderRow) {
    // cg simulate's thermo table: names from the header, step and time columns found, a bad
    // value named by line, a cut-off last row dropped with a warning.
    const std::string path = test::scratch("thermo.csv");
    test::write_file(path,
                     "# a comment\nstep,time,Pxy,Gxy\n0,0,1.5,0\n1,0.5,-2,0.25\n2,1,3e-1,1\n");
    auto t = io::read_table(path);
    EXPECT_EQ(t.format, "csv");
    ASSERT_EQ(t.rows(), 3u);
    EXPECT_EQ(t.column("Gxy")[1], 0.25);
    EXPECT_EQ(t.column("pxy")[2], 0.3);
    ASSERT_TRUE(t.time_column && t.step_column);
    EXPECT_EQ(t.columns[*t.time_column][2], 1.0);
    EXPECT_TRUE(io::is_table(path));
    test::write_file(path, "step,time\n0,0\n1,x\n");
    try {
        io::read_table(path);
        FAIL();
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("line 3"), std::string::npos) << e.what();
    }
    test::write_file(path, "step,time\n0,0\n1,0.5\n2,");
    std::vector<std::string> warnings;
    t = io::read_table(path, "", [&](const std::string& w) { warnings.push_back(w); });
    EXPECT_EQ(t.rows(), 2u);
    EXPECT_EQ(warnings.size(), 1u);
}

TEST(Topology, LammpsDataFile) {
    auto t = io::read_topology(data("lj.data"));
    EXPECT_EQ(t.format, "lammps-data");
    ASSERT_EQ(t.natoms, 256u);
    ASSERT_EQ(t.masses.size(), 256u);
    EXPECT_EQ(t.masses[17], 1.0);
    EXPECT_EQ(t.ids.front(), 1);
    EXPECT_EQ(t.ids.back(), 256);
    ASSERT_TRUE(t.box);
    EXPECT_DOUBLE_EQ(t.box->matrix[0], 6.718384765530029);

    // A full-style file written by hand: molecules and charges, atoms out of order, image flags.
    std::string path = test::scratch("full.data");
    test::write_file(
        path, "hand-made\n\n3 atoms\n2 atom types\n0 10 xlo xhi\n0 10 ylo yhi\n0 10 zlo zhi\n\n"
              "Masses\n\n1 12.011\n2 1.008\n\nAtoms # full\n\n"
              "2 1 2 0.4 1.0 2.0 3.0 0 0 1\n1 1 1 -0.8 0.5 0.5 0.5\n3 2 2 0.4 4 4 4\n");
    t = io::read_topology(path);
    EXPECT_EQ(t.molecules, (std::vector<std::int64_t>{1, 1, 2}));
    EXPECT_EQ(t.charges, (std::vector<double>{-0.8, 0.4, 0.4}));
    EXPECT_EQ(t.masses, (std::vector<double>{12.011, 1.008, 1.008}));

    test::write_file(path, "x\n\n2 atoms\n\nAtoms # full\n\n1 1 1 0.0 1 2\n2 1 1 0 1 2 3\n");
    try {
        io::read_topology(path);
        FAIL();
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("line 7"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("atom style full"), std::string::npos) << e.what();
    }
}

TEST(Topology, GroTprAndIndex) {
    auto gro = io::read_topology(data("lj.gro"));
    EXPECT_EQ(gro.natoms, 256u);
    EXPECT_EQ(gro.residues[0], "LJ");
    EXPECT_EQ(gro.names[255], "LJ");

    auto tpr = io::read_topology(data("lj.tpr"));
    EXPECT_EQ(tpr.format, "tpr");
    ASSERT_EQ(tpr.natoms, 256u);
    EXPECT_EQ(tpr.masses[100], 1.0);
    EXPECT_EQ(tpr.molecules[100], 101); // one molecule per atom in lj.top
    EXPECT_EQ(tpr.names[0], "LJ");

    std::string bad = test::scratch("bad.tpr");
    test::write_file(bad, "this is not a tpr file at all");
    EXPECT_THROW(io::read_topology(bad), FormatError);
    // A damaged .tpr that libgromacs rejects (it would end the process): cg gets an error.
    test::write_file(bad, test::slurp(data("lj.tpr")).substr(0, 200));
    try {
        io::read_topology(bad);
        FAIL();
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("libgromacs cannot read"), std::string::npos)
            << e.what();
    }

    auto groups = io::read_index(data("lj.ndx"));
    ASSERT_EQ(groups.size(), 2u);
    EXPECT_EQ(io::find_group(groups, "pair", "lj.ndx").atoms, (std::vector<std::int64_t>{10, 200}));
    EXPECT_THROW(io::find_group(groups, "pairs", "lj.ndx"), InputError);
}
