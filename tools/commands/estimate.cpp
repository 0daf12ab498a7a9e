// cg omega / cg drift / cg km: the equilibrium estimators on one variable, from the command line.
#include "command.hpp"
#include "options.hpp"
#include "parallel.hpp"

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
    std::vector<std::string> files;
    std::string output;
    InputOptions in;
    VariableOptions var;
};

void add_common(CLI::App& app, EstimateOptions& o) {
    app.add_option("file", o.files,
                   "Trajectory or table; several files: the parts of one run, in order")
        ->required()
        ->check(CLI::ExistingFile);
    app.add_option("-o,--output", o.output, "Write PREFIX.<kind>.csv files and PREFIX.h5");
    o.in.add_to(app);
    o.var.add_to(app);
}

// Omega(x) of a trajectory's variable mapped in chunks: held whole where it takes at most
// stream_above MB (one reading, histogram()), else read twice (HistogramStream), the second
// reading quiet (its warnings were said by the first). Returns the result and the series' header.
std::pair<std::vector<results::Result>, mapping::Series>
streamed_histogram(const VariableOptions& var, const std::vector<std::string>& files,
                   const InputOptions& in, const Common& common, results::Provenance& prov,
                   const estimators::HistogramOptions& ho) {
    std::size_t expected = 0;
    bool decided = false, holding = true;
    std::vector<double> held;
    std::unique_ptr<estimators::HistogramStream> stream;
    double mb = 0;
    VariableOptions::Stream first{
        [&expected](std::size_t n) {
            expected = n;
            return std::pair<std::size_t, std::size_t>{0, n};
        },
        {256,
         [&](const mapping::Series& c) {
             if (!decided) { // the first chunk gives the shape
                 decided = true;
                 mb = 8e-6 * static_cast<double>(expected * c.replicas * c.dim);
                 holding = mb <= static_cast<double>(ho.stream_above);
                 if (!holding) stream = std::make_unique<estimators::HistogramStream>(ho, expected);
             }
             if (holding)
                 held.insert(held.end(), c.x.begin(), c.x.end());
             else
                 stream->survey(c);
         }},
        false,
        {}};
    auto s = var.series(files, in, common, prov, &first);
    if (first.declined) return {{estimators::histogram(s, ho)}, std::move(s)};
    if (holding) {
        s.x = std::move(held);
        return {{estimators::histogram(s, ho)}, std::move(s)};
    }
    VariableOptions::Stream second{[](std::size_t n) {
                                       return std::pair<std::size_t, std::size_t>{0, n};
                                   },
                                   {256, [&stream](const mapping::Series& c) { stream->count(c); }},
                                   false,
                                   {}};
    Common quiet = common;
    quiet.quiet = true;
    results::Provenance again;
    (void)var.series(files, in, quiet, again, &second);
    if (second.declined)
        throw InputError(files.front() +
                         ": the second reading could not be streamed: " + second.why);
    auto r = stream->finish();
    r.info.emplace_back("memory",
                        fmt::format("streamed: read twice in chunks of 256 frames (held whole, "
                                    "{} frames x {} copies x {} components would take {:.3g} MB)",
                                    s.frames, s.replicas, s.dim, mb));
    return {{std::move(r)}, std::move(s)};
}

} // namespace

Command omega_command() {
    struct Options : EstimateOptions {
        EstimatorArgs histogram{estimators::histogram_schema()};
        EstimatorArgs lambda{estimators::canonical_schema()};
        bool canonical = false;
    };
    return {"omega",
            "Equilibrium distribution Omega(x) by histogram (and the canonical route), with errors",
            [](CLI::App& app, const Common& common) {
                auto o = std::make_shared<Options>();
                add_common(app, *o);
                o->histogram.add_to(app);
                app.add_flag("--canonical", o->canonical,
                             "Also the canonical route Z(lambda) (1-D variables)");
                o->lambda.add_to(app, "lambda-");
                return [o, &common, &app]() -> int {
                    results::Provenance prov;
                    prov.command = "omega";
                    prov.options = given_options(app);
                    const auto ho = estimators::histogram_schema().make(o->histogram.values());
                    const auto co = estimators::canonical_schema().make(o->lambda.values());
                    VariableOptions var = o->var.given();
                    var.wrap_by_default = true;
                    o->histogram.check_bins(var.components_known());
                    const InputOptions in = o->in.given();
                    const auto* ranks = parallel::ranks();
                    // Not in-situ: a second reading would run LAMMPS again.
                    if (!o->canonical && !(ranks && ranks->parallel()) &&
                        in.format != "lammps-run" && var.streams(o->files, in)) {
                        auto [out, s] = streamed_histogram(var, o->files, in, common, prov, ho);
                        report(out, prov, common, o->output, &s);
                        return 0;
                    }
                    auto s = var.series(o->files, in, common, prov);
                    std::vector<results::Result> out{estimators::histogram(s, ho)};
                    if (o->canonical) out.push_back(estimators::canonical(s, co, &out.front()));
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
                struct Options : EstimateOptions {
                    EstimatorArgs drift{estimators::drift_schema()};
                };
                auto o = std::make_shared<Options>();
                add_common(app, *o);
                o->drift.add_to(app);
                return [o, &common, &app]() -> int {
                    results::Provenance prov;
                    prov.command = "drift";
                    prov.options = given_options(app);
                    const auto co = estimators::drift_schema().make(o->drift.values());
                    VariableOptions var = o->var.given();
                    var.wrap_by_default = true;
                    o->drift.check_bins(var.components_known());
                    auto s = var.series(o->files, o->in.given(), common, prov);
                    report({estimators::drift(s, co)}, prov, common, o->output, &s);
                    return 0;
                };
            }};
}

Command average_command() {
    struct Options : EstimateOptions {
        EstimatorArgs average{estimators::average_schema()};
    };
    return {
        "average",
        "Constrained averages <A>^x of other columns on bins of X (and by canonical reweighting)",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            add_common(app, *o);
            o->average.add_to(app);
            return [o, &common, &app]() -> int {
                results::Provenance prov;
                prov.command = "average";
                prov.options = given_options(app);
                const auto co = estimators::average_schema().make(o->average.values());
                VariableOptions var = o->var.given();
                var.averaged = co.of;
                var.wrap_by_default = true;
                o->average.check_bins(var.components_known());
                auto s = var.series(o->files, o->in.given(), common, prov);
                std::vector<results::Result> out{
                    estimators::conditional_average(s, s.a, s.a_names.size(), s.a_names, co)};
                if (co.canonical) {
                    estimators::CanonicalOptions cao;
                    cao.at = out.front().columns.front().second;
                    out.push_back(estimators::canonical(s, cao));
                }
                report(out, prov, common, o->output, &s);
                return 0;
            };
        }};
}

