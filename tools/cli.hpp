// The command line as a function: the `cg` executable and the Python module both run a
// subcommand through it, so that options, their defaults and their checks are declared once.
#pragma once

#include "results/result.hpp"

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace cg::cli {

/// Parses `args` (the subcommand and its arguments, without the program name) and runs it.
/// With `print`, as the executable does: help and errors go to the terminal and the exit code is
/// returned. Without it (the Python module), a parse or input error is thrown as cg::InputError
/// or cg::Error with the message the executable would print, and a call for help throws
/// cg::InputError with the help text.
int run(const std::vector<std::string>& args, bool print);

/// While set, the results a subcommand reports are appended here instead of being printed (the
/// files of -o are still written). Returns the sink it replaces.
std::vector<results::Result>* set_result_sink(std::vector<results::Result>* sink);

/// While set, warnings (cg's `warn`) go here instead of stderr (the Python module turns them into
/// Python warnings). Returns the handler it replaces.
using WarningSink = std::function<void(const std::string&)>;
WarningSink set_warning_sink(WarningSink sink);

/// Under mpirun, the ranks but 0 wait this long before they say an error (and end every rank):
/// when rank 0 meets the same error it ends them first, and the error is said once.
void set_error_delay(double seconds);

/// While set, progress goes here instead of the terminal's progress line (the Python module's
/// progress= callback): what is running ("reading FILE", "simulate"), how much is done and of
/// how much (bytes of the file read, or frames when the size is not known, or steps; total 0
/// when not known). Called at most four times a second. Returns the handler it replaces.
using ProgressSink =
    std::function<void(const std::string& what, std::uint64_t done, std::uint64_t total)>;
ProgressSink set_progress_sink(ProgressSink sink);
const ProgressSink& progress_sink();

/// A subcommand's option as the Python module shows it: keyword (the long flag with '_' for
/// '-'), help, and for an estimator's option its default as JSON (empty for the others).
struct OptionInfo {
    std::string keyword, flag, help, default_json;
    std::string type; ///< of an estimator's option (type_name), else empty
    bool is_flag = false, required = false;
};
std::vector<OptionInfo> options(const std::string& subcommand);

/// The --help text of a subcommand.
std::string help(const std::string& subcommand);

} // namespace cg::cli
