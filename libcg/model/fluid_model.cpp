// The fluid's entropy fit: weighted linear least squares (Eigen) of 1/T and P/T on the
// derivatives of a polynomial s(e, rho); derived thermodynamics by differences of the fit.
#include "model/fluid_model.hpp"

#include "core/error.hpp"
#include "io/text_parse.hpp"

#include <Eigen/Dense>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <tuple>

namespace cg::model {

std::vector<StatePoint> read_state_points(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw InputError(path + ": cannot open the state points");
    std::string line;
    std::vector<std::string> names;
    std::vector<StatePoint> out;
    std::map<std::string, std::size_t> col;
    long number = 0;
    while (std::getline(in, line)) {
        ++number;
        const auto hash = line.find('#');
        if (hash != std::string::npos) line.erase(hash);
        std::vector<std::string> f;
        std::stringstream ss(line);
        for (std::string w; std::getline(ss, w, ',');)
            f.emplace_back(io::trim(w));
        if (f.empty() || (f.size() == 1 && f[0].empty())) continue;
        if (col.empty()) {
            for (std::size_t k = 0; k < f.size(); ++k)
                if (!col.emplace(f[k], k).second)
                    throw InputError(fmt::format("{}, line {}: the column '{}' appears twice", path,
                                                 number, f[k]));
            for (const char* need : {"rho", "T", "P", "e"})
                if (!col.count(need))
                    throw InputError(fmt::format("{}, line {}: the header needs the columns rho, "
                                                 "T, P and e (and may have T_error, P_error)",
                                                 path, number));
            names = f;
            continue;
        }
        if (f.size() != names.size())
            throw InputError(fmt::format("{}, line {}: {} fields for {} columns", path, number,
                                         f.size(), names.size()));
        auto get = [&](const char* name, double fallback) {
            auto it = col.find(name);
            if (it == col.end()) return fallback;
            double v = 0;
            if (!io::parse_number(std::string_view(f[it->second]), v) || !std::isfinite(v))
                throw InputError(fmt::format("{}, line {}: {} = '{}' is not a finite number", path,
                                             number, name, f[it->second]));
            return v;
        };
        StatePoint p{get("rho", 0), get("T", 0),       get("T_error", 0),
                     get("P", 0),   get("P_error", 0), get("e", 0)};
        for (const auto& [name, v, positive] :
             {std::tuple{"rho", p.rho, true}, std::tuple{"T", p.T, true},
              std::tuple{"T_error", p.T_error, false}, std::tuple{"P_error", p.P_error, false}})
            if (positive ? !(v > 0) : v < 0)
                throw InputError(fmt::format("{}, line {}: {} = {:g}: {}", path, number, name, v,
                                             positive ? "above 0" : "not negative"));
        out.push_back(p);
    }
    if (out.empty()) throw InputError(path + ": no state points");
    return out;
}

FluidModel::Derivatives FluidModel::at(double e, double rho) const {
    const double u = (e - e0) / se, w = (rho - r0) / sr;
    const std::size_t I = degree_e, J = degree_rho;
    std::vector<double> pu(I + 1, 1.0), pw(J + 1, 1.0);
    for (std::size_t i = 1; i <= I; ++i)
        pu[i] = pu[i - 1] * u;
    for (std::size_t j = 1; j <= J; ++j)
        pw[j] = pw[j - 1] * w;
    auto P = [](const std::vector<double>& p, std::size_t i, int d) {
        // d-th derivative of x^i at x, from the powers p
        if (d == 0) return p[i];
        if (d == 1) return i >= 1 ? static_cast<double>(i) * p[i - 1] : 0.0;
        return i >= 2 ? static_cast<double>(i * (i - 1)) * p[i - 2] : 0.0;
    };
    Derivatives d{0, 0, 0, 0, 0, 0};
    for (std::size_t i = 0; i <= I; ++i)
        for (std::size_t j = 0; j <= J; ++j) {
            const double k = c[i * (J + 1) + j];
            if (k == 0) continue;
            d.s += k * P(pu, i, 0) * P(pw, j, 0);
            d.se += k * P(pu, i, 1) * P(pw, j, 0) / se;
            d.sr += k * P(pu, i, 0) * P(pw, j, 1) / sr;
            d.see += k * P(pu, i, 2) * P(pw, j, 0) / (se * se);
            d.ser += k * P(pu, i, 1) * P(pw, j, 1) / (se * sr);
            d.srr += k * P(pu, i, 0) * P(pw, j, 2) / (sr * sr);
        }
    return d;
}

double FluidModel::pressure(double e, double rho) const {
    const auto d = at(e, rho);
    return -rho * rho * d.sr / d.se;
}

double FluidModel::energy(double T, double rho) const {
    // T(e) rises with e where the fit is stable: a scan for the first crossing of T over the
    // data's energies (a quarter of their range beyond either end), then bisection.
    const double width = e_hi - e_lo, lo0 = e_lo - 0.25 * width, hi0 = e_hi + 0.25 * width;
    auto temp = [&](double e) { return temperature(e, rho); };
    constexpr int scan = 400;
    double lo = lo0, hi = lo0;
    bool found = false;
    for (int k = 1; k <= scan && !found; ++k) {
        hi = lo0 + (hi0 - lo0) * k / scan;
        const double t0 = temp(lo), t1 = temp(hi);
        if (t0 > 0 && t1 > 0 && t0 <= T && T <= t1)
            found = true;
        else
            lo = hi;
    }
    if (!found)
        throw InputError(fmt::format("the fitted equation of state has no energy for T = {:g} at "
                                     "rho = {:g} (T from {:g} to {:g} over the data's energies)",
                                     T, rho, temp(lo0), temp(hi0)));
    for (int k = 0; k < 200 && hi - lo > 1e-14 * (std::abs(hi) + 1); ++k) {
        const double mid = 0.5 * (lo + hi);
        (temp(mid) < T ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
}

FluidModel fit_fluid(const std::vector<StatePoint>& points, const FluidFitOptions& o) {
    const double M = o.particle_mass, half_d = 0.5 * o.dim;
    struct Row {
        double e, rho, y_T, s_T, y_P, s_P;
    };
    std::vector<Row> rows;
    bool errors = true;
    std::size_t with = 0;
    for (const auto& p : points) {
        errors &= p.T_error > 0 && p.P_error > 0;
        with += p.T_error > 0 && p.P_error > 0;
    }
    for (const auto& p : points) {
        Row r;
        r.e = p.e - (M > 0 ? half_d * p.T / M : 0.0);
        r.rho = p.rho;
        r.y_T = 1 / p.T;
        r.y_P = (p.P - (M > 0 ? p.rho * p.T / M : 0.0)) / p.T;
        // Without errors: 0.1 % of 1/T and of a pressure scale, and chi^2 means little.
        const double sT = errors ? p.T_error : 1e-3 * p.T;
        const double sP = errors ? p.P_error : 1e-3 * std::max(std::abs(p.P), p.rho * p.T);
        r.s_T = sT / (p.T * p.T);
        r.s_P = std::hypot(sP / p.T, p.P * sT / (p.T * p.T));
        rows.push_back(r);
    }
    // The grid: at least 3 densities, each with at least 3 states.
    // Per density (to 1e-6): its range of e and its number of states.
    struct Density {
        double e_lo = HUGE_VAL, e_hi = -HUGE_VAL;
        int states = 0;
    };
    std::map<long long, Density> by_rho;
    double rlo = HUGE_VAL, rhi = -HUGE_VAL;
    for (const auto& r : rows) {
        auto& g = by_rho[std::llround(r.rho * 1e6)];
        g.e_lo = std::min(g.e_lo, r.e), g.e_hi = std::max(g.e_hi, r.e), ++g.states;
        rlo = std::min(rlo, r.rho), rhi = std::max(rhi, r.rho);
    }
    if (by_rho.size() < 3)
        throw InputError(fmt::format("the state points need a grid: at least 3 densities, each "
                                     "at 3 temperatures or more ({} densities here)",
                                     by_rho.size()));
    for (const auto& [k, g] : by_rho)
        if (g.states < 3)
            throw InputError(fmt::format("the state points need a grid: at least 3 densities, "
                                         "each at 3 temperatures or more (rho = {:g} has {})",
                                         static_cast<double>(k) * 1e-6, g.states));
    FluidModel m;
    m.particle_mass = M, m.dim = o.dim, m.points = rows.size();
    if (!errors)
        m.weights = with == 0 ? "no errors: 0.1 % of 1/T and of P/T for every state point, so "
                                "chi^2 is relative to that"
                              : fmt::format("errors of T and P on {} of {} state points only: "
                                            "all weighted alike, by 0.1 % of 1/T and P/T",
                                            with, points.size());
    m.rho_lo = rlo, m.rho_hi = rhi;
    // The table spans the energies of all the data; per density, the data's own range (the
    // rest of a row is the fit's extrapolation, which table_check checks).
    double elo_all = HUGE_VAL, ehi_all = -HUGE_VAL;
    for (const auto& [k, g] : by_rho) {
        m.rows.push_back({static_cast<double>(k) * 1e-6, g.e_lo, g.e_hi});
        elo_all = std::min(elo_all, g.e_lo), ehi_all = std::max(ehi_all, g.e_hi);
    }
    m.e_lo = elo_all, m.e_hi = ehi_all;
    m.e0 = 0.5 * (elo_all + ehi_all), m.se = 0.5 * (ehi_all - elo_all);
    m.r0 = 0.5 * (rlo + rhi), m.sr = 0.5 * (rhi - rlo);

    const std::size_t N = rows.size();
    double best = HUGE_VAL;
    FluidModel chosen;
    for (std::size_t deg = 1; deg <= o.max_degree; ++deg) {
        const std::size_t p = (deg + 1) * (deg + 1) - 1;
        if (p + 1 >= 2 * N) break;
        FluidModel t = m;
        t.degree_e = t.degree_rho = deg;
        Eigen::MatrixXd A(2 * N, p);
        Eigen::VectorXd b(2 * N);
        for (std::size_t n = 0; n < N; ++n) {
            const auto& r = rows[n];
            std::size_t col = 0;
            for (std::size_t i = 0; i <= deg; ++i)
                for (std::size_t j = 0; j <= deg; ++j) {
                    if (i == 0 && j == 0) continue;
                    t.c.assign((deg + 1) * (deg + 1), 0.0);
                    t.c[i * (deg + 1) + j] = 1;
                    const auto d = t.at(r.e, r.rho);
                    A(static_cast<Eigen::Index>(2 * n), static_cast<Eigen::Index>(col)) =
                        d.se / r.s_T;
                    A(static_cast<Eigen::Index>(2 * n + 1), static_cast<Eigen::Index>(col)) =
                        -r.rho * r.rho * d.sr / r.s_P;
                    ++col;
                }
            b(static_cast<Eigen::Index>(2 * n)) = r.y_T / r.s_T;
            b(static_cast<Eigen::Index>(2 * n + 1)) = r.y_P / r.s_P;
        }
        const Eigen::VectorXd x = A.colPivHouseholderQr().solve(b);
        const double chi2 = (A * x - b).squaredNorm();
        t.chi2_dof = chi2 / static_cast<double>(2 * N - p);
        t.c.assign((deg + 1) * (deg + 1), 0.0);
        std::size_t col = 0;
        for (std::size_t i = 0; i <= deg; ++i)
            for (std::size_t j = 0; j <= deg; ++j)
                if (i || j) t.c[i * (deg + 1) + j] = x(static_cast<Eigen::Index>(col++));
        t.residual_T.clear(), t.residual_P.clear();
        for (std::size_t n = 0; n < N; ++n) {
            const auto d = t.at(rows[n].e, rows[n].rho);
            t.residual_T.push_back((d.se - rows[n].y_T) / rows[n].s_T);
            t.residual_P.push_back((-rows[n].rho * rows[n].rho * d.sr - rows[n].y_P) / rows[n].s_P);
        }
        if (t.chi2_dof < best) best = t.chi2_dof, chosen = t;
        if (t.chi2_dof < 2) break;
    }
    if (chosen.c.empty())
        throw InputError(fmt::format("{} state points are too few for a fit of s(e, rho)", N));
    return chosen;
}

FluidState fluid_state(const FluidModel& m, double rho, double T) {
    const double M = m.particle_mass, half_d = 0.5 * m.dim;
    auto ideal = [&](double r, double t) { return M > 0 ? r * t / M : 0.0; };
    auto P_full = [&](double r, double t) { return m.pressure(m.energy(t, r), r) + ideal(r, t); };
    auto e_full = [&](double r, double t) {
        return m.energy(t, r) + (M > 0 ? half_d * t / M : 0.0);
    };
    auto s_full = [&](double r, double t) {
        return m.at(m.energy(t, r), r).s + (M > 0 ? (half_d * std::log(t) - std::log(r)) / M : 0.0);
    };
    FluidState f{};
    f.rho = rho, f.T = T;
    f.e_int = m.energy(T, rho);
    f.P = P_full(rho, T);
    f.e = e_full(rho, T);
    const auto d = m.at(f.e_int, rho);
    f.cv = -d.se * d.se / d.see + (M > 0 ? half_d / M : 0.0);
    const double h = 1e-4 * rho;
    f.dP_drho_T = (P_full(rho + h, T) - P_full(rho - h, T)) / (2 * h);
    f.kappa_T = 1 / (rho * f.dP_drho_T);
    // The adiabat: the temperature at rho +- h with the entropy of (rho, T), by the secant.
    const double s0 = s_full(rho, T);
    auto adiabat = [&](double r) {
        double t0 = T, t1 = T * 1.001;
        double g0 = s_full(r, t0) - s0, g1 = s_full(r, t1) - s0;
        for (int k = 0; k < 50 && std::abs(g1) > 1e-14 * (std::abs(s0) + 1); ++k) {
            const double t2 = t1 - g1 * (t1 - t0) / (g1 - g0);
            t0 = t1, g0 = g1, t1 = t2, g1 = s_full(r, t1) - s0;
        }
        return t1;
    };
    f.sound_speed = std::sqrt(
        (P_full(rho + h, adiabat(rho + h)) - P_full(rho - h, adiabat(rho - h))) / (2 * h));
    f.mass_fluctuation = T * rho * rho * f.kappa_T;
    const double du_drho =
        ((rho + h) * e_full(rho + h, T) - (rho - h) * e_full(rho - h, T)) / (2 * h);
    f.energy_mass_covariance = du_drho * f.mass_fluctuation;
    f.energy_fluctuation = T * T * rho * f.cv + du_drho * du_drho * f.mass_fluctuation;
    return f;
}

bool FluidModel::in_data(double e, double rho) const {
    if (rho < rows.front().rho || rho > rows.back().rho) return false;
    std::size_t j = 1;
    while (j + 1 < rows.size() && rows[j].rho < rho)
        ++j;
    const auto &a = rows[j - 1], &b = rows[j];
    const double f = (rho - a.rho) / (b.rho - a.rho);
    return e >= a.e_lo + f * (b.e_lo - a.e_lo) && e <= a.e_hi + f * (b.e_hi - a.e_hi);
}

namespace {

// Point k of n evenly over [lo, hi].
double node(double lo, double hi, std::size_t k, std::size_t n) {
    return lo + (hi - lo) * static_cast<double>(k) / static_cast<double>(n - 1);
}

} // namespace

std::pair<std::string, double> table_check(const FluidModel& m, std::size_t ne, std::size_t nr) {
    std::size_t outside = 0;
    for (std::size_t j = 0; j < nr; ++j)
        for (std::size_t i = 0; i < ne; ++i) {
            const double rho = node(m.rho_lo, m.rho_hi, j, nr), e = node(m.e_lo, m.e_hi, i, ne);
            const auto d = m.at(e, rho);
            outside += !m.in_data(e, rho);
            if (!(d.se > 0) || !(d.see < 0) || !std::isfinite(d.sr))
                return {fmt::format("the fit is not a stable fluid at e = {:g}, rho = {:g} of the "
                                    "table (T = {:g}, ds/de's slope {:g}){}",
                                    e, rho, 1 / d.se, d.see,
                                    m.in_data(e, rho) ? ""
                                                      : ", outside the state points: state "
                                                        "points there, or a narrower grid"),
                        0.0};
        }
    return {"", static_cast<double>(outside) / static_cast<double>(ne * nr)};
}

std::string entropy_table(const FluidModel& m, std::size_t ne, std::size_t nr,
                          const std::string& header) {
    std::string out = header;
    for (std::size_t j = 0; j < nr; ++j)
        for (std::size_t i = 0; i < ne; ++i) {
            const double rho = node(m.rho_lo, m.rho_hi, j, nr), e = node(m.e_lo, m.e_hi, i, ne);
            out += fmt::format("{:.17g} {:.17g} {:.17g}\n", e, rho, m.at(e, rho).s);
        }
    return out;
}

} // namespace cg::model
