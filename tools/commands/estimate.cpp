// cg omega / cg drift / cg km: the equilibrium estimators on one variable, from the command line.
#include "command.hpp"
#include "options.hpp"
#include "transport.hpp"

#include <fmt/format.h>

#include <cmath>

#include "estimators/canonical.hpp"
#include "estimators/conditional.hpp"
#include "estimators/histogram.hpp"
#include "estimators/kinetics.hpp"
#include "estimators/kramers_moyal.hpp"
#include "estimators/modes.hpp"
#include "estimators/propagator.hpp"

namespace cg::cli {

namespace {

struct EstimateOptions {
    std::string file, output;
    InputOptions in;
    VariableOptions var;
    BinOptions bins;
};

void add_common(CLI::App& app, EstimateOptions& o, std::size_t default_bins) {
    app.add_option("file", o.file, "Trajectory or table")->required()->check(CLI::ExistingFile);
    app.add_option("-o,--output", o.output, "Write PREFIX.<kind>.csv files and PREFIX.h5");
    o.in.add_to(app);
    o.var.add_to(app);
    o.bins.add_to(app, default_bins);
}

} // namespace

Command omega_command() {
    struct Options : EstimateOptions {
        double kT = 0;
        bool canonical = false;
        std::size_t grid = 201;
    };
    return {"omega",
            "Equilibrium distribution Omega(x) by histogram (and the canonical route), with errors",
            [](CLI::App& app, const Common& common) {
                auto o = std::make_shared<Options>();
                add_common(app, *o, 50);
                app.add_option("--kT", o->kT, "Thermal energy: also report F(x) = -kT ln Omega(x)")
                    ->check(positive_finite());
                app.add_flag("--canonical", o->canonical,
                             "Also the canonical route Z(lambda) (1-D variables)");
                app.add_option("--lambda-grid", o->grid,
                               "Points of the lambda grid of the canonical route");
                return [o, &common, &app]() -> int {
                    results::Provenance prov;
                    prov.command = "omega";
                    prov.options = given_options(app);
                    VariableOptions var = o->var;
                    var.wrap_by_default = true;
                    auto s = var.series(o->file, o->in, app, common, prov);
                    estimators::HistogramOptions ho;
                    ho.bins = o->bins.bins;
                    ho.axes = o->bins.axes(s.dim);
                    if (o->kT > 0) ho.kT = o->kT;
                    std::vector<results::Result> out{estimators::histogram(s, ho)};
                    if (o->canonical) {
                        estimators::CanonicalOptions co;
                        co.grid = o->grid;
                        out.push_back(estimators::canonical(s, co, &out.front()));
                    }
                    report(out, prov, common, o->output, &s);
                    return 0;
                };
            }};
}

Command drift_command() {
    return {"drift",
            "Drift v(x) = <Ẋ>^x (exact Ẋ from velocities), with the zero-drift check for even "
            "variables",
            [](CLI::App& app, const Common& common) {
                auto o = std::make_shared<EstimateOptions>();
                add_common(app, *o, 20);
                return [o, &common, &app]() -> int {
                    results::Provenance prov;
                    prov.command = "drift";
                    prov.options = given_options(app);
                    VariableOptions var = o->var;
                    var.wrap_by_default = true;
                    auto s = var.series(o->file, o->in, app, common, prov);
                    estimators::ConditionalOptions co;
                    co.bins = o->bins.bins;
                    co.axes = o->bins.axes(s.dim);
                    report({estimators::drift(s, co)}, prov, common, o->output, &s);
                    return 0;
                };
            }};
}

Command average_command() {
    struct Options : EstimateOptions {
        std::vector<std::string> of;
        bool canonical = false;
    };
    return {
        "average",
        "Constrained averages <A>^x of other columns on bins of X (and by canonical reweighting)",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            add_common(app, *o, 20);
            app.add_option(
                   "--of", o->of,
                   "Quantity A: a table column, or a per-atom dump column with --var position")
                ->required();
            app.add_flag("--canonical", o->canonical,
                         "Also <A>^lambda(x) by canonical reweighting (1-D X)");
            return [o, &common, &app]() -> int {
                results::Provenance prov;
                prov.command = "average";
                prov.options = given_options(app);
                VariableOptions var = o->var;
                var.averaged = o->of;
                var.wrap_by_default = true;
                auto s = var.series(o->file, o->in, app, common, prov);
                estimators::ConditionalOptions co;
                co.bins = o->bins.bins;
                co.axes = o->bins.axes(s.dim);
                std::vector<results::Result> out{
                    estimators::conditional_average(s, s.a, s.a_names.size(), s.a_names, co)};
                if (o->canonical) {
                    estimators::CanonicalOptions cao;
                    cao.at = out.front().columns.front().second;
                    out.push_back(estimators::canonical(s, cao));
                }
                report(out, prov, common, o->output, &s);
                return 0;
            };
        }};
}

