#include "estimators/canonical.hpp"

#include "core/error.hpp"
#include "core/simd.hpp"
#include "estimators/histogram.hpp"
#include "estimators/scaling.hpp"

#include <Eigen/Dense>
#include <fmt/format.h>
#include <gsl/gsl_errno.h>
#include <gsl/gsl_roots.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>

namespace cg::estimators {

// exp4 is always inlined into its callers, so the vector-ABI note GCC gives for it is moot.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace {

// exp on 4 doubles (GCC vector extensions): exp(a) = 2^n e^r with n = round(a / ln 2) (the
// 1.5 * 2^52 rounding trick), r = a - n ln 2 in two parts (Cody-Waite), e^r by its Taylor series
// to r^12 (|r| <= ln2 / 2: truncation below 2e-16), 2^n built in the exponent bits. Arguments are
// clamped to [-700, 0]: the canonical sums only see exponents <= 0 (shifted by their maximum),
// and weights below e^-700 do not change a sum that holds a weight of 1.
typedef double v4d __attribute__((vector_size(32)));
typedef long long v4i __attribute__((vector_size(32)));

__attribute__((always_inline)) inline v4d exp4(v4d a) {
    const v4d lo = {-700.0, -700.0, -700.0, -700.0};
    const v4i small = a < lo;
    a = (v4d)(((v4i)a & ~small) | ((v4i)lo & small));
    const v4d magic = {0x1.8p52, 0x1.8p52, 0x1.8p52, 0x1.8p52};
    v4d t = a * 1.4426950408889634 + magic;
    v4d n = t - magic;
    v4d r = a - n * 6.93145751953125e-1 - n * 1.42860682030941723212e-6;
    v4d p = r * (1.0 / 479001600) + 1.0 / 39916800;
    p = p * r + 1.0 / 3628800;
    p = p * r + 1.0 / 362880;
    p = p * r + 1.0 / 40320;
    p = p * r + 1.0 / 5040;
    p = p * r + 1.0 / 720;
    p = p * r + 1.0 / 120;
    p = p * r + 1.0 / 24;
    p = p * r + 1.0 / 6;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    v4i bits = ((v4i)t << 52) + (1023LL << 52);
    return p * (v4d)bits;
}

// Sums of w = exp(-lambda x - shift), x w, x^2 w, w^2 over n samples (4 lanes, then the tail).
__attribute__((always_inline)) inline void sums_body(const double* x, std::size_t n, double lambda,
                                                     double shift, double out[4]) {
    v4d s0 = {0, 0, 0, 0}, s1 = s0, s2 = s0, w2 = s0;
    std::size_t k = 0;
    for (; k + 4 <= n; k += 4) {
        v4d xs;
        std::memcpy(&xs, x + k, sizeof xs);
        v4d w = exp4(-lambda * xs - shift);
        s0 += w;
        v4d wx = w * xs;
        s1 += wx;
        s2 += wx * xs;
        w2 += w * w;
    }
    double t0 = 0, t1 = 0, t2 = 0, t3 = 0;
    for (int l = 0; l < 4; ++l)
        t0 += s0[l], t1 += s1[l], t2 += s2[l], t3 += w2[l];
    for (; k < n; ++k) {
        double w = std::exp(std::max(-lambda * x[k] - shift, -700.0));
        t0 += w, t1 += w * x[k], t2 += w * x[k] * x[k], t3 += w * w;
    }
    out[0] += t0, out[1] += t1, out[2] += t2, out[3] += t3;
}

#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target("avx2,fma"))) void sums_avx2(const double* x, std::size_t n, double lambda,
                                                   double shift, double out[4]) {
    sums_body(x, n, lambda, shift, out);
}
#endif
void sums_default(const double* x, std::size_t n, double lambda, double shift, double out[4]) {
    sums_body(x, n, lambda, shift, out);
}

} // namespace

void canonical_sums(const double* x, std::size_t n, const std::vector<double>& lambdas,
                    const std::vector<double>& shift, double* s0, double* s1, double* s2,
                    double* w2) {
    const bool avx2 = use_avx2();
    // Chunks of samples small enough for L1, every lambda over each chunk.
    constexpr std::size_t chunk = 2048;
    for (std::size_t start = 0; start < n; start += chunk) {
        const std::size_t m = std::min(chunk, n - start);
        for (std::size_t g = 0; g < lambdas.size(); ++g) {
            double out[4] = {0, 0, 0, 0};
#if defined(__x86_64__) && defined(__GNUC__)
            if (avx2)
                sums_avx2(x + start, m, lambdas[g], shift[g], out);
            else
#endif
                sums_default(x + start, m, lambdas[g], shift[g], out);
            s0[g] += out[0], s1[g] += out[1], s2[g] += out[2], w2[g] += out[3];
        }
    }
}

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

} // namespace

