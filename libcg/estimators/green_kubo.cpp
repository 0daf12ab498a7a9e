#include "estimators/green_kubo.hpp"

#include "core/error.hpp"
#include "estimators/correlation.hpp"

#include <fftw3.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>

namespace cg::estimators {

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

struct Plateau {
    double value = nan, error = nan;
    std::size_t a = 0, b = 0; // window [a, b] in lags
    std::string flag = "no-plateau";
};

// (a) The first plateau: the earliest start a for which some window [a, b] (b >= 2a, on a log
// grid) has every point of I within 1 sigma of the window's mean and its two ends within
// 1 sigma(b) of each other; of those windows the longest. The value is the plain mean over the
// window and its error the mean sigma (the points are strongly correlated: averaging them does
// not shrink the error). Measured on OU over 200 seeds (tests, docs/performance.md) this gives
// calibrated error bars; the 1/sigma^2-weighted mean and a 2-sigma tolerance, which favour the
// earliest, not yet converged lags, covered the exact value in only 41 % (1 sigma) and 76 %
// (2 sigma) of the runs. Later flat stretches, such as the zero a bounded variable's integral
// decays to, are not the plateau: the earliest one is.
Plateau statistical_plateau(const std::vector<double>& I, const std::vector<double>& sig) {
    Plateau best;
    const std::size_t L = I.size() - 1;
    std::vector<std::size_t> grid;
    for (double g = 1; g <= static_cast<double>(L); g *= 1.15) {
        auto k = static_cast<std::size_t>(std::lround(g));
        if (grid.empty() || k != grid.back()) grid.push_back(k);
    }
    if (grid.empty() || grid.back() != L) grid.push_back(L);
    for (std::size_t ia = 0; ia < grid.size() && best.flag != "ok"; ++ia)
        for (std::size_t ib = grid.size(); ib-- > ia + 1;) {
            std::size_t a = grid[ia], b = grid[ib];
            if (b < 2 * a) break;
            double sum = 0, sum_sig = 0;
            bool ok = true;
            for (std::size_t k = a; k <= b; ++k) {
                if (!(sig[k] > 0)) {
                    ok = false;
                    break;
                }
                sum += I[k], sum_sig += sig[k];
            }
            if (!ok) continue;
            const double count = static_cast<double>(b - a + 1), mean = sum / count;
            if (std::abs(I[b] - I[a]) > sig[b]) continue;
            for (std::size_t k = a; k <= b && ok; ++k)
                ok = std::abs(I[k] - mean) <= sig[k];
            if (!ok) continue;
            best.value = mean;
            best.error = sum_sig / count;
            best.a = a, best.b = b;
            best.flag = "ok";
            break; // the longest window from this start
        }
    return best;
}

struct Spectral {
    double value = nan, error = nan;
    std::size_t cutoff = 0;
    bool ok = false;
};

// (b) S(0) from the averaged periodogram P(w_k), k >= 1, of M series (each P_k then has
// variance S_k^2 / M): a Pade model S(w) = 1 / (c0 + c1 w^2) fitted by Gauss-Newton with weights
// M / S^2 to the lowest K frequencies, K the largest (geometric steps) whose fit still passes
// chi^2 <= dof + 3 sqrt(2 dof); D = S(0) / 2 = 1 / (2 c0).
Spectral spectral_zero(const std::vector<double>& P, double dw, double M) {
    Spectral out;
    const std::size_t n = P.size();
    for (std::size_t K = 6; K < n;
         K = std::max(K + 1, static_cast<std::size_t>(static_cast<double>(K) * 1.3))) {
        double mean = 0;
        for (std::size_t k = 1; k <= K; ++k)
            mean += P[k];
        mean /= static_cast<double>(K);
        if (!(mean > 0)) break;
        double c0 = 1 / mean, c1 = 0, var_c0 = nan;
        bool ok = true;
        for (int it = 0; it < 50 && ok; ++it) {
            double a00 = 0, a01 = 0, a11 = 0, g0 = 0, g1 = 0;
            for (std::size_t k = 1; k <= K; ++k) {
                double w2 = std::pow(static_cast<double>(k) * dw, 2);
                double den = c0 + c1 * w2;
                if (!(den > 0)) {
                    ok = false;
                    break;
                }
                double m = 1 / den, wt = M / (m * m);
                double j0 = -m * m, j1 = -w2 * m * m, res = P[k] - m;
                a00 += wt * j0 * j0, a01 += wt * j0 * j1, a11 += wt * j1 * j1, g0 += wt * j0 * res,
                    g1 += wt * j1 * res;
            }
            double det = a00 * a11 - a01 * a01;
            if (!ok || !(det > 0)) {
                ok = false;
                break;
            }
            double d0 = (a11 * g0 - a01 * g1) / det, d1 = (a00 * g1 - a01 * g0) / det;
            c0 += d0, c1 += d1;
            var_c0 = a11 / det;
            if (std::abs(d0) < 1e-12 * std::abs(c0) &&
                std::abs(d1) <= 1e-12 * (std::abs(c1) + 1e-300))
                break;
        }
        if (!ok || !(c0 > 0)) break;
        double chi2 = 0;
        for (std::size_t k = 1; k <= K; ++k) {
            double m = 1 / (c0 + c1 * std::pow(static_cast<double>(k) * dw, 2));
            chi2 += M * std::pow(P[k] - m, 2) / (m * m);
        }
        double dof = static_cast<double>(K) - 2;
        if (!(chi2 <= dof + 3 * std::sqrt(2 * dof))) break;
        out.value = 0.5 / c0;
        out.error = 0.5 * std::sqrt(var_c0) / (c0 * c0);
        out.cutoff = K;
        out.ok = true;
    }
    return out;
}

} // namespace

