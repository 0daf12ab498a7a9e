// Green-Kubo on exact cases: the OU velocity (D = sigma^2 / gamma), a flux with a known
// spectrum, a bounded variable (the plateau problem), and the calibration of the error bars;
// Kramers-Moyal on underdamped positions (inertia).
#include "estimators/correlation.hpp"
#include "estimators/green_kubo.hpp"
#include "estimators/kramers_moyal.hpp"
#include "langevin_well.hpp"

#include "core/error.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <memory>
#include <numeric>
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

// Langevin particles (m = kT = 1, gamma = 20) in the double well U = 2 (x^2 - 1)^2, by BAOAB at
// step 0.005, a frame every 5 steps: X the positions, Ẋ the exact velocities; D = 0.05.
mapping::Series double_well(std::size_t T, std::size_t R) {
    return bench::langevin_double_well(2, 20, 31, T, R, bench::Integrator::baoab);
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
    // series (docs/physics.md §4). 64 replicas: the spread itself is then known to about 9 %.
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

// Errors from 4 time blocks: a "3 sigma" fall after the plateau is then a 6 % event per test, and
// an OU flux (a true plateau) came out plateau-problem in several runs of 20 (the 100 tau
// pieces of the LJ stress did too). The shape tests take Student's t quantile instead.
TEST(GreenKubo, FewBlocksDoNotFakeThePlateauProblem) {
    const double a = std::exp(-0.1 * 1.0), sigma = 1.0;
    int problem = 0, few = 0;
    for (unsigned seed = 0; seed < 60; ++seed) {
        auto s = ou_flux(4000, 1, a, sigma, 300 + seed);
        estimators::GreenKuboOptions o;
        o.max_lag = 200;
        o.blocks = 4;
        auto r = estimators::green_kubo(s, o);
        problem += r.note("D_flag") == "plateau-problem";
        few += r.note("D_flag") == "few-error-blocks";
    }
    EXPECT_LE(problem, 2) << "of 60";
    EXPECT_GE(few, 40) << "the few blocks are flagged";
}

TEST(Correlation, DirectSumEqualsTheFFT) {
    std::mt19937_64 rng(7);
    std::normal_distribution<double> n(0, 1);
    const std::size_t N = 3000, d = 2;
    std::vector<double> x(N * d);
    double prev = 0;
    for (std::size_t k = 0; k < N; ++k) {
        prev = 0.8 * prev + n(rng);
        x[k * d] = prev + 0.3;
        x[k * d + 1] = 0.5 * prev + n(rng);
    }
    // max_lag 100 goes through the FFT, the direct sum is the reference.
    auto fft = estimators::cross_covariances(x.data(), N, d, d, 100);
    auto direct = estimators::cross_covariances_direct(x.data(), N, d, d, 100);
    ASSERT_EQ(fft.size(), direct.size());
    for (std::size_t q = 0; q < fft.size(); ++q)
        EXPECT_NEAR(fft[q], direct[q], 1e-12 * std::abs(direct[0]) + 1e-12) << q;
    // The periodogram from the accumulated spectrum equals |DFT|^2 dt / n computed directly.
    const double means[2] = {0.3, 0.0};
    estimators::CorrelationSums sums(N, d, 10);
    sums.add(x.data(), d, means);
    auto pg = sums.periodogram(0, 0.5);
    for (std::size_t k : {1u, 17u, 400u, 1500u}) {
        std::complex<double> f = 0;
        for (std::size_t t = 0; t < N; ++t)
            f += (x[t * d] - 0.3) * std::polar(1.0, -2 * M_PI * double(k * t) / double(N));
        EXPECT_NEAR(pg[k], 0.5 / N * std::norm(f), 1e-9 * std::norm(f)) << k;
    }
}

TEST(GreenKubo, EinsteinRouteIsExactForCoarseSampling) {
    // Positions integrated from an OU velocity on a fine step (0.1), then kept every 20th frame
    // (every 4 correlation times): the Green-Kubo integral of the subsampled velocity is biased,
    // the slope of the MSD is not.
    const double a = std::exp(-0.1 * 0.5), sigma = 1.0, dt = 0.1;
    const std::size_t T = 400000, R = 16, every = 20;
    auto fine = ou_flux(T, R, a, sigma, 11);
    mapping::Series s;
    s.name = "walker";
    s.components = {"x"};
    s.replicas = R;
    s.frames = T / every;
    s.dt = dt * every;
    s.x.resize(s.frames * R);
    s.xdot.resize(s.frames * R);
    std::vector<double> pos(R, 0.0);
    for (std::size_t t = 0; t < T; ++t)
        for (std::size_t r = 0; r < R; ++r) {
            if (t % every == 0) {
                s.x[(t / every) * R + r] = pos[r];
                s.xdot[(t / every) * R + r] = fine.xdot[t * R + r];
            }
            pos[r] += dt * fine.xdot[t * R + r];
        }
    s.xdot_route = "test";
    const double D = exact_D(a, sigma, dt);
    estimators::GreenKuboOptions o;
    o.max_lag = 50;
    o.route = estimators::GreenKuboOptions::Route::einstein;
    auto e = estimators::green_kubo(s, o);
    EXPECT_NEAR(e.scalar("D_plateau"), D, 3 * e.scalar("D_plateau_error"));
    EXPECT_NEAR(e.scalar("D_spectral"), D, 3 * e.scalar("D_spectral_error"));
    EXPECT_LT(e.scalar("D_plateau_error"), 0.05 * D);
    EXPECT_TRUE(e.has_column("MSD"));
    // MSD(tau) -> 2 D tau at long times.
    EXPECT_NEAR(e.column("D_msd_ratio").back(), D, 0.1 * D);
    o.route = estimators::GreenKuboOptions::Route::green_kubo;
    auto g = estimators::green_kubo(s, o);
    EXPECT_GT(std::abs(g.scalar("D_plateau") - D), 3 * g.scalar("D_plateau_error"));
    bool warned = false;
    for (const auto& w : g.warnings)
        warned |= w.find("too coarse") != std::string::npos;
    EXPECT_TRUE(warned);
}

namespace {
// Replicas that sit still at X = 0.25 (half of them) or 0.75 with OU fluxes of different
// strength: D(x) is exact_D(sigma_1) in the left bin and exact_D(sigma_2) in the right one.
mapping::Series two_kinds(double a, double s1, double s2, unsigned seed) {
    const std::size_t T = 20000, R = 16;
    auto s = ou_flux(T, R, a, 1.0, seed);
    for (std::size_t t = 0; t < T; ++t)
        for (std::size_t r = 0; r < R; ++r) {
            s.x[t * R + r] = r < R / 2 ? 0.25 : 0.75;
            s.xdot[t * R + r] *= r < R / 2 ? s1 : s2;
        }
    return s;
}
} // namespace

TEST(GreenKubo, ConditionalDiffusionPerBin) {
    const double a = std::exp(-0.1 * 0.5);
    auto s = two_kinds(a, 1.0, 2.0, 5);
    estimators::GreenKuboOptions o;
    o.max_lag = 300;
    estimators::ConditionalGreenKuboOptions co;
    co.axes = {{0.0, 1.0, 2}};
    auto out = estimators::green_kubo_conditional(s, o, co);
    ASSERT_EQ(out.size(), 2u);
    const auto& D = out[0].column("D");
    const auto& e = out[0].column("D_error");
    EXPECT_NEAR(D[0], exact_D(a, 1.0, 0.1), 3 * e[0]);
    EXPECT_NEAR(D[1], exact_D(a, 2.0, 0.1), 3 * e[1]);
    EXPECT_EQ(out[0].label("D_flag")[0], "ok");
    EXPECT_TRUE(out[1].has_column("D@bin1"));
    // One bin over everything is the global integral: jackknife over parts of a pooled mean is
    // the standard error of the parts, so the curves agree to rounding.
    co.axes = {{0.0, 1.0, 1}};
    auto one = estimators::green_kubo_conditional(s, o, co);
    auto global = estimators::green_kubo(s, o);
    const auto& I1 = one[1].column("D@bin0");
    const auto& E1 = one[1].column("D@bin0_error");
    const auto& Ig = global.column("D");
    const auto& Eg = global.column("D_error");
    for (std::size_t t = 0; t < Ig.size(); t += 37) {
        EXPECT_NEAR(I1[t], Ig[t], 1e-9 * std::abs(Ig.back()));
        if (t) {
            EXPECT_NEAR(E1[t], Eg[t], 1e-6 * Eg[t]);
        }
    }
}

TEST(GreenKubo, TensorPropertiesAndDegeneracy) {
    // Two fluxes that are exact opposites (the mass rates of two cells that trade mass): the
    // tensor is D [[1, -1], [-1, 1]], positive semidefinite with eigenvalues 0 and 2 D, and the
    // total mass (gradient (1, 1)) is an invariant; (1, 0) is not.
    const double a = std::exp(-0.1 * 0.5);
    auto one = ou_flux(20000, 16, a, 1.0, 9);
    mapping::Series s = one;
    s.dim = 2;
    s.components = {"a", "b"};
    s.x.assign(one.frames * one.replicas * 2, 0.0);
    s.xdot.resize(s.x.size());
    for (std::size_t k = 0; k < one.xdot.size(); ++k)
        s.xdot[2 * k] = one.xdot[k], s.xdot[2 * k + 1] = -one.xdot[k];
    estimators::GreenKuboOptions o;
    o.max_lag = 300;
    o.invariants = {{1.0, 1.0}, {1.0, 0.0}};
    auto r = estimators::green_kubo(s, o);
    const double D = exact_D(a, 1.0, 0.1);
    EXPECT_NEAR(r.scalar("sym_aa"), D, 3 * r.scalar("sym_aa_error"));
    EXPECT_NEAR(r.scalar("sym_ab"), -D, 3 * r.scalar("sym_ab_error"));
    EXPECT_NEAR(r.scalar("anti_ab"), 0.0, 1e-12);
    EXPECT_NEAR(r.scalar("eigenvalue_1"), 0.0, 1e-9 * D);
    EXPECT_NEAR(r.scalar("eigenvalue_2"), 2 * D, 6 * r.scalar("sym_aa_error"));
    EXPECT_NE(r.note("positive_semidefinite"), "no");
    EXPECT_EQ(r.note("invariant_1"), "degenerate within errors (M g = 0)");
    EXPECT_NE(r.note("invariant_2"), "degenerate within errors (M g = 0)");
}

namespace {

// R Langevin particles in a harmonic well U = k x^2 / 2 (m = kT = 1), friction gamma, by BAOAB
// with a step of h, sampled every `every` steps: positions with exact velocities. D = 1/gamma;
// the velocity correlation decays in 1/gamma, the position relaxes in gamma / k.
mapping::Series harmonic_langevin(std::size_t T, std::size_t R, double gamma, double k, double h,
                                  std::size_t every, unsigned seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0, 1);
    mapping::Series s;
    s.name = "harmonic Langevin";
    s.components = {"x"};
    s.frames = T;
    s.replicas = R;
    s.dt = h * static_cast<double>(every);
    s.x.resize(T * R);
    s.xdot.resize(T * R);
    s.xdot_route = "exact (velocities)";
    const double c = std::exp(-gamma * h), q = std::sqrt(1 - c * c);
    for (std::size_t r = 0; r < R; ++r) {
        double x = n(rng) / std::sqrt(k), v = n(rng);
        for (std::size_t t = 0; t < T; ++t) {
            s.x[t * R + r] = x, s.xdot[t * R + r] = v;
            for (std::size_t m = 0; m < every; ++m) {
                v -= 0.5 * h * k * x;
                x += 0.5 * h * v;
                v = c * v + q * n(rng);
                x += 0.5 * h * v;
                v -= 0.5 * h * k * x;
            }
        }
    }
    return s;
}

} // namespace

