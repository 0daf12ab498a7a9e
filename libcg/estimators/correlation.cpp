#include "estimators/correlation.hpp"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <mutex>

namespace cg::estimators {

namespace {
std::mutex planner_mutex; // FFTW's planner is not thread-safe

std::size_t padded_size(std::size_t n) {
    std::size_t m = 1;
    while (m < 2 * n)
        m <<= 1;
    return m;
}
} // namespace

std::vector<double> autocovariance(const double* a, std::size_t n, std::size_t max_lag,
                                   std::size_t stride) {
    max_lag = std::min(max_lag, n ? n - 1 : 0);
    std::vector<double> out(max_lag + 1, 0.0);
    if (n == 0) return out;
    double mean = 0;
    for (std::size_t k = 0; k < n; ++k)
        mean += a[k * stride];
    mean /= static_cast<double>(n);
    const std::size_t m = padded_size(n);
    double* buf = fftw_alloc_real(m);
    fftw_complex* spec = fftw_alloc_complex(m / 2 + 1);
    fftw_plan fwd, bwd;
    {
        std::lock_guard<std::mutex> lock(planner_mutex);
        fwd = fftw_plan_dft_r2c_1d(static_cast<int>(m), buf, spec, FFTW_ESTIMATE);
        bwd = fftw_plan_dft_c2r_1d(static_cast<int>(m), spec, buf, FFTW_ESTIMATE);
    }
    for (std::size_t k = 0; k < m; ++k)
        buf[k] = k < n ? a[k * stride] - mean : 0.0;
    fftw_execute(fwd);
    for (std::size_t k = 0; k < m / 2 + 1; ++k) {
        double re = spec[k][0], im = spec[k][1];
        spec[k][0] = re * re + im * im;
        spec[k][1] = 0;
    }
    fftw_execute(bwd);
    for (std::size_t t = 0; t <= max_lag; ++t)
        out[t] = buf[t] / static_cast<double>(m) / static_cast<double>(n - t);
    {
        std::lock_guard<std::mutex> lock(planner_mutex);
        fftw_destroy_plan(fwd);
        fftw_destroy_plan(bwd);
    }
    fftw_free(buf);
    fftw_free(spec);
    return out;
}

std::vector<double> cross_covariances(const double* x, std::size_t n, std::size_t d,
                                      std::size_t stride, std::size_t max_lag,
                                      const double* means) {
    max_lag = std::min(max_lag, n ? n - 1 : 0);
    std::vector<double> out((max_lag + 1) * d * d, 0.0);
    if (n == 0 || d == 0) return out;
    const std::size_t m = padded_size(n), h = m / 2 + 1;
    double* buf = fftw_alloc_real(m);
    fftw_complex* spec = fftw_alloc_complex(h * d);
    fftw_complex* prod = fftw_alloc_complex(h);
    fftw_plan fwd, bwd;
    {
        std::lock_guard<std::mutex> lock(planner_mutex);
        // Unaligned: the per-component spectra are executed at offsets into one array.
        fwd = fftw_plan_dft_r2c_1d(static_cast<int>(m), buf, spec, FFTW_ESTIMATE | FFTW_UNALIGNED);
        bwd = fftw_plan_dft_c2r_1d(static_cast<int>(m), prod, buf, FFTW_ESTIMATE | FFTW_UNALIGNED);
    }
    for (std::size_t c = 0; c < d; ++c) {
        double mean = 0;
        if (means)
            mean = means[c];
        else {
            for (std::size_t k = 0; k < n; ++k)
                mean += x[k * stride + c];
            mean /= static_cast<double>(n);
        }
        for (std::size_t k = 0; k < m; ++k)
            buf[k] = k < n ? x[k * stride + c] - mean : 0.0;
        fftw_execute_dft_r2c(fwd, buf, spec + c * h);
    }
    for (std::size_t i = 0; i < d; ++i)
        for (std::size_t j = 0; j < d; ++j) {
            // sum_s a_i(s + t) a_j(s)  <->  F_i conj(F_j)
            const fftw_complex* fi = spec + i * h;
            const fftw_complex* fj = spec + j * h;
            for (std::size_t k = 0; k < h; ++k) {
                prod[k][0] = fi[k][0] * fj[k][0] + fi[k][1] * fj[k][1];
                prod[k][1] = fi[k][1] * fj[k][0] - fi[k][0] * fj[k][1];
            }
            fftw_execute_dft_c2r(bwd, prod, buf);
            for (std::size_t t = 0; t <= max_lag; ++t)
                out[(t * d + i) * d + j] =
                    buf[t] / static_cast<double>(m) / static_cast<double>(n - t);
        }
    {
        std::lock_guard<std::mutex> lock(planner_mutex);
        fftw_destroy_plan(fwd);
        fftw_destroy_plan(bwd);
    }
    fftw_free(buf);
    fftw_free(spec);
    fftw_free(prod);
    return out;
}

IntegratedTime integrated_time(const std::vector<double>& rho, double c) {
    IntegratedTime r;
    double tau = 0.5;
    for (std::size_t m = 1; m < rho.size(); ++m) {
        tau += rho[m];
        if (static_cast<double>(m) >= c * tau) {
            r.tau = std::max(tau, 0.5);
            r.window = m;
            return r;
        }
    }
    r.tau = std::max(tau, 0.5);
    r.window = rho.empty() ? 0 : rho.size() - 1;
    r.converged = false;
    return r;
}

IntegratedTime integrated_time(const std::vector<double>& x, std::size_t frames,
                               std::size_t replicas, std::size_t dim) {
    IntegratedTime worst;
    if (frames < 4) {
        worst.converged = false;
        return worst;
    }
    const std::size_t max_lag = frames / 2;
    for (std::size_t c = 0; c < dim; ++c) {
        std::vector<double> cov(max_lag + 1, 0.0);
        for (std::size_t r = 0; r < replicas; ++r) {
            auto one = autocovariance(x.data() + r * dim + c, frames, max_lag, replicas * dim);
            for (std::size_t t = 0; t <= max_lag; ++t)
                cov[t] += one[t];
        }
        const double c0 = cov[0];
        if (!(c0 > 0)) continue; // constant: no correlation to speak of
        for (auto& v : cov)
            v /= c0;
        auto it = integrated_time(cov);
        if (it.tau > worst.tau || (!it.converged && worst.converged)) worst = it;
    }
    return worst;
}

} // namespace cg::estimators