results::Result green_kubo(const mapping::Series& s, const GreenKuboOptions& o) {
    const std::vector<double>& J = o.use_x_as_flux ? s.x : s.xdot;
    if (J.empty())
        throw InputError(s.name +
                         ": no flux (Ẋ needs velocities; or use the column itself as the flux)");
    const std::size_t d = s.dim, R = s.replicas, T = s.frames;
    if (T < 20) throw InputError("a Green-Kubo integral needs a longer series");
    const double dt = s.dt.value_or(1.0);
    std::size_t L = o.max_lag ? o.max_lag : std::max<std::size_t>(T / 10, 2);
    L = std::min(L, T / 2);
    // The series whose spread gives sigma: groups of replicas, or time blocks of one series.
    // The independent estimates whose spread gives sigma: each replica over the whole run, or
    // time blocks of the replica average (few replicas, or replicas coupled to one another, such
    // as the atoms of one liquid, whose collective motion their spread would miss).
    struct Part {
        std::size_t first, length;
        std::vector<std::size_t> replicas;
    };
    std::vector<Part> parts;
    const bool by_replica = o.independent_replicas && R >= 8;
    if (by_replica) {
        for (std::size_t r = 0; r < R; ++r)
            parts.push_back({0, T, {r}});
    } else {
        std::size_t B = o.blocks ? o.blocks : std::min<std::size_t>(50, T / (5 * L));
        if (B < 2) B = std::min<std::size_t>(2, T / L);
        B = std::max<std::size_t>(B, 1);
        std::vector<std::size_t> all(R);
        std::iota(all.begin(), all.end(), std::size_t{0});
        for (std::size_t b = 0; b < B; ++b)
            parts.push_back({b * (T / B), T / B, all});
    }
    const std::size_t P = parts.size(), dd = d * d;
    // dJ = J - <J> with <J> pooled over every replica and frame: a per-series mean would bias
    // each integral by about -2 tau D / T_series.
    std::vector<double> mean_flux(d, 0.0);
    for (std::size_t k = 0; k < T * R; ++k)
        for (std::size_t c = 0; c < d; ++c)
            mean_flux[c] += J[k * d + c];
    for (auto& m : mean_flux)
        m /= static_cast<double>(T * R);
    // Per part: C_ij(t) and the running integral.
    std::vector<std::vector<double>> I(P, std::vector<double>((L + 1) * dd, 0.0));
    std::vector<double> Cmean((L + 1) * dd, 0.0);
    // Periodogram of each component (diagonal), averaged, for the spectral method.
    std::vector<std::vector<double>> pgram(d);
    std::size_t npg = 0;
    // Per component: the periodogram averaged within each part, and over parts its sum and sum
    // of squares (their spread measures the noise of the average, whatever couples the replicas).
    std::vector<std::vector<double>> pg_part(d), pg_sq(d);
    for (std::size_t p = 0; p < P; ++p) {
        const std::size_t n = parts[p].length;
        for (std::size_t c = 0; c < d; ++c)
            pg_part[c].assign(n / 2 + 1, 0.0);
        std::vector<double> C((L + 1) * dd, 0.0);
        std::vector<double> buf(n);
        std::vector<fftw_complex> spec(n / 2 + 1);
        fftw_plan plan =
            fftw_plan_dft_r2c_1d(static_cast<int>(n), buf.data(), spec.data(), FFTW_ESTIMATE);
        for (std::size_t rep : parts[p].replicas) {
            const double* base = J.data() + (parts[p].first * R + rep) * d;
            auto Cr = cross_covariances(base, n, d, R * d, L, mean_flux.data());
            for (std::size_t q = 0; q < C.size(); ++q)
                C[q] += Cr[q] / static_cast<double>(parts[p].replicas.size());
            // Periodogram P(w_k) = dt / n |sum_t dJ(t) e^{-i w_k t}|^2 of each component.
            for (std::size_t c = 0; c < d; ++c) {
                for (std::size_t k = 0; k < n; ++k)
                    buf[k] = base[k * R * d + c] - mean_flux[c];
                fftw_execute(plan);
                for (std::size_t k = 0; k < n / 2 + 1; ++k)
                    pg_part[c][k] += dt / static_cast<double>(n) *
                                     (spec[k][0] * spec[k][0] + spec[k][1] * spec[k][1]) /
                                     static_cast<double>(parts[p].replicas.size());
            }
        }
        fftw_destroy_plan(plan);
        for (std::size_t c = 0; c < d; ++c) {
            if (pgram[c].empty()) pgram[c].assign(n / 2 + 1, 0.0), pg_sq[c].assign(n / 2 + 1, 0.0);
            for (std::size_t k = 0; k < n / 2 + 1 && k < pgram[c].size(); ++k)
                pgram[c][k] += pg_part[c][k], pg_sq[c][k] += pg_part[c][k] * pg_part[c][k];
        }
        for (std::size_t q = 0; q < C.size(); ++q)
            Cmean[q] += C[q] / static_cast<double>(P);
        for (std::size_t t = 1; t <= L; ++t)
            for (std::size_t q = 0; q < dd; ++q)
                I[p][t * dd + q] =
                    I[p][(t - 1) * dd + q] + 0.5 * dt * (C[(t - 1) * dd + q] + C[t * dd + q]);
        npg = n;
    }
    // The averaged periodogram's noise: var(P_k) = S_k^2 / M_eff, with M_eff measured from the
    // spread of the parts over the lower half of the frequencies (one part: M = 1, a single
    // periodogram).
    std::vector<double> effective_periodograms(d, 1.0);
    for (std::size_t c = 0; c < d; ++c) {
        double rel = 0;
        std::size_t used = 0;
        for (std::size_t k = 1; k < pgram[c].size() / 2; ++k) {
            double m = pgram[c][k] / static_cast<double>(P);
            if (!(m > 0) || P < 2) continue;
            double var = (pg_sq[c][k] / static_cast<double>(P) - m * m) * static_cast<double>(P) /
                         static_cast<double>(P - 1);
            rel += var / (m * m), ++used;
        }
        if (used && rel > 0)
            effective_periodograms[c] = static_cast<double>(P) / (rel / static_cast<double>(used));
        for (auto& v : pgram[c])
            v /= static_cast<double>(P);
    }

    results::Result r;
    r.kind = "green-kubo";
    r.variable = s.name;
    auto& tau = r.add_column("tau");
    for (std::size_t t = 0; t <= L; ++t)
        tau.push_back(static_cast<double>(t) * dt);
    for (std::size_t i = 0; i < d; ++i)
        for (std::size_t j = 0; j < d; ++j) {
            const std::size_t q = i * d + j;
            std::string name =
                d == 1 ? "D" : fmt::format("D_{}{}", s.components[i], s.components[j]);
            std::vector<double> mean(L + 1, 0.0), err(L + 1, 0.0), corr(L + 1);
            for (std::size_t t = 0; t <= L; ++t) {
                double m = 0, m2 = 0;
                for (std::size_t p = 0; p < P; ++p)
                    m += I[p][t * dd + q], m2 += I[p][t * dd + q] * I[p][t * dd + q];
                m /= static_cast<double>(P);
                double var =
                    P > 1 ? std::max(0.0, (m2 / static_cast<double>(P) - m * m) *
                                              static_cast<double>(P) / static_cast<double>(P - 1))
                          : nan;
                mean[t] = o.prefactor * m;
                err[t] = o.prefactor * std::sqrt(var / static_cast<double>(P));
                corr[t] = o.prefactor * Cmean[t * dd + q];
            }
            r.add_column(d == 1 ? "C" : "C_" + name.substr(2), corr);
            r.add_column(name, mean);
            r.add_column(name + "_error", err);
            // The trapezoid rule needs the correlation resolved: it must not lose half its value
            // within one sampling interval.
            if (i == j && L >= 1 && corr[0] > 0 && corr[1] < 0.5 * corr[0])
                r.warnings.push_back(fmt::format(
                    "{}: the correlation falls to {:.2f} of its start within one frame: "
                    "the sampling is too coarse to resolve it and the integral is biased "
                    "(sample the flux more often)",
                    name, corr[1] / corr[0]));
            Plateau pl = statistical_plateau(mean, err);
            // The plateau problem: after the window the integral falls toward zero beyond errors.
            if (pl.flag == "ok") {
                bool turns = false;
                for (std::size_t t = pl.b + 1; t <= L; ++t)
                    if (std::abs(mean[t]) < std::abs(pl.value) - 3 * err[t] &&
                        std::abs(mean[t]) < std::abs(pl.value))
                        turns = true;
                if (turns) {
                    pl.flag = "plateau-problem";
                    r.warnings.push_back(fmt::format(
                        "{}: the running integral turns over toward zero after its plateau "
                        "(the plateau problem, eq. 58): the value is the plateau before the "
                        "turn, tau in [{:g}, {:g}]",
                        name, tau[pl.a], tau[pl.b]));
                } else if (!(std::abs(pl.value) > 2 * pl.error)) {
                    pl.flag = "too-short";
                    r.warnings.push_back(fmt::format(
                        "{}: the error is comparable to the value: the series is too short", name));
                }
            } else {
                r.warnings.push_back(fmt::format(
                    "{}: no plateau found (no window where the running integral is flat "
                    "within its errors): reported as no value",
                    name));
            }
            r.scalars.emplace_back(name + "_plateau", pl.flag == "no-plateau" ? nan : pl.value);
            r.scalars.emplace_back(name + "_plateau_error",
                                   pl.flag == "no-plateau" ? nan : pl.error);
            r.scalars.emplace_back(name + "_window_start",
                                   pl.flag == "no-plateau" ? nan : tau[pl.a]);
            r.scalars.emplace_back(name + "_window_end", pl.flag == "no-plateau" ? nan : tau[pl.b]);
            std::string flag = pl.flag;
            if (i == j && npg > 0) {
                double dw = 2 * std::numbers::pi / (static_cast<double>(npg) * dt);
                Spectral sp = spectral_zero(pgram[i], dw, effective_periodograms[i]);
                double v = sp.ok ? o.prefactor * sp.value : nan,
                       e = sp.ok ? o.prefactor * sp.error : nan;
                r.scalars.emplace_back(name + "_spectral", v);
                r.scalars.emplace_back(name + "_spectral_error", e);
                r.scalars.emplace_back(name + "_spectral_cutoff",
                                       sp.ok ? static_cast<double>(sp.cutoff) * dw : nan);
                if (sp.ok && pl.flag != "no-plateau" &&
                    std::abs(v - pl.value) > 3 * std::sqrt(e * e + pl.error * pl.error)) {
                    r.warnings.push_back(fmt::format(
                        "{}: the statistical plateau ({:.4g} +- {:.2g}) and the spectral "
                        "estimate ({:.4g} +- {:.2g}) disagree",
                        name, pl.value, pl.error, v, e));
                    if (flag == "ok") flag = "methods-disagree";
                }
            }
            r.info.emplace_back(name + "_flag", flag);
        }
    r.scalars.emplace_back("dt", dt);
    r.scalars.emplace_back("series_for_errors", static_cast<double>(P));
    r.info.emplace_back(
        "errors", by_replica
                      ? fmt::format("spread of {} replicas", R)
                      : fmt::format("spread of {} time blocks of the average over {} replica{}", P,
                                    R, R == 1 ? "" : "s"));
    r.info.emplace_back("flux", o.use_x_as_flux ? "the variable itself" : s.xdot_route);
    if (!s.dt) r.warnings.push_back("the series has no time step: times are in frames");
    if (P < 2) r.warnings.push_back("fewer than 2 independent series: no error bars");
    return r;
}

} // namespace cg::estimators
