// Options several subcommands share: how to open the input and which frames to visit.
#pragma once

#include "command.hpp"

#include "estimators/descriptor.hpp"
#include "estimators/ranks.hpp"
#include "io/reader.hpp"

#include <functional>
#include <map>
#include <memory>
#include <set>

namespace cg::cli {

/// Validators with cg's wording: a whole number >= 1 (bins, strides), a whole number >= 0 (0:
/// automatic), a finite number > 0.
const CLI::Validator& at_least_one();
const CLI::Validator& non_negative_count();
const CLI::Validator& positive_finite();

struct EstimatorArgs;

/// How to open the input and which frames to visit: [input] of a scene, --format, --timestep,
/// --particles, --begin, --end, --stride, --time-begin, --time-end on the command line (one
/// declaration, input_schema()).
struct InputOptions {
    std::string format;
    std::string particles; ///< H5MD particle group
    double timestep = 0;   ///< 0: the file's times
    io::FrameSelection selection;
    std::optional<std::size_t> every;    ///< lammps-run: MD steps between frames
    std::optional<std::size_t> from_run; ///< lammps-run: the first run command sampled
    std::string lammps_args;             ///< lammps-run: LAMMPS's command-line arguments
    /// lammps_args split at white space.
    std::vector<std::string> lammps_arguments() const;

    /// Declares the options on `app` (from input_schema()).
    void add_to(CLI::App& app);
    /// The options as given on the command line declared by add_to (checked).
    InputOptions given() const;
    /// Refuses an empty frame range (end before begin), naming the options as given.
    void check(const std::string& begin, const std::string& end, const std::string& time_begin,
               const std::string& time_end) const;
    /// Opens `paths` (one file, or the parts of a run read as one: io::open_parts) with these
    /// options, warnings going to the CLI.
    std::unique_ptr<io::Reader> open(const std::vector<std::string>& paths,
                                     const Common& common) const;
    /// The reader options these make (checked: --every and --lammps-args only for lammps-run,
    /// which takes every frame in order).
    io::ReadOptions open_options(const Common& common) const;
    io::FrameSelection frames() const { return selection; }

    std::shared_ptr<EstimatorArgs> cli; ///< the declared options, after add_to
    bool resolved = false;              ///< made by given() (open() refuses the declared form)
};
const estimators::Schema<InputOptions>& input_schema();

} // namespace cg::cli

#include "estimators/binning.hpp"
#include "estimators/descriptor.hpp"
#include "mapping/series.hpp"
#include "mapping/variables.hpp"
#include "results/result.hpp"
#include "results/writers.hpp"

namespace cg::cli {

/// What X is: a table column, or a variable of a trajectory (position, com, distance, cells):
/// [variable] of a scene, --column, --var, --select, ... on the command line (one declaration,
/// variable_schema()).
struct VariableOptions {
    std::vector<std::string> columns; ///< table input
    bool finite_difference = false;
    mapping::VariableSpec spec;
    std::string topology;
    std::string atom_style;            ///< of a LAMMPS data file, when its Atoms line does not say
    std::vector<std::string> masses;   ///< "TYPE=MASS"
    std::vector<std::string> averaged; ///< quantities A carried along for <A>^x
    bool unwrap_given = false;         ///< spec.unwrap was given (not the default)
    /// Positions and centres of mass folded into the box unless --unwrap says otherwise (omega,
    /// drift, average: distributions in space, as gmx density bins them).
    bool wrap_by_default = false;

    /// Declares the options on `app` (from variable_schema()); `only`: just these keys.
    void add_to(CLI::App& app, const std::set<std::string>& only = {});
    /// The options as given on the command line declared by add_to (checked); wrap_by_default
    /// is kept.
    VariableOptions given() const;
    /// Whether the command line gave the option of this key.
    bool given(const std::string& key) const;
    /// The components X will have, where the options tell before reading (table columns,
    /// positions and centres of mass, distances); none for cells.
    std::optional<std::size_t> components_known() const;
    /// Maps `files` (a table, or a trajectory in one or several parts) to the series of the
    /// variable.
    /// With `stream`: the frames go to stream->chunks as they are mapped, after stream->start
    /// is told how many the selection holds (it answers which of them [first, last) to map: all,
    /// or a rank's part), and the series comes back without their values (for estimators that
    /// stream: a run too large to hold). Only where streams() says so.
    /// In-situ, where the number of frames is not known before the run, series() sets
    /// `declined` (with a warning) and gives the series whole.
    struct Stream {
        std::function<std::pair<std::size_t, std::size_t>(std::size_t)> start;
        mapping::SeriesChunks chunks;
        bool declined = false;
        std::string why; ///< why, when declined
        /// The caller says what declining means: series() warns of nothing, and under mpirun
        /// the ranks but 0 end there (parallel::RankDone) and rank 0 maps the series alone.
        bool own_decline = false;
        /// Under mpirun, where each rank maps only the frames [start()) (no frames shared with
        /// another rank): the spacing of every rank's frames is judged joined, and rank 0's
        /// series has the joined times, dt and time problem (each rank's own judgement of its
        /// frames is not said).
        bool joined_spacing = false;
    };
    mapping::Series series(const std::vector<std::string>& files, const InputOptions& in,
                           const Common& common, results::Provenance& provenance,
                           Stream* stream = nullptr) const;
    /// Whether `files` can be mapped in chunks: a trajectory (not a table), a variable of atoms
    /// (position, centre of mass, distance; with the averaged columns). A selection by
    /// time whose frames cannot be counted before reading, or an in-situ run's, makes series()
    /// decline the stream.
    bool streams(const std::vector<std::string>& files, const InputOptions& in) const;

    std::shared_ptr<EstimatorArgs> cli; ///< the declared options, after add_to
    bool resolved = false;              ///< made by given() (series() refuses the declared form)
};
const estimators::Schema<VariableOptions>& variable_schema();

/// The input's and the variable's descriptors, then every estimator's: what `cg options` lists.
std::vector<const estimators::Descriptor*> all_descriptors();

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
    /// Refuses --bins and --range that do not fit `dim` components (when known), before reading.
    void check_bins(std::optional<std::size_t> dim) const;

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
/// Refuses bins and range in `values` that do not fit `dim` components (when known); `bins` and
/// `range` say how the messages name them.
void check_bin_counts(const nlohmann::json& values, std::optional<std::size_t> dim,
                      const std::string& bins, const std::string& range);

/// Under mpirun: every rank's warnings (cg's `warn`) are held while `on`, then gathered and said
/// once by rank 0 with say(). Lives on the stack of the command that shares its frames.
class RankWarnings {
  public:
    explicit RankWarnings(bool on);
    ~RankWarnings();
    RankWarnings(const RankWarnings&) = delete;
    RankWarnings& operator=(const RankWarnings&) = delete;
    /// Gathers every rank's held warnings (a collective: every rank calls it) and says each once
    /// at rank 0, but those `drop` names; warnings after it are said as usual.
    void say(const estimators::Ranks& ranks, const Common& common,
             const std::function<bool(const std::string&)>& drop = {});
    /// Says this rank's held warnings (a rank that goes on alone) and holds no more.
    void release(const Common& common);

  private:
    bool on_;
    std::function<void(const std::string&)> before_;
    std::vector<std::string> held_;
};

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
