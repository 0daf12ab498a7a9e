#include "sim/fokker_planck.hpp"

#include "core/error.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>
#include <thread>

namespace cg::sim {

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

// Central differences inside, one-sided at the ends.
std::vector<double> derivative(const std::vector<double>& f, double h) {
    const std::size_t n = f.size();
    std::vector<double> d(n);
    for (std::size_t i = 0; i < n; ++i) {
        const std::size_t a = i == 0 ? 0 : i - 1, b = i + 1 == n ? n - 1 : i + 1;
        d[i] = (f[b] - f[a]) / (static_cast<double>(b - a) * h);
    }
    return d;
}

} // namespace

void FokkerPlanckModel::validate() const {
    const std::size_t n = F.size();
    if (!(std::isfinite(lo) && std::isfinite(hi) && hi > lo))
        throw InputError(fmt::format("the model's grid {} .. {}: finite, with hi > lo", lo, hi));
    if (n < 2) throw InputError("the model needs F and D on at least 2 nodes");
    auto check = [&](const std::vector<double>& t, const char* name, bool optional) {
        if (optional && t.empty()) return;
        if (t.size() != n)
            throw InputError(
                fmt::format("the model's {} has {} nodes, F has {}", name, t.size(), n));
        for (std::size_t i = 0; i < n; ++i)
            if (!std::isfinite(t[i]))
                throw InputError(fmt::format("the model's {} at node {} is not finite", name, i));
    };
    check(F, "F", false);
    check(D, "D", false);
    check(v, "v", true);
    check(dF, "dF", true);
    check(dD, "dD", true);
    for (std::size_t i = 0; i < n; ++i)
        if (!(D[i] > 0))
            throw InputError(
                fmt::format("the model's D at node {} is {}: D must be above 0", i, D[i]));
}

void FokkerPlanckModel::coefficients(std::vector<double>& a, std::vector<double>& b,
                                     bool ito) const {
    const std::size_t n = F.size();
    const double h = (hi - lo) / static_cast<double>(n - 1);
    const std::vector<double> f1 = dF.empty() ? derivative(F, h) : dF;
    const std::vector<double> d1 = dD.empty() ? derivative(D, h) : dD;
    a.resize(n), b.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        a[i] = (v.empty() ? 0.0 : v[i]) - D[i] * f1[i] + (ito ? d1[i] : 0.0);
        b[i] = std::sqrt(2 * D[i]);
    }
}