namespace {

// "1,2,4" as lags in frames; `what` names the option in the error.
std::vector<std::size_t> frame_lags(const std::string& text, const std::string& what) {
    std::vector<std::size_t> out;
    for (double l : parse_vector(text, what)) {
        if (!(l >= 1) || l != std::floor(l) || l > 1e12)
            throw InputError(
                fmt::format("{} {}: lags are whole numbers of frames, at least 1", what, text));
        out.push_back(static_cast<std::size_t>(l));
    }
    return out;
}

} // namespace

Command km_command() {
    struct Options : EstimateOptions {
        std::string lags = "1,2,3,4", propagator;
        std::size_t min_count = 20;
    };
    return {
        "km", "Kramers-Moyal drift and diffusion from positions only, naive and corrected to lag 0",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            add_common(app, *o, 20);
            // One word "1,2,4": a list option would take the file name after it as a lag.
            app.add_option("--lags", o->lags,
                           "Lags in frames, comma-separated (at least two for the correction)");
            app.add_option("--propagator", o->propagator,
                           "Also D(x) by the propagator route (Hummer 2005) at these lags in "
                           "frames, comma-separated, on the same bins (1-D X; lags of the order "
                           "of the relaxation of X, e.g. 10,20,40)");
            app.add_option("--propagator-min-count", o->min_count,
                           "Samples below which a bin ends the propagator's grid");
            return [o, &common, &app]() -> int {
                results::Provenance prov;
                prov.command = "km";
                prov.options = given_options(app);
                estimators::KramersMoyalOptions ko;
                ko.lags = frame_lags(o->lags, "--lags");
                estimators::PropagatorOptions po;
                if (!o->propagator.empty()) po.lags = frame_lags(o->propagator, "--propagator");
                po.min_count = o->min_count;
                auto s = o->var.series(o->file, o->in, app, common, prov);
                ko.bins = o->bins.bins;
                ko.axes = o->bins.axes(s.dim);
                std::vector<results::Result> out{estimators::kramers_moyal(s, ko)};
                if (!o->propagator.empty()) {
                    po.bins = o->bins.bins;
                    po.axes = ko.axes;
                    out.push_back(estimators::propagator(s, po));
                }
                report(out, prov, common, o->output, &s);
                return 0;
            };
        }};
}

