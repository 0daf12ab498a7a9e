#include "estimators/propagator.hpp"

#include "core/error.hpp"
#include "estimators/histogram.hpp"
#include "estimators/kramers_moyal.hpp"
#include "estimators/statistics.hpp"

#include <Eigen/Dense>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <gsl/gsl_blas.h>
#include <gsl/gsl_multimin.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace cg::estimators {

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

// The log-likelihood of counts N (N[j * n + i]: from bin i to bin j in one lag) under the
// propagator exp(R tau) of boundary diffusivities exp(u) with populations p, and its gradient
// in u. R is similar to the symmetric S = p^{-1/2} R p^{1/2} (off-diagonal D / dx^2, diagonal
// minus the rates out of each bin); with S = V diag(l) V^T, P = p^{1/2} V diag(e^{l tau}) V^T
// p^{-1/2}, and the derivative of exp(S tau) along dS is V (Phi o (V^T dS V)) V^T with
// Phi_ab = (e^{l_a tau} - e^{l_b tau}) / (l_a - l_b) (tau e^{l_a tau} where they meet): one
// eigendecomposition gives the value and every derivative.
struct Model {
    std::size_t n = 0;
    double dx = 1, tau = 1;
    Eigen::VectorXd sqrtp;

    // The symmetrised rate matrix of boundary diffusivities exp(u).
    Eigen::MatrixXd rates(const double* u) const {
        const auto m = static_cast<Eigen::Index>(n);
        Eigen::MatrixXd S = Eigen::MatrixXd::Zero(m, m);
        for (std::size_t i = 0; i + 1 < n; ++i) {
            const auto a = static_cast<Eigen::Index>(i), b = a + 1;
            const double k = std::exp(u[i]) / (dx * dx);
            S(a, b) = S(b, a) = k;
            S(a, a) -= k * sqrtp[b] / sqrtp[a];
            S(b, b) -= k * sqrtp[a] / sqrtp[b];
        }
        return S;
    }

    // exp(lambda_2 tau) of the slowest relaxation (the largest eigenvalue below the zero one).
    double slowest_decay(const double* u) const {
        const auto m = static_cast<Eigen::Index>(n);
        const Eigen::MatrixXd S = rates(u);
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(S, Eigen::EigenvaluesOnly);
        if (es.info() != Eigen::Success || m < 2) return std::numeric_limits<double>::quiet_NaN();
        return std::exp(es.eigenvalues()[m - 2] * tau); // ascending: the last is 0
    }

    double log_likelihood(const double* u, const std::vector<double>& N,
                          double* gradient = nullptr) const {
        const auto m = static_cast<Eigen::Index>(n);
        const Eigen::MatrixXd S = rates(u);
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(S);
        if (es.info() != Eigen::Success) return -std::numeric_limits<double>::infinity();
        const Eigen::VectorXd l = (es.eigenvalues() * tau).array().min(0.0).matrix();
        const Eigen::VectorXd e = l.array().exp().matrix();
        const Eigen::MatrixXd& V = es.eigenvectors();
        const Eigen::MatrixXd Q = V * e.asDiagonal() * V.transpose(); // symmetric propagator
        // G(b, a) = dll / dQ(b, a) = N(a -> b) / Q(b, a): P and Q differ by a constant factor.
        Eigen::MatrixXd G = Eigen::MatrixXd::Zero(m, m);
        double ll = 0;
        for (std::size_t i = 0; i < n; ++i)
            for (std::size_t j = 0; j < n; ++j) {
                const double c = N[j * n + i];
                if (c <= 0) continue;
                const auto a = static_cast<Eigen::Index>(i), b = static_cast<Eigen::Index>(j);
                const double q = std::max(Q(b, a), 1e-300);
                ll += c * std::log(q * sqrtp[b] / sqrtp[a]);
                G(b, a) = c / q;
            }
        if (gradient) {
            Eigen::MatrixXd W = V.transpose() * G * V;
            for (Eigen::Index a = 0; a < m; ++a)
                for (Eigen::Index b = 0; b < m; ++b) {
                    const double d = l[a] - l[b];
                    const double phi =
                        std::abs(d) > 1e-8 ? (e[a] - e[b]) / d : e[b] * (1 + d / 2); // times tau
                    W(a, b) *= phi * tau;
                }
            const Eigen::MatrixXd M = V * W * V.transpose(); // dll / dS(b, a) at M(b, a)
            for (std::size_t i = 0; i + 1 < n; ++i) {
                const auto a = static_cast<Eigen::Index>(i), b = a + 1;
                const double k = std::exp(u[i]) / (dx * dx); // dS / du = S's k terms
                gradient[i] = k * (M(a, b) + M(b, a) - M(a, a) * sqrtp[b] / sqrtp[a] -
                                   M(b, b) * sqrtp[a] / sqrtp[b]);
            }
        }
        return ll;
    }
};

