// The kinetics of X: rho(t) and tau by FFT over pieces, the transition counts by one pass.
#include "estimators/kinetics.hpp"

#include "core/error.hpp"
#include "estimators/correlation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace cg::estimators {

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

// The jackknife error of a statistic from its leave-one-out values (NaN ones skipped).
double jackknife(const std::vector<double>& left_out) {
    double s1 = 0, s2 = 0, u = 0;
    for (double v : left_out)
        if (std::isfinite(v)) s1 += v, s2 += v * v, u += 1;
    if (u < 2) return nan;
    return std::sqrt(std::max(0.0, (u - 1) / u * (s2 - s1 * s1 / u)));
}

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

    // Pieces for the errors: groups of whole replicas, or with fewer than 8 replicas, time blocks
    // of each (about 16 pieces in all, each at least 8 frames long).
    const std::size_t groups = R >= 8 ? std::min<std::size_t>(R, 32) : R;
    const std::size_t blocks =
        R >= 8 ? 1 : std::clamp<std::size_t>((16 + R - 1) / R, 1, std::max<std::size_t>(n / 8, 1));
    const std::size_t span = n / blocks, P = groups * blocks;
    auto piece = [&](std::size_t r, std::size_t b) { return b * groups + r * groups / R; };

    double mean = 0;
    for (std::size_t t = 0; t < span * blocks; ++t)
        for (std::size_t r = 0; r < R; ++r)
            mean += s.at(t, r, c);
    mean /= static_cast<double>(span * blocks * R);

    // Sums of dx(s) dx(s + t) and origins per piece, t = 0..L.
    const std::size_t L = span / 2;
    std::vector<std::vector<double>> sums(P), origins(P);
    std::vector<double> xsum(P, 0.0), xcount(P, 0.0);
    for (std::size_t p = 0; p < P; ++p) {
        const std::size_t b = p / groups;
        CorrelationSums cs(span, 1, L);
        for (std::size_t r = 0; r < R; ++r) {
            if (piece(r, b) != p) continue;
            cs.add(&s.x[(b * span * R + r) * D + c], R * D, &mean);
            for (std::size_t t = 0; t < span; ++t)
                xsum[p] += s.at(b * span + t, r, c);
            xcount[p] += static_cast<double>(span);
        }
        auto cov = cs.covariances();
        sums[p].resize(L + 1);
        origins[p].resize(L + 1);
        const double k = static_cast<double>(cs.count());
        for (std::size_t t = 0; t <= L; ++t) {
            origins[p][t] = k * static_cast<double>(span - t);
            sums[p][t] = cov[t] * origins[p][t];
        }
    }
    auto rho_without = [&](std::size_t skip) {
        std::vector<double> num(L + 1, 0.0), den(L + 1, 0.0), rho(L + 1, nan);
        for (std::size_t p = 0; p < P; ++p)
            if (p != skip)
                for (std::size_t t = 0; t <= L; ++t)
                    num[t] += sums[p][t], den[t] += origins[p][t];
        if (!(den[0] > 0 && num[0] > 0)) return rho;
        const double c0 = num[0] / den[0];
        for (std::size_t t = 0; t <= L; ++t)
            rho[t] = den[t] > 0 ? num[t] / den[t] / c0 : nan;
        return rho;
    };
    const auto rho = rho_without(P);
    double variance = 0, origins0 = 0;
    for (std::size_t p = 0; p < P; ++p)
        variance += sums[p][0], origins0 += origins[p][0];
    variance /= origins0;
    if (!(variance > 0))
        throw InputError(
            fmt::format("{}: {}: X does not vary, so it has no autocorrelation", s.source, s.name));

    results::Result r;
    r.kind = "kinetics";
    r.variable = s.name + (D > 1 ? " (" + s.components[c] + ")" : "");
    std::string tau_flag = "ok";
    std::size_t M = 0;
    if (o.window) {
        const double w = *o.window / dt;
        if (!(w >= 1) || !std::isfinite(w))
            throw InputError(
                fmt::format("--window {:g}: at least one frame spacing ({:g})", *o.window, dt));
        M = static_cast<std::size_t>(std::llround(w));
        if (M > L)
            throw InputError(fmt::format(
                "--window {:g}: longer than half a piece of the series ({:g}: {} frames of {:g}); "
                "a shorter window, or a longer run",
                *o.window, static_cast<double>(L) * dt, L, dt));
        r.info.emplace_back("window_from", "given");
    } else {
        auto it = integrated_time(rho, 5.0);
        M = std::max<std::size_t>(it.window, 1);
        r.info.emplace_back("window_from", "Sokal's window, c = 5");
        if (!it.converged) tau_flag = "window-unconverged";
    }
    if (tau_flag == "ok" && blocks > 1 && span < 10 * M) tau_flag = "short-pieces";
    const std::size_t Lout = o.max_lag ? std::min(o.max_lag, L) : std::min(L, 3 * M);

    // The jackknife of rho(t), tau, the mean and the variance.
    std::vector<std::vector<double>> rho_out(Lout + 1);
    std::vector<double> tau_out, mean_out, var_out;
    if (P >= 2)
        for (std::size_t p = 0; p < P; ++p) {
            auto rp = rho_without(p);
            for (std::size_t t = 0; t <= Lout; ++t)
                rho_out[t].push_back(rp[t]);
            tau_out.push_back(std::isfinite(rp[M]) ? integral(rp, M, dt) : nan);
            double xs = 0, xc = 0, vs = 0, vc = 0;
            for (std::size_t q = 0; q < P; ++q)
                if (q != p) xs += xsum[q], xc += xcount[q], vs += sums[q][0], vc += origins[q][0];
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
                 {"window", static_cast<double>(M) * dt},
                 {"frame_spacing", dt},
                 {"pieces", static_cast<double>(P)}};
    r.info.emplace_back("tau_flag", tau_flag);
    r.info.emplace_back("tau", "the integral of rho(t) = C(t) / C(0) from 0 to the window");
    r.info.emplace_back("pieces",
                        blocks > 1 ? fmt::format("{} time blocks of each of {} replicas", blocks, R)
                                   : fmt::format("{} groups of replicas", groups));
    if (tau_flag == "window-unconverged")
        r.warnings.push_back(fmt::format(
            "{}: rho(t) does not decay within half the run ({:g}): no window W >= 5 tau(W), so "
            "there is no tau; give --window to compare runs over one window",
            s.name, static_cast<double>(L) * dt));
    if (tau_flag == "short-pieces")
        r.warnings.push_back(fmt::format(
            "{}: the time blocks of the errors ({:g}) are shorter than 10 windows ({:g}): the "
            "errors of tau may be too small; more replicas or a longer run",
            s.name, static_cast<double>(span) * dt, static_cast<double>(M) * dt));

    if (o.states) {
        const double a = o.states->first, b = o.states->second;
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
                const std::size_t p = piece(rep, std::min(t / span, blocks - 1));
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