namespace detail {

// Sums of one set of samples (all, or all but one block) on the lambda grid.
struct CanonicalSums {
    std::vector<double> s0, s1, s2, w2;
    std::vector<double> sa; // sum a_j w, G x a_dim
    double n = 0;
    explicit CanonicalSums(std::size_t g = 0, std::size_t a_dim = 0)
        : s0(g, 0.0), s1(g, 0.0), s2(g, 0.0), w2(g, 0.0), sa(g * a_dim, 0.0) {}
    CanonicalSums& operator-=(const CanonicalSums& o) {
        for (std::size_t k = 0; k < s0.size(); ++k)
            s0[k] -= o.s0[k], s1[k] -= o.s1[k], s2[k] -= o.s2[k], w2[k] -= o.w2[k];
        for (std::size_t k = 0; k < sa.size(); ++k)
            sa[k] -= o.sa[k];
        n -= o.n;
        return *this;
    }
};

} // namespace detail

namespace {

using Sums = detail::CanonicalSums;

struct Point {
    double ln_omega = nan, ln_omega_prefactor = nan, lambda = nan, effective = nan;
    enum Flag { ok, outside, collapsed } flag = outside;
    std::size_t g = 0; // lambda lies between grid points g and g + 1, a fraction t of the way
    double t = 0;
};

// ln Z, x* and Var on the grid from sums, then the value at x.
class Curve {
  public:
    Curve(const std::vector<double>& lambdas, const std::vector<double>& shift, const Sums& s)
        : lam_(lambdas) {
        const std::size_t G = lambdas.size();
        a_dim_ = G ? s.sa.size() / G : 0;
        a_.resize(s.sa.size());
        for (std::size_t g = 0; g < G; ++g)
            for (std::size_t j = 0; j < a_dim_; ++j)
                a_[g * a_dim_ + j] = s.sa[g * a_dim_ + j] / s.s0[g];
        lnz_.resize(G);
        xs_.resize(G);
        var_.resize(G);
        ess_.resize(G);
        for (std::size_t g = 0; g < G; ++g) {
            lnz_[g] = shift[g] + std::log(s.s0[g] / s.n);
            xs_[g] = s.s1[g] / s.s0[g];
            var_[g] = std::max(s.s2[g] / s.s0[g] - xs_[g] * xs_[g], 0.0);
            ess_[g] = s.s0[g] * s.s0[g] / s.w2[g];
        }
    }

    Point at(double x, double min_effective) const {
        Point p;
        // x* decreases with lambda: find g with xs[g] >= x >= xs[g+1].
        std::size_t g = lam_.size();
        for (std::size_t k = 0; k + 1 < lam_.size(); ++k)
            if (xs_[k] >= x && x >= xs_[k + 1] && xs_[k] > xs_[k + 1]) {
                g = k;
                break;
            }
        if (g == lam_.size()) return p;
        const double h = lam_[g + 1] - lam_[g];
        // Hermite interpolants: x*(lambda) with slopes -Var, ln Z(lambda) with slopes -x*.
        auto hermite = [&](double t, double y0, double y1, double d0, double d1) {
            double t2 = t * t, t3 = t2 * t;
            return (2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + t) * h * d0 +
                   (-2 * t3 + 3 * t2) * y1 + (t3 - t2) * h * d1;
        };
        struct Ctx {
            const Curve* c;
            std::size_t g;
            double x;
            decltype(hermite)* f;
        } ctx{this, g, x, &hermite};
        gsl_function F;
        F.function = [](double t, void* v) {
            auto* c = static_cast<Ctx*>(v);
            const Curve& k = *c->c;
            return (*c->f)(t, k.xs_[c->g], k.xs_[c->g + 1], -k.var_[c->g], -k.var_[c->g + 1]) -
                   c->x;
        };
        F.params = &ctx;
        double t = 0;
        double f0 = F.function(0, &ctx), f1 = F.function(1, &ctx);
        if (f0 == 0)
            t = 0;
        else if (f1 == 0)
            t = 1;
        else if (f0 * f1 > 0)
            t = (xs_[g] - x) / (xs_[g] - xs_[g + 1]); // interpolant not monotone here: linear
        else {
            gsl_root_fsolver* solver = gsl_root_fsolver_alloc(gsl_root_fsolver_brent);
            gsl_root_fsolver_set(solver, &F, 0.0, 1.0);
            for (int it = 0; it < 100; ++it) {
                gsl_root_fsolver_iterate(solver);
                double lo = gsl_root_fsolver_x_lower(solver), hi = gsl_root_fsolver_x_upper(solver);
                if (gsl_root_test_interval(lo, hi, 0, 1e-13) == GSL_SUCCESS) break;
            }
            t = gsl_root_fsolver_root(solver);
            gsl_root_fsolver_free(solver);
        }
        p.lambda = lam_[g] + t * h;
        p.g = g;
        p.t = t;
        const double lnz = hermite(t, lnz_[g], lnz_[g + 1], -xs_[g], -xs_[g + 1]);
        const double var = (1 - t) * var_[g] + t * var_[g + 1];
        p.effective = std::exp((1 - t) * std::log(ess_[g]) + t * std::log(ess_[g + 1]));
        p.flag = p.effective < min_effective ? Point::collapsed : Point::ok;
        if (p.flag == Point::collapsed) return p;
        p.ln_omega = lnz + p.lambda * x;
        p.ln_omega_prefactor = p.ln_omega - 0.5 * std::log(2 * std::numbers::pi * var);
        return p;
    }

