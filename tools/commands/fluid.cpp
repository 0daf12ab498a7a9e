// cg fluid STATES.csv: a fluid's equation of state fitted to MD state points, with its viscosity
// and conductivity, as an SDPD scene for cg simulate (round trip (c) of docs/roundtrips.md).
#include "command.hpp"
#include "options.hpp"

#include "core/staged_file.hpp"
#include "io/text_parse.hpp"
#include "model/fluid_model.hpp"
#include "results/writers.hpp"

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <fstream>

namespace cg::cli {

namespace {

// A transport coefficient given as a number or as the results of cg gk (scalar `name`).
std::pair<double, double> coefficient(const std::string& text, const std::string& name,
                                      const std::string& option) {
    double v = 0;
    if (io::parse_number(std::string_view(text), v)) {
        if (!std::isfinite(v) || v < 0)
            throw InputError(fmt::format("{} {}: a finite number of at least 0", option, text));
        return {v, 0.0};
    }
    io::require_regular_file(text);
    for (const auto& r : results::read_hdf5(text))
        for (const auto& [k, x] : r.scalars)
            if (k == name && r.kind == "green-kubo") {
                double e = 0;
                for (const auto& [k2, x2] : r.scalars)
                    if (k2 == name + "_error") e = x2;
                if (!std::isfinite(x) || x < 0)
                    throw InputError(fmt::format("{} {}: its {} is {:g}", option, text, name, x));
                if (r.note(name + "_flag") != "ok" && !r.note(name + "_flag").empty())
                    throw InputError(fmt::format("{} {}: its {} is flagged {}: no value to use "
                                                 "(give a number if you accept one)",
                                                 option, text, name, r.note(name + "_flag")));
                return {x, e};
            }
    throw InputError(fmt::format("{} {}: no {} in these results (cg gk --preset {})", option, text,
                                 name, name == "eta" ? "viscosity" : "thermal-conductivity"));
}

} // namespace

Command fluid_command() {
    struct Options {
        std::string states, output, eta, kappa;
        double density = 0, temperature = 0, particle_mass = 0, box = 0, h_ratio = 2.5;
        double frame_time = 0, run_time = 0;
        std::size_t particles = 10, table_points = 81;
    };
    return {
        "fluid",
        "An SDPD model of a fluid: its entropy s(e, rho) fitted to MD state points (NVE runs' "
        "rho, T, P, e), its viscosity and conductivity, written as a cg simulate scene",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            app.add_option("states", o->states,
                           "CSV of state points: rho, T, P, e (per unit mass) and optionally "
                           "T_error, P_error")
                ->required()
                ->check(CLI::ExistingFile);
            app.add_option("-o,--output", o->output,
                           "Write PREFIX.toml (the scene), PREFIX.eos.txt (its table), "
                           "PREFIX.fluid.csv and PREFIX.h5")
                ->required();
            app.add_option("--density", o->density, "Mass density of the state")
                ->required()
                ->check(positive_finite());
            app.add_option("--temperature", o->temperature, "k_B T of the state")
                ->required()
                ->check(positive_finite());
            app.add_option("--eta", o->eta,
                           "Shear viscosity: a number, or the results of cg gk --preset "
                           "viscosity")
                ->required();
            app.add_option("--kappa", o->kappa,
                           "Thermal conductivity: a number, or the results of cg gk --preset "
                           "thermal-conductivity")
                ->required();
            auto* pm =
                app.add_option("--particle-mass", o->particle_mass, "Mass M of an SDPD particle")
                    ->check(positive_finite());
            auto* bx = app.add_option("--box", o->box,
                                      "Edge of the cubic box (sets M = density (box/particles)^3)")
                           ->check(positive_finite());
            pm->excludes(bx);
            app.add_option("--particles", o->particles, "Particles per box edge (a cubic lattice)")
                ->check(CLI::Range(std::size_t{3}, std::size_t{1000}));
            app.add_option("--h-ratio", o->h_ratio,
                           "Kernel support h in lattice spacings (1.5 to 10; below 2 the kernel "
                           "density of the lattice is biased by several %)")
                ->check(CLI::Range(1.5, 10.0));
            app.add_option("--frame-time", o->frame_time,
                           "Time between frames of the scene's trajectory (default: 50 steps)")
                ->check(positive_finite());
            app.add_option("--time", o->run_time, "Length of the scene's run (default: 1000 steps)")
                ->check(positive_finite());
            app.add_option("--table-points", o->table_points, "Points of the table per variable")
                ->check(CLI::Range(std::size_t{8}, std::size_t{2000}));
            return [o, &common, &app]() -> int {
                io::require_regular_file(o->states); // a FIFO would be read once, or hang
                if (!std::isfinite(o->h_ratio))
                    throw InputError("--h-ratio: a number from 1.5 to 10");
                if (!app.count("--particle-mass") && !app.count("--box"))
                    throw InputError("give the SDPD particle's size: --particle-mass M or --box L");
                results::Provenance prov;
                prov.command = "fluid";
                prov.options = given_options(app);
                prov.add_input(o->states);
                const auto [eta, eta_e] = coefficient(o->eta, "eta", "--eta");
                const auto [kappa, kappa_e] = coefficient(o->kappa, "kappa", "--kappa");
                if (std::filesystem::exists(o->eta)) prov.add_input(o->eta);
                if (std::filesystem::exists(o->kappa)) prov.add_input(o->kappa);
                const double n = static_cast<double>(o->particles);
                const double M =
                    o->particle_mass > 0 ? o->particle_mass : o->density * std::pow(o->box / n, 3);
                const double a = std::cbrt(M / o->density), h = o->h_ratio * a;

                const auto points = model::read_state_points(o->states);
                model::FluidFitOptions fo;
                fo.particle_mass = M;
                const auto m = [&] {
                    try {
                        return model::fit_fluid(points, fo);
                    } catch (const InputError& e) {
                        throw InputError(o->states + ": " + e.what());
                    }
                }();
                // The temperatures the state points cover at this density.
                double T_lo = HUGE_VAL, T_hi = -HUGE_VAL;
                for (int k = 0; k <= 1000; ++k) {
                    const double e = m.e_lo + (m.e_hi - m.e_lo) * k / 1000.0;
                    if (!m.in_data(e, o->density)) continue;
                    const double T = m.temperature(e, o->density);
                    T_lo = std::min(T_lo, T), T_hi = std::max(T_hi, T);
                }
                if (!(T_lo <= T_hi))
                    throw InputError(fmt::format("{}: the density {:g} is outside the state "
                                                 "points (rho from {:g} to {:g})",
                                                 o->states, o->density, m.rho_lo, m.rho_hi));
                if (!(T_lo <= o->temperature && o->temperature <= T_hi))
                    throw InputError(fmt::format(
                        "{}: the state rho = {:g}, T = {:g} is outside the state points (at this "
                        "density they span T = {:g} to {:g})",
                        o->states, o->density, o->temperature, T_lo, T_hi));
                const auto st = model::fluid_state(m, o->density, o->temperature);
                // The spread of a particle's temperature and density (its heat capacity and
                // the compressibility of its mass): the table must hold several of them.
                const double cv_int = st.cv - 1.5 / M;
                const double dT = o->temperature / std::sqrt(M * cv_int);
                const double drho =
                    o->density * std::sqrt(o->temperature * st.kappa_T * o->density / M);
                const double sigmas_T = std::min(o->temperature - T_lo, T_hi - o->temperature) / dT,
                             sigmas_rho =
                                 std::min(o->density - m.rho_lo, m.rho_hi - o->density) / drho;
                // The step: a quarter of the smallest explicit limit, for the continuum sums of
                // the Lucy kernel (sum_j -W'/(r d_i d_j) = 10.5 / (n h^2) in 3-D).
                const double visc = 2.0 * 5 / 6 * eta;
                const double fric = 42 * visc / (h * h * o->density),
                             cond = 42 * kappa / (h * h * o->density * cv_int),
                             sound = 4 * st.sound_speed / h;
                double dt = 0.25 / std::max({fric, cond, sound});
                const double mag = std::pow(10.0, std::floor(std::log10(dt)));
                dt = std::floor(dt / mag * 10) / 10 * mag; // two digits, down
                const std::size_t every =
                    o->frame_time > 0
                        ? std::max<std::size_t>(
                              1, static_cast<std::size_t>(std::llround(o->frame_time / dt)))
                        : 50;
                if (o->frame_time > 0) dt = o->frame_time / static_cast<double>(every);
                if (o->run_time > 0 && !(o->run_time / dt < 1e12))
                    throw InputError(fmt::format("--time {:g}: {:g} steps of {:g}: at most 1e12",
                                                 o->run_time, o->run_time / dt, dt));
                if (o->frame_time > 0 && o->run_time > 0 && o->frame_time > o->run_time)
                    throw InputError(fmt::format("--frame-time {:g} is longer than --time {:g}",
                                                 o->frame_time, o->run_time));
                const std::size_t steps =
                    o->run_time > 0 ? static_cast<std::size_t>(std::ceil(o->run_time / dt)) : 1000;
                // Equilibrate for about ten sound crossings of h, at least 500 steps.
                const std::size_t equilibrate = std::max<std::size_t>(
                    500, static_cast<std::size_t>(10 * h / st.sound_speed / dt));

                const double pb = m.pressure(st.e_int, o->density);
                results::Result r;
                r.kind = "fluid";
                r.variable = fmt::format("{} state points", points.size());
                auto& cr = r.add_column("rho");
                auto& cT = r.add_column("T");
                auto& cP = r.add_column("P");
                auto& ce = r.add_column("e");
                auto& zT = r.add_column("residual_T");
                auto& zP = r.add_column("residual_P");
                for (std::size_t k = 0; k < points.size(); ++k) {
                    cr.push_back(points[k].rho), cT.push_back(points[k].T);
                    cP.push_back(points[k].P), ce.push_back(points[k].e);
                    zT.push_back(m.residual_T[k]), zP.push_back(m.residual_P[k]);
                }
                r.scalars = {{"density", o->density},
                             {"temperature", o->temperature},
                             {"pressure", st.P},
                             {"energy", st.e},
                             {"cv", st.cv},
                             {"dP_drho_T", st.dP_drho_T},
                             {"kappa_T", st.kappa_T},
                             {"sound_speed", st.sound_speed},
                             {"mass_fluctuation", st.mass_fluctuation},
                             {"energy_fluctuation", st.energy_fluctuation},
                             {"energy_mass_covariance", st.energy_mass_covariance},
                             {"eta", eta},
                             {"eta_error", eta_e},
                             {"kappa", kappa},
                             {"kappa_error", kappa_e},
                             {"nu", eta / o->density},
                             {"particle_mass", M},
                             {"background_pressure", pb},
                             {"spacing", a},
                             {"h", h},
                             {"box", n * a},
                             {"dt", dt},
                             {"chi2_dof", m.chi2_dof},
                             {"degree", static_cast<double>(m.degree_e)},
                             {"particle_T_spread", dT},
                             {"particle_rho_spread", drho},
                             {"table_T_sigmas", sigmas_T},
                             {"table_rho_sigmas", sigmas_rho}};
                r.info = {{"fit", "s(e, rho) per unit mass, a polynomial fitted to 1/T = s_e and "
                                  "P/T = -rho^2 s_rho of the state points"},
                          {"particles", "the SDPD particles' own ideal gas (e (d/2) T/M, P rho "
                                        "T/M) is taken out of the table; the simulator adds it"},
                          {"mass_fluctuation", "<dM^2>/V of a large open cell, T rho^2 kappa_T"}};
                if (!m.weights.empty()) {
                    r.warnings.push_back("the fit is weighted without the state points' errors: " +
                                         m.weights);
                    r.info.emplace_back("weights", m.weights);
                }
                if (m.chi2_dof > 2)
                    r.warnings.push_back(fmt::format(
                        "the fit of s(e, rho) has chi^2/dof = {:.3g} at degree {}: the state "
                        "points are not a smooth fluid within their errors (a phase boundary in "
                        "the grid? errors too small?); see the residuals",
                        m.chi2_dof, m.degree_e));
                if (sigmas_T < 5 || sigmas_rho < 5)
                    r.warnings.push_back(fmt::format(
                        "the state points span {:.1f} spreads of a particle's temperature and "
                        "{:.1f} "
                        "of its density from the state: a particle beyond them runs on the fit's "
                        "extrapolation, and one that leaves the table stops the run; "
                        "state points further out, or heavier particles (--particle-mass)",
                        sigmas_T, sigmas_rho));

                const auto [unstable, outside] =
                    model::table_check(m, o->table_points, o->table_points);
                if (!unstable.empty()) throw InputError(o->states + ": " + unstable);
                r.scalars.emplace_back("table_outside_data", outside);
                r.info.emplace_back("table_outside_data",
                                    "the fraction of the table's points beyond the state points "
                                    "(the fit extrapolated; particles rarely go there)");
                const std::string table_name =
                    std::filesystem::path(o->output).filename().string() + ".eos.txt";
                const std::string header = fmt::format(
                    "# cg fluid: the specific entropy s(e, rho) of SDPD particles of mass {:g}, "
                    "fitted to {} state points of {}\n# (degree {}, chi^2/dof {:.3g}); "
                    "columns: e rho s\n",
                    M, points.size(), o->states, m.degree_e, m.chi2_dof);
                const std::string table =
                    model::entropy_table(m, o->table_points, o->table_points, header);
                const std::string scene = fmt::format(
                    R"(# cg fluid: an SDPD model of the fluid of {states} at rho = {rho:g}, T = {T:g}
# (P = {P:.5g}, sound speed {c:.4g}, eta = {eta:.5g}, kappa = {kappa:.5g}).
# Particles of mass {M:g} on a {n}^3 lattice of spacing {a:.6g}: a box of {L:.6g}.
[system]
dim = 3
lattice = [{n}, {n}, {n}]
spacing = {a:.10g}
mass = {M:.10g}
temperature = {T:.10g}
velocity = "maxwell"
jitter = 0.02
seed = 1

[model]
kind = "sdpd"
h = {h:.10g}
eta = {eta:.10g}
kappa = {kappa:.10g}
fluctuations = true
equation_of_state = "table"
table = "{table}"
# The particles' pressure at the state, out of the forces (an exact shift of the entropy): at a
# liquid's pressure a lattice of particles is rigid under shear, and without it the transverse
# current oscillates instead of decaying. The thermo table's P columns are then P - P_b.
background_pressure = {pb:.10g}

[run]
dt = {dt:.10g}
steps = {steps}
equilibrate = {eq}
output_every = {every}
thermo_every = {every}

[output]
prefix = "{prefix}-sdpd"
stress = true
)",
                    fmt::arg("states", o->states), fmt::arg("rho", o->density),
                    fmt::arg("T", o->temperature), fmt::arg("P", st.P),
                    fmt::arg("c", st.sound_speed), fmt::arg("eta", eta), fmt::arg("kappa", kappa),
                    fmt::arg("M", M), fmt::arg("n", o->particles), fmt::arg("a", a),
                    fmt::arg("L", n * a), fmt::arg("h", h), fmt::arg("table", table_name),
                    fmt::arg("dt", dt), fmt::arg("steps", steps + equilibrate),
                    fmt::arg("eq", equilibrate), fmt::arg("every", every),
                    fmt::arg("prefix", o->output), fmt::arg("pb", pb));
                StagedFiles staged;
                for (const auto& [suffix, text] : {std::pair{std::string(".eos.txt"), table},
                                                   std::pair{std::string(".toml"), scene}}) {
                    const std::string path = o->output + suffix;
                    const std::string tmp = staged.stage(path, {o->states});
                    std::ofstream out(tmp);
                    out << text;
                    out.close();
                    if (!out) throw FileError(path, "cannot write");
                }
                staged.commit();
                if (!common.quiet && !common.json)
                    fmt::print("wrote {0}.toml and {0}.eos.txt\n", o->output);
                report({std::move(r)}, prov, common, o->output, nullptr);
                return 0;
            };
        }};
}

} // namespace cg::cli
