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

namespace detail {

// Pieces: `groups` groups of replicas times `blocks` time blocks of `span` frames each. Per
// piece the sums of dx(s) dx(s + t) and the origins, t = 0..L, and the sums of X and their count.
struct KineticsPieces {
    std::size_t groups = 1, blocks = 1, span = 0, P = 1, L = 0;
    std::vector<std::vector<double>> sums, origins;
    std::vector<double> xsum, xcount;
    KineticsPieces() = default;
    KineticsPieces(std::size_t g, std::size_t b, std::size_t n, std::size_t lags)
        : groups(g), blocks(b), span(n / b), P(g * b), L(lags), sums(P, std::vector<double>(L + 1)),
          origins(P, std::vector<double>(L + 1)), xsum(P, 0.0), xcount(P, 0.0) {}
    std::size_t piece(std::size_t r, std::size_t b, std::size_t R) const {
        return b * groups + r * groups / R;
    }
};

// Per piece, in frames: the time whose last state visited was A (B), all time, and the
// transitions A -> B and B -> A, counted frame by frame over the replicas.
struct KineticsTransitions {
    double a = 0, b = 0;
    std::vector<int> last; // per replica: 0 none yet, 1 A, 2 B
    std::vector<double> TA, TB, T, NAB, NBA;
    KineticsTransitions(std::pair<double, double> states, std::size_t R, std::size_t P)
        : a(states.first), b(states.second), last(R, 0), TA(P, 0.0), TB(P, 0.0), T(P, 0.0),
          NAB(P, 0.0), NBA(P, 0.0) {}
    // Frame t: replica r's X at x[r * stride].
    void frame(std::size_t t, const double* x, std::size_t stride, const KineticsPieces& q) {
        const std::size_t R = last.size(), b_ = std::min(t / q.span, q.blocks - 1);
        for (std::size_t rep = 0; rep < R; ++rep) {
            const double v = x[rep * stride];
            const int core = v < a ? 1 : (v > b ? 2 : 0);
            const std::size_t p = q.piece(rep, b_, R);
            int& l = last[rep];
            if (t > 0) {
                T[p] += 1;
                if (l == 1) TA[p] += 1;
                if (l == 2) TB[p] += 1;
            }
            if (core && l && core != l) (core == 2 ? NAB : NBA)[p] += 1;
            if (core) l = core;
        }
    }
};

} // namespace detail