// Issue 14: the turnover is recognised by its shape. With 256 particles the error band of the
// running integral is thin, and there is no window flat within it before the integral decays
// (a bare no-plateau before); it is the plateau problem, and the value is the maximum, below D.
TEST(GreenKubo, TurnoverWithoutAFlatWindowIsThePlateauProblem) {
    // gamma = 20, k = 16: the momentum relaxes in 0.05, the position in 1.25.
    auto s = harmonic_langevin(4000, 256, 20, 16, 0.001, 5, 3);
    estimators::GreenKuboOptions o;
    o.max_lag = 400; // 2 time units: far into the decay
    auto r = estimators::green_kubo(s, o);
    EXPECT_EQ(r.note("D_flag"), "plateau-problem");
    const double D = 1 / 20.0, value = r.scalar("D_plateau");
    // For this model I(t) = (e^{-l2 t} - e^{-l1 t}) / (l1 - l2): a maximum of 0.91 D.
    EXPECT_GT(value, 0.8 * D);
    EXPECT_LT(value, D);
    bool said = false;
    for (const auto& w : r.warnings)
        said = said || w.find("plateau problem") != std::string::npos;
    EXPECT_TRUE(said);
    // The headline is the short-time estimate C(0+) / g, g the correlation's initial decay rate
    // (gamma, whatever the potential); the two-rate model, exact in form here (D = C(0+) /
    // (l1 + l2) = 1/gamma), agrees.
    EXPECT_EQ(r.note("D_headline").rfind("short-time", 0), 0u) << r.note("D_headline");
    EXPECT_NEAR(r.scalar("D_value"), D, 3 * r.scalar("D_value_error"));
    EXPECT_LT(r.scalar("D_value_error"), 0.05 * D);
    EXPECT_NEAR(r.scalar("D_short_time_rate"), 20, 1.0);
    EXPECT_NEAR(r.scalar("D_model"), D, 3 * r.scalar("D_model_error"));
    EXPECT_LT(r.scalar("D_model_error"), 0.05 * D);
    EXPECT_NEAR(r.scalar("D_fast_rate") + r.scalar("D_slow_rate"), 20, 1.0);
}

