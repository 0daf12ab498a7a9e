#include "estimators/kramers_moyal.hpp"

#include "core/error.hpp"
#include "estimators/correlation.hpp"
#include "estimators/histogram.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace cg::estimators {

namespace {
constexpr double nan = std::numeric_limits<double>::quiet_NaN();

// Least-squares line through (t_j, y_j): the intercept (the value at t = 0).
double intercept(const std::vector<double>& t, const std::vector<double>& y) {
    double n = 0, st = 0, sy = 0, stt = 0, sty = 0;
    for (std::size_t j = 0; j < t.size(); ++j) {
        if (!std::isfinite(y[j])) continue;
        n += 1, st += t[j], sy += y[j], stt += t[j] * t[j], sty += t[j] * y[j];
    }
    if (n < 2) return nan;
    double den = n * stt - st * st;
    return den != 0 ? (sy * stt - st * sty) / den : nan;
}

// Least-squares parabola y = c0 + c1 t + c2 t^2 through (t_j, y_j), three points or more:
// c0 (the value at t = 0) and c2 (the curvature), or NaN.
void parabola(const std::vector<double>& t, const std::vector<double>& y, double& c0, double& c2) {
    c0 = c2 = nan;
    double scale = 0;
    for (double v : t)
        scale = std::max(scale, std::abs(v));
    if (!(scale > 0)) return;
    double S[5] = {0, 0, 0, 0, 0}, b[3] = {0, 0, 0};
    std::size_t n = 0;
    for (std::size_t j = 0; j < t.size(); ++j) {
        if (!std::isfinite(y[j])) continue;
        const double u = t[j] / scale;
        double p = 1;
        for (int k = 0; k < 5; ++k, p *= u)
            S[k] += p;
        b[0] += y[j], b[1] += u * y[j], b[2] += u * u * y[j];
        ++n;
    }
    if (n < 3) return;
    // Cramer's rule on [[S0 S1 S2] [S1 S2 S3] [S2 S3 S4]] (c0, c1, c2) = b.
    auto det3 = [](double a, double b_, double c, double d, double e, double f, double g, double h,
                   double i) {
        return a * (e * i - f * h) - b_ * (d * i - f * g) + c * (d * h - e * g);
    };
    const double det = det3(S[0], S[1], S[2], S[1], S[2], S[3], S[2], S[3], S[4]);
    if (!(std::abs(det) > 1e-14)) return;
    c0 = det3(b[0], S[1], S[2], b[1], S[2], S[3], b[2], S[3], S[4]) / det;
    c2 = det3(S[0], S[1], b[0], S[1], S[2], b[1], S[2], S[3], b[2]) / det / (scale * scale);
}
// The integral of rho(t) = C(t) / C(0) (trapezoid) up to its first zero, from the autocovariance
// summed over copies; NaN when C(0) is not positive.
double correlation_time(const std::vector<double>& cov) {
    if (cov.empty() || !(cov[0] > 0)) return nan;
    double tau = 0.5;
    for (std::size_t t = 1; t < cov.size() && cov[t] > 0; ++t)
        tau += cov[t] / cov[0];
    return tau;
}

// The correlation time of exact velocities Ẋ, integral of rho(t) = C(t) / C(0) (trapezoid) up
// to its first zero, in frames; NaN without velocities. Positions are diffusive, and their
// increments' moments give D, only at lags well beyond it: for Langevin dynamics the naive D2
// at lag tau is D [1 - (1 - e^{-x}) / x], x = tau / tau_v.
double velocity_time(const mapping::Series& s) {
    if (s.xdot.empty() || s.xdot_route.find("velocities") == std::string::npos || s.frames < 8)
        return nan;
    const std::size_t max_lag = std::min<std::size_t>(s.frames / 2, 2000);
    std::vector<double> cov(max_lag + 1, 0.0), one(s.frames);
    for (std::size_t r = 0; r < s.replicas; ++r)
        for (std::size_t c = 0; c < s.dim; ++c) {
            for (std::size_t t = 0; t < s.frames; ++t)
                one[t] = s.rate_at(t, r, c);
            auto a = autocovariance(one.data(), s.frames, max_lag, 1);
            for (std::size_t t = 0; t <= max_lag; ++t)
                cov[t] += a[t];
        }
    return correlation_time(cov);
}

// Whether the displacement over the shortest lag l0 already spreads as X itself does: the mean
// square of X(t + l0) - X(t) past the variance of X. Both come from sums over the series in its
// order (frames, replicas, components), held whole or streamed: the same to the last bit.
struct Spread {
    double n = 0, m = 0; // the values, the displacements
    double sum = 0, var = 0, msd = 0;
    double mean() const { return sum / n; }
    bool beyond() const { return var > 0 && msd > var; }
};

bool lags_beyond_relaxation(const mapping::Series& s, std::size_t l0) {
    Spread sp;
    const std::size_t D = s.dim;
    sp.n = static_cast<double>(s.samples() * D);
    sp.m = static_cast<double>((s.frames - l0) * s.replicas * D);
    for (double v : s.x)
        sp.sum += v;
    const double mean = sp.mean();
    for (double v : s.x)
        sp.var += (v - mean) * (v - mean) / sp.n;
    for (std::size_t t = 0; t + l0 < s.frames; ++t)
        for (std::size_t rep = 0; rep < s.replicas; ++rep)
            for (std::size_t c = 0; c < D; ++c) {
                const double dx = s.at(t + l0, rep, c) - s.at(t, rep, c);
                sp.msd += dx * dx / sp.m;
            }
    return sp.beyond();
}

} // namespace