    /// The canonical average <A_j>^lambda at a point (linear in lambda between grid points).
    double average(const Point& p, std::size_t j) const {
        return (1 - p.t) * a_[p.g * a_dim_ + j] + p.t * a_[(p.g + 1) * a_dim_ + j];
    }

  private:
    std::vector<double> lam_, lnz_, xs_, var_, ess_, a_;
    std::size_t a_dim_ = 0;
};

} // namespace

namespace {

// n-D: weighted moments of the samples at one lambda, exp(-lambda . x - shift) with shift the
// largest exponent (computed here), for all samples and per error block.
struct Moments {
    double s0 = 0, w2 = 0, shift = 0;
    Eigen::VectorXd s1;
    Eigen::MatrixXd s2;
};

Moments moments_at(const std::vector<double>& x, std::size_t n, std::size_t d,
                   const Eigen::VectorXd& lambda,
                   const std::vector<std::size_t>* block_of = nullptr,
                   std::vector<Moments>* blocks = nullptr) {
    std::vector<double> a(n);
    double shift = -std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < n; ++k) {
        double v = 0;
        for (std::size_t c = 0; c < d; ++c)
            v -= lambda[static_cast<Eigen::Index>(c)] * x[k * d + c];
        a[k] = v;
        shift = std::max(shift, v);
    }
    Moments m;
    m.shift = shift;
    m.s1 = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(d));
    m.s2 = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(d), static_cast<Eigen::Index>(d));
    if (blocks)
        for (auto& b : *blocks) {
            b = Moments{};
            b.shift = shift;
            b.s1 = m.s1;
            b.s2 = m.s2;
        }
    for (std::size_t k = 0; k < n; ++k) {
        double w = std::exp(std::max(a[k] - shift, -700.0));
        Eigen::Map<const Eigen::VectorXd> xk(&x[k * d], static_cast<Eigen::Index>(d));
        auto add = [&](Moments& t) {
            t.s0 += w;
            t.w2 += w * w;
            t.s1 += w * xk;
            t.s2.noalias() += w * xk * xk.transpose();
        };
        add(m);
        if (blocks) add((*blocks)[(*block_of)[k]]);
    }
    return m;
}

struct NdPoint {
    Eigen::VectorXd lambda;
    double ln_omega = std::numeric_limits<double>::quiet_NaN(), ln_omega_prefactor = ln_omega,
           effective = ln_omega;
    double ln_omega_error = ln_omega, ln_omega_prefactor_error = ln_omega;
    std::string flag = "outside-reachable-range";
};

// ln Z + lambda . x and the prefactor version from moments (n samples).
std::pair<double, double> values(const Moments& m, double n, const Eigen::VectorXd& lambda,
                                 const Eigen::VectorXd& x) {
    double lnz = m.shift + std::log(m.s0 / n);
    Eigen::VectorXd mean = m.s1 / m.s0;
    Eigen::MatrixXd cov = m.s2 / m.s0 - mean * mean.transpose();
    double ln = lnz + lambda.dot(x);
    double det = (2 * std::numbers::pi * cov).determinant();
    return {ln, det > 0 ? ln - 0.5 * std::log(det) : std::numeric_limits<double>::quiet_NaN()};
}

