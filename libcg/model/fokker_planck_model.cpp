#include "model/fokker_planck_model.hpp"

#include "core/error.hpp"
#include "results/plot.hpp"

#include <fmt/format.h>
#include <gsl/gsl_bspline.h>
#include <gsl/gsl_linalg.h>
#include <gsl/gsl_multifit.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>

namespace cg::model {

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

struct Gsl {
    gsl_bspline_workspace* bw = nullptr;
    gsl_matrix *X = nullptr, *cov = nullptr, *dB = nullptr;
    gsl_vector *y = nullptr, *w = nullptr, *c = nullptr, *B = nullptr;
    gsl_multifit_linear_workspace* lw = nullptr;
    Gsl(std::size_t n, std::size_t p, double lo, double hi) {
        bw = gsl_bspline_alloc(4, p - 2);
        gsl_bspline_knots_uniform(lo, hi, bw);
        X = gsl_matrix_alloc(n, p), cov = gsl_matrix_alloc(p, p), dB = gsl_matrix_alloc(p, 2);
        y = gsl_vector_alloc(n), w = gsl_vector_alloc(n), c = gsl_vector_alloc(p);
        B = gsl_vector_alloc(p);
        lw = gsl_multifit_linear_alloc(n, p);
    }
    ~Gsl() {
        gsl_bspline_free(bw);
        gsl_matrix_free(X), gsl_matrix_free(cov), gsl_matrix_free(dB);
        gsl_vector_free(y), gsl_vector_free(w), gsl_vector_free(c), gsl_vector_free(B);
        gsl_multifit_linear_free(lw);
    }
    Gsl(const Gsl&) = delete;
    Gsl& operator=(const Gsl&) = delete;
};

// Weighted least squares with p coefficients; returns the leave-one-out CV error.
double fit_with(Gsl& g, const std::vector<double>& x, const std::vector<double>& y,
                const std::vector<double>& e, double& chi2) {
    const std::size_t n = x.size(), p = g.c->size;
    for (std::size_t i = 0; i < n; ++i) {
        gsl_bspline_eval(x[i], g.B, g.bw);
        for (std::size_t j = 0; j < p; ++j)
            gsl_matrix_set(g.X, i, j, gsl_vector_get(g.B, j));
        gsl_vector_set(g.y, i, y[i]);
        gsl_vector_set(g.w, i, 1 / (e[i] * e[i]));
    }
    gsl_multifit_wlinear(g.X, g.w, g.y, g.c, g.cov, &chi2, g.lw);
    double cv = 0;
    for (std::size_t i = 0; i < n; ++i) {
        double fit = 0, h = 0;
        for (std::size_t j = 0; j < p; ++j) {
            const double xj = gsl_matrix_get(g.X, i, j);
            fit += xj * gsl_vector_get(g.c, j);
            for (std::size_t k = 0; k < p; ++k)
                h += xj * gsl_matrix_get(g.cov, j, k) * gsl_matrix_get(g.X, i, k);
        }
        h *= gsl_vector_get(g.w, i);
        const double r = (y[i] - fit) / e[i] / std::max(1 - h, 1e-6);
        cv += r * r;
    }
    return cv;
}

} // namespace

void draw_coefficients(const std::vector<double>& cov, double inflate, std::vector<double>& coef,
                       std::mt19937_64& rng) {
    // c + L z with L L^T the widened covariance (a tiny ridge keeps a flat direction positive
    // definite).
    const std::size_t p = coef.size();
    gsl_matrix* L = gsl_matrix_alloc(p, p);
    double trace = 0;
    for (std::size_t j = 0; j < p; ++j)
        trace += cov[j * p + j];
    for (std::size_t j = 0; j < p; ++j)
        for (std::size_t k = 0; k < p; ++k)
            gsl_matrix_set(L, j, k,
                           cov[j * p + k] * inflate +
                               (j == k ? 1e-12 * trace / static_cast<double>(p) : 0.0));
    gsl_error_handler_t* handler = gsl_set_error_handler_off();
    const int status = gsl_linalg_cholesky_decomp1(L);
    gsl_set_error_handler(handler);
    std::normal_distribution<double> normal;
    std::vector<double> z(p);
    for (auto& v : z)
        v = normal(rng);
    if (status == 0)
        for (std::size_t j = 0; j < p; ++j)
            for (std::size_t k = 0; k <= j; ++k)
                coef[j] += gsl_matrix_get(L, j, k) * z[k];
    gsl_matrix_free(L);
    if (status != 0)
        throw Error("the fit's covariance is not positive definite: no model can be drawn");
}

