// Langevin particles (m = kT = 1) in the double well U = h (x^2 - 1)^2, step 0.005, a frame
// every 5 steps: X the positions, Xdot the exact velocities; the exact D is 1 / gamma. Shared by
// the plateau-problem matrix (bench/plateau_matrix.cpp) and the tests of its estimates.
//   baoab:  BAOAB, the friction and noise exact over each step (an OU step);
//   lammps: LAMMPS's velocity Verlet with fix langevin: the friction and a uniform random force
//           act on the half-step velocity, so that the velocities written at lag 0 sit off the
//           curve of the later lags, C(0) = 1 and C(t > 0) = (1 - g dt / 2) / (1 - g dt)
//           (1 - g dt)^(t / dt).
#pragma once

#include "mapping/series.hpp"

#include <cmath>
#include <cstddef>
#include <random>

namespace cg::bench {

enum class Integrator { baoab, lammps };

inline mapping::Series langevin_double_well(double h, double gamma, unsigned seed, std::size_t T,
                                            std::size_t R, Integrator integrator) {
    const std::size_t every = 5;
    const double step = 0.005;
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0, 1);
    std::uniform_real_distribution<double> u(-0.5, 0.5);
    mapping::Series s;
    s.name = "x";
    s.components = {"x"};
    s.frames = T, s.replicas = R, s.dt = step * every;
    s.x.resize(T * R), s.xdot.resize(T * R);
    s.xdot_route = "exact (velocities)";
    auto force = [h](double x) { return -4 * h * x * (x * x - 1); };
    const double c = std::exp(-gamma * step), q = std::sqrt(1 - c * c);
    const double kick = std::sqrt(24 * gamma / step); // fix langevin's uniform force
    for (std::size_t r = 0; r < R; ++r) {
        double x = r % 2 ? 1.0 : -1.0, v = n(rng), f = 0;
        if (integrator == Integrator::lammps) f = force(x) - gamma * v + kick * u(rng);
        auto advance = [&] {
            if (integrator == Integrator::lammps) {
                v += 0.5 * step * f, x += step * v;
                f = force(x) - gamma * v + kick * u(rng);
                v += 0.5 * step * f;
            } else {
                v += 0.5 * step * force(x), x += 0.5 * step * v;
                v = c * v + q * n(rng);
                x += 0.5 * step * v, v += 0.5 * step * force(x);
            }
        };
        for (std::size_t k = 0; k < 2000; ++k) // equilibrate
            advance();
        for (std::size_t t = 0; t < T; ++t) {
            s.x[t * R + r] = x, s.xdot[t * R + r] = v;
            for (std::size_t m = 0; m < every; ++m)
                advance();
        }
    }
    return s;
}

} // namespace cg::bench