namespace {

using detail::KineticsPieces;
using detail::KineticsTransitions;

std::vector<double> rho_without(const KineticsPieces& q, std::size_t skip) {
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
}

// What the result takes of the series besides the sums.
struct KineticsOf {
    std::string name, source, variable;
    std::size_t n = 0, R = 0;
    double dt = 1, mean = 0;
    bool no_times = false;
    std::size_t half = 0; // n / 2: the lags of rho held whole (streamed: whole.L may be fewer)
};

KineticsOf kinetics_of(const mapping::Series& s, std::size_t c) {
    KineticsOf k;
    k.name = s.name, k.source = s.source;
    k.variable = s.name + (s.dim > 1 ? " (" + s.components[c] + ")" : "");
    k.n = s.frames, k.R = s.replicas, k.half = s.frames / 2;
    k.dt = mapping::time_step(s);
    k.no_times = !s.dt && s.time.empty();
    return k;
}

void check_frames(const std::string& source, std::size_t n) {
    if (n < 8)
        throw InputError(fmt::format("{}: {} frames: the kinetics need at least 8", source, n));
}

// The window M of tau, in frames, from the whole run's rho (lags 0..whole.L), with where it came
// from and the flag of tau.
struct Window {
    std::size_t M = 1;
    std::string from, flag = "ok";
};
Window choose_window(const KineticsOf& s, const KineticsPieces& whole, const KineticsOptions& o) {
    if (!(whole.sums[0][0] / whole.origins[0][0] > 0))
        throw InputError(
            fmt::format("{}: {}: X does not vary, so it has no autocorrelation", s.source, s.name));
    Window w;
    const std::size_t L = whole.L;
    if (o.window) {
        const double f = *o.window / s.dt;
        if (!(f >= 1) || !std::isfinite(f))
            throw InputError(
                fmt::format("--window {:g}: at least one frame spacing ({:g})", *o.window, s.dt));
        w.M = static_cast<std::size_t>(std::llround(f));
        if (w.M > s.half)
            throw InputError(fmt::format("--window {:g}: longer than half the run ({:g}: {} "
                                         "frames of {:g}); a shorter window, or a longer run",
                                         *o.window, static_cast<double>(s.half) * s.dt, s.half,
                                         s.dt));
        if (w.M > L)
            throw InputError(fmt::format(
                "--window {:g}: longer than the {} lags of rho(t) summed streamed ({:g}); give "
                "--max-lag {} or more to sum that many, or hold the series whole (--stream-above "
                "more than its megabytes)",
                *o.window, L, static_cast<double>(L) * s.dt, 3 * w.M));
        w.from = "given";
    } else {
        auto it = integrated_time(rho_without(whole, 1), 5.0);
        w.M = std::max<std::size_t>(it.window, 1);
        w.from = "Sokal's window, c = 5";
        if (!it.converged) w.flag = "window-unconverged";
    }
    return w;
}

// The pieces for the errors: with 8 replicas or more, groups of whole replicas; with fewer,
// time blocks of each, as many as keep a block 20 windows long (at most about 16 pieces; at
// least two blocks, each at least two windows long, where the run allows it).
std::pair<std::size_t, std::size_t> piece_plan(std::size_t R, std::size_t n, std::size_t M) {
    const std::size_t groups = R >= 8 ? std::min<std::size_t>(R, 32) : R;
    std::size_t blocks = 1;
    if (R < 8) {
        const std::size_t most = (16 + R - 1) / R, fit = n / (20 * M), longest = n / (2 * M);
        blocks = std::clamp<std::size_t>(fit, std::min<std::size_t>(2, longest),
                                         std::max<std::size_t>(most, 1));
        blocks = std::max<std::size_t>(std::min(blocks, longest), 1);
    }
    return {groups, blocks};
}

results::Result assemble(const KineticsOf& s, const KineticsOptions& o, const KineticsPieces& whole,
                         Window w, const KineticsPieces& q, const KineticsTransitions* tr) {
    const double dt = s.dt, mean = s.mean;
    const auto rho = rho_without(whole, 1);
    const double variance = whole.sums[0][0] / whole.origins[0][0];
    const std::size_t L = whole.L, M = w.M, P = q.P, span = q.span, blocks = q.blocks;
    results::Result r;
    r.kind = "kinetics";
    r.variable = s.variable;
    r.info.emplace_back("window_from", w.from);
    std::string tau_flag = w.flag;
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
                                                    blocks, static_cast<double>(span) * dt, s.R)
                                      : fmt::format("{} groups of replicas", q.groups));
    if (L < s.half && (tau_flag == "window-unconverged" || (!o.max_lag && 3 * M > L)))
        r.info.emplace_back("rho_lags",
                            fmt::format("summed to at most {} lags (streamed), not to the {} of "
                                        "the series held whole",
                                        L, s.half));
    if (s.no_times) {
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
            "{}: rho(t) does not decay within {} ({:g}): no window W >= 5 tau(W), so "
            "there is no tau; give --window to compare runs over one window",
            s.name, L < s.half ? fmt::format("the {} lags summed", L) : std::string("half the run"),
            static_cast<double>(L) * dt));
    if (tau_flag == "short-pieces")
        r.warnings.push_back(fmt::format(
            "{}: the time blocks of the errors ({:g}) are shorter than 10 windows ({:g}): the "
            "errors (of tau, the mean, the variance and the rates) may be too small; more "
            "replicas or a longer run",
            s.name, static_cast<double>(span) * dt, static_cast<double>(M) * dt));

    if (tr) {
        const double a = tr->a, b = tr->b;
        // Frames to time.
        auto times = [dt](std::vector<double> v) {
            for (auto& x : v)
                x *= dt;
            return v;
        };
        const auto TA = times(tr->TA), TB = times(tr->TB), T = times(tr->T);
        const auto &NAB = tr->NAB, &NBA = tr->NBA;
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

// The pieces of time block b (its groups of replicas) from its frames: replica r's X at frame t
// of the block is x[(t R + r) D]; `mean` is taken out of the products.
void add_block(KineticsPieces& q, std::size_t b, const double* x, std::size_t R, std::size_t D,
               double mean) {
    for (std::size_t p = b * q.groups; p < (b + 1) * q.groups; ++p) {
        CorrelationSums cs(q.span, 1, q.L);
        for (std::size_t r = 0; r < R; ++r) {
            if (q.piece(r, b, R) != p) continue;
            cs.add(x + r * D, R * D, &mean);
            for (std::size_t t = 0; t < q.span; ++t)
                q.xsum[p] += x[(t * R + r) * D];
            q.xcount[p] += static_cast<double>(q.span);
        }
        const auto raw = cs.sums();
        const double k = static_cast<double>(cs.count());
        for (std::size_t t = 0; t <= q.L; ++t) {
            q.origins[p][t] = k * static_cast<double>(q.span - t);
            q.sums[p][t] = raw[t];
        }
    }
}

void check_states(const KineticsOptions& o) {
    if (!o.states) return;
    const double a = o.states->first, b = o.states->second;
    if (!std::isfinite(a) || !std::isfinite(b))
        throw InputError(fmt::format("--states {:g},{:g}: two finite values a,b (A is X < a, "
                                     "B is X > b)",
                                     a, b));
    if (!(a <= b))
        throw InputError(fmt::format("--states {:g},{:g}: A is X < {:g} and B is X > {:g}, so "
                                     "the first must not exceed the second",
                                     a, b, a, b));
}

void check_component(const std::string& source, std::size_t dim, std::size_t c) {
    if (c >= dim)
        throw InputError(
            fmt::format("{}: X has {} components; there is no component {}", source, dim, c + 1));
}

} // namespace

