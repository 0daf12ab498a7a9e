#include "cli.hpp"

#include "command.hpp"
#include "core/error.hpp"
#include "core/strings.hpp"
#include "options.hpp"
#include "parallel.hpp"

#include "estimators/descriptor.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <exception>
#include <thread>

namespace cg::cli {

namespace {
WarningSink warning_sink;
ProgressSink the_progress_sink;
} // namespace

ProgressSink set_progress_sink(ProgressSink sink) {
    std::swap(sink, the_progress_sink);
    return sink;
}
const ProgressSink& progress_sink() {
    return the_progress_sink;
}

WarningSink set_warning_sink(WarningSink sink) {
    std::swap(sink, warning_sink);
    return sink;
}

void warn(const Common& common, const std::string& message) {
    if (common.quiet) return;
    if (warning_sink)
        warning_sink(message);
    else
        fmt::print(stderr, "cg: warning: {}\n", message);
}

namespace {

// The application with every subcommand declared; `run` receives the chosen one's runner.
struct Application {
    CLI::App app{"cg: coarse-graining from molecular-dynamics trajectories", "cg"};
    Common common;
    std::function<int()> run;
    Application() {
        forget_option_specs();
        app.require_subcommand(1);
        app.set_version_flag("--version", CG_VERSION);
        for (const auto& c : commands()) {
            CLI::App* sub = app.add_subcommand(c.name, c.summary);
            sub->add_flag("--json", common.json, "Print one JSON document on standard output");
            sub->add_flag("-q,--quiet", common.quiet, "No progress line and no warnings");
            if (c.writes_results) {
                sub->add_flag("--all-rows", common.full_tables,
                              "Print every row of long tables on the terminal (else the first "
                              "and last rows)");
                sub->add_flag("--plot", common.plot,
                              "Also draw the results as PNG and SVG next to the -o files "
                              "(gnuplot)");
            }
            auto runner = c.setup(*sub, common);
            sub->callback([this, runner] { run = runner; });
        }
    }
    std::string subcommand() const {
        return app.get_subcommands().empty() ? std::string("cg")
                                             : "cg " + app.get_subcommands().front()->get_name();
    }
};

} // namespace

namespace {
double error_delay = 0;
void say_error(const std::string& message) {
    if (error_delay > 0) std::this_thread::sleep_for(std::chrono::duration<double>(error_delay));
    fmt::print(stderr, "cg: error: {}\n", message);
}
} // namespace

void set_error_delay(double seconds) {
    error_delay = seconds;
}

int run(const std::vector<std::string>& args, bool print) {
    Application a;
    // An unknown first word is a wrong subcommand (CLI11 would say one is required).
    const bool known = std::any_of(commands().begin(), commands().end(), [&](const Command& c) {
        return !args.empty() && args.front() == c.name;
    });
    if (!args.empty() && !args.front().empty() && args.front()[0] != '-' && !known) {
        const std::string message =
            fmt::format("cg has no subcommand '{}' (cg --help lists them)", args.front());
        if (!print) throw InputError(message);
        fmt::print(stderr, "cg: error: {}\n", message);
        return 1;
    }
    std::vector<std::string> reversed(args.rbegin(), args.rend()); // CLI11 takes them reversed
    try {
        a.app.parse(reversed);
    } catch (const CLI::CallForHelp& e) {
        if (print) return a.app.exit(e);
        throw InputError(a.app.get_subcommands().empty() ? a.app.help()
                                                         : a.app.get_subcommands().front()->help());
    } catch (const CLI::CallForAllHelp& e) {
        if (print) return a.app.exit(e);
        throw InputError(a.app.help("", CLI::AppFormatMode::All));
    } catch (const CLI::CallForVersion& e) {
        if (print) return a.app.exit(e);
        throw InputError(CG_VERSION);
    } catch (const CLI::ParseError& e) {
        // One line and exit 1 like every other input error (CLI11's own codes are 100+). An
        // option the subcommand does not have is named first: CLI11 would take its value for a
        // file ("File does not exist: 5" for --bin 5).
        std::string message =
            fmt::format("{} ({} --help lists the options)", e.what(), a.subcommand());
        if (const CLI::App* sub = known ? a.app.get_subcommand(args.front()) : nullptr) {
            std::vector<std::string> flags;
            for (const auto* opt : sub->get_options())
                for (const auto& name : opt->get_lnames())
                    flags.push_back("--" + name);
            for (std::size_t k = 1; k < args.size(); ++k) {
                if (args[k] == "--") break;
                const std::string flag = args[k].substr(0, args[k].find('='));
                if (flag.size() > 2 && flag.compare(0, 2, "--") == 0 &&
                    std::find(flags.begin(), flags.end(), flag) == flags.end()) {
                    const std::string near = nearest(flag, flags);
                    message = fmt::format(
                        "{} has no option {}{} ({} --help lists the options)", a.subcommand(), flag,
                        near.empty() ? "" : " (did you mean " + near + "?)", a.subcommand());
                    break;
                }
            }
        }
        if (!print) throw InputError(message);
        say_error(message);
        return 1;
    }
    if (!print) return a.run ? a.run() : 0;
    try {
        return a.run ? a.run() : 0;
    } catch (const parallel::RankDone&) {
        return 0; // under mpirun: this rank's share is with rank 0
    } catch (const cg::Error& e) {
        say_error(e.what());
        return 1;
    } catch (const std::exception& e) {
        say_error(e.what());
        return 2;
    }
}

std::string help(const std::string& subcommand) {
    Application a;
    for (CLI::App* sub : a.app.get_subcommands({}))
        if (sub->get_name() == subcommand) return sub->help();
    throw InputError(fmt::format("cg has no subcommand {}", subcommand));
}

std::vector<OptionInfo> options(const std::string& subcommand) {
    Application a;
    for (CLI::App* sub : a.app.get_subcommands({})) {
        if (sub->get_name() != subcommand) continue;
        std::vector<OptionInfo> out;
        for (const CLI::Option* opt : sub->get_options()) {
            std::string flag = opt->get_name();
            if (flag == "--help" || opt->get_lnames().empty()) continue; // positionals, -h
            OptionInfo info;
            info.flag = "--" + opt->get_lnames().front();
            info.keyword = opt->get_lnames().front();
            std::replace(info.keyword.begin(), info.keyword.end(), '-', '_');
            info.help = opt->get_description();
            info.is_flag = opt->get_expected_max() == 0;
            info.required = opt->get_required();
            if (const auto* spec = option_spec(opt)) {
                info.default_json = spec->default_unset() ? "null" : spec->default_value.dump();
                info.type = estimators::type_name(spec->type);
            }
            out.push_back(std::move(info));
        }
        return out;
    }
    throw InputError(fmt::format("cg has no subcommand {}", subcommand));
}

} // namespace cg::cli
