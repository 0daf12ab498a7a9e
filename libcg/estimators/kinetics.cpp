// The kinetics of X: rho(t) and tau by FFT over pieces, the transition counts by one pass.
#include "estimators/kinetics.hpp"

#include "core/error.hpp"
#include "estimators/correlation.hpp"
#include "estimators/statistics.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace cg::estimators {

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

// tau = int_0^{M dt} rho by the trapezoid rule.
double integral(const std::vector<double>& rho, std::size_t M, double dt) {
    double sum = 0.5 * rho[0] + 0.5 * rho[M];
    for (std::size_t t = 1; t < M; ++t)
        sum += rho[t];
    return M == 0 ? 0.0 : sum * dt;
}

} // namespace

results::Result kinetics(const mapping::Series& s, const KineticsOptions& o) {
    if (s.x.empty())
        throw InputError(s.source + ": " + s.name + ": the kinetics need the values of X");
    if (o.component >= s.dim)
        throw InputError(fmt::format("{}: X has {} components; there is no component {}", s.source,
                                     s.dim, o.component + 1));
    const std::size_t n = s.frames, R = s.replicas, D = s.dim, c = o.component;
    if (n < 8)
        throw InputError(fmt::format("{}: {} frames: the kinetics need at least 8", s.source, n));
    const double dt = mapping::time_step(s);

    double mean = 0;
    for (std::size_t t = 0; t < n; ++t)
        for (std::size_t r = 0; r < R; ++r)
            mean += s.at(t, r, c);
    mean /= static_cast<double>(n * R);

    // Pieces: `groups` groups of replicas times `blocks` time blocks of `span` frames each.
    // Per piece the sums of dx(s) dx(s + t) and the origins, t = 0..span / 2.
    struct Pieces {
        std::size_t groups = 1, blocks = 1, span = 0, P = 1, L = 0;
        std::vector<std::vector<double>> sums, origins;
        std::vector<double> xsum, xcount;
        std::size_t piece(std::size_t r, std::size_t b, std::size_t R) const {
            return b * groups + r * groups / R;
        }
    };
    auto accumulate = [&](std::size_t groups, std::size_t blocks) {
        Pieces q;
        q.groups = groups, q.blocks = blocks, q.span = n / blocks, q.P = groups * blocks;
        q.L = q.span / 2;
        q.sums.assign(q.P, std::vector<double>(q.L + 1, 0.0));
        q.origins.assign(q.P, std::vector<double>(q.L + 1, 0.0));
        q.xsum.assign(q.P, 0.0), q.xcount.assign(q.P, 0.0);
        for (std::size_t p = 0; p < q.P; ++p) {
            const std::size_t b = p / groups;
            CorrelationSums cs(q.span, 1, q.L);
            for (std::size_t r = 0; r < R; ++r) {
                if (q.piece(r, b, R) != p) continue;
                cs.add(&s.x[(b * q.span * R + r) * D + c], R * D, &mean);
                for (std::size_t t = 0; t < q.span; ++t)
                    q.xsum[p] += s.at(b * q.span + t, r, c);
                q.xcount[p] += static_cast<double>(q.span);
            }
            auto cov = cs.covariances();
            const double k = static_cast<double>(cs.count());
            for (std::size_t t = 0; t <= q.L; ++t) {
                q.origins[p][t] = k * static_cast<double>(q.span - t);
                q.sums[p][t] = cov[t] * q.origins[p][t];
            }
        }
        return q;
    };
    auto rho_without = [](const Pieces& q, std::size_t skip) {
        std::vector<double> num(q.L + 1, 0.0), den(q.L + 1, 0.0), rho(q.L + 1, nan);
        for (std::size_t p = 0; p < q.P; ++p)
            if (p != skip)
                for (std::size_t t = 0; t <= q.L; ++t)
                    num[t] += q.sums[p][t], den[t] += q.origins[p][t];
        if (!(den[0] > 0 && num[0] > 0)) return rho;
        const double c0 = num[0] / den[0];
        for (std::size_t t = 0; t <= q.L; ++t)
            rho[t] = den[t] > 0 ? num[t] / den[t] / c0 : nan;
        return rho;
    };
    // First the whole run, every replica whole: rho(t) to half the run, and the window.
    const Pieces whole = accumulate(1, 1);
    const auto rho = rho_without(whole, 1);
    const double variance = whole.sums[0][0] / whole.origins[0][0];
    if (!(variance > 0))
        throw InputError(
            fmt::format("{}: {}: X does not vary, so it has no autocorrelation", s.source, s.name));

    results::Result r;
    r.kind = "kinetics";
    r.variable = s.name + (D > 1 ? " (" + s.components[c] + ")" : "");
    std::string tau_flag = "ok";
    std::size_t M = 0;
    const std::size_t L = whole.L;
    if (o.window) {
        const double w = *o.window / dt;
        if (!(w >= 1) || !std::isfinite(w))
            throw InputError(
                fmt::format("--window {:g}: at least one frame spacing ({:g})", *o.window, dt));
        M = static_cast<std::size_t>(std::llround(w));
        if (M > L)
            throw InputError(fmt::format("--window {:g}: longer than half the run ({:g}: {} "
                                         "frames of {:g}); a shorter window, or a longer run",
                                         *o.window, static_cast<double>(L) * dt, L, dt));
        r.info.emplace_back("window_from", "given");
    } else {
        auto it = integrated_time(rho, 5.0);
        M = std::max<std::size_t>(it.window, 1);
        r.info.emplace_back("window_from", "Sokal's window, c = 5");
        if (!it.converged) tau_flag = "window-unconverged";
    }
    // Then the pieces for the errors: with 8 replicas or more, groups of whole replicas; with
    // fewer, time blocks of each, as many as keep a block 20 windows long (at most about 16
    // pieces; at least two blocks, each at least two windows long, where the run allows it).
    const std::size_t groups = R >= 8 ? std::min<std::size_t>(R, 32) : R;
    std::size_t blocks = 1;
    if (R < 8) {
        const std::size_t most = (16 + R - 1) / R, fit = n / (20 * M), longest = n / (2 * M);
        blocks = std::clamp<std::size_t>(fit, std::min<std::size_t>(2, longest),
                                         std::max<std::size_t>(most, 1));
        blocks = std::max<std::size_t>(std::min(blocks, longest), 1);
    }
    const Pieces q = accumulate(groups, blocks);
    const std::size_t P = q.P, span = q.span;
    if (P < 2)
        tau_flag = tau_flag == "ok" ? "no-error" : tau_flag;
    else if (tau_flag == "ok" && blocks > 1 && span < 10 * M)
        tau_flag = "short-pieces";
    const std::size_t Lout = o.max_lag ? std::min(o.max_lag, L) : std::min(L, 3 * M);

    // The jackknife of rho(t) (to half a piece), tau, the mean and the variance.
    std::vector<std::vector<double>> rho_out(Lout + 1);
    std::vector<double> tau_out, mean_out, var_out;
    if (P >= 2)
        for (std::size_t p = 0; p < P; ++p) {
            auto rp = rho_without(q, p);
            for (std::size_t t = 0; t <= Lout && t <= q.L; ++t)
                rho_out[t].push_back(rp[t]);
            tau_out.push_back(M <= q.L && std::isfinite(rp[M]) ? integral(rp, M, dt) : nan);
            double xs = 0, xc = 0, vs = 0, vc = 0;
            for (std::size_t k = 0; k < P; ++k)
                if (k != p)
                    xs += q.xsum[k], xc += q.xcount[k], vs += q.sums[k][0], vc += q.origins[k][0];
            mean_out.push_back(xs / xc);
            var_out.push_back(vs / vc);
        }
    auto& lag = r.add_column("lag");
    auto& rc = r.add_column("rho");
    auto& re = r.add_column("rho_error");
    for (std::size_t t = 0; t <= Lout; ++t) {
        lag.push_back(static_cast<double>(t) * dt);
        rc.push_back(rho[t]);
        re.push_back(t == 0 ? 0.0 : jackknife(rho_out[t]));
    }
    const double tau = tau_flag == "window-unconverged" ? nan : integral(rho, M, dt);
    r.scalars = {{"mean", mean},
                 {"mean_error", jackknife(mean_out)},
                 {"variance", variance},
                 {"variance_error", jackknife(var_out)},
                 {"tau", tau},
                 {"tau_error", std::isfinite(tau) ? jackknife(tau_out) : nan},
                 {"window", tau_flag == "window-unconverged" ? nan : static_cast<double>(M) * dt},
                 {"frame_spacing", dt},
                 {"pieces", static_cast<double>(P)}};
    r.info.emplace_back("tau_flag", tau_flag);
    r.info.emplace_back("tau", "the integral of rho(t) = C(t) / C(0) from 0 to the window");
    r.info.emplace_back("pieces", blocks > 1
                                      ? fmt::format("{} time blocks of {:g} of each of {} "
                                                    "replicas",
                                                    blocks, static_cast<double>(span) * dt, R)
                                      : fmt::format("{} groups of replicas", groups));
    if (!s.dt && s.time.empty()) {
        r.info.emplace_back("time_unit", "frames");
        r.warnings.push_back(fmt::format(
            "{}: the input has no times: tau, the window, the lags and the rates are in frames "
            "(give --timestep, [input] timestep in a scene, for a dump of steps, or a table "
            "with a time column)",
            s.name));
    }
    if (tau_flag == "no-error")
        r.warnings.push_back(fmt::format(
            "{}: one replica too short for two blocks of two windows each: no errors (a longer "
            "run, more replicas, or a shorter --window)",
            s.name));
    if (tau_flag == "window-unconverged")
        r.warnings.push_back(fmt::format(
            "{}: rho(t) does not decay within half the run ({:g}): no window W >= 5 tau(W), so "
            "there is no tau; give --window to compare runs over one window",
            s.name, static_cast<double>(L) * dt));
    if (tau_flag == "short-pieces")
        r.warnings.push_back(fmt::format(
            "{}: the time blocks of the errors ({:g}) are shorter than 10 windows ({:g}): the "
            "errors (of tau, the mean, the variance and the rates) may be too small; more "
            "replicas or a longer run",
            s.name, static_cast<double>(span) * dt, static_cast<double>(M) * dt));

    if (o.states) {
        const double a = o.states->first, b = o.states->second;
        if (!std::isfinite(a) || !std::isfinite(b))
            throw InputError(fmt::format("--states {:g},{:g}: two finite values a,b (A is X < a, "
                                         "B is X > b)",
                                         a, b));
        if (!(a <= b))
            throw InputError(fmt::format("--states {:g},{:g}: A is X < {:g} and B is X > {:g}, so "
                                         "the first must not exceed the second",
                                         a, b, a, b));
        // Per piece: time with A (B) last visited, transitions A->B and B->A, and all time.
        std::vector<double> TA(P, 0.0), TB(P, 0.0), NAB(P, 0.0), NBA(P, 0.0), T(P, 0.0);
        for (std::size_t rep = 0; rep < R; ++rep) {
            int last = 0;
            for (std::size_t t = 0; t < n; ++t) {
                const double v = s.at(t, rep, c);
                const int core = v < a ? 1 : (v > b ? 2 : 0);
                const std::size_t p = q.piece(rep, std::min(t / span, blocks - 1), R);
                if (t > 0) {
                    T[p] += dt;
                    if (last == 1) TA[p] += dt;
                    if (last == 2) TB[p] += dt;
                }
                if (core && last && core != last) (core == 2 ? NAB : NBA)[p] += 1;
                if (core) last = core;
            }
        }
        auto total = [](const std::vector<double>& v, std::size_t skip) {
            double sum = 0;
            for (std::size_t p = 0; p < v.size(); ++p)
                if (p != skip) sum += v[p];
            return sum;
        };
        auto ratio = [](double num, double den) { return den > 0 ? num / den : nan; };
        struct Stat {
            double value, error;
        };
        auto stat = [&](auto f) {
            std::vector<double> left;
            if (P >= 2)
                for (std::size_t p = 0; p < P; ++p)
                    left.push_back(f(p));
            return Stat{f(P), jackknife(left)};
        };
        const double nab = total(NAB, P), nba = total(NBA, P);
        auto kab = stat([&](std::size_t p) { return ratio(total(NAB, p), total(TA, p)); });
        auto kba = stat([&](std::size_t p) { return ratio(total(NBA, p), total(TB, p)); });
        auto hop =
            stat([&](std::size_t p) { return ratio(total(NAB, p) + total(NBA, p), total(T, p)); });
        auto pa =
            stat([&](std::size_t p) { return ratio(total(TA, p), total(TA, p) + total(TB, p)); });
        // With few transitions the jackknife of a ratio of counts is unreliable: the error is at
        // least the Poisson error of the count.
        auto poisson = [](Stat& k, double count) {
            if (count > 0)
                k.error =
                    std::max(std::isfinite(k.error) ? k.error : 0.0, k.value / std::sqrt(count));
        };
        poisson(kab, nab);
        poisson(kba, nba);
        poisson(hop, nab + nba);
        // No transition: the rate is below about one count in the time, not zero +- 0.
        if (nab == 0 && total(TA, P) > 0) kab.error = 1 / total(TA, P);
        if (nba == 0 && total(TB, P) > 0) kba.error = 1 / total(TB, P);
        if (nab + nba == 0) hop.error = 1 / total(T, P);
        auto life = [](const Stat& k) {
            return k.value > 0 ? Stat{1 / k.value, k.error / (k.value * k.value)} : Stat{nan, nan};
        };
        auto la = life(kab), lb = life(kba);
        r.scalars.insert(r.scalars.end(), {{"state_A_below", a},
                                           {"state_B_above", b},
                                           {"transitions_AB", nab},
                                           {"transitions_BA", nba},
                                           {"rate_AB", kab.value},
                                           {"rate_AB_error", kab.error},
                                           {"rate_BA", kba.value},
                                           {"rate_BA_error", kba.error},
                                           {"lifetime_A", la.value},
                                           {"lifetime_A_error", la.error},
                                           {"lifetime_B", lb.value},
                                           {"lifetime_B_error", lb.error},
                                           {"hop_rate", hop.value},
                                           {"hop_rate_error", hop.error},
                                           {"fraction_A", pa.value},
                                           {"fraction_A_error", pa.error}});
        std::string flag = "ok";
        if (nab == 0 || nba == 0)
            flag = "no-transitions";
        else if (std::min(nab, nba) < static_cast<double>(o.min_transitions))
            flag = "few-transitions";
        r.info.emplace_back("rate_flag", flag);
        r.info.emplace_back("rates",
                            fmt::format("A: X < {:g}, B: X > {:g}; k_AB = N_AB / T_A with T_A the "
                                        "time whose last state was A; hop_rate = (N_AB + N_BA) "
                                        "per replica and unit time. Transitions are counted "
                                        "between frames {:g} apart: compare runs at one spacing",
                                        a, b, dt));
        if (flag != "ok")
            r.warnings.push_back(fmt::format(
                "{}: {} A->B and {} B->A transitions: the rates are {}", s.name, nab, nba,
                flag == "no-transitions"
                    ? "not measured (a longer run, or states nearer each other)"
                    : "uncertain (their errors are the Poisson errors)"));
    }
    return r;
}

} // namespace cg::estimators