// Issue 14: the tensor's parts are read at the trace's window; under the plateau problem that
// window is biased, and the result says so (the elements' headlines are the estimates).
TEST(GreenKubo, TensorPartsUnderThePlateauProblemAreFlagged) {
    auto a = harmonic_langevin(4000, 64, 20, 16, 0.001, 5, 3),
         b = harmonic_langevin(4000, 64, 20, 16, 0.001, 5, 4);
    mapping::Series s = a;
    s.dim = 2;
    s.components = {"x", "y"};
    s.x.resize(2 * a.x.size()), s.xdot.resize(2 * a.x.size());
    for (std::size_t k = 0; k < a.x.size(); ++k) {
        s.x[2 * k] = a.x[k], s.x[2 * k + 1] = b.x[k];
        s.xdot[2 * k] = a.xdot[k], s.xdot[2 * k + 1] = b.xdot[k];
    }
    estimators::GreenKuboOptions o;
    o.max_lag = 400;
    auto r = estimators::green_kubo(s, o);
    const double D = 1 / 20.0;
    EXPECT_EQ(r.note("D_xx_flag"), "plateau-problem");
    EXPECT_EQ(r.note("tensor_flag"), "plateau-problem");
    EXPECT_LT(r.scalar("sym_xx"), 0.95 * D);
    EXPECT_NEAR(r.scalar("D_xx_value"), D, 3 * r.scalar("D_xx_value_error"));
    bool said = false;
    for (const auto& w : r.warnings)
        said = said || w.find("the elements' headlines (D_ij_value) are the estimates") !=
                           std::string::npos;
    EXPECT_TRUE(said);
}

// Issue 14: LAMMPS's Langevin velocities at lag 0 are off the later lags' curve (by 1.125 at
// g dt = 0.2). The two-rate model with the measured C(0) came out 5-10 % low on them; with its
// own C(0+), lag 0 left out of its fit, and the short-time estimate, both cover D = 1/gamma.
TEST(GreenKubo, LammpsLangevinVelocitiesAtLagZero) {
    for (double gamma : {20.0, 40.0}) {
        auto s = bench::langevin_double_well(2, gamma, 7, 8000, 32, bench::Integrator::lammps);
        estimators::GreenKuboOptions o;
        o.max_lag = gamma > 30 ? 200 : 100;
        auto r = estimators::green_kubo(s, o);
        const double D = 1 / gamma;
        const auto& C = r.column("C");
        // The data do have the jump: C(1)^2 / C(2), the start the later lags point to, is above
        // C(0) by more than 5 %.
        EXPECT_GT(C[1] * C[1] / C[2], 1.05 * C[0]) << "gamma " << gamma;
        EXPECT_EQ(r.note("D_flag"), "plateau-problem") << "gamma " << gamma;
        EXPECT_NEAR(r.scalar("D_model"), D, 2.5 * r.scalar("D_model_error")) << "gamma " << gamma;
        EXPECT_NEAR(r.scalar("D_model"), D, 0.03 * D) << "gamma " << gamma;
        EXPECT_NEAR(r.scalar("D_value"), D, 2.5 * r.scalar("D_value_error")) << "gamma " << gamma;
        EXPECT_NEAR(r.scalar("D_value"), D, 0.05 * D) << "gamma " << gamma;
        // gamma = 20 falls by e^0.5 per frame: the short-time estimate is the headline; gamma =
        // 40 by e^1, beyond what three frames resolve: the model is.
        EXPECT_EQ(r.note("D_headline").rfind(gamma < 30 ? "short-time" : "model", 0), 0u)
            << r.note("D_headline");
    }
}

