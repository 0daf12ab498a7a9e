// The weak order of the Fokker-Planck SDE schemes (issue 15): the bias of the stationary <x^2>
// in the double well F = 2 (x^2 - 1)^2 (D = 1) against the step, for Euler-Maruyama and
// Leimkuhler-Matthews, from 4096 walkers x 400 time units each (the statistical error is
// printed). The order is the slope of log |bias| against log dt between neighbouring steps.
// Usage: cg_bench_sde_order [WALKERS] (default 4096).
#include "sim/fokker_planck.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

int main(int argc, char** argv) {
    const std::size_t W = argc > 1 ? static_cast<std::size_t>(std::atol(argv[1])) : 4096;
    auto F = [](double x) { return 2 * (x * x - 1) * (x * x - 1); };
    cg::sim::FokkerPlanckModel m;
    m.lo = -3, m.hi = 3;
    const std::size_t n = 6001;
    for (std::size_t i = 0; i < n; ++i) {
        const double x = -3 + 6.0 * static_cast<double>(i) / static_cast<double>(n - 1);
        m.F.push_back(F(x)), m.dF.push_back(8 * x * (x * x - 1));
        m.D.push_back(1), m.dD.push_back(0);
    }
    double z = 0, zx2 = 0;
    for (int i = 0; i <= 600000; ++i) {
        const double x = -3 + 6.0 * i / 600000, p = std::exp(-F(x));
        z += p, zx2 += p * x * x;
    }
    const double exact = zx2 / z;
    std::printf("double well F = 2 (x^2 - 1)^2, D = 1: exact <x^2> = %.6f; %zu walkers x 400\n",
                exact, W);
    std::printf("%-22s %8s %12s %10s %10s %8s %10s\n", "scheme", "dt", "<x^2>", "stat err", "bias",
                "order", "steps/s");
    for (auto scheme : {cg::sim::FokkerPlanckOptions::Scheme::euler_maruyama,
                        cg::sim::FokkerPlanckOptions::Scheme::leimkuhler_matthews}) {
        double prev_bias = NAN, prev_dt = NAN;
        for (double dt : {0.04, 0.02, 0.01}) {
            cg::sim::FokkerPlanckOptions o;
            o.scheme = scheme;
            o.dt = dt;
            o.steps = static_cast<std::size_t>(400 / dt);
            o.every = static_cast<std::size_t>(0.5 / dt);
            o.seed = 11;
            o.threads = 2;
            std::vector<double> start(W);
            for (std::size_t w = 0; w < W; ++w)
                start[w] = w % 2 ? 1.0 : -1.0;
            const auto run = cg::sim::run_fokker_planck(m, start, o);
            // Per walker after 20 time units: independent values.
            double s = 0, ss = 0;
            for (std::size_t w = 0; w < W; ++w) {
                double a = 0, k = 0;
                for (std::size_t f = 40; f < run.frames; ++f)
                    a += std::pow(run.x[f * W + w], 2), k += 1;
                a /= k;
                s += a, ss += a * a;
            }
            const double mean = s / static_cast<double>(W);
            const double err =
                std::sqrt((ss / static_cast<double>(W) - mean * mean) / static_cast<double>(W));
            const double bias = mean - exact;
            const double order = std::isfinite(prev_bias)
                                     ? std::log(std::abs(prev_bias / bias)) / std::log(prev_dt / dt)
                                     : NAN;
            std::printf("%-22s %8.3g %12.6f %10.2g %+10.2g %8.2f %10.3g\n",
                        scheme == cg::sim::FokkerPlanckOptions::Scheme::euler_maruyama
                            ? "Euler-Maruyama"
                            : "Leimkuhler-Matthews",
                        dt, mean, err, bias, order,
                        static_cast<double>(o.steps) * static_cast<double>(W) / run.seconds);
            std::fflush(stdout);
            prev_bias = bias, prev_dt = dt;
        }
    }
}