// The objective (minus the log-likelihood per transition) and its gradient; `uniform`: one
// parameter, the same D on every boundary.
struct Objective {
    const Model* m;
    const std::vector<double>* N;
    double scale;
    bool uniform = false;
    double value(const double* x, double* g = nullptr) const {
        const std::size_t k = m->n - 1;
        std::vector<double> u(x, x + (uniform ? 1 : k)), d(k, 0.0);
        if (uniform) u.assign(k, x[0]);
        const double ll = m->log_likelihood(u.data(), *N, g ? d.data() : nullptr);
        if (!std::isfinite(ll)) {
            if (g) std::fill(g, g + (uniform ? 1 : k), 0.0);
            return 1e300;
        }
        if (g) {
            for (auto& v : d)
                v = std::isfinite(v) ? -v * scale : 0.0;
            if (uniform)
                g[0] = std::accumulate(d.begin(), d.end(), 0.0);
            else
                std::copy(d.begin(), d.end(), g);
        }
        return -ll * scale;
    }
    void gradient(const gsl_vector* x, gsl_vector* g) const {
        std::vector<double> d(x->size);
        value(x->data, d.data());
        for (std::size_t k = 0; k < x->size; ++k)
            gsl_vector_set(g, k, d[k]);
    }
};

// Maximises the likelihood over u = ln D (BFGS), from `u`.
// One parameter in `u`: the same D on every boundary.
bool fit(const Model& m, const std::vector<double>& N, std::vector<double>& u) {
    double total = 0;
    for (double c : N)
        total += c;
    // Per transition: an objective of order 1.
    Objective ctx{&m, &N, total > 0 ? 1 / total : 1, u.size() == 1 && m.n > 2};
    gsl_multimin_function_fdf F;
    F.n = u.size();
    F.params = &ctx;
    F.f = [](const gsl_vector* x, void* p) { return static_cast<Objective*>(p)->value(x->data); };
    F.df = [](const gsl_vector* x, void* p, gsl_vector* g) {
        static_cast<Objective*>(p)->gradient(x, g);
    };
    F.fdf = [](const gsl_vector* x, void* p, double* f, gsl_vector* g) {
        auto* c = static_cast<Objective*>(p);
        std::vector<double> d(x->size);
        *f = c->value(x->data, d.data());
        for (std::size_t k = 0; k < x->size; ++k)
            gsl_vector_set(g, k, d[k]);
    };
    gsl_vector* x = gsl_vector_alloc(u.size());
    for (std::size_t k = 0; k < u.size(); ++k)
        gsl_vector_set(x, k, u[k]);
    gsl_multimin_fdfminimizer* s =
        gsl_multimin_fdfminimizer_alloc(gsl_multimin_fdfminimizer_vector_bfgs2, u.size());
    gsl_multimin_fdfminimizer_set(s, &F, x, 0.1, 0.1);
    bool converged = false;
    for (int it = 0; it < 500; ++it) {
        if (gsl_multimin_fdfminimizer_iterate(s)) break;
        if (gsl_multimin_test_gradient(s->gradient, 1e-7) == GSL_SUCCESS) {
            converged = true;
            break;
        }
    }
    // BFGS stops when no line search improves: a gradient that small is converged too.
    if (!converged) converged = gsl_blas_dnrm2(s->gradient) < 1e-4;
    for (std::size_t k = 0; k < u.size(); ++k)
        u[k] = gsl_vector_get(s->x, k);
    gsl_multimin_fdfminimizer_free(s);
    gsl_vector_free(x);
    return converged;
}

} // namespace

