// Time correlations on FFTW: autocorrelation over all time origins (zero-padded to >= 2N and
// normalised by the number of origins per lag), and the integrated autocorrelation time with
// Sokal's automatic window.
#pragma once

#include <cstddef>
#include <vector>

namespace cg::estimators {

/// Autocovariance C(t) = <δa(s) δa(s+t)>_s for t = 0..max_lag (δa: mean removed) of the series
/// a[0], a[stride], ..., n values. Exact for every lag (FFT, zero-padded).
std::vector<double> autocovariance(const double* a, std::size_t n, std::size_t max_lag,
                                   std::size_t stride = 1);

struct IntegratedTime {
    double tau = 0.5;       ///< tau_int = 1/2 + sum_{t=1..M} rho(t), in frames
    std::size_t window = 0; ///< M, the smallest with M >= c tau(M)
    bool converged = true;  ///< false when no such M exists below n/2 (series too short)
};

/// tau_int of rho (rho[0] = 1) by Sokal's window with constant c (5 is customary).
IntegratedTime integrated_time(const std::vector<double>& rho, double c = 5.0);

/// tau_int of a series of `replicas` interleaved copies of `dim` components (frames x replicas x
/// dim): the autocovariance is averaged over replicas, and the largest tau over components is
/// returned (the slowest decides the error bars).
IntegratedTime integrated_time(const std::vector<double>& x, std::size_t frames,
                               std::size_t replicas, std::size_t dim);

} // namespace cg::estimators

namespace cg::estimators {

/// Cross-covariances C_ij(t) = <δx_i(s + t) δx_j(s)>_s, t = 0..max_lag, of the d components of
/// one series x[k * stride + c] (k = 0..n-1), over all time origins by FFT (each component
/// transformed once). Returned as (max_lag + 1) x d x d, row-major.
/// `means`: the value removed from each component; nullptr: the series' own mean (which biases
/// the integral of C by about -2 tau D / T; a mean pooled over many series biases it far less).
std::vector<double> cross_covariances(const double* x, std::size_t n, std::size_t d,
                                      std::size_t stride, std::size_t max_lag,
                                      const double* means = nullptr);

} // namespace cg::estimators