// lambda(x) = argmin [ln Z(lambda) + lambda . x] by Newton with the Hessian Cov_lambda and
// backtracking; the jackknife uses lambda fixed at the optimum (first-order exact: the gradient
// in lambda vanishes there).
NdPoint solve_nd(const std::vector<double>& xs, std::size_t n, std::size_t d,
                 const Eigen::VectorXd& target, Eigen::VectorXd start, double min_effective,
                 const std::vector<std::size_t>& block_of, std::size_t B) {
    NdPoint p;
    Eigen::VectorXd lambda = std::move(start);
    const double dn = static_cast<double>(n);
    auto objective = [&](const Moments& m, const Eigen::VectorXd& l) {
        return m.shift + std::log(m.s0 / dn) + l.dot(target);
    };
    Moments m = moments_at(xs, n, d, lambda);
    double f = objective(m, lambda);
    bool converged = false;
    for (int it = 0; it < 50; ++it) {
        Eigen::VectorXd mean = m.s1 / m.s0;
        Eigen::MatrixXd cov = m.s2 / m.s0 - mean * mean.transpose();
        Eigen::VectorXd grad = target - mean;
        Eigen::LDLT<Eigen::MatrixXd> ldlt(cov);
        if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) break;
        Eigen::VectorXd step = -ldlt.solve(grad);
        // Converged when the step changes x* by far less than the spread.
        if (grad.dot(ldlt.solve(grad)) < 1e-20) {
            converged = true;
            break;
        }
        double t = 1;
        bool moved = false;
        for (int ls = 0; ls < 30; ++ls, t *= 0.5) {
            Eigen::VectorXd trial = lambda + t * step;
            Moments mt = moments_at(xs, n, d, trial);
            double ft = objective(mt, trial);
            if (std::isfinite(ft) && ft <= f + 1e-4 * t * grad.dot(step)) {
                lambda = trial, m = mt, f = ft, moved = true;
                break;
            }
        }
        if (!moved) {
            converged = grad.dot(ldlt.solve(grad)) < 1e-12;
            break;
        }
    }
    p.lambda = lambda;
    p.effective = m.s0 * m.s0 / m.w2;
    if (!converged) return p;
    if (p.effective < min_effective) {
        p.flag = "effective-sample-size-collapsed";
        return p;
    }
    std::vector<Moments> blocks(B);
    Moments all = moments_at(xs, n, d, lambda, &block_of, &blocks);
    auto [ln, lnp] = values(all, dn, lambda, target);
    p.ln_omega = ln;
    p.ln_omega_prefactor = lnp;
    p.flag = "ok";
    if (B >= 2) {
        std::vector<std::size_t> count(B, 0);
        for (auto b : block_of)
            ++count[b];
        double a = 0, a2 = 0, c = 0, c2 = 0;
        for (std::size_t b = 0; b < B; ++b) {
            Moments part = all;
            part.s0 -= blocks[b].s0, part.w2 -= blocks[b].w2, part.s1 -= blocks[b].s1,
                part.s2 -= blocks[b].s2;
            auto [l1, l2] = values(part, dn - static_cast<double>(count[b]), lambda, target);
            a += l1, a2 += l1 * l1, c += l2, c2 += l2 * l2;
        }
        double nb = static_cast<double>(B);
        p.ln_omega_error = jackknife_sums(a, a2, nb);
        p.ln_omega_prefactor_error = jackknife_sums(c, c2, nb);
    }
    return p;
}

results::Result canonical_nd(const mapping::Series& s, const CanonicalOptions& o) {
    const std::size_t d = s.dim, n = s.samples();
    for (double v : s.x)
        if (!std::isfinite(v)) throw NumericalError("the series has a value that is not finite");
    BlockPlan plan = plan_blocks(s);
    std::vector<std::size_t> block_of(n);
    for (std::size_t t = 0; t < s.frames; ++t)
        for (std::size_t r = 0; r < s.replicas; ++r)
            block_of[t * s.replicas + r] = plan.block(t, r);
    // Targets: the given points (the histogram's bins), else a 20-per-axis grid over the data.
    std::vector<std::vector<double>> targets;
    if (!o.points.empty()) {
        targets = o.points;
    } else {
        auto axes = auto_axes(s.x, d, {20});
        Binning grid(axes);
        for (std::size_t k = 0; k < std::min<std::size_t>(grid.size(), 4096); ++k)
            targets.push_back(grid.centre(k));
    }
    results::Result r;
    r.kind = "canonical";
    r.variable = s.name;
    for (std::size_t c = 0; c < d; ++c)
        r.add_column(s.components[c]);
    for (std::size_t c = 0; c < d; ++c)
        r.add_column("lambda_" + s.components[c]);
    auto& ln = r.add_column("ln_omega");
    auto& lne = r.add_column("ln_omega_error");
    auto& lnp = r.add_column("ln_omega_prefactor");
    auto& lnpe = r.add_column("ln_omega_prefactor_error");
    auto& ess = r.add_column("effective_samples");
    std::vector<std::string> flags;
    Eigen::VectorXd start = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(d));
    for (const auto& t : targets) {
        Eigen::Map<const Eigen::VectorXd> tv(t.data(), static_cast<Eigen::Index>(d));
        NdPoint p = solve_nd(s.x, n, d, tv, start, o.min_effective, block_of, plan.blocks());
        if (p.flag == "ok")
            start = p.lambda; // continuation: neighbouring targets have close lambdas
        for (std::size_t c = 0; c < d; ++c) {
            r.columns[c].second.push_back(t[c]);
            r.columns[d + c].second.push_back(p.lambda[static_cast<Eigen::Index>(c)]);
        }
        ln.push_back(p.ln_omega);
        lne.push_back(p.ln_omega_error);
        lnp.push_back(p.ln_omega_prefactor);
        lnpe.push_back(p.ln_omega_prefactor_error);
        ess.push_back(p.effective);
        flags.push_back(p.flag);
    }
    r.labels.emplace_back("flag", std::move(flags));
    describe_blocks(plan, r);
    r.info.emplace_back("method", "Newton with the Hessian Cov_lambda on ln Z(lambda) + lambda . "
                                  "x; jackknife at fixed lambda");
    r.info.emplace_back("normalisation",
                        "ln_omega is defined up to an additive constant; ln_omega_prefactor is "
                        "normalised as a density by the saddle point");
    return r;
}

