// Kramers-Moyal and the propagator route against an exact D(x) (issue 14): overdamped Ito
// walkers dx = (-D(x) U'(x) + D'(x)) dt + sqrt(2 D(x)) dW with D(x) = 0.2 (1 + x^2 / 2)
// (multiplicative noise: the Ito term D' matters), Euler-Maruyama with steps far below the
// frames. Regimes: a harmonic U = x^2 / 2 sampled finely (frames every 0.05 against a
// relaxation time of about 5) and coarsely (every 0.5), and a double well U = 3 (x^2 - 1)^2
// (barrier 3 kT, in-well relaxation about 0.14) sampled every 0.02. For each method and regime,
// over SEEDS runs of 16 walkers x 20000 frames, pooled over the bins: the share of bins whose
// flag claims a value, the median relative bias and the median relative size of the error of
// the claimed values, the share of claimed
// values whose exact value lies within 1 and 2 of their own sigma, and the wall time of one
// analysis. The exact value of a Kramers-Moyal bin is the bin's average under the stationary
// density; of a propagator boundary, D there. Usage: cg_bench_ito_matrix [SEEDS] (default 50).
#include "estimators/kramers_moyal.hpp"
#include "estimators/propagator.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <random>
#include <string>

namespace {

double D_of(double x) {
    return 0.2 * (1 + 0.5 * x * x);
}
double dD_of(double x) {
    return 0.2 * x;
}

struct Regime {
    const char* name;
    std::function<double(double)> U, dU;
    double frame_time, step;
    cg::estimators::Axis km_axis, prop_axis;
    std::vector<std::size_t> km_lags, prop_lags;
};

cg::mapping::Series walkers(const Regime& g, unsigned seed) {
    const std::size_t R = 16, T = 20000;
    const auto sub = static_cast<std::size_t>(std::lround(g.frame_time / g.step));
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0, 1);
    cg::mapping::Series s;
    s.name = "x";
    s.components = {"x"};
    s.frames = T, s.replicas = R, s.dt = g.frame_time;
    s.x.resize(T * R);
    for (std::size_t r = 0; r < R; ++r) {
        double x = r % 2 ? 1.0 : -1.0;
        auto step = [&] {
            x +=
                (-D_of(x) * g.dU(x) + dD_of(x)) * g.step + std::sqrt(2 * D_of(x) * g.step) * n(rng);
        };
        for (std::size_t k = 0; k < 20 * sub + 20000; ++k) // equilibrate
            step();
        for (std::size_t t = 0; t < T; ++t) {
            s.x[t * R + r] = x;
            for (std::size_t k = 0; k < sub; ++k)
                step();
        }
    }
    return s;
}

// What a binned estimator measures: f averaged over the bin [a, b] with the stationary density
// exp(-U) (Simpson's rule on 200 intervals), not f at the centre (a 2-5 % difference in the
// double well's steep bins, several of the errors).
double bin_average(const Regime& g, double a, double b, const std::function<double(double)>& f) {
    const int n = 200;
    double w = 0, wf = 0;
    for (int k = 0; k <= n; ++k) {
        const double x = a + (b - a) * k / n, c = (k == 0 || k == n) ? 1 : (k % 2 ? 4 : 2);
        const double p = std::exp(-g.U(x));
        w += c * p, wf += c * p * f(x);
    }
    return wf / w;
}

struct Tally {
    std::size_t bins = 0, claimed = 0, in1 = 0, in2 = 0;
    std::vector<double> bias, size;
    double seconds = 0;
    std::size_t runs = 0;
    void add(double value, double error, double exact, bool claims) {
        ++bins;
        if (!claims || !std::isfinite(value) || !(error > 0)) return;
        ++claimed;
        const double z = std::abs(value - exact) / error;
        in1 += z <= 1, in2 += z <= 2;
        bias.push_back((value - exact) / exact);
        size.push_back(std::abs(value - exact) / exact);
    }
    void print(const char* regime, const char* method) {
        std::sort(bias.begin(), bias.end());
        std::sort(size.begin(), size.end());
        const double c = static_cast<double>(std::max<std::size_t>(claimed, 1));
        std::printf(
            "%-26s %-22s %6zu %6.0f%% %+8.1f%% %8.1f%% %6.0f%% %6.0f%% %9.3f\n", regime, method,
            claimed, 100.0 * static_cast<double>(claimed) / static_cast<double>(bins),
            bias.empty() ? NAN : 100 * bias[bias.size() / 2],
            size.empty() ? NAN : 100 * size[size.size() / 2], 100.0 * static_cast<double>(in1) / c,
            100.0 * static_cast<double>(in2) / c, seconds / static_cast<double>(runs));
    }
};

} // namespace

