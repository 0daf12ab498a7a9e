// The n-D Fokker-Planck model (2-D and 3-D X): F(x) from a dense n-D histogram, the tensor D(x)
// from Kramers-Moyal on the same variable (or its error-weighted mean), and the drift v(x) of
// cg drift where it is not zero, each as a tensor-product cubic B-spline fitted by weighted
// least squares, on a grid that refines the histogram's bins. The filled bins are the model's
// domain. See fokker_planck_model.hpp.
#include "model/fokker_planck_model.hpp"

#include "core/error.hpp"
#include "results/plot.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <gsl/gsl_bspline.h>
#include <gsl/gsl_linalg.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>

namespace cg::model {

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

// Cubic B-splines with p_a coefficients on axis a; their tensor product (row-major, the last
// axis fastest).
struct TensorBasis {
    std::size_t d;
    std::vector<std::size_t> p;
    std::vector<double> lo, hi;
    std::vector<gsl_bspline_workspace*> bw;
    std::vector<gsl_matrix*> dB;
    TensorBasis(const std::vector<std::size_t>& p_, const std::vector<double>& lo_,
                const std::vector<double>& hi_)
        : d(lo_.size()), p(p_), lo(lo_), hi(hi_) {
        for (std::size_t a = 0; a < d; ++a) {
            bw.push_back(gsl_bspline_alloc(4, p[a] - 2));
            gsl_bspline_knots_uniform(lo[a], hi[a], bw.back());
            dB.push_back(gsl_matrix_alloc(4, 2)); // the 4 non-zero cubic B-splines
        }
    }
    ~TensorBasis() {
        for (auto* w : bw)
            gsl_bspline_free(w);
        for (auto* m : dB)
            gsl_matrix_free(m);
    }
    TensorBasis(const TensorBasis&) = delete;
    TensorBasis& operator=(const TensorBasis&) = delete;
    std::size_t size() const {
        std::size_t n = 1;
        for (auto k : p)
            n *= k;
        return n;
    }
    // The 4^d basis functions that are not zero at x (their indices, values, and derivatives
    // along each axis: grad, 4^d x d), x clamped into the range; outside it on an axis the
    // derivative along that axis is 0 (held).
    void eval(const double* x, std::vector<std::size_t>& index, std::vector<double>& value,
              std::vector<double>& grad) const {
        double b[3][4], db[3][4];
        std::size_t first[3];
        for (std::size_t a = 0; a < d; ++a) {
            const bool held = x[a] < lo[a] || x[a] > hi[a];
            std::size_t i0 = 0, i1 = 0;
            gsl_bspline_deriv_eval_nonzero(std::clamp(x[a], lo[a], hi[a]), 1, dB[a], &i0, &i1,
                                           bw[a]);
            first[a] = i0;
            for (std::size_t j = 0; j < 4; ++j) {
                b[a][j] = gsl_matrix_get(dB[a], j, 0);
                db[a][j] = held ? 0.0 : gsl_matrix_get(dB[a], j, 1);
            }
        }
        std::size_t n = 1;
        for (std::size_t a = 0; a < d; ++a)
            n *= 4;
        index.assign(n, 0), value.assign(n, 1.0), grad.assign(n * d, 1.0);
        for (std::size_t k = 0; k < n; ++k) {
            std::size_t flat = 0;
            for (std::size_t a = 0; a < d; ++a) {
                const std::size_t j = (k >> (2 * (d - 1 - a))) & 3;
                flat = flat * p[a] + first[a] + j;
                value[k] *= b[a][j];
                for (std::size_t g = 0; g < d; ++g)
                    grad[k * d + g] *= g == a ? db[a][j] : b[a][j];
            }
            index[k] = flat;
        }
    }
    // The rows of the roughness penalty: second differences of the coefficients along each
    // axis (Eilers & Marx's P-spline), as (row, column, value) triples.
    std::vector<std::array<double, 3>> penalty(std::size_t& rows) const {
        std::vector<std::array<double, 3>> t;
        rows = 0;
        const std::size_t n = size();
        std::vector<std::size_t> st(d, 1);
        for (std::size_t a = d; a-- > 1;)
            st[a - 1] = st[a] * p[a];
        for (std::size_t a = 0; a < d; ++a)
            for (std::size_t k = 0; k < n; ++k) {
                const std::size_t i = (k / st[a]) % p[a];
                if (i + 2 >= p[a]) continue;
                const auto r = static_cast<double>(rows++);
                t.push_back({r, static_cast<double>(k), 1.0});
                t.push_back({r, static_cast<double>(k + st[a]), -2.0});
                t.push_back({r, static_cast<double>(k + 2 * st[a]), 1.0});
            }
        return t;
    }
};

struct NdFit {
    std::vector<double> value, error, grad; ///< at the points asked (grad: d per point)
    std::vector<std::size_t> per_axis;
    double lambda = 0, chi2_per_dof = std::numeric_limits<double>::quiet_NaN(), edf = 0;
};

// Penalised weighted least squares of y (errors e) at points x (n x d): the coefficients, their
// covariance (X^T W X + lambda P^T P)^-1 (by Cholesky: the normal equations are well
// conditioned once the penalty holds every coefficient), chi2, the effective degrees of
// freedom (the hat matrix's trace) and the unbiased risk estimate chi2 + 2 edf (Mallows' C_p:
// the errors are known, so the score need not estimate them from the residuals, as
// generalised cross-validation does, which interpolated 43 values of a noisy D).
struct Solved {
    std::vector<double> coef, cov;
    double chi2 = 0, edf = 0, score = std::numeric_limits<double>::infinity();
};
struct Design {
    std::size_t n = 0, q = 0, nz = 0;
    std::vector<std::size_t> index; ///< n x nz: the basis functions not zero at each point
    std::vector<double> X;          ///< n x nz: their values
    std::vector<double> XtW;        ///< X^T W X, q x q
    std::vector<double> PtP;        ///< q x q
    double scale = 1;               ///< trace(X^T W X) / trace(P^T P): lambda is relative to it
};
Design design(const TensorBasis& tb, const std::vector<double>& x, const std::vector<double>& e) {
    Design D;
    D.n = e.size(), D.q = tb.size();
    const std::size_t q = D.q;
    D.XtW.assign(q * q, 0.0), D.PtP.assign(q * q, 0.0);
    std::vector<std::size_t> idx;
    std::vector<double> v, g;
    for (std::size_t i = 0; i < D.n; ++i) {
        tb.eval(&x[i * tb.d], idx, v, g);
        D.nz = v.size();
        D.index.insert(D.index.end(), idx.begin(), idx.end());
        D.X.insert(D.X.end(), v.begin(), v.end());
        const double w = 1 / (e[i] * e[i]);
        for (std::size_t j = 0; j < v.size(); ++j)
            for (std::size_t k = 0; k < v.size(); ++k)
                D.XtW[idx[j] * q + idx[k]] += w * v[j] * v[k];
    }
    std::size_t rows = 0;
    const auto P = tb.penalty(rows);
    // Each penalty row has three entries: accumulate P^T P row by row.
    for (std::size_t t = 0; t < P.size(); t += 3)
        for (std::size_t u = t; u < t + 3; ++u)
            for (std::size_t w = t; w < t + 3; ++w)
                D.PtP[static_cast<std::size_t>(P[u][1]) * q + static_cast<std::size_t>(P[w][1])] +=
                    P[u][2] * P[w][2];
    double tx = 0, tp = 0;
    for (std::size_t j = 0; j < q; ++j)
        tx += D.XtW[j * q + j], tp += D.PtP[j * q + j];
    D.scale = tp > 0 ? tx / tp : 1;
    return D;
}
Solved solve(const Design& D, const std::vector<double>& y, const std::vector<double>& e,
             double lambda) {
    const std::size_t n = D.n, q = D.q;
    gsl_matrix* M = gsl_matrix_alloc(q, q);
    gsl_vector *b = gsl_vector_calloc(q), *c = gsl_vector_alloc(q);
    for (std::size_t j = 0; j < q; ++j)
        for (std::size_t k = 0; k < q; ++k)
            gsl_matrix_set(M, j, k, D.XtW[j * q + k] + lambda * D.scale * D.PtP[j * q + k]);
    const std::size_t nz = D.nz;
    for (std::size_t i = 0; i < n; ++i) {
        const double w = y[i] / (e[i] * e[i]);
        for (std::size_t j = 0; j < nz; ++j)
            (*gsl_vector_ptr(b, D.index[i * nz + j])) += w * D.X[i * nz + j];
    }
    Solved s;
    gsl_error_handler_t* handler = gsl_set_error_handler_off();
    const int status = gsl_linalg_cholesky_decomp1(M);
    if (status == 0) gsl_linalg_cholesky_solve(M, b, c);
    if (status == 0) gsl_linalg_cholesky_invert(M);
    gsl_set_error_handler(handler);
    if (status == 0) {
        s.coef.resize(q), s.cov.resize(q * q);
        for (std::size_t j = 0; j < q; ++j) {
            s.coef[j] = gsl_vector_get(c, j);
            for (std::size_t k = 0; k < q; ++k)
                s.cov[j * q + k] = gsl_matrix_get(M, j, k);
        }
        for (std::size_t i = 0; i < n; ++i) {
            const double* xi = &D.X[i * nz];
            const std::size_t* ii = &D.index[i * nz];
            double fit = 0, h = 0;
            for (std::size_t j = 0; j < nz; ++j) {
                fit += xi[j] * s.coef[ii[j]];
                double row = 0;
                for (std::size_t k = 0; k < nz; ++k)
                    row += s.cov[ii[j] * q + ii[k]] * xi[k];
                h += xi[j] * row;
            }
            const double z = (y[i] - fit) / e[i];
            s.chi2 += z * z;
            s.edf += h / (e[i] * e[i]);
        }
        s.score = s.chi2 + 2 * s.edf;
    }
    gsl_matrix_free(M);
    gsl_vector_free(b), gsl_vector_free(c);
    return s;
}

// The smooth n-D fit: a P-spline with p_a coefficients on axis a (a few more than the bins,
// up to `max_p`), its roughness weight lambda chosen by the unbiased risk estimate over
// decades (or `fixed_lambda` > 0), then the value, gradient and error at `at` (m x d). Where
// no value constrains the coefficients (an empty corner), the penalty continues the fit
// smoothly. With `draw`, the coefficients are drawn from their covariance (widened by chi2 per
// residual degree of freedom) first.
NdFit smooth_nd(const std::vector<double>& x, const std::vector<double>& y,
                const std::vector<double>& e, const std::vector<double>& lo,
                const std::vector<double>& hi, const std::vector<std::size_t>& bins,
                const std::vector<double>& at, std::size_t max_p, std::mt19937_64* draw,
                double fixed_lambda = 0) {
    const std::size_t d = lo.size(), n = y.size();
    if (n < 8)
        throw InputError(
            fmt::format("{} values are too few for a smooth {}-D fit (8 at least)", n, d));
    std::vector<std::size_t> p(d);
    for (std::size_t a = 0; a < d; ++a)
        p[a] = std::clamp<std::size_t>(2 * bins[a] / 3 + 3, 4, max_p);
    TensorBasis tb(p, lo, hi);
    const Design D = design(tb, x, e);
    double lambda = fixed_lambda;
    Solved s;
    if (!(lambda > 0)) {
        double best = std::numeric_limits<double>::infinity();
        // Every second decade from 1e-6 to 1e6, then the decades either side of the best.
        int at_best = 0;
        auto trial = [&](int k) {
            Solved t = solve(D, y, e, std::pow(10.0, k));
            if (t.score < best) best = t.score, lambda = std::pow(10.0, k), s = t, at_best = k;
        };
        for (int k = -6; k <= 6; k += 2)
            trial(k);
        if (lambda > 0) {
            const int mid = at_best;
            if (mid > -6) trial(mid - 1);
            if (mid < 6) trial(mid + 1);
        }
        if (!(lambda > 0))
            throw InputError(fmt::format("the smooth {}-D fit of {} values has no solution at any "
                                         "roughness weight",
                                         d, n));
    } else {
        s = solve(D, y, e, lambda);
        if (s.coef.empty())
            throw InputError(fmt::format("the smooth {}-D fit of {} values has no solution", d, n));
    }
    const std::size_t q = tb.size();
    NdFit out;
    out.per_axis = p, out.lambda = lambda, out.edf = s.edf;
    const double dof = static_cast<double>(n) - s.edf;
    out.chi2_per_dof = dof > 0.5 ? s.chi2 / dof : std::numeric_limits<double>::quiet_NaN();
    const double inflate = dof > 0.5 ? std::max(1.0, s.chi2 / dof) : 1.0;
    if (draw) draw_coefficients(s.cov, inflate, s.coef, *draw);
    const std::size_t m = at.size() / d;
    out.value.resize(m), out.error.resize(m), out.grad.assign(m * d, 0.0);
    std::vector<std::size_t> idx;
    std::vector<double> v, g;
    for (std::size_t i = 0; i < m; ++i) {
        tb.eval(&at[i * d], idx, v, g);
        double val = 0, var = 0;
        for (std::size_t j = 0; j < v.size(); ++j) {
            val += v[j] * s.coef[idx[j]];
            for (std::size_t a = 0; a < d; ++a)
                out.grad[i * d + a] += g[j * d + a] * s.coef[idx[j]];
            for (std::size_t k = 0; k < v.size(); ++k)
                var += v[j] * s.cov[idx[j] * q + idx[k]] * v[k];
        }
        out.value[i] = val;
        out.error[i] = std::sqrt(std::max(0.0, var * inflate));
    }
    return out;
}

// "p a, b (lambda L)" for the info lines.
std::string describe(const NdFit& f) {
    return fmt::format("{} coefficients per axis, roughness weight {:.0e} by the unbiased "
                       "risk estimate, {:.1f} effective parameters, chi2/dof {:.2g}",
                       fmt::join(f.per_axis, " x "), f.lambda, f.edf, f.chi2_per_dof);
}

// The grid of a dense n-D histogram: the sorted distinct centres per axis, equally spaced.
struct BinGrid {
    std::size_t d = 0;
    std::vector<std::vector<double>> centres;
    std::vector<double> width, lo, hi;
    // The flat index (row-major) of row i of the histogram.
    std::vector<std::size_t> index;
};

BinGrid bin_grid(const results::Result& h, std::size_t d) {
    BinGrid g;
    g.d = d;
    const std::size_t rows = h.rows();
    for (std::size_t a = 0; a < d; ++a) {
        std::vector<double> c(h.columns[a].second);
        std::sort(c.begin(), c.end());
        c.erase(std::unique(c.begin(), c.end(),
                            [&](double u, double v) {
                                return std::abs(u - v) <= 1e-9 * (std::abs(u) + std::abs(v) + 1);
                            }),
                c.end());
        if (c.size() < 2)
            throw InputError(
                fmt::format("the histogram's axis {} has one bin: no model", h.columns[a].first));
        const double w = (c.back() - c.front()) / static_cast<double>(c.size() - 1);
        for (std::size_t k = 1; k < c.size(); ++k)
            if (std::abs(c[k] - c[k - 1] - w) > 1e-6 * w)
                throw InputError(fmt::format("the histogram's bins along {} are not equally "
                                             "spaced (a sparse histogram with empty bins left "
                                             "out?): the n-D model needs a dense one",
                                             h.columns[a].first));
        g.width.push_back(w);
        g.lo.push_back(c.front() - w / 2), g.hi.push_back(c.back() + w / 2);
        g.centres.push_back(std::move(c));
    }
    g.index.resize(rows);
    for (std::size_t i = 0; i < rows; ++i) {
        std::size_t k = 0;
        for (std::size_t a = 0; a < d; ++a) {
            const double u = (h.columns[a].second[i] - g.centres[a].front()) / g.width[a];
            k = k * g.centres[a].size() + static_cast<std::size_t>(std::lround(u));
        }
        g.index[i] = k;
    }
    return g;
}

// The number of distinct centres on each of the first d columns of a binned result.
std::vector<std::size_t> distinct(const results::Result& r, std::size_t d) {
    std::vector<std::size_t> out;
    for (std::size_t a = 0; a < d; ++a) {
        std::vector<double> c(r.columns[a].second);
        std::sort(c.begin(), c.end());
        out.push_back(static_cast<std::size_t>(
            std::unique(c.begin(), c.end(),
                        [](double u, double v) {
                            return std::abs(u - v) <= 1e-9 * (std::abs(u) + std::abs(v) + 1);
                        }) -
            c.begin()));
    }
    return out;
}

// The per-row flags of a result, or none.
const std::vector<std::string>& flags_of(const results::Result& r) {
    static const std::vector<std::string> none;
    for (const auto& [n, v] : r.labels)
        if (n == "flag" && v.size() == r.rows()) return v;
    return none;
}

} // namespace