// Issue 14: where the particle oscillates in its well (gamma x the in-well relaxation time 0.8:
// h = 4, gamma = 5) the running integral's maximum is half of D and the two-rate model does not
// apply; the start of the correlation still gives D, globally and per bin.
TEST(GreenKubo, ShortTimeEstimateWhereTheParticleOscillates) {
    auto s = bench::langevin_double_well(4, 5, 11, 8000, 32, bench::Integrator::lammps);
    estimators::GreenKuboOptions o;
    o.max_lag = 40;
    auto r = estimators::green_kubo(s, o);
    const double D = 0.2;
    EXPECT_EQ(r.note("D_flag"), "plateau-problem");
    EXPECT_LT(r.scalar("D_plateau"), 0.7 * D);
    EXPECT_EQ(r.note("D_headline").rfind("short-time", 0), 0u) << r.note("D_headline");
    EXPECT_NEAR(r.scalar("D_value"), D, 2.5 * r.scalar("D_value_error"));
    EXPECT_LT(r.scalar("D_value_error"), 0.06 * D);
    EXPECT_NEAR(r.scalar("D_short_time_rate"), 5, 0.5);
    estimators::ConditionalGreenKuboOptions co;
    co.axes = {{-1.5, 1.5, 6}};
    auto dx = estimators::green_kubo_conditional(s, o, co).front();
    for (std::size_t b = 0; b < dx.rows(); ++b) {
        EXPECT_EQ(dx.label("D_flag")[b], "plateau-problem") << "bin " << b;
        EXPECT_TRUE(std::isfinite(dx.column("D_short_time")[b])) << "bin " << b;
        EXPECT_NEAR(dx.column("D_value")[b], D, 3 * dx.column("D_value_error")[b]) << "bin " << b;
    }
}

// Issue 14: short runs (50 time units) with a 1 kT barrier. The running integral's turnover can
// stay within its errors, and the first flat window is then a plateau 13-27 % low flagged ok
// (5 of the bench's 50 runs at gamma = 5, 3-4 at gamma = 10). The short-time estimate, whose
// premise holds here, lies beyond their joint error from it: plateau-problem, with the
// short-time headline, globally and for every bin of D(x) (their pooled integral judged so).
TEST(GreenKubo, NoTurnoverWithinTheErrorsOfAShortRun) {
    // Seeds whose plateau was flagged ok or methods-disagree before the check.
    for (auto [gamma, seed] : {std::pair{5.0, 111u}, {5.0, 117u}, {5.0, 126u}, {10.0, 129u}}) {
        auto s = bench::langevin_double_well(1, gamma, seed, 2000, 16, bench::Integrator::baoab);
        estimators::GreenKuboOptions o;
        o.max_lag = gamma == 5 ? 50 : 100; // 2 in-well relaxation times, as the bench
        auto r = estimators::green_kubo(s, o);
        const double D = 1 / gamma;
        EXPECT_EQ(r.note("D_flag"), "plateau-problem") << "seed " << seed;
        EXPECT_LT(r.scalar("D_plateau"), 0.92 * D) << "seed " << seed;
        EXPECT_EQ(r.note("D_headline").rfind("short-time", 0), 0u) << r.note("D_headline");
        EXPECT_NEAR(r.scalar("D_value"), D, 3 * r.scalar("D_value_error")) << "seed " << seed;
        estimators::ConditionalGreenKuboOptions co;
        co.axes = {{-1.5, 1.5, 6}};
        auto dx = estimators::green_kubo_conditional(s, o, co).front();
        for (std::size_t b = 0; b < dx.rows(); ++b)
            EXPECT_EQ(dx.label("D_flag")[b], "plateau-problem") << "seed " << seed << " bin " << b;
    }
}

// Issue 14 (a new user's review): a running integral that falls from its peak and levels off at
// the hopping level, with no flat window before the fall, was no-plateau, no value (a liquid's
// backscattering has that shape): at one --max-lag and not another. Where the short-time
// estimate's premise holds, X relaxes in its own potential: plateau-problem, the short-time
// headline, the same at every --max-lag.
TEST(GreenKubo, AFallThatLevelsOffInAWellIsThePlateauProblem) {
    for (unsigned seed : {4u, 10u, 11u})
        for (std::size_t max_lag : {60u, 100u}) {
            auto s = bench::langevin_double_well(1, 5, seed, 8000, 16, bench::Integrator::baoab);
            estimators::GreenKuboOptions o;
            o.max_lag = max_lag;
            auto r = estimators::green_kubo(s, o);
            EXPECT_EQ(r.note("D_flag"), "plateau-problem") << seed << " " << max_lag;
            EXPECT_EQ(r.note("D_headline").rfind("short-time", 0), 0u) << r.note("D_headline");
            EXPECT_NEAR(r.scalar("D_value"), 0.2, 3 * r.scalar("D_value_error")) << seed;
            EXPECT_LT(r.scalar("D_plateau"), 0.8 * 0.2) << seed; // the peak, biased low
        }
}

