// Speed against error.
// (1) Omega(x) on the double well U = dU (x^2 - 1)^2, beta dU = 2: the RMS error of F(x) =
// -ln Omega(x) (kT = 1, up to a constant fitted away) over |x| <= 1.5, against the number of
// samples and the wall time, for the histogram and the canonical route. Samples are exact and
// independent (rejection sampling), so the error is the estimators' own.
// (2) D of 64 independent Langevin particles (kT/m = 1, gamma = 1: D = 1), against the length of
// the trajectory and the wall time, by Green-Kubo (velocities), Einstein (positions) and
// Kramers-Moyal (positions, the naive D2 at the longest lag): frames every 0.5 / gamma.
#include "estimators/canonical.hpp"
#include "estimators/green_kubo.hpp"
#include "estimators/histogram.hpp"
#include "estimators/kramers_moyal.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

namespace {
void diffusion() {
    const double step = 0.05, a = std::exp(-step); // gamma = 1, the OU velocity's exact update
    // x += v step: the discrete process diffuses with D = step (1 + a) / (2 (1 - a)) = 1.0002.
    const double D = step * (1 + a) / (2 * (1 - a));
    const std::size_t R = 64, every = 10;
    std::printf("\nD = %.5f of %zu Langevin particles, frames every %.2f / gamma\n", D, R,
                step * every);
    std::printf("%10s  %-14s %10s %22s %12s %10s\n", "frames", "route", "wall (s)", "estimate",
                "|error|/D", "flag");
    std::mt19937_64 rng(7);
    std::normal_distribution<double> g(0, 1);
    for (std::size_t T : {1000ul, 10000ul, 100000ul}) {
        cg::mapping::Series s;
        s.name = "Langevin particles";
        s.components = {"x"};
        s.frames = T;
        s.replicas = R;
        s.dt = step * static_cast<double>(every);
        s.x.resize(T * R);
        s.xdot.resize(T * R);
        s.xdot_route = "exact";
        std::vector<double> x(R, 0.0), v(R);
        for (auto& u : v)
            u = g(rng);
        for (std::size_t t = 0; t < T; ++t)
            for (std::size_t k = 0; k < every; ++k)
                for (std::size_t r = 0; r < R; ++r) {
                    if (k == 0) s.x[t * R + r] = x[r], s.xdot[t * R + r] = v[r];
                    x[r] += step * v[r];
                    v[r] = a * v[r] + std::sqrt(1 - a * a) * g(rng);
                }
        auto report = [&](const char* route, double sec, double value, double error,
                          const std::string& flag) {
            std::printf("%10zu  %-14s %10.4f %12.4f +- %7.4f %12.4f %10s\n", T, route, sec, value,
                        error, std::abs(value - D) / D, flag.c_str());
        };
        cg::estimators::GreenKuboOptions o;
        o.max_lag = 40; // 20 / gamma
        for (auto route : {cg::estimators::GreenKuboOptions::Route::green_kubo,
                           cg::estimators::GreenKuboOptions::Route::einstein}) {
            o.route = route;
            auto t0 = std::chrono::steady_clock::now();
            auto r = cg::estimators::green_kubo(s, o);
            double sec =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            report(route == cg::estimators::GreenKuboOptions::Route::einstein ? "Einstein"
                                                                              : "Green-Kubo",
                   sec, r.scalar("D_plateau"), r.scalar("D_plateau_error"), r.note("D_flag"));
        }
        cg::estimators::KramersMoyalOptions ko;
        ko.lags = {5, 10, 20, 40};
        ko.axes = {{-1e9, 1e9, 1}}; // one bin: D does not depend on x here
        auto t0 = std::chrono::steady_clock::now();
        auto km = cg::estimators::kramers_moyal(s, ko);
        double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::string naive;
        for (const auto& [name, col] : km.columns)
            if (name == "D2_x_lag40" || name == "D2_xx_lag40") naive = name;
        if (naive.empty()) {
            std::printf("%10zu  %-14s (no D2 column at lag 40:", T, "Kramers-Moyal");
            for (const auto& [name, col] : km.columns)
                std::printf(" %s", name.c_str());
            std::printf(")\n");
            continue;
        }
        report("Kramers-Moyal", sec, km.column(naive)[0], km.column(naive + "_error")[0],
               "lag 20/gamma");
    }
}
} // namespace

int main() {
    auto U = [](double x) { return 2.0 * std::pow(x * x - 1, 2); };
    std::mt19937_64 rng(2024);
    std::uniform_real_distribution<double> u(-2.5, 2.5), v(0, 1);
    std::printf("%10s  %-10s %12s %14s %10s\n", "samples", "route", "wall (s)", "RMS F error",
                "points");
    for (std::size_t n : {1000ul, 10000ul, 100000ul, 1000000ul}) {
        cg::mapping::Series s;
        s.name = "double well";
        s.components = {"x"};
        s.frames = n;
        while (s.x.size() < n) {
            double x = u(rng);
            if (v(rng) < std::exp(-U(x))) s.x.push_back(x);
        }
        cg::estimators::HistogramOptions ho;
        ho.axes = {{-1.5, 1.5, 30}};
        auto t0 = std::chrono::steady_clock::now();
        auto h = cg::estimators::histogram(s, ho);
        double th = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        t0 = std::chrono::steady_clock::now();
        auto c = cg::estimators::canonical(s, {}, &h);
        double tc = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        // RMS of (estimate - exact) after removing the mean offset, over points with a value.
        auto rms = [&](const std::vector<double>& x, const std::vector<double>& F,
                       std::size_t& used) {
            double mean = 0;
            used = 0;
            for (std::size_t k = 0; k < x.size(); ++k)
                if (std::isfinite(F[k])) mean += F[k] - U(x[k]), ++used;
            if (!used) return std::numeric_limits<double>::quiet_NaN();
            mean /= static_cast<double>(used);
            double e = 0;
            for (std::size_t k = 0; k < x.size(); ++k)
                if (std::isfinite(F[k])) e += std::pow(F[k] - U(x[k]) - mean, 2);
            return std::sqrt(e / static_cast<double>(used));
        };
        const auto& x = h.column("x");
        std::vector<double> Fh, Fc;
        for (double d : h.column("density"))
            Fh.push_back(d > 0 ? -std::log(d) : std::numeric_limits<double>::quiet_NaN());
        for (double l : c.column("ln_omega_prefactor"))
            Fc.push_back(-l);
        std::size_t uh, uc;
        double eh = rms(x, Fh, uh), ec = rms(x, Fc, uc);
        std::printf("%10zu  %-10s %12.5f %14.4f %7zu/30\n", n, "histogram", th, eh, uh);
        std::printf("%10zu  %-10s %12.5f %14.4f %7zu/30\n", n, "canonical", tc, ec, uc);
    }
    diffusion();
    return 0;
}
