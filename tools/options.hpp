// Options several subcommands share: how to open the input and which frames to visit.
#pragma once

#include "command.hpp"

#include "io/reader.hpp"

#include <map>
#include <memory>
#include <set>

namespace cg::cli {

/// Validators with cg's wording: a whole number >= 1 (bins, strides), a whole number >= 0 (0:
/// automatic), a finite number > 0.
const CLI::Validator& at_least_one();
const CLI::Validator& non_negative_count();
const CLI::Validator& positive_finite();

struct InputOptions {
    std::string format;
    std::string particles; ///< H5MD particle group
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

#include "estimators/binning.hpp"
#include "estimators/descriptor.hpp"
#include "mapping/series.hpp"
#include "mapping/variables.hpp"
#include "results/result.hpp"
#include "results/writers.hpp"

namespace cg::cli {

/// What X is: a table column, or a variable of a trajectory (position, com, distance).
struct VariableOptions {
    std::vector<std::string> columns; ///< table input
    bool finite_difference = false;
    mapping::VariableSpec spec;
    std::string topology;
    std::string atom_style;            ///< of a LAMMPS data file, when its Atoms line does not say
    std::vector<std::string> masses;   ///< "TYPE=MASS"
    std::vector<std::string> averaged; ///< quantities A carried along for <A>^x
    /// Positions and centres of mass folded into the box unless --unwrap says otherwise (omega,
    /// drift, average: distributions in space, as gmx density bins them).
    bool wrap_by_default = false;

    void add_to(CLI::App& app);
    /// Maps `file` (a table or a trajectory) to the series of the variable.
    mapping::Series series(const std::string& file, const InputOptions& in, const CLI::App& app,
                           const Common& common, results::Provenance& provenance) const;
};

/// An estimator's options on the command line, made from its descriptor: each option is declared
/// with the descriptor's flag, help and default, and values() checks what was given with the
/// descriptor's words before any input is read.
struct EstimatorArgs {
    explicit EstimatorArgs(const estimators::Descriptor& d) : descriptor(&d) {}
    /// Declares the options on `app`: each flag with `prefix` after its dashes ("lambda-" gives
    /// --lambda-grid), except the keys in `skip` (shared with another estimator) and those in
    /// `rename` (key -> flag).
    void add_to(CLI::App& app, const std::string& prefix = "",
                const std::set<std::string>& skip = {},
                const std::map<std::string, std::string>& rename = {});
    /// {key: checked value} of the options given; absent ones are left out (their defaults).
    nlohmann::json values() const;
    bool given(const std::string& key) const;

    const estimators::Descriptor* descriptor;
    std::map<std::string, std::vector<std::string>> texts;
    std::map<std::string, bool> flags;
    std::map<std::string, std::string> flag_of; ///< key -> flag as declared
    std::map<std::string, const CLI::Option*> declared;
};

/// The descriptor option behind a command-line option declared by EstimatorArgs (else null),
/// for the Python module's signatures and docstrings.
const estimators::OptionSpec* option_spec(const CLI::Option* option);
/// Forgets the options recorded for option_spec (before a new application is declared).
void forget_option_specs();

/// The values a scene gives in the descriptor's section, checked with the descriptor's words
/// ("FILE, line N: [section] key VALUE: ..."); a required option missing is an error.
class Scene;
nlohmann::json scene_values(const Scene& scene, const estimators::Descriptor& descriptor);

/// The options the user gave on the command line, as {name: value or [values]} for the
/// provenance of the results (so that --volume, --kT, --max-lag of a result are kept).
nlohmann::json given_options(const CLI::App& app);

/// Writes results as the user asked: text (or JSON) on stdout; with -o, CSV and HDF5 files, a
/// text report (PREFIX.report.txt) and with --plot the plots. `series` gives the units for
/// labels. With `summary`, stdout gets the report instead of every table (cg analyze).
/// Under the Python module (cli.hpp's set_result_sink) the results go to the sink instead of
/// stdout.
void report(std::vector<results::Result> results, const results::Provenance& provenance,
            const Common& common, const std::string& output_prefix,
            const mapping::Series* series = nullptr, bool summary = false);

} // namespace cg::cli
