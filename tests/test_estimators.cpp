// Estimators on cases with exact answers (docs/physics.md §1-§3, §5). Tolerances are multiples of
// the errors the estimators compute (a test of the error bars too), plus stated discretisation
// terms.
#include "estimators/canonical.hpp"
#include "estimators/conditional.hpp"
#include "estimators/histogram.hpp"
#include "estimators/kramers_moyal.hpp"
#include "estimators/propagator.hpp"

#include "core/error.hpp"

#include <gtest/gtest.h>

#include <barrier>
#include <cmath>
#include <numbers>
#include <random>
#include <thread>

using namespace cg;
using cg::mapping::Series;

namespace {

// R independent AR(1) chains x_{t+1} = a x_t + sqrt(1 - a^2) sigma xi: an exactly sampled OU
// process, stationary N(mu, sigma^2) from the first frame.
Series gaussian_chains(std::size_t frames, std::size_t replicas, double a, double mu, double sigma,
                       unsigned seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0, 1);
    Series s;
    s.name = "gaussian";
    s.components = {"x"};
    s.frames = frames;
    s.replicas = replicas;
    s.x.resize(frames * replicas);
    std::vector<double> state(replicas);
    for (auto& v : state)
        v = n(rng);
    for (std::size_t t = 0; t < frames; ++t)
        for (std::size_t r = 0; r < replicas; ++r) {
            if (t) state[r] = a * state[r] + std::sqrt(1 - a * a) * n(rng);
            s.x[t * replicas + r] = mu + sigma * state[r];
        }
    s.dt = 1.0;
    return s;
}

Series iid(std::vector<double> x) {
    Series s;
    s.name = "iid";
    s.components = {"x"};
    s.frames = x.size();
    s.x = std::move(x);
    return s;
}

double gauss_ln_pdf(double x, double mu, double sigma) {
    return -0.5 * std::pow((x - mu) / sigma, 2) - std::log(sigma * std::sqrt(2 * std::numbers::pi));
}

// Fraction of rows where |value - exact| <= k * error.
template <class F>
double within(const results::Result& r, const std::string& xcol, const std::string& v,
              const std::string& e, double k, F exact) {
    const auto& x = r.column(xcol);
    const auto& val = r.column(v);
    const auto& err = r.column(e);
    const auto& flags = r.label("flag");
    std::size_t n = 0, ok = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
        if (flags[i] != "ok" || !std::isfinite(err[i])) continue;
        ++n;
        ok += std::abs(val[i] - exact(x[i])) <= k * err[i];
    }
    return n ? static_cast<double>(ok) / static_cast<double>(n) : 0.0;
}

// 64 walkers of the Ito SDE dx = (-D(x) U'(x) + D'(x)) dt + sqrt(2 D(x)) dW with U = x^2 / 2,
// D = 0.2 (1 + x^2 / 2): stationary p ~ exp(-U), KM drift -D U' + D', KM diffusion D(x).
// Euler-Maruyama steps of 0.005, sampled every 10 steps, 6000 frames.
double ito_D(double x) {
    return 0.2 * (1 + 0.5 * x * x);
}
double ito_drift(double x) {
    return -ito_D(x) * x + 0.2 * x;
}
Series ito_walkers(unsigned seed) {
    const std::size_t R = 64, T = 6000, sub = 10;
    const double h = 0.005;
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0, 1);
    Series s;
    s.name = "ito";
    s.components = {"x"};
    s.frames = T;
    s.replicas = R;
    s.dt = h * sub;
    s.x.resize(T * R);
    for (std::size_t r = 0; r < R; ++r) {
        double x = n(rng);
        for (std::size_t t = 0; t < T; ++t) {
            for (std::size_t k = 0; k < sub; ++k)
                x += ito_drift(x) * h + std::sqrt(2 * ito_D(x) * h) * n(rng);
            s.x[t * R + r] = x;
        }
    }
    return s;
}

} // namespace

TEST(Histogram, GaussianDensityWithinItsErrors) {
    auto s = gaussian_chains(20000, 8, 0.9, 1.0, 2.0, 1);
    estimators::HistogramOptions o;
    o.bins = {40};
    o.axes = {{-5, 7, 40}};
    o.kT = 2.5;
    auto h = estimators::histogram(s, o);
    // tau_int of AR(1): (1 + a) / (2 (1 - a)) = 9.5 frames.
    EXPECT_NEAR(h.scalar("tau_int_frames"), 9.5, 1.5);
    // Bin averages of the pdf (the histogram estimates those, not the pdf at the centre).
    auto exact = [](double c) {
        double w = 12.0 / 40;
        auto cdf = [](double x) { return 0.5 * std::erfc(-(x - 1.0) / (2.0 * std::sqrt(2.0))); };
        return (cdf(c + w / 2) - cdf(c - w / 2)) / w;
    };
    double f1 = within(h, "x", "density", "density_error", 1, exact);
    double f2 = within(h, "x", "density", "density_error", 2, exact);
    EXPECT_GT(f1, 0.55) << "errors too small?";
    EXPECT_GT(f2, 0.85);
    EXPECT_LT(f1, 0.85) << "errors too large?";
    // F = -kT ln rho, and its error kT d rho / rho.
    EXPECT_NEAR(h.column("free_energy")[20], -2.5 * std::log(h.column("density")[20]), 1e-12);
    EXPECT_NEAR(h.column("free_energy_error")[20],
                2.5 * h.column("density_error")[20] / h.column("density")[20], 1e-12);
}

