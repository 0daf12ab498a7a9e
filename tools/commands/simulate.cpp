// cg simulate SCENE.toml: runs the SDPD simulator (libcg/sim) on the system a scene describes
// and writes an H5MD trajectory (positions, velocities, internal energies, temperatures) that
// cg's readers take, and a thermo table (energies, momentum, entropy, temperature).
#include "command.hpp"
#include "options.hpp"
#include "scene.hpp"

#include "io/h5md.hpp"
#include "sim/sdpd.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <numbers>
#include <random>

namespace cg::cli {

namespace {

const std::map<std::string, std::set<std::string>>& simulate_sections() {
    static const std::map<std::string, std::set<std::string>> known = {
        {"system",
         {"dim", "lattice", "spacing", "mass", "temperature", "velocity", "amplitude", "seed"}},
        {"model", {"kind", "h", "eta", "kappa", "equation_of_state", "molecules", "fluctuations"}},
        {"run", {"dt", "steps", "output_every", "thermo_every", "body_force"}},
        {"output", {"prefix"}},
    };
    return known;
}

// Frame of the current state for the H5MD writer (2-D states get z = 0).
Frame frame_of(const sim::Sdpd& s, std::size_t step, double time,
               const std::shared_ptr<sim::EquationOfState>& eos) {
    const auto& p = s.parameters();
    const auto d = static_cast<std::size_t>(p.dim);
    Frame f;
    f.step = static_cast<std::int64_t>(step);
    f.time = time;
    f.natoms = s.size();
    Box b;
    b.matrix = {p.box[0], 0, 0, 0, p.box[1], 0, 0, 0, d == 3 ? p.box[2] : 1.0};
    b.periodic = {true, true, d == 3};
    f.box = b;
    f.positions.assign(3 * s.size(), 0.0);
    f.velocities.assign(3 * s.size(), 0.0);
    for (std::size_t i = 0; i < s.size(); ++i)
        for (std::size_t a = 0; a < d; ++a) {
            f.positions[3 * i + a] = s.positions()[i * d + a];
            f.velocities[3 * i + a] = s.velocities()[i * d + a];
        }
    f.wrapped = true;
    std::vector<double> T(s.size());
    for (std::size_t i = 0; i < s.size(); ++i)
        T[i] = eos->temperature(s.energies()[i], 1 / s.densities()[i]);
    f.extra_names = {"internal_energy", "temperature"};
    f.extras = {s.energies(), T};
    return f;
}

} // namespace

Command simulate_command() {
    struct Options {
        std::string scene, output;
    };
    return {
        "simulate", "Run the SDPD simulator on a scene: H5MD trajectory and thermo table",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            app.add_option("scene", o->scene, "Scene file (TOML)")
                ->required()
                ->check(CLI::ExistingFile);
            app.add_option("-o,--output", o->output, "Output prefix (overrides [output] prefix)");
            return [o, &common]() -> int {
                Scene s(o->scene, simulate_sections(), "system");
                sim::SdpdParameters p;
                p.dim = static_cast<int>(s.get<std::size_t>("system", "dim").value_or(3));
                if (p.dim != 2 && p.dim != 3)
                    throw InputError(o->scene + ": [system] dim is 2 or 3");
                const auto ud = static_cast<std::size_t>(p.dim);
                auto lattice = s.list<std::size_t>("system", "lattice");
                if (lattice.size() == 1) lattice.assign(ud, lattice.front());
                if (lattice.size() != ud)
                    throw InputError(fmt::format("{}: [system] lattice needs {} numbers "
                                                 "(particles per edge)",
                                                 o->scene, ud));
                const double a = s.get<double>("system", "spacing").value_or(1.0);
                p.mass = s.get<double>("system", "mass").value_or(std::pow(a, p.dim));
                const double T0 = s.get<double>("system", "temperature").value_or(1.0);
                const std::string velocity =
                    s.get<std::string>("system", "velocity").value_or("maxwell");
                if (velocity != "maxwell" && velocity != "rest" && velocity != "taylor-green")
                    throw InputError(o->scene + ": [system] velocity is maxwell, rest or "
                                                "taylor-green");
                const double amplitude = s.get<double>("system", "amplitude").value_or(0.05);
                const auto seed = s.get<std::size_t>("system", "seed").value_or(1);
                const std::string kind = s.get<std::string>("model", "kind").value_or("sdpd");
                if (kind != "sdpd")
                    throw InputError(o->scene + ": [model] kind: only sdpd for now");
                p.h = s.get<double>("model", "h").value_or(3 * a);
                p.eta = s.get<double>("model", "eta").value_or(1.0);
                p.kappa = s.get<double>("model", "kappa").value_or(1.0);
                p.fluctuations = s.get<bool>("model", "fluctuations").value_or(false);
                p.seed = seed;
                const std::string eos_name =
                    s.get<std::string>("model", "equation_of_state").value_or("ideal-gas");
                if (eos_name != "ideal-gas")
                    throw InputError(o->scene +
                                     ": [model] equation_of_state: only ideal-gas for now");
                const double np = s.get<double>("model", "molecules").value_or(100.0);
                p.dt = s.get<double>("run", "dt").value_or(1e-3);
                const auto steps = s.get<std::size_t>("run", "steps").value_or(1000);
                const auto every = std::max<std::size_t>(
                    s.get<std::size_t>("run", "output_every").value_or(10), 1);
                const auto thermo_every = std::max<std::size_t>(
                    s.get<std::size_t>("run", "thermo_every").value_or(every), 1);
                if (auto g = s.list<double>("run", "body_force"); !g.empty()) {
                    if (g.size() != ud)
                        throw InputError(
                            fmt::format("{}: [run] body_force needs {} numbers", o->scene, ud));
                    for (std::size_t k = 0; k < ud; ++k)
                        p.body_force[k] = g[k];
                }
                std::string prefix = o->output.empty()
                                         ? s.get<std::string>("output", "prefix").value_or("sim")
                                         : o->output;
                // The initial state: a lattice, velocities, energies for T0.
                for (std::size_t k = 0; k < ud; ++k)
                    p.box[k] = static_cast<double>(lattice[k]) * a;
                auto eos = std::make_shared<sim::IdealGas>(np, p.dim);
                std::mt19937_64 rng(seed);
                std::normal_distribution<double> g(0, 1);
                std::vector<double> r, v, E;
                const std::size_t nz = ud == 3 ? lattice[2] : 1;
                const double k = 2 * std::numbers::pi / p.box[0];
                for (std::size_t z = 0; z < nz; ++z)
                    for (std::size_t y = 0; y < lattice[1]; ++y)
                        for (std::size_t x = 0; x < lattice[0]; ++x) {
                            const double c[3] = {(static_cast<double>(x) + 0.5) * a,
                                                 (static_cast<double>(y) + 0.5) * a,
                                                 (static_cast<double>(z) + 0.5) * a};
                            for (std::size_t q = 0; q < ud; ++q)
                                r.push_back(c[q]);
                            for (std::size_t q = 0; q < ud; ++q) {
                                double u = 0;
                                if (velocity == "maxwell")
                                    u = std::sqrt(T0 / p.mass) * g(rng);
                                else if (velocity == "taylor-green")
                                    u = q == 0 ? amplitude * std::sin(k * c[0]) * std::cos(k * c[1])
                                        : q == 1
                                            ? -amplitude * std::cos(k * c[0]) * std::sin(k * c[1])
                                            : 0.0;
                                v.push_back(u);
                            }
                            E.push_back(0.5 * p.dim * np * T0); // T_i = T0
                        }
                const std::size_t N = E.size();
                for (std::size_t q = 0; q < ud && velocity == "maxwell"; ++q) {
                    double m = 0;
                    for (std::size_t i = 0; i < N; ++i)
                        m += v[i * ud + q];
                    for (std::size_t i = 0; i < N; ++i)
                        v[i * ud + q] -= m / static_cast<double>(N);
                }
                sim::Sdpd sim(p, eos, r, v, E);
                const auto dir = fs::path(prefix).parent_path();
                if (!dir.empty()) fs::create_directories(dir);
                io::H5mdWriteOptions wo;
                wo.dimension = p.dim;
                io::H5mdWriter traj(prefix + ".h5md", wo);
                const std::string thermo_path = prefix + ".thermo.csv";
                std::FILE* th = std::fopen(thermo_path.c_str(), "w");
                if (!th) throw FileError(thermo_path, "cannot write");
                std::fprintf(th, "step,time,kinetic,internal,total,entropy,entropy_production,"
                                 "px,py,pz,temperature\n");
                auto record = [&](std::size_t step) {
                    const double t = static_cast<double>(step) * p.dt;
                    if (step % every == 0) traj.write(frame_of(sim, step, t, eos));
                    if (step % thermo_every == 0) {
                        const auto m = sim.thermo();
                        std::fprintf(th,
                                     "%zu,%.10g,%.15g,%.15g,%.15g,%.15g,%.10g,%.6g,%.6g,"
                                     "%.6g,%.10g\n",
                                     step, t, m.kinetic, m.internal, m.total(), m.entropy,
                                     sim.entropy_production(), m.momentum[0], m.momentum[1],
                                     m.momentum[2], m.mean_temperature);
                    }
                };
                record(0);
                for (std::size_t step = 1; step <= steps; ++step) {
                    sim.step();
                    record(step);
                }
                traj.close();
                if (std::fclose(th) != 0) throw FileError(thermo_path, "write failed");
                const auto m = sim.thermo();
                if (common.json)
                    std::cout << nlohmann::json{{"particles", N},
                                                {"steps", steps},
                                                {"total_energy", m.total()},
                                                {"files", {prefix + ".h5md", thermo_path}}}
                                     .dump(1)
                              << "\n";
                else
                    fmt::print("{} particles, {} steps of {:g}: total energy {:.10g}, mean "
                               "temperature {:.6g}\nwrote {}.h5md\nwrote {}\n",
                               N, steps, p.dt, m.total(), m.mean_temperature, prefix, thermo_path);
                return 0;
            };
        },
        false};
}

} // namespace cg::cli
