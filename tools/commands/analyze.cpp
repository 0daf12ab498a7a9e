// cg analyze SCENE.toml: one variable, every estimator the scene names, one pass over the input.
// The scene reference is in docs/guide.md; unknown keys and wrong types are errors naming the
// key and its line.
#include "command.hpp"
#include "options.hpp"
#include "parallel.hpp"
#include "read_twice.hpp"

#include "core/strings.hpp"
#include "estimators/canonical.hpp"
#include "estimators/conditional.hpp"
#include "estimators/histogram.hpp"
#include "estimators/kramers_moyal.hpp"
#include "estimators/propagator.hpp"
#include "estimators/transport.hpp"
#include "io/table.hpp"
#include "io/topology.hpp"
#include "scene.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fmt/ranges.h>
#include <toml++/toml.h>

#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <tuple>

namespace cg::cli {

namespace {

// The estimators a scene may name, as sections.
const std::vector<const estimators::Descriptor*>& scene_estimators() {
    static const std::vector<const estimators::Descriptor*> all = {
        &estimators::histogram_schema(),     &estimators::canonical_schema(),
        &estimators::drift_schema(),         &estimators::average_schema(),
        &estimators::kramers_moyal_schema(), &estimators::propagator_schema(),
        &estimators::transport_schema(),
    };
    return all;
}

// The sections of a scene and their keys: the estimators' from their descriptors.
const std::map<std::string, std::set<std::string>>& analyze_sections() {
    static const auto known = [] {
        std::map<std::string, std::set<std::string>> m = {{"input", {"file"}},
                                                          {"output", {"prefix"}}};
        for (const estimators::Descriptor* d :
             {static_cast<const estimators::Descriptor*>(&input_schema()),
              static_cast<const estimators::Descriptor*>(&variable_schema())})
            for (const auto& o : d->options)
                m[d->name].insert(o.key);
        for (const auto* d : scene_estimators())
            for (const auto& o : d->options)
                m[d->name].insert(o.key);
        return m;
    }();
    return known;
}

} // namespace

Command analyze_command() {
    struct Options {
        std::string scene, output;
        std::optional<std::size_t> stream_above;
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
            app.add_option("--stream-above", o->stream_above,
                           "Megabytes of series above which the scene is read in chunks "
                           "(overrides the sections' stream_above; 0: always)");
            return [o, &common]() -> int {
                Scene s(o->scene, analyze_sections(), "input");
                results::Provenance prov;
                prov.command = "analyze " + o->scene;
                prov.options = nlohmann::json::parse(s.dump());
                prov.add_input(o->scene);
                bool any = false;
                std::vector<std::string> names;
                for (const auto* d : scene_estimators()) {
                    any = any || s.has(d->name.c_str());
                    names.push_back("[" + d->name + "]");
                }
                if (!any)
                    throw InputError(fmt::format("{}: the scene names no estimator ({})", o->scene,
                                                 fmt::join(names, ", ")));
                // One file, or the parts of a run in order: file = ["part1.dump", "part2.dump"].
                std::vector<std::string> files;
                for (const auto& f : s.list<std::string>("input", "file"))
                    files.push_back(s.file(f));
                if (files.empty() || files.front() == s.file(""))
                    throw InputError(o->scene + ": [input] needs file = \"...\" (or a list of "
                                                "the parts of one run)");
                // The input and the variable: their descriptors, as on the command line.
                const auto in_values = scene_values(s, input_schema());
                const auto var_values = scene_values(s, variable_schema());
                const InputOptions in = input_schema().make(in_values);
                in.check("[input] begin", "end", "[input] time_begin", "time_end");
                VariableOptions var = variable_schema().make(var_values);
                // Paths in a scene are relative to it.
                if (var_values.contains("index")) var.spec.index_file = s.file(var.spec.index_file);
                if (var_values.contains("topology")) var.topology = s.file(var.topology);
                // Empty: the default, x, or a preset's (self-diffusion: xyz).
                if (!var_values.contains("components")) var.spec.components.clear();
                // Distributions in space bin positions in the box; displacements (km, gk) need
                // them unwrapped.
                if (!var.unwrap_given)
                    var.spec.unwrap =
                        s.has("kramers_moyal") || s.has("propagator") || s.has("green_kubo")
                            ? mapping::Unwrap::Auto
                            : mapping::Unwrap::Wrap;
                // Both in one scene: the displacements take X unwrapped, Omega, drift and <A>^x
                // bin it folded into the box (unless the scene names an unwrapping).
                var.spec.also_wrapped = !var.unwrap_given &&
                                        var.spec.unwrap == mapping::Unwrap::Auto &&
                                        (s.has("histogram") || s.has("canonical") ||
                                         s.has("drift") || s.has("average"));
                // Every option is read and checked before the input is.
                auto values = [&](const estimators::Descriptor& d) { return scene_values(s, d); };
                const auto ho =
                    estimators::histogram_schema().make(values(estimators::histogram_schema()));
                const auto co =
                    estimators::canonical_schema().make(values(estimators::canonical_schema()));
                const auto dro =
                    estimators::drift_schema().make(values(estimators::drift_schema()));
                const auto ko = estimators::kramers_moyal_schema().make(
                    values(estimators::kramers_moyal_schema()));
                const auto po =
                    estimators::propagator_schema().make(values(estimators::propagator_schema()));
                const auto avo =
                    estimators::average_schema().make(values(estimators::average_schema()));
                auto gk =
                    estimators::transport_schema().make(values(estimators::transport_schema()));
                gk.window_source = o->scene + ": [green_kubo] window";
                var.averaged = avo.of;
                if (s.has("green_kubo")) {
                    gk.prepare(var.spec, !var.columns.empty());
                    // The self-diffusion preset's velocity route keeps no positions; the other
                    // estimators of the scene need them.
                    for (const auto* d : scene_estimators())
                        if (d->name != "green_kubo" && s.has(d->name.c_str()))
                            var.spec.positions = true;
                }
                std::string prefix = o->output.empty()
                                         ? s.get<std::string>("output", "prefix").value_or("")
                                         : o->output;
                if (var.spec.components.empty()) var.spec.components = "x";
                for (const auto* d : scene_estimators())
                    if (s.has(d->name.c_str()))
                        check_bin_counts(values(*d), var.components_known(),
                                         fmt::format("{}: [{}] bins", o->scene, d->name),
                                         fmt::format("{}: [{}] range", o->scene, d->name));
                if (s.has("propagator") && po.axes.empty() &&
                    std::any_of(po.bins.begin(), po.bins.end(),
                                [](std::size_t b) { return b < 3; }))
                    throw InputError(fmt::format("{}: [propagator] bins = {}: the propagator "
                                                 "needs at least 3 bins",
                                                 o->scene, po.bins.front()));

                try { // the scene's variable, checked before its input is opened
                    mapping::check(var.spec);
                } catch (const InputError& e) {
                    throw InputError(o->scene + ": " + e.what());
                }
                // The scene held whole: X folded into the box for the equilibrium estimators
                // where the mapping kept it so.
                auto held = [&](mapping::Series& series) {
                    mapping::Series binned_copy;
                    if (!series.x_wrapped.empty()) {
                        binned_copy = series;
                        binned_copy.x = std::move(binned_copy.x_wrapped);
                        series.x_wrapped.clear();
                    }
                    const mapping::Series& binned = binned_copy.x.empty() ? series : binned_copy;
                    std::vector<results::Result> out;
                    if (s.has("histogram") || s.has("canonical"))
                        out.push_back(estimators::histogram(binned, ho));
                    if (s.has("canonical")) {
                        auto hist = out.front();
                        out.push_back(estimators::canonical(binned, co, &hist));
                    }
                    if (s.has("drift")) out.push_back(estimators::drift(binned, dro));
                    if (s.has("average")) {
                        out.push_back(estimators::conditional_average(
                            binned, series.a, series.a_names.size(), series.a_names, avo));
                        if (avo.canonical) {
                            estimators::CanonicalOptions cao;
                            cao.at = out.back().columns.front().second;
                            out.push_back(estimators::canonical(binned, cao));
                        }
                    }
                    if (&binned != &series)
                        for (auto& r : out)
                            r.info.emplace_back("unwrapping",
                                                "wrapped into the box (each centre folded after "
                                                "its group is made whole)");
                    if (s.has("kramers_moyal"))
                        out.push_back(estimators::kramers_moyal(series, ko));
                    if (s.has("propagator")) out.push_back(estimators::propagator(series, po));
                    if (s.has("green_kubo"))
                        for (auto& r : estimators::transport(series, gk, !var.columns.empty()))
                            out.push_back(std::move(r));
                    return out;
                };
                // Read in chunks (twice, three times for a canonical route) where the series is
                // large and every estimator named streams: the canonical routes and the
                // propagator on one process (the canonical routes of a 1-D X), and Green-Kubo
                // only by the self-diffusion preset (on one process). Above the smallest
                // stream_above of the sections named.
                const auto* ranks = parallel::ranks();
                const bool parallel = ranks && ranks->parallel();
                const bool gk_streams =
                    s.has("green_kubo") &&
                    estimators::TransportStream::applies(gk, !var.columns.empty()) && !parallel;
                // The canonical routes on one process, of a 1-D X.
                const bool canonical = s.has("canonical") || (s.has("average") && avo.canonical);
                const bool streams = (!canonical || (!parallel && var.components_known() == 1)) &&
                                     !(s.has("propagator") && parallel) &&
                                     (!s.has("green_kubo") || gk_streams) &&
                                     may_read_twice(var, files, in, true);
                std::vector<results::Result> out;
                mapping::Series series;
                bool read = false;
                if (streams) {
                    EstimatorsStream::Named named;
                    std::size_t above = std::numeric_limits<std::size_t>::max();
                    const estimators::CanonicalOptions cao; // at the bins of <A>^x
                    if (s.has("histogram") || s.has("canonical"))
                        named.histogram = &ho, above = std::min(above, ho.stream_above);
                    if (s.has("canonical"))
                        named.canonical = &co, above = std::min(above, co.stream_above);
                    if (s.has("average") && avo.canonical) named.average_canonical = &cao;
                    if (s.has("drift"))
                        named.drift = &dro, above = std::min(above, dro.stream_above);
                    if (s.has("average"))
                        named.average = &avo, above = std::min(above, avo.stream_above);
                    if (s.has("kramers_moyal"))
                        named.km = &ko, above = std::min(above, ko.stream_above);
                    if (s.has("propagator"))
                        named.propagator = &po, above = std::min(above, po.stream_above);
                    if (gk_streams) named.gk = &gk;
                    if (above == std::numeric_limits<std::size_t>::max())
                        above = 0; // Green-Kubo alone streams as cg gk does
                    if (o->stream_above) above = *o->stream_above;
                    const bool xdot = s.has("drift") || s.has("kramers_moyal") || gk_streams;
                    try {
                        std::tie(out, series) =
                            read_estimators(named, var, files, in, common, prov, above, xdot, held);
                        read = true;
                        if (out.empty()) return 0; // under mpirun, ranks but 0
                    } catch (const estimators::StreamPlanChanged& e) {
                        warn(common, fmt::format("{}: read again, whole", e.what()));
                    }
                }
                if (!read) {
                    series = var.series(files, in, common, prov);
                    out = held(series);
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