Command km_command() {
    struct Options : EstimateOptions {
        EstimatorArgs km{estimators::kramers_moyal_schema()};
        EstimatorArgs propagator{estimators::propagator_schema()};
    };
    return {
        "km", "Kramers-Moyal drift and diffusion from positions only, naive and corrected to lag 0",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            add_common(app, *o);
            o->km.add_to(app);
            // The propagator's lags name the route (--propagator 10,20,40); its bins are km's
            // when --bins or --range is given, else its own defaults.
            o->propagator.add_to(app, "propagator-", {"bins", "range"}, {{"lags", "--propagator"}});
            return [o, &common, &app]() -> int {
                results::Provenance prov;
                prov.command = "km";
                prov.options = given_options(app);
                auto kv = o->km.values(), pv = o->propagator.values();
                for (const char* k : {"bins", "range"})
                    if (kv.contains(k)) pv[k] = kv[k];
                const auto ko = estimators::kramers_moyal_schema().make(kv);
                const auto po = estimators::propagator_schema().make(pv);
                const VariableOptions var = o->var.given();
                o->km.check_bins(var.components_known());
                auto s = var.series(o->files, o->in.given(), common, prov);
                std::vector<results::Result> out{estimators::kramers_moyal(s, ko)};
                if (o->propagator.given("lags")) out.push_back(estimators::propagator(s, po));
                report(out, prov, common, o->output, &s);
                return 0;
            };
        }};
}

Command kinetics_command() {
    struct Options {
        std::vector<std::string> files;
        std::string output, states;
        InputOptions in;
        VariableOptions var;
        EstimatorArgs kinetics{estimators::kinetics_schema()};
    };
    return {
        "kinetics",
        "Kinetics of a 1-D X: its autocorrelation and correlation time, and the rates between two "
        "states, with errors (a model's run against the MD's)",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            app.add_option("file", o->files,
                           "Trajectory or table; several files: the parts of one run, in order")
                ->required()
                ->check(CLI::ExistingFile);
            app.add_option("-o,--output", o->output, "Write PREFIX.kinetics.csv and PREFIX.h5");
            o->in.add_to(app);
            o->var.add_to(app);
            o->kinetics.add_to(app);
            return [o, &common, &app]() -> int {
                results::Provenance prov;
                prov.command = "kinetics";
                prov.options = given_options(app);
                const auto ko = estimators::kinetics_schema().make(o->kinetics.values());
                auto s = o->var.given().series(o->files, o->in.given(), common, prov);
                if (s.dim != 1)
                    throw InputError(o->files.front() + ": " + s.name + " has " +
                                     std::to_string(s.dim) +
                                     " components; the kinetics take one (one --column, or "
                                     "--components x)");
                report({estimators::kinetics(s, ko)}, prov, common, o->output, &s);
                return 0;
            };
        }};
}

Command modes_command() {
    struct Options {
        std::vector<std::string> files;
        std::string output;
        InputOptions in;
        VariableOptions var;
        std::vector<std::size_t> wavenumbers{1};
        EstimatorArgs modes{estimators::modes_schema()};
    };
    return {"modes",
            "Hydrodynamic modes of a fluid at k = 2 pi n / L: the kinematic viscosity from the "
            "transverse current, the sound speed from the longitudinal one, the density "
            "fluctuation and the temperature, with errors",
            [](CLI::App& app, const Common& common) {
                auto o = std::make_shared<Options>();
                app.add_option("file", o->files,
                               "Trajectory with velocities (cubic box); several files: the parts "
                               "of one run, in order")
                    ->required()
                    ->check(CLI::ExistingFile);
                app.add_option("-o,--output", o->output, "Write PREFIX.modes.csv and PREFIX.h5");
                o->in.add_to(app);
                app.add_option("--k", o->wavenumbers,
                               "Wavenumbers n (k = 2 pi n / L along each axis), comma-separated")
                    ->delimiter(',')
                    ->check(CLI::Range(std::size_t{1}, std::size_t{1000000}));
                o->modes.add_to(app);
                o->var.add_to(app, {"select", "index", "topology", "masses"});
                return [o, &common, &app]() -> int {
                    results::Provenance prov;
                    prov.command = "modes";
                    prov.options = given_options(app);
                    const auto mo = estimators::modes_schema().make(o->modes.values());
                    VariableOptions var = o->var.given();
                    var.spec.kind = mapping::VariableKind::Modes;
                    var.spec.wavenumbers = o->wavenumbers;
                    auto s = var.series(o->files, o->in.given(), common, prov);
                    report({estimators::modes(s, mo)}, prov, common, o->output, &s);
                    return 0;
                };
            }};
}

} // namespace cg::cli
