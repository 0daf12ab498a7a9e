// Shared test helpers: paths to the bundled data and scratch files.
#pragma once

#include "io/reader.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace cg::test {

inline std::string data(const std::string& name) {
    return std::string(CG_DATA_DIR) + "/" + name;
}

/// A scratch file path under the build tree, in a folder of the running test's own (ctest runs
/// tests as parallel processes: two tests writing one file raced).
inline std::string scratch(const std::string& name) {
    std::string dir = CG_TEST_TMP;
    if (const auto* t = ::testing::UnitTest::GetInstance()->current_test_info())
        dir += std::string("/") + t->test_suite_name() + "." + t->name();
    std::filesystem::create_directories(dir);
    return dir + "/" + name;
}

inline std::string slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
}

inline void write_file(const std::string& path, const std::string& text) {
    std::ofstream(path, std::ios::binary) << text;
}

/// Reads every frame, collecting warnings.
inline std::vector<Frame> read_all(const std::string& path,
                                   std::vector<std::string>* warnings = nullptr,
                                   const std::string& format = {}) {
    io::ReadOptions o;
    if (warnings) o.warn = [warnings](const std::string& w) { warnings->push_back(w); };
    auto r = io::open(path, format, o);
    std::vector<Frame> frames;
    Frame f;
    while (r->next(f))
        frames.push_back(f);
    return frames;
}

} // namespace cg::test