namespace detail {

// What the propagator is fitted to, counted on the whole axis (the grid of well-filled bins is
// chosen from the populations afterwards): the samples per bin, and per lag the transitions
// (N[b * nb + a]: from bin a to bin b) in all and per error block (the block of the start), with
// their squared displacements. Held whole or streamed, the series is counted in the same order.
struct PropagatorCounts {
    Axis axis;
    std::size_t nb;
    std::vector<std::size_t> lags;
    std::vector<double> pop;             // samples whose bin is floor(u), u = (x - lo) / dx < nb
    double under = 0, top = 0, over = 0; // u < 0 (or not a number), u = nb, u > nb
    std::vector<std::vector<double>> N, sq;
    std::vector<std::vector<std::vector<double>>> Nb;

    PropagatorCounts(const Axis& a, std::vector<std::size_t> l, std::size_t blocks)
        : axis(a), nb(a.bins), lags(std::move(l)), pop(nb, 0.0),
          N(lags.size(), std::vector<double>(nb * nb, 0.0)), sq(N),
          Nb(lags.size(), std::vector<std::vector<double>>(blocks, std::vector<double>(nb * nb))) {}
    double at(double v) const { return (v - axis.lo) / axis.width(); }
    // The bin of a value, nb outside the axis (its top edge inside).
    std::size_t bin_of(double v) const {
        const double u = at(v);
        if (!(u >= 0) || u > static_cast<double>(nb)) return nb;
        return std::min(static_cast<std::size_t>(u), nb - 1);
    }
    void sample(double v) {
        const double u = at(v);
        if (!(u >= 0))
            under += 1;
        else if (u > static_cast<double>(nb))
            over += 1;
        else if (u >= static_cast<double>(nb))
            top += 1;
        else
            pop[static_cast<std::size_t>(u)] += 1;
    }
    void pair(std::size_t l, std::size_t block, double x0, double x1) {
        const std::size_t a = bin_of(x0), b = bin_of(x1);
        if (a >= nb || b >= nb) return;
        const std::size_t k = b * nb + a;
        N[l][k] += 1;
        Nb[l][block][k] += 1;
        sq[l][k] += (x1 - x0) * (x1 - x0);
    }
};

} // namespace detail

