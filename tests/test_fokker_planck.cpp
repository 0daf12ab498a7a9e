// The Fokker-Planck SDE integrator (issue 15) on exact cases: the OU propagator, the stationary
// density of a double well, a mean first-passage time, and multiplicative noise, where the Ito
// term decides the answer.
#include "core/error.hpp"
#include "model/fokker_planck_model.hpp"
#include "results/result.hpp"
#include "sim/fokker_planck.hpp"

#include <gtest/gtest.h>

#include <array>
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

// The n-D integrator. A 2-D model from functions of (x, y): F, grad F, D (4 values, row-major),
// and optionally div D and v.
namespace {

using Vec2 = std::array<double, 2>;
using Mat2 = std::array<double, 4>;

sim::FokkerPlanckGridModel grid2(Vec2 lo, Vec2 hi, std::size_t n,
                                 const std::function<double(double, double)>& F,
                                 const std::function<Vec2(double, double)>& gradF,
                                 const std::function<Mat2(double, double)>& D,
                                 const std::function<Vec2(double, double)>& v = nullptr) {
    sim::FokkerPlanckGridModel m;
    m.lo = {lo[0], lo[1]}, m.hi = {hi[0], hi[1]}, m.nodes = {n, n};
    for (std::size_t i = 0; i < n; ++i)
        for (std::size_t j = 0; j < n; ++j) {
            const double x =
                lo[0] + (hi[0] - lo[0]) * static_cast<double>(i) / static_cast<double>(n - 1);
            const double y =
                lo[1] + (hi[1] - lo[1]) * static_cast<double>(j) / static_cast<double>(n - 1);
            m.F.push_back(F(x, y));
            for (double g : gradF(x, y))
                m.gradF.push_back(g);
            for (double d : D(x, y))
                m.D.push_back(d);
            if (v)
                for (double c : v(x, y))
                    m.v.push_back(c);
        }
    return m;
}

// exp(M) of a 2 x 2 matrix by scaling and squaring a Taylor series.
Mat2 expm(Mat2 a) {
    const int sq = 10;
    for (auto& v : a)
        v /= 1 << sq;
    Mat2 r{1, 0, 0, 1}, term{1, 0, 0, 1};
    auto mul = [](const Mat2& p, const Mat2& q) {
        return Mat2{p[0] * q[0] + p[1] * q[2], p[0] * q[1] + p[1] * q[3], p[2] * q[0] + p[3] * q[2],
                    p[2] * q[1] + p[3] * q[3]};
    };
    for (int k = 1; k < 12; ++k) {
        term = mul(term, a);
        for (auto& v : term)
            v /= k;
        for (int i = 0; i < 4; ++i)
            r[i] += term[i];
    }
    for (int k = 0; k < sq; ++k)
        r = mul(r, r);
    return r;
}

} // namespace

