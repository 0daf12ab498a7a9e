// The Fokker-Planck SDE integrator (issue 15) on exact cases: the OU propagator, the stationary
// density of a double well, a mean first-passage time, and multiplicative noise, where the Ito
// term decides the answer.
#include "core/error.hpp"
#include "model/fokker_planck_model.hpp"
#include "sim/fokker_planck.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <numeric>
#include <random>

using namespace cg;

namespace {

sim::FokkerPlanckModel tabulate(double lo, double hi, std::size_t n,
                                const std::function<double(double)>& F,
                                const std::function<double(double)>& D,
                                const std::function<double(double)>& dF,
                                const std::function<double(double)>& dD) {
    sim::FokkerPlanckModel m;
    m.lo = lo, m.hi = hi;
    for (std::size_t i = 0; i < n; ++i) {
        const double x = lo + (hi - lo) * static_cast<double>(i) / static_cast<double>(n - 1);
        m.F.push_back(F(x)), m.D.push_back(D(x)), m.dF.push_back(dF(x)), m.dD.push_back(dD(x));
    }
    return m;
}

struct Moments {
    double mean = 0, var = 0, mean_error = 0, var_error = 0;
};

// Mean and variance over independent values, with their standard errors.
Moments moments(const std::vector<double>& v) {
    const double n = static_cast<double>(v.size());
    Moments m;
    m.mean = std::accumulate(v.begin(), v.end(), 0.0) / n;
    double m2 = 0, m4 = 0;
    for (double x : v)
        m2 += (x - m.mean) * (x - m.mean), m4 += std::pow(x - m.mean, 4);
    m.var = m2 / (n - 1);
    m.mean_error = std::sqrt(m.var / n);
    m.var_error = std::sqrt((m4 / n - m.var * m.var) / n);
    return m;
}

} // namespace

// OU: F = k x^2 / 2, D constant. From x0 the propagator is Gaussian with mean x0 e^{-kDt} and
// variance (1 - e^{-2kDt}) / k. Both schemes, 20000 walkers, dt = 1e-3.
TEST(FokkerPlanck, OrnsteinUhlenbeckPropagator) {
    const double k = 2, D = 0.5, x0 = 1.5, t = 0.4;
    auto m = tabulate(
        -8, 8, 801, [&](double x) { return k * x * x / 2; }, [&](double) { return D; },
        [&](double x) { return k * x; }, [](double) { return 0.0; });
    for (auto scheme : {sim::FokkerPlanckOptions::Scheme::euler_maruyama,
                        sim::FokkerPlanckOptions::Scheme::leimkuhler_matthews}) {
        sim::FokkerPlanckOptions o;
        o.scheme = scheme;
        o.dt = 1e-3;
        o.steps = 400;
        o.every = 0;
        auto run = sim::run_fokker_planck(m, std::vector<double>(20000, x0), o);
        auto s = moments(run.final_x);
        const double mean = x0 * std::exp(-k * D * t), var = (1 - std::exp(-2 * k * D * t)) / k;
        EXPECT_NEAR(s.mean, mean, 4 * s.mean_error) << static_cast<int>(scheme);
        EXPECT_NEAR(s.var, var, 4 * s.var_error + 0.01 * var) << static_cast<int>(scheme);
    }
}

