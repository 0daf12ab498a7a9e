// The seam of the command line: each `cg` subcommand is one Command and one line in commands.cpp.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <string>
#include <vector>

namespace cg::cli {

/// Options every subcommand shares.
struct Common {
    bool json = false;        ///< print one JSON document on stdout
    bool quiet = false;       ///< no progress, no warnings on stderr
    bool plot = false;        ///< also draw the results (PNG and SVG, with -o)
    bool full_tables = false; ///< print every row of long tables as text
};

struct Command {
    const char* name;
    const char* summary;
    /// Declares the subcommand's options on `app`; returns the function that runs it (exit code).
    std::function<std::function<int()>(CLI::App& app, const Common& common)> setup;
    bool writes_results = true; ///< takes --plot (results go through report())
};

/// Every subcommand, in the order `cg --help` lists them.
const std::vector<Command>& commands();

/// Prints a warning on stderr unless --quiet.
void warn(const Common& common, const std::string& message);

} // namespace cg::cli