// A 2-D OU process with a full D tensor and a drift v that circulates: F = x^T K x / 2,
// v = -A K x with A antisymmetric (so exp(-F) stays stationary). dX = -M X dt + B dW with
// M = (D + A) K: from x0 the mean is exp(-M t) x0 and the covariance K^-1 - exp(-M t) K^-1
// exp(-M t)^T. Both schemes; the circulation is checked by the mean's rotation (without v the
// mean differs by 30 standard errors).
TEST(FokkerPlanckGrid, OrnsteinUhlenbeckWithTensorDiffusionAndDrift) {
    const Mat2 K{2, 0.5, 0.5, 1}, D{0.5, 0.2, 0.2, 0.3}, A{0, 0.4, -0.4, 0};
    const double t = 0.5;
    const Vec2 x0{1.0, -0.5};
    auto m = grid2(
        {-5, -5}, {5, 5}, 101,
        [&](double x, double y) { return 0.5 * (K[0] * x * x + 2 * K[1] * x * y + K[3] * y * y); },
        [&](double x, double y) {
            return Vec2{K[0] * x + K[1] * y, K[2] * x + K[3] * y};
        },
        [&](double, double) { return D; },
        [&](double x, double y) {
            const double gx = K[0] * x + K[1] * y, gy = K[2] * x + K[3] * y;
            return Vec2{-(A[0] * gx + A[1] * gy), -(A[2] * gx + A[3] * gy)};
        });
    Mat2 M{}; // (D + A) K
    for (int r = 0; r < 2; ++r)
        for (int c = 0; c < 2; ++c)
            M[r * 2 + c] = (D[r * 2] + A[r * 2]) * K[c] + (D[r * 2 + 1] + A[r * 2 + 1]) * K[2 + c];
    const Mat2 E = expm({-M[0] * t, -M[1] * t, -M[2] * t, -M[3] * t});
    const double det = K[0] * K[3] - K[1] * K[2];
    const Mat2 Ki{K[3] / det, -K[1] / det, -K[2] / det, K[0] / det};
    const Vec2 mean{E[0] * x0[0] + E[1] * x0[1], E[2] * x0[0] + E[3] * x0[1]};
    // E Ki E^T
    Mat2 EK{}, EKE{};
    for (int r = 0; r < 2; ++r)
        for (int c = 0; c < 2; ++c)
            EK[r * 2 + c] = E[r * 2] * Ki[c] + E[r * 2 + 1] * Ki[2 + c];
    for (int r = 0; r < 2; ++r)
        for (int c = 0; c < 2; ++c)
            EKE[r * 2 + c] = EK[r * 2] * E[c * 2] + EK[r * 2 + 1] * E[c * 2 + 1];
    const std::size_t W = 20000;
    std::vector<double> start;
    for (std::size_t w = 0; w < W; ++w)
        start.insert(start.end(), x0.begin(), x0.end());
    for (auto scheme : {sim::FokkerPlanckOptions::Scheme::euler_maruyama,
                        sim::FokkerPlanckOptions::Scheme::leimkuhler_matthews}) {
        sim::FokkerPlanckOptions o;
        o.scheme = scheme;
        o.dt = 1e-3;
        o.steps = 500;
        o.every = 500;
        o.threads = 2;
        auto run = sim::run_fokker_planck(m, start, o);
        ASSERT_EQ(run.frames, 2u);
        double s[2] = {0, 0}, c[3] = {0, 0, 0};
        for (std::size_t w = 0; w < W; ++w)
            for (int k = 0; k < 2; ++k)
                s[k] += run.x[(W + w) * 2 + k];
        const double mx = s[0] / W, my = s[1] / W;
        for (std::size_t w = 0; w < W; ++w) {
            const double dx = run.x[(W + w) * 2] - mx, dy = run.x[(W + w) * 2 + 1] - my;
            c[0] += dx * dx, c[1] += dx * dy, c[2] += dy * dy;
        }
        const double cxx = c[0] / (W - 1), cxy = c[1] / (W - 1), cyy = c[2] / (W - 1);
        const double exx = Ki[0] - EKE[0], exy = Ki[1] - EKE[1], eyy = Ki[3] - EKE[3];
        std::printf("mean (%.4f, %.4f) exact (%.4f, %.4f); cov %.4f %.4f %.4f exact %.4f %.4f "
                    "%.4f\n",
                    mx, my, mean[0], mean[1], cxx, cxy, cyy, exx, exy, eyy);
        EXPECT_NEAR(mx, mean[0], 4 * std::sqrt(exx / W));
        EXPECT_NEAR(my, mean[1], 4 * std::sqrt(eyy / W));
        // The error of a sample covariance: sqrt((S_aa S_bb + S_ab^2) / W).
        EXPECT_NEAR(cxx, exx, 4 * std::sqrt(2 * exx * exx / W));
        EXPECT_NEAR(cyy, eyy, 4 * std::sqrt(2 * eyy * eyy / W));
        EXPECT_NEAR(cxy, exy, 4 * std::sqrt((exx * eyy + exy * exy) / W));
        // Without the circulation the mean would be exp(-D K t) x0: far from the measured one.
        Mat2 DK{};
        for (int r = 0; r < 2; ++r)
            for (int cc = 0; cc < 2; ++cc)
                DK[r * 2 + cc] = -(D[r * 2] * K[cc] + D[r * 2 + 1] * K[2 + cc]) * t;
        const Mat2 E0 = expm(DK);
        EXPECT_GT(std::abs(E0[2] * x0[0] + E0[3] * x0[1] - my), 30 * std::sqrt(eyy / W));
    }
}

