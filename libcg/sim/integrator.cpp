// The velocity-Verlet kicks and drift that conserve the total energy to rounding, and the
// finiteness check.
#include "sim/pair_kernels.hpp"
#include "sim/simulator_impl.hpp"

#include "core/error.hpp"

#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>

namespace cg::sim {

using namespace kernels;
using namespace detail;

void Simulator::Impl::kick(double tau, bool with_noise) {
    const auto ud = static_cast<std::size_t>(D);
    const double invm = 1 / p.mass, half_invm = 0.5 * invm;
    with_noise = with_noise && p.fluctuations;
    const std::size_t S = pre_width();
    each(n, [&](std::size_t i) {
        double* vi = &v[i * ud];
        const double* ui = &u[i * ud];
        const double* ni = with_noise ? &pre[i * S + 1] : nullptr;
        double dP[3], dE = 0;
        for (std::size_t a = 0; a < ud; ++a) {
            vi[a] += tau * body_force(i, a); // external work: not taken from internal energy
            dP[a] = tau * F[i * ud + a] + (ni ? ni[a] : 0.0);
        }
        if (energy) {
            dE = tau * Edot[i];
            for (std::size_t a = 0; a < ud; ++a)
                dE -= tau * F[i * ud + a] * (vi[a] - ui[a]) + half_invm * dP[a] * dP[a];
            if (ni) {
                dE += ni[ud];
                for (std::size_t a = 0; a < ud; ++a)
                    dE -= ni[a] * (vi[a] - ui[a] + ni[a] * invm);
            }
            E[i] += dE;
        }
        for (std::size_t a = 0; a < ud; ++a)
            vi[a] += dP[a] * invm;
    });
}

void Simulator::Impl::drift() {
    const auto ud = static_cast<std::size_t>(D);
    const double dt = p.dt;
    std::vector<double> worst_t(static_cast<std::size_t>(nthreads), 0.0);
    on_threads([&](std::size_t t) {
        const auto [i0, i1] = share(t, n);
        double worst = 0;
        for (std::size_t i = i0; i < i1; ++i) {
            double s = 0;
            for (std::size_t a = 0; a < ud; ++a) {
                const std::size_t k = i * ud + a;
                const double L = p.box[a];
                double x = r[k] + dt * v[k];
                if (x >= L) x -= L;
                if (x < 0) x += L;
                if (!(x >= 0 && x < L)) x -= L * std::floor(x / L); // moved more than a box
                if (x >= L) x = 0;
                r[k] = x;
                const double dx = box_image(x - rref[k], L, 1 / L);
                s += dx * dx;
            }
            worst = std::max(worst, s);
        }
        worst_t[t] = worst;
    });
    const double worst = *std::max_element(worst_t.begin(), worst_t.end());
    within_valid = false; // the particles moved
    if (!(worst < 0.25 * skin * skin)) {
        check_finite();
        rebuild(true);
    }
}

void Simulator::Impl::check_finite() const {
    const auto ud = static_cast<std::size_t>(D);
    // A NaN or infinity anywhere makes the sum non-finite; only then look for the particle.
    std::vector<double> sum_t(static_cast<std::size_t>(nthreads), 0.0);
    on_threads([&](std::size_t t) {
        const auto [i0, i1] = share(t, n);
        double sum = 0;
        for (std::size_t i = i0; i < i1; ++i) {
            double x = energy ? E[i] * 0 : 0;
            for (std::size_t a = 0; a < ud; ++a)
                x += r[i * ud + a] * 0 + v[i * ud + a] * 0;
            sum += x;
        }
        sum_t[t] = sum;
    });
    double sum = 0;
    for (double x : sum_t)
        sum += x;
    if (std::isfinite(sum)) return;
    for (std::size_t i = 0; i < n; ++i) {
        bool ok = !energy || std::isfinite(E[i]);
        for (std::size_t a = 0; a < ud; ++a)
            ok = ok && std::isfinite(r[i * ud + a]) && std::isfinite(v[i * ud + a]);
        if (!ok)
            broken(i, "has a NaN or infinite state (time step beyond the stability limit? "
                      "reduce dt)");
    }
}

} // namespace cg::sim