// Issue 14: a flux whose correlation starts flat (smoothed over a few frames, as a Hamiltonian
// flux sampled finely) has no white friction to read off its start: no short-time estimate,
// whatever the plateau problem; the Einstein route (finite differences of X) has none either.
TEST(GreenKubo, NoShortTimeEstimateWithoutACusp) {
    auto s = double_well(8000, 16);
    // Gaussian smoothing of each replica's velocity over +-8 frames (width 2.5 frames).
    std::vector<double> w;
    for (int k = -8; k <= 8; ++k)
        w.push_back(std::exp(-0.5 * k * k / 6.25));
    const double norm = std::accumulate(w.begin(), w.end(), 0.0);
    auto smooth = s.xdot;
    const std::size_t R = s.replicas;
    for (std::size_t r = 0; r < R; ++r)
        for (std::size_t t = 8; t + 8 < s.frames; ++t) {
            double v = 0;
            for (int k = -8; k <= 8; ++k)
                v += w[static_cast<std::size_t>(k + 8)] * s.xdot[(t + k) * R + r];
            smooth[t * R + r] = v / norm;
        }
    s.xdot = smooth;
    estimators::GreenKuboOptions o;
    o.max_lag = 100;
    auto r = estimators::green_kubo(s, o);
    ASSERT_EQ(r.note("D_flag"), "plateau-problem");
    EXPECT_FALSE(std::isfinite(r.scalar("D_short_time")));
    EXPECT_NE(r.note("D_headline").find("does not start as a cusp"), std::string::npos)
        << r.note("D_headline");
    estimators::GreenKuboOptions e;
    e.max_lag = 100;
    e.route = estimators::GreenKuboOptions::Route::einstein;
    auto re = estimators::green_kubo(double_well(8000, 16), e);
    ASSERT_EQ(re.note("D_flag"), "plateau-problem");
    EXPECT_FALSE(std::isfinite(re.scalar("D_short_time")));
}

// Issue 14: Kramers-Moyal on underdamped positions is flagged, from the velocities when the file
// has them and from the lag dependence of D2 when it has not; never a negative D2 flagged ok.
TEST(KramersMoyal, InertialPositionsAreFlagged) {
    // gamma = 2: the velocities decorrelate in 0.5 = 10 frames of 0.05.
    auto s = harmonic_langevin(4000, 64, 2, 0.5, 0.005, 10, 4);
    estimators::KramersMoyalOptions o;
    o.lags = {1, 2, 3, 4};
    o.bins = {8};
    o.axes = {{-3, 3, 8}};
    auto with_v = estimators::kramers_moyal(s, o);
    // Below the free particle's 1/gamma = 10 frames: the well's velocity correlation turns
    // negative sooner.
    EXPECT_GT(with_v.scalar("velocity_correlation_frames"), 6);
    EXPECT_LT(with_v.scalar("velocity_correlation_frames"), 11);
    auto no_v = s;
    no_v.xdot.clear();
    no_v.xdot_route.clear();
    auto without_v = estimators::kramers_moyal(no_v, o);
    for (const auto* r : {&with_v, &without_v}) {
        const auto& flags = r->label("flag");
        const auto& D2 = r->column("D2_xx");
        std::size_t flagged = 0;
        for (std::size_t b = 0; b < flags.size(); ++b) {
            EXPECT_NE(flags[b], "ok") << "bin " << b << " D2 " << D2[b];
            if (D2[b] < 0) {
                EXPECT_EQ(flags[b], "negative-D2");
            }
            flagged += flags[b] == "inertial" || flags[b] == "negative-D2";
        }
        EXPECT_GE(flagged, 4u);
        EXPECT_FALSE(r->warnings.empty());
    }
    // In a shallow well (relaxation in gamma / k = 400) at lags of 40 and 60 velocity times
    // (400 and 600 frames: 20 and 30 time units) the flag goes, and D2 comes within 5 % of
    // D = 0.5 in the well's centre.
    auto shallow = harmonic_langevin(4000, 64, 2, 0.005, 0.005, 10, 5);
    o.lags = {400, 600};
    o.axes = {{-40, 40, 8}};
    auto safe = estimators::kramers_moyal(shallow, o);
    const auto& flags = safe.label("flag");
    EXPECT_EQ(flags[3], "ok");
    EXPECT_NEAR(safe.column("D2_xx")[3], 0.5, 0.05 * 0.5 + 2 * safe.column("D2_xx_error")[3]);
    // The cross-check with Green-Kubo on the same particles agrees; a D2 halved does not.
    estimators::GreenKuboOptions go;
    go.max_lag = 200;
    auto gk = estimators::green_kubo(shallow, go);
    estimators::cross_check(safe, gk);
    EXPECT_EQ(safe.note("cross_check_flag"), "ok") << safe.note("cross_check");
    auto halved = safe;
    for (auto& v : halved.column("D2_xx"))
        v *= 0.5;
    halved.info.clear();
    estimators::cross_check(halved, gk);
    EXPECT_EQ(halved.note("cross_check_flag"), "methods-disagree") << halved.note("cross_check");
}