// Stationary density under a D(x, y) tensor whose off-diagonal varies along y and whose
// diagonal varies along x: F = (x^2 - 1)^2 + y^2 / 2 (symmetric in x), so <tanh 2x> = 0 and
// <x y> = 0 exactly, and <x^2>, <y^2> = 1 from quadrature. With div D (central differences of
// the table) the walkers sample exp(-F); without it they drift toward low D (x < 0) and
// <tanh 2x> is far below 0.
TEST(FokkerPlanckGrid, StationaryDensityUnderATensorDNeedsTheItoTerm) {
    auto F = [](double x, double y) { return (x * x - 1) * (x * x - 1) + 0.5 * y * y; };
    auto m = grid2(
        {-2.4, -4.5}, {2.4, 4.5}, 241, F,
        [](double x, double y) {
            return Vec2{4 * x * (x * x - 1), y};
        },
        [](double x, double y) {
            const double dxx = 0.3 + 0.2 * std::tanh(2 * x), dyy = 0.3;
            const double dxy = 0.08 * std::tanh(y);
            return Mat2{dxx, dxy, dxy, dyy};
        });
    m.gradF.clear(); // central differences of F, as a fitted table would have them
    // <x^2> of exp(-F) by quadrature on the x marginal.
    double z = 0, x2 = 0;
    for (int i = -24000; i <= 24000; ++i) {
        const double x = i * 1e-4, w = std::exp(-(x * x - 1) * (x * x - 1));
        z += w, x2 += w * x * x;
    }
    x2 /= z;
    auto measure = [&](bool ito) {
        sim::FokkerPlanckOptions o;
        o.dt = 1e-3;
        o.steps = 60000;
        o.every = 200;
        o.ito = ito;
        o.threads = 2;
        std::vector<double> start;
        std::mt19937_64 rng(3);
        std::normal_distribution<double> g;
        for (int w = 0; w < 256; ++w)
            start.push_back(w % 2 ? 1.0 : -1.0), start.push_back(g(rng));
        auto run = sim::run_fokker_planck(m, start, o);
        // Per walker averages after a burn-in of 40 frames, then over walkers.
        std::vector<double> th, xx, yy, xy;
        for (std::size_t w = 0; w < run.walkers; ++w) {
            double a = 0, b = 0, c = 0, d = 0, n = 0;
            for (std::size_t f = 40; f < run.frames; ++f) {
                const double x = run.x[(f * run.walkers + w) * 2],
                             y = run.x[(f * run.walkers + w) * 2 + 1];
                a += std::tanh(2 * x), b += x * x, c += y * y, d += x * y, n += 1;
            }
            th.push_back(a / n), xx.push_back(b / n), yy.push_back(c / n), xy.push_back(d / n);
        }
        return std::array<Moments, 4>{moments(th), moments(xx), moments(yy), moments(xy)};
    };
    const auto with = measure(true), without = measure(false);
    std::printf("<tanh 2x> %.4f +- %.4f (without div D %.4f +- %.4f); <x^2> %.4f +- %.4f "
                "exact %.4f; <y^2> %.4f +- %.4f; <xy> %.4f +- %.4f\n",
                with[0].mean, with[0].mean_error, without[0].mean, without[0].mean_error,
                with[1].mean, with[1].mean_error, x2, with[2].mean, with[2].mean_error,
                with[3].mean, with[3].mean_error);
    EXPECT_NEAR(with[0].mean, 0.0, 4 * with[0].mean_error + 0.01);
    EXPECT_NEAR(with[1].mean, x2, 4 * with[1].mean_error + 0.01);
    EXPECT_NEAR(with[2].mean, 1.0, 4 * with[2].mean_error + 0.01);
    EXPECT_NEAR(with[3].mean, 0.0, 4 * with[3].mean_error + 0.01);
    EXPECT_LT(without[0].mean, -10 * without[0].mean_error) << "exp(-F)/D leans to x < 0";
}

