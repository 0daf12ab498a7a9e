#include "sim/sdpd.hpp"

#include "core/error.hpp"

#include <Random123/philox.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace cg::sim {

double LucyKernel::w(double r) const {
    if (r >= h) return 0;
    const double q = r / h;
    const double c =
        dim == 3 ? 105.0 / (16.0 * std::numbers::pi * h * h * h) : 5.0 / (std::numbers::pi * h * h);
    return c * (1 + 3 * q) * std::pow(1 - q, 3);
}

double LucyKernel::dw(double r) const {
    if (r >= h) return 0;
    const double q = r / h;
    const double c =
        dim == 3 ? 105.0 / (16.0 * std::numbers::pi * h * h * h) : 5.0 / (std::numbers::pi * h * h);
    return -12.0 * c * q * (1 - q) * (1 - q) / h;
}

double IdealGas::temperature(double E, double) const {
    return 2 * E / (dim_ * np_);
}
double IdealGas::pressure(double E, double V) const {
    return np_ * temperature(E, V) / V;
}
double IdealGas::entropy(double E, double V) const {
    return np_ * (std::log(V) + 0.5 * dim_ * std::log(E));
}
double IdealGas::heat_capacity(double, double) const {
    return 0.5 * dim_ * np_;
}

Sdpd::Sdpd(SdpdParameters p, std::shared_ptr<const EquationOfState> eos, std::vector<double> r,
           std::vector<double> v, std::vector<double> E)
    : p_(p), eos_(std::move(eos)), kernel_{p.h, p.dim}, r_(std::move(r)), v_(std::move(v)),
      E_(std::move(E)) {
    if (p_.dim != 2 && p_.dim != 3) throw InputError("SDPD runs in 2 or 3 dimensions");
    const auto d = static_cast<std::size_t>(p_.dim);
    n_ = E_.size();
    if (r_.size() != n_ * d || v_.size() != n_ * d)
        throw InputError(fmt::format("SDPD: {} energies but {} position and {} velocity values "
                                     "({} per particle)",
                                     n_, r_.size(), v_.size(), d));
    for (std::size_t a = 0; a < d; ++a)
        if (!(p_.box[a] >= p_.h))
            throw InputError(fmt::format("SDPD: box edge {} is shorter than the kernel support {}",
                                         p_.box[a], p_.h));
    if (!(p_.dt > 0) || !(p_.mass > 0) || !(p_.h > 0))
        throw InputError("SDPD: dt, mass and h must be positive");
    for (std::size_t k = 0; k < r_.size(); ++k) {
        const double L = p_.box[k % d];
        r_[k] -= L * std::floor(r_[k] / L);
    }
    build_pairs();
    update_state();
    check_state();
}