namespace {
std::vector<std::size_t> checked_lags(std::vector<std::size_t> lags, std::size_t frames,
                                      const std::string& source, const std::string& name) {
    std::sort(lags.begin(), lags.end());
    lags.erase(std::unique(lags.begin(), lags.end()), lags.end());
    if (lags.empty()) throw InputError("give at least one lag");
    if (lags.front() == 0) throw InputError("lags are in frames and start at 1");
    if (lags.back() >= frames)
        throw InputError(fmt::format("{}{}: lag {} frames, the series has {}",
                                     source.empty() ? "" : source + ": ", name, lags.back(),
                                     frames));
    return lags;
}
} // namespace

std::vector<std::size_t> checked_lags(std::vector<std::size_t> lags, const mapping::Series& s) {
    return checked_lags(std::move(lags), s.frames, s.source, s.name);
}

namespace detail {

// Per block of the plan, bin and lag: the count of origins, the sums of dX (D) and of dX dX
// (the npair of the upper triangle).
struct MomentSums {
    std::size_t D, L, stride, nb;
    std::vector<std::vector<double>> acc;
    MomentSums(std::size_t blocks, std::size_t dim, std::size_t lags, const Binning& bins)
        : D(dim), L(lags), stride(1 + dim + dim * (dim + 1) / 2),
          nb(bins.dense() ? bins.size() : 0), acc(blocks, std::vector<double>(nb * L * stride)) {}
    void grow(std::size_t need) {
        if (need <= nb) return;
        nb = need;
        for (auto& a : acc)
            a.resize(nb * L * stride, 0.0);
    }
    // The origin x0 (D values) of a replica, in block b; at(l) gives its values l lags later,
    // for the first `within` lags (those that fall inside the series).
    template <class At>
    void add(Binning& bins, std::size_t b, const double* x0, std::size_t within, At at) {
        std::size_t k = bins.index(x0);
        if (k == Binning::npos) return;
        grow(k + 1);
        for (std::size_t l = 0; l < within; ++l) {
            const double* x1 = at(l);
            double* a = &acc[b][(k * L + l) * stride];
            a[0] += 1;
            std::size_t p = 0;
            for (std::size_t i = 0; i < D; ++i) {
                double di = x1[i] - x0[i];
                a[1 + i] += di;
                for (std::size_t j = i; j < D; ++j)
                    a[1 + D + p++] += di * (x1[j] - x0[j]);
            }
        }
    }
};

} // namespace detail