TEST(Histogram, EmptyBinsAreFlaggedNotZeroOrInfinite) {
    auto s = iid({0.1, 0.2, 0.15, 0.9, 0.95});
    estimators::HistogramOptions o;
    o.axes = {{0, 1, 10}};
    o.kT = 1;
    auto h = estimators::histogram(s, o);
    EXPECT_EQ(h.label("flag")[5], "empty");
    EXPECT_TRUE(std::isnan(h.column("free_energy")[5]));
    EXPECT_EQ(h.label("flag")[1], "under-sampled");
    // Every sample in one bin, and a constant variable: one well-defined bin.
    auto c = estimators::histogram(iid(std::vector<double>(100, 3.0)), {});
    ASSERT_EQ(c.rows(), 1u);
    EXPECT_DOUBLE_EQ(c.column("density")[0], 1.0);
}

TEST(Histogram, SparseFourDimensions) {
    std::mt19937_64 rng(5);
    std::normal_distribution<double> n(0, 1);
    Series s;
    s.name = "4-D";
    s.components = {"a", "b", "c", "d"};
    s.dim = 4;
    s.frames = 20000;
    for (std::size_t k = 0; k < 4 * s.frames; ++k)
        s.x.push_back(n(rng));
    estimators::HistogramOptions o;
    o.bins = {64}; // 64^4 = 16.8M cells: sparse
    auto h = estimators::histogram(s, o);
    EXPECT_EQ(h.note("binning"), "sparse (occupied bins only)");
    double total = 0;
    for (double c : h.column("count"))
        total += c;
    EXPECT_EQ(total, 20000.0);
    double integral = 0;
    for (double d : h.column("density"))
        integral += d * h.scalar("bin_volume");
    EXPECT_NEAR(integral, 1.0, 1e-9);
}

TEST(Canonical, GaussianIsExactUpToAConstant) {
    auto s = gaussian_chains(50000, 4, 0.5, 0.5, 1.5, 2);
    estimators::CanonicalOptions o;
    o.at = {-2.0, -1.0, 0.0, 0.5, 1.0, 2.0, 3.0};
    auto c = estimators::canonical(s, o);
    const auto& ln = c.column("ln_omega");
    const auto& err = c.column("ln_omega_error");
    // Without the prefactor: -(x - mu)^2 / (2 sigma^2) + const. Fix the constant at x = mu.
    for (std::size_t k = 0; k < o.at.size(); ++k) {
        double expect = -0.5 * std::pow((o.at[k] - 0.5) / 1.5, 2);
        EXPECT_NEAR(ln[k] - ln[3], expect, 4 * err[k] + 4 * err[3] + 1e-3) << "x = " << o.at[k];
    }
    // With the prefactor the density is normalised: the Gaussian pdf itself.
    const auto& lp = c.column("ln_omega_prefactor");
    const auto& lpe = c.column("ln_omega_prefactor_error");
    for (std::size_t k = 0; k < o.at.size(); ++k)
        EXPECT_NEAR(lp[k], gauss_ln_pdf(o.at[k], 0.5, 1.5), 4 * lpe[k] + 2e-3) << "x = " << o.at[k];
}

TEST(Canonical, GammaIsExactOnlyWithThePrefactor) {
    // X ~ Gamma(k = 3, theta = 1): with the prefactor ln Omega is off by Stirling's remainder,
    // +1/(12k) - 1/(360 k^3) + ..., the same at every x; without it the error grows like ln x.
    const double k = 3;
    std::mt19937_64 rng(3);
    std::gamma_distribution<double> g(k, 1.0);
    std::vector<double> x(400000);
    for (auto& v : x)
        v = g(rng);
    estimators::CanonicalOptions o;
    o.at = {1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0};
    auto c = estimators::canonical(iid(x), o);
    auto exact = [&](double v) { return (k - 1) * std::log(v) - v - std::lgamma(k); };
    const double remainder = 1 / (12 * k) - 1 / (360 * k * k * k);
    const auto& lp = c.column("ln_omega_prefactor");
    const auto& lpe = c.column("ln_omega_prefactor_error");
    const auto& ln = c.column("ln_omega");
    for (std::size_t i = 0; i < o.at.size(); ++i) {
        EXPECT_NEAR(lp[i] - exact(o.at[i]), remainder, 4 * lpe[i] + 2e-3) << "x = " << o.at[i];
    }
    // Without the prefactor the shape is wrong: the difference is const + ln x (the missing
    // -1/2 ln(2 pi x^2 / k)), so it changes by ln 6 between x = 1 and x = 6.
    double d_lo = ln[0] - exact(1.0), d_hi = ln.back() - exact(6.0);
    EXPECT_NEAR(d_hi - d_lo, std::log(6.0), 0.05);
}

