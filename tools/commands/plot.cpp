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
        std::vector<std::string> files, labels;
        std::string output;
        std::vector<std::string> formats{"png", "svg"};
    };
    return {
        "plot",
        "Draw the results of an earlier run (its PREFIX.h5) as PNG and SVG with gnuplot; "
        "several runs' results drawn together (the MD against its model)",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            app.add_option("results", o->files,
                           "Results file (PREFIX.h5, from -o); with several, their F(x), "
                           "D(x), rho(t) and drift drawn together")
                ->required()
                ->check(CLI::ExistingFile);
            app.add_option("-o,--output", o->output,
                           "Prefix of the plots (default: the first results file without "
                           ".h5)");
            app.add_option("--labels", o->labels,
                           "Comma-separated names of the runs in the legend (default: the "
                           "files' names)")
                ->delimiter(',');
            app.add_option("--format", o->formats, "png, svg or both")
                ->check(CLI::IsMember({"png", "svg"}))
                ->delimiter(',');
            return [o, &common]() -> int {
                auto stem = [](std::string f) {
                    if (f.size() > 3 && f.substr(f.size() - 3) == ".h5") f.resize(f.size() - 3);
                    return f;
                };
                if (!o->labels.empty() && o->labels.size() != o->files.size())
                    throw InputError(fmt::format("--labels: {} names for {} results files",
                                                 o->labels.size(), o->files.size()));
                std::string prefix = o->output.empty() ? stem(o->files.front()) : o->output;
                if (const auto dir = std::filesystem::path(prefix).parent_path(); !dir.empty())
                    std::filesystem::create_directories(dir);
                results::PlotOptions po;
                po.formats = o->formats;
                std::vector<std::string> files;
                if (o->files.size() == 1) {
                    if (!o->labels.empty())
                        warn(common, "--labels names the runs of several results files; with "
                                     "one it is not used");
                    files = results::plot(results::read_hdf5(o->files.front()), prefix, po);
                } else {
                    std::vector<results::Run> runs;
                    for (std::size_t k = 0; k < o->files.size(); ++k)
                        runs.push_back(
                            {o->labels.empty()
                                 ? std::filesystem::path(stem(o->files[k])).filename().string()
                                 : o->labels[k],
                             results::read_hdf5(o->files[k])});
                    files = results::plot_compare(runs, prefix, po);
                    if (files.empty())
                        throw InputError("no quantity is in two of these results files (F, D, "
                                         "rho or the drift of a 1-D X): nothing to draw together");
                }
                const std::string what = o->files.front() + ": no result has a plot";
                if (common.json) {
                    std::cout << nlohmann::json{{"results", o->files.size() == 1
                                                                ? nlohmann::json(o->files.front())
                                                                : nlohmann::json(o->files)},
                                                {"files", files}}
                                     .dump(1)
                              << "\n";
                } else {
                    if (files.empty()) fmt::print("{}\n", what);
                    for (const auto& f : files)
                        fmt::print("wrote {}\n", f);
                }
                return 0;
            };
        },
        false};
}

} // namespace cg::cli