// Pairs within h, each once: a cell list of cells at least h wide when the box holds three or
// more per edge, else every pair with the minimum image.
void Sdpd::build_pairs() {
    pairs_.clear();
    const int d = p_.dim;
    const auto ud = static_cast<std::size_t>(d);
    const double h2 = p_.h * p_.h;
    auto consider = [&](std::size_t i, std::size_t j) {
        std::array<double, 3> dr{0, 0, 0};
        double s = 0;
        for (std::size_t a = 0; a < ud; ++a) {
            double x = r_[i * ud + a] - r_[j * ud + a];
            const double L = p_.box[a];
            x -= L * std::round(x / L);
            dr[a] = x;
            s += x * x;
        }
        if (s >= h2 || s == 0) return;
        const double r = std::sqrt(s);
        pairs_.push_back({i, j, r, {dr[0] / r, dr[1] / r, dr[2] / r}});
    };
    std::array<int, 3> nc{1, 1, 1};
    bool cells = true;
    for (std::size_t a = 0; a < ud; ++a) {
        nc[a] = static_cast<int>(std::floor(p_.box[a] / p_.h));
        cells &= nc[a] >= 3;
    }
    if (!cells) {
        for (std::size_t i = 0; i < n_; ++i)
            for (std::size_t j = i + 1; j < n_; ++j)
                consider(i, j);
        return;
    }
    const std::size_t ncell = static_cast<std::size_t>(nc[0]) * static_cast<std::size_t>(nc[1]) *
                              static_cast<std::size_t>(nc[2]);
    std::vector<std::size_t> head(ncell, SIZE_MAX), next(n_, SIZE_MAX);
    auto cell_of = [&](std::size_t i, std::array<int, 3>& c) {
        for (std::size_t a = 0; a < 3; ++a) {
            c[a] = a < ud ? static_cast<int>(r_[i * ud + a] / p_.box[a] * nc[a]) : 0;
            c[a] = std::clamp(c[a], 0, nc[a] - 1);
        }
    };
    auto index = [&](const std::array<int, 3>& c) {
        return (static_cast<std::size_t>(c[2]) * static_cast<std::size_t>(nc[1]) +
                static_cast<std::size_t>(c[1])) *
                   static_cast<std::size_t>(nc[0]) +
               static_cast<std::size_t>(c[0]);
    };
    for (std::size_t i = 0; i < n_; ++i) {
        std::array<int, 3> c;
        cell_of(i, c);
        const std::size_t k = index(c);
        next[i] = head[k];
        head[k] = i;
    }
    // Half of the neighbouring cells (the other half sees this one), and the cell itself.
    std::vector<std::array<int, 3>> half;
    for (int z = d == 3 ? -1 : 0; z <= (d == 3 ? 1 : 0); ++z)
        for (int y = -1; y <= 1; ++y)
            for (int x = -1; x <= 1; ++x) {
                // Offsets after zero in (z, y, x) order: one of each pair of opposites.
                const bool after = z > 0 || (z == 0 && (y > 0 || (y == 0 && x > 0)));
                if (after) half.push_back({x, y, z});
            }
    for (int cz = 0; cz < nc[2]; ++cz)
        for (int cy = 0; cy < nc[1]; ++cy)
            for (int cx = 0; cx < nc[0]; ++cx) {
                const std::size_t k = index({cx, cy, cz});
                for (std::size_t i = head[k]; i != SIZE_MAX; i = next[i])
                    for (std::size_t j = next[i]; j != SIZE_MAX; j = next[j])
                        consider(i, j);
                for (const auto& o : half) {
                    std::array<int, 3> c{(cx + o[0] + nc[0]) % nc[0], (cy + o[1] + nc[1]) % nc[1],
                                         (cz + o[2] + nc[2]) % nc[2]};
                    const std::size_t m = index(c);
                    for (std::size_t i = head[k]; i != SIZE_MAX; i = next[i])
                        for (std::size_t j = head[m]; j != SIZE_MAX; j = next[j])
                            consider(i, j);
                }
            }
}

void Sdpd::update_state() {
    d_.assign(n_, kernel_.w(0));
    for (const auto& q : pairs_) {
        const double w = kernel_.w(q.r);
        d_[q.i] += w;
        d_[q.j] += w;
    }
    T_.resize(n_);
    P_.resize(n_);
    for (std::size_t i = 0; i < n_; ++i) {
        const double V = 1 / d_[i];
        T_[i] = eos_->temperature(E_[i], V);
        P_[i] = eos_->pressure(E_[i], V);
    }
}