// The double well F = 2 (x^2 - 1)^2 (barrier 2 kT): the stationary <x^2> and the fraction of
// time beyond |x| > 1.2, against quadratures of exp(-F). Leimkuhler-Matthews at a step where
// Euler-Maruyama's first-order bias shows.
TEST(FokkerPlanck, DoubleWellStationaryDensity) {
    auto F = [](double x) { return 2 * (x * x - 1) * (x * x - 1); };
    auto dF = [](double x) { return 8 * x * (x * x - 1); };
    auto m = tabulate(
        -3, 3, 3001, F, [](double) { return 1.0; }, dF, [](double) { return 0.0; });
    double z = 0, zx2 = 0, zout = 0;
    for (int i = 0; i <= 60000; ++i) {
        const double x = -3 + 6.0 * i / 60000, p = std::exp(-F(x));
        z += p, zx2 += p * x * x, zout += std::abs(x) > 1.2 ? p : 0;
    }
    const double x2 = zx2 / z, out = zout / z;
    auto measure = [&](sim::FokkerPlanckOptions::Scheme scheme, double dt) {
        sim::FokkerPlanckOptions o;
        o.scheme = scheme;
        o.dt = dt;
        o.steps = static_cast<std::size_t>(200 / dt);
        o.every = static_cast<std::size_t>(0.5 / dt);
        o.seed = 5;
        o.threads = 2;
        std::vector<double> start(256);
        for (std::size_t w = 0; w < start.size(); ++w)
            start[w] = w % 2 ? 1.0 : -1.0;
        auto run = sim::run_fokker_planck(m, start, o);
        // Per walker (independent): the time averages after 20 time units.
        std::vector<double> a, b;
        for (std::size_t w = 0; w < run.walkers; ++w) {
            double s2 = 0, so = 0, n = 0;
            for (std::size_t f = 40; f < run.frames; ++f) {
                const double x = run.x[f * run.walkers + w];
                s2 += x * x, so += std::abs(x) > 1.2, n += 1;
            }
            a.push_back(s2 / n), b.push_back(so / n);
        }
        return std::pair{moments(a), moments(b)};
    };
    auto [lm2, lmo] = measure(sim::FokkerPlanckOptions::Scheme::leimkuhler_matthews, 0.02);
    std::printf("<x^2> exact %.5f; LM dt 0.02 %.5f +- %.5f\n", x2, lm2.mean, lm2.mean_error);
    EXPECT_NEAR(lm2.mean, x2, 4 * lm2.mean_error);
    EXPECT_NEAR(lmo.mean, out, 4 * lmo.mean_error);
    // Euler-Maruyama at the same step is biased (its variance of x grows with dt).
    auto [em2, emo] = measure(sim::FokkerPlanckOptions::Scheme::euler_maruyama, 0.02);
    EXPECT_GT(std::abs(em2.mean - x2), 4 * em2.mean_error) << "EM's first-order bias at dt 0.02";
    // and converges at a step ten times smaller.
    auto [em2s, emos] = measure(sim::FokkerPlanckOptions::Scheme::euler_maruyama, 0.002);
    std::printf("EM dt 0.02 %.5f +- %.5f; EM dt 0.002 %.5f +- %.5f\n", em2.mean, em2.mean_error,
                em2s.mean, em2s.mean_error);
    EXPECT_NEAR(em2s.mean, x2, 4 * em2s.mean_error + 0.003 * x2);
    EXPECT_NEAR(emos.mean, out, 4 * emos.mean_error + 0.003);
}

// Mean first-passage time over a 3 kT barrier, F = 3 (x^2 - 1)^2, from -1 to the absorbing
// +1 with a reflecting wall at -2.5, D(x) = 0.5 + 0.2 x^2 (the Ito term in the drift): against
// the exact double integral.
TEST(FokkerPlanck, MeanFirstPassageTimeOverABarrier) {
    auto F = [](double x) { return 3 * (x * x - 1) * (x * x - 1); };
    auto dF = [](double x) { return 12 * x * (x * x - 1); };
    auto D = [](double x) { return 0.5 + 0.2 * x * x; };
    auto dD = [](double x) { return 0.4 * x; };
    auto m = tabulate(-2.5, 1.0, 3501, F, D, dF, dD);
    sim::FokkerPlanckOptions o;
    o.dt = 2e-4;
    o.steps = 2000000; // far beyond the mean time
    o.every = 0;
    o.upper = sim::FokkerPlanckOptions::Boundary::absorbing;
    o.threads = 2;
    auto run = sim::run_fokker_planck(m, std::vector<double>(1000, -1.0), o);
    std::vector<double> t;
    for (double e : run.exit_time) {
        ASSERT_TRUE(std::isfinite(e)) << "every walker crosses within the run";
        t.push_back(e);
    }
    const double exact = sim::mean_first_passage_time(F, D, -2.5, -1.0, 1.0);
    auto s = moments(t);
    std::printf("MFPT %.4g +- %.2g, exact %.4g\n", s.mean, s.mean_error, exact);
    EXPECT_NEAR(s.mean, exact, 3 * s.mean_error + 0.02 * exact) << "exact " << exact;
}

