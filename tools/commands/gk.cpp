// cg gk: Green-Kubo running integrals with automatic plateau detection, for a CG variable's Ẋ or
// a flux column, and the transport-coefficient presets of docs/physics.md §4
// (estimators/transport.hpp).
#include "cli.hpp"
#include "command.hpp"
#include "options.hpp"
#include "parallel.hpp"

#include "estimators/transport.hpp"

#include <fmt/format.h>

#include <algorithm>

namespace cg::cli {

Command gk_command() {
    struct Options {
        std::vector<std::string> files;
        std::string output;
        InputOptions in;
        VariableOptions var;
        EstimatorArgs gk{estimators::transport_schema()};
    };
    return {
        "gk",
        "Green-Kubo diffusion tensors and transport coefficients with automatic plateau detection",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            app.add_option("file", o->files,
                           "Trajectory or table; several files: the parts of one run, in order")
                ->required()
                ->check(CLI::ExistingFile);
            app.add_option("-o,--output", o->output, "Write PREFIX.green-kubo.csv and PREFIX.h5");
            o->in.add_to(app);
            o->var.add_to(app);
            o->gk.add_to(app);
            return [o, &common, &app]() -> int {
                results::Provenance prov;
                prov.command = "gk";
                prov.options = given_options(app);
                auto gk = estimators::transport_schema().make(o->gk.values());
                gk.window_source = "--window";
                const InputOptions in = o->in.given();
                VariableOptions var = o->var.given();
                if (!var.given("components")) var.spec.components.clear(); // the preset's
                const bool table = !var.columns.empty();
                gk.prepare(var.spec, table);
                if (var.spec.components.empty()) var.spec.components = "x";
                o->gk.check_bins(var.components_known());
                auto units_of = [](const mapping::Series& s) {
                    mapping::Series units;
                    units.x_unit = s.x_unit, units.time_unit = s.time_unit;
                    units.unwrapping = s.unwrapping;
                    units.ranks = s.ranks;
                    return units;
                };
                // Self-diffusion streams: the velocities of every atom are the largest series
                // cg maps, and a long run's would not fit in memory. Under mpirun the ranks
                // share its time blocks.
                const estimators::Ranks* ranks = parallel::ranks();
                const bool parallel = ranks && ranks->parallel();
                const bool streams =
                    estimators::TransportStream::applies(gk, table) && var.streams(o->files, in);
                // Other analyses under mpirun share out their frames when they are mapped
                // (VariableOptions::series) and run on rank 0; the self-diffusion preset's series
                // is per atom, too large to gather, and shares only its streamed route.
                if (parallel && gk.preset == "self-diffusion" &&
                    !(streams && gk.route == "green-kubo")) {
                    const std::string why = gk.route != "green-kubo" ? "--route " + gk.route
                                            : gk.conditional         ? "--conditional"
                                            : gk.in_memory           ? "--in-memory"
                                            : table                  ? "a table"
                                                                     : "this input";
                    throw InputError(fmt::format(
                        "under mpirun, cg gk shares out the frames of --preset self-diffusion by "
                        "the Green-Kubo route (velocities, frames selected by index), not {}: "
                        "run it without mpirun",
                        why));
                }
                if (streams) {
                    estimators::TransportStream st(gk, ranks);
                    VariableOptions::Stream stream{
                        [&st](std::size_t n) {
                            st.start(n);
                            return st.frames_to_read(n);
                        },
                        {256, [&st](const mapping::Series& c) { st.add(c); }},
                        false,
                        {}};
                    results::Provenance streamed = prov;
                    // Under mpirun each rank's warnings go to rank 0, which says each once.
                    RankWarnings held(parallel);
                    try {
                        auto s = var.series(o->files, in, common, streamed, &stream);
                        const auto units = units_of(s);
                        if (stream.declined) { // the frames not counted before reading: held
                            if (parallel)
                                throw InputError(fmt::format(
                                    "{}: under mpirun the ranks share out time blocks, which "
                                    "needs the frames counted before they are read: run "
                                    "without mpirun",
                                    stream.why));
                            report(estimators::transport(std::move(s), gk, table), streamed, common,
                                   o->output, &units);
                            return 0;
                        }
                        auto results = st.finish(std::move(s));
                        if (parallel) {
                            held.say(*ranks, common);
                            if (ranks->rank != 0) return 0; // rank 0 reports
                        }
                        report(std::move(results), streamed, common, o->output, &units);
                        return 0;
                    } catch (const estimators::StreamPlanChanged& e) {
                        if (parallel)
                            throw InputError(fmt::format("{}: run without mpirun", e.what()));
                        warn(common, fmt::format("{}: {}", e.what(),
                                                 in.format == "lammps-run"
                                                     ? "the LAMMPS input is run again, its "
                                                       "series held whole"
                                                     : "read again, whole"));
                    }
                }
                auto s = var.series(o->files, in, common, prov);
                const auto units = units_of(s);
                report(estimators::transport(std::move(s), gk, table), prov, common, o->output,
                       &units);
                return 0;
            };
        }};
}

} // namespace cg::cli
