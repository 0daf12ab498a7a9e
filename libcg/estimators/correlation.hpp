// Time correlations on FFTW: auto- and cross-correlations over all time origins (zero-padded to
// >= 2N and normalised by the number of origins per lag), summed over many series of one length
// (replicas, particles) with one forward transform per series and component, optionally
// conditioned on the bin of the origin; a direct-sum path for short lags; and the integrated
// autocorrelation time with Sokal's automatic window.
#pragma once

#include <complex>
#include <cstddef>
#include <vector>

#include "estimators/ranks.hpp"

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

/// The same for a series that comes in chunks (frames x replicas x dim values each), in memory
/// independent of its length: the autocovariance of each copy to `max_lag` lags, from sums of
/// products (by FFT over blocks of max_lag frames) and of its first and last max_lag values
/// (each copy's mean is known only at the end). Equal to integrated_time of the whole series, to
/// rounding, where Sokal's window falls within min(max_lag, frames / 2) lags; beyond, tau summed
/// to max_lag and not converged (a lower bound). Memory: 3 max_lag values per copy and component.
class IntegratedTimeStream {
  public:
    /// `frames`: how many will come.
    IntegratedTimeStream(std::size_t replicas, std::size_t dim, std::size_t frames,
                         std::size_t max_lag);
    void add(const double* x, std::size_t frames);
    /// Once, after the last add().
    IntegratedTime finish();
    /// Under mpirun each rank adds its own range of the frames, the ranks in frame order. Before
    /// any add(), each copy's shift is set to rank 0's first frame (copies values), the same on
    /// every rank, so that the ranks' sums of products add up.
    void shift_by(const double* first);
    /// Once, after every rank's last add(), instead of finish(): a collective that reduces the
    /// ranks' sums at rank 0 (with the products across each boundary between two ranks, from
    /// the previous rank's last max_lag frames) and gives every rank tau_int of the whole
    /// series, as finish() of it in one process would, to rounding. A rank with fewer frames
    /// than max_lag takes them on from the ranks before it (one more a round).
    IntegratedTime finish(const Ranks& ranks);
    /// Once, after the last add(), instead of finish(): the autocovariance C(m) of every copy
    /// (its own mean taken out), m = 0..min(max_lag, frames / 2), summed over the copies and
    /// components; autocovariance()'s of each copy, summed, to rounding.
    std::vector<double> summed_autocovariance();
    /// Under mpirun, as finish(ranks): the whole series' summed_autocovariance() at rank 0,
    /// empty on the other ranks.
    std::vector<double> summed_autocovariance(const Ranks& ranks);
    /// Once, after the last add(), instead of finish(): per component c the sums over the copies
    /// of sum_{s < n - m} (x(s + m) - means[c]) (x(s) - means[c]), m = 0..min(max_lag, n / 2)
    /// (about one mean for every copy, not each copy's own).
    std::vector<std::vector<double>> products_about(const std::vector<double>& means);
    std::size_t max_lag() const { return L_; }

  private:
    // Per component, summed over the copies: sum_{s < n - m} (x(s + m) - mu)(x(s) - mu) with mu
    // each copy's own mean (`means` null) or means[c].
    std::vector<std::vector<double>> products(const double* means);
    // finish(ranks)'s collective: the ranks' sums at rank 0, which then holds the whole
    // series' (true there).
    bool reduce(const Ranks& ranks);
    std::vector<std::vector<double>> covariances(); // per component, summed over the copies
    void close_block();
    double last(std::size_t copy, std::size_t j) const; // its j-th value from the end
    std::size_t R_, d_, L_, m_, threads_, n_ = 0, fill_ = 0;
    bool flushed_ = false;
    std::vector<double> shift_; // per copy (replica, component): its first value
    std::vector<double> head_;  // per copy: its first L values, shifted
    std::vector<double> ring_;  // per copy: the block before, then the block being filled
    std::vector<double> total_; // per copy: the sum of its values, shifted
    std::vector<std::complex<double>> spectra_; // per thread and component: the products' sums
    bool shifted_ = false;                      // shift_ given by shift_by()
    std::vector<double> tail_; // under mpirun, at rank 0: the last rank's last L values per copy
};

} // namespace cg::estimators