int main(int argc, char** argv) {
    const int seeds = argc > 1 ? std::atoi(argv[1]) : 50;
    const bool km_only = argc > 2 && std::string(argv[2]) == "km";
    auto harmonic = [](double x) { return x * x / 2; };
    auto harmonic_force = [](double x) { return x; };
    auto well = [](double x) { return 3 * (x * x - 1) * (x * x - 1); };
    auto well_force = [](double x) { return 12 * x * (x * x - 1); };
    const std::vector<Regime> regimes = {
        {"harmonic, frames 0.05",
         harmonic,
         harmonic_force,
         0.05,
         0.005,
         {-2.4, 2.4, 12},
         {-3.2, 3.2, 16},
         {1, 2, 3, 4},
         {20, 40, 100}},
        {"harmonic, frames 0.5",
         harmonic,
         harmonic_force,
         0.5,
         0.005,
         {-2.4, 2.4, 12},
         {-3.2, 3.2, 16},
         {1, 2, 3, 4},
         {2, 4, 10}},
        {"double well 3 kT, 0.02",
         well,
         well_force,
         0.02,
         0.0005,
         {-1.6, 1.6, 16},
         {-1.8, 1.8, 24},
         {1, 2, 3, 4},
         {10, 20, 50}},
    };
    std::printf("Ito walkers, D(x) = 0.2 (1 + x^2/2); %d seeds x 16 walkers x 20000 frames\n",
                seeds);
    std::printf("%-26s %-22s %6s %7s %9s %9s %7s %7s %9s\n", "regime", "method", "values", "claims",
                "bias", "|error|", "1 sigma", "2 sigma", "wall (s)");
    for (const auto& g : regimes) {
        Tally km_d1, km_d2, prop, km_ok, km_curved, km_large;
        for (int seed = 0; seed < seeds; ++seed) {
            const auto s = walkers(g, 1000u + static_cast<unsigned>(seed));
            cg::estimators::KramersMoyalOptions ko;
            ko.lags = g.km_lags;
            ko.axes = {g.km_axis};
            auto t0 = std::chrono::steady_clock::now();
            const auto km = cg::estimators::kramers_moyal(s, ko);
            auto t1 = std::chrono::steady_clock::now();
            km_d2.seconds += std::chrono::duration<double>(t1 - t0).count(), ++km_d2.runs;
            for (std::size_t b = 0; b < km.rows(); ++b) {
                const double x = km.column("x")[b], w = g.km_axis.width();
                const auto& f = km.label("flag")[b];
                const bool claims = f == "ok" || f == "lag-nonlinear" || f == "large-extrapolation";
                const double exact_d2 = bin_average(g, x - w / 2, x + w / 2, D_of);
                km_d2.add(km.column("D2_xx")[b], km.column("D2_xx_error")[b], exact_d2, claims);
                // By flag: what each claim is worth.
                for (auto [t, name] :
                     {std::pair{&km_ok, "ok"}, std::pair{&km_curved, "lag-nonlinear"},
                      std::pair{&km_large, "large-extrapolation"}})
                    if (f == name)
                        t->add(km.column("D2_xx")[b], km.column("D2_xx_error")[b], exact_d2, true);
                // D1 against its exact value -D U' + D' (compared in units of |D1| + D / width
                // to avoid dividing by the drift's zero).
                const double d1 = bin_average(g, x - w / 2, x + w / 2, [&](double y) {
                    return -D_of(y) * g.dU(y) + dD_of(y);
                });
                const double scale = std::abs(d1) + D_of(x) / g.km_axis.width();
                km_d1.add(km.column("D1_x")[b] - d1 + scale, km.column("D1_x_error")[b], scale,
                          claims);
            }
            if (km_only) continue;
            cg::estimators::PropagatorOptions po;
            po.lags = g.prop_lags;
            po.axes = {g.prop_axis};
            t0 = std::chrono::steady_clock::now();
            const auto p = cg::estimators::propagator(s, po);
            t1 = std::chrono::steady_clock::now();
            prop.seconds += std::chrono::duration<double>(t1 - t0).count(), ++prop.runs;
            for (std::size_t b = 0; b < p.rows(); ++b)
                prop.add(p.column("D")[b], p.column("D_error")[b], D_of(p.column("x")[b]),
                         p.label("flag")[b] == "ok");
        }
        km_d1.seconds = km_d2.seconds, km_d1.runs = km_d2.runs;
        km_d2.print(g.name, "KM D2 (lags 1-4)");
        km_d1.print(g.name, "KM D1 (bias: of scale)");
        km_ok.print(g.name, "  KM D2 flagged ok");
        km_curved.print(g.name, "  KM D2 lag-nonlinear");
        km_large.print(g.name, "  KM D2 large-extrap.");
        if (!km_only) prop.print(g.name, "propagator D (longest)");
    }
}
