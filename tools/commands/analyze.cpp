// cg analyze SCENE.toml: one variable, every estimator the scene names, one pass over the input.
// The scene reference is in docs/guide.md; unknown keys and wrong types are errors naming the
// key and its line.
#include "command.hpp"
#include "options.hpp"

#include "core/strings.hpp"
#include "estimators/canonical.hpp"
#include "estimators/conditional.hpp"
#include "estimators/histogram.hpp"
#include "estimators/kramers_moyal.hpp"
#include "estimators/propagator.hpp"
#include "io/table.hpp"
#include "io/topology.hpp"
#include "scene.hpp"
#include "transport.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fmt/ranges.h>
#include <toml++/toml.h>

#include <filesystem>
#include <map>
#include <set>

namespace cg::cli {

namespace {

const std::map<std::string, std::set<std::string>>& analyze_sections() {
    static const std::map<std::string, std::set<std::string>> known = {
        {"input", {"file", "format", "particles", "timestep", "begin", "end", "stride"}},
        {"variable",
         {"column", "finite_difference", "kind", "select", "select_b", "components", "per_molecule",
          "index", "trajectory_group", "topology", "atom_style", "masses", "unwrap", "cells",
          "field", "energy_column"}},
        {"histogram", {"bins", "range", "kT", "min_count"}},
        {"canonical", {"grid", "min_effective"}},
        {"drift", {"bins", "range"}},
        {"kramers_moyal", {"bins", "range", "lags"}},
        {"propagator", {"bins", "range", "lags", "min_count"}},
        {"average", {"of", "bins", "range", "canonical"}},
        {"green_kubo",
         {"preset", "route", "max_lag", "blocks", "prefactor", "flux", "volume", "kT", "heat_flux",
          "yeh_hummer_eta", "box_length", "conditional", "bins", "range", "invariants", "window"}},
        {"output", {"prefix"}},
    };
    return known;
}

std::vector<estimators::Axis> axes_of(const Scene& s, const char* section, std::size_t dim,
                                      std::vector<std::size_t> bins) {
    auto ranges = s.list<double>(section, "range");
    if (ranges.empty()) return {};
    if (ranges.size() != 2 * dim)
        throw InputError(fmt::format("{}: [{}] range needs {} numbers (lo, hi per component)",
                                     s.path(), section, 2 * dim));
    std::vector<estimators::Axis> out;
    for (std::size_t d = 0; d < dim; ++d) {
        const double lo = ranges[2 * d], hi = ranges[2 * d + 1];
        if (!std::isfinite(lo) || !std::isfinite(hi) || !(hi > lo))
            throw InputError(fmt::format("{}: [{}] range {} .. {}: finite numbers with hi > lo",
                                         s.path(), section, lo, hi));
        out.push_back({lo, hi, bins.size() == dim ? bins[d] : bins.front()});
    }
    return out;
}

} // namespace

Command analyze_command() {
    struct Options {
        std::string scene, output;
    };
    return {
        "analyze",
        "Run a scene file: one variable, every estimator it names, one pass over the input",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            app.add_option("scene", o->scene, "Scene file (TOML)")
                ->required()
                ->check(CLI::ExistingFile);
            app.add_option("-o,--output", o->output, "Output prefix (overrides [output] prefix)");
            return [o, &common]() -> int {
                Scene s(o->scene, analyze_sections(), "input");
                results::Provenance prov;
                prov.command = "analyze " + o->scene;
                prov.options = nlohmann::json::parse(s.dump());
                prov.add_input(o->scene);
                if (!s.has("histogram") && !s.has("canonical") && !s.has("drift") &&
                    !s.has("average") && !s.has("kramers_moyal") && !s.has("propagator") &&
                    !s.has("green_kubo"))
                    throw InputError(o->scene +
                                     ": the scene names no estimator ([histogram], [canonical], "
                                     "[drift], [average], [kramers_moyal], [propagator], "
                                     "[green_kubo])");
                std::string file = s.file(s.get<std::string>("input", "file").value_or(""));
                if (file == s.file(""))
                    throw InputError(o->scene + ": [input] needs file = \"...\"");
                // The variable.
                InputOptions in;
                in.format = s.get<std::string>("input", "format").value_or("");
                in.timestep = s.get<double>("input", "timestep").value_or(0);
                if (s.get<double>("input", "timestep") &&
                    (!(in.timestep > 0) || !std::isfinite(in.timestep)))
                    throw InputError(
                        fmt::format("{}: [input] timestep = {}: a finite number above 0", o->scene,
                                    in.timestep));
                in.particles = s.get<std::string>("input", "particles").value_or("");
                CLI::App dummy; // frame selection from the scene rather than the command line
                in.add_to(dummy);
                std::vector<std::string> args;
                for (const char* k : {"begin", "end", "stride"})
                    if (auto v = s.get<std::size_t>("input", k)) {
                        args.push_back(std::to_string(*v));
                        args.push_back(std::string("--") + k);
                    }
                dummy.parse(args);
                VariableOptions var;
                var.columns = s.list<std::string>("variable", "column");
                var.finite_difference =
                    s.get<bool>("variable", "finite_difference").value_or(false);
                var.spec.kind = s.get<std::string>("variable", "kind").value_or("position");
                var.spec.select = s.get<std::string>("variable", "select").value_or("all");
                var.spec.select_b = s.get<std::string>("variable", "select_b").value_or("");
                // Empty: the default, x, or a preset's (self-diffusion: xyz).
                var.spec.components = s.get<std::string>("variable", "components").value_or("");
                var.spec.per_molecule = s.get<bool>("variable", "per_molecule").value_or(false);
                if (auto v = s.get<std::string>("variable", "index"))
                    var.spec.index_file = s.file(*v);
                if (auto v = s.get<std::string>("variable", "topology")) var.topology = s.file(*v);
                var.atom_style = s.get<std::string>("variable", "atom_style").value_or("");
                var.spec.trajectory_group =
                    s.get<std::string>("variable", "trajectory_group").value_or("");
                var.masses = s.list<std::string>("variable", "masses");
                // Distributions in space bin positions in the box; displacements (km, gk) need
                // them unwrapped.
                var.spec.unwrap = s.get<std::string>("variable", "unwrap")
                                      .value_or(s.has("kramers_moyal") || s.has("propagator") ||
                                                        s.has("green_kubo")
                                                    ? "auto"
                                                    : "wrap");
                // Both in one scene: the displacements take X unwrapped, Omega, drift and <A>^x
                // bin it folded into the box (unless the scene names an unwrapping).
                var.spec.also_wrapped = !s.get<std::string>("variable", "unwrap") &&
                                        var.spec.unwrap == "auto" &&
                                        (s.has("histogram") || s.has("canonical") ||
                                         s.has("drift") || s.has("average"));
                var.averaged = s.list<std::string>("average", "of");
                if (auto c = s.list<std::size_t>("variable", "cells"); !c.empty()) {
                    if (c.size() != 3)
                        throw InputError(o->scene + ": [variable] cells = [nx, ny, nz]");
                    var.spec.cells = {c[0], c[1], c[2]};
                }
                var.spec.field = s.get<std::string>("variable", "field").value_or("mass");
                var.spec.energy_column =
                    s.get<std::string>("variable", "energy_column").value_or("");
                if (s.has("average") && var.averaged.empty())
                    throw InputError(o->scene + ": [average] needs of = [\"column\", ...]");
                // Every option is read (and type-checked) before the input is.
                estimators::HistogramOptions ho;
                if (auto b = s.list<std::size_t>("histogram", "bins"); !b.empty()) ho.bins = b;
                if (auto kT = s.get<double>("histogram", "kT")) ho.kT = *kT;
                if (auto m = s.get<std::size_t>("histogram", "min_count")) ho.min_count = *m;
                estimators::CanonicalOptions co;
                if (auto g = s.get<std::size_t>("canonical", "grid")) co.grid = *g;
                if (auto m = s.get<double>("canonical", "min_effective")) co.min_effective = *m;
                estimators::ConditionalOptions dro;
                if (auto b = s.list<std::size_t>("drift", "bins"); !b.empty()) dro.bins = b;
                estimators::KramersMoyalOptions ko;
                if (auto b = s.list<std::size_t>("kramers_moyal", "bins"); !b.empty()) ko.bins = b;
                if (auto l = s.list<std::size_t>("kramers_moyal", "lags"); !l.empty()) ko.lags = l;
                for (const char* sec : {"kramers_moyal", "propagator"})
                    if (s.has(sec, "lags") && s.list<std::size_t>(sec, "lags").empty())
                        throw InputError(fmt::format("{}: [{}] lags = []: give at least one lag "
                                                     "(frames), or leave the key out for the "
                                                     "defaults",
                                                     o->scene, sec));
                estimators::PropagatorOptions po;
                if (auto b = s.list<std::size_t>("propagator", "bins"); !b.empty()) po.bins = b;
                if (auto l = s.list<std::size_t>("propagator", "lags"); !l.empty()) po.lags = l;
                if (auto m = s.get<std::size_t>("propagator", "min_count")) po.min_count = *m;
                s.list<double>("propagator", "range");
                std::string prefix = o->output.empty()
                                         ? s.get<std::string>("output", "prefix").value_or("")
                                         : o->output;
                s.list<double>("histogram", "range");
                s.list<double>("drift", "range");
                s.list<double>("kramers_moyal", "range");
                s.list<double>("average", "range");
                estimators::ConditionalOptions avo;
                if (auto b = s.list<std::size_t>("average", "bins"); !b.empty()) avo.bins = b;
                const bool average_canonical = s.get<bool>("average", "canonical").value_or(false);
                GreenKuboRequest gk;
                if (s.has("green_kubo")) {
                    const char* g = "green_kubo";
                    gk.preset = s.get<std::string>(g, "preset").value_or("none");
                    gk.route = s.get<std::string>(g, "route").value_or("green-kubo");
                    for (const auto& [value, allowed] :
                         {std::pair{gk.preset,
                                    std::vector<std::string>{"none", "self-diffusion", "viscosity",
                                                             "thermal-conductivity"}},
                          std::pair{gk.route, std::vector<std::string>{"green-kubo", "einstein"}}})
                        if (std::find(allowed.begin(), allowed.end(), value) == allowed.end())
                            throw InputError(fmt::format("{}: [green_kubo] '{}' is not one of "
                                                         "{}",
                                                         o->scene, value,
                                                         fmt::join(allowed, ", ")));
                    gk.max_lag = s.get<std::size_t>(g, "max_lag").value_or(0);
                    gk.blocks = s.get<std::size_t>(g, "blocks").value_or(0);
                    if (s.has(g, "window")) {
                        auto w = s.list<double>(g, "window");
                        if (w.size() != 2)
                            throw InputError(o->scene + ": [green_kubo] window = [START, END] (two "
                                                        "numbers, units of tau)");
                        gk.window = fmt::format("{}:{}", w[0], w[1]);
                        gk.window_source = o->scene + ": [green_kubo] window";
                    }
                    gk.prefactor = s.get<double>(g, "prefactor").value_or(1.0);
                    gk.flux_columns = s.get<bool>(g, "flux").value_or(false);
                    gk.volume = s.get<double>(g, "volume").value_or(0);
                    gk.kT = s.get<double>(g, "kT").value_or(0);
                    gk.heat_flux = s.get<std::string>(g, "heat_flux").value_or("JV");
                    if (gk.heat_flux != "JV" && gk.heat_flux != "J")
                        throw InputError(o->scene + ": [green_kubo] heat_flux is \"JV\" or \"J\"");
                    gk.yeh_hummer_eta = s.get<double>(g, "yeh_hummer_eta").value_or(0);
                    gk.box_length = s.get<double>(g, "box_length").value_or(0);
                    gk.conditional = s.get<bool>(g, "conditional").value_or(false);
                    if (auto b = s.list<std::size_t>(g, "bins"); !b.empty()) gk.bins = b;
                    s.list<double>(g, "range");
                    gk.invariants = s.matrix(g, "invariants");
                    gk.prepare(var);
                }
                if (var.spec.components.empty()) var.spec.components = "x";

                auto series = var.series(file, in, dummy, common, prov);
                // The series the equilibrium estimators bin: X folded into the box when the
                // mapping kept it so.
                mapping::Series binned_copy;
                if (!series.x_wrapped.empty()) {
                    binned_copy = series;
                    binned_copy.x = std::move(binned_copy.x_wrapped);
                    binned_copy.unwrapping =
                        "wrapped into the box for the distributions; unwrapped (" +
                        series.unwrapping + ") for the displacements";
                    series.x_wrapped.clear();
                }
                const mapping::Series& binned = binned_copy.x.empty() ? series : binned_copy;
                std::vector<results::Result> out;
                if (s.has("histogram") || s.has("canonical")) {
                    ho.axes = axes_of(s, "histogram", series.dim, ho.bins);
                    out.push_back(estimators::histogram(binned, ho));
                }
                if (s.has("canonical")) {
                    auto hist = out.front();
                    out.push_back(estimators::canonical(binned, co, &hist));
                }
                if (s.has("drift")) {
                    dro.axes = axes_of(s, "drift", series.dim, dro.bins);
                    out.push_back(estimators::drift(binned, dro));
                }
                if (s.has("average")) {
                    avo.axes = axes_of(s, "average", series.dim, avo.bins);
                    out.push_back(estimators::conditional_average(
                        binned, series.a, series.a_names.size(), series.a_names, avo));
                    if (average_canonical) {
                        estimators::CanonicalOptions cao;
                        cao.at = out.back().columns.front().second;
                        out.push_back(estimators::canonical(binned, cao));
                    }
                }
                if (&binned != &series)
                    for (auto& r : out)
                        r.info.emplace_back("unwrapping", "wrapped into the box (each centre "
                                                          "folded after its group is made whole)");
                if (s.has("kramers_moyal")) {
                    ko.axes = axes_of(s, "kramers_moyal", series.dim, ko.bins);
                    out.push_back(estimators::kramers_moyal(series, ko));
                }
                if (s.has("propagator")) {
                    po.axes = axes_of(s, "propagator", series.dim, po.bins);
                    out.push_back(estimators::propagator(series, po));
                }
                if (s.has("green_kubo")) {
                    gk.axes = axes_of(s, "green_kubo", series.dim, gk.bins);
                    for (auto& r : gk.run(series, !var.columns.empty()))
                        out.push_back(std::move(r));
                }
                // Both routes to D on the same variable: they must agree.
                results::Result *km = nullptr, *gkr = nullptr, *prop = nullptr;
                for (auto& r : out)
                    if (r.kind == "kramers-moyal")
                        km = &r;
                    else if (r.kind == "propagator")
                        prop = &r;
                    else if (r.kind == "green-kubo")
                        gkr = &r;
                if (km && gkr && series.dim == 1) estimators::cross_check(*km, *gkr);
                if (prop && gkr) estimators::cross_check_propagator(*prop, *gkr);
                report(out, prov, common, prefix, &series, true);
                return 0;
            };
        }};
}

} // namespace cg::cli