// The 1-D result from the grid's sums per error block, at the points xs (all in the units of
// u, the standardised X).
results::Result canonical_result(const std::string& name, const std::vector<std::string>& comps,
                                 const std::vector<std::string>& a_names,
                                 const std::vector<double>& lambdas,
                                 const std::vector<double>& shift, const std::vector<Sums>& blocks,
                                 const BlockPlan& plan, double lmin, double lmax,
                                 const std::vector<double>& xs, const CanonicalOptions& o) {
    const std::size_t G = lambdas.size(), A = a_names.size();
    Sums all(G, A);
    for (const auto& b : blocks) {
        for (std::size_t g = 0; g < G; ++g)
            all.s0[g] += b.s0[g], all.s1[g] += b.s1[g], all.s2[g] += b.s2[g], all.w2[g] += b.w2[g];
        for (std::size_t q = 0; q < all.sa.size(); ++q)
            all.sa[q] += b.sa[q];
        all.n += b.n;
    }
    Curve curve(lambdas, shift, all);
    std::vector<Curve> leave_one_out;
    if (blocks.size() >= 2)
        for (const auto& b : blocks) {
            Sums part = all;
            part -= b;
            leave_one_out.emplace_back(lambdas, shift, part);
        }

    results::Result r;
    r.kind = "canonical";
    r.variable = name;
    auto& cx = r.add_column(comps.empty() ? "x" : comps[0], xs);
    auto& lam = r.add_column("lambda");
    auto& ln = r.add_column("ln_omega");
    auto& lne = r.add_column("ln_omega_error");
    auto& lnp = r.add_column("ln_omega_prefactor");
    auto& lnpe = r.add_column("ln_omega_prefactor_error");
    auto& ess = r.add_column("effective_samples");
    std::vector<std::vector<double>*> acol(A), aerr(A);
    for (std::size_t j = 0; j < A; ++j) {
        acol[j] = &r.add_column(a_names[j]);
        aerr[j] = &r.add_column(a_names[j] + "_error");
    }
    std::vector<std::string> flags;
    for (double xv : cx) {
        Point p = curve.at(xv, o.min_effective);
        for (std::size_t j = 0; j < A; ++j) {
            double v = nan, e = nan;
            if (p.flag == Point::ok) {
                v = curve.average(p, j);
                double am = 0, am2 = 0;
                std::size_t used = 0;
                for (const auto& lc : leave_one_out) {
                    Point q = lc.at(xv, 0);
                    if (q.flag != Point::ok) continue;
                    double u = lc.average(q, j);
                    am += u, am2 += u * u, ++used;
                }
                if (used >= 2) {
                    double nb = static_cast<double>(used);
                    e = jackknife_sums(am, am2, nb);
                }
            }
            acol[j]->push_back(v);
            aerr[j]->push_back(e);
        }
        lam.push_back(p.lambda);
        ln.push_back(p.ln_omega);
        lnp.push_back(p.ln_omega_prefactor);
        ess.push_back(p.effective);
        double e1 = nan, e2 = nan;
        if (p.flag == Point::ok && leave_one_out.size() >= 2) {
            double a = 0, a2 = 0, c = 0, c2 = 0;
            std::size_t used = 0;
            for (const auto& lc : leave_one_out) {
                Point q = lc.at(xv, 0);
                if (q.flag != Point::ok) continue;
                a += q.ln_omega, a2 += q.ln_omega * q.ln_omega;
                c += q.ln_omega_prefactor, c2 += q.ln_omega_prefactor * q.ln_omega_prefactor;
                ++used;
            }
            if (used >= 2) {
                double nb = static_cast<double>(used);
                e1 = jackknife_sums(a, a2, nb);
                e2 = jackknife_sums(c, c2, nb);
            }
        }
        lne.push_back(e1);
        lnpe.push_back(e2);
        flags.push_back(p.flag == Point::ok          ? "ok"
                        : p.flag == Point::collapsed ? "effective-sample-size-collapsed"
                                                     : "outside-reachable-range");
    }
    r.labels.emplace_back("flag", std::move(flags));
    describe_blocks(plan, r);
    r.scalars.emplace_back("lambda_min", lmin);
    r.scalars.emplace_back("lambda_max", lmax);
    r.info.emplace_back("normalisation",
                        "ln_omega is defined up to an additive constant; ln_omega_prefactor is "
                        "normalised as a density by the saddle point");
    return r;
}