// One kick of duration tau at fixed positions: the implicit midpoint rule for (v, E), solved by
// two fixed-point passes (pressures, temperatures and friction at the mid values (v + v')/2 and
// (E + E')/2 of the previous pass): second order, and the kick-drift-kick step symmetric.
// Whatever the forces, the internal energies take exactly the kinetic energy the pair forces
// removed, tau f.(vmid_i - vmid_j): the reversible part in the shares of eq. 107, friction half
// and half; conduction moves energy from the hotter to the colder particle.
void Sdpd::kick(double tau) {
    const auto ud = static_cast<std::size_t>(p_.dim);
    const double visc = 2.0 * (p_.dim + 2) / (p_.dim + 3) * p_.eta;
    const std::size_t np = pairs_.size();
    std::vector<double> omega(np), dw(np);
    for (std::size_t k = 0; k < np; ++k) {
        const auto& q = pairs_[k];
        dw[k] = kernel_.dw(q.r);
        omega[k] = -dw[k] / (q.r * d_[q.i] * d_[q.j]);
    }
    const std::vector<double> v0 = v_, E0 = E_;
    std::vector<double> vmid = v0, F(n_ * ud), dE(n_), ito(np, 1.0);
    std::vector<std::array<double, 3>> f(np), frev(np);
    for (int pass = 0; pass < 2; ++pass) {
        if (pass) // the state at the mid energies
            for (std::size_t i = 0; i < n_; ++i) {
                const double Em = 0.5 * (E0[i] + E_[i]), V = 1 / d_[i];
                T_[i] = eos_->temperature(Em, V);
                P_[i] = eos_->pressure(Em, V);
            }
        if (p_.fluctuations)
            for (std::size_t k = 0; k < np; ++k)
                ito[k] = ito_factor(pairs_[k].i, pairs_[k].j);
        std::fill(F.begin(), F.end(), 0.0);
        for (std::size_t k = 0; k < np; ++k) {
            const auto& q = pairs_[k];
            const double pi = P_[q.i] / (d_[q.i] * d_[q.i]), pj = P_[q.j] / (d_[q.j] * d_[q.j]);
            double ev = 0;
            std::array<double, 3> vij{0, 0, 0};
            for (std::size_t x = 0; x < ud; ++x) {
                vij[x] = vmid[q.i * ud + x] - vmid[q.j * ud + x];
                ev += q.e[x] * vij[x];
            }
            for (std::size_t x = 0; x < ud; ++x) {
                frev[k][x] = -dw[k] * (pi + pj) * q.e[x];
                f[k][x] = frev[k][x] - ito[k] * visc * omega[k] * (vij[x] + q.e[x] * ev);
                F[q.i * ud + x] += f[k][x];
                F[q.j * ud + x] -= f[k][x];
            }
        }
        for (std::size_t k = 0; k < n_ * ud; ++k) {
            v_[k] = v0[k] + tau * (F[k] / p_.mass + p_.body_force[k % ud]);
            vmid[k] = 0.5 * (v0[k] + v_[k]);
        }
        std::fill(dE.begin(), dE.end(), 0.0);
        for (std::size_t k = 0; k < np; ++k) {
            const auto& q = pairs_[k];
            const double pi = P_[q.i] / (d_[q.i] * d_[q.i]), pj = P_[q.j] / (d_[q.j] * d_[q.j]);
            double wrev = 0, wfric = 0;
            for (std::size_t x = 0; x < ud; ++x) {
                const double vb = vmid[q.i * ud + x] - vmid[q.j * ud + x];
                wrev += frev[k][x] * vb;
                wfric += (f[k][x] - frev[k][x]) * vb;
            }
            const double share = pi + pj > 0 ? pi / (pi + pj) : 0.5;
            const double c = 2 * p_.kappa * omega[k];
            double heat = c * (T_[q.i] - T_[q.j]);
            if (p_.fluctuations) { // the Ito drift of the heat noise: + c (T_j/C_i - T_i/C_j)
                const double Ci = eos_->heat_capacity(E_[q.i], 1 / d_[q.i]),
                             Cj = eos_->heat_capacity(E_[q.j], 1 / d_[q.j]);
                heat -= c * (T_[q.j] / Ci - T_[q.i] / Cj);
            }
            dE[q.i] -= share * wrev + 0.5 * wfric + heat;
            dE[q.j] -= (1 - share) * wrev + 0.5 * wfric - heat;
        }
        for (std::size_t i = 0; i < n_; ++i)
            E_[i] = E0[i] + tau * dE[i];
    }
}

double Sdpd::ito_factor(std::size_t i, std::size_t j) const {
    if (!p_.fluctuations) return 1;
    const double Ti = T_[i], Tj = T_[j];
    const double Ci = eos_->heat_capacity(E_[i], 1 / d_[i]),
                 Cj = eos_->heat_capacity(E_[j], 1 / d_[j]);
    return 1 + (Tj * Tj / Ci + Ti * Ti / Cj) / ((Ti + Tj) * (Ti + Tj));
}

void Sdpd::fluctuate(double tau) {
    const auto ud = static_cast<std::size_t>(p_.dim);
    const double visc = 2.0 * (p_.dim + 2) / (p_.dim + 3) * p_.eta;
    const double s = std::sqrt(12 * tau); // uniform increments of variance tau
    r123::Philox4x64 philox;
    std::vector<double> dp(n_ * ud, 0.0);
    std::vector<std::array<double, 3>> pair_dp(pairs_.size());
    for (std::size_t k = 0; k < pairs_.size(); ++k) {
        const auto& q = pairs_[k];
        const std::uint64_t lo = std::min(q.i, q.j), hi = std::max(q.i, q.j);
        // Ten increments: G (up to 3 x 3) and dV; the sign of dV follows the pair's order, so
        // that dV_ij = -dV_ji.
        double u[12];
        for (std::uint64_t blk = 0; blk < 3; ++blk) {
            const auto r =
                philox({{static_cast<std::uint64_t>(step_), lo, hi, blk}}, {{p_.seed, 0x5DBDu}});
            for (int c = 0; c < 4; ++c)
                u[4 * blk + static_cast<std::uint64_t>(c)] =
                    (static_cast<double>(r[static_cast<std::size_t>(c)] >> 11) * 0x1.0p-53 - 0.5) *
                    s;
        }
        const double omega = -kernel_.dw(q.r) / (q.r * d_[q.i] * d_[q.j]);
        const double a = visc * omega, c = 2 * p_.kappa * omega;
        const double Ti = T_[q.i], Tj = T_[q.j];
        const double A = std::sqrt(8 * a * Ti * Tj / (Ti + Tj)), C = std::sqrt(2 * c * Ti * Tj);
        for (std::size_t x = 0; x < ud; ++x) {
            double w = 0; // (dW e)_x, dW = (G + G^T) / 2
            for (std::size_t y = 0; y < ud; ++y)
                w += 0.5 * (u[x * ud + y] + u[y * ud + x]) * q.e[y];
            pair_dp[k][x] = A * w;
            dp[q.i * ud + x] += A * w;
            dp[q.j * ud + x] -= A * w;
        }
        const double dV = (q.i < q.j ? 1.0 : -1.0) * u[9];
        E_[q.i] += C * dV;
        E_[q.j] -= C * dV;
    }
    std::vector<double> vbar(n_ * ud);
    for (std::size_t k = 0; k < n_ * ud; ++k) {
        const double v0 = v_[k];
        v_[k] += dp[k] / p_.mass;
        vbar[k] = 0.5 * (v0 + v_[k]);
    }
    // The kinetic energy each pair's kick changed, dp.(vbar_i - vbar_j), half from each.
    for (std::size_t k = 0; k < pairs_.size(); ++k) {
        const auto& q = pairs_[k];
        double w = 0;
        for (std::size_t x = 0; x < ud; ++x)
            w += pair_dp[k][x] * (vbar[q.i * ud + x] - vbar[q.j * ud + x]);
        E_[q.i] -= 0.5 * w;
        E_[q.j] -= 0.5 * w;
    }
}