namespace {

// What the result takes of the series besides the sums.
struct MomentsOf {
    std::string name, unwrapping;
    std::vector<std::string> components;
    double dt = 1;
    bool has_dt = false;
    double tau_v = nan;    // the velocities' correlation time, frames (NaN: none)
    bool too_long = false; // lags_beyond_relaxation
};

results::Result moments_result(const MomentsOf& s, const std::vector<std::size_t>& lags,
                               Binning& bins, const BlockPlan& plan, detail::MomentSums& moments,
                               const KramersMoyalOptions& o) {
    const double dt = s.dt;
    const std::size_t D = s.components.size(), L = lags.size();
    const std::size_t npair = D * (D + 1) / 2; // upper triangle of M2
    const std::size_t B = plan.blocks();
    const std::size_t stride = moments.stride;
    std::size_t nb = bins.size();
    moments.grow(nb);
    const auto& acc = moments.acc;

    std::vector<double> total(nb * L * stride, 0.0);
    for (const auto& a : acc)
        for (std::size_t q = 0; q < total.size(); ++q)
            total[q] += a[q];

    // Naive D1, D2 per bin and lag from accumulated sums, and their tau -> 0 extrapolation.
    std::vector<double> taus;
    for (auto l : lags)
        taus.push_back(static_cast<double>(l) * dt);
    const std::size_t nq = D + npair; // D1 components, then D2 upper triangle
    auto estimate = [&](const double* sums, std::vector<double>& naive,
                        std::vector<double>& corrected) {
        naive.assign(L * nq, nan);
        // The linear intercepts, then (three lags or more) the parabola's and its curvature,
        // then (four or more) the intercept of the parabola through all but the longest lag.
        corrected.assign(4 * nq, nan);
        for (std::size_t l = 0; l < L; ++l) {
            const double* a = sums + l * stride;
            if (a[0] <= 0) continue;
            for (std::size_t i = 0; i < D; ++i)
                naive[l * nq + i] = a[1 + i] / a[0] / taus[l];
            // The raw second moment: its tau -> 0 limit is the same as the conditional
            // covariance's, and on the suite's cases it curves less in the lag.
            for (std::size_t p = 0; p < npair; ++p)
                naive[l * nq + D + p] = a[1 + D + p] / a[0] / (2 * taus[l]);
        }
        if (L >= 2)
            for (std::size_t q = 0; q < nq; ++q) {
                std::vector<double> y(L);
                for (std::size_t l = 0; l < L; ++l)
                    y[l] = naive[l * nq + q];
                corrected[q] = intercept(taus, y);
                if (L >= 3) parabola(taus, y, corrected[nq + q], corrected[2 * nq + q]);
                if (L >= 4) {
                    double c2 = nan;
                    parabola(std::vector<double>(taus.begin(), taus.end() - 1),
                             std::vector<double>(y.begin(), y.end() - 1), corrected[3 * nq + q],
                             c2);
                }
            }
    };
    std::vector<std::string> qnames;
    for (std::size_t i = 0; i < D; ++i)
        qnames.push_back("D1_" + s.components[i]);
    for (std::size_t i = 0; i < D; ++i)
        for (std::size_t j = i; j < D; ++j)
            qnames.push_back("D2_" + s.components[i] + s.components[j]);

    results::Result r;
    r.kind = "kramers-moyal";
    r.variable = s.name;
    for (std::size_t d = 0; d < D; ++d)
        r.add_column(s.components[d]);
    std::vector<std::size_t> col_corr(nq), col_corr_err(nq), col_naive(nq * L),
        col_naive_err(nq * L);
    for (std::size_t q = 0; q < nq; ++q) {
        col_corr[q] = r.columns.size();
        r.add_column(qnames[q]);
        col_corr_err[q] = r.columns.size();
        r.add_column(qnames[q] + "_error");
    }
    for (std::size_t l = 0; l < L; ++l)
        for (std::size_t q = 0; q < nq; ++q) {
            col_naive[l * nq + q] = r.columns.size();
            r.add_column(fmt::format("{}_lag{}", qnames[q], lags[l]));
            col_naive_err[l * nq + q] = r.columns.size();
            r.add_column(fmt::format("{}_lag{}_error", qnames[q], lags[l]));
        }
    auto& count = r.add_column("count");
    std::vector<std::string> flags;
    // Inertia: a smallest lag within 40 velocity correlation times when the file has velocities
    // (the naive D2 is low by about tau_v / lag, and the extrapolation to lag 0 adds the terms
    // of each lag: two lags of 40 and 60 tau_v give an intercept about 4 % low); else D2
    // growing with the lag beyond errors in most bins (positions of overdamped motion give a D2
    // that falls with the lag, never one that rises).
    const double tau_v = s.tau_v;
    const std::size_t safe_lag =
        std::isfinite(tau_v) ? static_cast<std::size_t>(std::ceil(40 * tau_v)) : 0;
    const bool inertial_by_velocity = std::isfinite(tau_v) && lags.front() < safe_lag;
    std::size_t rising = 0, judged = 0;
    // Lags beyond the relaxation of X: the displacement over the shortest lag already spreads
    // as X itself does (its mean square past the variance of X), and D2 is then a property of
    // the equilibrium spread, not of the diffusion.
    const bool too_long = s.too_long;
    std::vector<double> naive, corr, jn, jc;
    std::vector<double> part(L * stride);
    for (std::size_t k = 0; k < nb; ++k) {
        auto c = bins.centre(k);
        for (std::size_t d = 0; d < D; ++d)
            r.columns[d].second.push_back(c[d]);
        const double* tk = &total[k * L * stride];
        estimate(tk, naive, corr);
        count.push_back(tk[0]);
        // Jackknife over blocks for every quantity at once.
        // Slots: the linear intercept, each lag's naive value, the parabola's intercept and its
        // curvature, nq each.
        // The sums are of each value less the slot's first: the leave-one-out values differ
        // little, and s2 - s1^2 / u of the values themselves would lose the digits of their
        // spread (errors to 1e-11 between sums added in another order, as under mpirun).
        std::vector<double> s1(nq * (L + 3), 0.0), s2(nq * (L + 3), 0.0), first(nq * (L + 3));
        std::vector<std::size_t> used(nq * (L + 3), 0);
        // Blocks with samples in this bin: with fewer than two, every leave-one-out estimate
        // but one is the total, and the jackknife would report an error of 0.
        std::size_t occupied = 0;
        for (std::size_t b = 0; b < B; ++b)
            occupied += acc[b][k * L * stride] > 0;
        if (plan.count >= 2)
            for (std::size_t b = 0; b < B; ++b) {
                const double* ab = &acc[b][k * L * stride];
                for (std::size_t q = 0; q < L * stride; ++q)
                    part[q] = tk[q] - ab[q];
                estimate(part.data(), jn, jc);
                for (std::size_t q = 0; q < nq; ++q) {
                    auto add = [&](std::size_t slot, double v) {
                        if (!std::isfinite(v)) return;
                        if (used[slot] == 0) first[slot] = v;
                        v -= first[slot];
                        s1[slot] += v, s2[slot] += v * v, ++used[slot];
                    };
                    add(q, jc[q]);
                    for (std::size_t l = 0; l < L; ++l)
                        add(nq * (l + 1) + q, jn[l * nq + q]);
                    add(nq * (L + 1) + q, jc[nq + q]);
                    add(nq * (L + 2) + q, jc[2 * nq + q]);
                }
            }
        auto jk = [&](std::size_t slot) {
            if (used[slot] < 2 || occupied < 2) return nan;
            double u = static_cast<double>(used[slot]);
            return jackknife_sums(s1[slot], s2[slot], u);
        };
        // With three lags or more the value is the parabola's intercept: a line's is biased by
        // any curvature, also one within its errors (the Ito matrix: bins flagged ok at lags of
        // 0.1-0.4 relaxation times were 1-4 % off, 0-48 % within 1 sigma). Its error adds the
        // extrapolation's own model dependence: the largest difference from the line's
        // intercept and (four lags or more) from the parabola's through all but the longest lag.
        // A bin is lag-nonlinear when any coefficient curves beyond 3 sigma.
        bool nonlinear = false;
        for (std::size_t q = 0; q < nq && L >= 3; ++q) {
            const double c2 = corr[2 * nq + q], e2 = jk(nq * (L + 2) + q);
            nonlinear = nonlinear || (std::isfinite(c2) && e2 > 0 && std::abs(c2) > 3 * e2);
        }
        for (std::size_t q = 0; q < nq; ++q) {
            if (L >= 3 && std::isfinite(corr[nq + q])) {
                const double lin = corr[q], quad = corr[nq + q];
                double spread = std::abs(quad - lin);
                if (L >= 4 && std::isfinite(corr[3 * nq + q]))
                    spread = std::max(spread, std::abs(quad - corr[3 * nq + q]));
                corr[q] = quad;
                r.columns[col_corr[q]].second.push_back(quad);
                r.columns[col_corr_err[q]].second.push_back(
                    std::hypot(jk(nq * (L + 1) + q), spread));
            } else {
                r.columns[col_corr[q]].second.push_back(corr[q]);
                r.columns[col_corr_err[q]].second.push_back(jk(q));
            }
            for (std::size_t l = 0; l < L; ++l) {
                r.columns[col_naive[l * nq + q]].second.push_back(naive[l * nq + q]);
                r.columns[col_naive_err[l * nq + q]].second.push_back(jk(nq * (l + 1) + q));
            }
        }
        std::string flag = tk[0] == 0                                 ? "empty"
                           : tk[0] < static_cast<double>(o.min_count) ? "under-sampled"
                                                                      : "ok";
        bool large = false, saturated = false;
        if (flag == "ok") {
            // D2 of each component at the smallest and the largest lag.
            std::size_t p = 0;
            for (std::size_t i = 0; i < D; ++i) {
                const std::size_t q = D + p;
                p += D - i; // the diagonal element (i, i) starts row i of the upper triangle
                const double lo = naive[q], hi = naive[(L - 1) * nq + q];
                const double elo = jk(nq + q), ehi = jk(nq * L + q);
                if (L >= 2 && std::isfinite(elo) && std::isfinite(ehi)) {
                    ++judged;
                    if (hi - lo > 3 * std::hypot(elo, ehi)) ++rising;
                }
                if (corr[q] < 0 || (L < 2 && naive[q] < 0)) flag = "negative-D2";
                // The extrapolation moved D2 by more than a quarter of the shortest lag's
                // value: it rests on lags comparable to the relaxation of X.
                if (L >= 2 && std::abs(corr[q] - lo) > 0.25 * std::abs(lo)) large = true;
                // The naive D2 changes by more than a fifth across the lags: the lags reach
                // where higher orders in the lag matter, and an intercept through them can be
                // off by more than its spread says (the Ito matrix's coarse harmonic case: bins
                // 4 % off, 6 % within 1 sigma, before this flag).
                if (L >= 2 && std::abs(hi - lo) > 0.2 * std::abs(lo)) large = true;
                // The mean square displacement from the bin hardly grows between the shortest
                // and the longest lag (less than a quarter of the linear growth of diffusion):
                // X has already spread over its local well, and D2 measures that spread.
                const double ratio = taus[L - 1] / taus[0];
                if (L >= 2 && lo > 0 && (hi * ratio / lo - 1) < 0.25 * (ratio - 1))
                    saturated = true;
            }
            // No value where one is expected (one lag only, or sums that overflowed).
            for (std::size_t q = 0; q < nq && flag == "ok"; ++q)
                if (!std::isfinite(corr[q])) flag = "no-value";
            if (flag == "ok" && saturated) flag = "lag-long";
            if (flag == "ok" && inertial_by_velocity) flag = "inertial";
            if (flag == "ok" && nonlinear) flag = "lag-nonlinear";
            if (flag == "ok" && large) flag = "large-extrapolation";
        }
        flags.push_back(flag);
    }
    // Flags that a stronger finding replaces (the values are usable, with that caveat).
    auto weak = [](const std::string& f) {
        return f == "ok" || f == "lag-nonlinear" || f == "large-extrapolation";
    };
    auto bins_flagged = [&](const char* f) {
        return static_cast<std::size_t>(std::count(flags.begin(), flags.end(), f));
    };
    const bool inertial_by_lags = !inertial_by_velocity && judged >= 2 && 2 * rising > judged;
    if (inertial_by_lags)
        // Inertia is what curves D2 in the lag here: the bins say so rather than lag-nonlinear.
        for (auto& f : flags)
            if (weak(f)) f = "inertial";
    if (inertial_by_velocity)
        r.warnings.push_back(fmt::format(
            "the velocities decorrelate in {:.3g} frames, and the smallest lag, {} frames, is "
            "within 40 of those: the positions are not yet diffusive there (inertia) and D2 is "
            "too small (for Langevin dynamics by the factor 1 - (1 - e^-x)/x, x = lag / {:.3g}); "
            "use lags of at least {} frames if X relaxes much more slowly than that, else "
            "take D from Green-Kubo (flag inertial)",
            tau_v, lags.front(), tau_v, safe_lag));
    if (inertial_by_lags)
        r.warnings.push_back(fmt::format(
            "D2 grows with the lag beyond its errors in {} of {} bins: the positions are not yet "
            "diffusive at these lags (inertia, or correlated noise), and the extrapolation to lag "
            "0 goes the wrong way; use longer lags (flag inertial)",
            rising, judged));
    if (const auto negative = bins_flagged("negative-D2"))
        r.warnings.push_back(fmt::format(
            "D2 comes out negative in {} bins (flag negative-D2): the lags are too long for the "
            "extrapolation to lag 0, or too few samples",
            negative));
    // 1-D: the local relaxation rate k = -dD1/dx from the shortest lag's drift in neighbouring
    // bins. Where k tau > 0.51 (1 - e^{-k tau} > 0.4) over the shortest lag, X relaxes within
    // the lag and the moments describe the relaxed spread, not the diffusion (flag lag-long).
    if (D == 1 && nb >= 3) {
        const auto& xc = r.columns[0].second;
        const auto& d1 = r.columns[col_naive[0]].second; // D1 at the shortest lag
        for (std::size_t b = 0; b < nb; ++b) {
            const std::size_t lo_b = b ? b - 1 : 0, hi_b = b + 1 < nb ? b + 1 : b;
            if (!std::isfinite(d1[lo_b]) || !std::isfinite(d1[hi_b])) continue;
            const double k = -(d1[hi_b] - d1[lo_b]) / (xc[hi_b] - xc[lo_b]);
            if (std::abs(k) * taus[0] > 0.4 && weak(flags[b])) flags[b] = "lag-long";
        }
    }
    {
        // Most bins relax within the lag: the rest sit between them (a barrier top between
        // wells) and are carried along over the same lag; flagged with them.
        std::size_t filled = 0;
        for (const auto& f : flags)
            filled += f != "empty" && f != "under-sampled";
        const std::size_t relaxed = bins_flagged("lag-long");
        if (relaxed > 0 && 2 * relaxed >= filled)
            for (auto& f : flags)
                if (weak(f)) f = "lag-long";
    }
    if (too_long) {
        for (auto& f : flags)
            if (weak(f)) f = "lag-long";
        r.warnings.push_back(fmt::format(
            "over the shortest lag ({} frames) X already moves as far as it spreads at "
            "equilibrium: the lags are beyond the relaxation of X and D1, D2 are not its drift and "
            "diffusion (flag lag-long); use shorter lags",
            lags.front()));
    }
    if (const auto beyond = bins_flagged("lag-long"); beyond && !too_long)
        r.warnings.push_back(fmt::format(
            "in {} bins X relaxes within the shortest lag (its local relaxation rate from the "
            "drift's slope times the lag above 0.5, or a mean square displacement that hardly "
            "grows between the lags; flag lag-long): D1 and D2 there describe the relaxed "
            "spread, not the drift and diffusion; use shorter lags",
            beyond));
    if (const auto extrapolated = bins_flagged("large-extrapolation"))
        r.warnings.push_back(fmt::format(
            "the extrapolation to lag 0 changes D2 by more than 25 % of the shortest lag's value, "
            "or the naive D2 changes by more than 20 % across the lags, in {} bins (flag "
            "large-extrapolation): the lags are comparable to the relaxation "
            "of X, and the extrapolation is not to be trusted there; use shorter lags",
            extrapolated));
    if (const auto curved = bins_flagged("lag-nonlinear"))
        r.warnings.push_back(fmt::format(
            "D1 or D2 is curved in the lag beyond its errors in {} bins (flag lag-nonlinear): "
            "the parabola's intercept takes the curvature, and its error the extrapolation's model "
            "dependence; shorter lags would need less extrapolation",
            curved));
    if (std::isfinite(tau_v)) r.scalars.emplace_back("velocity_correlation_frames", tau_v);
    r.labels.emplace_back("flag", std::move(flags));
    describe_blocks(plan, r);
    r.scalars.emplace_back("dt", dt);
    r.info.emplace_back(
        "correction", L >= 3   ? fmt::format("extrapolation to lag 0 by a least-squares parabola "
                                               "through lags {} (frames); its error adds the "
                                               "spread to the line's{}",
                                             fmt::join(lags, ", "),
                                           L >= 4 ? " and to the parabola without the "
                                                      "longest lag"
                                                    : "")
                      : L == 2 ? fmt::format("linear extrapolation to lag 0 from lags {} (frames)",
                                             fmt::join(lags, ", "))
                               : "none (one lag: naive values only)");
    r.info.emplace_back("unwrapping", s.unwrapping);
    if (!s.has_dt)
        r.warnings.push_back("the series has no time step: lags and rates are per frame");
    return r;
}

} // namespace

