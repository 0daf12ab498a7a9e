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

// Runs work(c0, c1) over the chunks [0, chunks) on up to `threads` threads, each a contiguous
// range of chunks (every chunk has its own random stream: the numbers do not depend on the
// threads); returns the wall time in seconds.
double run_chunks(std::size_t chunks, unsigned threads,
                  const std::function<void(std::size_t, std::size_t)>& work) {
    const auto t0 = std::chrono::steady_clock::now();
    const unsigned T = std::max(1u, std::min<unsigned>(threads, static_cast<unsigned>(chunks)));
    if (T == 1) {
        work(0, chunks);
    } else {
        std::vector<std::thread> pool;
        for (unsigned t = 0; t < T; ++t)
            pool.emplace_back(work, chunks * t / T, chunks * (t + 1) / T);
        for (auto& th : pool)
            th.join();
    }
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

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
    run.seconds = run_chunks(chunks, o.threads, work);
    return run;
}

namespace {

// A small dense Cholesky factor (lower, row-major) of the n x n matrix m; false unless m is
// positive definite.
bool cholesky(const double* m, double* l, std::size_t n) {
    for (std::size_t i = 0; i < n * n; ++i)
        l[i] = 0;
    for (std::size_t i = 0; i < n; ++i)
        for (std::size_t j = 0; j <= i; ++j) {
            double s = m[i * n + j];
            for (std::size_t k = 0; k < j; ++k)
                s -= l[i * n + k] * l[j * n + k];
            if (i == j) {
                if (!(s > 0)) return false;
                l[i * n + i] = std::sqrt(s);
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    return true;
}

// Row-major strides of a grid with these counts per axis (the last axis fastest).
std::vector<std::size_t> strides(const std::vector<std::size_t>& count) {
    std::vector<std::size_t> s(count.size(), 1);
    for (std::size_t a = count.size(); a-- > 1;)
        s[a - 1] = s[a] * count[a];
    return s;
}

} // namespace

std::size_t FokkerPlanckGridModel::size() const {
    std::size_t n = nodes.empty() ? 0 : 1;
    for (auto k : nodes)
        n *= k;
    return n;
}

void FokkerPlanckGridModel::validate() const {
    const std::size_t d = dim();
    if (d < 1 || d > 3) throw InputError(fmt::format("the grid model has {} axes: 1 to 3", d));
    if (lo.size() != d || hi.size() != d)
        throw InputError("the grid model's lo, hi and nodes need one value per axis");
    for (std::size_t a = 0; a < d; ++a) {
        if (!(std::isfinite(lo[a]) && std::isfinite(hi[a]) && hi[a] > lo[a]))
            throw InputError(fmt::format("the model's axis {}: {} .. {}: finite, with hi > lo", a,
                                         lo[a], hi[a]));
        if (nodes[a] < 2 || nodes[a] > 100000)
            throw InputError(
                fmt::format("the model's axis {} has {} nodes: 2 or more", a, nodes[a]));
    }
    const std::size_t n = size();
    if (n > 50000000) throw InputError(fmt::format("the model has {} nodes: too many", n));
    auto check = [&](const std::vector<double>& t, const char* name, std::size_t per,
                     bool optional) {
        if (optional && t.empty()) return;
        if (t.size() != n * per)
            throw InputError(fmt::format("the model's {} has {} values for {} nodes ({} each)",
                                         name, t.size(), n, per));
        for (std::size_t i = 0; i < t.size(); ++i)
            if (!std::isfinite(t[i]))
                throw InputError(
                    fmt::format("the model's {} at node {} is not finite", name, i / per));
    };
    check(F, "F", 1, false);
    check(D, "D", d * d, false);
    check(gradF, "grad F", d, true);
    check(divD, "div D", d, true);
    check(v, "v", d, true);
    double l[9];
    for (std::size_t i = 0; i < n; ++i) {
        const double* m = &D[i * d * d];
        for (std::size_t a = 0; a < d; ++a)
            for (std::size_t b = 0; b < a; ++b)
                if (std::abs(m[a * d + b] - m[b * d + a]) >
                    1e-12 * (std::abs(m[a * d + a]) + std::abs(m[b * d + b])))
                    throw InputError(fmt::format("the model's D at node {} is not symmetric", i));
        if (!cholesky(m, l, d))
            throw InputError(fmt::format("the model's D at node {} is not positive definite", i));
    }
    if (!domain.empty()) {
        std::size_t cells = 1, in = 0;
        for (auto k : nodes)
            cells *= k - 1;
        if (domain.size() != cells)
            throw InputError(
                fmt::format("the model's domain has {} cells, the grid {}", domain.size(), cells));
        for (auto c : domain)
            in += c != 0;
        if (!in) throw InputError("the model's domain holds no cell");
    }
}

void FokkerPlanckGridModel::coefficients(std::vector<double>& a, std::vector<double>& b,
                                         bool ito) const {
    const std::size_t d = dim(), n = size();
    const std::vector<std::size_t> st = strides(nodes);
    std::vector<double> h(d);
    for (std::size_t k = 0; k < d; ++k)
        h[k] = (hi[k] - lo[k]) / static_cast<double>(nodes[k] - 1);
    // The derivative along axis k of a per-node table (component c of `per`): central inside,
    // one-sided at the ends.
    auto diff = [&](const std::vector<double>& t, std::size_t per, std::size_t c, std::size_t i,
                    std::size_t k) {
        const std::size_t ik = (i / st[k]) % nodes[k];
        const std::size_t i0 = ik == 0 ? i : i - st[k], i1 = ik + 1 == nodes[k] ? i : i + st[k];
        const double span = static_cast<double>((i1 - i0) / st[k]) * h[k];
        return (t[i1 * per + c] - t[i0 * per + c]) / span;
    };
    a.assign(n * d, 0.0);
    b.assign(n * d * d, 0.0);
    double twoD[9];
    for (std::size_t i = 0; i < n; ++i) {
        const double* m = &D[i * d * d];
        for (std::size_t r = 0; r < d; ++r) {
            double s = v.empty() ? 0.0 : v[i * d + r];
            for (std::size_t c = 0; c < d; ++c) {
                const double g = gradF.empty() ? diff(F, 1, 0, i, c) : gradF[i * d + c];
                s -= m[r * d + c] * g;
                if (ito && divD.empty()) s += diff(D, d * d, r * d + c, i, c);
            }
            if (ito && !divD.empty()) s += divD[i * d + r];
            a[i * d + r] = s;
        }
        for (std::size_t k = 0; k < d * d; ++k)
            twoD[k] = 2 * m[k];
        cholesky(twoD, &b[i * d * d], d);
    }
}

bool FokkerPlanckGridModel::inside(const double* x) const {
    if (domain.empty()) return true;
    std::size_t cell = 0;
    for (std::size_t a = 0; a < dim(); ++a) {
        const double u = (x[a] - lo[a]) / (hi[a] - lo[a]) * static_cast<double>(nodes[a] - 1);
        const auto k =
            static_cast<std::size_t>(std::clamp(u, 0.0, static_cast<double>(nodes[a] - 2)));
        cell = cell * (nodes[a] - 1) + k;
    }
    return domain[cell] != 0;
}

FokkerPlanckGridRun run_fokker_planck(const FokkerPlanckGridModel& model,
                                      const std::vector<double>& start,
                                      const FokkerPlanckOptions& o) {
    using Boundary = FokkerPlanckOptions::Boundary;
    model.validate();
    const std::size_t d = model.dim();
    if (!(o.dt > 0) || !std::isfinite(o.dt))
        throw InputError(fmt::format("the time step {} must be a finite number above 0", o.dt));
    std::vector<Boundary> lower(o.lower_by_axis), upper(o.upper_by_axis);
    if (lower.empty()) lower.assign(d, o.lower);
    if (upper.empty()) upper.assign(d, o.upper);
    if (lower.size() != d || upper.size() != d)
        throw InputError(fmt::format("the ends are given for {} and {} axes; the model has {}",
                                     lower.size(), upper.size(), d));
    for (std::size_t k = 0; k < d; ++k)
        if ((lower[k] == Boundary::periodic) != (upper[k] == Boundary::periodic))
            throw InputError(fmt::format("axis {}: periodic ends come in pairs", k));
    if (start.size() % d)
        throw InputError(fmt::format("{} start coordinates for a {}-D model", start.size(), d));
    const std::size_t W = start.size() / d;
    std::vector<double> x0(start);
    for (std::size_t w = 0; w < W; ++w) {
        for (std::size_t k = 0; k < d; ++k) {
            const double L = model.hi[k] - model.lo[k], tol = 1e-9 * L;
            double& x = x0[w * d + k];
            if (!(x >= model.lo[k] - tol && x <= model.hi[k] + tol))
                throw InputError(fmt::format("walker {} starts at {:.10g} on axis {}, outside "
                                             "the model's {:.10g} .. {:.10g}",
                                             w, x, k, model.lo[k], model.hi[k]));
            x = std::clamp(x, model.lo[k], model.hi[k]);
        }
        if (!model.inside(&x0[w * d]))
            throw InputError(fmt::format("walker {} starts outside the model's domain (a cell "
                                         "the histogram did not fill)",
                                         w));
    }
    const bool lm = o.scheme == FokkerPlanckOptions::Scheme::leimkuhler_matthews;
    if (lm)
        for (std::size_t i = 1; i < model.size(); ++i)
            for (std::size_t k = 0; k < d * d; ++k)
                if (std::abs(model.D[i * d * d + k] - model.D[k]) >
                    1e-12 * std::abs(model.D[(k / d) * (d + 1)]))
                    throw InputError("the Leimkuhler-Matthews scheme is for a constant D "
                                     "(additive noise); use Euler-Maruyama for a D(x)");
    std::vector<double> A, B;
    model.coefficients(A, B, o.ito);
    const double sdt = std::sqrt(o.dt);
    for (auto& v : A)
        v *= o.dt;
    for (auto& v : B)
        v *= sdt;
    const std::vector<std::size_t> st = strides(model.nodes);
    double lo[3], hi[3], L[3], inv_h[3], top[3];
    for (std::size_t k = 0; k < d; ++k) {
        lo[k] = model.lo[k], hi[k] = model.hi[k], L[k] = hi[k] - lo[k];
        top[k] = static_cast<double>(model.nodes[k] - 2);
        inv_h[k] = static_cast<double>(model.nodes[k] - 1) / L[k];
    }
    const std::size_t corners = std::size_t{1} << d, dd = d * d;

    FokkerPlanckGridRun run;
    run.walkers = W, run.dim = d;
    run.frames = o.every ? o.steps / o.every + 1 : 0;
    run.frame_time = static_cast<double>(o.every) * o.dt;
    run.x.assign(run.frames * W * d, nan);
    run.exit_time.assign(W, nan);
    run.final_x.assign(W * d, nan);
    constexpr std::size_t chunk = 64;
    const std::size_t chunks = (W + chunk - 1) / chunk;
    std::vector<std::size_t> refused(chunks, 0);
    auto work = [&](std::size_t c0, std::size_t c1) {
        for (std::size_t c = c0; c < c1; ++c) {
            std::mt19937_64 rng(o.seed * 0x9E3779B97F4A7C15ull + c);
            std::normal_distribution<double> normal(0, 1);
            std::uniform_real_distribution<double> uniform(0, 1);
            for (std::size_t w = c * chunk; w < std::min(W, (c + 1) * chunk); ++w) {
                double x[3], xp[3], xi[3] = {0, 0, 0}, z[3], drift[3], noise[9];
                for (std::size_t k = 0; k < d; ++k) {
                    x[k] = x0[w * d + k];
                    if (lm) xi[k] = normal(rng);
                    if (run.frames) run.x[w * d + k] = x[k];
                }
                bool alive = true;
                for (std::size_t s = 1; s <= o.steps && alive; ++s) {
                    // Multilinear interpolation of the drift and the noise's factor.
                    std::size_t base = 0;
                    double f[3];
                    for (std::size_t k = 0; k < d; ++k) {
                        const double u = (x[k] - lo[k]) * inv_h[k];
                        const double uc = std::clamp(u, 0.0, top[k]);
                        const auto i = static_cast<std::size_t>(uc);
                        f[k] = std::clamp(u - static_cast<double>(i), 0.0, 1.0);
                        base += i * st[k];
                    }
                    for (std::size_t k = 0; k < d; ++k)
                        drift[k] = 0;
                    for (std::size_t k = 0; k < dd; ++k)
                        noise[k] = 0;
                    for (std::size_t cn = 0; cn < corners; ++cn) {
                        double wgt = 1;
                        std::size_t node = base;
                        for (std::size_t k = 0; k < d; ++k) {
                            const bool up = (cn >> k) & 1;
                            wgt *= up ? f[k] : 1 - f[k];
                            node += up ? st[k] : 0;
                        }
                        if (wgt == 0) continue;
                        for (std::size_t k = 0; k < d; ++k)
                            drift[k] += wgt * A[node * d + k];
                        for (std::size_t k = 0; k < dd; ++k)
                            noise[k] += wgt * B[node * dd + k];
                    }
                    for (std::size_t k = 0; k < d; ++k)
                        z[k] = normal(rng), xp[k] = x[k];
                    for (std::size_t r = 0; r < d; ++r) {
                        double dw = 0;
                        for (std::size_t k = 0; k <= r; ++k)
                            dw += noise[r * d + k] * (lm ? 0.5 * (xi[k] + z[k]) : z[k]);
                        x[r] += drift[r] + dw;
                    }
                    if (lm)
                        for (std::size_t k = 0; k < d; ++k)
                            xi[k] = z[k];
                    for (std::size_t k = 0; k < d && alive; ++k) {
                        // As in 1-D: an absorbing end also takes the walkers whose path
                        // crossed it within the step (the Brownian bridge along this axis).
                        double Ddt = 0;
                        for (std::size_t j = 0; j <= k; ++j)
                            Ddt += 0.5 * noise[k * d + j] * noise[k * d + j];
                        auto bridge = [&](double level) {
                            const double a0 = std::abs(level - xp[k]), a1 = std::abs(level - x[k]);
                            return Ddt > 0 && uniform(rng) < std::exp(-a0 * a1 / Ddt);
                        };
                        if (x[k] >= lo[k] && x[k] <= hi[k]) {
                            if ((lower[k] == Boundary::absorbing && bridge(lo[k])) ||
                                (upper[k] == Boundary::absorbing && bridge(hi[k])))
                                alive = false;
                            continue;
                        }
                        const Boundary edge = x[k] < lo[k] ? lower[k] : upper[k];
                        if (edge == Boundary::absorbing) {
                            alive = false;
                        } else if (edge == Boundary::periodic) {
                            x[k] =
                                lo[k] + (x[k] - lo[k]) - L[k] * std::floor((x[k] - lo[k]) / L[k]);
                        } else {
                            x[k] = x[k] < lo[k] ? 2 * lo[k] - x[k] : 2 * hi[k] - x[k];
                            x[k] = std::clamp(x[k], lo[k], hi[k]);
                        }
                    }
                    if (!alive) {
                        run.exit_time[w] = static_cast<double>(s) * o.dt;
                        break;
                    }
                    if (!model.inside(x)) {
                        for (std::size_t k = 0; k < d; ++k)
                            x[k] = xp[k];
                        ++refused[c];
                    }
                    if (o.every && s % o.every == 0)
                        for (std::size_t k = 0; k < d; ++k)
                            run.x[((s / o.every) * W + w) * d + k] = x[k];
                }
                if (alive)
                    for (std::size_t k = 0; k < d; ++k)
                        run.final_x[w * d + k] = x[k];
            }
        }
    };
    run.seconds = run_chunks(chunks, o.threads, work);
    for (auto r : refused)
        run.refused += r;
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