namespace {

using detail::PropagatorCounts;

// The axis of the propagator's bins (at least 3).
Axis propagator_axis(std::vector<Axis> axes) {
    if (axes.size() != 1 || axes.front().bins < 3)
        throw InputError("the propagator estimate needs at least 3 bins");
    return axes.front();
}

// The fit of the counts: what propagator() returns, for the series named `name` (dt: its time
// step, `has_dt` whether it has one).
results::Result fit_counts(const PropagatorCounts& c, const PropagatorOptions& o,
                           const BlockPlan& plan, const std::string& name,
                           const std::vector<std::string>& components, double dt, bool has_dt) {
    const auto& lags = c.lags;
    const Axis axis = c.axis;
    const std::size_t nb = c.nb;
    const double dx = axis.width();
    // Populations; the grid is the longest run of bins with at least min_count samples each.
    std::vector<double> pop = c.pop;
    pop[nb - 1] += c.top;
    std::size_t first = 0, last = 0, best_first = 0, best_len = 0;
    for (std::size_t b = 0; b <= nb; ++b) {
        if (b < nb && pop[b] >= static_cast<double>(o.min_count)) {
            if (b == 0 || pop[b - 1] < static_cast<double>(o.min_count)) first = b;
            last = b;
            if (last - first + 1 > best_len) best_len = last - first + 1, best_first = first;
        }
    }
    if (best_len < 3)
        throw InputError(fmt::format("{}: fewer than 3 neighbouring bins with {} samples each: "
                                     "no propagator",
                                     name, o.min_count));
    const std::size_t n = best_len, lo = best_first;
    // Samples beyond the grid on either side (a range or trimmed bins that cut the data):
    // transitions that leave the grid are lost, and the outer boundaries come out low.
    double below_sum = c.under, above_sum = c.over + c.top;
    for (std::size_t k = 0; k < nb; ++k)
        if (k < lo)
            below_sum += c.pop[k];
        else if (k >= lo + n)
            above_sum += c.pop[k];
    auto below = static_cast<std::size_t>(below_sum), above = static_cast<std::size_t>(above_sum);
    // What matters is the loss against the outermost bin's own samples (an OU cut at 3 sigma
    // loses 0.2 % of all samples, but its outer boundary comes out 30 % low); a few per cent of
    // them change nothing measurable.
    if (static_cast<double>(below) < 0.05 * pop[lo]) below = 0;
    if (static_cast<double>(above) < 0.05 * pop[lo + n - 1]) above = 0;
    double in_grid = 0;
    for (std::size_t b = lo; b < lo + n; ++b)
        in_grid += pop[b];
    Model m;
    m.n = n;
    m.dx = dx;
    m.sqrtp.resize(static_cast<Eigen::Index>(n));
    for (std::size_t b = 0; b < n; ++b)
        m.sqrtp[static_cast<Eigen::Index>(b)] = std::sqrt(pop[lo + b] / in_grid);

    const std::size_t B = plan.blocks();
    results::Result r;
    r.kind = "propagator";
    r.variable = name;
    auto& xb = r.add_column(components.empty() ? "x" : components[0]);
    for (std::size_t i = 0; i + 1 < n; ++i)
        xb.push_back(axis.lo + static_cast<double>(lo + i + 1) * dx); // the boundary i+1/2
    std::vector<std::vector<double>> value(lags.size()), error(lags.size());
    std::vector<double> crossings(n - 1, 0.0); // at the longest lag, each way summed
    // The discretisation's own error at the longest lag: the same fit on bins merged in pairs
    // (second order in the width: the fine grid's error is about a third of the difference).
    std::vector<double> discretisation(n - 1, 0.0);
    double uniform_discretisation = 0, slowest_decay = nan;
    // The one D that best explains every transition (the same on each boundary): a global D
    // like Green-Kubo's, well determined where single boundaries are not (at lags long against
    // a bin's own relaxation the propagator hardly depends on D inside a well).
    std::vector<double> mean(lags.size(), nan), mean_error(lags.size(), nan);
    std::size_t failed = 0;
    for (std::size_t l = 0; l < lags.size(); ++l) {
        // Transition counts at this lag within the grid, in all and per block.
        std::vector<std::vector<double>> Nb(B, std::vector<double>(n * n, 0.0));
        std::vector<double> N(n * n, 0.0);
        double sq = 0, cnt = 0;
        for (std::size_t b = lo; b < lo + n; ++b)
            for (std::size_t a = lo; a < lo + n; ++a) {
                const std::size_t k = (b - lo) * n + (a - lo), full = b * nb + a;
                N[k] = c.N[l][full];
                for (std::size_t q = 0; q < B; ++q)
                    Nb[q][k] = c.Nb[l][q][full];
                if (l + 1 == lags.size())
                    for (std::size_t i = std::min(a, b); i < std::max(a, b); ++i)
                        crossings[i - lo] += N[k];
                sq += c.sq[l][full], cnt += N[k];
            }
        m.tau = static_cast<double>(lags[l]) * dt;
        // Start from D = <dX^2> / (2 tau), the same on every boundary.
        std::vector<double> u(n - 1, std::log(std::max(sq / cnt / (2 * m.tau), 1e-300)));
        if (!fit(m, N, u)) ++failed;
        for (double v : u)
            value[l].push_back(std::exp(v));
        // The uniform fit starts from the median boundary: an undetermined one (a flat
        // likelihood towards large D) as the start left BFGS there, at D = 122 +- 1e-5 for a
        // distance in a liquid whose boundaries were all near 0.09 (round trip (b)).
        std::vector<double> sorted(u);
        std::nth_element(sorted.begin(),
                         sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2),
                         sorted.end());
        std::vector<double> one(1, sorted[sorted.size() / 2]);
        if (!fit(m, N, one)) ++failed;
        mean[l] = std::exp(one[0]);
        if (l + 1 == lags.size()) slowest_decay = m.slowest_decay(u.data());
        if (l + 1 == lags.size() && n >= 6) {
            const std::size_t n2 = n / 2;
            Model coarse = m;
            coarse.n = n2;
            coarse.dx = 2 * dx;
            coarse.sqrtp.resize(static_cast<Eigen::Index>(n2));
            for (std::size_t j = 0; j < n2; ++j) {
                const auto a = static_cast<Eigen::Index>(2 * j);
                coarse.sqrtp[static_cast<Eigen::Index>(j)] =
                    std::sqrt(m.sqrtp[a] * m.sqrtp[a] + m.sqrtp[a + 1] * m.sqrtp[a + 1]);
            }
            std::vector<double> N2(n2 * n2, 0.0);
            for (std::size_t i = 0; i < 2 * n2; ++i)
                for (std::size_t j = 0; j < 2 * n2; ++j)
                    N2[(j / 2) * n2 + i / 2] += N[j * n + i];
            std::vector<double> u2(n2 - 1);
            for (std::size_t j = 0; j + 1 < n2; ++j)
                u2[j] = u[2 * j + 1];
            std::vector<double> one2(1, one[0]);
            if (fit(coarse, N2, one2))
                uniform_discretisation = std::abs(mean[l] - std::exp(one2[0])) / 3;
            if (fit(coarse, N2, u2)) {
                // At the boundaries both grids share (fine 2j + 1), a third of the difference;
                // between them the mean of the neighbours'.
                for (std::size_t j = 0; j + 1 < n2; ++j)
                    discretisation[2 * j + 1] =
                        std::abs(std::exp(u[2 * j + 1]) - std::exp(u2[j])) / 3;
                for (std::size_t i = 0; i + 1 < n; i += 2) {
                    const double left = i >= 1 ? discretisation[i - 1] : nan;
                    const double right = i + 1 < n - 1 ? discretisation[i + 1] : nan;
                    discretisation[i] = std::isfinite(left) && std::isfinite(right)
                                            ? 0.5 * (left + right)
                                        : std::isfinite(left) ? left
                                                              : right;
                }
            }
        }
        error[l].assign(n - 1, nan);
        if (plan.count >= 2) {
            // Delete-a-group jackknife over at most 16 groups of blocks: each refit costs a
            // likelihood maximisation.
            const std::size_t G = std::min<std::size_t>(B, 16);
            std::vector<double> s1(n - 1, 0.0), s2(n - 1, 0.0);
            double m1 = 0, m2 = 0;
            std::size_t used = 0;
            for (std::size_t g = 0; g < G; ++g) {
                std::vector<double> part(N);
                for (std::size_t b = g * B / G; b < (g + 1) * B / G; ++b)
                    for (std::size_t k = 0; k < part.size(); ++k)
                        part[k] -= Nb[b][k];
                std::vector<double> v = u;
                if (!fit(m, part, v)) continue;
                for (std::size_t i = 0; i + 1 < n; ++i)
                    s1[i] += std::exp(v[i]), s2[i] += std::exp(2 * v[i]);
                std::vector<double> w(1, one[0]);
                if (fit(m, part, w)) m1 += std::exp(w[0]), m2 += std::exp(2 * w[0]);
                ++used;
            }
            if (used >= 2) {
                const double k = static_cast<double>(used);
                for (std::size_t i = 0; i + 1 < n; ++i)
                    error[l][i] =
                        std::sqrt(std::max(0.0, (k - 1) / k * (s2[i] - s1[i] * s1[i] / k)));
                mean_error[l] = std::sqrt(std::max(0.0, (k - 1) / k * (m2 - m1 * m1 / k)));
            }
        }
    }
    // The headline is the longest lag; the flag says whether D still changes with the lag.
    const std::size_t L = lags.size();
    // The headline's error: the jackknife's and the discretisation's.
    std::vector<double> headline_error(n - 1);
    for (std::size_t i = 0; i + 1 < n; ++i)
        headline_error[i] = std::hypot(error[L - 1][i], discretisation[i]);
    auto& D = r.add_column("D", value[L - 1]);
    r.add_column("D_error", headline_error);
    r.add_column("D_discretisation", discretisation);
    // X relaxes fully within the longest lag: the transitions are the equilibrium populations
    // whatever D is, and no D is determined.
    const bool relaxed = std::isfinite(slowest_decay) && slowest_decay < 0.05;
    std::vector<std::string> flags;
    for (std::size_t i = 0; i + 1 < n; ++i) {
        // The strongest finding first: no D, too few transitions, not determined, at the grid's
        // cut edge, then a D that changes with the lag. Not determined: an error above a
        // quarter of the value. The likelihood of a weakly determined D is skewed (flat towards
        // large D, where the boundary no longer limits the transitions), so the jackknife's
        // error understates how far off it can be: round trip (a) had an outer boundary at
        // 4.0 +- 1.8 for an exact 0.05, which an error bound of half the value passed.
        std::string f = relaxed                                                     ? "lag-long"
                        : !std::isfinite(error[L - 1][i]) || !(error[L - 1][i] > 0) ? "no-error"
                        : crossings[i] < 100                         ? "few-crossings"
                        : error[L - 1][i] > 0.25 * D[i]              ? "unresolved"
                        : ((below && i < 2) || (above && i + 3 > n)) ? "grid-edge"
                                                                     : "ok";
        if (f == "ok" && L >= 2 &&
            std::abs(value[0][i] - D[i]) > 3 * std::hypot(error[0][i], error[L - 1][i]))
            f = "lag-dependent";
        flags.push_back(f);
    }
    r.add_column("crossings", crossings);
    for (std::size_t l = 0; l < L; ++l) {
        r.add_column(fmt::format("D_lag{}", lags[l]), value[l]);
        r.add_column(fmt::format("D_lag{}_error", lags[l]), error[l]);
    }
    std::size_t dependent = 0;
    for (const auto& f : flags)
        dependent += f == "lag-dependent";
    r.labels.emplace_back("flag", std::move(flags));
    describe_blocks(plan, r);
    r.scalars.emplace_back("D_uniform", mean[L - 1]);
    const double uniform_error = std::hypot(mean_error[L - 1], uniform_discretisation);
    r.scalars.emplace_back("D_uniform_error", uniform_error);
    r.scalars.emplace_back("D_uniform_discretisation", uniform_discretisation);
    r.scalars.emplace_back("slowest_decay_at_longest_lag", slowest_decay);
    for (std::size_t l = 0; l < L; ++l) {
        r.scalars.emplace_back(fmt::format("D_uniform_lag{}", lags[l]), mean[l]);
        r.scalars.emplace_back(fmt::format("D_uniform_lag{}_error", lags[l]), mean_error[l]);
    }
    const bool mean_dependent = L >= 2 && std::abs(mean[0] - mean[L - 1]) >
                                              3 * std::hypot(mean_error[0], mean_error[L - 1]);
    const char* uniform_flag = relaxed ? "lag-long"
                               : !std::isfinite(mean_error[L - 1]) || !(mean_error[L - 1] > 0)
                                   ? "no-error"
                               : uniform_error > 0.25 * mean[L - 1] ? "unresolved"
                               : mean_dependent                     ? "lag-dependent"
                                                                    : "ok";
    r.info.emplace_back("D_uniform_flag", uniform_flag);
    r.scalars.emplace_back("dt", dt);
    r.scalars.emplace_back("bin_width", dx);
    std::vector<std::string> F;
    for (std::size_t b = 0; b < n; ++b)
        F.push_back(fmt::format("{:.4g}", -2 * std::log(m.sqrtp[static_cast<Eigen::Index>(b)])));
    r.info.emplace_back("F_kT_per_bin", fmt::format("{}", fmt::join(F, " ")));
    r.info.emplace_back("grid", fmt::format("{} bins from {:g} to {:g} (bins with fewer than {} "
                                            "samples end it); D on their {} inner boundaries",
                                            n, axis.lo + static_cast<double>(lo) * dx,
                                            axis.lo + static_cast<double>(lo + n) * dx, o.min_count,
                                            n - 1));
    r.info.emplace_back("method", "maximum likelihood of the transition counts under the "
                                  "propagator of the discretised Smoluchowski equation (Hummer "
                                  "2005); F from the populations; the headline D is the longest "
                                  "lag's");
    if (failed)
        r.warnings.push_back(
            fmt::format("the likelihood fit did not converge at {} of {} lags", failed, L));
    if (!relaxed && (dependent || mean_dependent))
        r.warnings.push_back(fmt::format(
            "D changes with the lag beyond its errors at {} of {} boundaries{} (flag "
            "lag-dependent): X is not yet Markovian at the shorter lags (inertia or memory), or "
            "the bins are too coarse to cross within the shorter lags; the headline is the "
            "longest lag's",
            dependent, n - 1, mean_dependent ? " and in the uniform fit" : ""));
    if (relaxed)
        r.warnings.push_back(fmt::format(
            "X relaxes within the longest lag (its slowest mode decays to {:.2g} of itself): the "
            "transitions show the equilibrium populations whatever D is, and no D is "
            "determined (flag lag-long); use shorter lags",
            slowest_decay));
    if ((below || above) && n >= 3)
        r.warnings.push_back(fmt::format(
            "{} samples lie beyond the grid ({} below, {} above: the range or bins with fewer "
            "than {} samples cut the data): transitions that leave the grid are lost, and the "
            "outer boundaries come out low (flag grid-edge); a range over all the data avoids it",
            below + above, below, above, o.min_count));
    std::size_t unresolved = 0, few = 0;
    for (const auto& f : r.label("flag"))
        unresolved += f == "unresolved", few += f == "few-crossings";
    if (few)
        r.warnings.push_back(fmt::format(
            "fewer than 100 transitions cross {} of {} boundaries at the longest lag (flag "
            "few-crossings): too few for D or its error there",
            few, n - 1));
    if (unresolved)
        r.warnings.push_back(fmt::format(
            "D is not determined by the transitions at {} of {} boundaries (error above a quarter "
            "of the "
            "value, flag unresolved): the longest lag is long against the time to cross a bin "
            "there; D_uniform, one D for all, is still determined",
            unresolved, n - 1));
    if (!has_dt) r.warnings.push_back("the series has no time step: D is per frame");
    return r;
}

} // namespace