results::Result kramers_moyal(const mapping::Series& s, const KramersMoyalOptions& o) {
    if (o.lags.empty()) throw InputError("Kramers-Moyal moments need at least one lag");
    const auto lags = checked_lags(o.lags, s);
    MomentsOf of{s.name,
                 s.unwrapping,
                 s.components,
                 mapping::time_step(s),
                 s.dt.has_value(),
                 velocity_time(s),
                 lags_beyond_relaxation(s, lags.front())};
    const std::size_t D = s.dim, L = lags.size();
    Binning bins(bin_axes(s.x, s.dim, o.bins, o.range, o.axes));
    BlockPlan plan = plan_blocks(s);
    detail::MomentSums sums(plan.blocks(), D, L, bins);
    for (std::size_t t = 0; t < s.frames; ++t) {
        std::size_t within = 0;
        while (within < L && t + lags[within] < s.frames)
            ++within;
        for (std::size_t r = 0; r < s.replicas; ++r)
            sums.add(bins, plan.block(t, r), &s.x[(t * s.replicas + r) * D], within,
                     [&](std::size_t l) { return &s.x[((t + lags[l]) * s.replicas + r) * D]; });
    }
    return moments_result(of, lags, bins, plan, sums, o);
}

KramersMoyalStream::KramersMoyalStream(const KramersMoyalOptions& o, std::size_t frames,
                                       std::size_t tau_megabytes, const Ranks* ranks)
    : o_(o), expected_(frames), tau_megabytes_(tau_megabytes),
      survey_(std::make_shared<SeriesSurvey>(frames, tau_megabytes, ranks)) {
    if (o_.lags.empty()) throw InputError("Kramers-Moyal moments need at least one lag");
}