results::Result kinetics(const mapping::Series& s, const KineticsOptions& o) {
    if (s.x.empty())
        throw InputError(s.source + ": " + s.name + ": the kinetics need the values of X");
    check_component(s.source, s.dim, o.component);
    const std::size_t n = s.frames, R = s.replicas, D = s.dim, c = o.component;
    check_frames(s.source, n);
    KineticsOf of = kinetics_of(s, c);
    for (std::size_t t = 0; t < n; ++t)
        for (std::size_t r = 0; r < R; ++r)
            of.mean += s.at(t, r, c);
    of.mean /= static_cast<double>(n * R);

    auto accumulate = [&](std::size_t groups, std::size_t blocks) {
        KineticsPieces q(groups, blocks, n, n / blocks / 2);
        for (std::size_t b = 0; b < blocks; ++b)
            add_block(q, b, &s.x[b * q.span * R * D + c], R, D, of.mean);
        return q;
    };
    // First the whole run, every replica whole: rho(t) to half the run, and the window.
    const KineticsPieces whole = accumulate(1, 1);
    const Window w = choose_window(of, whole, o);
    const auto [groups, blocks] = piece_plan(R, n, w.M);
    const KineticsPieces q = accumulate(groups, blocks);
    check_states(o);
    std::optional<KineticsTransitions> tr;
    if (o.states) {
        tr.emplace(*o.states, R, q.P);
        for (std::size_t t = 0; t < n; ++t)
            tr->frame(t, &s.x[t * R * D + c], D, q);
    }
    return assemble(of, o, whole, w, q, tr ? &*tr : nullptr);
}

KineticsStream::KineticsStream(const KineticsOptions& o, std::size_t frames,
                               std::size_t tau_megabytes)
    : o_(o), expected_(frames), tau_megabytes_(tau_megabytes) {}

