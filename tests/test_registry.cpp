#include "helpers.hpp"

#include "io/registry.hpp"

#include <gtest/gtest.h>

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
