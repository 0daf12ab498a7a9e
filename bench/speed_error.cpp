// Speed against error for Omega(x) on the double well U = dU (x^2 - 1)^2, beta dU = 2: the RMS
// error of F(x) = -ln Omega(x) (kT = 1, up to a constant fitted away) over |x| <= 1.5, against the
// number of samples and the wall time, for the histogram and the canonical route. Samples are
// exact and independent (rejection sampling), so the error is the estimators' own.
#include "estimators/canonical.hpp"
#include "estimators/histogram.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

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
    return 0;
}
