// The plateau problem, case by case (issue 14): Langevin particles (m = kT = 1) in the double
// well U = h (x^2 - 1)^2 by BAOAB (step 0.005, frames every 0.025, as data-small/well.toml),
// across the barrier h and the friction gamma; the exact D = 1 / gamma. For each regime, over
// SEEDS runs of 16 particles x FRAMES frames: the flags, which estimate was the headline, its bias
// and the fraction of runs whose exact D lies within 1 and 2 of its own sigma, for the headline
// and for the plateau alone, and the wall time of one Green-Kubo analysis.
// The separation of time scales is gamma x the in-well relaxation time gamma / U''(1) =
// gamma^2 / (8 h). Usage: cg_bench_plateau_matrix [SEEDS [FRAMES]] (default 50, 8000: the run
// length is the third dimension).
#include "estimators/green_kubo.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <random>
#include <string>

namespace {

cg::mapping::Series double_well(double h, double gamma, unsigned seed, std::size_t T) {
    const std::size_t R = 16, every = 5;
    const double step = 0.005;
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0, 1);
    cg::mapping::Series s;
    s.name = "x";
    s.components = {"x"};
    s.frames = T, s.replicas = R, s.dt = step * every;
    s.x.resize(T * R), s.xdot.resize(T * R);
    s.xdot_route = "exact (velocities)";
    const double c = std::exp(-gamma * step), q = std::sqrt(1 - c * c);
    auto force = [h](double x) { return -4 * h * x * (x * x - 1); };
    for (std::size_t r = 0; r < R; ++r) {
        double x = r % 2 ? 1.0 : -1.0, v = n(rng);
        for (std::size_t k = 0; k < 2000; ++k) { // equilibrate
            v += 0.5 * step * force(x), x += 0.5 * step * v;
            v = c * v + q * n(rng);
            x += 0.5 * step * v, v += 0.5 * step * force(x);
        }
        for (std::size_t t = 0; t < T; ++t) {
            s.x[t * R + r] = x, s.xdot[t * R + r] = v;
            for (std::size_t m = 0; m < every; ++m) {
                v += 0.5 * step * force(x), x += 0.5 * step * v;
                v = c * v + q * n(rng);
                x += 0.5 * step * v, v += 0.5 * step * force(x);
            }
        }
    }
    return s;
}

} // namespace

int main(int argc, char** argv) {
    const unsigned seeds = argc > 1 ? static_cast<unsigned>(std::atoi(argv[1])) : 50;
    const std::size_t frames = argc > 2 ? static_cast<std::size_t>(std::atol(argv[2])) : 8000;
    std::printf("%u seeds x 16 particles x %zu frames (%g time units)\n", seeds, frames,
                0.025 * static_cast<double>(frames));
    std::printf("%4s %6s %8s %6s | %-34s | %8s %6s %6s | %8s %6s %6s | %8s\n", "h", "gamma",
                "g*tau_w", "max_lag", "flags (runs)", "headline", "1 sig", "2 sig", "plateau",
                "1 sig", "2 sig", "wall (s)");
    for (double h : {1.0, 2.0, 4.0})
        for (double gamma : {5.0, 10.0, 20.0, 40.0}) {
            const double D = 1 / gamma, tau_w = gamma / (8 * h);
            cg::estimators::GreenKuboOptions o;
            o.max_lag =
                static_cast<std::size_t>(std::clamp(std::ceil(2 * tau_w / 0.025), 40.0, 800.0));
            std::map<std::string, int> flags;
            int model = 0, in1 = 0, in2 = 0, p1 = 0, p2 = 0, n = 0, pn = 0;
            double bias = 0, pbias = 0, wall = 0;
            for (unsigned seed = 0; seed < seeds; ++seed) {
                auto s = double_well(h, gamma, 100 + seed, frames);
                const auto t0 = std::chrono::steady_clock::now();
                auto r = cg::estimators::green_kubo(s, o);
                wall +=
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
                ++flags[r.note("D_flag")];
                const double v = r.scalar("D_value"), e = r.scalar("D_value_error");
                if (std::isfinite(v) && e > 0) {
                    ++n, bias += v / D - 1;
                    in1 += std::abs(v - D) <= e, in2 += std::abs(v - D) <= 2 * e;
                    model += r.note("D_headline").rfind("model", 0) == 0;
                }
                const double pv = r.scalar("D_plateau"), pe = r.scalar("D_plateau_error");
                if (std::isfinite(pv) && pe > 0) {
                    ++pn, pbias += pv / D - 1;
                    p1 += std::abs(pv - D) <= pe, p2 += std::abs(pv - D) <= 2 * pe;
                }
            }
            std::string f;
            for (const auto& [k, c] : flags)
                f += k + " " + std::to_string(c) + " ";
            auto pct = [](int a, int b) { return b ? 100.0 * a / b : NAN; };
            std::printf(
                "%4.0f %6.0f %8.1f %6zu | %-34s | %+7.1f%% %5.0f%% %5.0f%% | %+7.1f%% %5.0f%% "
                "%5.0f%% | %8.4f   model headline in %d of %d\n",
                h, gamma, gamma * tau_w, o.max_lag, f.c_str(), n ? 100 * bias / n : NAN,
                pct(in1, n), pct(in2, n), pn ? 100 * pbias / pn : NAN, pct(p1, pn), pct(p2, pn),
                wall / seeds, model, n);
            std::fflush(stdout);
        }
}
