#include "command.hpp"

#include "core/error.hpp"

#include <fmt/format.h>
#include <gsl/gsl_errno.h>

#include <cstdio>
#include <exception>

namespace cg::cli {
void warn(const Common& common, const std::string& message) {
    if (!common.quiet) fmt::print(stderr, "cg: warning: {}\n", message);
}
} // namespace cg::cli

int main(int argc, char** argv) {
    using namespace cg::cli;
    // GSL's default handler aborts; cg checks the status of every GSL call it makes instead.
    gsl_set_error_handler_off();
    CLI::App app{"cg: coarse-graining from molecular-dynamics trajectories", "cg"};
    app.require_subcommand(1);
    app.set_version_flag("--version", CG_VERSION);
    Common common;
    std::function<int()> run;
    for (const auto& c : commands()) {
        CLI::App* sub = app.add_subcommand(c.name, c.summary);
        sub->add_flag("--json", common.json, "Print one JSON document on standard output");
        sub->add_flag("-q,--quiet", common.quiet, "No progress line and no warnings");
        if (c.writes_results) {
            sub->add_flag("--all-rows", common.full_tables,
                          "Print every row of long tables on the terminal (else the first and "
                          "last rows)");
            sub->add_flag("--plot", common.plot,
                          "Also draw the results as PNG and SVG next to the -o files (gnuplot)");
        }
        auto runner = c.setup(*sub, common);
        sub->callback([&run, runner] { run = runner; });
    }
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        // One line and exit 1 like every other input error (CLI11's own codes are 100+).
        fmt::print(stderr, "cg: error: {} ({} --help lists the options)\n", e.what(),
                   app.get_subcommands().empty()
                       ? std::string("cg")
                       : "cg " + app.get_subcommands().front()->get_name());
        return 1;
    }
    try {
        return run ? run() : 0;
    } catch (const cg::Error& e) {
        fmt::print(stderr, "cg: error: {}\n", e.what());
        return 1;
    } catch (const std::exception& e) {
        fmt::print(stderr, "cg: error: {}\n", e.what());
        return 2;
    }
}
