// cg plot RESULTS.h5: draws the results of an earlier run (cg analyze, gk, omega, ...) as PNG
// and SVG, from the HDF5 file its -o wrote.
#include "command.hpp"
#include "options.hpp"

#include "results/plot.hpp"
#include "results/writers.hpp"

#include <fmt/format.h>

#include <filesystem>

#include <iostream>

namespace cg::cli {

Command plot_command() {
    struct Options {
        std::string file, output;
        std::vector<std::string> formats{"png", "svg"};
    };
    return {"plot",
            "Draw the results of an earlier run (its PREFIX.h5) as PNG and SVG with gnuplot",
            [](CLI::App& app, const Common& common) {
                auto o = std::make_shared<Options>();
                app.add_option("results", o->file, "Results file (PREFIX.h5, from -o)")
                    ->required()
                    ->check(CLI::ExistingFile);
                app.add_option("-o,--output", o->output,
                               "Prefix of the plots (default: the results file without .h5)");
                app.add_option("--format", o->formats, "png, svg or both")
                    ->check(CLI::IsMember({"png", "svg"}))
                    ->delimiter(',');
                return [o, &common]() -> int {
                    auto results = results::read_hdf5(o->file);
                    std::string prefix = o->output;
                    if (prefix.empty()) {
                        prefix = o->file;
                        if (prefix.size() > 3 && prefix.substr(prefix.size() - 3) == ".h5")
                            prefix.resize(prefix.size() - 3);
                    }
                    if (const auto dir = std::filesystem::path(prefix).parent_path(); !dir.empty())
                        std::filesystem::create_directories(dir);
                    results::PlotOptions po;
                    po.formats = o->formats;
                    auto files = results::plot(results, prefix, po);
                    if (common.json) {
                        std::cout << nlohmann::json{{"results", o->file}, {"files", files}}.dump(1)
                                  << "\n";
                    } else {
                        if (files.empty()) fmt::print("{}: no result has a plot\n", o->file);
                        for (const auto& f : files)
                            fmt::print("wrote {}\n", f);
                    }
                    return 0;
                };
            },
            false};
}

} // namespace cg::cli
