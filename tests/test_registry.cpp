#include "helpers.hpp"

#include "io/lammps_run.hpp"
#include "io/mapped_file.hpp"
#include "io/registry.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

using namespace cg;

TEST(Registry, RejectsDuplicatesAndSuggestsNames) {
    io::FormatRegistry r;
    r.add({"alpha", {"a"}, "", nullptr, nullptr});
    EXPECT_THROW(r.add({"alpha", {"b"}, "", nullptr, nullptr}), std::logic_error);
    EXPECT_THROW(r.add({"beta", {"a"}, "", nullptr, nullptr}), std::logic_error);
    EXPECT_EQ(io::formats().nearest("lamps-dump"), "lammps-dump");
    try {
        io::open(test::data("lj.dump"), "lamps-dump");
        FAIL();
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("did you mean 'lammps-dump'"), std::string::npos);
    }
}

TEST(Registry, GuessesFromContentBeforeName) {
    // A dump under a foreign extension is still recognised by its first line.
    std::string path = test::scratch("renamed.xyz123");
    test::write_file(path, test::slurp(test::data("lj-atom.dump")));
    EXPECT_EQ(io::formats().guess(path)->name, "lammps-dump");
}

// The in-situ reader's view of a LAMMPS input: commands as LAMMPS would read them.
TEST(LammpsInput, JoinsContinuationsDropsCommentsAndExpandsIncludes) {
    const std::string inc = test::scratch("lmp-include.lmp");
    test::write_file(inc, "pair_style lj/cut 2.5 # the cut\nrun 10 upto\n");
    const std::string path = test::scratch("lmp-main.lmp");
    test::write_file(path, "# a comment line\nunits lj\n\nprint \"a # not a comment\"\n"
                           "fix 1 all &\n   nve\ninclude " +
                               inc +
                               "\nprint \"\"\"\nrun 5\n\"\"\"\nrun 20 start 0 stop 100 pre no\n"
                               "quit\nrun 30\n");
    const auto c = io::read_lammps_input(path);
    ASSERT_EQ(c.size(), 8u);
    EXPECT_EQ(c[0].word, "units");
    EXPECT_EQ(c[0].line, 2u);
    EXPECT_EQ(c[1].text, "print \"a # not a comment\"");
    EXPECT_EQ(c[2].word, "fix");
    EXPECT_EQ(c[2].line, 5u); // a continued command is named by its first line
    EXPECT_NE(c[2].text.find("nve"), std::string::npos);
    EXPECT_EQ(c[3].file, inc);
    EXPECT_EQ(c[3].text, "pair_style lj/cut 2.5 ");
    EXPECT_EQ(c[4].word, "run");
    EXPECT_EQ(c[4].line, 2u);
    EXPECT_EQ(c[5].word, "print"); // a run inside a """ block is the print's text
    EXPECT_EQ(c[6].word, "run");
    EXPECT_EQ(c[6].line, 11u);
    EXPECT_EQ(c[7].word, "quit"); // nothing after quit
}

TEST(LammpsInput, TakesHaltsThatStopLammpsAndTimeoutsThatAreOff) {
    const std::string path = test::scratch("lmp-taken.lmp");
    test::write_file(path, "fix a all halt 10 bondmax > 1.5\nfix b all halt 10 v_s > 1 error hard\n"
                           "timer timeout off\ntimer timeout UNLIMITED\ntimer full\nrun 10\n");
    EXPECT_EQ(io::read_lammps_input(path).size(), 6u);
}

TEST(LammpsInput, RefusesWhatCannotRunPieceByPiece) {
    auto refused = [](const std::string& text, const std::string& says) {
        const std::string path = test::scratch("lmp-refused.lmp");
        test::write_file(path, text);
        try {
            io::read_lammps_input(path);
            ADD_FAILURE() << text << ": not refused";
        } catch (const Error& e) {
            EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
        }
    };
    refused("units lj\nlabel a\nrun 1\njump SELF a\n", "lmp-refused.lmp:4");
    refused("run 100 every 10 \"print x\"\n", "no `every`");
    refused("run\n", "needs a number of steps");
    refused("run 10 start\n", "needs a value");
    refused("include ${file}\n", "no variable in it");
    refused("include /nonexistent/part.lmp\n", "lmp-refused.lmp:1");
    refused("if \"${a} > 1\" then \"run 10\"\n", "a run inside `if`");
    refused("if \"${a} > 1\" then \"include more.lmp\"\n", "an include inside `if`");
    refused("fix h all halt 10 v_s >= 5 message no error continue\n", "error continue");
    refused("if \"1 > 0\" then 'fix h all halt 10 v_s >= 5 error soft'\n", "error soft");
    refused("fix h all halt 10 v_s >= 5 error ${e}\n", "error ${e}");
    refused("timer full timeout 0:10:00\n", "timer timeout of 0:10:00");
    refused("print \"\"\"\nnever closed\n", "not closed");
    EXPECT_THROW(io::read_lammps_input(test::scratch("no-such-input.lmp")), FileError);
}

// A mapped file cut shorter between two checks: reading a page past its new end raises SIGBUS,
// which cg turns into an error that names the file and exit status 1 (it died without a word).
TEST(MappedFileDeathTest, ACutFileIsNamedNotABusError) {
    const std::string path = test::scratch("cut-while-read.bin");
    {
        std::ofstream f(path, std::ios::binary);
        f << std::string(1 << 20, 'x');
    }
    EXPECT_EXIT(
        {
            io::MappedFile m(path);
            std::filesystem::resize_file(path, 4096);
            volatile char c = m.data()[(1 << 20) - 1];
            (void)c;
        },
        ::testing::ExitedWithCode(1),
        "cut-while-read.bin: the file became shorter while cg read it");
}