KineticsStream::~KineticsStream() = default;

void KineticsStream::survey(const mapping::Series& chunk) {
    if (have_window_) throw std::logic_error("KineticsStream::survey after between");
    const std::size_t c = o_.component;
    if (frames_ == 0) {
        check_component(chunk.source, chunk.dim, c);
        R_ = chunk.replicas, dim_ = chunk.dim, source_ = chunk.source;
        // The groups of replicas of the errors (with 8 or more), else one of them all (the
        // whole run's rho; the errors' time blocks come in the second reading).
        const std::size_t groups = R_ >= 8 ? std::min<std::size_t>(R_, 32) : 1;
        group_of_.resize(R_);
        std::vector<std::size_t> size(groups, 0);
        for (std::size_t r = 0; r < R_; ++r)
            group_of_[r] = r * groups / R_, ++size[group_of_[r]];
        // As many lags as 3 values a lag of each replica in tau_megabytes allow (at least 64,
        // and those asked for), at most half the run.
        std::size_t lags =
            std::max({std::size_t{64}, o_.max_lag,
                      tau_megabytes_ * 1000000 / (24 * std::max<std::size_t>(R_, 1))});
        // A window given: its 3 windows of rho(t) too, in frames by the first chunk's spacing
        // (frames without times: 1). The spacing judged at the end decides the window.
        if (o_.window) {
            double spacing = 1;
            if (chunk.dt)
                spacing = *chunk.dt;
            else if (chunk.time.size() >= 2 && chunk.time[1] > chunk.time[0])
                spacing = chunk.time[1] - chunk.time[0];
            const double w = *o_.window / spacing;
            if (std::isfinite(w) && w > 0 && w < 1e12)
                lags = std::max(lags, static_cast<std::size_t>(std::ceil(3 * w)) + 2);
        }
        for (std::size_t g = 0; g < groups; ++g)
            by_.push_back(std::make_unique<IntegratedTimeStream>(size[g], 1, expected_, lags));
        group_sum_.assign(groups, 0.0);
    }
    if (chunk.replicas != R_ || chunk.dim != dim_ || chunk.x.size() != chunk.frames * R_ * dim_)
        throw std::logic_error("KineticsStream: chunks of another shape");
    if (chunk.x.empty() && chunk.frames > 0)
        throw InputError(chunk.source + ": " + chunk.name + ": the kinetics need the values of X");
    for (std::size_t f = 0; f < chunk.frames; ++f)
        for (std::size_t r = 0; r < R_; ++r) {
            const double v = chunk.x[(f * R_ + r) * dim_ + c];
            sum_ += v;
            group_sum_[group_of_[r]] += v;
        }
    // Each group's replicas are consecutive: its values of the chunk, frame by frame.
    for (std::size_t g = 0, r0 = 0; g < by_.size(); ++g) {
        std::size_t r1 = r0;
        while (r1 < R_ && group_of_[r1] == g)
            ++r1;
        const std::size_t w = r1 - r0;
        buf_.resize(chunk.frames * w);
        for (std::size_t f = 0; f < chunk.frames; ++f)
            for (std::size_t r = r0; r < r1; ++r)
                buf_[f * w + (r - r0)] = chunk.x[(f * R_ + r) * dim_ + c];
        by_[g]->add(buf_.data(), chunk.frames);
        r0 = r1;
    }
    frames_ += chunk.frames;
}