// Issue 14: with time blocks for the errors, C(tau) and the running integral are still over all
// time origins of the run: the same whatever --max-lag and --blocks (the blocks change only the
// errors).
TEST(GreenKubo, CorrelationOverAllOriginsWhateverTheBlocks) {
    auto s = ou_flux(20000, 2, std::exp(-0.05), 1.0, 12);
    estimators::GreenKuboOptions a, b;
    a.independent_replicas = b.independent_replicas = false;
    a.max_lag = 50, a.blocks = 20;
    b.max_lag = 100, b.blocks = 5;
    auto ra = estimators::green_kubo(s, a), rb = estimators::green_kubo(s, b);
    for (std::size_t t = 0; t <= 50; ++t) {
        EXPECT_NEAR(ra.column("C")[t], rb.column("C")[t], 1e-12 * std::abs(rb.column("C")[0]));
        EXPECT_NEAR(ra.column("D")[t], rb.column("D")[t], 1e-12 * std::abs(rb.column("D")[50]));
    }
    EXPECT_NE(ra.column("D_error")[50], rb.column("D_error")[50]);
}

// Issue 14 (review): in a double well (barrier 2 kT, gamma = 20, as data-small/well.toml) the
// running integral peaks near D, falls, then levels off at the much lower level of the hops
// between wells. That late level is not the plateau: with lags over many in-well relaxation
// times the result is still plateau-problem, and the headline still covers D = 0.05.
TEST(GreenKubo, HoppingLevelAfterTheFallIsNotThePlateau) {
    const auto s = double_well(8000, 16);
    for (std::size_t max_lag : {100u, 800u}) {
        estimators::GreenKuboOptions o;
        o.max_lag = max_lag;
        auto r = estimators::green_kubo(s, o);
        EXPECT_EQ(r.note("D_flag"), "plateau-problem") << "max-lag " << max_lag;
        EXPECT_NEAR(r.scalar("D_value"), 0.05, 2 * r.scalar("D_value_error"))
            << "max-lag " << max_lag << ": " << r.note("D_headline");
    }
    // D(x), flat at 0.05: the bins at the barrier top do not turn over themselves, but share
    // the pooled diagnosis; none is ok, and each headline covers 0.05 (they came out 3-6 sigma
    // high, flagged ok, before).
    estimators::GreenKuboOptions o;
    o.max_lag = 100;
    estimators::ConditionalGreenKuboOptions co;
    co.axes = {{-1.5, 1.5, 6}};
    auto dx = estimators::green_kubo_conditional(s, o, co).front();
    for (std::size_t b = 0; b < dx.rows(); ++b) {
        EXPECT_EQ(dx.label("D_flag")[b], "plateau-problem") << "bin " << b;
        EXPECT_NEAR(dx.column("D_value")[b], 0.05, 3 * dx.column("D_value_error")[b])
            << "bin " << b;
    }
}

// Issue 14 (review): a flux of extreme scale gives the same D times the square of the scale, the
// same flags (products of 1e80s overflowed, and the error of 1e-100s underflowed to 0).
TEST(GreenKubo, ExtremeScalesOfTheFlux) {
    auto s = ou_flux(20000, 16, std::exp(-0.05), 1.0, 8);
    estimators::GreenKuboOptions o;
    o.max_lag = 200;
    auto base = estimators::green_kubo(s, o);
    for (double scale : {1e80, 1e-100}) {
        auto t = s;
        for (auto& v : t.xdot)
            v *= scale;
        auto r = estimators::green_kubo(t, o);
        EXPECT_EQ(r.note("D_flag"), base.note("D_flag")) << scale;
        EXPECT_NEAR(r.scalar("D_value") / (scale * scale), base.scalar("D_value"),
                    1e-9 * base.scalar("D_value"))
            << scale;
        EXPECT_NEAR(r.scalar("D_value_error") / (scale * scale), base.scalar("D_value_error"),
                    1e-9 * base.scalar("D_value_error"))
            << scale;
    }
}

namespace {

// Every column and scalar of two results the same to `tol` relative (columns: of their largest
// value), the flags and warnings identical. The two-rate model's rates are the exception: where
// the fast decay is barely resolved, chi^2 is flat along the fast rate, and the simplex ends
// elsewhere on it for differences of rounding (the model's D, and its error, do not move).
void expect_same(const results::Result& a, const results::Result& b, double tol) {
    ASSERT_EQ(a.columns.size(), b.columns.size());
    for (std::size_t k = 0; k < a.columns.size(); ++k) {
        const auto& [name, x] = a.columns[k];
        const auto& y = b.column(name);
        ASSERT_EQ(x.size(), y.size()) << name;
        double big = 0;
        for (double v : x)
            big = std::isfinite(v) ? std::max(big, std::abs(v)) : big;
        for (std::size_t t = 0; t < x.size(); ++t) {
            if (std::isnan(x[t])) {
                EXPECT_TRUE(std::isnan(y[t])) << name << " " << t;
                continue;
            }
            EXPECT_NEAR(x[t], y[t], tol * big) << name << " " << t;
        }
    }
    ASSERT_EQ(a.scalars.size(), b.scalars.size());
    for (const auto& [name, v] : a.scalars) {
        if (std::isnan(v)) {
            EXPECT_TRUE(std::isnan(b.scalar(name))) << name;
            continue;
        }
        const bool rate = name.ends_with("_fast_rate") || name.ends_with("_slow_rate");
        EXPECT_NEAR(v, b.scalar(name), (rate ? 0.2 : tol) * std::max(std::abs(v), 1e-300)) << name;
    }
    EXPECT_EQ(a.info, b.info);
    EXPECT_EQ(a.warnings, b.warnings);
}

// The series s handed to a stream in chunks of the given sizes (cycled), then finished.
results::Result streamed(const mapping::Series& s, const estimators::GreenKuboOptions& o,
                         std::vector<std::size_t> sizes) {
    mapping::Series header = s;
    header.x.clear(), header.xdot.clear();
    estimators::GreenKuboStream st(header, s.frames, o);
    const std::size_t w = s.replicas * s.dim;
    std::size_t t = 0, k = 0;
    while (t < s.frames) {
        mapping::Series chunk = header;
        chunk.frames = std::min(sizes[k++ % sizes.size()], s.frames - t);
        for (auto [from, to] : {std::pair{&s.x, &chunk.x}, std::pair{&s.xdot, &chunk.xdot}})
            if (!from->empty())
                to->assign(from->begin() + static_cast<std::ptrdiff_t>(t * w),
                           from->begin() + static_cast<std::ptrdiff_t>((t + chunk.frames) * w));
        st.add(chunk);
        t += chunk.frames;
    }
    return st.finish(header);
}

} // namespace

