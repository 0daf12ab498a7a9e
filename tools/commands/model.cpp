// cg model RESULTS.h5: F(x) and D(x) of earlier runs as one smooth Fokker-Planck model;
// cg sde MODEL.h5: its Ito SDE run for many walkers, written as an H5MD trajectory that cg
// reads like any other (the round trip: the same estimators on the model's output).
#include "command.hpp"
#include "options.hpp"

#include "core/staged_file.hpp"
#include "io/h5md.hpp"
#include "model/fokker_planck_model.hpp"
#include "results/writers.hpp"
#include "sim/fokker_planck.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <iostream>
#include <limits>
#include <numeric>
#include <random>
#include <thread>

namespace cg::cli {

Command model_command() {
    struct Options {
        std::vector<std::string> files;
        std::string output, diffusion = "auto", lammps_table, gromacs_table;
        std::size_t nodes = 201, nodes_per_axis = 0;
        bool constant_diffusion = false;
        double kT = 0;
        int jacobian = 0;
        std::uint64_t draw = 0;
    };
    return {
        "model",
        "A Fokker-Planck model from earlier results: F(x) from a histogram and D(x) from "
        "Green-Kubo, the propagator or Kramers-Moyal, smoothed, with derivatives and errors",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            app.add_option("results", o->files,
                           "Results files (PREFIX.h5 of omega, gk, km, analyze)")
                ->required()
                ->check(CLI::ExistingFile);
            app.add_option("-o,--output", o->output,
                           "Write PREFIX.fokker-planck-model.csv and PREFIX.h5");
            app.add_option("--diffusion", o->diffusion,
                           "Where D(x) comes from: auto (Green-Kubo, else propagator, else "
                           "Kramers-Moyal), green-kubo, propagator, kramers-moyal")
                ->check(CLI::IsMember({"auto", "green-kubo", "propagator", "kramers-moyal"}));
            app.add_option("--nodes", o->nodes, "Points of the model's table")
                ->check(CLI::Range(std::size_t{3}, std::size_t{1000000}));
            app.add_option("--nodes-per-axis", o->nodes_per_axis,
                           "n-D model: nodes per axis (default about 121 in 2-D, 41 in 3-D, a "
                           "whole number per bin)")
                ->check(CLI::Range(std::size_t{3}, std::size_t{2001}));
            app.add_flag("--constant-diffusion", o->constant_diffusion,
                         "n-D model: one constant D tensor, the error-weighted mean of the bins' "
                         "values, in place of a fitted D(x)");
            app.add_option("--lammps-table", o->lammps_table,
                           "Also write the potential of mean force kT F(x) as a LAMMPS table "
                           "(bond_style table / pair_style table, keyword CG_PMF)");
            app.add_option("--gromacs-table", o->gromacs_table,
                           "Also write it as a GROMACS tabulated potential (.xvg: x, V, -V')");
            app.add_option("--kT", o->kT,
                           "Thermal energy in the table's energy unit (needed "
                           "by the exports)")
                ->check(positive_finite());
            app.add_option("--draw", o->draw,
                           "Write a model drawn from the fit's uncertainty with this seed (>= 1) "
                           "instead of the best fit: run several, each through cg sde, for the "
                           "spread the errors of F and D give what the model predicts")
                ->check(CLI::Range(std::uint64_t{1}, std::uint64_t{1} << 62));
            app.add_option("--jacobian", o->jacobian,
                           "X is a distance in this many dimensions: the exports leave out "
                           "the (d - 1) kT ln x of the volume element (3 for a pair "
                           "potential)")
                ->check(CLI::Range(0, 3));
            return [o, &common, &app]() -> int {
                if ((!o->lammps_table.empty() || !o->gromacs_table.empty()) && !(o->kT > 0))
                    throw InputError("--lammps-table and --gromacs-table need --kT (the "
                                     "thermal energy in the table's unit)");
                std::vector<results::Result> in;
                results::Provenance prov;
                prov.command = "model";
                prov.options = given_options(app);
                for (const auto& f : o->files) {
                    for (auto& r : results::read_hdf5(f))
                        in.push_back(std::move(r));
                    prov.add_input(f);
                }
                model::ModelOptions mo;
                mo.diffusion = o->diffusion;
                mo.nodes = o->nodes;
                mo.draw = o->draw;
                mo.nodes_per_axis = o->nodes_per_axis;
                mo.constant_diffusion = o->constant_diffusion;
                results::Result m;
                try {
                    m = model::fit_model(in, mo);
                } catch (const InputError& e) {
                    throw InputError(fmt::format("{}: {}", fmt::join(o->files, ", "), e.what()));
                }
                const bool nd = m.kind == "fokker-planck-model-nd";
                if (nd && (!o->lammps_table.empty() || !o->gromacs_table.empty()))
                    throw InputError("--lammps-table and --gromacs-table export a 1-D potential "
                                     "of mean force; this model is n-D");
                if (nd && (app.count("--nodes") || app.count("--jacobian")))
                    throw InputError(fmt::format("{} is for a 1-D model; this one is n-D (its "
                                                 "grid: --nodes-per-axis)",
                                                 app.count("--nodes") ? "--nodes" : "--jacobian"));
                if (!nd && (o->nodes_per_axis || o->constant_diffusion))
                    throw InputError(fmt::format("{} is for an n-D model; this one is 1-D",
                                                 o->nodes_per_axis ? "--nodes-per-axis"
                                                                   : "--constant-diffusion"));
                if (!o->lammps_table.empty() || !o->gromacs_table.empty()) {
                    const auto& x = m.columns.front().second;
                    if (o->jacobian > 0 && !(x.front() > 0))
                        throw InputError(fmt::format(
                            "--jacobian {}: X is a distance, but the model starts at {:g}",
                            o->jacobian, x.front()));
                    // The potential of mean force and its force, with the Jacobian out.
                    std::vector<double> e(x.size()), f(x.size());
                    for (std::size_t k = 0; k < x.size(); ++k) {
                        const double jac = o->jacobian > 0 ? (o->jacobian - 1) : 0;
                        e[k] = o->kT * (m.column("F")[k] + (jac > 0 ? jac * std::log(x[k]) : 0.0));
                        f[k] = -o->kT * (m.column("dF")[k] + (jac > 0 ? jac / x[k] : 0.0));
                    }
                    const double e0 = *std::min_element(e.begin(), e.end());
                    const std::string source = fmt::format(
                        "potential of mean force of {} from {} (kT = {:g}; {})", m.variable,
                        fmt::join(o->files, ", "), o->kT,
                        o->jacobian > 0
                            ? fmt::format("(d - 1) kT ln x of {}-D left out", o->jacobian)
                            : "no Jacobian term");
                    auto write = [&](const std::string& path, const std::string& text) {
                        StagedFiles staged;
                        const std::string tmp = staged.stage(path, o->files);
                        std::ofstream out(tmp);
                        out << text;
                        out.close();
                        if (!out) throw FileError(path, "cannot write the table");
                        staged.commit();
                        if (!common.quiet && !common.json) fmt::print("wrote {}\n", path);
                    };
                    if (!o->lammps_table.empty()) {
                        std::string t =
                            fmt::format("# cg model: {}\n\nCG_PMF\nN {}\n\n", source, x.size());
                        for (std::size_t k = 0; k < x.size(); ++k)
                            t += fmt::format("{} {:.10g} {:.10g} {:.10g}\n", k + 1, x[k], e[k] - e0,
                                             f[k]);
                        write(o->lammps_table, t);
                    }
                    if (!o->gromacs_table.empty()) {
                        std::string t =
                            fmt::format("# cg model: {}\n# columns: x, V(x), -V'(x) (GROMACS "
                                        "tabulated bonded potential: x in nm, V in kJ/mol)\n",
                                        source);
                        for (std::size_t k = 0; k < x.size(); ++k)
                            t += fmt::format("{:.10g} {:.10g} {:.10g}\n", x[k], e[k] - e0, f[k]);
                        write(o->gromacs_table, t);
                    }
                }
                report({std::move(m)}, prov, common, o->output, nullptr);
                return 0;
            };
        }};
}