KramersMoyalStream::KramersMoyalStream(const KramersMoyalOptions& o, std::size_t frames,
                                       std::shared_ptr<SeriesSurvey> shared,
                                       std::size_t tau_megabytes)
    : o_(o), expected_(frames), tau_megabytes_(tau_megabytes), survey_(std::move(shared)),
      adds_(false) {
    if (o_.lags.empty()) throw InputError("Kramers-Moyal moments need at least one lag");
}

std::size_t KramersMoyalStream::reach() const {
    // The longest lag, and a few frames more for repeats left out in them (a run continued
    // into the same dump); count() takes only those it needs.
    return o_.lags.empty() ? 0 : *std::max_element(o_.lags.begin(), o_.lags.end()) + 64;
}

KramersMoyalStream::~KramersMoyalStream() = default;

void KramersMoyalStream::survey(const mapping::Series& chunk) {
    if (sums_) throw std::logic_error("KramersMoyalStream::survey after count");
    const bool first = !surveyed_;
    surveyed_ = true;
    if (adds_) survey_->add(chunk);
    for (double v : chunk.x)
        sum_ += v;
    // velocity_time's series: exact velocities, of every frame.
    const bool exact = chunk.xdot.size() == chunk.x.size() &&
                       chunk.xdot_route.find("velocities") != std::string::npos;
    if (first && survey_->parallel()) {
        // Under mpirun the ranks take velocities where rank 0 has them (each rank's first
        // chunk, a collective), shifted by its first frame's, so that their sums add up.
        const std::size_t copies = chunk.replicas * chunk.dim;
        std::vector<double> shift(copies + 1, 0.0);
        if (exact) {
            shift[0] = 1;
            std::copy(chunk.xdot.begin(), chunk.xdot.begin() + static_cast<std::ptrdiff_t>(copies),
                      shift.begin() + 1);
        }
        survey_->ranks()->broadcast(shift);
        if (shift[0] != 0) {
            make_velocity_stream(chunk);
            vel_->shift_by(shift.data() + 1);
            vel_lost_ = !exact;
        }
    } else if (first && exact) {
        make_velocity_stream(chunk);
    }
    if (vel_ && !vel_lost_) {
        if (exact)
            vel_->add(chunk.xdot.data(), chunk.frames);
        else
            vel_lost_ = true;
    }
}