TEST(Canonical, BimodalIsFlaggedAgainstTheHistogram) {
    std::mt19937_64 rng(4);
    std::normal_distribution<double> n(0, 0.4);
    std::bernoulli_distribution coin(0.5);
    std::vector<double> x(200000);
    for (auto& v : x)
        v = (coin(rng) ? -2 : 2) + n(rng);
    auto s = iid(x);
    estimators::HistogramOptions ho;
    ho.axes = {{-3, 3, 30}};
    auto h = estimators::histogram(s, ho);
    auto c = estimators::canonical(s, {}, &h);
    const auto& flags = c.label("flag");
    // The dip at 0 is lost by the canonical route (its concave hull) and flagged.
    EXPECT_EQ(flags[15], "differs-from-histogram");
    EXPECT_FALSE(c.warnings.empty());
}

TEST(Canonical, LargeLambdaDoesNotOverflowAndCollapseIsReported) {
    // Values near 1000: exp(-lambda x) overflows a double for lambda < -0.71 without the shift.
    auto s = gaussian_chains(20000, 1, 0.0, 1000.0, 0.5, 6);
    auto c = estimators::canonical(s, {});
    for (double v : c.column("lambda"))
        EXPECT_TRUE(std::isfinite(v) || std::isnan(v));
    std::size_t ok = 0, collapsed = 0;
    for (const auto& f : c.label("flag"))
        ok += f == "ok", collapsed += f == "effective-sample-size-collapsed";
    EXPECT_GT(ok, 30u);
    EXPECT_GT(collapsed, 0u) << "the tails have too few samples and must be cut";
    EXPECT_THROW(estimators::canonical(iid(std::vector<double>(50, 2.0)), {}), NumericalError);
}

// Issue 13: results must not depend on where the data sit or on their units. x -> a x + b
// maps the histogram's density to density / a, tau_int and the canonical ln Omega to themselves
// and its prefactor version to itself minus ln a. Before centring and scaling, 1e300 x gave
// density errors of exactly 0 and tau = 0.5, and an offset of 1e7 a canonical prefactor off by
// several sigma (1e8: NaN with error 0).
TEST(Numerics, ResultsAreInvariantUnderShiftAndScale) {
    // A correlated 2-mode mixture: bins with thousands of samples and a canonical curve over
    // most of the range.
    auto base = gaussian_chains(40000, 2, 0.9, 0.0, 1.0, 21);
    const double lo = -4, hi = 4;
    auto run = [&](double a, double b) {
        Series s = base;
        for (auto& v : s.x)
            v = a * v + b;
        estimators::HistogramOptions ho;
        ho.axes = {{std::min(a * lo, a * hi) + b, std::max(a * lo, a * hi) + b, 40}};
        auto h = estimators::histogram(s, ho);
        auto c = estimators::canonical(s, {}, &h);
        return std::pair{h, c};
    };
    const auto [h0, c0] = run(1, 0);
    ASSERT_GT(h0.scalar("tau_int_frames"), 2.0);
    struct Case {
        double a, b;
    };
    for (Case k : {Case{1, 1e7}, Case{1, 1e8}, Case{1e300, 0}, Case{1e-300, 0},
                   Case{1e-300, 3e-299}, Case{-2.5, 1e8}}) {
        SCOPED_TRACE(testing::Message() << "x -> " << k.a << " x + " << k.b);
        // An offset of 1e8 keeps ~8 of the data's 16 digits: bin edges move by ~1e-8, so a count
        // may change by one; every difference stays far inside the error bars.
        const double tol = k.b != 0 ? 1e-2 : 1e-9;
        auto [h, c] = run(k.a, k.b);
        const double aa = std::abs(k.a);
        EXPECT_NEAR(h.scalar("tau_int_frames"), h0.scalar("tau_int_frames"),
                    1e-6 * h0.scalar("tau_int_frames"));
        // A negative a mirrors the bins.
        auto row = [&](std::size_t r) { return k.a > 0 ? r : h0.rows() - 1 - r; };
        for (std::size_t r = 0; r < h0.rows(); ++r) {
            const double d0 = h0.column("density")[r], e0 = h0.column("density_error")[r];
            const double d = h.column("density")[row(r)] * aa,
                         e = h.column("density_error")[row(r)] * aa;
            if (d0 == 0) continue;
            ASSERT_GT(e0, 0);
            EXPECT_NEAR(d, d0, tol * e0 + 1e-9 * d0) << "bin " << r;
            EXPECT_NEAR(e, e0, tol * e0 + 1e-9 * e0) << "bin " << r;
        }
        ASSERT_EQ(c.rows(), c0.rows());
        std::size_t compared = 0;
        for (std::size_t r = 0; r < c0.rows(); ++r) {
            const std::size_t q = row(r);
            ASSERT_EQ(c.label("flag")[q], c0.label("flag")[r]) << "point " << r;
            if (c0.label("flag")[r] != "ok") continue;
            ++compared;
            const double e = c0.column("ln_omega_prefactor_error")[r];
            ASSERT_GT(e, 0);
            EXPECT_NEAR(c.column("ln_omega_prefactor")[q] + std::log(aa),
                        c0.column("ln_omega_prefactor")[r], tol * e + 1e-9)
                << "point " << r;
            EXPECT_NEAR(c.column("ln_omega_prefactor_error")[q], e, tol * e + 1e-9);
            EXPECT_NEAR(c.column("ln_omega")[q], c0.column("ln_omega")[r],
                        tol * c0.column("ln_omega_error")[r] + 1e-9);
            EXPECT_NEAR(c.column("lambda")[q] * k.a, c0.column("lambda")[r],
                        1e-6 * std::abs(c0.column("lambda")[r]) + 1e-6);
        }
        EXPECT_GT(compared, 20u);
    }
}

