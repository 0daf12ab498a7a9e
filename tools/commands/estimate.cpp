// cg omega / cg drift / cg km: the equilibrium estimators on one variable, from the command line.
#include "command.hpp"
#include "options.hpp"
#include "parallel.hpp"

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

// The files' sizes and modification times, to tell whether they changed between two readings.
std::vector<std::pair<std::uintmax_t, std::filesystem::file_time_type>>
file_states(const std::vector<std::string>& files) {
    std::vector<std::pair<std::uintmax_t, std::filesystem::file_time_type>> out;
    for (const auto& f : files) {
        std::error_code e1, e2;
        out.emplace_back(std::filesystem::file_size(f, e1),
                         std::filesystem::last_write_time(f, e2));
    }
    return out;
}

// A file rewritten or cut since `before` (a file that only grew, a run still writing it, is read
// to its first reading's frames): an InputError naming it.
void check_unchanged(
    const std::vector<std::string>& files,
    const std::vector<std::pair<std::uintmax_t, std::filesystem::file_time_type>>& before) {
    const auto now = file_states(files);
    for (std::size_t k = 0; k < files.size(); ++k) {
        const bool shorter = now[k].first < before[k].first,
                   rewritten = now[k].first == before[k].first && now[k].second != before[k].second;
        if (shorter || rewritten)
            throw InputError(fmt::format(
                "{}: the file {} between cg's two readings of it (a large series is read twice): "
                "run cg again on the file as it is now, or on a copy that stays",
                files[k], shorter ? "became shorter" : "was written again"));
    }
}