void Sdpd::drift(double tau) {
    const auto ud = static_cast<std::size_t>(p_.dim);
    for (std::size_t k = 0; k < r_.size(); ++k) {
        const double L = p_.box[k % ud];
        r_[k] += tau * v_[k];
        r_[k] -= L * std::floor(r_[k] / L);
    }
}

void Sdpd::check_state() const {
    const auto ud = static_cast<std::size_t>(p_.dim);
    for (std::size_t i = 0; i < n_; ++i) {
        bool finite = std::isfinite(E_[i]);
        for (std::size_t x = 0; x < ud; ++x)
            finite &= std::isfinite(r_[i * ud + x]) && std::isfinite(v_[i * ud + x]);
        if (!finite)
            throw NumericalError(fmt::format("SDPD step {}: particle {} has a NaN or infinite "
                                             "state (time step beyond the stability limit?)",
                                             step_, i));
        if (!(E_[i] > 0))
            throw NumericalError(fmt::format("SDPD step {}: particle {} has internal energy {:g} "
                                             "<= 0 (reduce dt)",
                                             step_, i, E_[i]));
    }
}

void Sdpd::step() {
    kick(0.5 * p_.dt);
    update_state(); // the energies changed: T and P
    drift(p_.dt);
    build_pairs();
    update_state();
    kick(0.5 * p_.dt);
    update_state();
    if (p_.fluctuations) {
        fluctuate(p_.dt);
        update_state();
    }
    ++step_;
    check_state();
}

Thermo Sdpd::thermo() const {
    Thermo t;
    const auto ud = static_cast<std::size_t>(p_.dim);
    double inv_t = 0;
    for (std::size_t i = 0; i < n_; ++i) {
        for (std::size_t x = 0; x < ud; ++x) {
            const double v = v_[i * ud + x];
            t.kinetic += 0.5 * p_.mass * v * v;
            t.momentum[x] += p_.mass * v;
        }
        t.internal += E_[i];
        t.entropy += eos_->entropy(E_[i], 1 / d_[i]);
        inv_t += 1 / T_[i];
    }
    t.mean_temperature = static_cast<double>(n_) / inv_t;
    return t;
}

double Sdpd::entropy_production() const {
    const auto ud = static_cast<std::size_t>(p_.dim);
    const double visc = 2.0 * (p_.dim + 2) / (p_.dim + 3) * p_.eta;
    double s = 0;
    for (const auto& q : pairs_) {
        const double omega = -kernel_.dw(q.r) / (q.r * d_[q.i] * d_[q.j]);
        double v2 = 0, ev = 0;
        for (std::size_t x = 0; x < ud; ++x) {
            const double vij = v_[q.i * ud + x] - v_[q.j * ud + x];
            v2 += vij * vij;
            ev += q.e[x] * vij;
        }
        const double Ti = T_[q.i], Tj = T_[q.j];
        s += 0.5 * visc * omega * (v2 + ev * ev) * (1 / Ti + 1 / Tj) +
             2 * p_.kappa * omega * (Ti - Tj) * (Ti - Tj) / (Ti * Tj);
    }
    return s;
}

} // namespace cg::sim