// Multiplicative noise: F = x^2 / 2, D = 0.2 (1 + x^2 / 2). With the Ito term D' the walkers
// sample exp(-F): <x^2> = 1. Without it they sample exp(-F) / D, whose <x^2> is about 0.6:
// the test fails if the term is missing.
TEST(FokkerPlanck, MultiplicativeNoiseNeedsTheItoTerm) {
    auto m = tabulate(
        -7, 7, 1401, [](double x) { return x * x / 2; },
        [](double x) { return 0.2 * (1 + x * x / 2); }, [](double x) { return x; },
        [](double x) { return 0.2 * x; });
    auto second_moment = [&](bool ito) {
        sim::FokkerPlanckOptions o;
        o.dt = 2e-3;
        o.steps = 100000;
        o.every = 250;
        o.ito = ito;
        o.threads = 2;
        auto run = sim::run_fokker_planck(m, std::vector<double>(128, 0.0), o);
        std::vector<double> per;
        for (std::size_t w = 0; w < run.walkers; ++w) {
            double s = 0, n = 0;
            for (std::size_t f = 40; f < run.frames; ++f)
                s += std::pow(run.x[f * run.walkers + w], 2), n += 1;
            per.push_back(s / n);
        }
        return moments(per);
    };
    auto with = second_moment(true), without = second_moment(false);
    std::printf("<x^2> with the Ito term %.4f +- %.4f, without %.4f +- %.4f\n", with.mean,
                with.mean_error, without.mean, without.mean_error);
    EXPECT_NEAR(with.mean, 1.0, 4 * with.mean_error + 0.01);
    EXPECT_LT(without.mean, 1.0 - 10 * without.mean_error) << "exp(-F)/D has a smaller <x^2>";
}

TEST(FokkerPlanck, BadModelsAndOptionsAreErrors) {
    sim::FokkerPlanckModel m;
    m.lo = 0, m.hi = 1, m.F = {0, 0, 0}, m.D = {1, 0, 1};
    EXPECT_THROW(m.validate(), InputError);
    m.D = {1, 2, 1};
    sim::FokkerPlanckOptions o;
    o.scheme = sim::FokkerPlanckOptions::Scheme::leimkuhler_matthews;
    EXPECT_THROW(sim::run_fokker_planck(m, {0.5}, o), InputError); // D is not constant
    o.scheme = sim::FokkerPlanckOptions::Scheme::euler_maruyama;
    EXPECT_THROW(sim::run_fokker_planck(m, {1.5}, o), InputError); // outside
    o.lower = sim::FokkerPlanckOptions::Boundary::periodic;
    EXPECT_THROW(sim::run_fokker_planck(m, {0.5}, o), InputError); // one periodic end
}