results::Result fit_model_nd(const std::vector<results::Result>& results, const ModelOptions& o,
                             const results::Result& hist) {
    const std::size_t d = results::coordinate_columns(hist);
    if (d < 2 || d > 3)
        throw InputError(fmt::format("a {}-D histogram: the model is 1-D to 3-D", d));
    for (const auto& [k, v] : hist.info)
        if (k == "binning" && v.find("sparse") != std::string::npos)
            throw InputError("the histogram is sparse: the n-D model needs a dense one (cg omega "
                             "with --bins on 2 or 3 axes)");
    std::vector<std::string> comp;
    for (std::size_t a = 0; a < d; ++a)
        comp.push_back(hist.columns[a].first);
    const BinGrid g = bin_grid(hist, d);
    std::size_t bins = 1;
    for (const auto& c : g.centres)
        bins *= c.size();
    const auto& rho = hist.column("density");
    const auto& rho_e = hist.column("density_error");
    std::vector<unsigned char> filled(bins, 0);
    std::vector<double> fx, fy, fe;
    for (std::size_t i = 0; i < hist.rows(); ++i)
        if (rho[i] > 0 && rho_e[i] > 0 && std::isfinite(rho_e[i])) {
            filled[g.index[i]] = 1;
            for (std::size_t a = 0; a < d; ++a)
                fx.push_back(hist.columns[a].second[i]);
            fy.push_back(-std::log(rho[i])), fe.push_back(rho_e[i] / rho[i]);
        }
    const std::size_t nf = fy.size();
    if (nf < 20)
        throw InputError(fmt::format("the histogram has {} filled bins with errors: too few for "
                                     "a {}-D model",
                                     nf, d));

    // The nodes: r per bin along each axis, so that every cell lies in one bin.
    std::vector<std::size_t> nodes(d);
    std::size_t total = 1;
    for (std::size_t a = 0; a < d; ++a) {
        const std::size_t nb = g.centres[a].size();
        const std::size_t want = o.nodes_per_axis ? o.nodes_per_axis : (d == 2 ? 121 : 41);
        const std::size_t r = std::max<std::size_t>(1, (want - 1 + nb - 1) / nb);
        nodes[a] = r * nb + 1;
        total *= nodes[a];
    }
    std::vector<double> at(total * d);
    for (std::size_t k = 0; k < total; ++k) {
        std::size_t rest = k;
        for (std::size_t a = d; a-- > 0;) {
            const std::size_t i = rest % nodes[a];
            rest /= nodes[a];
            at[k * d + a] = g.lo[a] + (g.hi[a] - g.lo[a]) * static_cast<double>(i) /
                                          static_cast<double>(nodes[a] - 1);
        }
    }
    // The domain, per node: the cell whose lowest corner it is lies in a filled bin (the last
    // node on an axis takes the last cell's).
    std::vector<double> domain(total);
    for (std::size_t k = 0; k < total; ++k) {
        std::size_t rest = k, bin = 0, stride = 1;
        for (std::size_t a = d; a-- > 0;) {
            const std::size_t i = rest % nodes[a];
            rest /= nodes[a];
            const std::size_t cells = nodes[a] - 1, nb = g.centres[a].size();
            const std::size_t b = std::min(i, cells - 1) * nb / cells;
            bin += b * stride;
            stride *= nb;
        }
        domain[k] = filled[bin];
    }

    std::mt19937_64 rng(o.draw);
    std::mt19937_64* draw = o.draw ? &rng : nullptr;
    // D and v vary slowly and come on coarser bins: fewer coefficients (a 3-D fit's cost grows
    // as their number cubed).
    const std::size_t max_p = d == 2 ? 22 : 10, max_p_Dv = d == 2 ? 14 : 6;
    // F: as in 1-D, each value shifted so that the spline's own bin averages of exp(-F) are the
    // histogram's (with 6 or 4 sub-points per axis and bin), the number of coefficients chosen
    // once by cross-validation.
    const std::size_t sub = d == 2 ? 6 : 4;
    std::size_t per_bin = 1;
    for (std::size_t a = 0; a < d; ++a)
        per_bin *= sub;
    std::vector<double> fine;
    for (std::size_t i = 0; i < nf; ++i)
        for (std::size_t s = 0; s < per_bin; ++s) {
            std::size_t rest = s;
            std::vector<double> pt(d);
            for (std::size_t a = d; a-- > 0;) {
                const std::size_t j = rest % sub;
                rest /= sub;
                pt[a] = fx[i * d + a] - g.width[a] / 2 +
                        g.width[a] * (static_cast<double>(j) + 0.5) / static_cast<double>(sub);
            }
            fine.insert(fine.end(), pt.begin(), pt.end());
        }
    std::vector<double> fit_y(fy);
    double largest_shift = 0;
    double lambda_F = 0;
    std::vector<std::size_t> nbins;
    for (const auto& c : g.centres)
        nbins.push_back(c.size());
    for (int it = 0; it < 5; ++it) {
        std::vector<double> pts(fx);
        pts.insert(pts.end(), fine.begin(), fine.end());
        const NdFit trial =
            smooth_nd(fx, fit_y, fe, g.lo, g.hi, nbins, pts, max_p, nullptr, lambda_F);
        lambda_F = trial.lambda;
        double change = 0;
        largest_shift = 0;
        for (std::size_t i = 0; i < nf; ++i) {
            double avg = 0;
            for (std::size_t s = 0; s < per_bin; ++s)
                avg += std::exp(-(trial.value[nf + i * per_bin + s] - trial.value[i]));
            const double shift = std::log(avg / static_cast<double>(per_bin));
            change = std::max(change, std::abs(fy[i] + shift - fit_y[i]));
            largest_shift = std::max(largest_shift, std::abs(shift));
            fit_y[i] = fy[i] + shift;
        }
        if (change < 1e-3) break;
    }
    const NdFit F = smooth_nd(fx, fit_y, fe, g.lo, g.hi, nbins, at, max_p, draw, lambda_F);
    double fmin = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < total; ++k)
        if (domain[k] != 0) fmin = std::min(fmin, F.value[k]);

    results::Result m;
    m.kind = "fokker-planck-model-nd";
    m.variable = hist.variable;
    for (std::size_t a = 0; a < d; ++a) {
        std::vector<double> c(total);
        for (std::size_t k = 0; k < total; ++k)
            c[k] = at[k * d + a];
        m.add_column(comp[a], c);
    }
    {
        std::vector<double> Fv(F.value);
        for (auto& v : Fv)
            v -= fmin;
        m.add_column("F", Fv);
        m.add_column("F_error", F.error);
        for (std::size_t a = 0; a < d; ++a) {
            std::vector<double> c(total);
            for (std::size_t k = 0; k < total; ++k)
                c[k] = F.grad[k * d + a];
            m.add_column("dF_" + comp[a], c);
        }
    }

    // D(x): the Kramers-Moyal tensor D2_ab of the same variable.
    const results::Result* km = nullptr;
    std::size_t kms = 0;
    for (const auto& r : results)
        if (r.kind == "kramers-moyal" && results::coordinate_columns(r) == d) {
            if (!km) km = &r;
            ++kms;
        }
    if (kms > 1)
        throw InputError(fmt::format("the results hold {} Kramers-Moyal results of a {}-D "
                                     "variable: give the model one",
                                     kms, d));
    if (o.diffusion != "auto" && o.diffusion != "kramers-moyal")
        throw InputError(fmt::format("the {}-D model takes D from Kramers-Moyal (cg km on the "
                                     "same {} components); --diffusion {} is for 1-D",
                                     d, d, o.diffusion));
    if (!km)
        throw InputError(fmt::format("the results hold no Kramers-Moyal result of a {}-D "
                                     "variable (cg km with the same components): the {}-D "
                                     "model's D(x) comes from it",
                                     d, d));
    auto dname = [&](std::size_t a, std::size_t b) {
        return "D2_" + comp[std::min(a, b)] + comp[std::max(a, b)];
    };
    for (std::size_t a = 0; a < d; ++a)
        for (std::size_t b = a; b < d; ++b)
            if (!km->has_column(dname(a, b)) || !km->has_column(dname(a, b) + "_error"))
                throw InputError(fmt::format("the Kramers-Moyal result has no {} (its components "
                                             "must be the histogram's: {})",
                                             dname(a, b), fmt::join(comp, ", ")));
    // The bins a smooth D(x) takes: every diagonal value usable (results::row_use: a flag with
    // a value, above 0, an error below it), the off-diagonal ones finite with errors. The ones
    // left out are counted by why. A constant D averages more: every bin whose extrapolation
    // exists (also negative-D2 and undetermined ones: leaving out the low side of noisy values
    // would bias the mean up), each value weighted by its error.
    const auto& kflags = flags_of(*km);
    auto has_value = [&](std::size_t i) {
        const std::string f = i < kflags.size() ? kflags[i] : "ok";
        return f == "ok" || f == "lag-nonlinear" || f == "large-extrapolation" ||
               f == "few-error-blocks" || f == "negative-D2";
    };
    std::vector<std::size_t> use, use_mean;
    std::map<std::string, std::size_t> left_by_flag;
    for (std::size_t i = 0; i < km->rows(); ++i) {
        std::string why;
        bool finite = true;
        for (std::size_t a = 0; a < d; ++a)
            for (std::size_t b = a; b < d; ++b) {
                const double v = km->column(dname(a, b))[i];
                const double e = km->column(dname(a, b) + "_error")[i];
                finite = finite && std::isfinite(v) && std::isfinite(e) && e > 0;
            }
        if (has_value(i) && finite) use_mean.push_back(i);
        for (std::size_t a = 0; a < d && why.empty(); ++a) {
            const auto u = results::row_use(*km, dname(a, a), "flag", i);
            if (u == results::RowUse::undetermined)
                why = fmt::format("{} with an error above it", dname(a, a));
            else if (u != results::RowUse::usable)
                why = i < kflags.size() && kflags[i] != "ok"
                          ? kflags[i]
                          : fmt::format("{} not above 0 or without an error (a component that "
                                        "does not move?)",
                                        dname(a, a));
        }
        if (why.empty() && !finite) why = "an off-diagonal value without an error";
        if (why.empty())
            use.push_back(i);
        else
            ++left_by_flag[why];
    }
    if (use.empty() && !(o.constant_diffusion && !use_mean.empty())) {
        std::string why;
        for (const auto& [f, c] : left_by_flag)
            why += fmt::format("{}{} {}", why.empty() ? "" : ", ", c, f);
        throw InputError(fmt::format("no bin of the Kramers-Moyal result has a D the model can "
                                     "use ({})",
                                     why));
    }
    if (use.empty()) use = use_mean;
    std::vector<double> dx;
    for (std::size_t i : use)
        for (std::size_t a = 0; a < d; ++a)
            dx.push_back(km->columns[a].second[i]);
    std::vector<double> dlo(d), dhi(d);
    for (std::size_t a = 0; a < d; ++a) {
        dlo[a] = std::numeric_limits<double>::infinity(), dhi[a] = -dlo[a];
        for (std::size_t j = 0; j < use.size(); ++j)
            dlo[a] = std::min(dlo[a], dx[j * d + a]), dhi[a] = std::max(dhi[a], dx[j * d + a]);
    }
    std::size_t min_pts = 2;
    for (std::size_t a = 0; a < d; ++a)
        min_pts *= 4;
    bool spread = true;
    for (std::size_t a = 0; a < d; ++a)
        spread = spread && dhi[a] > dlo[a];
    const bool constant = o.constant_diffusion || use.size() < min_pts || !spread;
    // Per node: D (d x d), its errors (upper triangle), and div D.
    std::vector<double> Dn(total * d * d, 0.0), De(total * d * d, 0.0), divD(total * d, 0.0);
    std::string d_how;
    std::vector<std::string> d_fits;
    for (std::size_t a = 0; a < d; ++a)
        for (std::size_t b = a; b < d; ++b) {
            if (constant) {
                // The mean of the values over use_mean weighted by the bins' sample counts: the
                // D of all the displacements pooled. (Weights 1/error^2 would favour the bins
                // whose noise came out low, as errors scale with the values: 25 % low on a D
                // that varies threefold.) Without counts, 1/error^2.
                const bool counts = km->has_column("count");
                double sw = 0, swv = 0, se2 = 0;
                for (std::size_t i : use_mean) {
                    const double v = km->column(dname(a, b))[i];
                    const double ev = km->column(dname(a, b) + "_error")[i];
                    const double w = counts ? km->column("count")[i] : 1 / (ev * ev);
                    sw += w, swv += w * v, se2 += w * w * ev * ev;
                }
                double c = swv / sw;
                const double ce = std::sqrt(se2) / sw;
                if (draw) c += std::normal_distribution<double>(0, ce)(rng);
                if (a == b && !(c > 0))
                    throw InputError(fmt::format("the mean {} over {} bins is {:.3g}: not above "
                                                 "0, no D",
                                                 dname(a, b), use_mean.size(), c));
                for (std::size_t k = 0; k < total; ++k) {
                    Dn[(k * d + a) * d + b] = Dn[(k * d + b) * d + a] = c;
                    De[(k * d + a) * d + b] = De[(k * d + b) * d + a] = ce;
                }
                continue;
            }
            std::vector<double> y, e;
            for (std::size_t i : use) {
                const double v = km->column(dname(a, b))[i],
                             ev = km->column(dname(a, b) + "_error")[i];
                // The diagonal as ln D (positive); the off-diagonal as it is.
                y.push_back(a == b ? std::log(v) : v), e.push_back(a == b ? ev / v : ev);
            }
            const NdFit s = smooth_nd(dx, y, e, dlo, dhi, distinct(*km, d), at, max_p_Dv, draw);
            d_fits.push_back(fmt::format("{}: {}", dname(a, b), describe(s)));
            for (std::size_t k = 0; k < total; ++k) {
                const double val = a == b ? std::exp(s.value[k]) : s.value[k];
                Dn[(k * d + a) * d + b] = Dn[(k * d + b) * d + a] = val;
                De[(k * d + a) * d + b] = De[(k * d + b) * d + a] =
                    a == b ? val * s.error[k] : s.error[k];
                // (div D)_a += dD_ab/dx_b, and (div D)_b += dD_ab/dx_a off the diagonal.
                const double gb = s.grad[k * d + b] * (a == b ? val : 1.0);
                divD[k * d + a] += gb;
                if (a != b) divD[k * d + b] += s.grad[k * d + a];
            }
        }
    // A tensor that is not positive definite (noisy off-diagonal values) has its off-diagonal
    // part shrunk until it is.
    std::size_t shrunk = 0;
    for (std::size_t k = 0; k < total; ++k) {
        double* t = &Dn[k * d * d];
        auto pd = [&]() {
            // With a margin, so that the simulator's Cholesky factor exists.
            const double tiny = 1e-9 * t[0] * t[d + 1] * (d == 3 ? t[8] : 1.0);
            if (d == 2) return t[0] > 0 && t[3] > 0 && t[0] * t[3] - t[1] * t[2] > tiny;
            const double m1 = t[0], m2 = t[0] * t[4] - t[1] * t[3];
            const double m3 = t[0] * (t[4] * t[8] - t[5] * t[7]) -
                              t[1] * (t[3] * t[8] - t[5] * t[6]) +
                              t[2] * (t[3] * t[7] - t[4] * t[6]);
            return m1 > 0 && m2 > 0 && m3 > tiny;
        };
        if (pd()) continue;
        ++shrunk;
        for (int it = 0; it < 60 && !pd(); ++it)
            for (std::size_t a = 0; a < d; ++a)
                for (std::size_t b = 0; b < d; ++b)
                    if (a != b) t[a * d + b] *= 0.9;
        if (!pd()) // an off-diagonal part hundreds of times the diagonal: dropped
            for (std::size_t a = 0; a < d; ++a)
                for (std::size_t b = 0; b < d; ++b)
                    if (a != b) t[a * d + b] = 0;
    }
    for (std::size_t a = 0; a < d; ++a)
        for (std::size_t b = a; b < d; ++b) {
            std::vector<double> c(total), ce(total);
            for (std::size_t k = 0; k < total; ++k)
                c[k] = Dn[(k * d + a) * d + b], ce[k] = De[(k * d + a) * d + b];
            m.add_column("D_" + comp[a] + comp[b], c);
            m.add_column("D_" + comp[a] + comp[b] + "_error", ce);
        }
    for (std::size_t a = 0; a < d; ++a) {
        std::vector<double> c(total);
        for (std::size_t k = 0; k < total; ++k)
            c[k] = divD[k * d + a];
        m.add_column("divD_" + comp[a], c);
    }
    if (constant) {
        d_how = fmt::format("constant: the mean of the values of {} bins weighted by their "
                            "samples (every bin with an extrapolated value, negative ones too){}",
                            use_mean.size(),
                            o.constant_diffusion ? " (--constant-diffusion)"
                                                 : fmt::format(" (fewer than {} values across "
                                                               "the range for a smooth fit)",
                                                               min_pts));
        if (!o.constant_diffusion)
            m.warnings.push_back(fmt::format("only {} bins of D(x): the model takes one "
                                             "constant D tensor, the weighted mean of {} bins",
                                             use.size(), use_mean.size()));
    } else {
        d_how = fmt::format("ln D_aa and D_ab by tensor cubic P-splines, held at the edge "
                            "values beyond the bins with values; {}",
                            fmt::join(d_fits, "; "));
    }
    if (shrunk)
        m.warnings.push_back(fmt::format("D was not positive definite at {} of {} nodes: its "
                                         "off-diagonal part was shrunk there until it was",
                                         shrunk, total));
    std::string left;
    for (const auto& [f, c] : left_by_flag)
        left += fmt::format("{}{} {}", left.empty() ? "" : ", ", c, f);
    const std::size_t n_used = constant ? use_mean.size() : use.size();
    m.info.emplace_back("D_from",
                        fmt::format("kramers-moyal D2 tensor at {} bins; {} left out{}", n_used,
                                    km->rows() - n_used, left.empty() ? "" : " (" + left + ")"));
    m.info.emplace_back("D_fit", d_how);

    // The drift v(x) of cg drift, where it is not zero within its errors.
    const results::Result* dr = nullptr;
    std::size_t drs = 0;
    for (const auto& r : results)
        if (r.kind == "drift" && results::coordinate_columns(r) == d) {
            if (!dr) dr = &r;
            ++drs;
        }
    if (drs > 1)
        throw InputError(fmt::format("the results hold {} drift results of a {}-D variable: give "
                                     "the model one",
                                     drs, d));
    std::string v_how = "none: no drift result given (v = 0)";
    bool with_v = false;
    if (dr) {
        double chi2 = 0;
        std::size_t dof = 0;
        std::vector<std::size_t> rows;
        const auto& fl = flags_of(*dr);
        for (std::size_t i = 0; i < dr->rows(); ++i) {
            bool ok = fl.empty() || fl[i] == "ok";
            for (std::size_t a = 0; a < d && ok; ++a) {
                const std::string c = "drift_" + comp[a];
                if (!dr->has_column(c))
                    throw InputError(fmt::format("the drift result has no {} (its components "
                                                 "must be the histogram's)",
                                                 c));
                const double e = dr->column(c + "_error")[i];
                ok = e > 0 && std::isfinite(e) && std::isfinite(dr->column(c)[i]);
            }
            if (!ok) continue;
            rows.push_back(i);
            for (std::size_t a = 0; a < d; ++a) {
                const double z = dr->column("drift_" + comp[a])[i] /
                                 dr->column("drift_" + comp[a] + "_error")[i];
                chi2 += z * z, ++dof;
            }
        }
        const double lim = static_cast<double>(dof) + 4 * std::sqrt(2.0 * static_cast<double>(dof));
        // Positions and distances are even under time reversal: in equilibrium their drift is
        // zero, and one that does not look it (errors too small in sparsely visited bins, or a
        // run out of equilibrium) is not put into the model.
        bool even = false;
        for (const auto& [k, v] : dr->info)
            even = even || k == "zero_drift_check";
        if (dof == 0) {
            v_how = "none: the drift result has no bin with an error bar (v = 0)";
        } else if (even) {
            v_how = fmt::format("left out: X is even under time reversal, so its drift is zero in "
                                "equilibrium (chi2 {:.1f} for {} values against zero)",
                                chi2, dof);
            if (chi2 > lim)
                m.warnings.push_back(fmt::format(
                    "the drift of this even variable is not zero within its errors (chi2 {:.1f} "
                    "for {} values): left out of the model, as equilibrium requires; its errors "
                    "may be too small where few replicas visit, or the run is not in equilibrium",
                    chi2, dof));
        } else if (chi2 <= lim) {
            v_how = fmt::format("left out: the drift is zero within its errors (chi2 {:.1f} for "
                                "{} values)",
                                chi2, dof);
        } else {
            with_v = true;
            std::vector<double> vx;
            for (std::size_t i : rows)
                for (std::size_t a = 0; a < d; ++a)
                    vx.push_back(dr->columns[a].second[i]);
            std::vector<double> vlo(d), vhi(d);
            for (std::size_t a = 0; a < d; ++a) {
                vlo[a] = std::numeric_limits<double>::infinity(), vhi[a] = -vlo[a];
                for (std::size_t j = 0; j < rows.size(); ++j)
                    vlo[a] = std::min(vlo[a], vx[j * d + a]),
                    vhi[a] = std::max(vhi[a], vx[j * d + a]);
                if (!(vhi[a] > vlo[a]))
                    throw InputError("the drift result's bins do not span the variable's axes");
            }
            std::vector<std::string> pv;
            for (std::size_t a = 0; a < d; ++a) {
                std::vector<double> y, e;
                for (std::size_t i : rows)
                    y.push_back(dr->column("drift_" + comp[a])[i]),
                        e.push_back(dr->column("drift_" + comp[a] + "_error")[i]);
                const NdFit s = smooth_nd(vx, y, e, vlo, vhi, distinct(*dr, d), at, max_p_Dv, draw);
                pv.push_back(fmt::format("v_{}: {}", comp[a], describe(s)));
                m.add_column("v_" + comp[a], s.value);
                m.add_column("v_" + comp[a] + "_error", s.error);
            }
            v_how = fmt::format("cg drift, not zero (chi2 {:.1f} for {} values): tensor cubic "
                                "P-splines ({}); the stationary density stays exp(-F) only "
                                "where div(exp(-F) v) = 0",
                                chi2, dof, fmt::join(pv, "; "));
        }
    }
    m.add_column("domain", domain);
    for (std::size_t a = 0; a < d; ++a)
        m.scalars.emplace_back("nodes_" + comp[a], static_cast<double>(nodes[a]));
    m.info.emplace_back(
        "F_from", fmt::format("{}: -ln density of {} filled bins of {}", hist.kind, nf, bins));
    m.info.emplace_back("F_fit", fmt::format("tensor cubic P-spline ({}), through the values "
                                             "whose bin averages are the histogram's (the "
                                             "largest shift {:.2g}); F in kT, its minimum in "
                                             "the domain 0",
                                             describe(F), largest_shift));
    m.info.emplace_back("v_from", v_how);
    m.info.emplace_back("domain", fmt::format("the {} filled bins of {}: a step out of them is "
                                              "refused",
                                              nf, bins));
    if (o.draw)
        m.info.emplace_back("drawn", fmt::format("seed {}: the coefficients of F, D{} drawn from "
                                                 "their covariance, one sample of the fit's "
                                                 "uncertainty",
                                                 o.draw, with_v ? " and v" : ""));
    m.info.emplace_back("equation", "dX = [v - D grad F + div D] dt + B dW, B B^T = 2 D (Ito; F "
                                    "in kT)");
    if (F.chi2_per_dof > 3)
        m.warnings.push_back(fmt::format("F's fit leaves chi2/dof = {:.2g}: the histogram's "
                                         "errors may be too small, or F too rough for the bins",
                                         F.chi2_per_dof));
    return m;
}

