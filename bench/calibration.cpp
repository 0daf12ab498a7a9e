// Are the Green-Kubo error bars honest? Over 200 seeds of 8 OU fluxes x 4000 frames (dt = 0.1,
// gamma = 1, the exact D of the sampled process known in closed form), the fraction of runs whose
// estimate lies within 1 and 2 of its own sigma of the exact value, for both plateau methods.
// Calibrated errors give about 68 % and 95 %; the target is 60-76 % and 90-99 %.
#include "estimators/green_kubo.hpp"

#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <random>

int main() {
    const double dt = 0.1, a = std::exp(-dt), D = dt * (1 + a) / (2 * (1 - a));
    const std::size_t T = 4000, R = 8, seeds = 200;
    int in1 = 0, in2 = 0, n = 0, s1 = 0, s2 = 0, ns = 0, h1 = 0, h2 = 0, nh = 0;
    std::map<std::string, int> flags;
    for (unsigned seed = 0; seed < seeds; ++seed) {
        std::mt19937_64 rng(1000 + seed);
        std::normal_distribution<double> g(0, 1);
        cg::mapping::Series s;
        s.name = "OU";
        s.components = {"x"};
        s.frames = T, s.replicas = R, s.dt = dt;
        s.x.assign(T * R, 0.0);
        s.xdot.resize(T * R);
        s.xdot_route = "exact";
        for (std::size_t r = 0; r < R; ++r) {
            double v = g(rng);
            for (std::size_t t = 0; t < T; ++t) {
                s.xdot[t * R + r] = v;
                v = a * v + std::sqrt(1 - a * a) * g(rng);
            }
        }
        cg::estimators::GreenKuboOptions o;
        o.max_lag = 200;
        auto r = cg::estimators::green_kubo(s, o);
        double v = r.scalar("D_plateau"), e = r.scalar("D_plateau_error");
        if (std::isfinite(v)) ++n, in1 += std::abs(v - D) < e, in2 += std::abs(v - D) < 2 * e;
        ++flags[r.note("D_flag")];
        double h = r.scalar("D_value"), he = r.scalar("D_value_error");
        if (std::isfinite(h)) ++nh, h1 += std::abs(h - D) < he, h2 += std::abs(h - D) < 2 * he;
        double w = r.scalar("D_spectral"), f = r.scalar("D_spectral_error");
        if (std::isfinite(w)) ++ns, s1 += std::abs(w - D) < f, s2 += std::abs(w - D) < 2 * f;
    }
    std::printf("OU, %zu seeds of %zu replicas x %zu frames, exact D = %.5f\n", seeds, R, T, D);
    std::printf("statistical plateau: %d runs with a value; within 1 sigma %.1f %%, within 2 sigma "
                "%.1f %%\n",
                n, 100.0 * in1 / n, 100.0 * in2 / n);
    std::printf("headline D_value:    %d runs with a value; within 1 sigma %.1f %%, within 2 sigma "
                "%.1f %%\n",
                nh, 100.0 * h1 / nh, 100.0 * h2 / nh);
    std::printf("flags:");
    for (const auto& [k, c] : flags)
        std::printf(" %s %d", k.c_str(), c);
    std::printf("\n");
    std::printf("spectral:            %d runs with a value; within 1 sigma %.1f %%, within 2 sigma "
                "%.1f %%\n",
                ns, 100.0 * s1 / ns, 100.0 * s2 / ns);
    return 0;
}