namespace cg::estimators {

/// Cross-covariances C_ij(t) = <δx_i(s + t) δx_j(s)>_s, t = 0..max_lag, of the d components of
/// one series x[k * stride + c] (k = 0..n-1), over all time origins by FFT (each component
/// transformed once). Returned as (max_lag + 1) x d x d, row-major.
/// `means`: the value removed from each component; nullptr: the series' own mean (which biases
/// the integral of C by about -2 tau D / T; a mean pooled over many series biases it far less).
/// Short lags (max_lag + 1 <= 32) are summed directly, longer ones by FFT.
std::vector<double> cross_covariances(const double* x, std::size_t n, std::size_t d,
                                      std::size_t stride, std::size_t max_lag,
                                      const double* means = nullptr);

/// The same by direct summation over origins: O(n max_lag d^2), the reference for the FFT.
std::vector<double> cross_covariances_direct(const double* x, std::size_t n, std::size_t d,
                                             std::size_t stride, std::size_t max_lag,
                                             const double* means = nullptr);

/// Sums over many series of length n with d components (replicas, particles of one kind) of
/// their cross-spectra F_i conj(F_j), one forward FFT per series and component; the inverse
/// transforms are done once, when the covariances or periodograms are asked for.
class CorrelationSums {
  public:
    CorrelationSums(std::size_t n, std::size_t d, std::size_t max_lag);
    ~CorrelationSums();
    CorrelationSums(const CorrelationSums&) = delete;
    CorrelationSums& operator=(const CorrelationSums&) = delete;

    /// One series x[k * stride + c], k < n, with `means[c]` removed from component c.
    void add(const double* x, std::size_t stride, const double* means);
    /// Adds the sums of another accumulator of the same shape (threads, parts).
    void merge(const CorrelationSums& other);
    std::size_t count() const { return count_; }
    /// C_ij(t) = <dx_i(s + t) dx_j(s)>, t = 0..max_lag, averaged over the series:
    /// (max_lag + 1) x d x d.
    std::vector<double> covariances() const;
    /// The sums behind covariances(), not yet divided by the origins and series:
    /// sum over series of sum_{s < n - t} dx_i(s + t) dx_j(s), (max_lag + 1) x d x d.
    std::vector<double> sums() const;
    /// The periodogram of component c averaged over the series, P(w_k) = dt / n |sum_s dx(s)
    /// e^{-i w_k s}|^2 at w_k = 2 pi k / (n dt), k = 0..n/2 (from the full autocovariance).
    std::vector<double> periodogram(std::size_t c, double dt) const;

  private:
    std::vector<double> raw_lags(std::size_t i, std::size_t j, std::size_t lags) const;
    std::size_t n_, d_, L_, m_, h_, count_ = 0;
    std::vector<std::complex<double>> sums_; // d x d x h, i <= j filled
    double* buf_;
    std::vector<std::complex<double>*> spec_; // d spectra of h values, FFTW-aligned
    void* fwd_;
};

/// Cross-correlations conditioned on the bin of the origin (docs/physics.md §4):
///   C_ij(t | b) = <(x_i(s + t) - v_bi) (x_j(s) - v_bj) | X(s) in b>,
/// the sums over series of the numerators and of the origins per lag, so that parts can be
/// left out (jackknife). `bin[s]` is the bin of origin s (npos: none); v_b are the shifts.
class ConditionalCorrelationSums {
  public:
    ConditionalCorrelationSums(std::size_t n, std::size_t d, std::size_t max_lag, std::size_t bins);
    ~ConditionalCorrelationSums();
    ConditionalCorrelationSums(const ConditionalCorrelationSums&) = delete;
    ConditionalCorrelationSums& operator=(const ConditionalCorrelationSums&) = delete;

    void add(const double* x, std::size_t stride, const std::size_t* bin, const double* shifts);
    /// Numerators sum_s 1_b(s) dx_j(s) dx_i(s + t) per bin: bins x (max_lag + 1) x d x d.
    std::vector<double> numerators() const;
    /// Origins per bin and lag, sum_s 1_b(s) over s + t < n: bins x (max_lag + 1).
    const std::vector<double>& origins() const { return origins_; }

  private:
    std::size_t n_, d_, L_, B_, m_, h_;
    std::vector<std::complex<double>> sums_; // B x d x d x h
    std::vector<double> shift_sums_;         // B x (L+1) x d x d: v_bi sum_{s<n-t} y_bj(s)
    std::vector<double> origins_;            // B x (L+1)
    double* buf_;
    std::vector<std::complex<double>*> spec_; // 2 d spectra: X_i, then Y_bj of the current bin
    void* fwd_;
};

} // namespace cg::estimators
