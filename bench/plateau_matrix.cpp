// The plateau problem, case by case (issue 14): Langevin particles (m = kT = 1) in the double
// well U = h (x^2 - 1)^2 by BAOAB (step 0.005, frames every 0.025, as data-small/well.toml),
// across the barrier h and the friction gamma; the exact D = 1 / gamma. For each regime, over
// SEEDS runs of 16 particles x FRAMES frames: the flags, which estimate was the headline, its bias
// and the fraction of runs whose exact D lies within 1 and 2 of its own sigma, for the headline
// and for the plateau alone, and the wall time of one Green-Kubo analysis.
// The separation of time scales is gamma x the in-well relaxation time gamma / U''(1) =
// gamma^2 / (8 h). Usage: cg_bench_plateau_matrix [SEEDS [FRAMES [INTEGRATOR]]] (default 50,
// 8000, baoab: the run length is the third dimension). INTEGRATOR "lammps" is LAMMPS's velocity
// Verlet with fix langevin instead (the friction and a uniform random force on the half-step
// velocity), whose velocities at lag 0 sit off the curve of the later lags. Per regime also the
// headline D(x) of 6 bins over [-1.5, 1.5], pooled over bins and seeds.
#include "estimators/green_kubo.hpp"
#include "langevin_well.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <random>
#include <string>

int main(int argc, char** argv) {
    const unsigned seeds = argc > 1 ? static_cast<unsigned>(std::atoi(argv[1])) : 50;
    const std::size_t frames = argc > 2 ? static_cast<std::size_t>(std::atol(argv[2])) : 8000;
    const bool lammps = argc > 3 && std::string(argv[3]) == "lammps";
    std::printf("%u seeds x 16 particles x %zu frames (%g time units), %s\n", seeds, frames,
                0.025 * static_cast<double>(frames),
                lammps ? "LAMMPS's velocity Verlet with fix langevin" : "BAOAB");
    std::printf("%4s %6s %8s %6s | %-34s | %8s %6s %6s | %8s %6s %6s | %8s %6s %6s | %8s\n", "h",
                "gamma", "g*tau_w", "max_lag", "flags (runs)", "headline", "1 sig", "2 sig",
                "plateau", "1 sig", "2 sig", "D(x)", "1 sig", "2 sig", "wall (s)");
    // Bias (mean of v / D - 1) and the fractions within 1 and 2 of its own sigma.
    struct Tally {
        int n = 0, in1 = 0, in2 = 0;
        double bias = 0;
        void add(double v, double e, double D) {
            if (!std::isfinite(v) || !(e > 0)) return;
            ++n, bias += v / D - 1;
            in1 += std::abs(v - D) <= e, in2 += std::abs(v - D) <= 2 * e;
        }
        std::string text() const {
            char b[64];
            if (!n) return "       -      -      -";
            std::snprintf(b, sizeof b, "%+7.1f%% %5.0f%% %5.0f%%", 100 * bias / n, 100.0 * in1 / n,
                          100.0 * in2 / n);
            return b;
        }
    };
    for (double h : {1.0, 2.0, 4.0})
        for (double gamma : {5.0, 10.0, 20.0, 40.0}) {
            const double D = 1 / gamma, tau_w = gamma / (8 * h);
            cg::estimators::GreenKuboOptions o;
            o.max_lag =
                static_cast<std::size_t>(std::clamp(std::ceil(2 * tau_w / 0.025), 40.0, 800.0));
            cg::estimators::ConditionalGreenKuboOptions co;
            co.axes = {{-1.5, 1.5, 6}};
            std::map<std::string, int> flags;
            int model = 0, short_time = 0;
            Tally head, plateau, bins;
            double wall = 0;
            for (unsigned seed = 0; seed < seeds; ++seed) {
                auto s = cg::bench::langevin_double_well(h, gamma, 100 + seed, frames, 16,
                                                         lammps ? cg::bench::Integrator::lammps
                                                                : cg::bench::Integrator::baoab);
                const auto t0 = std::chrono::steady_clock::now();
                auto r = cg::estimators::green_kubo(s, o);
                wall +=
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
                ++flags[r.note("D_flag")];
                const double v = r.scalar("D_value"), e = r.scalar("D_value_error");
                head.add(v, e, D);
                if (std::isfinite(v) && e > 0) {
                    model += r.note("D_headline").rfind("model", 0) == 0;
                    short_time += r.note("D_headline").rfind("short-time", 0) == 0;
                }
                plateau.add(r.scalar("D_plateau"), r.scalar("D_plateau_error"), D);
                auto dx = cg::estimators::green_kubo_conditional(s, o, co).front();
                for (std::size_t b = 0; b < dx.rows(); ++b)
                    bins.add(dx.column("D_value")[b], dx.column("D_value_error")[b], D);
            }
            std::string f;
            for (const auto& [k, c] : flags)
                f += k + " " + std::to_string(c) + " ";
            std::printf("%4.0f %6.0f %8.1f %6zu | %-34s | %s | %s | %s | %8.4f   headline: "
                        "short-time %d, model %d, of %d\n",
                        h, gamma, gamma * tau_w, o.max_lag, f.c_str(), head.text().c_str(),
                        plateau.text().c_str(), bins.text().c_str(), wall / seeds, short_time,
                        model, head.n);
            std::fflush(stdout);
        }
}
