// Modes: the pooled correlations per time block, one pass of FFTs; everything derived from them
// is recomputed with each block left out (the jackknife).
#include "estimators/modes.hpp"

#include "core/error.hpp"
#include "estimators/correlation.hpp"
#include "estimators/statistics.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace cg::estimators {

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

enum Field { rho_field = 0, longitudinal = 1, transverse = 2 };

// The correlation sums of one field of one wavenumber over time blocks: per block the sums of
// x(s) x(s + t) over its series and the counts of origins, t = 0..L (the modes have mean zero).
struct Blocks {
    std::size_t B = 1, span = 0, L = 0;
    std::vector<std::vector<double>> sums, origins;
};

Blocks accumulate(const mapping::Series& s, std::size_t k, Field field, std::size_t B,
                  std::size_t L) {
    Blocks q;
    q.B = B, q.span = s.frames / B, q.L = std::min(L, q.span - 1);
    q.sums.assign(B, std::vector<double>(q.L + 1, 0.0));
    q.origins.assign(B, std::vector<double>(q.L + 1, 0.0));
    const std::size_t R = s.replicas, D = s.dim;
    const double zero = 0;
    std::vector<std::size_t> comps =
        field == transverse ? std::vector<std::size_t>{4 * k + 2, 4 * k + 3}
                            : std::vector<std::size_t>{4 * k + static_cast<std::size_t>(field)};
    for (std::size_t b = 0; b < B; ++b) {
        CorrelationSums cs(q.span, 1, q.L);
        for (std::size_t r = 0; r < R; ++r)
            for (auto c : comps)
                cs.add(&s.x[(b * q.span * R + r) * D + c], R * D, &zero);
        const auto cov = cs.covariances();
        const double count = static_cast<double>(cs.count());
        for (std::size_t t = 0; t <= q.L; ++t) {
            q.origins[b][t] = count * static_cast<double>(q.span - t);
            q.sums[b][t] = cov[t] * q.origins[b][t];
        }
    }
    return q;
}

// C(t) pooled over the blocks but `skip` (B: none), per series.
std::vector<double> pooled(const Blocks& q, std::size_t skip) {
    std::vector<double> c(q.L + 1, nan);
    for (std::size_t t = 0; t <= q.L; ++t) {
        double num = 0, den = 0;
        for (std::size_t b = 0; b < q.B; ++b)
            if (b != skip) num += q.sums[b][t], den += q.origins[b][t];
        if (den > 0) c[t] = num / den;
    }
    return c;
}

// The lags [first, last] where rho falls from below 0.9 to above 0.2: the exponential part of
// the transverse decay (after the short-time curvature, before the noise).
std::pair<std::size_t, std::size_t> fit_range(const std::vector<double>& rho) {
    std::size_t first = 1;
    while (first < rho.size() && rho[first] >= 0.9)
        ++first;
    std::size_t last = first;
    while (last + 1 < rho.size() && rho[last + 1] > 0.2)
        ++last;
    return {first, last};
}

// The decay rate of rho over lags [first, last]: minus the slope of ln rho (intercept free).
double decay_rate(const std::vector<double>& c, std::pair<std::size_t, std::size_t> range,
                  double dt) {
    double n = 0, st = 0, sy = 0, stt = 0, sty = 0;
    for (std::size_t t = range.first; t <= range.second && t < c.size(); ++t) {
        const double rho = c[t] / c[0];
        if (!(rho > 0)) return nan;
        const double x = static_cast<double>(t) * dt, y = std::log(rho);
        n += 1, st += x, sy += y, stt += x * x, sty += x * y;
    }
    const double den = n * stt - st * st;
    if (n < 2 || !(den > 0)) return nan;
    return -(n * sty - st * sy) / den;
}

// tau = int_0^{W} rho dt (trapezoid).
double integral(const std::vector<double>& c, std::size_t W, double dt) {
    if (W == 0 || W >= c.size()) return nan;
    double sum = 0.5 * (c[0] + c[W]);
    for (std::size_t t = 1; t < W; ++t)
        sum += c[t];
    return sum / c[0] * dt;
}