// A mean first-passage time in 2-D: F separable, the exit at x = b absorbing, y reflecting: the
// exact 1-D time of the x marginal.
TEST(FokkerPlanckGrid, MeanFirstPassageTimeIsTheOneOfItsMarginal) {
    auto Fx = [](double x) { return 2 * (x * x - 1) * (x * x - 1); };
    const double D = 0.4;
    auto m = grid2(
        {-2, -3}, {1, 3}, 301, [&](double x, double y) { return Fx(x) + 0.5 * y * y; },
        [](double x, double y) {
            return Vec2{8 * x * (x * x - 1), y};
        },
        [&](double, double) {
            return Mat2{D, 0.1, 0.1, 0.5};
        });
    const double exact = sim::mean_first_passage_time(
        Fx, [&](double) { return D; }, -2, -1, 1);
    sim::FokkerPlanckOptions o;
    o.dt = 2e-3;
    o.steps = 2000000;
    o.every = 0;
    o.threads = 2;
    o.upper_by_axis = {sim::FokkerPlanckOptions::Boundary::absorbing,
                       sim::FokkerPlanckOptions::Boundary::reflecting};
    o.lower_by_axis = {sim::FokkerPlanckOptions::Boundary::reflecting,
                       sim::FokkerPlanckOptions::Boundary::reflecting};
    std::vector<double> start;
    for (int w = 0; w < 1000; ++w)
        start.push_back(-1), start.push_back(0);
    auto run = sim::run_fokker_planck(m, start, o);
    std::vector<double> t;
    for (double e : run.exit_time)
        if (std::isfinite(e)) t.push_back(e);
    ASSERT_EQ(t.size(), 1000u);
    const auto mt = moments(t);
    std::printf("MFPT %.3f +- %.3f, exact %.3f\n", mt.mean, mt.mean_error, exact);
    EXPECT_NEAR(mt.mean, exact, 4 * mt.mean_error + 0.02 * exact);
}

// The domain: a flat F on an L of three cells of four; steps into the fourth are refused, and
// the walkers spread evenly over the three.
TEST(FokkerPlanckGrid, StepsOutOfTheDomainAreRefused) {
    sim::FokkerPlanckGridModel m;
    m.lo = {0, 0}, m.hi = {2, 2}, m.nodes = {3, 3};
    m.F.assign(9, 0.0);
    for (int i = 0; i < 9; ++i)
        m.D.insert(m.D.end(), {0.2, 0, 0, 0.2});
    m.domain = {1, 1, 1, 0}; // cell (1, 1), x > 1 and y > 1, is out
    sim::FokkerPlanckOptions o;
    o.dt = 1e-3;
    o.steps = 40000;
    o.every = 100;
    o.threads = 2;
    std::vector<double> start;
    for (int w = 0; w < 300; ++w)
        start.push_back(0.5), start.push_back(0.5);
    auto run = sim::run_fokker_planck(m, start, o);
    EXPECT_GT(run.refused, 0u);
    std::vector<double> share(3, 0.0);
    double n = 0;
    for (std::size_t f = 100; f < run.frames; ++f)
        for (std::size_t w = 0; w < run.walkers; ++w) {
            const double x = run.x[(f * run.walkers + w) * 2],
                         y = run.x[(f * run.walkers + w) * 2 + 1];
            ASSERT_FALSE(x > 1 && y > 1) << "a walker in the cell out of the domain";
            share[(x > 1 ? 2 : 0) + (y > 1 ? 1 : 0)] += 1, n += 1;
        }
    for (double s : share)
        EXPECT_NEAR(s / n, 1.0 / 3, 0.02);
    m.domain = {0, 0, 0, 1};
    EXPECT_THROW(sim::run_fokker_planck(m, {0.5, 0.5}, o), InputError); // starts outside
}

