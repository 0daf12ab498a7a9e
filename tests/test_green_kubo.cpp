// Green-Kubo on exact cases: the OU velocity (D = sigma^2 / gamma), a flux with a known
// spectrum, a bounded variable (the plateau problem), and the calibration of the error bars.
#include "estimators/green_kubo.hpp"

#include "core/error.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

using namespace cg;

namespace {

// R replicas of an exactly sampled OU "velocity" v: v_{t+1} = a v_t + sqrt(1 - a^2) sigma xi.
// As a flux (Ẋ of the position), its integral is D = dt sigma^2 (1 + a) / (2 (1 - a)) for the
// trapezoid rule on the sampled correlation sigma^2 a^|k|, -> sigma^2 / gamma as dt -> 0.
mapping::Series ou_flux(std::size_t T, std::size_t R, double a, double sigma, unsigned seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0, 1);
    mapping::Series s;
    s.name = "OU";
    s.components = {"x"};
    s.frames = T;
    s.replicas = R;
    s.dt = 0.1;
    s.x.assign(T * R, 0.0);
    s.xdot.resize(T * R);
    std::vector<double> v(R);
    for (auto& x : v)
        x = sigma * n(rng);
    for (std::size_t t = 0; t < T; ++t)
        for (std::size_t r = 0; r < R; ++r) {
            if (t) v[r] = a * v[r] + std::sqrt(1 - a * a) * sigma * n(rng);
            s.xdot[t * R + r] = v[r];
        }
    s.xdot_route = "test";
    return s;
}

double exact_D(double a, double sigma, double dt) {
    return dt * sigma * sigma * (1 + a) / (2 * (1 - a));
}

} // namespace

TEST(GreenKubo, OrnsteinUhlenbeckBothMethods) {
    const double a = std::exp(-0.1 * 0.5), sigma = 1.3; // gamma = 0.5, dt = 0.1
    auto s = ou_flux(20000, 16, a, sigma, 1);
    estimators::GreenKuboOptions o;
    o.max_lag = 400; // 20 correlation times
    auto r = estimators::green_kubo(s, o);
    const double D = exact_D(a, sigma, 0.1);
    EXPECT_EQ(r.note("D_flag"), "ok");
    EXPECT_NEAR(r.scalar("D_plateau"), D, 3 * r.scalar("D_plateau_error"));
    // The periodogram estimates the discrete-time spectrum at 0, i.e. dt sigma^2 (1+a)/(1-a) / 2.
    EXPECT_NEAR(r.scalar("D_spectral"), D, 3 * r.scalar("D_spectral_error"));
    EXPECT_LT(r.scalar("D_plateau_error"), 0.1 * D);
    // sigma(tau) of a Gaussian flux: var I(tau) ~ 4 I^2 tau / T per series, over the number of
    // series (SPEC §4). 64 replicas: the spread itself is then known to about 9 %.
    auto many = estimators::green_kubo(ou_flux(20000, 64, a, sigma, 3), o);
    const auto& err = many.column("D_error");
    double predicted = std::sqrt(4 * D * D * 30.0 / (20000 * 0.1) / 64);
    EXPECT_NEAR(err[300], predicted, 0.25 * predicted);
}

TEST(GreenKubo, BoundedVariableShowsThePlateauProblem) {
    // X is an OU process itself (bounded, stationary) and its flux is Ẋ: the running integral of
    // <Ẋ(0) Ẋ(t)> tends to zero (eq. 58). Build Ẋ from X by differences: the integral of the
    // flux correlation is <Ẋ(0) (X(t) - X(0))>, which goes to zero for t >> 1/gamma.
    std::mt19937_64 rng(2);
    std::normal_distribution<double> n(0, 1);
    // v relaxes in about 1.4 frames, x (held by a weak spring) in about 700: a clear plateau in
    // between, then the decay to zero.
    const std::size_t T = 40000, R = 16;
    mapping::Series s;
    s.name = "bounded";
    s.components = {"x"};
    s.frames = T;
    s.replicas = R;
    s.dt = 0.1;
    s.x.resize(T * R);
    s.xdot.resize(T * R);
    std::vector<double> x(R), v(R);
    for (auto& z : x)
        z = n(rng);
    for (std::size_t t = 0; t < T; ++t)
        for (std::size_t r = 0; r < R; ++r) {
            v[r] = 0.3 * v[r] + n(rng) - 0.01 * x[r];
            x[r] += 0.1 * v[r];
            s.x[t * R + r] = x[r];
            s.xdot[t * R + r] = v[r];
        }
    estimators::GreenKuboOptions o;
    o.max_lag = 6000;
    auto r = estimators::green_kubo(s, o);
    EXPECT_EQ(r.note("D_flag"), "plateau-problem") << r.note("D_flag");
    // The spectral estimate of a bounded variable's flux is zero at w -> 0 (S(0) = 0), unlike the
    // plateau: the disagreement is itself reported.
    EXPECT_GT(r.scalar("D_plateau"), 0.0);
    EXPECT_FALSE(r.warnings.empty());
}

TEST(GreenKubo, ErrorBarsAreCalibratedOnOU) {
    // Over many seeds, |estimate - exact| < 1 sigma in about 68 % and < 2 sigma in about 95 %.
    const double a = std::exp(-0.1 * 1.0), sigma = 1.0;
    const double D = exact_D(a, sigma, 0.1);
    int in1 = 0, in2 = 0, n = 0;
    for (unsigned seed = 0; seed < 100; ++seed) {
        auto s = ou_flux(4000, 8, a, sigma, 100 + seed);
        estimators::GreenKuboOptions o;
        o.max_lag = 200;
        auto r = estimators::green_kubo(s, o);
        double v = r.scalar("D_plateau"), e = r.scalar("D_plateau_error");
        if (!std::isfinite(v)) continue;
        ++n;
        in1 += std::abs(v - D) < e;
        in2 += std::abs(v - D) < 2 * e;
    }
    ASSERT_GE(n, 95);
    double f1 = static_cast<double>(in1) / n, f2 = static_cast<double>(in2) / n;
    RecordProperty("within_1_sigma", std::to_string(f1));
    RecordProperty("within_2_sigma", std::to_string(f2));
    EXPECT_GT(f1, 0.50) << f1;
    EXPECT_LT(f1, 0.85) << f1;
    EXPECT_GT(f2, 0.85) << f2;
}