results::Result propagator(const mapping::Series& s, const PropagatorOptions& o) {
    if (s.dim != 1)
        throw InputError(fmt::format("{}: the propagator estimate is for a 1-D variable ({} "
                                     "components given)",
                                     s.name, s.dim));
    if (o.lags.empty()) throw InputError("the propagator estimate needs at least one lag");
    auto lags = checked_lags(o.lags, s);
    const double dt = mapping::time_step(s);
    const Axis axis = propagator_axis(bin_axes(s.x, 1, o.bins, o.range, o.axes));
    const BlockPlan plan = plan_blocks(s);
    PropagatorCounts c(axis, lags, plan.blocks());
    for (double v : s.x)
        c.sample(v);
    for (std::size_t l = 0; l < lags.size(); ++l)
        for (std::size_t t = 0; t + lags[l] < s.frames; ++t)
            for (std::size_t rep = 0; rep < s.replicas; ++rep)
                c.pair(l, plan.block(t, rep), s.at(t, rep, 0), s.at(t + lags[l], rep, 0));
    return fit_counts(c, o, plan, s.name, s.components, dt, s.dt.has_value());
}

void cross_check_propagator(results::Result& prop, const results::Result& gk) {
    auto scalar = [](const results::Result& r, const std::string& name) {
        for (const auto& [n, v] : r.scalars)
            if (n == name) return v;
        return nan;
    };
    const double p = scalar(prop, "D_uniform"), pe = scalar(prop, "D_uniform_error");
    const double d = scalar(gk, "D_value"), de = scalar(gk, "D_value_error");
    if (!std::isfinite(p) || !(pe > 0) || !std::isfinite(d) || !(de > 0)) return;
    const double z = std::abs(p - d) / std::hypot(pe, de);
    prop.info.emplace_back("cross_check",
                           fmt::format("propagator D_uniform {:.4g} +- {:.2g}, Green-Kubo D {:.4g} "
                                       "+- {:.2g}: {:.1f} sigma apart",
                                       p, pe, d, de, z));
    prop.info.emplace_back("cross_check_flag", z > 3 ? "methods-disagree" : "ok");
    if (z > 3)
        prop.warnings.push_back(fmt::format(
            "the propagator's uniform D ({:.4g} +- {:.2g}) and Green-Kubo D ({:.4g} +- {:.2g}) "
            "disagree by {:.1f} sigma: the lags may be too short for X to be Markovian, the bins "
            "too coarse for the potential, or the Green-Kubo integral not converged",
            p, pe, d, de, z));
}