// The first two zeros of c(t) (linear interpolation between lags), in time; NaN where missing.
std::array<double, 2> zeros(const std::vector<double>& c, double dt) {
    std::array<double, 2> z{nan, nan};
    std::size_t found = 0;
    for (std::size_t t = 0; t + 1 < c.size() && found < 2; ++t)
        if ((c[t] > 0) != (c[t + 1] > 0) && std::isfinite(c[t]) && std::isfinite(c[t + 1]))
            z[found++] = (static_cast<double>(t) + c[t] / (c[t] - c[t + 1])) * dt;
    return z;
}

} // namespace

results::Result modes(const mapping::Series& s, const ModesOptions& o) {
    if (s.wavevectors.empty() || s.dim != 4 * s.wavevectors.size() || s.replicas != 6)
        throw InputError(s.source + ": " + s.name +
                         ": the modes estimator needs the series of "
                         "mapping kind 'modes'");
    const std::size_t n = s.frames, K = s.wavevectors.size();
    if (n < 32)
        throw InputError(fmt::format("{}: {} frames: the modes need at least 32", s.source, n));
    const double dt = mapping::time_step(s);
    results::Result r;
    r.kind = "modes";
    r.variable = s.name;
    auto& lag = r.add_column("lag");
    struct Out {
        std::string name;
        std::vector<double> c, e;
    };
    std::vector<Out> curves;
    std::size_t Lout = 0;
    for (std::size_t k = 0; k < K; ++k) {
        const double kk = s.wavevectors[k];
        const std::string sfx = fmt::format("_{}", s.components[4 * k].substr(4));
        // The whole run first: the window of the transverse decay and the zeros of the
        // longitudinal current, which size the blocks and the lags.
        const std::size_t Lw = n / 2;
        const auto ct = pooled(accumulate(s, k, transverse, 1, Lw), 1);
        const auto cl = pooled(accumulate(s, k, longitudinal, 1, Lw), 1);
        const auto cr = pooled(accumulate(s, k, rho_field, 1, Lw), 1);
        if (!(ct[0] > 0) || !(cl[0] > 0))
            throw InputError(fmt::format("{}: the momentum currents at k = {:g} do not vary "
                                         "(velocities all zero?)",
                                         s.source, kk));
        std::vector<double> rho_t(ct.size());
        for (std::size_t t = 0; t < ct.size(); ++t)
            rho_t[t] = ct[t] / ct[0];
        const auto it = integrated_time(rho_t, 5.0);
        const std::size_t W = std::max<std::size_t>(it.window, 1);
        const auto z = zeros(cl, 1.0);
        std::size_t L = std::max<std::size_t>(
            3 * W, std::isfinite(z[1]) ? static_cast<std::size_t>(2 * z[1]) + 1 : 0);
        if (o.max_lag) L = o.max_lag;
        // Blocks: as many as keep each 10 windows of the transverse decay long, 2 to o.blocks.
        const std::size_t B =
            std::clamp<std::size_t>(n / (10 * W), 2, std::max<std::size_t>(o.blocks, 2));
        const Blocks qt = accumulate(s, k, transverse, B, L),
                     ql = accumulate(s, k, longitudinal, B, L),
                     qr = accumulate(s, k, rho_field, B, L);
        L = qt.L;
        Lout = std::max(Lout, L);
        const auto wt = pooled(qt, B), wl = pooled(ql, B), wr = pooled(qr, B);
        std::vector<double> rho_w(wt.size());
        for (std::size_t t = 0; t < wt.size(); ++t)
            rho_w[t] = wt[t] / wt[0];
        const auto range = fit_range(rho_w);
        std::string nu_flag = it.converged ? "ok" : "window-unconverged";
        if (range.second < range.first + 2) nu_flag = "few-points";
        // The fit must reach C_T / C_T(0) = 0.2 within the lags: else it took only the start.
        if (nu_flag == "ok" && range.second + 1 >= rho_w.size() && rho_w.back() > 0.2)
            nu_flag = "lags-too-short";
        const bool short_blocks = qt.span < 10 * W;

        struct Derived {
            double rate, nu_int, c, S, kT;
        };
        auto derive = [&](const std::vector<double>& t_, const std::vector<double>& l_,
                          const std::vector<double>& r_) {
            Derived d;
            d.rate = decay_rate(t_, range, dt);
            const double tau = it.converged && W <= L ? integral(t_, W, dt) : nan;
            d.nu_int = 1.0 / (kk * kk * tau);
            const auto zz = zeros(l_, dt);
            d.c = std::isfinite(zz[1]) ? M_PI / (zz[1] - zz[0]) / kk : nan;
            d.S = 2 * r_[0] / s.volume;
            d.kT = 2 * t_[0] / s.total_mass;
            return d;
        };
        // The whole run's values from every frame (the blocks leave out the last n mod B),
        // from its correlations to L.
        auto upto = [L](const std::vector<double>& c) {
            return std::vector<double>(
                c.begin(), c.begin() + static_cast<std::ptrdiff_t>(std::min(L + 1, c.size())));
        };
        const Derived whole = derive(upto(ct), upto(cl), upto(cr));
        std::vector<double> rate_o, nuint_o, c_o, S_o, kT_o;
        std::vector<std::vector<double>> ct_o(L + 1), cl_o(L + 1), cr_o(L + 1);
        for (std::size_t b = 0; b < B; ++b) {
            const auto t_ = pooled(qt, b), l_ = pooled(ql, b), r_ = pooled(qr, b);
            const Derived d = derive(t_, l_, r_);
            rate_o.push_back(d.rate), nuint_o.push_back(d.nu_int), c_o.push_back(d.c);
            S_o.push_back(d.S), kT_o.push_back(d.kT);
            for (std::size_t t = 0; t <= L; ++t) {
                ct_o[t].push_back(t_[t] / t_[0]);
                cl_o[t].push_back(l_[t] / l_[0]);
                cr_o[t].push_back(r_[t] / r_[0]);
            }
        }
        // A transverse current that swings below zero beyond 3 of its errors carries shear
        // waves: the medium is elastic at this k (a solid, or a liquid beyond its Maxwell
        // time), and its decay is no viscosity.
        bool shear_waves = false;
        if (const auto zt = zeros(wt, 1.0); std::isfinite(zt[0])) {
            // The lobe's extreme, between the first two zeros, against its own error.
            auto ext = static_cast<std::size_t>(std::ceil(zt[0]));
            for (auto t = ext; t <= L && (!std::isfinite(zt[1]) || static_cast<double>(t) <= zt[1]);
                 ++t)
                if (wt[t] < wt[ext]) ext = t;
            // A wave's lobe is deep (below -0.1) and comes within three times the first
            // zero; noise in a decayed tail is shallow and late.
            // With fewer than 8 blocks the error cannot judge it, and only a lobe below -0.3
            // counts (a solid's: -0.45 in round trip (c) without the background pressure).
            shear_waves = ext <= L && static_cast<double>(ext) <= 3 * zt[0] &&
                          wt[ext] / wt[0] < (B < 8 ? -0.3 : -0.1) &&
                          wt[ext] / wt[0] < -3 * jackknife(ct_o[ext]);
        }
        if (shear_waves) nu_flag = "shear-waves";
        const double rate_e = jackknife(rate_o), nuint_e = jackknife(nuint_o);
        const double nu = shear_waves ? nan : whole.rate / (kk * kk),
                     nu_e = shear_waves ? nan : rate_e / (kk * kk);
        if (nu_flag == "ok" && std::isfinite(nu) && std::isfinite(whole.nu_int) &&
            std::abs(nu - whole.nu_int) > 2 * std::hypot(nu_e, nuint_e))
            nu_flag = "methods-disagree";
        if (nu_flag == "ok" && short_blocks) nu_flag = "short-pieces";
        // A sound wave is a lobe of j_L's autocorrelation beyond the noise: the extreme
        // between the first two zeros must exceed 3 of its errors (a decay into noise crosses
        // zero too).
        bool lobe = false;
        if (const auto zw = zeros(wl, 1.0); std::isfinite(zw[1])) {
            std::size_t ext = static_cast<std::size_t>(std::ceil(zw[0]));
            for (auto t = ext; t <= static_cast<std::size_t>(zw[1]) && t <= L; ++t)
                if (std::abs(wl[t]) > std::abs(wl[ext])) ext = t;
            lobe = ext <= L && std::abs(wl[ext] / wl[0]) > 3 * jackknife(cl_o[ext]);
        }
        std::string sound_flag = std::isfinite(whole.c) && lobe ? "ok" : "no-oscillation";
        const double sound = sound_flag == "ok" ? whole.c : nan;
        const double c_e = jackknife(c_o);
        if (sound_flag == "ok" && !std::isfinite(c_e)) sound_flag = "no-error";
        r.scalars.insert(r.scalars.end(),
                         {{"k" + sfx, kk},
                          {"decay_rate" + sfx, whole.rate},
                          {"decay_rate" + sfx + "_error", rate_e},
                          {"nu" + sfx, nu},
                          {"nu" + sfx + "_error", nu_e},
                          {"nu_integral" + sfx, shear_waves ? nan : whole.nu_int},
                          {"nu_integral" + sfx + "_error", shear_waves ? nan : nuint_e},
                          {"fit_from" + sfx, static_cast<double>(range.first) * dt},
                          {"fit_to" + sfx, static_cast<double>(range.second) * dt},
                          {"window" + sfx, static_cast<double>(W) * dt},
                          {"sound_speed" + sfx, sound},
                          {"sound_speed" + sfx + "_error", std::isfinite(sound) ? c_e : nan},
                          {"density_fluctuation" + sfx, whole.S},
                          {"density_fluctuation" + sfx + "_error", jackknife(S_o)},
                          {"kT" + sfx, whole.kT},
                          {"kT" + sfx + "_error", jackknife(kT_o)},
                          {"blocks" + sfx, static_cast<double>(B)}});
        // Fewer than 8 blocks: the jackknife's errors are themselves too uncertain to trust.
        const bool few_blocks = B < 8;
        r.info.emplace_back("errors_flag" + sfx, few_blocks ? "few-blocks" : "ok");
        r.info.emplace_back("pieces" + sfx, fmt::format("{} time blocks of {:g}", B,
                                                        static_cast<double>(qt.span) * dt));
        if (few_blocks)
            r.warnings.push_back(fmt::format(
                "k = {:g}: the errors come from {} time blocks of {:g} (each at least 10 windows "
                "of the transverse decay): too few to trust them; a run of 80 windows ({:g}) or "
                "more",
                kk, B, static_cast<double>(qt.span) * dt, 80 * static_cast<double>(W) * dt));
        r.info.emplace_back("nu_flag" + sfx, nu_flag);
        r.info.emplace_back("sound_flag" + sfx, sound_flag);
        if (nu_flag != "ok")
            r.warnings.push_back(fmt::format(
                "k = {:g}: nu is flagged {}: {}", kk, nu_flag,
                nu_flag == "shear-waves"
                    ? "the transverse current oscillates (shear waves): the medium is elastic at "
                      "this k, and its decay rate is not nu k^2; no nu"
                : nu_flag == "lags-too-short"
                    ? "the transverse current is still above 0.2 at the last lag: a longer "
                      "--max-lag"
                : nu_flag == "few-points"
                    ? "the transverse current falls from 0.9 to 0.2 within 3 frames; write frames "
                      "more often"
                : nu_flag == "methods-disagree"
                    ? fmt::format("the exponential fit ({:.4g}) and the integral ({:.4g}) differ "
                                  "beyond their errors: the decay is not a simple exponential "
                                  "(k outside the hydrodynamic regime?)",
                                  nu, whole.nu_int)
                : nu_flag == "short-pieces"
                    ? "the time blocks are shorter than 10 windows: the errors may be too small; "
                      "a longer run"
                    : "the transverse current does not decay within half the run"));
        if (sound_flag == "no-oscillation")
            r.warnings.push_back(fmt::format(
                "k = {:g}: the longitudinal current does not change sign twice within {:g}: no "
                "sound speed (overdamped sound, or too short a run)",
                kk, static_cast<double>(L) * dt));
        auto add = [&](const std::string& name, const std::vector<double>& w,
                       const std::vector<std::vector<double>>& left_out) {
            Out c{name + sfx, {}, {}};
            for (std::size_t t = 0; t <= L; ++t) {
                c.c.push_back(w[t] / w[0]);
                c.e.push_back(t == 0 ? 0.0 : jackknife(left_out[t]));
            }
            curves.push_back(std::move(c));
        };
        add("transverse", wt, ct_o);
        add("longitudinal", wl, cl_o);
        add("density", wr, cr_o);
    }
    for (std::size_t t = 0; t <= Lout; ++t)
        lag.push_back(static_cast<double>(t) * dt);
    for (auto& c : curves) {
        c.c.resize(Lout + 1, nan), c.e.resize(Lout + 1, nan);
        r.add_column(c.name, c.c);
        r.add_column(c.name + "_error", c.e);
    }
    r.scalars.emplace_back("volume", s.volume);
    r.scalars.emplace_back("mass", s.total_mass);
    r.scalars.emplace_back("frame_spacing", dt);
    // The run's kinetic temperature from every atom, sum m v^2 / (3 N - 3) (the total momentum
    // is fixed in an MD of N atoms), its error from the spread of 16 time blocks' means: the
    // temperature the modes' k_B T estimates by one mode, with far less noise.
    if (s.kinetic.size() == n && s.atoms > 1) {
        const double dof = 3.0 * static_cast<double>(s.atoms) - 3.0;
        const std::size_t B = std::min<std::size_t>(16, n);
        std::vector<double> means(B, 0.0);
        double total = 0;
        for (std::size_t b = 0; b < B; ++b) {
            const std::size_t f0 = b * n / B, f1 = (b + 1) * n / B;
            for (std::size_t f = f0; f < f1; ++f)
                means[b] += s.kinetic[f] / dof;
            total += means[b];
            means[b] /= static_cast<double>(f1 - f0);
        }
        const double mean = total / static_cast<double>(n);
        double var = 0;
        for (double m : means)
            var += (m - mean) * (m - mean);
        r.scalars.emplace_back("kinetic_temperature", mean);
        r.scalars.emplace_back(
            "kinetic_temperature_error",
            std::sqrt(var / (static_cast<double>(B) * static_cast<double>(B - 1))));
        r.info.emplace_back("kinetic_temperature",
                            fmt::format("sum m v^2 / (3 N - 3) over the {} atoms and every frame; "
                                        "its error from 16 time blocks",
                                        s.atoms));
    }
    r.info.emplace_back("nu", "the decay rate of the transverse current's autocorrelation over "
                              "lags fit_from..fit_to (exp(-nu k^2 t)), over k^2");
    r.info.emplace_back("nu_integral", "1 / (k^2 int_0^window rho_T(t) dt), Sokal's window");
    r.info.emplace_back("sound_speed", "pi / (k x the spacing of the first two zeros of the "
                                       "longitudinal current's autocorrelation)");
    r.info.emplace_back("density_fluctuation",
                        "<|rho_k|^2> / V, mass density: k_B T rho^2 kappa_T as k -> 0");
    if (!s.dt && s.time.empty()) {
        r.info.emplace_back("time_unit", "frames");
        r.warnings.push_back("the input has no times: rates and lags are in frames (give "
                             "--timestep for a dump of steps)");
    }
    return r;
}

} // namespace cg::estimators
