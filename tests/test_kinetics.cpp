// cg kinetics on exact cases: an AR(1) (the sampled OU process, rho(t) = a^t exactly) for rho
// and tau and their errors; a two-state Markov chain (switching probabilities per frame known)
// for the transition rates; and the refusals.
#include "core/error.hpp"
#include "estimators/kinetics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace cg {
namespace {

using estimators::KineticsOptions;
using mapping::Series;

Series ar1(double a, std::size_t frames, std::size_t replicas, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> g;
    Series s;
    s.name = "ar1";
    s.source = "test";
    s.components = {"x"};
    s.replicas = replicas;
    s.frames = frames;
    s.dt = 0.5;
    s.x.resize(frames * replicas);
    const double b = std::sqrt(1 - a * a);
    for (std::size_t r = 0; r < replicas; ++r) {
        double x = g(rng);
        for (std::size_t t = 0; t < frames; ++t) {
            s.x[t * replicas + r] = x;
            x = a * x + b * g(rng);
        }
    }
    return s;
}

// The trapezoid integral of a^t from 0 to M frames, times dt.
double exact_tau(double a, std::size_t M, double dt) {
    double sum = 0.5 + 0.5 * std::pow(a, static_cast<double>(M));
    for (std::size_t t = 1; t < M; ++t)
        sum += std::pow(a, static_cast<double>(t));
    return sum * dt;
}

TEST(Kinetics, CorrelationTimeOfAnOuProcessWithHonestErrors) {
    // tau_exp = 10 frames; 16 replicas (pieces = replicas) and 2 replicas (time blocks).
    const double a = std::exp(-0.1);
    for (std::size_t replicas : {16u, 2u}) {
        int within2 = 0, runs = 30;
        double mean_err = 0;
        for (int seed = 1; seed <= runs; ++seed) {
            auto s = ar1(a, replicas == 16 ? 4000 : 32000, replicas, 100 * replicas + seed);
            auto r = estimators::kinetics(s, KineticsOptions{});
            ASSERT_EQ(r.note("tau_flag"), "ok");
            const std::size_t M = static_cast<std::size_t>(std::llround(r.scalar("window") / 0.5));
            const double exact = exact_tau(a, M, 0.5);
            const double v = r.scalar("tau"), e = r.scalar("tau_error");
            ASSERT_GT(e, 0);
            within2 += std::abs(v - exact) <= 2 * e;
            mean_err += e / exact / runs;
            // rho(t) at one exponential time, and the variance (1 exactly).
            EXPECT_NEAR(r.column("rho")[10], std::exp(-1.0), 5 * r.column("rho_error")[10]);
            EXPECT_NEAR(r.scalar("variance"), 1.0, 5 * r.scalar("variance_error"));
        }
        // 95 % expected; at most 4 of 30 outside has a chance below 1e-3 when the errors are right,
        // and errors a factor 2 too small would put about a third outside.
        EXPECT_GE(within2, 26) << replicas << " replicas";
        EXPECT_LT(mean_err, 0.1);
    }
}

TEST(Kinetics, GivenWindowIsUsedAndChecked) {
    auto s = ar1(std::exp(-0.1), 2000, 8, 7);
    KineticsOptions o;
    o.window = 10.0; // 20 frames of 0.5
    auto r = estimators::kinetics(s, o);
    EXPECT_EQ(r.scalar("window"), 10.0);
    EXPECT_NEAR(r.scalar("tau"), exact_tau(std::exp(-0.1), 20, 0.5), 4 * r.scalar("tau_error"));
    EXPECT_EQ(r.rows(), 61u); // lags 0..3 W
    o.window = 600.0;         // 1200 frames: beyond half the run
    try {
        estimators::kinetics(s, o);
        FAIL() << "a window beyond half the run";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("--window 600"), std::string::npos) << e.what();
    }
}

TEST(Kinetics, UndecayedCorrelationHasNoTau) {
    // tau_exp = 2000 frames in a run of 3000: no window satisfies M >= 5 tau(M).
    auto s = ar1(std::exp(-1.0 / 2000), 3000, 8, 3);
    auto r = estimators::kinetics(s, KineticsOptions{});
    EXPECT_EQ(r.note("tau_flag"), "window-unconverged");
    EXPECT_TRUE(std::isnan(r.scalar("tau")));
    EXPECT_FALSE(r.warnings.empty());
}

// A two-state chain: x = -1 (A) or +1 (B), switching A->B with probability p per frame and
// B->A with q. The expected N_AB / T_A is p / dt.
Series telegraph(double p, double q, std::size_t frames, std::size_t replicas, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u;
    Series s;
    s.name = "two states";
    s.source = "test";
    s.components = {"x"};
    s.replicas = replicas;
    s.frames = frames;
    s.dt = 0.1;
    s.x.resize(frames * replicas);
    for (std::size_t r = 0; r < replicas; ++r) {
        double x = u(rng) < q / (p + q) ? -1 : 1;
        for (std::size_t t = 0; t < frames; ++t) {
            s.x[t * replicas + r] = x;
            if (x < 0 && u(rng) < p)
                x = 1;
            else if (x > 0 && u(rng) < q)
                x = -1;
        }
    }
    return s;
}