SmoothFit smooth(const std::vector<double>& x0, const std::vector<double>& y0,
                 const std::vector<double>& e0, double lo, double hi, const std::vector<double>& at,
                 std::mt19937_64* draw) {
    std::vector<double> x, y, e;
    for (std::size_t i = 0; i < x0.size(); ++i)
        if (std::isfinite(x0[i]) && std::isfinite(y0[i]) && std::isfinite(e0[i]) && e0[i] > 0)
            x.push_back(x0[i]), y.push_back(y0[i]), e.push_back(e0[i]);
    const std::size_t n = x.size();
    if (n < 4)
        throw InputError(fmt::format("a smooth fit needs at least 4 points with errors ({} "
                                     "given)",
                                     n));
    std::size_t best = 0;
    double best_cv = std::numeric_limits<double>::infinity();
    for (std::size_t p = 4; p < n && p <= 30; ++p) {
        Gsl g(n, p, lo, hi);
        double chi2 = 0;
        const double cv = fit_with(g, x, y, e, chi2);
        if (std::isfinite(cv) && cv < best_cv) best_cv = cv, best = p;
    }
    if (!best) best = 4; // n == 4: interpolate
    Gsl g(n, std::min(best, n), lo, hi);
    double chi2 = 0;
    fit_with(g, x, y, e, chi2);
    const std::size_t p = g.c->size;
    SmoothFit out;
    out.coefficients = p;
    const double dof = static_cast<double>(n) - static_cast<double>(p);
    out.chi2_per_dof = dof > 0 ? chi2 / dof : nan;
    // Errors beyond what the points' own errors explain widen the band.
    const double inflate = dof > 0 ? std::max(1.0, chi2 / dof) : 1.0;
    std::vector<double> coef(p);
    for (std::size_t j = 0; j < p; ++j)
        coef[j] = gsl_vector_get(g.c, j);
    if (draw) {
        std::vector<double> cov(p * p);
        for (std::size_t j = 0; j < p; ++j)
            for (std::size_t k = 0; k < p; ++k)
                cov[j * p + k] = gsl_matrix_get(g.cov, j, k);
        draw_coefficients(cov, inflate, coef, *draw);
    }
    for (double a : at) {
        const double xa = std::clamp(a, lo, hi);
        gsl_bspline_deriv_eval(xa, 1, g.dB, g.bw);
        double v = 0, s = 0, var = 0;
        for (std::size_t j = 0; j < p; ++j) {
            v += gsl_matrix_get(g.dB, j, 0) * coef[j];
            s += gsl_matrix_get(g.dB, j, 1) * coef[j];
            for (std::size_t k = 0; k < p; ++k)
                var += gsl_matrix_get(g.dB, j, 0) * gsl_matrix_get(g.cov, j, k) *
                       gsl_matrix_get(g.dB, k, 0);
        }
        out.value.push_back(v);
        out.slope.push_back(s);
        out.error.push_back(std::sqrt(std::max(0.0, var * inflate)));
    }
    return out;
}