// An estimator on a trajectory's variable mapped in chunks: held whole where the series takes
// at most stream_above MB (one reading, `held`), else read twice by the stream that `make` gives
// for the number of frames (survey() of every chunk, then count(), then finish()), the second
// reading quiet (its warnings were said by the first). Ẋ is held (and counted in the megabytes)
// only `with_xdot`. Under mpirun it is always read twice, each rank its own range of the frames
// (the stream shares its work among them), and rank 0 reports: the results are empty on the
// others. Returns the results and the series' header.
template <class Stream>
std::pair<std::vector<results::Result>, mapping::Series> read_twice(
    const VariableOptions& var, const std::vector<std::string>& files, const InputOptions& in,
    const Common& common, results::Provenance& prov, std::size_t stream_above, bool with_xdot,
    const std::function<std::unique_ptr<Stream>(std::size_t, const estimators::Ranks*)>& make,
    const std::function<results::Result(const mapping::Series&)>& held) {
    const estimators::Ranks* ranks = parallel::ranks();
    const bool parallel = ranks && ranks->parallel();
    // A rank's share: the frames [n k / K, n (k + 1) / K), at least 2 each.
    auto share = [ranks, parallel, &files](std::size_t n) {
        if (!parallel) return std::pair<std::size_t, std::size_t>{0, n};
        if (n < 2 * ranks->size)
            throw InputError(fmt::format("{}: {} frames selected for {} ranks: each rank needs "
                                         "at least 2 (run with fewer ranks)",
                                         files.front(), n, ranks->size));
        return std::pair<std::size_t, std::size_t>{n * ranks->rank / ranks->size,
                                                   n * (ranks->rank + 1) / ranks->size};
    };
    std::size_t expected = 0;
    bool decided = false, holding = true, every_xdot = true;
    std::vector<double> x, xdot, a;
    std::unique_ptr<Stream> stream;
    double mb = 0;
    VariableOptions::Stream first{
        [&expected, &share](std::size_t n) {
            expected = n;
            return share(n);
        },
        {256,
         [&](const mapping::Series& c) {
             if (!decided) { // the first chunk gives the shape
                 decided = true;
                 const auto per_frame =
                     static_cast<double>(c.x.size() + (with_xdot ? c.xdot.size() : 0) +
                                         c.a.size()) /
                     static_cast<double>(std::max<std::size_t>(c.frames, 1));
                 mb = 8e-6 * static_cast<double>(expected) * per_frame;
                 holding = !parallel && mb <= static_cast<double>(stream_above);
                 if (!holding) stream = make(expected, ranks);
             }
             if (!holding) return stream->survey(c);
             x.insert(x.end(), c.x.begin(), c.x.end());
             every_xdot = every_xdot && c.xdot.size() == c.x.size();
             if (with_xdot) xdot.insert(xdot.end(), c.xdot.begin(), c.xdot.end());
             a.insert(a.end(), c.a.begin(), c.a.end());
         }},
        false,
        {},
        true,
        true};
    // Under mpirun each rank's warnings go to rank 0, which says each once.
    RankWarnings warnings(parallel);
    const auto states = file_states(files);
    auto s = var.series(files, in, common, prov, &first);
    if (first.declined) {
        // The frames not counted before reading: read once, whole (under mpirun by rank 0
        // alone, the other ranks ended), said where it matters.
        warnings.release(common);
        const double whole =
            8e-6 * static_cast<double>(s.x.size() + (with_xdot ? s.xdot.size() : 0) + s.a.size());
        if (parallel)
            warn(common, fmt::format("under mpirun, {}: rank 0 reads it alone", first.why));
        else if (whole > static_cast<double>(stream_above))
            warn(common, fmt::format("{}: the series ({:.3g} MB) is held in memory, not streamed",
                                     first.why, whole));
        return {{held(s)}, std::move(s)};
    }
    if (holding) {
        s.x = std::move(x);
        // Velocities that stop part way (H5MD) leave no Ẋ, as the series mapped whole.
        if (with_xdot && every_xdot) s.xdot = std::move(xdot);
        s.a = std::move(a);
    }
    if (holding) return {{held(s)}, std::move(s)};
    // The frames of the first reading: a file that has grown since (a run still writing it) is
    // read to there again. A stream that looks ahead (km's lags) reads past its rank's share.
    VariableOptions::Stream second{[&share, &stream, expected](std::size_t) {
                                       auto range = share(expected);
                                       if constexpr (requires { stream->reach(); })
                                           range.second =
                                               std::min(expected, range.second + stream->reach());
                                       return range;
                                   },
                                   {256, [&stream](const mapping::Series& c) { stream->count(c); }},
                                   false,
                                   {}};
    // A stream that needs the first reading's header before it counts (kinetics: the spacing).
    if constexpr (requires { stream->between(s); }) stream->between(s);
    Common quiet = common;
    quiet.quiet = true;
    results::Provenance again;
    check_unchanged(files, states);
    (void)var.series(files, in, quiet, again, &second);
    check_unchanged(files, states);
    if (second.declined)
        throw InputError(files.front() +
                         ": the second reading could not be streamed: " + second.why);
    // The stream's own result, with the header of the reading where it takes one (its times).
    results::Result r = [&] {
        if constexpr (requires { stream->finish(s); })
            return stream->finish(s);
        else
            return stream->finish();
    }();
    if (parallel) {
        warnings.say(*ranks, common);
        if (ranks->rank != 0) return {{}, std::move(s)};
        s.frames = expected;
        r.info.emplace_back("ranks", fmt::format("{} (MPI): each read its share of the frames "
                                                 "twice and summed its counts, rank 0 reduced "
                                                 "them",
                                                 ranks->size));
    }
    r.info.emplace_back("memory",
                        fmt::format("streamed: read twice in chunks of 256 frames (held whole, "
                                    "the series of {} frames x {} copies would take {:.3g} MB)",
                                    expected, s.replicas, mb));
    return {{std::move(r)}, std::move(s)};
}

// Whether a command reads its trajectory twice where the series is large: not in-situ (a second
// reading would run LAMMPS again), and under mpirun only where its stream shares the work among
// the ranks (`shared`); else the ranks share one reading (VariableOptions::series).
bool may_read_twice(const VariableOptions& var, const std::vector<std::string>& files,
                    const InputOptions& in, bool shared) {
    const auto* ranks = parallel::ranks();
    return (shared || !(ranks && ranks->parallel())) && in.format != "lammps-run" &&
           var.streams(files, in);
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
                const InputOptions in = o->in.given();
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