Command sde_command() {
    struct Options {
        std::string model, output, scheme = "auto";
        std::vector<std::string> lower{"reflecting"}, upper{"reflecting"};
        std::size_t walkers = 256, every = 0;
        double time = 100, dt = 0, frame_time = 0;
        std::vector<double> start;
        std::uint64_t seed = 1;
        unsigned threads = 0;
    };
    return {
        "sde",
        "Run a Fokker-Planck model (cg model) as its Ito SDE for many walkers; writes an H5MD "
        "trajectory cg reads",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            app.add_option("model", o->model, "Model file (PREFIX.h5 of cg model)")
                ->required()
                ->check(CLI::ExistingFile);
            app.add_option("-o,--output", o->output,
                           "Write PREFIX.h5md (walkers as particles, X as x, or x, y, z for "
                           "an n-D model)");
            app.add_option("--walkers", o->walkers, "Independent walkers")
                ->check(CLI::Range(std::size_t{1}, std::size_t{100000000}));
            app.add_option("--time", o->time, "Time each walker runs (the model's time unit)")
                ->check(positive_finite());
            app.add_option("--dt", o->dt, "Time step (default: from the model's drift and D)")
                ->check(positive_finite());
            app.add_option("--every", o->every,
                           "Write a frame every this many steps (default: "
                           "about 2000 frames)")
                ->check(CLI::Range(std::size_t{1}, std::numeric_limits<std::size_t>::max()));
            app.add_option("--frame-time", o->frame_time,
                           "Write a frame every this much time (the MD's spacing, so that rates "
                           "count the same recrossings): the step is the default one or --dt "
                           "made to divide it")
                ->check(positive_finite());
            app.add_option("--start", o->start,
                           "Start every walker here (one value, or one per axis of an n-D "
                           "model), or give every walker its own (default: drawn from "
                           "exp(-F))")
                ->delimiter(',');
            app.add_option("--scheme", o->scheme,
                           "euler-maruyama, leimkuhler-matthews (constant D), or auto (the "
                           "second where D is constant)")
                ->check(CLI::IsMember({"auto", "euler-maruyama", "leimkuhler-matthews"}));
            for (auto [name, target] :
                 {std::pair{"--lower", &o->lower}, std::pair{"--upper", &o->upper}})
                app.add_option(name, *target,
                               "The end of the model's range: reflecting, "
                               "absorbing (exit times are reported) or periodic; for an n-D "
                               "model one for every axis, or one per axis (comma-separated)")
                    ->delimiter(',')
                    ->check(CLI::IsMember({"reflecting", "absorbing", "periodic"}));
            app.add_option("--seed", o->seed, "Random seed");
            app.add_option("--threads", o->threads, "Threads (default: the cores)");
            return [o, &common]() -> int {
                const auto results = results::read_hdf5(o->model);
                const results::Result* mr = nullptr;
                for (const auto& r : results)
                    if (r.kind == "fokker-planck-model" || r.kind == "fokker-planck-model-nd")
                        mr = &r;
                if (!mr)
                    throw InputError(o->model +
                                     ": holds no fokker-planck-model (cg model writes one)");
                // Both models as a grid model (the 1-D one keeps its own, faster integrator).
                const bool nd = mr->kind == "fokker-planck-model-nd";
                sim::FokkerPlanckModel m1;
                sim::FokkerPlanckGridModel m;
                if (nd) {
                    m = model::to_sde_grid_model(*mr);
                } else {
                    m1 = model::to_sde_model(*mr);
                    m.lo = {m1.lo}, m.hi = {m1.hi}, m.nodes = {m1.F.size()};
                    m.F = m1.F, m.D = m1.D, m.gradF = m1.dF, m.divD = m1.dD;
                }
                const std::size_t d = m.dim(), n = m.size();
                std::vector<double> a, b;
                m.coefficients(a, b);
                sim::FokkerPlanckOptions so;
                using Scheme = sim::FokkerPlanckOptions::Scheme;
                using Boundary = sim::FokkerPlanckOptions::Boundary;
                bool constant = true;
                double dmax = 0;
                for (std::size_t i = 0; i < n; ++i)
                    for (std::size_t k = 0; k < d * d; ++k) {
                        constant = constant && std::abs(m.D[i * d * d + k] - m.D[k]) <=
                                                   1e-12 * std::abs(m.D[(k / d) * (d + 1)]);
                        if (k % (d + 1) == 0) dmax = std::max(dmax, m.D[i * d * d + k]);
                    }
                so.scheme = o->scheme == "leimkuhler-matthews" || (o->scheme == "auto" && constant)
                                ? Scheme::leimkuhler_matthews
                                : Scheme::euler_maruyama;
                auto ends = [&](const std::vector<std::string>& given, const char* name) {
                    if (given.size() != 1 && given.size() != d)
                        throw InputError(fmt::format("{} has {} values for a {}-D model: one, or "
                                                     "one per axis",
                                                     name, given.size(), d));
                    std::vector<Boundary> out;
                    for (std::size_t k = 0; k < d; ++k) {
                        const std::string& e = given[given.size() == 1 ? 0 : k];
                        out.push_back(e == "absorbing"  ? Boundary::absorbing
                                      : e == "periodic" ? Boundary::periodic
                                                        : Boundary::reflecting);
                    }
                    return out;
                };
                so.lower_by_axis = ends(o->lower, "--lower");
                so.upper_by_axis = ends(o->upper, "--upper");
                // An absorbing end of an n-D model that no filled bin touches is out of the
                // walkers' reach: the domain ends before it.
                if (nd)
                    for (std::size_t k = 0; k < d; ++k)
                        for (int upper = 0; upper < 2; ++upper) {
                            if ((upper ? so.upper_by_axis[k] : so.lower_by_axis[k]) !=
                                Boundary::absorbing)
                                continue;
                            std::vector<std::size_t> cells(d);
                            std::size_t all = 1;
                            for (std::size_t ax = 0; ax < d; ++ax)
                                cells[ax] = m.nodes[ax] - 1, all *= cells[ax];
                            bool touches = false;
                            for (std::size_t c = 0; c < all && !touches; ++c) {
                                std::size_t rest = c, ik = 0;
                                for (std::size_t ax = d; ax-- > 0;) {
                                    if (ax == k) ik = rest % cells[ax];
                                    rest /= cells[ax];
                                }
                                touches = m.domain[c] && ik == (upper ? cells[k] - 1 : 0);
                            }
                            if (!touches)
                                warn(common,
                                     fmt::format("the absorbing {} end of {} ({:g}) has no filled "
                                                 "bin next to it: the model's domain (the "
                                                 "histogram's filled bins) ends before it, and "
                                                 "no walker can reach it",
                                                 upper ? "upper" : "lower", mr->columns[k].first,
                                                 upper ? m.hi[k] : m.lo[k]));
                        }
                so.lower = so.lower_by_axis[0], so.upper = so.upper_by_axis[0];
                // The default step: where the walkers are (F within 4 kT of its minimum) the
                // drift changes by at most 10 % per step (Euler-Maruyama's stationary bias is
                // then about 1 %: 1.3 % at 16 % in the double well of cg_bench_sde_order),
                // anywhere by at most half (stable; a steep wall at the edge of a distance's
                // range would otherwise set a step 20 times smaller), and a step's noise moves a
                // walker by at most a hundredth of the range. In n-D the slope is the largest
                // of the drift's derivatives between neighbouring nodes in the domain.
                double slope = 0, slope_all = 0, f_lowest = 1e300, range = 1e300;
                for (std::size_t i = 0; i < n; ++i)
                    f_lowest = std::min(f_lowest, m.F[i]);
                std::vector<std::size_t> stride(d, 1);
                for (std::size_t k = d; k-- > 1;)
                    stride[k - 1] = stride[k] * m.nodes[k];
                const auto& dom = nd ? mr->column("domain") : std::vector<double>{};
                for (std::size_t k = 0; k < d; ++k) {
                    range = std::min(range, m.hi[k] - m.lo[k]);
                    const double h = (m.hi[k] - m.lo[k]) / static_cast<double>(m.nodes[k] - 1);
                    for (std::size_t i = 0; i < n; ++i) {
                        if ((i / stride[k]) % m.nodes[k] + 1 == m.nodes[k]) continue;
                        const std::size_t j = i + stride[k];
                        if (nd && !(dom[i] != 0 && dom[j] != 0)) continue;
                        for (std::size_t r = 0; r < d; ++r) {
                            const double sl = std::abs(a[j * d + r] - a[i * d + r]) / h;
                            slope_all = std::max(slope_all, sl);
                            if (std::min(m.F[i], m.F[j]) <= f_lowest + 4)
                                slope = std::max(slope, sl);
                        }
                    }
                }
                const double default_dt = std::min({slope > 0 ? 0.1 / slope : 1e300,
                                                    slope_all > 0 ? 0.5 / slope_all : 1e300,
                                                    range * range / (2e4 * dmax)});
                so.dt = o->dt > 0 ? o->dt : default_dt;
                if (o->dt > o->time)
                    throw InputError(
                        fmt::format("--dt {:g} is longer than --time {:g}", o->dt, o->time));
                double every = 0;
                if (o->frame_time > 0) {
                    if (o->every)
                        throw InputError("--frame-time and --every both set the frame spacing: "
                                         "give one");
                    if (o->frame_time > o->time)
                        throw InputError(fmt::format("--frame-time {:g} is longer than --time {:g}",
                                                     o->frame_time, o->time));
                    const double k = o->frame_time / so.dt;
                    if (o->dt > 0 && std::abs(k - std::round(k)) > 1e-9 * k)
                        throw InputError(fmt::format("--frame-time {:g} is not a whole number "
                                                     "of steps of --dt {:g}",
                                                     o->frame_time, o->dt));
                    every = std::max(1.0, std::ceil(k - 1e-9));
                    so.dt = o->frame_time / every;
                }
                const double steps = std::ceil(o->time / so.dt - 1e-9);
                // Checked in floating point, before anything is cast or allocated.
                if (!(steps * static_cast<double>(o->walkers) <= 1e12))
                    throw InputError(fmt::format(
                        "--time {} at dt {:g} for {} walkers is {:.3g} walker-steps, hours at "
                        "about 2e7 per second and core: a larger {} (the default step is {:.3g}) "
                        "or a shorter --time",
                        o->time, so.dt, o->walkers, steps * static_cast<double>(o->walkers),
                        o->frame_time > 0 ? "--frame-time" : "--dt", default_dt));
                if (so.dt > 10 * default_dt)
                    warn(common, fmt::format("the step {:g} is {:.0f} times the default {:.3g}: "
                                             "the drift changes by more than its own size per "
                                             "step where the walkers are, and the stationary "
                                             "density is biased",
                                             so.dt, so.dt / default_dt, default_dt));
                if (o->time < so.dt)
                    warn(common, fmt::format("--time {:g} is shorter than one step ({:g}): the "
                                             "walkers run one step",
                                             o->time, so.dt));
                so.steps = static_cast<std::size_t>(steps);
                if (every == 0)
                    every = o->every ? static_cast<double>(o->every)
                                     : std::max(1.0, std::floor(steps / 2000));
                if (every > steps)
                    warn(common, fmt::format("a frame every {:g} steps in a run of {:g}: the "
                                             "trajectory holds the start only",
                                             every, steps));
                so.every = static_cast<std::size_t>(std::min(every, 1e18));
                const double frames = std::floor(steps / every) + 1;
                if (!o->output.empty() && frames * static_cast<double>(o->walkers) > 2.5e8)
                    throw InputError(fmt::format(
                        "{:g} frames of {} walkers is {:.3g} positions to keep: a longer "
                        "--frame-time or --every, fewer walkers or a shorter --time",
                        frames, o->walkers, frames * static_cast<double>(o->walkers)));
                so.seed = o->seed;
                so.threads =
                    o->threads ? o->threads : std::max(1u, std::thread::hardware_concurrency());
                // Start positions: given, or drawn from exp(-F) over the cells of the domain.
                std::vector<double> start;
                if (o->start.size() == d)
                    for (std::size_t w = 0; w < o->walkers; ++w)
                        start.insert(start.end(), o->start.begin(), o->start.end());
                else if (!o->start.empty()) {
                    if (o->start.size() != o->walkers * d)
                        throw InputError(fmt::format(
                            "--start has {} values for {} walkers of a {}-D model: give {}, or "
                            "{} per walker",
                            o->start.size(), o->walkers, d, d == 1 ? "one" : std::to_string(d),
                            d == 1 ? "one" : std::to_string(d)));
                    start = o->start;
                } else {
                    std::vector<double> cdf(n);
                    for (std::size_t i = 0; i < n; ++i)
                        cdf[i] = (i ? cdf[i - 1] : 0.0) +
                                 (nd && dom[i] == 0 ? 0.0 : std::exp(-(m.F[i] - f_lowest)));
                    std::mt19937_64 rng(o->seed ^ 0xA5A5A5A5ull);
                    std::uniform_real_distribution<double> u(0, cdf.back());
                    for (std::size_t w = 0; w < o->walkers; ++w) {
                        const auto k = static_cast<std::size_t>(
                            std::lower_bound(cdf.begin(), cdf.end(), u(rng)) - cdf.begin());
                        // 1-D: a node, jittered by half a spacing; n-D: a point of the cell
                        // whose lowest corner the node is (in the domain by construction).
                        for (std::size_t c = 0; c < d; ++c) {
                            const double h =
                                (m.hi[c] - m.lo[c]) / static_cast<double>(m.nodes[c] - 1);
                            std::size_t i = (k / stride[c]) % m.nodes[c];
                            const double f = u(rng) / cdf.back();
                            double x;
                            if (nd) {
                                i = std::min(i, m.nodes[c] - 2);
                                x = m.lo[c] + (static_cast<double>(i) + f) * h;
                            } else {
                                x = m.lo[c] + (static_cast<double>(i) + f - 0.5) * h;
                            }
                            start.push_back(std::clamp(x, m.lo[c], m.hi[c]));
                        }
                    }
                }
                sim::FokkerPlanckGridRun run;
                try {
                    if (nd) {
                        run = sim::run_fokker_planck(m, start, so);
                    } else {
                        auto r1 = sim::run_fokker_planck(m1, start, so);
                        run.walkers = r1.walkers, run.frames = r1.frames, run.dim = 1;
                        run.frame_time = r1.frame_time, run.seconds = r1.seconds;
                        run.x = std::move(r1.x), run.exit_time = std::move(r1.exit_time);
                        run.final_x = std::move(r1.final_x);
                    }
                } catch (const InputError& e) {
                    throw InputError(fmt::format("{}: {}", o->model, e.what()));
                }
                // Exit times, where an end absorbs.
                std::size_t absorbed = 0;
                double s1 = 0, s2 = 0, done = 0;
                for (double t : run.exit_time) {
                    if (std::isfinite(t)) ++absorbed, s1 += t, s2 += t * t;
                    done +=
                        std::isfinite(t) ? std::round(t / so.dt) : static_cast<double>(so.steps);
                }
                nlohmann::json summary{
                    {"model", o->model},
                    {"walkers", o->walkers},
                    {"dt", so.dt},
                    {"steps", so.steps},
                    {"frames", run.frames},
                    {"frame_time", run.frame_time},
                    {"scheme", so.scheme == Scheme::leimkuhler_matthews ? "leimkuhler-matthews"
                                                                        : "euler-maruyama"},
                    {"seconds", run.seconds},
                    {"walker_steps_per_second", run.seconds > 0 ? done / run.seconds : 0.0},
                };
                if (nd) summary["refused_steps"] = run.refused;
                bool absorbing = false;
                for (std::size_t k = 0; k < d; ++k)
                    absorbing = absorbing || so.lower_by_axis[k] == Boundary::absorbing ||
                                so.upper_by_axis[k] == Boundary::absorbing;
                if (absorbing && absorbed == 0) {
                    const std::string w = fmt::format("no walker was absorbed within --time {}: no "
                                                      "exit time",
                                                      o->time);
                    summary["warnings"].push_back(w);
                    warn(common, w);
                }
                if (absorbing) {
                    summary["absorbed"] = absorbed;
                    const double k = static_cast<double>(absorbed);
                    if (absorbed == o->walkers && absorbed >= 2) {
                        const double mean = s1 / k;
                        summary["mean_exit_time"] = mean;
                        summary["mean_exit_time_error"] =
                            std::sqrt(std::max(0.0, (s2 / k - mean * mean) / (k - 1)));
                    } else if (absorbed >= 1) {
                        // Not every walker left: the mean of those that did is biased low. For
                        // exit times near exponential (a barrier), the likelihood's estimate of
                        // the mean counts the time of every walker over the exits.
                        const double total = s1 + static_cast<double>(o->walkers - absorbed) *
                                                      static_cast<double>(so.steps) * so.dt;
                        summary["mean_exit_time_censored"] = total / k;
                        summary["mean_exit_time_censored_error"] = total / k / std::sqrt(k);
                        const std::string w = fmt::format(
                            "{} of {} walkers were not absorbed within --time {}: no mean exit "
                            "time; mean_exit_time_censored = {:.4g} +- {:.2g} assumes exponential "
                            "exit times (a barrier); run longer for the mean itself",
                            o->walkers - absorbed, o->walkers, o->time, total / k,
                            total / k / std::sqrt(k));
                        summary["warnings"].push_back(w);
                        warn(common, w);
                    }
                }
                if (!o->output.empty() && run.frames) {
                    io::H5mdWriteOptions wo;
                    wo.creator = "cg sde";
                    io::H5mdWriter writer(o->output + ".h5md", wo);
                    Frame f;
                    f.natoms = o->walkers;
                    f.ids.resize(o->walkers);
                    std::iota(f.ids.begin(), f.ids.end(), 1);
                    f.types.assign(o->walkers, 1);
                    // A box three times the range on each axis of X (the others 3 times the
                    // smallest), so that no walker is near its faces.
                    std::array<double, 3> len{}, origin{};
                    for (std::size_t k = 0; k < 3; ++k) {
                        const double L = k < d ? m.hi[k] - m.lo[k] : range;
                        len[k] = 3 * L;
                        origin[k] = k < d ? m.lo[k] - L : -1.5 * L;
                    }
                    Box box = Box::orthogonal(len[0], len[1], len[2]);
                    box.origin = origin;
                    box.periodic = {false, false, false};
                    f.box = box;
                    f.wrapped = false;
                    f.positions.assign(3 * o->walkers, 0.0);
                    for (std::size_t fr = 0; fr < run.frames; ++fr) {
                        f.step = static_cast<std::int64_t>(fr * so.every);
                        f.time = static_cast<double>(fr) * run.frame_time;
                        for (std::size_t w = 0; w < o->walkers; ++w)
                            for (std::size_t k = 0; k < d; ++k) {
                                const double x = run.x[(fr * o->walkers + w) * d + k];
                                // An absorbed walker stays where it left.
                                if (std::isfinite(x)) f.positions[3 * w + k] = x;
                            }
                        writer.write(f);
                    }
                    writer.close();
                    summary["trajectory"] = o->output + ".h5md";
                }
                if (common.json) {
                    std::cout << summary.dump(1) << "\n";
                } else {
                    fmt::print("cg sde: {} walkers x {} steps of {:.4g} ({}), {:.3g} s, {:.3g} "
                               "walker-steps/s\n",
                               o->walkers, so.steps, so.dt, summary["scheme"].get<std::string>(),
                               run.seconds, summary["walker_steps_per_second"].get<double>());
                    if (nd)
                        fmt::print("{} steps refused at the edge of the model's domain ({:.2g} % "
                                   "of all)\n",
                                   run.refused,
                                   100.0 * static_cast<double>(run.refused) / std::max(1.0, done));
                    if (summary.contains("mean_exit_time_censored"))
                        fmt::print("mean exit time, censored estimate {:.5g} +- {:.2g} ({} of {} "
                                   "walkers absorbed)\n",
                                   summary["mean_exit_time_censored"].get<double>(),
                                   summary["mean_exit_time_censored_error"].get<double>(), absorbed,
                                   o->walkers);
                    if (summary.contains("mean_exit_time"))
                        fmt::print("mean exit time {:.5g} +- {:.2g} ({} of {} walkers absorbed)\n",
                                   summary["mean_exit_time"].get<double>(),
                                   summary["mean_exit_time_error"].get<double>(), absorbed,
                                   o->walkers);
                    if (summary.contains("trajectory"))
                        fmt::print("wrote {} ({} frames every {:.4g})\n",
                                   summary["trajectory"].get<std::string>(), run.frames,
                                   run.frame_time);
                }
                return 0;
            };
        },
        false};
}

} // namespace cg::cli
