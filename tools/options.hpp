// Options several subcommands share: how to open the input and which frames to visit.
#pragma once

#include "command.hpp"

#include "io/reader.hpp"

#include <memory>

namespace cg::cli {

struct InputOptions {
    std::string format;
    double timestep = 0;
    io::FrameSelection selection;
    std::size_t begin = 0, end = 0;
    double time_begin = 0, time_end = 0;

    /// Declares --format, --timestep, --begin, --end, --stride, --time-begin, --time-end.
    void add_to(CLI::App& app);
    /// Opens `path` with these options, warnings going to the CLI.
    std::unique_ptr<io::Reader> open(const std::string& path, const Common& common) const;
    io::FrameSelection frames(const CLI::App& app) const;
};

} // namespace cg::cli
