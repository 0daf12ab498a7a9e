// Timings of cg's estimator kernels on samples shared with the numpy peer (bench/estimators.sh):
// the 1-D histogram count and the canonical route's per-sample sums over a lambda grid; and the
// correlation of a 10^6-sample series against a bare FFTW forward + inverse at the padded length.
// usage: cg_bench_kernels SAMPLES.bin   (little-endian doubles, written here if missing)
#include "estimators/canonical.hpp"
#include "estimators/correlation.hpp"
#include "estimators/histogram.hpp"

#include <fftw3.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <random>
#include <vector>

namespace {
template <class F> double median_seconds(F&& f, int repeats = 5) {
    std::vector<double> t;
    for (int k = 0; k < repeats; ++k) {
        auto t0 = std::chrono::steady_clock::now();
        f();
        t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    std::sort(t.begin(), t.end());
    return t[t.size() / 2];
}
} // namespace

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: %s SAMPLES.bin\n", argv[0]);
        return 2;
    }
    const std::size_t n = 10'000'000;
    std::vector<double> x(n);
    {
        std::ifstream in(argv[1], std::ios::binary);
        if (!in.read(reinterpret_cast<char*>(x.data()),
                     static_cast<std::streamsize>(n * sizeof(double)))) {
            std::mt19937_64 rng(1);
            std::normal_distribution<double> g(0, 1);
            for (auto& v : x)
                v = g(rng);
            std::ofstream(argv[1], std::ios::binary)
                .write(reinterpret_cast<const char*>(x.data()),
                       static_cast<std::streamsize>(n * sizeof(double)));
        }
    }
    std::vector<std::uint64_t> counts(100);
    double th = median_seconds([&] {
        std::fill(counts.begin(), counts.end(), 0);
        cg::estimators::count_1d(x.data(), n, 1, -5, 5, 100, counts.data());
    });
    std::printf("cg histogram 1-D: %zu samples, 100 bins: %.4f s, %.3g samples/s\n", n, th,
                static_cast<double>(n) / th);
    const std::size_t m = 1'000'000; // the first 1e6 samples, 100 lambdas
    std::vector<double> lambdas(100), shift(100);
    for (std::size_t g = 0; g < 100; ++g) {
        lambdas[g] = -3 + 6.0 * static_cast<double>(g) / 99;
        shift[g] = 0; // as numpy's plain log(mean(exp(-l x))) does not shift either
    }
    std::vector<double> s0(100), s1(100), s2(100), w2(100);
    double tc = median_seconds([&] {
        std::fill(s0.begin(), s0.end(), 0);
        cg::estimators::canonical_sums(x.data(), m, lambdas, shift, s0.data(), s1.data(), s2.data(),
                                       w2.data());
    });
    std::printf("cg canonical sums: %zu samples x 100 lambdas (Z, <x>, <x^2>, sum w^2): %.4f s, "
                "%.3g terms/s\n",
                m, tc, static_cast<double>(m) * 100 / tc);
    // Autocovariance of 10^6 samples (all lags up to 1000, mean removed, normalised per lag)
    // against FFTW alone: r2c, |F|^2, c2r at the padded length 2^21, the plans made beforehand.
    std::vector<double> cov;
    // The first call at a length also makes (and keeps) its FFTW plans.
    double first =
        median_seconds([&] { cov = cg::estimators::autocovariance(x.data(), m, 1000); }, 1);
    double tr = median_seconds([&] { cov = cg::estimators::autocovariance(x.data(), m, 1000); });
    const std::size_t padded = std::size_t{1} << 21;
    double* buf = fftw_alloc_real(padded);
    fftw_complex* spec = fftw_alloc_complex(padded / 2 + 1);
    fftw_plan fwd = fftw_plan_dft_r2c_1d(static_cast<int>(padded), buf, spec, FFTW_ESTIMATE);
    fftw_plan bwd = fftw_plan_dft_c2r_1d(static_cast<int>(padded), spec, buf, FFTW_ESTIMATE);
    double tf = median_seconds([&] {
        std::copy(x.begin(), x.begin() + static_cast<std::ptrdiff_t>(m), buf);
        std::fill(buf + m, buf + padded, 0.0);
        fftw_execute(fwd);
        for (std::size_t k = 0; k < padded / 2 + 1; ++k)
            spec[k][0] = spec[k][0] * spec[k][0] + spec[k][1] * spec[k][1], spec[k][1] = 0;
        fftw_execute(bwd);
    });
    fftw_destroy_plan(fwd);
    fftw_destroy_plan(bwd);
    fftw_free(buf);
    fftw_free(spec);
    std::printf(
        "cg correlation: %zu samples, lags 0..1000: %.4f s (first call, with planning: "
        "%.4f s); bare FFTW forward+inverse at %zu: %.4f s; ratio %.2f (C(1)/C(0) = %.4f)\n",
        m, tr, first, padded, tf, tr / tf, cov[1] / cov[0]);
    return 0;
}