Command kinetics_command() {
    struct Options {
        std::string file, output, states;
        InputOptions in;
        VariableOptions var;
        double window = 0;
        std::size_t max_lag = 0, min_transitions = 10;
    };
    return {
        "kinetics",
        "Kinetics of a 1-D X: its autocorrelation and correlation time, and the rates between two "
        "states, with errors (a model's run against the MD's)",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            app.add_option("file", o->file, "Trajectory or table")
                ->required()
                ->check(CLI::ExistingFile);
            app.add_option("-o,--output", o->output, "Write PREFIX.kinetics.csv and PREFIX.h5");
            o->in.add_to(app);
            o->var.add_to(app);
            app.add_option("--window", o->window,
                           "The window W of tau = int_0^W rho(t) dt, in the time unit (default: "
                           "Sokal's, c = 5); give two runs the same W to compare them")
                ->check(positive_finite());
            app.add_option("--max-lag", o->max_lag,
                           "Lags of rho(t) to report, in frames (default 3 W)")
                ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 40));
            app.add_option("--states", o->states,
                           "Two states A,B as 'a,b': A is X < a, B is X > b (between: neither); "
                           "gives the transition rates, lifetimes and the hop rate");
            app.add_option("--min-transitions", o->min_transitions,
                           "Fewer transitions in either direction are flagged few-transitions")
                ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 40));
            return [o, &common, &app]() -> int {
                results::Provenance prov;
                prov.command = "kinetics";
                prov.options = given_options(app);
                estimators::KineticsOptions ko;
                if (o->window > 0) ko.window = o->window;
                ko.max_lag = o->max_lag;
                ko.min_transitions = o->min_transitions;
                if (!o->states.empty()) {
                    auto v = parse_vector(o->states, "--states");
                    if (v.size() != 2)
                        throw InputError("--states " + o->states +
                                         ": two values a,b (A is X < a, B is X > b)");
                    ko.states = std::make_pair(v[0], v[1]);
                }
                auto s = o->var.series(o->file, o->in, app, common, prov);
                if (s.dim != 1)
                    throw InputError(o->file + ": " + s.name + " has " + std::to_string(s.dim) +
                                     " components; the kinetics take one (one --column, or "
                                     "--components x)");
                report({estimators::kinetics(s, ko)}, prov, common, o->output, &s);
                return 0;
            };
        }};
}

Command modes_command() {
    struct Options {
        std::string file, output;
        InputOptions in;
        VariableOptions var;
        std::vector<std::size_t> wavenumbers{1};
        std::size_t max_lag = 0;
    };
    return {"modes",
            "Hydrodynamic modes of a fluid at k = 2 pi n / L: the kinematic viscosity from the "
            "transverse current, the sound speed from the longitudinal one, the density "
            "fluctuation and the temperature, with errors",
            [](CLI::App& app, const Common& common) {
                auto o = std::make_shared<Options>();
                app.add_option("file", o->file, "Trajectory with velocities (cubic box)")
                    ->required()
                    ->check(CLI::ExistingFile);
                app.add_option("-o,--output", o->output, "Write PREFIX.modes.csv and PREFIX.h5");
                o->in.add_to(app);
                app.add_option("--k", o->wavenumbers,
                               "Wavenumbers n (k = 2 pi n / L along each axis), comma-separated")
                    ->delimiter(',')
                    ->check(CLI::Range(std::size_t{1}, std::size_t{1000000}));
                app.add_option("--max-lag", o->max_lag,
                               "Lags of the correlations, in frames (default: 3 windows of the "
                               "transverse decay, or twice the longitudinal current's second "
                               "zero)")
                    ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 40));
                app.add_option("--select", o->var.spec.select,
                               "Atoms: all, 'type 1 2', 'id 1-10', 'mol 3', 'group NAME'");
                app.add_option("--index", o->var.spec.index_file, "GROMACS .ndx for 'group NAME'")
                    ->check(CLI::ExistingFile);
                app.add_option("--topology", o->var.topology,
                               "Masses: LAMMPS data file, .tpr or .gro")
                    ->check(CLI::ExistingFile);
                app.add_option("--mass", o->var.masses,
                               "Mass of an atom type, TYPE=MASS (repeat), or *=MASS for every "
                               "atom");
                return [o, &common, &app]() -> int {
                    results::Provenance prov;
                    prov.command = "modes";
                    prov.options = given_options(app);
                    o->var.spec.kind = "modes";
                    o->var.spec.wavenumbers = o->wavenumbers;
                    auto s = o->var.series(o->file, o->in, app, common, prov);
                    estimators::ModesOptions mo;
                    mo.max_lag = o->max_lag;
                    report({estimators::modes(s, mo)}, prov, common, o->output, &s);
                    return 0;
                };
            }};
}

} // namespace cg::cli