TEST(Kinetics, RatesOfATwoStateChain) {
    const double p = 0.002, q = 0.005;
    int within2 = 0, runs = 20;
    for (int seed = 1; seed <= runs; ++seed) {
        auto s = telegraph(p, q, 20000, 16, seed);
        KineticsOptions o;
        o.states = std::make_pair(-0.5, 0.5);
        auto r = estimators::kinetics(s, o);
        ASSERT_EQ(r.note("rate_flag"), "ok");
        within2 += std::abs(r.scalar("rate_AB") - p / 0.1) <= 2 * r.scalar("rate_AB_error");
        within2 += std::abs(r.scalar("rate_BA") - q / 0.1) <= 2 * r.scalar("rate_BA_error");
        EXPECT_NEAR(r.scalar("lifetime_A"), 0.1 / p, 5 * r.scalar("lifetime_A_error"));
        EXPECT_NEAR(r.scalar("fraction_A"), q / (p + q), 5 * r.scalar("fraction_A_error"));
        // Every switch is a transition: hops per replica and unit time.
        EXPECT_NEAR(r.scalar("hop_rate"),
                    (r.scalar("transitions_AB") + r.scalar("transitions_BA")) / (16 * 19999 * 0.1),
                    1e-12);
    }
    EXPECT_GE(within2, 34); // of 40
}

TEST(Kinetics, FewOrNoTransitionsAreFlagged) {
    KineticsOptions o;
    o.states = std::make_pair(-0.5, 0.5);
    auto few = estimators::kinetics(telegraph(0.0002, 0.0002, 4000, 8, 1), o);
    EXPECT_EQ(few.note("rate_flag"), "few-transitions");
    o.states = std::make_pair(-0.5, 5.0); // B is never reached
    auto none = estimators::kinetics(telegraph(0.002, 0.002, 4000, 8, 1), o);
    EXPECT_EQ(none.note("rate_flag"), "no-transitions");
    EXPECT_EQ(none.scalar("transitions_AB"), 0.0);
    o.states = std::make_pair(0.5, -0.5);
    EXPECT_THROW(estimators::kinetics(telegraph(0.002, 0.002, 400, 8, 1), o), InputError);
}

// The series in chunks of `chunk` frames, read twice by KineticsStream (`tau_megabytes`: the
// lags its first reading sums).
results::Result streamed(const Series& s, const KineticsOptions& o, std::size_t tau_megabytes,
                         std::size_t chunk = 256) {
    estimators::KineticsStream stream(o, s.frames, tau_megabytes);
    auto piece = [&](std::size_t t0, std::size_t k) {
        Series c = s;
        c.frames = k;
        c.x.assign(s.x.begin() + static_cast<std::ptrdiff_t>(t0 * s.replicas),
                   s.x.begin() + static_cast<std::ptrdiff_t>((t0 + k) * s.replicas));
        return c;
    };
    for (std::size_t t = 0; t < s.frames; t += chunk)
        stream.survey(piece(t, std::min(chunk, s.frames - t)));
    Series header = s;
    header.x.clear();
    stream.between(header);
    for (std::size_t t = 0; t < s.frames; t += chunk)
        stream.count(piece(t, std::min(chunk, s.frames - t)));
    return stream.finish(header);
}

double worst_difference(const results::Result& a, const results::Result& b) {
    double w = 0;
    for (const auto& [name, x] : a.columns) {
        const auto& y = b.column(name);
        EXPECT_EQ(x.size(), y.size()) << name;
        double big = 0;
        for (double v : x)
            big = std::max(big, std::abs(v));
        for (std::size_t k = 0; k < std::min(x.size(), y.size()); ++k)
            if (std::isfinite(x[k]) || std::isfinite(y[k]))
                w = std::max(w, std::abs(x[k] - y[k]) / (big > 0 ? big : 1));
    }
    for (const auto& [name, v] : a.scalars)
        if (std::isfinite(v) || std::isfinite(b.scalar(name)))
            w = std::max(w, std::abs(v - b.scalar(name)) / (v != 0 ? std::abs(v) : 1));
    return w;
}

// Streamed, the kinetics are those of the series held whole: with many replicas (the groups of
// the errors from the first reading) and with few (time blocks, from the second), with rates.
// Summed to fewer lags than half the run (64 here, and 3 windows where a window is given),
// rho(t) and tau are the same where Sokal's window falls within them; where it does not, the
// result says so, and does not give a tau that the series held whole would have given otherwise.
TEST(Kinetics, StreamedEqualsHeldWhole) {
    KineticsOptions o;
    o.states = std::make_pair(-0.5, 0.5);
    for (std::size_t replicas : {1, 3, 16, 40}) {
        const Series s = ar1(0.7, 6000, replicas, 5 + replicas);
        const auto held = estimators::kinetics(s, o);
        for (std::size_t mb : {0, 256}) {
            const auto r = streamed(s, o, mb, 100);
            EXPECT_LT(worst_difference(held, r), 1e-12) << replicas << " replicas, " << mb;
            EXPECT_EQ(held.note("pieces"), r.note("pieces"));
            EXPECT_EQ(held.note("tau_flag"), r.note("tau_flag"));
            EXPECT_EQ(r.note("rho_lags"), "");
        }
    }
    // tau about 200 frames: its window (about 1000) beyond 64 lags.
    const Series slow = ar1(0.995, 20000, 8, 3);
    const auto held = estimators::kinetics(slow, {});
    ASSERT_EQ(held.note("tau_flag"), "ok");
    const auto r = streamed(slow, {}, 0);
    EXPECT_EQ(r.note("tau_flag"), "window-unconverged");
    EXPECT_TRUE(std::isnan(r.scalar("tau")));
    EXPECT_NE(r.note("rho_lags").find("summed to at most 64 lags (streamed)"), std::string::npos)
        << r.note("rho_lags");
    // A window given: its 3 windows of rho(t) are summed, whatever the budget: the same as held.
    KineticsOptions given;
    for (double w : {10.0, 20.0, 100.0}) { // 20, 40 and 200 frames of 0.5
        given.window = w;
        EXPECT_LT(worst_difference(estimators::kinetics(slow, given), streamed(slow, given, 0)),
                  1e-12)
            << "window " << w;
    }
}

} // namespace
} // namespace cg