void KramersMoyalStream::make_velocity_stream(const mapping::Series& chunk) {
    // As many lags as a quarter of tau_megabytes holds, at least 64 and at most 2000.
    const std::size_t copies = std::max<std::size_t>(chunk.replicas * chunk.dim, 1);
    const std::size_t lags = std::min<std::size_t>(
        2000, std::max<std::size_t>(64, tau_megabytes_ * 250000 / (24 * copies)));
    vel_ = std::make_unique<IntegratedTimeStream>(chunk.replicas, chunk.dim, expected_, lags);
}

const double* KramersMoyalStream::kept(std::size_t t) const {
    const std::size_t per = survey_->replicas() * survey_->dim();
    return &ring_[(t % (lags_.back() + 1)) * per];
}

void KramersMoyalStream::origin(std::size_t t, std::size_t within) {
    const std::size_t R = survey_->replicas(), D = survey_->dim();
    for (std::size_t r = 0; r < R; ++r)
        sums_->add(*bins_, plan_.block(t, r), kept(t) + r * D, within,
                   [&](std::size_t l) { return kept(t + lags_[l]) + r * D; });
}

void KramersMoyalStream::count(const mapping::Series& chunk) {
    const std::size_t dim = survey_->dim(), replicas = survey_->replicas();
    const std::size_t per = replicas * dim;
    if (!sums_) {
        if (survey_->frames() == 0 || replicas == 0)
            throw InputError("Kramers-Moyal moments of an empty series");
        plan_ = survey_->plan(); // under mpirun also every rank's frames
        const std::size_t n = survey_->total_frames();
        lags_ = checked_lags(o_.lags, n, chunk.source, survey_->name());
        first_ = survey_->first_frame(), own_ = first_ + survey_->frames();
        end_ = std::min(n, own_ + lags_.back());
        if (survey_->parallel()) { // the mean of X over every rank's frames
            std::vector<double> sum{sum_};
            survey_->ranks()->sum(sum);
            survey_->ranks()->broadcast(sum);
            sum_ = sum[0];
        }
        bins_ = survey_->bins(o_.bins, o_.range, o_.axes);
        sums_ = std::make_unique<detail::MomentSums>(plan_.blocks(), dim, lags_.size(), *bins_);
        ring_.assign((lags_.back() + 1) * per, 0.0);
    }
    if (chunk.dim != dim || chunk.replicas != replicas || chunk.x.size() != chunk.frames * per)
        throw std::logic_error("KramersMoyalStream: chunks of another shape");
    source_ = chunk.source;
    // Past end_ (a rank that reads into the next ranks' frames for its last origins' lags):
    // frames it does not need.
    const std::size_t needed = first_ + counted_ >= end_ ? 0 : end_ - first_ - counted_;
    if (chunk.frames > needed && end_ == survey_->total_frames())
        throw InputError(fmt::format("{}: the second reading gives more than the {} frames of "
                                     "the first (the file changed in between?)",
                                     chunk.source, end_ - first_));
    const std::size_t frames = std::min(chunk.frames, needed);
    const std::size_t n = survey_->total_frames();
    const double nall = static_cast<double>(n * per), mean = sum_ / nall;
    const std::size_t l0 = lags_.front(), longest = lags_.back(), L = lags_.size();
    const double m = static_cast<double>((n - l0) * per);
    // Frame u of the series: the variance over this rank's own frames, the displacements from
    // its own origins (the frames after them, to end_, only as their lags' ends).
    for (std::size_t f = 0; f < frames; ++f) {
        const std::size_t u = first_ + counted_ + f;
        const double* x = &chunk.x[f * per];
        std::copy(x, x + per,
                  ring_.begin() + static_cast<std::ptrdiff_t>((u % (longest + 1)) * per));
        if (u < own_)
            for (std::size_t q = 0; q < per; ++q)
                var_ += (x[q] - mean) * (x[q] - mean) / nall;
        if (u >= first_ + l0 && u - l0 < own_) {
            const double* x0 = kept(u - l0);
            for (std::size_t q = 0; q < per; ++q) {
                const double dx = x[q] - x0[q];
                msd_ += dx * dx / m;
            }
        }
        // Every lag of the origin has come.
        if (u >= first_ + longest && u - longest < own_) origin(u - longest, L);
    }
    counted_ += frames;
}