// Compare with the histogram where both have values: shift ln Omega by the weighted mean of the
// difference (the routes agree up to a constant), flag departures beyond 3 sigma.
// Not inlined: GCC 12 reports a false -Wfree-nonheap-object on its vectors when it is.
[[gnu::noinline]] void compare_with_histogram(results::Result& r,
                                              const results::Result& histogram) {
    const auto& lnp = r.column("ln_omega_prefactor");
    const auto& lnpe = r.column("ln_omega_prefactor_error");
    if (!histogram.has_column("density") || histogram.rows() != lnp.size()) return;
    std::vector<std::string>* flags_of = nullptr;
    for (auto& [name, values] : r.labels)
        if (name == "flag") flags_of = &values;
    if (!flags_of) return;
    auto& flags = *flags_of;
    const auto& d = histogram.column("density");
    const auto& de = histogram.column("density_error");
    double wsum = 0, dsum = 0;
    std::vector<double> diff(lnp.size(), nan), sig(lnp.size(), nan);
    for (std::size_t k = 0; k < lnp.size(); ++k) {
        if (!(d[k] > 0) || !std::isfinite(lnp[k]) || !std::isfinite(de[k]) ||
            !std::isfinite(lnpe[k]))
            continue;
        diff[k] = lnp[k] - std::log(d[k]);
        sig[k] = std::hypot(de[k] / d[k], lnpe[k]);
        if (sig[k] > 0) wsum += 1 / (sig[k] * sig[k]), dsum += diff[k] / (sig[k] * sig[k]);
    }
    std::size_t differ = 0;
    if (wsum > 0) {
        double offset = dsum / wsum;
        r.scalars.emplace_back("offset_to_histogram", offset);
        for (std::size_t k = 0; k < lnp.size(); ++k)
            if (std::isfinite(diff[k]) && std::abs(diff[k] - offset) > 3 * sig[k]) {
                flags[k] = "differs-from-histogram";
                ++differ;
            }
    }
    if (differ)
        r.warnings.push_back(fmt::format(
            "the canonical route departs from the histogram beyond 3 sigma at {} of {} points "
            "(a bimodal Omega comes out as its concave hull)",
            differ, lnp.size()));
}

} // namespace

namespace {

// A result in the units of u back in those of x: x = centre + scale u, lambda = lambda_u / scale,
// and a density in x is the density in u divided by the product of the scales.
void to_units(results::Result& r, const Scaling& sc, const std::vector<std::string>& components) {
    const std::size_t d = sc.centre.size();
    double log_scales = 0;
    for (std::size_t c = 0; c < d; ++c) {
        for (auto& v : r.columns[c].second)
            v = sc.centre[c] + sc.scale[c] * v;
        for (auto& v : r.column(d > 1 ? "lambda_" + components[c] : "lambda"))
            v /= sc.scale[c];
        log_scales += std::log(sc.scale[c]);
    }
    for (auto& v : r.column("ln_omega_prefactor"))
        v -= log_scales;
    for (auto& [name, value] : r.scalars)
        if (name == "lambda_min" || name == "lambda_max") value /= sc.scale[0];
}

} // namespace

results::Result canonical(const mapping::Series& s, const CanonicalOptions& o,
                          const results::Result* histogram) {
    const std::size_t d = s.dim;
    if (d == 1) {
        // The steps of the stream over the series' chunks of 256 frames, on its error blocks.
        CanonicalStream st(o, plan_blocks(s));
        constexpr std::size_t chunk = 256;
        mapping::Series piece;
        piece.name = s.name, piece.components = s.components, piece.dim = 1;
        piece.replicas = s.replicas, piece.a_names = s.a_names;
        const std::size_t R = s.replicas, A = s.a_names.size();
        auto each = [&](auto&& take) {
            for (std::size_t f = 0; f < s.frames; f += chunk) {
                const std::size_t n = std::min(chunk, s.frames - f);
                piece.frames = n;
                piece.x.assign(s.x.begin() + static_cast<std::ptrdiff_t>(f * R),
                               s.x.begin() + static_cast<std::ptrdiff_t>((f + n) * R));
                if (A)
                    piece.a.assign(s.a.begin() + static_cast<std::ptrdiff_t>(f * R * A),
                                   s.a.begin() + static_cast<std::ptrdiff_t>((f + n) * R * A));
                take(piece);
            }
        };
        if (s.samples() < 2)
            throw InputError(s.name + ": the canonical route needs at least 2 samples");
        each([&](const mapping::Series& c) { st.survey(c); });
        do
            each([&](const mapping::Series& c) { st.count(c); });
        while (st.again());
        return st.finish(histogram);
    }
    // Work on (x - mean) / spread: Z(lambda)'s moments then neither cancel (an offset of 1e8)
    // nor overflow (1e300 x), and the results are mapped back below.
    const Scaling sc = scaling_of(s.x.data(), s.samples(), d, d);
    mapping::Series u;
    u.name = s.name;
    u.components = s.components;
    u.dim = d;
    u.replicas = s.replicas;
    u.frames = s.frames;
    u.x = standardised(s.x, d, sc);
    u.a = s.a;
    u.a_names = s.a_names;
    auto to_unit = [&](double v, std::size_t c) { return (v - sc.centre[c]) / sc.scale[c]; };
    CanonicalOptions uo = o;
    if (histogram && histogram->columns.size() >= d) {
        uo.points.clear();
        for (std::size_t k = 0; k < histogram->rows(); ++k) {
            std::vector<double> t(d);
            for (std::size_t c = 0; c < d; ++c)
                t[c] = histogram->columns[c].second[k];
            uo.points.push_back(t);
        }
    }
    for (auto& p : uo.points)
        for (std::size_t c = 0; c < d && c < p.size(); ++c)
            p[c] = to_unit(p[c], c);
    results::Result r = canonical_nd(u, uo);
    to_units(r, sc, s.components);
    return r;
}