// 3-D: F = (x^2 + 2 y^2 + 3 z^2) / 2 with a full constant D. The stationary covariance is
// K^-1 = diag(1, 1/2, 1/3) whatever D is.
TEST(FokkerPlanckGrid, ThreeDimensionalStationaryCovariance) {
    sim::FokkerPlanckGridModel m;
    const std::size_t n = 25;
    m.lo = {-5, -5, -5}, m.hi = {5, 5, 5}, m.nodes = {n, n, n};
    const double k[3] = {1, 2, 3};
    const double D[9] = {0.6, 0.1, -0.1, 0.1, 0.4, 0.05, -0.1, 0.05, 0.3};
    for (std::size_t i = 0; i < n * n * n; ++i) {
        const std::size_t c[3] = {i / (n * n), (i / n) % n, i % n};
        double f = 0;
        for (int a = 0; a < 3; ++a) {
            const double x = -5 + 10.0 * static_cast<double>(c[a]) / static_cast<double>(n - 1);
            f += 0.5 * k[a] * x * x;
            m.gradF.push_back(k[a] * x);
        }
        m.F.push_back(f);
        m.D.insert(m.D.end(), D, D + 9);
    }
    sim::FokkerPlanckOptions o;
    o.scheme = sim::FokkerPlanckOptions::Scheme::leimkuhler_matthews;
    o.dt = 5e-3;
    o.steps = 20000;
    o.every = 100;
    o.threads = 2;
    const auto run = sim::run_fokker_planck(m, std::vector<double>(3 * 800, 0.0), o);
    double c[3][3] = {};
    double cnt = 0;
    for (std::size_t f = 40; f < run.frames; ++f)
        for (std::size_t w = 0; w < run.walkers; ++w, cnt += 1)
            for (int a = 0; a < 3; ++a)
                for (int b = 0; b < 3; ++b)
                    c[a][b] +=
                        run.x[(f * run.walkers + w) * 3 + a] * run.x[(f * run.walkers + w) * 3 + b];
    for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) {
            const double exact = a == b ? 1 / k[a] : 0.0;
            EXPECT_NEAR(c[a][b] / cnt, exact, 0.03) << a << b;
        }
}