// Issue 17: the Green-Kubo sums in one pass over chunks, holding one time block, give the
// result of the whole series: chunks smaller and larger than a block, frames left after the
// last block, a flux whose mean is far from zero (the first chunk's mean is only a first
// estimate: the sums are corrected to the pooled mean), a tensor with cross-correlations, and
// a flux of extreme scale.
TEST(GreenKuboStream, ChunksGiveTheResultOfTheWholeSeries) {
    estimators::GreenKuboOptions o;
    o.independent_replicas = false;
    o.max_lag = 60;
    {
        auto s = ou_flux(20011, 24, std::exp(-0.05), 1.0, 21); // 20011: not a multiple of blocks
        for (auto& v : s.xdot)
            v += 7.5;
        const auto whole = estimators::green_kubo(s, o);
        // The mean correlation is over all time origins of the run, as one FFT of each whole
        // replica gives it (the blocks' joins and the frames after the last block included).
        double mean = 0;
        for (double v : s.xdot)
            mean += v / static_cast<double>(s.xdot.size());
        std::vector<double> C(61, 0.0);
        for (std::size_t r = 0; r < 24; ++r) {
            auto c = estimators::cross_covariances(s.xdot.data() + r, 20011, 1, 24, 60, &mean);
            for (std::size_t t = 0; t <= 60; ++t)
                C[t] += c[t] / 24;
        }
        for (std::size_t t = 0; t <= 60; ++t)
            EXPECT_NEAR(whole.column("C")[t], C[t], 1e-12 * C[0]) << t;
        for (const auto& sizes :
             std::vector<std::vector<std::size_t>>{{1, 7, 300}, {20011}, {333}, {1000, 17}}) {
            SCOPED_TRACE(sizes.front());
            expect_same(whole, streamed(s, o, sizes), 1e-12);
        }
        auto b = o;
        b.blocks = 7;
        expect_same(estimators::green_kubo(s, b), streamed(s, b, {256}), 1e-12);
        auto huge = s;
        for (auto& v : huge.xdot)
            v *= 1e70;
        expect_same(estimators::green_kubo(huge, o), streamed(huge, o, {256}), 1e-12);
    }
    {
        // Two components, the second partly the first: D_xy != 0.
        auto a = ou_flux(8000, 3, std::exp(-0.1), 1.0, 22), b = ou_flux(8000, 3, 0.8, 0.5, 23);
        mapping::Series s = a;
        s.dim = 2, s.components = {"x", "y"};
        s.xdot.resize(8000 * 3 * 2);
        for (std::size_t k = 0; k < 8000 * 3; ++k)
            s.xdot[2 * k] = a.xdot[k] - 0.3, s.xdot[2 * k + 1] = 0.6 * a.xdot[k] + b.xdot[k];
        s.x.clear();
        auto t = o;
        t.max_lag = 40;
        const auto whole = estimators::green_kubo(s, t);
        EXPECT_GT(std::abs(whole.scalar("D_xy_plateau")), 5 * whole.scalar("D_xy_plateau_error"));
        expect_same(whole, streamed(s, t, {129}), 1e-12);
    }
}

// The Einstein route streams from X alone (the displacements across chunks included), and X
// carried beside a flux is tested for confinement as the whole series is: a position in a
// harmonic well (an OU X with its exact Ẋ) is confined at lags beyond its relaxation.
TEST(GreenKuboStream, EinsteinRouteAndConfinement) {
    estimators::GreenKuboOptions o;
    o.independent_replicas = false;
    o.max_lag = 50;
    auto s = ou_flux(12007, 5, std::exp(-0.05), 1.0, 25);
    s.x.resize(s.xdot.size());
    for (std::size_t r = 0; r < 5; ++r) {
        double x = 3.0 * static_cast<double>(r); // a random walk from the OU velocity
        for (std::size_t t = 0; t < 12007; ++t)
            s.x[t * 5 + r] = x += 0.1 * s.xdot[t * 5 + r];
    }
    auto e = o;
    e.route = estimators::GreenKuboOptions::Route::einstein;
    auto pos = s;
    pos.xdot.clear();
    expect_same(estimators::green_kubo(pos, e), streamed(pos, e, {1, 300, 4000}), 1e-12);
    // A position in a harmonic well (an OU X, its Ẋ by differences) beside its flux: confined
    // at lags beyond its relaxation (20 frames), which the stream finds as the whole series does.
    auto well = ou_flux(12007, 5, std::exp(-0.05), 1.0, 26);
    well.x = well.xdot;
    for (std::size_t k = 0; k < well.x.size(); ++k)
        well.xdot[k] = ((k / 5 + 1 < 12007 ? well.x[k + 5] : well.x[k]) - well.x[k]) / 0.1;
    auto w = o;
    const auto whole = estimators::green_kubo(well, w);
    EXPECT_NE(whole.note("confined").find("x: the mean squared displacement"), std::string::npos);
    auto flux_only = well;
    flux_only.x.clear();
    EXPECT_EQ(estimators::green_kubo(flux_only, w).note("confined"), "");
    expect_same(whole, streamed(well, w, {777}), 1e-12);
}