FokkerPlanckRun run_fokker_planck(const FokkerPlanckModel& model, const std::vector<double>& start,
                                  const FokkerPlanckOptions& o) {
    using Boundary = FokkerPlanckOptions::Boundary;
    model.validate();
    if (!(o.dt > 0) || !std::isfinite(o.dt))
        throw InputError(fmt::format("the time step {} must be a finite number above 0", o.dt));
    if ((o.lower == Boundary::periodic) != (o.upper == Boundary::periodic))
        throw InputError("periodic boundaries come in pairs: both ends or neither");
    const double lo = model.lo, hi = model.hi, L = hi - lo;
    // Starts within rounding of an end are at the end (a user types -1.8 for -1.7999999999999998).
    std::vector<double> x0(start);
    for (std::size_t w = 0; w < x0.size(); ++w) {
        const double tol = 1e-9 * L;
        if (!(x0[w] >= lo - tol && x0[w] <= hi + tol))
            throw InputError(fmt::format("walker {} starts at {:.10g}, outside the model's "
                                         "{:.10g} .. {:.10g}",
                                         w, x0[w], lo, hi));
        x0[w] = std::clamp(x0[w], lo, hi);
    }
    std::vector<double> a, b;
    model.coefficients(a, b, o.ito);
    const std::size_t n = a.size();
    const bool lm = o.scheme == FokkerPlanckOptions::Scheme::leimkuhler_matthews;
    if (lm) {
        const auto [mn, mx] = std::minmax_element(model.D.begin(), model.D.end());
        if (*mx > *mn * (1 + 1e-12))
            throw InputError("the Leimkuhler-Matthews scheme is for a constant D (additive "
                             "noise); use Euler-Maruyama for a D(x)");
    }
    const double h = L / static_cast<double>(n - 1), inv_h = 1 / h, sdt = std::sqrt(o.dt);
    // Per node: the drift times dt and the noise times sqrt(dt), with the slopes to the next.
    std::vector<double> A(n), dA(n), Bn(n), dB(n);
    for (std::size_t i = 0; i < n; ++i) {
        A[i] = a[i] * o.dt, Bn[i] = b[i] * sdt;
        dA[i] = i + 1 < n ? (a[i + 1] - a[i]) * o.dt : 0.0;
        dB[i] = i + 1 < n ? (b[i + 1] - b[i]) * sdt : 0.0;
    }

    FokkerPlanckRun run;
    const std::size_t W = start.size();
    run.walkers = W;
    run.frames = o.every ? o.steps / o.every + 1 : 0;
    run.frame_time = static_cast<double>(o.every) * o.dt;
    run.x.assign(run.frames * W, nan);
    run.exit_time.assign(W, nan);
    run.final_x.assign(W, nan);

    // Walkers in chunks of 64, each chunk its own random stream: the same numbers whatever the
    // thread count.
    constexpr std::size_t chunk = 64;
    const std::size_t chunks = (W + chunk - 1) / chunk;
    auto work = [&](std::size_t c0, std::size_t c1) {
        for (std::size_t c = c0; c < c1; ++c) {
            std::mt19937_64 rng(o.seed * 0x9E3779B97F4A7C15ull + c);
            std::normal_distribution<double> normal(0, 1);
            std::uniform_real_distribution<double> uniform(0, 1);
            for (std::size_t w = c * chunk; w < std::min(W, (c + 1) * chunk); ++w) {
                double x = x0[w], xi = lm ? normal(rng) : 0.0;
                if (run.frames) run.x[w] = x;
                bool alive = true;
                for (std::size_t s = 1; s <= o.steps && alive; ++s) {
                    double u = (x - lo) * inv_h;
                    const auto i =
                        static_cast<std::size_t>(std::clamp(u, 0.0, static_cast<double>(n - 2)));
                    const double f = u - static_cast<double>(i);
                    const double drift = A[i] + f * dA[i], noise = Bn[i] + f * dB[i];
                    const double z = normal(rng), xprev = x;
                    if (lm) {
                        x += drift + noise * 0.5 * (xi + z);
                        xi = z;
                    } else {
                        x += drift + noise * z;
                    }
                    // An absorbing end also takes walkers whose path crossed it within the
                    // step and came back: the Brownian bridge between the two ends of the step
                    // crosses a level at distance a and b from them with probability
                    // exp(-a b / (D dt)) (without this the mean exit time is first order in
                    // dt, 4-6 % high at the default step).
                    const double Ddt = 0.5 * noise * noise;
                    auto bridge = [&](double level) {
                        const double d0 = std::abs(level - xprev), d1 = std::abs(level - x);
                        return Ddt > 0 && uniform(rng) < std::exp(-d0 * d1 / Ddt);
                    };
                    if (x >= lo && x <= hi &&
                        ((o.lower == Boundary::absorbing && bridge(lo)) ||
                         (o.upper == Boundary::absorbing && bridge(hi)))) {
                        run.exit_time[w] = static_cast<double>(s) * o.dt;
                        alive = false;
                    } else if (x < lo || x > hi) {
                        const Boundary edge = x < lo ? o.lower : o.upper;
                        if (edge == Boundary::absorbing) {
                            run.exit_time[w] = static_cast<double>(s) * o.dt;
                            alive = false;
                        } else if (edge == Boundary::periodic) {
                            x = lo + (x - lo) - L * std::floor((x - lo) / L);
                        } else {
                            x = x < lo ? 2 * lo - x : 2 * hi - x;
                            x = std::clamp(x, lo, hi); // a step longer than the domain
                        }
                    }
                    if (alive && o.every && s % o.every == 0) run.x[(s / o.every) * W + w] = x;
                }
                run.final_x[w] = alive ? x : nan;
            }
        }
    };
    const auto t0 = std::chrono::steady_clock::now();
    const unsigned T = std::max(1u, std::min<unsigned>(o.threads, static_cast<unsigned>(chunks)));
    if (T == 1) {
        work(0, chunks);
    } else {
        std::vector<std::thread> pool;
        for (unsigned t = 0; t < T; ++t)
            pool.emplace_back(work, chunks * t / T, chunks * (t + 1) / T);
        for (auto& th : pool)
            th.join();
    }
    run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return run;
}

double mean_first_passage_time(const std::function<double(double)>& F,
                               const std::function<double(double)>& D, double a, double x0,
                               double b, std::size_t n) {
    if (!(a < x0 && x0 < b)) throw InputError("the first-passage time needs a < x0 < b");
    n += n % 2; // Simpson: an even number of intervals
    // Inner integral I(y) = int_a^y exp(-F) by the trapezoid rule on a fine grid from a to b.
    const std::size_t m = 8 * n;
    const double hy = (b - a) / static_cast<double>(m);
    std::vector<double> inner(m + 1, 0.0);
    for (std::size_t k = 1; k <= m; ++k) {
        const double y0 = a + hy * static_cast<double>(k - 1), y1 = y0 + hy;
        inner[k] = inner[k - 1] + 0.5 * hy * (std::exp(-F(y0)) + std::exp(-F(y1)));
    }
    auto I = [&](double y) {
        const double u = (y - a) / hy;
        const auto k = std::min(static_cast<std::size_t>(u), m - 1);
        return inner[k] + (u - static_cast<double>(k)) * (inner[k + 1] - inner[k]);
    };
    const double hx = (b - x0) / static_cast<double>(n);
    double sum = 0;
    for (std::size_t k = 0; k <= n; ++k) {
        const double y = x0 + hx * static_cast<double>(k);
        const double c = (k == 0 || k == n) ? 1 : (k % 2 ? 4 : 2);
        sum += c * std::exp(F(y)) / D(y) * I(y);
    }
    return sum * hx / 3;
}

} // namespace cg::sim