TEST(Drift, ZeroForAnEvenVariableAndNotForAShiftedOne) {
    // Position-like x and its velocity-like rate from an OU in phase space is overkill: use a
    // variable whose rate is independent noise (zero drift), then add a known drift.
    auto s = gaussian_chains(20000, 4, 0.8, 0.0, 1.0, 7);
    std::mt19937_64 rng(8);
    std::normal_distribution<double> n(0, 1);
    s.xdot.resize(s.x.size());
    for (auto& v : s.xdot)
        v = n(rng);
    s.xdot_route = "test";
    estimators::ConditionalOptions o;
    o.axes = {{-3, 3, 12}};
    auto d = estimators::drift(s, o);
    EXPECT_NE(d.note("zero_drift_check").find("passed"), std::string::npos)
        << d.note("zero_drift_check");
    for (std::size_t k = 0; k < s.xdot.size(); ++k)
        s.xdot[k] += -0.5 * s.x[k];
    auto biased = estimators::drift(s, o);
    EXPECT_NE(biased.note("zero_drift_check").find("FAILED"), std::string::npos);
    EXPECT_GT(within(biased, "x", "drift_x", "drift_x_error", 3, [](double x) { return -0.5 * x; }),
              0.9);
}

TEST(KramersMoyal, OrnsteinUhlenbeckFiniteLagMomentsAndCorrection) {
    // Exactly sampled OU with gamma = 1 - a per frame... dx = -g x dt + sqrt(2D) dW, D = g sigma^2:
    // M1(tau) = x (e^{-g tau} - 1) exactly, so the naive D1 at lag tau is x (e^{-g tau} - 1)/tau.
    const double g = 0.05, sigma = 1.0, D = g * sigma * sigma;
    auto s = gaussian_chains(40000, 16, std::exp(-g), 0.0, sigma, 9);
    estimators::KramersMoyalOptions o;
    o.lags = {1, 4, 8, 12, 16};
    o.axes = {{-2.5, 2.5, 10}};
    auto km = estimators::kramers_moyal(s, o);
    for (std::size_t l : {4ul, 16ul}) {
        double tau = static_cast<double>(l);
        EXPECT_GT(within(km, "x", "D1_x_lag" + std::to_string(l),
                         "D1_x_lag" + std::to_string(l) + "_error", 3,
                         [&](double x) { return x * (std::exp(-g * tau) - 1) / tau; }),
                  0.8)
            << "lag " << l;
    }
    // The corrected drift is -g x; at lag 16 the naive one is 33 % smaller in magnitude. The
    // linear extrapolation leaves O((g tau)^2) of bias, so it uses the short lags.
    o.lags = {1, 2, 3, 4, 16};
    km = estimators::kramers_moyal(s, o);
    o.lags = {1, 2, 3, 4};
    auto short_lags = estimators::kramers_moyal(s, o);
    auto err_of = [&](const std::string& col) {
        const auto& x = km.column("x");
        const auto& v = km.column(col);
        double e = 0;
        for (std::size_t k = 0; k < x.size(); ++k)
            e += std::pow(v[k] + g * x[k], 2);
        return std::sqrt(e / static_cast<double>(x.size()));
    };
    const auto& corrected = short_lags.column("D1_x");
    double e_corr = 0;
    for (std::size_t k = 0; k < corrected.size(); ++k)
        e_corr += std::pow(corrected[k] + g * km.column("x")[k], 2);
    e_corr = std::sqrt(e_corr / static_cast<double>(corrected.size()));
    EXPECT_LT(e_corr, 0.5 * err_of("D1_x_lag16"));
    EXPECT_GT(within(short_lags, "x", "D1_x", "D1_x_error", 3, [&](double x) { return -g * x; }),
              0.8);
    EXPECT_GT(within(short_lags, "x", "D2_xx", "D2_xx_error", 3, [&](double) { return D; }), 0.8);
}