TEST(GreenKuboStream, RefusesWhatItCannotDoAndCountsTheFrames) {
    auto s = ou_flux(2000, 16, std::exp(-0.05), 1.0, 24);
    mapping::Series header = s;
    header.xdot.clear();
    estimators::GreenKuboOptions o; // 16 independent replicas: their spread, the whole series
    EXPECT_FALSE(estimators::GreenKuboStream::applies(header, o));
    EXPECT_THROW(estimators::GreenKuboStream(header, 2000, o), std::logic_error);
    o.independent_replicas = false;
    o.max_lag = 20;
    EXPECT_THROW(estimators::GreenKuboStream(header, 30, o), InputError); // too short
    estimators::GreenKuboStream st(header, 1500, o);
    mapping::Series chunk = s;
    chunk.frames = 1000;
    chunk.xdot.resize(1000 * 16);
    st.add(chunk);
    EXPECT_THROW(st.finish(header), estimators::StreamPlanChanged); // 1000 of 1500
    EXPECT_THROW(st.add(chunk), estimators::StreamPlanChanged);     // 2000 of 1500
    chunk.xdot.clear();
    estimators::GreenKuboStream st2(header, 1500, o);
    EXPECT_THROW(st2.add(chunk), InputError); // no velocities
}

// Issue 17: the ranks of a parallel run, played one after another in one process (fake
// collectives with the same semantics as MPI's: rank 0's values broadcast, sums and gathers in
// rank order at rank 0). Each rank reads only the frames frames_to_read() names; rank 0's result
// is the one process's, whatever the number of ranks against the number of blocks.
TEST(GreenKuboStream, RanksShareTheBlocksAndGiveOneProcessResult) {
    auto s = ou_flux(9013, 12, std::exp(-0.05), 1.0, 27);
    for (std::size_t t = 0; t < s.frames; ++t)
        s.time.push_back(0.1 * static_cast<double>(t));
    for (auto& v : s.xdot)
        v += 2.5;
    estimators::GreenKuboOptions o;
    o.independent_replicas = false;
    o.max_lag = 40;
    o.blocks = 7;
    const auto whole = estimators::green_kubo(s, o);
    for (std::size_t K : {2u, 3u, 7u}) {
        SCOPED_TRACE(K);
        std::vector<double> agreed;                            // rank 0's broadcast
        std::vector<std::vector<double>> sums;                 // each rank's, in order
        std::vector<std::vector<std::vector<double>>> gathers; // per gather call, per rank
        std::vector<estimators::Ranks> ranks(K);
        for (std::size_t k = 0; k < K; ++k) {
            auto& r = ranks[k];
            r.rank = k, r.size = K;
            r.broadcast = [&agreed, k](std::vector<double>& v) {
                if (k == 0)
                    agreed = v;
                else
                    v = agreed;
            };
            r.sum = [&sums, k](std::vector<double>& v) {
                if (k != 0) return sums.push_back(v);
                for (const auto& other : sums)
                    for (std::size_t q = 0; q < v.size(); ++q)
                        v[q] += other[q];
            };
            auto calls = std::make_shared<std::size_t>(0);
            r.gather = [&gathers, k, calls](const std::vector<double>& v) {
                const std::size_t call = (*calls)++;
                if (gathers.size() <= call) gathers.resize(call + 1);
                if (k != 0) {
                    gathers[call].push_back(v);
                    return std::vector<double>{};
                }
                std::vector<double> out(v);
                for (const auto& other : gathers[call])
                    out.insert(out.end(), other.begin(), other.end());
                return out;
            };
        }
        // A rank's frames as the mapping would give them, in chunks of 100.
        mapping::Series header = s;
        header.x.clear(), header.xdot.clear();
        auto play = [&](std::size_t k) {
            auto st = std::make_unique<estimators::GreenKuboStream>(header, s.frames, o, &ranks[k]);
            const auto [first, last] =
                estimators::GreenKuboStream::frames_to_read(s.frames, o, ranks[k]);
            for (std::size_t t = first; t < last; t += 100) {
                const std::size_t n = std::min<std::size_t>(100, last - t);
                st->add(s.xdot.data() + t * 12, n);
            }
            mapping::Series mine = header;
            mine.time.assign(s.time.begin() + static_cast<std::ptrdiff_t>(first),
                             s.time.begin() + static_cast<std::ptrdiff_t>(last));
            return std::make_pair(std::move(st), mine);
        };
        // Rank 0 reads first (its shift is broadcast), the others read and finish, then rank 0.
        auto [zero, zero_header] = play(0);
        for (std::size_t k = 1; k < K; ++k) {
            auto [st, mine] = play(k);
            EXPECT_TRUE(st->finish(mine).columns.empty());
        }
        const auto r = zero->finish(zero_header);
        auto expected = whole;
        expected.info.emplace_back("ranks", fmt::format("{} (MPI): each summed its time blocks, "
                                                        "rank 0 reduced them",
                                                        K));
        expect_same(expected, r, 1e-12);
    }
    estimators::Ranks eight;
    eight.size = 8;
    EXPECT_THROW(estimators::GreenKuboStream::frames_to_read(s.frames, o, eight), InputError);
}