PropagatorStream::PropagatorStream(const PropagatorOptions& o, std::size_t frames,
                                   std::size_t tau_megabytes)
    : o_(o), survey_(std::make_shared<SeriesSurvey>(frames, tau_megabytes)) {
    if (o_.lags.empty()) throw InputError("the propagator estimate needs at least one lag");
}

PropagatorStream::PropagatorStream(const PropagatorOptions& o, std::shared_ptr<SeriesSurvey> shared)
    : o_(o), survey_(std::move(shared)), adds_(false) {
    if (o_.lags.empty()) throw InputError("the propagator estimate needs at least one lag");
}

PropagatorStream::~PropagatorStream() = default;

void PropagatorStream::survey(const mapping::Series& chunk) {
    if (counts_) throw std::logic_error("PropagatorStream::survey after count");
    if (chunk.dim != 1)
        throw InputError(fmt::format("{}: the propagator estimate is for a 1-D variable ({} "
                                     "components given)",
                                     chunk.name, chunk.dim));
    if (adds_) survey_->add(chunk);
}

void PropagatorStream::between(const mapping::Series& header) {
    lags_ = checked_lags(o_.lags, header);
    dt_ = mapping::time_step(header);
    has_dt_ = header.dt.has_value();
}

void PropagatorStream::count(const mapping::Series& chunk) {
    const std::size_t R = survey_->replicas();
    if (!counts_) {
        if (survey_->frames() == 0 || R == 0 || lags_.empty())
            throw std::logic_error("PropagatorStream::count before the survey and between()");
        plan_ = survey_->plan();
        counts_ = std::make_unique<PropagatorCounts>(
            propagator_axis(survey_->bins(o_.bins, o_.range, o_.axes)->axes()), lags_,
            plan_.blocks());
        ring_.assign((lags_.back() + 1) * R, 0.0);
    }
    if (chunk.dim != 1 || chunk.replicas != R || chunk.x.size() != chunk.frames * R)
        throw std::logic_error("PropagatorStream: chunks of another shape");
    if (counted_ + chunk.frames > survey_->frames())
        throw InputError(fmt::format("{}: the second reading gives more than the {} frames of "
                                     "the first (the file changed in between?)",
                                     chunk.source, survey_->frames()));
    const std::size_t slots = lags_.back() + 1;
    for (std::size_t f = 0; f < chunk.frames; ++f) {
        const std::size_t u = counted_ + f;
        const double* x = &chunk.x[f * R];
        std::copy(x, x + R, ring_.begin() + static_cast<std::ptrdiff_t>((u % slots) * R));
        for (std::size_t r = 0; r < R; ++r)
            counts_->sample(x[r]);
        // The transitions that end at this frame, each lag's from its origin kept.
        for (std::size_t l = 0; l < lags_.size(); ++l)
            if (u >= lags_[l]) {
                const std::size_t t = u - lags_[l];
                const double* x0 = &ring_[(t % slots) * R];
                for (std::size_t r = 0; r < R; ++r)
                    counts_->pair(l, plan_.block(t, r), x0[r], x[r]);
            }
    }
    counted_ += chunk.frames;
}

results::Result PropagatorStream::finish() {
    if (!counts_ || counted_ != survey_->frames())
        throw InputError(fmt::format("the second reading of the series gave {} frames, the first "
                                     "{} (the file changed in between?)",
                                     counted_, survey_->frames()));
    auto r = fit_counts(*counts_, o_, plan_, survey_->name(), survey_->components(), dt_, has_dt_);
    if (auto note = survey_->tau_note(); !note.empty()) r.info.emplace_back("tau_int", note);
    return r;
}

} // namespace cg::estimators