TEST(FokkerPlanckGrid, BadModelsAreErrors) {
    sim::FokkerPlanckGridModel m;
    m.lo = {0, 0}, m.hi = {1, 1}, m.nodes = {2, 2};
    m.F.assign(4, 0.0);
    for (int i = 0; i < 4; ++i)
        m.D.insert(m.D.end(), {1, 2, 2, 1}); // not positive definite
    EXPECT_THROW(m.validate(), InputError);
    for (int i = 0; i < 4; ++i)
        m.D[4 * i + 1] = m.D[4 * i + 2] = 0.5;
    m.validate();
    m.D[1] = 0.4; // not symmetric
    EXPECT_THROW(m.validate(), InputError);
    m.D[1] = 0.5;
    m.domain = {1, 1};
    EXPECT_THROW(m.validate(), InputError); // one cell, two flags
    m.domain.clear();
    sim::FokkerPlanckOptions o;
    EXPECT_THROW(sim::run_fokker_planck(m, {0.5, 0.5, 0.5}, o), InputError); // 3 coordinates
    EXPECT_THROW(sim::run_fokker_planck(m, {0.5, 1.5}, o), InputError);      // outside
    o.lower_by_axis = {sim::FokkerPlanckOptions::Boundary::periodic,
                       sim::FokkerPlanckOptions::Boundary::reflecting};
    EXPECT_THROW(sim::run_fokker_planck(m, {0.5, 0.5}, o), InputError); // one periodic end
    o.lower_by_axis.clear();
    o.scheme = sim::FokkerPlanckOptions::Scheme::leimkuhler_matthews;
    m.D[4] = 0.9;
    EXPECT_THROW(sim::run_fokker_planck(m, {0.5, 0.5}, o), InputError); // D not constant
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

// The n-D model from synthetic results with known answers: a 2-D histogram of exp(-F) with 2 %
// errors and noise, a Kramers-Moyal tensor D(x, y) with 3 % errors, and a drift v that circulates
// along the contours of F (div(exp(-F) v) = 0). The fit must give back F, D, div D and v within
// its errors, a drift of an even variable must be left out, and the model must run.
struct Synthetic2d {
    std::vector<results::Result> results;
    static double F(double x, double y) { return (x * x - 1) * (x * x - 1) + y * y; }
    static std::array<double, 3> D(double x, double) { return {0.1 * (1 + 0.3 * x), 0.02, 0.05}; }
    static std::array<double, 2> v(double x, double y) {
        // 0.2 (-dF/dy, dF/dx)
        return {-0.2 * 2 * y, 0.2 * 4 * x * (x * x - 1)};
    }
    Synthetic2d(bool with_drift, bool even) {
        std::mt19937_64 rng(5);
        std::normal_distribution<double> g;
        const std::size_t nx = 20, ny = 16;
        const double lo[2] = {-2, -2}, w[2] = {4.0 / nx, 4.0 / ny};
        results::Result h;
        h.kind = "histogram";
        auto& hx = h.add_column("x");
        auto& hy = h.add_column("y");
        auto& hd = h.add_column("density");
        auto& he = h.add_column("density_error");
        auto& hc = h.add_column("count");
        std::vector<std::string> flags;
        double z = 0;
        for (std::size_t i = 0; i < nx; ++i)
            for (std::size_t j = 0; j < ny; ++j) {
                const double x = lo[0] + w[0] * (static_cast<double>(i) + 0.5);
                const double y = lo[1] + w[1] * (static_cast<double>(j) + 0.5);
                // The bin average of exp(-F), by a 10 x 10 midpoint rule.
                double a = 0;
                for (int u = 0; u < 10; ++u)
                    for (int t = 0; t < 10; ++t)
                        a += std::exp(-F(x - w[0] / 2 + w[0] * (u + 0.5) / 10,
                                         y - w[1] / 2 + w[1] * (t + 0.5) / 10)) /
                             100;
                hx.push_back(x), hy.push_back(y), hd.push_back(a), z += a * w[0] * w[1];
            }
        for (std::size_t k = 0; k < hd.size(); ++k) {
            hd[k] /= z;
            // Bins below 1e-4 of the peak are empty (the domain's edge).
            const bool empty = hd[k] < 1e-4 * 0.25;
            const double e = 0.02 * hd[k];
            hd[k] = empty ? 0.0 : hd[k] + e * g(rng);
            he.push_back(empty ? 0.0 : e), hc.push_back(empty ? 0 : 1000);
            flags.push_back(empty ? "empty" : "ok");
        }
        h.labels.emplace_back("flag", flags);
        results.push_back(h);
        results::Result km;
        km.kind = "kramers-moyal";
        auto& kx = km.add_column("x");
        auto& ky = km.add_column("y");
        km.add_column("D1_x"), km.add_column("D1_x_error"), km.add_column("D1_y"),
            km.add_column("D1_y_error");
        std::vector<double> d[3], de[3];
        std::vector<std::string> kf;
        const std::size_t mx = 10, my = 8;
        for (std::size_t i = 0; i < mx; ++i)
            for (std::size_t j = 0; j < my; ++j) {
                const double x = -1.8 + 3.6 * static_cast<double>(i) / (mx - 1.0);
                const double y = -1.4 + 2.8 * static_cast<double>(j) / (my - 1.0);
                kx.push_back(x), ky.push_back(y);
                const auto t = D(x, y);
                for (int c = 0; c < 3; ++c) {
                    const double e = 0.03 * (c == 1 ? 0.05 : t[c]);
                    d[c].push_back(t[c] + e * g(rng)), de[c].push_back(e);
                }
                kf.push_back("ok");
            }
        for (auto& c : {"D1_x", "D1_x_error", "D1_y", "D1_y_error"})
            km.column(c).assign(kx.size(), 0.01);
        km.add_column("D2_xx", d[0]), km.add_column("D2_xx_error", de[0]);
        km.add_column("D2_xy", d[1]), km.add_column("D2_xy_error", de[1]);
        km.add_column("D2_yy", d[2]), km.add_column("D2_yy_error", de[2]);
        km.add_column("count", std::vector<double>(kx.size(), 1000.0));
        km.labels.emplace_back("flag", kf);
        results.push_back(km);
        if (!with_drift) return;
        results::Result dr;
        dr.kind = "drift";
        auto& dx = dr.add_column("x");
        auto& dy = dr.add_column("y");
        std::vector<double> vx, vxe, vy, vye;
        for (std::size_t i = 0; i < 12; ++i)
            for (std::size_t j = 0; j < 10; ++j) {
                const double x = -1.65 + 3.3 * static_cast<double>(i) / 11.0;
                const double y = -1.35 + 2.7 * static_cast<double>(j) / 9.0;
                dx.push_back(x), dy.push_back(y);
                const auto t = v(x, y);
                vx.push_back(t[0] + 0.01 * g(rng)), vxe.push_back(0.01);
                vy.push_back(t[1] + 0.01 * g(rng)), vye.push_back(0.01);
            }
        dr.add_column("drift_x", vx), dr.add_column("drift_x_error", vxe);
        dr.add_column("drift_y", vy), dr.add_column("drift_y_error", vye);
        dr.labels.emplace_back("flag", std::vector<std::string>(dx.size(), "ok"));
        if (even) dr.info.emplace_back("zero_drift_check", "FAILED");
        results.push_back(dr);
    }
};

TEST(ModelFit, TwoDimensionalModelGivesBackFDAndTheDrift) {
    const Synthetic2d s(true, false);
    const auto m = model::fit_model(s.results, model::ModelOptions{});
    ASSERT_EQ(m.kind, "fokker-planck-model-nd");
    const auto &x = m.column("x"), &y = m.column("y"), &F = m.column("F");
    const auto& dom = m.column("domain");
    // F up to a constant, where it is below 4 kT: its mean offset first.
    double off = 0, n = 0;
    for (std::size_t k = 0; k < x.size(); ++k)
        if (dom[k] != 0 && Synthetic2d::F(x[k], y[k]) < 4)
            off += F[k] - Synthetic2d::F(x[k], y[k]), n += 1;
    off /= n;
    double worst_F = 0, worst_D = 0, worst_div = 0, worst_v = 0;
    for (std::size_t k = 0; k < x.size(); ++k) {
        if (dom[k] == 0 || Synthetic2d::F(x[k], y[k]) >= 4) continue;
        // D and v within their bins (beyond them they are held at the edge values)
        if (std::abs(x[k]) > 1.6 || std::abs(y[k]) > 1.3) continue;
        worst_F = std::max(worst_F, std::abs(F[k] - off - Synthetic2d::F(x[k], y[k])) /
                                        std::max(m.column("F_error")[k], 0.01));
        const auto t = Synthetic2d::D(x[k], y[k]);
        const char* names[3] = {"D_xx", "D_xy", "D_yy"};
        for (int c = 0; c < 3; ++c)
            worst_D = std::max(worst_D, std::abs(m.column(names[c])[k] - t[c]) /
                                            m.column(std::string(names[c]) + "_error")[k]);
        // div D = (dD_xx/dx + dD_xy/dy, dD_xy/dx + dD_yy/dy) = (0.03, 0).
        worst_div = std::max(
            {worst_div, std::abs(m.column("divD_x")[k] - 0.03), std::abs(m.column("divD_y")[k])});
        const auto v = Synthetic2d::v(x[k], y[k]);
        worst_v = std::max({worst_v, std::abs(m.column("v_x")[k] - v[0]) / m.column("v_x_error")[k],
                            std::abs(m.column("v_y")[k] - v[1]) / m.column("v_y_error")[k]});
    }
    std::printf("largest deviations: F %.2f sigma, D %.2f sigma, div D %.4f, v %.2f sigma\n",
                worst_F, worst_D, worst_div, worst_v);
    EXPECT_LT(worst_F, 4);
    EXPECT_LT(worst_D, 4);
    EXPECT_LT(worst_div, 0.015);
    EXPECT_LT(worst_v, 4);
    const auto g = model::to_sde_grid_model(m);
    EXPECT_EQ(g.dim(), 2u);
    EXPECT_FALSE(g.v.empty());
    // Walkers stay in the domain and sample exp(-F): <x^2> of the exact density.
    sim::FokkerPlanckOptions o;
    o.dt = 2e-3;
    o.steps = 40000;
    o.every = 100;
    o.threads = 2;
    std::vector<double> start;
    for (int w = 0; w < 256; ++w)
        start.push_back(w % 2 ? 1.0 : -1.0), start.push_back(0.0);
    const auto run = sim::run_fokker_planck(g, start, o);
    double s2 = 0, cnt = 0, zq = 0, x2 = 0;
    for (std::size_t f = 100; f < run.frames; ++f)
        for (std::size_t w = 0; w < run.walkers; ++w)
            s2 += std::pow(run.x[(f * run.walkers + w) * 2], 2), cnt += 1;
    for (int i = -20000; i <= 20000; ++i) {
        const double xx = i * 1e-4, e = std::exp(-(xx * xx - 1) * (xx * xx - 1));
        zq += e, x2 += e * xx * xx;
    }
    std::printf("<x^2> of the model's walkers %.4f, of exp(-F) %.4f\n", s2 / cnt, x2 / zq);
    EXPECT_NEAR(s2 / cnt, x2 / zq, 0.03);
}

TEST(ModelFit, TwoDimensionalModelLeavesOutTheDriftOfAnEvenVariable) {
    const auto m = model::fit_model(Synthetic2d(true, true).results, model::ModelOptions{});
    EXPECT_FALSE(m.has_column("v_x"));
    EXPECT_NE(m.note("v_from").find("even"), std::string::npos) << m.note("v_from");
    EXPECT_FALSE(m.warnings.empty()) << "a non-zero drift of an even variable is a warning";
    const auto plain = model::fit_model(Synthetic2d(false, false).results, model::ModelOptions{});
    EXPECT_FALSE(plain.has_column("v_x"));
    model::ModelOptions c;
    c.constant_diffusion = true;
    const auto constant = model::fit_model(Synthetic2d(false, false).results, c);
    const auto& dxx = constant.column("D_xx");
    EXPECT_DOUBLE_EQ(dxx.front(), dxx.back());
    EXPECT_NEAR(dxx.front(), 0.1, 0.01);
}

TEST(ModelFit, TwoDimensionalModelRefusesWhatItCannotUse) {
    auto r = Synthetic2d(false, false).results;
    auto no_km = r;
    no_km.pop_back();
    EXPECT_THROW(model::fit_model(no_km, model::ModelOptions{}), InputError);
    model::ModelOptions o;
    o.diffusion = "propagator";
    EXPECT_THROW(model::fit_model(r, o), InputError);
    auto sparse = r;
    sparse[0].info.emplace_back("binning", "sparse");
    EXPECT_THROW(model::fit_model(sparse, model::ModelOptions{}), InputError);
    auto flagged = r;
    for (auto& f : flagged[1].labels.front().second)
        f = "inertial";
    EXPECT_THROW(model::fit_model(flagged, model::ModelOptions{}), InputError);
}

} // namespace
} // namespace cg