CanonicalStream::CanonicalStream(const CanonicalOptions& o, std::shared_ptr<SeriesSurvey> shared)
    : o_(o), survey_(std::move(shared)) {}

CanonicalStream::CanonicalStream(const CanonicalOptions& o, const BlockPlan& plan)
    : o_(o), plan_(plan), planned_(true) {}

CanonicalStream::~CanonicalStream() = default;

void CanonicalStream::survey(const mapping::Series& chunk) {
    if (reading_ != 1) throw std::logic_error("CanonicalStream::survey after count");
    if (chunk.dim != 1) throw std::logic_error("CanonicalStream: 1-D variables (n-D: canonical())");
    if (n_ == 0) name_ = chunk.name, components_ = chunk.components, a_names_ = chunk.a_names;
    for (double v : chunk.x) {
        if (!std::isfinite(v)) throw NumericalError("the series has a value that is not finite");
        if (n_ == 0) {
            // A power of two near the first value's size: the mean and deviations in its units
            // neither overflow (1e300 x) nor lose an offset (1e8 x) to cancellation.
            int e = 0;
            (void)std::frexp(v, &e);
            unit_ = std::ldexp(1.0, -e);
            lo_ = hi_ = v;
        }
        lo_ = std::min(lo_, v), hi_ = std::max(hi_, v);
        // Welford's recurrence for the mean and the sum of squared deviations.
        const double y = v * unit_, delta = y - mean_;
        ++n_;
        mean_ += delta / static_cast<double>(n_);
        m2_ += delta * (y - mean_);
    }
}

void CanonicalStream::standardise(const mapping::Series& chunk) {
    u_.resize(chunk.x.size());
    for (std::size_t k = 0; k < u_.size(); ++k)
        u_[k] = (chunk.x[k] - centre_) / scale_;
}