// Issue 14: at lags comparable to the relaxation (g tau from 0.4 to 1.6) the naive D1 and D2
// curve in the lag; the line's intercept is then biased beyond its error. The curvature is
// found, the bins are flagged lag-nonlinear, and the parabola's intercept (its error including
// the difference from the line's) covers the exact -g x and D.
TEST(KramersMoyal, CurvatureInTheLagIsFlaggedAndCorrected) {
    const double g = 0.05, sigma = 1.0, D = g * sigma * sigma;
    auto s = gaussian_chains(40000, 16, std::exp(-g), 0.0, sigma, 19);
    estimators::KramersMoyalOptions o;
    o.lags = {8, 16, 24, 32};
    o.axes = {{-2.5, 2.5, 10}};
    auto km = estimators::kramers_moyal(s, o);
    std::size_t curved = 0;
    for (const auto& f : km.label("flag"))
        curved += f == "lag-nonlinear";
    EXPECT_GE(curved, 6u);
    // Within 2 sigma in the flagged bins (within() counts the ok ones only).
    auto covered = [&](const std::string& v, auto exact) {
        std::size_t n = 0, in = 0;
        for (std::size_t b = 0; b < km.rows(); ++b) {
            if (km.label("flag")[b] != "lag-nonlinear") continue;
            ++n;
            in += std::abs(km.column(v)[b] - exact(km.column("x")[b])) <=
                  2 * km.column(v + "_error")[b];
        }
        return n ? static_cast<double>(in) / static_cast<double>(n) : 0.0;
    };
    EXPECT_GE(covered("D1_x", [&](double x) { return -g * x; }), 0.9);
    EXPECT_GE(covered("D2_xx", [&](double) { return D; }), 0.9);
    // Short lags: a line suffices, and almost no bin is flagged.
    o.lags = {1, 2, 3, 4};
    auto short_lags = estimators::kramers_moyal(s, o);
    curved = 0;
    for (const auto& f : short_lags.label("flag"))
        curved += f == "lag-nonlinear";
    EXPECT_LE(curved, 2u);
    // Lags beyond the relaxation (g tau = 2 and 3): X relaxes within them, and every filled bin
    // says so (lag-long), whatever the straight line through two lags would give.
    o.lags = {40, 60};
    auto long_lags = estimators::kramers_moyal(s, o);
    std::size_t flagged = 0;
    for (const auto& f : long_lags.label("flag"))
        flagged += f == "lag-long";
    EXPECT_EQ(flagged, long_lags.rows());
}

TEST(KramersMoyal, ItoSdeWithPositionDependentDiffusion) {
    // dx = (-D(x) U'(x) + D'(x)) dt + sqrt(2 D(x)) dW with U = x^2 / 2, D = 0.2 (1 + x^2 / 2):
    // stationary p ~ exp(-U), KM drift -D U' + D', KM diffusion D(x). Euler-Maruyama with small
    // steps, sampled every 10 steps.
    auto Dx = ito_D;
    auto drift = ito_drift;
    Series s = ito_walkers(10);
    estimators::KramersMoyalOptions o;
    o.lags = {1, 2, 3, 4};
    o.axes = {{-2, 2, 8}};
    auto km = estimators::kramers_moyal(s, o);
    EXPECT_GT(within(km, "x", "D2_xx", "D2_xx_error", 3, Dx), 0.75);
    EXPECT_GT(within(km, "x", "D1_x", "D1_x_error", 3, drift), 0.75);
    estimators::HistogramOptions ho;
    ho.axes = {{-2.5, 2.5, 10}};
    auto hist = estimators::histogram(s, ho);
    auto exact = [](double c) {
        auto cdf = [](double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); };
        return (cdf(c + 0.25) - cdf(c - 0.25)) / 0.5;
    };
    // Euler-Maruyama's O(h) bias on p is far below these errors at h = 0.005.
    EXPECT_GT(within(hist, "x", "density", "density_error", 3, exact), 0.8);
}

// Issue 14: the propagator route (Hummer 2005) on the same Ito SDE, at lags of 1 to 5 time units
// (the well relaxes in about 5) where Kramers-Moyal's extrapolation fails: D(x) on the bin
// boundaries within its errors, the same at every lag (the dynamics is Markovian), no plateau.
// The grid covers the whole distribution: transitions that leave it are lost.
TEST(Propagator, ItoSdeDiffusionAtLongLags) {
    auto Dx = ito_D;
    Series s = ito_walkers(13);
    estimators::PropagatorOptions o;
    o.lags = {20, 40, 100}; // 1, 2 and 5 time units; the well relaxes in about 1 / 0.2 = 5
    o.axes = {{-3.2, 3.2, 16}};
    auto p = estimators::propagator(s, o);
    ASSERT_EQ(p.rows(), 15u); // the inner boundaries of 16 bins
    std::size_t in2 = 0, ok = 0;
    for (std::size_t i = 0; i < p.rows(); ++i) {
        const double x = p.column("x")[i], v = p.column("D")[i], e = p.column("D_error")[i];
        ASSERT_GT(e, 0) << "boundary " << x;
        // The discretisation: bins of 0.4 against a D that varies on a scale of 1.4.
        in2 += std::abs(v - Dx(x)) <= 2 * e + 0.03 * Dx(x);
        ok += p.label("flag")[i] != "lag-dependent";
    }
    EXPECT_GE(in2, 14u);
    EXPECT_GE(ok, 14u) << "Markovian: the same D at every lag";
    // One D for every boundary fits a D(x) that varies only in effect: its value moves with the
    // lag, and its flag says so.
    EXPECT_GT(p.scalar("D_uniform_error"), 0);
    EXPECT_EQ(p.note("D_uniform_flag"), "lag-dependent");
}