void KineticsStream::between(const mapping::Series& header) {
    check_frames(source_, frames_);
    const std::size_t n = frames_, R = R_;
    KineticsOf of = kinetics_of(header, o_.component);
    dt_ = of.dt;
    const double mean = sum_ / static_cast<double>(n * R);
    // The whole run's sums of products: every group's, about the mean of all.
    std::vector<std::vector<double>> by_group;
    for (auto& g : by_)
        by_group.push_back(g->products_about({mean})[0]);
    const std::size_t L = by_group.front().size() - 1;
    whole_ = std::make_unique<KineticsPieces>(1, 1, n, L);
    for (std::size_t t = 0; t <= L; ++t) {
        for (const auto& g : by_group)
            whole_->sums[0][t] += g[t];
        whole_->origins[0][t] = static_cast<double>(R * (n - t));
    }
    of.mean = mean;
    const Window w = choose_window(of, *whole_, o_);
    window_ = w.M, window_from_ = w.from, window_flag_ = w.flag;
    const auto [groups, blocks] = piece_plan(R, n, w.M);
    if (R >= 8) {
        // Groups of replicas over the whole run: the first reading's.
        if (groups != by_.size() || blocks != 1)
            throw std::logic_error("KineticsStream: groups changed");
        pieces_ = std::make_unique<KineticsPieces>(groups, 1, n, L);
        std::vector<double> size(groups, 0.0);
        for (std::size_t r = 0; r < R; ++r)
            size[group_of_[r]] += 1;
        for (std::size_t g = 0; g < groups; ++g) {
            for (std::size_t t = 0; t <= L; ++t) {
                pieces_->sums[g][t] = by_group[g][t];
                pieces_->origins[g][t] = size[g] * static_cast<double>(n - t);
            }
            pieces_->xsum[g] = group_sum_[g];
            pieces_->xcount[g] = size[g] * static_cast<double>(n);
        }
    } else {
        // Time blocks of each replica (at least one): counted as the blocks come.
        pieces_ = std::make_unique<KineticsPieces>(groups, blocks, n, n / blocks / 2);
        block_.assign(pieces_->span * R, 0.0);
    }
    by_.clear();
    check_states(o_);
    if (o_.states) tr_ = std::make_unique<KineticsTransitions>(*o_.states, R, pieces_->P);
    have_window_ = true;
}

void KineticsStream::close_block() {
    // As kinetics() does for the block held whole: a piece per replica.
    add_block(*pieces_, block_index_, block_.data(), R_, 1,
              sum_ / static_cast<double>(frames_ * R_));
    ++block_index_, block_fill_ = 0;
}

void KineticsStream::count(const mapping::Series& chunk) {
    if (!have_window_) throw std::logic_error("KineticsStream::count before between");
    if (chunk.replicas != R_ || chunk.dim != dim_ || chunk.x.size() != chunk.frames * R_ * dim_)
        throw std::logic_error("KineticsStream: chunks of another shape");
    if (counted_ + chunk.frames > frames_)
        throw InputError(fmt::format("{}: the second reading gives more than the {} frames of "
                                     "the first (the file changed in between?)",
                                     chunk.source, frames_));
    const std::size_t c = o_.component, R = R_;
    const auto& q = *pieces_;
    for (std::size_t f = 0; f < chunk.frames; ++f) {
        const std::size_t t = counted_ + f;
        const double* row = &chunk.x[f * R * dim_ + c];
        if (tr_) tr_->frame(t, row, dim_, q);
        if (R < 8 && t < q.blocks * q.span) {
            for (std::size_t r = 0; r < R; ++r)
                block_[block_fill_ * R + r] = row[r * dim_];
            if (++block_fill_ == q.span) close_block();
        }
    }
    counted_ += chunk.frames;
}

results::Result KineticsStream::finish(const mapping::Series& header) {
    if (!have_window_ || counted_ != frames_)
        throw InputError(fmt::format("the second reading of the series gave {} frames, the first "
                                     "{} (the file changed in between?)",
                                     counted_, frames_));
    if (R_ < 8 && block_index_ != pieces_->blocks)
        throw std::logic_error("KineticsStream: a time block not closed");
    KineticsOf of = kinetics_of(header, o_.component);
    of.mean = sum_ / static_cast<double>(frames_ * R_);
    of.n = frames_;
    Window w;
    w.M = window_, w.from = window_from_, w.flag = window_flag_;
    return assemble(of, o_, *whole_, w, *pieces_, tr_.get());
}

} // namespace cg::estimators