void CanonicalStream::count(const mapping::Series& chunk) {
    if (reading_ == 1) {
        // After the survey: the standardisation, the error blocks, and the lambdas that probe
        // the grid's ends: those that reach x* = lo (lambda > 0) and x* = hi (lambda < 0) within
        // 1 % of the range, from twice what a Gaussian needs, doubled up to 20 times each way.
        if (n_ < 2) throw InputError(name_ + ": the canonical route needs at least 2 samples");
        if (!(m2_ > 0))
            throw NumericalError(name_ + " is constant in every sample: the canonical route's "
                                         "Z(lambda) carries no information");
        centre_ = mean_ / unit_;
        scale_ = std::sqrt(m2_ / static_cast<double>(n_)) / unit_;
        lo_u_ = (lo_ - centre_) / scale_, hi_u_ = (hi_ - centre_) / scale_;
        if (!planned_) plan_ = survey_->plan(), planned_ = true;
        probes_.clear();
        for (int side = 0; side < 2; ++side)
            for (int k = 0; k < 20; ++k)
                probes_.push_back(std::ldexp(side == 0 ? -2 * lo_u_ : -2 * hi_u_, k));
        for (double l : probes_)
            probe_shift_.push_back(std::max(-l * lo_u_, -l * hi_u_));
        probe_sums_.assign(4 * probes_.size(), 0.0);
        reading_ = 2;
    }
    if (chunk.dim != 1 || chunk.x.size() != chunk.frames * chunk.replicas)
        throw std::logic_error("CanonicalStream: chunks of another shape");
    standardise(chunk);
    const std::size_t P = probes_.size();
    if (reading_ == 2) {
        canonical_sums(u_.data(), u_.size(), probes_, probe_shift_, &probe_sums_[0],
                       &probe_sums_[P], &probe_sums_[2 * P], &probe_sums_[3 * P]);
        counted_ += chunk.frames;
        return;
    }
    // The third reading: the grid's sums, each error block's samples of the chunk at once.
    const std::size_t R = chunk.replicas, A = a_names_.size(), G = lambdas_.size();
    auto &members = members_, &avals = avals_; // per block, this chunk's samples
    members.resize(plan_.blocks()), avals.resize(plan_.blocks());
    std::vector<std::size_t> met;
    for (std::size_t f = 0; f < chunk.frames; ++f)
        for (std::size_t r = 0; r < R; ++r) {
            const std::size_t k = f * R + r, b = plan_.block(counted_ + f, r);
            if (members[b].empty()) met.push_back(b);
            members[b].push_back(u_[k]);
            for (std::size_t j = 0; j < A; ++j)
                avals[b].push_back(chunk.a[k * A + j]);
        }
    for (std::size_t b : met) {
        auto& m = members[b];
        canonical_sums(m.data(), m.size(), lambdas_, shift_, blocks_[b].s0.data(),
                       blocks_[b].s1.data(), blocks_[b].s2.data(), blocks_[b].w2.data());
        blocks_[b].n += static_cast<double>(m.size());
        // <A>^lambda: the weighted sums of the carried quantity (plain exp: not the hot path).
        for (std::size_t g = 0; g < G && A; ++g)
            for (std::size_t k = 0; k < m.size(); ++k) {
                double w = std::exp(std::max(-lambdas_[g] * m[k] - shift_[g], -700.0));
                for (std::size_t j = 0; j < A; ++j)
                    blocks_[b].sa[g * A + j] += w * avals[b][k * A + j];
            }
        m.clear(), avals[b].clear();
    }
    counted_ += chunk.frames;
}

bool CanonicalStream::again() {
    if (reading_ != 2) return false;
    if (counted_ * plan_.replicas != n_)
        throw InputError(fmt::format("{}: the canonical route's readings of the series gave other "
                                     "frames (the file changed in between?)",
                                     name_));
    // The probes: each end of the grid at the first lambda whose x* gets within 1 % of the
    // range of the extreme sample, or whose effective sample size has collapsed.
    const std::size_t P = probes_.size();
    const double reach = 0.01 * (hi_u_ - lo_u_);
    auto end_at = [&](std::size_t first, bool low) {
        for (std::size_t k = first; k < first + 20; ++k) {
            const double s0 = probe_sums_[k], s1 = probe_sums_[P + k], w2 = probe_sums_[3 * P + k];
            const double xs = s1 / s0;
            if (s0 * s0 / w2 < 1.5 || (low ? xs <= lo_u_ + reach : xs >= hi_u_ - reach))
                return probes_[k];
        }
        return 2 * probes_[first + 19];
    };
    lmax_ = end_at(0, true), lmin_ = end_at(20, false);
    const std::size_t G = std::max<std::size_t>(o_.grid, 11);
    lambdas_.resize(G), shift_.resize(G);
    for (std::size_t g = 0; g < G; ++g) {
        lambdas_[g] = lmin_ + (lmax_ - lmin_) * static_cast<double>(g) / static_cast<double>(G - 1);
        shift_[g] = std::max(-lambdas_[g] * lo_u_, -lambdas_[g] * hi_u_); // no overflow
    }
    blocks_.assign(plan_.blocks(), Sums(G, a_names_.size()));
    counted_ = 0;
    reading_ = 3;
    return true;
}

results::Result CanonicalStream::finish(const results::Result* histogram,
                                        const std::vector<double>& at) {
    if (reading_ != 3 || counted_ * plan_.replicas != n_)
        throw InputError(fmt::format("{}: the canonical route's readings of the series gave other "
                                     "frames (the file changed in between?)",
                                     name_));
    std::vector<double> xs = !at.empty() ? at : o_.at;
    if (xs.empty() && histogram && !histogram->columns.empty())
        xs = histogram->columns.front().second;
    for (auto& v : xs)
        v = (v - centre_) / scale_;
    if (xs.empty())
        for (int k = 0; k < 50; ++k)
            xs.push_back(lo_u_ + (hi_u_ - lo_u_) * (k + 0.5) / 50);
    auto r = canonical_result(name_, components_, a_names_, lambdas_, shift_, blocks_, plan_, lmin_,
                              lmax_, xs, o_);
    to_units(r, Scaling{{centre_}, {scale_}}, components_);
    if (histogram) compare_with_histogram(r, *histogram);
    if (survey_)
        if (auto note = survey_->tau_note(); !note.empty()) r.info.emplace_back("tau_int", note);
    return r;
}

} // namespace cg::estimators