TEST(Canonical, VectorisedSumsEqualPlainExp) {
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(-30, 30);
    std::vector<double> x(10007); // not a multiple of the vector width
    for (auto& v : x)
        v = u(rng);
    std::vector<double> lambdas{-20, -1.5, -0.01, 0, 0.3, 2, 25};
    std::vector<double> shift;
    for (double l : lambdas)
        shift.push_back(std::max(-l * -30, -l * 30));
    std::vector<double> s0(7), s1(7), s2(7), w2(7);
    estimators::canonical_sums(x.data(), x.size(), lambdas, shift, s0.data(), s1.data(), s2.data(),
                               w2.data());
    for (std::size_t g = 0; g < lambdas.size(); ++g) {
        long double r0 = 0, r1 = 0, r2 = 0, r3 = 0;
        for (double v : x) {
            long double w = std::exp(static_cast<long double>(-lambdas[g] * v - shift[g]));
            r0 += w, r1 += w * v, r2 += w * v * v, r3 += w * w;
        }
        EXPECT_NEAR(s0[g] / static_cast<double>(r0), 1.0, 1e-13) << "lambda " << lambdas[g];
        EXPECT_NEAR(s1[g] / static_cast<double>(r1), 1.0, 1e-12) << "lambda " << lambdas[g];
        EXPECT_NEAR(s2[g] / static_cast<double>(r2), 1.0, 1e-13) << "lambda " << lambdas[g];
        EXPECT_NEAR(w2[g] / static_cast<double>(r3), 1.0, 1e-13) << "lambda " << lambdas[g];
    }
}

TEST(Canonical, TwoDimensionalGaussianByNewton) {
    // X ~ N(mu, Sigma) in 2-D with correlation 0.6: with the prefactor ln Omega is the pdf itself.
    std::mt19937_64 rng(12);
    std::normal_distribution<double> n(0, 1);
    const double s1 = 1.0, s2 = 2.0, rho = 0.6, m1 = 0.5, m2 = -1.0;
    Series s;
    s.name = "2-D gaussian";
    s.components = {"a", "b"};
    s.dim = 2;
    s.frames = 200000;
    for (std::size_t k = 0; k < s.frames; ++k) {
        double z1 = n(rng), z2 = n(rng);
        s.x.push_back(m1 + s1 * z1);
        s.x.push_back(m2 + s2 * (rho * z1 + std::sqrt(1 - rho * rho) * z2));
    }
    estimators::CanonicalOptions o;
    o.points = {{0.5, -1.0}, {1.5, 0.0}, {-0.5, -3.0}, {0.0, 1.0}, {2.0, 2.0}};
    auto c = estimators::canonical(s, o);
    const double det = s1 * s1 * s2 * s2 * (1 - rho * rho);
    auto exact = [&](double a, double b) {
        double u = (a - m1) / s1, v = (b - m2) / s2;
        double q = (u * u - 2 * rho * u * v + v * v) / (1 - rho * rho);
        return -0.5 * q - 0.5 * std::log(std::pow(2 * std::numbers::pi, 2) * det);
    };
    const auto& lp = c.column("ln_omega_prefactor");
    const auto& lpe = c.column("ln_omega_prefactor_error");
    for (std::size_t k = 0; k < o.points.size(); ++k) {
        ASSERT_EQ(c.label("flag")[k], "ok") << k;
        EXPECT_NEAR(lp[k], exact(o.points[k][0], o.points[k][1]), 4 * lpe[k] + 2e-3)
            << "point " << k;
    }
    // lambda(x) for a Gaussian is Sigma^-1 (mu - x): at the mean it is zero.
    EXPECT_NEAR(c.column("lambda_a")[0], 0.0, 0.02);
    EXPECT_NEAR(c.column("lambda_b")[0], 0.0, 0.02);
}

TEST(ConstrainedAverage, BinnedAndCanonical) {
    // A = 2 X + noise: <A>^x = 2x, and canonically <A>^lambda = 2 x*(lambda) = 2x exactly.
    auto s = gaussian_chains(100000, 2, 0.3, 0.0, 1.0, 13);
    std::mt19937_64 rng(14);
    std::normal_distribution<double> n(0, 0.5);
    s.a_names = {"A"};
    for (double v : s.x)
        s.a.push_back(2 * v + n(rng));
    estimators::CanonicalOptions o;
    o.at = {-2.0, -1.0, 0.0, 0.7, 1.5};
    auto c = estimators::canonical(s, o);
    EXPECT_GT(within(c, "x", "A", "A_error", 4, [](double x) { return 2 * x; }), 0.99);
    estimators::ConditionalOptions co;
    co.axes = {{-2, 2, 8}};
    auto b = estimators::conditional_average(s, s.a, 1, s.a_names, co);
    // Bin means of 2X + noise are 2 <X>_bin (not 2 x_centre: the density tilts each bin).
    auto xm = estimators::conditional_average(s, s.x, 1, {"mean_x"}, co);
    const auto& A = b.column("A");
    const auto& Ae = b.column("A_error");
    const auto& mx = xm.column("mean_x");
    for (std::size_t k = 0; k < A.size(); ++k)
        EXPECT_NEAR(A[k], 2 * mx[k], 4 * Ae[k]) << "bin " << k;
}

