// cg omega / cg drift / cg km: the equilibrium estimators on one variable, from the command line.
#include "command.hpp"
#include "options.hpp"
#include "parallel.hpp"
#include "read_twice.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <memory>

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
                o->lambda.add_to(app, "lambda-", {"stream_above"});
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
                    const bool parallel = parallel::ranks() && parallel::ranks()->parallel();
                    if (o->canonical && !parallel && var.components_known() == 1 &&
                        may_read_twice(var, o->files, in, true)) {
                        // The histogram and the canonical route: read three times.
                        EstimatorsStream::Named named;
                        named.histogram = &ho;
                        named.canonical = &co;
                        auto [out, s] = read_estimators(
                            named, var, o->files, in, common, prov, ho.stream_above, false,
                            [&ho, &co](const mapping::Series& whole) {
                                std::vector<results::Result> rs{estimators::histogram(whole, ho)};
                                rs.push_back(estimators::canonical(whole, co, &rs.front()));
                                return rs;
                            });
                        report(out, prov, common, o->output, &s);
                        return 0;
                    }
                    if (o->canonical && o->histogram.given("stream_above") &&
                        var.components_known() != 1)
                        warn(common, "--stream-above: the canonical route of an X of several "
                                     "components (Newton's method at each point, over every "
                                     "sample) holds the series whole");
                    if (!o->canonical && may_read_twice(var, o->files, in, true)) {
                        using estimators::HistogramStream;
                        auto [out, s] = read_twice<HistogramStream>(
                            var, o->files, in, common, prov, ho.stream_above, false,
                            [&ho](std::size_t n, const estimators::Ranks* ranks) {
                                return std::make_unique<HistogramStream>(ho, n, 256, ranks);
                            },
                            [&ho](const mapping::Series& whole) {
                                return estimators::histogram(whole, ho);
                            });
                        if (!out.empty()) report(out, prov, common, o->output, &s);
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
                    const InputOptions in = o->in.given();
                    if (may_read_twice(var, o->files, in, true)) {
                        using estimators::ConditionalStream;
                        auto [out, s] = read_twice<ConditionalStream>(
                            var, o->files, in, common, prov, co.stream_above, true,
                            [&co](std::size_t n, const estimators::Ranks* ranks) {
                                return std::make_unique<ConditionalStream>(co, n, true, 256, ranks);
                            },
                            [&co](const mapping::Series& whole) {
                                return estimators::drift(whole, co);
                            });
                        if (!out.empty()) report(out, prov, common, o->output, &s);
                        return 0;
                    }
                    auto s = var.series(o->files, in, common, prov);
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
                for (std::size_t k = 0; k < co.of.size(); ++k)
                    if (std::find(co.of.begin(), co.of.begin() + static_cast<std::ptrdiff_t>(k),
                                  co.of[k]) != co.of.begin() + static_cast<std::ptrdiff_t>(k))
                        throw InputError(fmt::format("--of {} is given twice", co.of[k]));
                VariableOptions var = o->var.given();
                var.averaged = co.of;
                var.wrap_by_default = true;
                o->average.check_bins(var.components_known());
                const InputOptions in = o->in.given();
                const bool parallel = parallel::ranks() && parallel::ranks()->parallel();
                const estimators::CanonicalOptions cao; // at the bins of <A>^x
                if (co.canonical && !parallel && var.components_known() == 1 &&
                    may_read_twice(var, o->files, in, true)) {
                    // <A>^x and its canonical route: read three times.
                    EstimatorsStream::Named named;
                    named.average = &co;
                    named.average_canonical = &cao;
                    auto [out, s] = read_estimators(
                        named, var, o->files, in, common, prov, co.stream_above, false,
                        [&co](const mapping::Series& whole) {
                            std::vector<results::Result> rs{estimators::conditional_average(
                                whole, whole.a, whole.a_names.size(), whole.a_names, co)};
                            estimators::CanonicalOptions at;
                            at.at = rs.front().columns.front().second;
                            rs.push_back(estimators::canonical(whole, at));
                            return rs;
                        });
                    report(out, prov, common, o->output, &s);
                    return 0;
                }
                if (co.canonical && o->average.given("stream_above") && var.components_known() != 1)
                    warn(common, "--stream-above: the canonical route of an X of several "
                                 "components (Newton's method at each point, over every "
                                 "sample) holds the series whole");
                if (!co.canonical && may_read_twice(var, o->files, in, true)) {
                    using estimators::ConditionalStream;
                    auto [out, s] = read_twice<ConditionalStream>(
                        var, o->files, in, common, prov, co.stream_above, false,
                        [&co](std::size_t n, const estimators::Ranks* ranks) {
                            return std::make_unique<ConditionalStream>(co, n, false, 256, ranks);
                        },
                        [&co](const mapping::Series& whole) {
                            return estimators::conditional_average(
                                whole, whole.a, whole.a_names.size(), whole.a_names, co);
                        });
                    if (!out.empty()) report(out, prov, common, o->output, &s);
                    return 0;
                }
                auto s = var.series(o->files, in, common, prov);
                std::vector<results::Result> out{
                    estimators::conditional_average(s, s.a, s.a_names.size(), s.a_names, co)};
                if (co.canonical) {
                    estimators::CanonicalOptions at;
                    at.at = out.front().columns.front().second;
                    out.push_back(estimators::canonical(s, at));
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
    return {"km",
            "Kramers-Moyal drift and diffusion from positions only, naive and corrected to lag 0",
            [](CLI::App& app, const Common& common) {
                auto o = std::make_shared<Options>();
                add_common(app, *o);
                o->km.add_to(app);
                // The propagator's lags name the route (--propagator 10,20,40); its bins are km's
                // when --bins or --range is given, else its own defaults.
                o->propagator.add_to(app, "propagator-", {"bins", "range", "stream_above"},
                                     {{"lags", "--propagator"}});
                return [o, &common, &app]() -> int {
                    results::Provenance prov;
                    prov.command = "km";
                    prov.options = given_options(app);
                    auto kv = o->km.values(), pv = o->propagator.values();
                    for (const char* k : {"bins", "range"})
                        if (kv.contains(k)) pv[k] = kv[k];
                    const auto ko = estimators::kramers_moyal_schema().make(kv);
                    const auto po = estimators::propagator_schema().make(pv);
                    if (o->propagator.given("lags") && po.axes.empty() &&
                        std::any_of(po.bins.begin(), po.bins.end(),
                                    [](std::size_t b) { return b < 3; }))
                        throw InputError(fmt::format("--bins {}: the propagator (--propagator) "
                                                     "needs at least 3 bins",
                                                     po.bins.front()));
                    const VariableOptions var = o->var.given();
                    o->km.check_bins(var.components_known());
                    const InputOptions in = o->in.given();
                    const bool parallel = parallel::ranks() && parallel::ranks()->parallel();
                    if (o->propagator.given("lags") && !parallel &&
                        may_read_twice(var, o->files, in, true)) {
                        // Kramers-Moyal and the propagator on one pair of readings.
                        EstimatorsStream::Named named;
                        named.km = &ko;
                        named.propagator = &po;
                        auto [out, s] =
                            read_estimators(named, var, o->files, in, common, prov, ko.stream_above,
                                            true, [&ko, &po](const mapping::Series& whole) {
                                                return std::vector<results::Result>{
                                                    estimators::kramers_moyal(whole, ko),
                                                    estimators::propagator(whole, po)};
                                            });
                        report(out, prov, common, o->output, &s);
                        return 0;
                    }
                    if (!o->propagator.given("lags") && may_read_twice(var, o->files, in, true)) {
                        using estimators::KramersMoyalStream;
                        auto [out, s] = read_twice<KramersMoyalStream>(
                            var, o->files, in, common, prov, ko.stream_above, true,
                            [&ko](std::size_t n, const estimators::Ranks* ranks) {
                                return std::make_unique<KramersMoyalStream>(ko, n, 256, ranks);
                            },
                            [&ko](const mapping::Series& whole) {
                                return estimators::kramers_moyal(whole, ko);
                            });
                        if (!out.empty()) report(out, prov, common, o->output, &s);
                        return 0;
                    }
                    auto s = var.series(o->files, in, common, prov);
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
                const VariableOptions var = o->var.given();
                const InputOptions in = o->in.given();
                auto one_component = [&o](std::size_t dim, const std::string& name) {
                    if (dim != 1)
                        throw InputError(o->files.front() + ": " + name + " has " +
                                         std::to_string(dim) +
                                         " components; the kinetics take one (one --column, or "
                                         "--components x)");
                };
                if (const auto k = var.components_known();
                    k && may_read_twice(var, o->files, in, false))
                    one_component(*k, "X");
                if (may_read_twice(var, o->files, in, false)) {
                    using estimators::KineticsStream;
                    auto [out, s] = read_twice<KineticsStream>(
                        var, o->files, in, common, prov, ko.stream_above, false,
                        [&ko](std::size_t n, const estimators::Ranks*) {
                            return std::make_unique<KineticsStream>(ko, n);
                        },
                        [&ko](const mapping::Series& whole) {
                            return estimators::kinetics(whole, ko);
                        });
                    one_component(s.dim, s.name);
                    if (!out.empty()) report(out, prov, common, o->output, &s);
                    return 0;
                }
                auto s = var.series(o->files, in, common, prov);
                one_component(s.dim, s.name);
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