namespace cg {
namespace {

// The model's smoothing and its draws: the spread of models drawn from the fit's uncertainty is
// the fit's error band, and their mean is the fit.
TEST(ModelFit, DrawsSpreadAsTheFitsErrors) {
    std::mt19937_64 noise(4);
    std::normal_distribution<double> g;
    std::vector<double> x, y, e;
    for (int i = 0; i < 40; ++i) {
        x.push_back(0.1 * i + 0.05);
        e.push_back(0.05 + 0.05 * (i % 3));
        y.push_back(std::sin(x.back()) + e.back() * g(noise));
    }
    const std::vector<double> at{0.5, 2.0, 3.5};
    const auto best = model::smooth(x, y, e, 0.0, 4.0, at);
    std::vector<double> s1(at.size(), 0.0), s2(at.size(), 0.0);
    const int draws = 400;
    std::mt19937_64 rng(9);
    for (int k = 0; k < draws; ++k) {
        const auto d = model::smooth(x, y, e, 0.0, 4.0, at, &rng);
        for (std::size_t i = 0; i < at.size(); ++i)
            s1[i] += d.value[i], s2[i] += d.value[i] * d.value[i];
    }
    for (std::size_t i = 0; i < at.size(); ++i) {
        const double mean = s1[i] / draws, sd = std::sqrt(s2[i] / draws - mean * mean);
        EXPECT_NEAR(mean, best.value[i], 4 * best.error[i] / std::sqrt(draws)) << at[i];
        // The standard deviation of 400 draws is within 7 % of the truth at 2 sigma.
        EXPECT_NEAR(sd, best.error[i], 0.12 * best.error[i]) << at[i];
        EXPECT_NEAR(best.value[i], std::sin(at[i]), 4 * best.error[i]) << at[i];
    }
}

} // namespace
} // namespace cg

namespace cg {
namespace {

// The model's F reproduces the histogram's bin populations also at a steep wall, where a spline
// through -ln(bin mean density) at the bin centres does not (it put twice the population into
// the wall bin of a distance in a liquid).
TEST(ModelFit, BinPopulationsAtAWall) {
    auto U = [](double x) { return 4 * (std::pow(x, -12) - std::pow(x, -6)) + 0.5 * x; };
    const double w = 0.1, x0 = 0.8;
    const std::size_t bins = 25;
    results::Result h;
    h.kind = "histogram";
    auto& hx = h.add_column("x");
    auto& dens = h.add_column("density");
    auto& derr = h.add_column("density_error");
    double total = 0;
    for (std::size_t b = 0; b < bins; ++b) {
        double p = 0;
        for (int k = 0; k < 1000; ++k)
            p += std::exp(-U(x0 + w * (static_cast<double>(b) + (k + 0.5) / 1000))) * w / 1000;
        hx.push_back(x0 + w * (static_cast<double>(b) + 0.5));
        dens.push_back(p);
        total += p;
    }
    for (auto& d : dens)
        d /= total * w;
    for (double d : dens)
        derr.push_back(0.02 * d);
    results::Result prop;
    prop.kind = "propagator";
    auto& px = prop.add_column("x");
    auto& pd = prop.add_column("D");
    auto& pe = prop.add_column("D_error");
    for (std::size_t b = 1; b < bins; ++b)
        px.push_back(x0 + w * static_cast<double>(b)), pd.push_back(0.1), pe.push_back(0.005);
    prop.labels.emplace_back("flag", std::vector<std::string>(bins - 1, "ok"));
    model::ModelOptions o;
    o.nodes = 2001;
    const auto m = model::fit_model({h, prop}, o);
    const auto& x = m.column("x");
    const auto& F = m.column("F");
    // The model's population of each bin: trapezoids of exp(-F) on its nodes.
    std::vector<double> pop(bins, 0.0);
    double z = 0;
    for (std::size_t i = 0; i + 1 < x.size(); ++i) {
        const double a = 0.5 * (x[i + 1] - x[i]) * (std::exp(-F[i]) + std::exp(-F[i + 1]));
        const auto b = static_cast<std::size_t>((0.5 * (x[i] + x[i + 1]) - x0) / w);
        if (b < bins) pop[b] += a;
        z += a;
    }
    for (std::size_t b = 0; b < bins; ++b)
        EXPECT_NEAR(pop[b] / z, dens[b] * w, 3 * derr[b] * w + 1e-4) << "bin " << b;
}

} // namespace
} // namespace cg