// K ranks as K threads of one process, for the streams' collectives: each an exchange through
// one slot a rank between two barriers.
class ThreadRanks {
  public:
    explicit ThreadRanks(std::size_t K) : K_(K), sync_(static_cast<std::ptrdiff_t>(K)), slot_(K) {}
    estimators::Ranks of(std::size_t k) {
        estimators::Ranks r;
        r.rank = k, r.size = K_;
        r.broadcast = [this, k](std::vector<double>& v) {
            if (k == 0) slot_[0] = v;
            sync_.arrive_and_wait();
            if (k != 0) v = slot_[0];
            sync_.arrive_and_wait();
        };
        r.sum = [this, k](std::vector<double>& v) {
            slot_[k] = v;
            sync_.arrive_and_wait();
            if (k == 0)
                for (std::size_t j = 1; j < K_; ++j)
                    for (std::size_t q = 0; q < v.size(); ++q)
                        v[q] += slot_[j][q];
            sync_.arrive_and_wait();
        };
        r.gather = [this, k](const std::vector<double>& v) {
            slot_[k] = v;
            sync_.arrive_and_wait();
            std::vector<double> out;
            if (k == 0)
                for (const auto& w : slot_)
                    out.insert(out.end(), w.begin(), w.end());
            sync_.arrive_and_wait();
            return out;
        };
        r.pass_on = [this, k](const std::vector<double>& v) {
            slot_[k] = v;
            sync_.arrive_and_wait();
            std::vector<double> in = k > 0 ? slot_[k - 1] : std::vector<double>{};
            sync_.arrive_and_wait();
            return in;
        };
        return r;
    }

  private:
    std::size_t K_;
    std::barrier<> sync_;
    std::vector<std::vector<double>> slot_;
};

// tau_int and the summed autocovariance of a series shared out over K ranks, each adding its
// frames [F k / K, F (k + 1) / K): one process's to rounding, also where the shares are far
// shorter than the lags (each rank then takes the frames before it from several ranks back).
TEST(IntegratedTimeStream, RanksGiveOneProcesssSums) {
    using estimators::IntegratedTimeStream;
    const std::size_t F = 3001, R = 3, d = 2;
    std::mt19937_64 rng(11);
    std::normal_distribution<double> g;
    std::vector<double> x(F * R * d), state(R * d, 0.0);
    for (std::size_t t = 0; t < F; ++t)
        for (std::size_t k = 0; k < R * d; ++k) {
            state[k] = (k % d == 0 ? 0.97 : 0.6) * state[k] + g(rng);
            x[t * R * d + k] = state[k] + (k == 3 ? 1e3 : 0.0);
        }
    for (std::size_t lags : {std::size_t{100}, std::size_t{1500}}) {
        IntegratedTimeStream one(R, d, F, lags), one_cov(R, d, F, lags);
        one.add(x.data(), F);
        one_cov.add(x.data(), F);
        const auto whole = one.finish();
        const auto cov = one_cov.summed_autocovariance();
        for (std::size_t K : {2, 3, 7, 40}) {
            ThreadRanks ranks(K);
            std::vector<estimators::IntegratedTime> got(K);
            std::vector<double> got_cov;
            std::vector<std::thread> threads;
            for (std::size_t k = 0; k < K; ++k)
                threads.emplace_back([&, k] {
                    const auto r = ranks.of(k);
                    const std::size_t a = F * k / K, b = F * (k + 1) / K;
                    IntegratedTimeStream s(R, d, F, lags), c(R, d, F, lags);
                    s.shift_by(x.data()); // rank 0's first frame
                    c.shift_by(x.data());
                    for (std::size_t t = a; t < b; t += 64) {
                        s.add(&x[t * R * d], std::min<std::size_t>(64, b - t));
                        c.add(&x[t * R * d], std::min<std::size_t>(64, b - t));
                    }
                    got[k] = s.finish(r);
                    auto v = c.summed_autocovariance(r);
                    if (k == 0)
                        got_cov = std::move(v);
                    else
                        EXPECT_TRUE(v.empty());
                });
            for (auto& t : threads)
                t.join();
            for (std::size_t k = 0; k < K; ++k) {
                EXPECT_NEAR(got[k].tau, whole.tau, 1e-12 * whole.tau) << K << " ranks, " << lags;
                EXPECT_EQ(got[k].window, whole.window) << K << " ranks, rank " << k;
                EXPECT_EQ(got[k].converged, whole.converged) << K << " ranks, rank " << k;
            }
            ASSERT_EQ(got_cov.size(), cov.size()) << K << " ranks";
            for (std::size_t m = 0; m < cov.size(); ++m)
                EXPECT_NEAR(got_cov[m], cov[m], 1e-11 * cov[0]) << K << " ranks, lag " << m;
        }
    }
}