results::Result KramersMoyalStream::finish(const mapping::Series& header) {
    if (!sums_ || first_ + counted_ != end_)
        throw InputError(fmt::format("{}the second reading of the series gave {} frames, the "
                                     "first {} (the file changed in between?{})",
                                     source_.empty() ? "" : source_ + ": ", counted_,
                                     sums_ ? end_ - first_ : survey_->frames(),
                                     end_ < survey_->total_frames()
                                         ? ", or more than 64 repeated steps left out after this "
                                           "rank's frames"
                                         : ""));
    const std::size_t n = survey_->total_frames();
    // The origins whose longest lag falls beyond the end: the lags that do not.
    for (std::size_t t = std::max(first_, n > lags_.back() ? n - lags_.back() : 0); t < own_; ++t) {
        std::size_t within = 0;
        while (within < lags_.size() && t + lags_[within] < n)
            ++within;
        origin(t, within);
    }
    std::vector<double> vel_cov;
    bool with_vel = vel_ && !vel_lost_;
    if (survey_->parallel()) {
        // Every rank's sums added at rank 0 (dense bins: the same on every rank), with the
        // velocities' where no rank lost them.
        const Ranks& ranks = *survey_->ranks();
        auto& c = *sums_;
        c.grow(bins_->size());
        const bool sparse = !bins_->dense();
        if (sparse) { // each rank's cells merged at rank 0; the rest summed below
            std::vector<std::vector<double>*> arrays;
            for (auto& a : c.acc)
                arrays.push_back(&a);
            merge_sparse(ranks, *bins_, arrays,
                         std::vector<std::size_t>(c.acc.size(), c.L * c.stride));
            c.nb = bins_->size();
        }
        const std::size_t per_block = sparse ? 0 : c.nb * c.L * c.stride;
        std::vector<double> all(c.acc.size() * per_block + 3);
        for (std::size_t b = 0; b < c.acc.size() && !sparse; ++b)
            std::copy(c.acc[b].begin(), c.acc[b].end(),
                      all.begin() + static_cast<std::ptrdiff_t>(b * per_block));
        all[all.size() - 3] = var_, all[all.size() - 2] = msd_;
        all.back() = vel_ && vel_lost_ ? 1 : 0;
        ranks.sum(all);
        std::vector<double> lost{all.back()};
        ranks.broadcast(lost);
        with_vel = vel_ && lost[0] == 0 && n >= 8;
        if (with_vel) vel_cov = vel_->summed_autocovariance(ranks);
        if (ranks.rank != 0) return {};
        for (std::size_t b = 0; b < c.acc.size() && !sparse; ++b) {
            const auto at = all.begin() + static_cast<std::ptrdiff_t>(b * per_block);
            std::copy(at, at + static_cast<std::ptrdiff_t>(per_block), c.acc[b].begin());
        }
        var_ = all[all.size() - 3], msd_ = all[all.size() - 2];
    } else if (with_vel && n >= 8) {
        vel_cov = vel_->summed_autocovariance();
    }
    MomentsOf of{survey_->name(), header.unwrapping, survey_->components(),
                 mapping::time_step(header), header.dt.has_value()};
    // Summed to its first zero: fewer lags than the series held whole would take matter only
    // where it has none within them.
    bool short_of_zero = false;
    if (with_vel && n >= 8) {
        of.tau_v = correlation_time(vel_cov);
        short_of_zero =
            std::all_of(vel_cov.begin(), vel_cov.end(), [](double c) { return c > 0; }) &&
            vel_->max_lag() < std::min<std::size_t>(n / 2, 2000);
    }
    of.too_long = var_ > 0 && msd_ > var_;
    auto r = moments_result(of, lags_, *bins_, plan_, *sums_, o_);
    if (auto note = survey_->tau_note(); !note.empty()) r.info.emplace_back("tau_int", note);
    if (short_of_zero)
        r.info.emplace_back("velocity_correlation",
                            fmt::format("summed to at most {} lags (streamed), not to the {} of "
                                        "the series held whole",
                                        vel_->max_lag(), std::min<std::size_t>(n / 2, 2000)));
    return r;
}