sim::FokkerPlanckGridModel to_sde_grid_model(const results::Result& r) {
    if (r.kind != "fokker-planck-model-nd")
        throw InputError(
            fmt::format("a {} result is not an n-D model (cg model writes one)", r.kind));
    const std::size_t d = results::coordinate_columns(r);
    if (d < 2 || d > 3) throw InputError(fmt::format("the model has {} axes: 2 or 3", d));
    sim::FokkerPlanckGridModel m;
    std::vector<std::string> comp;
    for (std::size_t a = 0; a < d; ++a) {
        comp.push_back(r.columns[a].first);
        double n = nan;
        for (const auto& [k, v] : r.scalars)
            if (k == "nodes_" + comp[a]) n = v;
        if (!(n >= 2)) throw InputError(fmt::format("the model has no nodes_{}", comp[a]));
        m.nodes.push_back(static_cast<std::size_t>(n));
        const auto& c = r.columns[a].second;
        m.lo.push_back(*std::min_element(c.begin(), c.end()));
        m.hi.push_back(*std::max_element(c.begin(), c.end()));
    }
    const std::size_t total = m.size();
    if (r.rows() != total)
        throw InputError(
            fmt::format("the model has {} rows for a grid of {} nodes", r.rows(), total));
    m.F = r.column("F");
    m.gradF.resize(total * d), m.divD.resize(total * d), m.D.resize(total * d * d);
    const bool with_v = r.has_column("v_" + comp[0]);
    if (with_v) m.v.resize(total * d);
    for (std::size_t a = 0; a < d; ++a) {
        const auto& g = r.column("dF_" + comp[a]);
        const auto& dv = r.column("divD_" + comp[a]);
        for (std::size_t k = 0; k < total; ++k)
            m.gradF[k * d + a] = g[k], m.divD[k * d + a] = dv[k];
        if (with_v) {
            const auto& v = r.column("v_" + comp[a]);
            for (std::size_t k = 0; k < total; ++k)
                m.v[k * d + a] = v[k];
        }
        for (std::size_t b = a; b < d; ++b) {
            const auto& t = r.column("D_" + comp[a] + comp[b]);
            for (std::size_t k = 0; k < total; ++k)
                m.D[(k * d + a) * d + b] = m.D[(k * d + b) * d + a] = t[k];
        }
    }
    // The domain per cell from the node that is its lowest corner.
    const auto& dom = r.column("domain");
    std::size_t cells = 1;
    for (auto n : m.nodes)
        cells *= n - 1;
    m.domain.assign(cells, 0);
    for (std::size_t c = 0; c < cells; ++c) {
        std::size_t rest = c, node = 0, stride = 1;
        for (std::size_t a = d; a-- > 0;) {
            const std::size_t i = rest % (m.nodes[a] - 1);
            rest /= m.nodes[a] - 1;
            node += i * stride;
            stride *= m.nodes[a];
        }
        m.domain[c] = dom[node] != 0;
    }
    m.validate();
    return m;
}

} // namespace cg::model