// tau_int of a series given in chunks: the same as of the series whole (to rounding) for any
// chunking, wherever Sokal's window falls within the lags summed; beyond, not converged at that
// many lags. Three replicas of two components of AR(1) series (tau ~ 10 frames, window ~ 50),
// one of them far from zero (the sums of products would lose the digits of the spread).
TEST(IntegratedTimeStream, EqualsTheWholeSeriesForAnyChunks) {
    using estimators::IntegratedTimeStream;
    const std::size_t F = 3001, R = 3, d = 2;
    std::mt19937_64 rng(7);
    std::normal_distribution<double> g;
    std::vector<double> x(F * R * d);
    std::vector<double> state(R * d, 0.0);
    for (std::size_t t = 0; t < F; ++t)
        for (std::size_t k = 0; k < R * d; ++k) {
            state[k] = (k % d == 0 ? 0.9 : 0.6) * state[k] + g(rng);
            x[t * R * d + k] = state[k] + (k == 3 ? 1e6 : 0.0);
        }
    const auto whole = estimators::integrated_time(x, F, R, d);
    ASSERT_TRUE(whole.converged);
    ASSERT_GT(whole.window, 30u);
    for (std::size_t lags : {std::size_t{5000}, std::size_t{200}, whole.window})
        for (std::size_t chunk : {std::size_t{1}, std::size_t{7}, std::size_t{256}, F}) {
            IntegratedTimeStream s(R, d, F, lags);
            for (std::size_t t = 0; t < F; t += chunk)
                s.add(&x[t * R * d], std::min(chunk, F - t));
            const auto it = s.finish();
            EXPECT_NEAR(it.tau, whole.tau, 1e-12 * whole.tau)
                << lags << " lags, chunks of " << chunk;
            EXPECT_EQ(it.window, whole.window) << lags << " lags, chunks of " << chunk;
            EXPECT_TRUE(it.converged);
        }
    // Fewer lags than the window: not converged, tau summed to them.
    IntegratedTimeStream short_lags(R, d, F, 20);
    short_lags.add(x.data(), F);
    const auto it = short_lags.finish();
    EXPECT_FALSE(it.converged);
    EXPECT_EQ(it.window, 20u);
    EXPECT_GT(it.tau, 5.0);
    // Fewer than 4 frames: no tau.
    IntegratedTimeStream few(R, d, 3, 10);
    few.add(x.data(), 3);
    EXPECT_FALSE(few.finish().converged);
    // The autocovariance summed over copies and components: each copy's, summed (to rounding
    // that grows with the lag here, from the copy 1e6 off zero).
    for (std::size_t lags : {std::size_t{20}, std::size_t{2000}}) {
        std::vector<double> sum(std::min(lags, F / 2) + 1, 0.0), one(F);
        for (std::size_t k = 0; k < R * d; ++k) {
            for (std::size_t t = 0; t < F; ++t)
                one[t] = x[t * R * d + k];
            const auto a = estimators::autocovariance(one.data(), F, sum.size() - 1);
            for (std::size_t m = 0; m < sum.size(); ++m)
                sum[m] += a[m];
        }
        IntegratedTimeStream s(R, d, F, lags);
        for (std::size_t t = 0; t < F; t += 256)
            s.add(&x[t * R * d], std::min<std::size_t>(256, F - t));
        const auto streamed = s.summed_autocovariance();
        ASSERT_EQ(streamed.size(), sum.size());
        for (std::size_t m = 0; m < sum.size(); ++m)
            EXPECT_NEAR(streamed[m], sum[m], 1e-11 * sum[0]) << lags << " lags, lag " << m;
    }
}

// Copies that differ but none of which moves (frozen atoms, each at its own place) never
// decorrelate: tau_int does not converge, held and streamed alike (streamed, each copy's own
// autocovariance was exactly zero and tau_int 1/2; held it was the rounding of the copies'
// means). One copy that moves beside them decides as usual; a constant series is no correlation.
TEST(IntegratedTimeStream, FrozenCopiesDoNotConverge) {
    using estimators::IntegratedTimeStream;
    const std::size_t F = 400, R = 8;
    std::vector<double> frozen(F * R);
    for (std::size_t t = 0; t < F; ++t)
        for (std::size_t r = 0; r < R; ++r)
            frozen[t * R + r] = 0.1 * static_cast<double>(r) + 3.7;
    const auto held = estimators::integrated_time(frozen, F, R, 1);
    IntegratedTimeStream stream(R, 1, F, F / 2);
    stream.add(frozen.data(), F);
    const auto streamed = stream.finish();
    for (const auto& it : {held, streamed}) {
        EXPECT_FALSE(it.converged);
        EXPECT_DOUBLE_EQ(it.tau, 0.5 + static_cast<double>(F / 2));
    }
    // One copy moving (an AR(1) series): its own tau_int, converged.
    std::mt19937_64 rng(3);
    std::normal_distribution<double> g;
    double s = 0;
    for (std::size_t t = 0; t < F; ++t)
        frozen[t * R] = s = 0.5 * s + g(rng);
    const auto moving = estimators::integrated_time(frozen, F, R, 1);
    IntegratedTimeStream again(R, 1, F, F / 2);
    again.add(frozen.data(), F);
    EXPECT_TRUE(moving.converged);
    EXPECT_LT(moving.tau, 10);
    EXPECT_NEAR(again.finish().tau, moving.tau, 1e-10);
    // Every copy at one value: nothing to correlate (tau 1/2), not frozen copies.
    std::vector<double> constant(F * R, 2.5);
    EXPECT_DOUBLE_EQ(estimators::integrated_time(constant, F, R, 1).tau, 0.5);
    IntegratedTimeStream flat(R, 1, F, F / 2);
    flat.add(constant.data(), F);
    EXPECT_DOUBLE_EQ(flat.finish().tau, 0.5);
}