void cross_check(results::Result& km, const results::Result& gk) {
    if (km.rows() == 0) return;
    // 1-D: the one extrapolated D2 column (not an error, not a lag's).
    std::string col;
    auto ends_with = [](const std::string& n, const std::string& end) {
        return n.size() >= end.size() && n.compare(n.size() - end.size(), end.size(), end) == 0;
    };
    for (const auto& [name, values] : km.columns)
        if (name.rfind("D2_", 0) == 0 && name.find("_lag") == std::string::npos &&
            !ends_with(name, "_error"))
            col = col.empty() ? name : "-";
    double d = nan, de = nan;
    for (const auto& [name, value] : gk.scalars)
        if (name == "D_value")
            d = value;
        else if (name == "D_value_error")
            de = value;
    if (col.empty() || col == "-" || !std::isfinite(d) || !(de > 0)) return;
    const auto& v = km.column(col);
    const auto& e = km.column(col + "_error");
    const auto& flags = km.label("flag");
    double w = 0, wv = 0;
    std::size_t used = 0;
    for (std::size_t k = 0; k < v.size(); ++k)
        if (flags[k] == "ok" && std::isfinite(v[k]) && e[k] > 0)
            w += 1 / (e[k] * e[k]), wv += v[k] / (e[k] * e[k]), ++used;
    if (used == 0) {
        km.info.emplace_back("cross_check",
                             fmt::format("no bin flagged ok to compare with Green-Kubo D = {:.4g} "
                                         "+- {:.2g}",
                                         d, de));
        return;
    }
    const double m = wv / w, me = 1 / std::sqrt(w), z = std::abs(m - d) / std::hypot(me, de);
    km.info.emplace_back("cross_check",
                         fmt::format("{} over {} ok bins {:.4g} +- {:.2g}, Green-Kubo D {:.4g} +- "
                                     "{:.2g}: {:.1f} sigma apart",
                                     col, used, m, me, d, de, z));
    if (z > 3) {
        km.info.emplace_back("cross_check_flag", "methods-disagree");
        km.warnings.push_back(fmt::format(
            "Kramers-Moyal {} ({:.4g} +- {:.2g} over the ok bins) and Green-Kubo D ({:.4g} +- "
            "{:.2g}) disagree by {:.1f} sigma: the lags may be too short (inertia) or too long "
            "(the relaxation of X)",
            col, m, me, d, de, z));
    } else {
        km.info.emplace_back("cross_check_flag", "ok");
    }
}

} // namespace cg::estimators