results::Result fit_model(const std::vector<results::Result>& results, const ModelOptions& o) {
    // One histogram makes the model: with several, which one is meant is the user's to say.
    const results::Result* hist = nullptr;
    std::size_t one_d = 0, n_d = 0;
    const results::Result* hist_nd = nullptr;
    for (const auto& r : results) {
        if (r.kind != "histogram") continue;
        const std::size_t dim = results::coordinate_columns(r);
        if (dim == 1 && !hist) hist = &r;
        one_d += dim == 1;
        if (dim >= 2 && dim <= 3) {
            if (!hist_nd) hist_nd = &r;
            ++n_d;
        }
    }
    if (one_d > 1 || (!hist && n_d > 1))
        throw InputError(fmt::format("the results hold {} histograms{}: give the model the files "
                                     "of one variable",
                                     hist ? one_d : n_d, hist ? " of a 1-D variable" : ""));
    if (!hist && hist_nd) return fit_model_nd(results, o, *hist_nd);
    if (!hist)
        throw InputError("the model needs a 1-D histogram, or a dense 2-D or 3-D one, among "
                         "the results (cg omega, or [histogram] in a scene)");
    const auto& hx = hist->columns.front().second;
    const auto& rho = hist->column("density");
    const auto& rho_e = hist->column("density_error");
    std::vector<double> fx, fy, fe;
    for (std::size_t i = 0; i < hx.size(); ++i)
        if (rho[i] > 0 && rho_e[i] > 0 && std::isfinite(rho_e[i]))
            fx.push_back(hx[i]), fy.push_back(-std::log(rho[i])), fe.push_back(rho_e[i] / rho[i]);
    if (fx.size() < 4)
        throw InputError("the histogram has fewer than 4 filled bins with errors: no model");
    const double w = hx.size() > 1 ? hx[1] - hx[0] : 1.0;
    const double lo = fx.front() - w / 2, hi = fx.back() + w / 2;
    if (o.nodes < 3) throw InputError("the model needs at least 3 nodes");
    std::vector<double> at(o.nodes);
    for (std::size_t k = 0; k < o.nodes; ++k)
        at[k] = lo + (hi - lo) * static_cast<double>(k) / static_cast<double>(o.nodes - 1);

    // D(x): the source asked for, or the first of Green-Kubo, propagator, Kramers-Moyal.
    const results::Result* src = nullptr;
    std::string column, flag_name = "flag";
    auto pick = [&](const std::string& kind) {
        for (const auto& r : results) {
            if (r.kind == "green-kubo-conditional" && kind == "green-kubo" &&
                r.has_column("D_value") && results::coordinate_columns(r) == 1) {
                src = &r, column = "D_value", flag_name = "D_flag";
                return true;
            }
            if (r.kind == "propagator" && kind == "propagator" && r.has_column("D")) {
                src = &r, column = "D";
                return true;
            }
            if (r.kind == "kramers-moyal" && kind == "kramers-moyal" &&
                results::coordinate_columns(r) == 1)
                for (const auto& [n, c] : r.columns)
                    if (n.rfind("D2_", 0) == 0 && n.find("_lag") == std::string::npos &&
                        n.find("_error") == std::string::npos) {
                        src = &r, column = n;
                        return true;
                    }
        }
        return false;
    };
    // How many values of the picked source the model can use.
    auto count_usable = [&]() {
        std::size_t k = 0;
        for (std::size_t i = 0; i < src->rows(); ++i)
            k += results::row_use(*src, column, flag_name, i) == results::RowUse::usable;
        return k;
    };
    if (o.diffusion == "auto") {
        // Green-Kubo, then Kramers-Moyal, then the propagator: the first with 4 usable values.
        const results::Result* first = nullptr;
        std::string first_column, first_flag;
        for (const char* k : {"green-kubo", "kramers-moyal", "propagator"}) {
            src = nullptr, flag_name = "flag";
            if (!pick(k)) continue;
            if (!first) first = src, first_column = column, first_flag = flag_name;
            if (count_usable() >= 4) break;
            src = nullptr;
        }
        if (!src && first) src = first, column = first_column, flag_name = first_flag;
    } else if (o.diffusion == "green-kubo" || o.diffusion == "propagator" ||
               o.diffusion == "kramers-moyal") {
        pick(o.diffusion);
    } else {
        throw InputError(fmt::format("the model's D from '{}': green-kubo, propagator, "
                                     "kramers-moyal or auto",
                                     o.diffusion));
    }
    if (!src)
        throw InputError(fmt::format(
            "the results hold no D(x) {}(a Green-Kubo D(x), a propagator or Kramers-Moyal "
            "result of a 1-D variable)",
            o.diffusion == "auto" ? "" : "from " + o.diffusion + " "));
    // The values a source claims: bins whose flag says the value is not one are left out.
    const auto& dx = src->columns.front().second;
    const auto& dv = src->column(column);
    const auto& de = src->column(column + "_error");
    const std::vector<std::string>* flags = nullptr;
    for (const auto& [n, rows] : src->labels)
        if (n == flag_name && rows.size() == dx.size()) flags = &rows;
    std::vector<double> lx, ly, le;
    std::size_t left_out = 0, biased = 0, undetermined = 0;
    std::map<std::string, std::size_t> used_flags;
    for (std::size_t i = 0; i < dx.size(); ++i) {
        const auto use = results::row_use(*src, column, flag_name, i);
        if (use != results::RowUse::usable) {
            ++left_out;
            biased += use == results::RowUse::biased;
            undetermined += use == results::RowUse::undetermined;
            continue;
        }
        ++used_flags[flags ? (*flags)[i] : "ok"];
        lx.push_back(dx[i]), ly.push_back(std::log(dv[i])), le.push_back(de[i] / dv[i]);
    }
    results::Result m;
    m.kind = "fokker-planck-model";
    m.variable = hist->variable;
    m.add_column(hist->columns.front().first, at);
    std::mt19937_64 rng(o.draw);
    std::mt19937_64* draw = o.draw ? &rng : nullptr;
    // A spline through -ln(bin average of the density) at the bin centres is not the F whose
    // bin averages are the histogram's: where F changes by kT within a bin (a wall) the two
    // differ, and the model put twice the MD's population into the wall bin of a distance in a
    // liquid (round trip (b)). So each value fitted is shifted by its bin's own difference
    // between the spline at the centre and -ln of the spline's bin average of exp(-F), a
    // correction of the shape alone (the smoothing's residuals are not fed back), repeated until
    // it settles.
    const std::size_t sub = 16;
    std::vector<double> fine;
    for (double c : fx)
        for (std::size_t k = 0; k < sub; ++k)
            fine.push_back(c - w / 2 +
                           w * (static_cast<double>(k) + 0.5) / static_cast<double>(sub));
    std::vector<double> fit_y(fy), centre_and_fine(fx);
    centre_and_fine.insert(centre_and_fine.end(), fine.begin(), fine.end());
    double largest_shift = 0;
    for (int it = 0; it < 6; ++it) {
        const SmoothFit trial = smooth(fx, fit_y, fe, lo, hi, centre_and_fine);
        double change = 0;
        largest_shift = 0;
        for (std::size_t i = 0; i < fx.size(); ++i) {
            // The bin average relative to the centre, exp(-(F - F(centre))), for range.
            double avg = 0;
            for (std::size_t k = 0; k < sub; ++k)
                avg += std::exp(-(trial.value[fx.size() + i * sub + k] - trial.value[i]));
            const double shift = std::log(avg / static_cast<double>(sub));
            change = std::max(change, std::abs(fy[i] + shift - fit_y[i]));
            largest_shift = std::max(largest_shift, std::abs(shift));
            fit_y[i] = fy[i] + shift;
        }
        if (change < 1e-3) break;
    }
    const SmoothFit F = smooth(fx, fit_y, fe, lo, hi, at, draw);
    const double fmin = *std::min_element(F.value.begin(), F.value.end());
    std::vector<double> Fv(F.value);
    for (auto& v : Fv)
        v -= fmin;
    m.add_column("F", Fv);
    m.add_column("F_error", F.error);
    m.add_column("dF", F.slope);
    std::vector<double> D(at.size()), De(at.size()), dD(at.size());
    std::string d_how;
    if (lx.size() >= 4) {
        // Fitted where there are values; beyond them held at the edge value.
        const double dlo = lx.front(), dhi = lx.back();
        const SmoothFit L = smooth(lx, ly, le, dlo, dhi, at, draw);
        for (std::size_t k = 0; k < at.size(); ++k) {
            const bool inside = at[k] >= dlo && at[k] <= dhi;
            D[k] = std::exp(L.value[k]);
            De[k] = D[k] * L.error[k];
            dD[k] = inside ? D[k] * L.slope[k] : 0.0;
        }
        d_how = fmt::format("ln D by a cubic B-spline, {} coefficients (leave-one-out "
                            "cross-validation), chi2/dof {:.2g}; constant beyond {:.4g} .. "
                            "{:.4g}",
                            L.coefficients, L.chi2_per_dof, dlo, dhi);
    } else if (!lx.empty()) {
        double sw = 0, swv = 0;
        for (std::size_t i = 0; i < lx.size(); ++i)
            sw += 1 / (le[i] * le[i]), swv += ly[i] / (le[i] * le[i]);
        double c = std::exp(swv / sw);
        if (draw) c *= std::exp(std::normal_distribution<double>(0, 1 / std::sqrt(sw))(rng));
        std::fill(D.begin(), D.end(), c);
        std::fill(De.begin(), De.end(), c / std::sqrt(sw));
        m.warnings.push_back(fmt::format("only {} values of D(x): the model takes one constant "
                                         "D, their weighted mean",
                                         lx.size()));
        d_how = "constant: the error-weighted mean of the values";
    } else {
        throw InputError(fmt::format(
            "{}: no bin of {} has a value the model can use{}{}", src->kind, column,
            biased ? fmt::format("; {} are plateau-problem bins whose plateau is biased", biased)
                   : "",
            undetermined
                ? fmt::format("; {} have an error above the value (not determined)", undetermined)
                : ""));
    }
    m.add_column("D", D);
    m.add_column("D_error", De);
    m.add_column("dD", dD);
    m.info.emplace_back("F_from", fmt::format("{}: -ln density of {} bins", hist->kind, fx.size()));
    m.info.emplace_back("F_fit", fmt::format("cubic B-spline, {} coefficients (leave-one-out "
                                             "cross-validation), chi2/dof {:.2g}, through the "
                                             "values whose bin averages are the histogram's "
                                             "(the largest shift from -ln density {:.2g}); F "
                                             "in kT, its minimum 0",
                                             F.coefficients, F.chi2_per_dof, largest_shift));
    std::string flags_used;
    for (const auto& [f, c] : used_flags)
        flags_used += fmt::format("{}{} {}", flags_used.empty() ? "" : ", ", c, f);
    m.info.emplace_back("D_from", fmt::format("{} {} at {} points ({}); {} left out by their "
                                              "flags or values{}{}",
                                              src->kind, column, lx.size(), flags_used, left_out,
                                              biased ? fmt::format(" ({} plateau-problem bins "
                                                                   "with no two-rate model: "
                                                                   "their plateau is biased)",
                                                                   biased)
                                                     : "",
                                              undetermined ? fmt::format(" ({} with an error "
                                                                         "above the value)",
                                                                         undetermined)
                                                           : ""));
    // D barely determined: the model's predictions carry that, which draws show.
    double worst = 0;
    for (double e : le)
        worst = std::max(worst, e);
    if (worst > 0.3)
        m.warnings.push_back(fmt::format(
            "some values of D have errors of up to {:.0f} % ({}): the model's D is barely "
            "determined there; draw models from the errors (--draw) to see what that does to "
            "its predictions",
            100 * worst, src->kind));
    m.info.emplace_back("D_fit", d_how);
    if (o.draw)
        m.info.emplace_back("drawn", fmt::format("seed {}: the coefficients of F and ln D drawn "
                                                 "from their covariance (widened by chi2/dof), "
                                                 "one sample of the fit's uncertainty",
                                                 o.draw));
    m.info.emplace_back("equation", "dX = [-D(X) F'(X) + D'(X)] dt + sqrt(2 D(X)) dW (Ito; F in "
                                    "kT)");
    if (F.chi2_per_dof > 3)
        m.warnings.push_back(fmt::format("F's fit leaves chi2/dof = {:.2g}: the histogram's "
                                         "errors may be too small, or F too rough for the bins",
                                         F.chi2_per_dof));
    return m;
}

sim::FokkerPlanckModel to_sde_model(const results::Result& r) {
    if (r.kind != "fokker-planck-model")
        throw InputError(fmt::format("a {} result is not a model (cg model writes one)", r.kind));
    sim::FokkerPlanckModel m;
    const auto& x = r.columns.front().second;
    if (x.size() < 3) throw InputError("the model has fewer than 3 nodes");
    m.lo = x.front(), m.hi = x.back();
    m.F = r.column("F"), m.dF = r.column("dF"), m.D = r.column("D"), m.dD = r.column("dD");
    m.validate();
    return m;
}

} // namespace cg::model
