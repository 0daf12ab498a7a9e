#include "estimators/correlation.hpp"

#include "estimators/scaling.hpp"

#include <fftw3.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <map>
#include <mutex>
#include <stdexcept>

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
    return cross_covariances(a, n, 1, stride, max_lag, nullptr);
}

std::vector<double> cross_covariances_direct(const double* x, std::size_t n, std::size_t d,
                                             std::size_t stride, std::size_t max_lag,
                                             const double* means) {
    max_lag = std::min(max_lag, n ? n - 1 : 0);
    std::vector<double> out((max_lag + 1) * d * d, 0.0);
    if (n == 0 || d == 0) return out;
    std::vector<double> dx(n * d);
    for (std::size_t c = 0; c < d; ++c) {
        double mean = 0;
        if (means)
            mean = means[c];
        else {
            for (std::size_t k = 0; k < n; ++k)
                mean += x[k * stride + c];
            mean /= static_cast<double>(n);
        }
        for (std::size_t k = 0; k < n; ++k)
            dx[k * d + c] = x[k * stride + c] - mean;
    }
    for (std::size_t t = 0; t <= max_lag; ++t) {
        double* o = &out[t * d * d];
        for (std::size_t s = 0; s + t < n; ++s)
            for (std::size_t i = 0; i < d; ++i)
                for (std::size_t j = 0; j < d; ++j)
                    o[i * d + j] += dx[(s + t) * d + i] * dx[s * d + j];
        for (std::size_t q = 0; q < d * d; ++q)
            o[q] /= static_cast<double>(n - t);
    }
    return out;
}

std::vector<double> cross_covariances(const double* x, std::size_t n, std::size_t d,
                                      std::size_t stride, std::size_t max_lag,
                                      const double* means) {
    max_lag = std::min(max_lag, n ? n - 1 : 0);
    if (max_lag + 1 <= 32) return cross_covariances_direct(x, n, d, stride, max_lag, means);
    CorrelationSums sums(n, d, max_lag);
    std::vector<double> own(d, 0.0);
    if (!means) {
        for (std::size_t c = 0; c < d; ++c) {
            for (std::size_t k = 0; k < n; ++k)
                own[c] += x[k * stride + c];
            own[c] /= static_cast<double>(n);
        }
        means = own.data();
    }
    sums.add(x, stride, means);
    return sums.covariances();
}

namespace {
// Plans are made once per length and kind and kept (making one costs as much as running it a few
// times at 2^21), and executed on other arrays of the same alignment (every array comes from
// fftw_alloc), so they keep FFTW's SIMD codelets. Executing one plan from several threads at once
// is safe; making plans is not, hence the lock.
fftw_plan cached_plan(bool forward, std::size_t m) {
    // Destroyed at exit (with FFTW's own tables), so that leak checkers see nothing left.
    struct Cache {
        std::map<std::pair<bool, std::size_t>, fftw_plan> plans;
        ~Cache() {
            for (auto& [key, plan] : plans)
                fftw_destroy_plan(plan);
            fftw_cleanup();
        }
    };
    static Cache cache;
    std::lock_guard<std::mutex> lock(planner_mutex);
    auto [it, fresh] = cache.plans.try_emplace({forward, m}, nullptr);
    if (fresh) {
        double* real = fftw_alloc_real(m);
        fftw_complex* cplx = fftw_alloc_complex(m / 2 + 1);
        it->second = forward ? fftw_plan_dft_r2c_1d(static_cast<int>(m), real, cplx, FFTW_ESTIMATE)
                             : fftw_plan_dft_c2r_1d(static_cast<int>(m), cplx, real, FFTW_ESTIMATE);
        fftw_free(real);
        fftw_free(cplx);
    }
    return it->second;
}
std::complex<double>* alloc_complex(std::size_t n) {
    return reinterpret_cast<std::complex<double>*>(fftw_alloc_complex(n));
}
// acc += a conj(b), written out (std::complex's operator* checks for NaN and infinities).
void add_product(std::complex<double>* acc, const std::complex<double>* a,
                 const std::complex<double>* b, std::size_t n) {
    auto* o = reinterpret_cast<double*>(acc);
    const auto* x = reinterpret_cast<const double*>(a);
    const auto* y = reinterpret_cast<const double*>(b);
    for (std::size_t k = 0; k < n; ++k) {
        o[2 * k] += x[2 * k] * y[2 * k] + x[2 * k + 1] * y[2 * k + 1];
        o[2 * k + 1] += x[2 * k + 1] * y[2 * k] - x[2 * k] * y[2 * k + 1];
    }
}
void r2c(void* plan, double* in, std::complex<double>* out) {
    fftw_execute_dft_r2c(static_cast<fftw_plan>(plan), in, reinterpret_cast<fftw_complex*>(out));
}
// Inverse transforms of spectra, one at a time, into a real buffer of the padded length.
struct Inverse {
    std::size_t m;
    std::complex<double>* in;
    double* out;
    fftw_plan plan;
    explicit Inverse(std::size_t m_)
        : m(m_), in(alloc_complex(m_ / 2 + 1)), out(fftw_alloc_real(m_)) {
        plan = cached_plan(false, m);
    }
    ~Inverse() {
        fftw_free(in);
        fftw_free(out);
    }
    Inverse(const Inverse&) = delete;
    Inverse& operator=(const Inverse&) = delete;
    const double* operator()() {
        fftw_execute_dft_c2r(plan, reinterpret_cast<fftw_complex*>(in), out);
        return out;
    }
};
} // namespace

CorrelationSums::CorrelationSums(std::size_t n, std::size_t d, std::size_t max_lag)
    : n_(n), d_(d), L_(std::min(max_lag, n ? n - 1 : 0)), m_(padded_size(n)), h_(m_ / 2 + 1),
      sums_(d * d * h_) {
    buf_ = fftw_alloc_real(m_);
    for (std::size_t c = 0; c < d; ++c)
        spec_.push_back(alloc_complex(h_));
    fwd_ = cached_plan(true, m_);
}

CorrelationSums::~CorrelationSums() {
    fftw_free(buf_);
    for (auto* p : spec_)
        fftw_free(p);
}

void CorrelationSums::add(const double* x, std::size_t stride, const double* means) {
    for (std::size_t c = 0; c < d_; ++c) {
        for (std::size_t k = 0; k < m_; ++k)
            buf_[k] = k < n_ ? x[k * stride + c] - means[c] : 0.0;
        r2c(fwd_, buf_, spec_[c]);
    }
    // sum_s a_i(s + t) a_j(s)  <->  F_i conj(F_j)
    for (std::size_t i = 0; i < d_; ++i)
        for (std::size_t j = i; j < d_; ++j)
            add_product(&sums_[(i * d_ + j) * h_], spec_[i], spec_[j], h_);
    ++count_;
}

void CorrelationSums::merge(const CorrelationSums& o) {
    for (std::size_t k = 0; k < sums_.size(); ++k)
        sums_[k] += o.sums_[k];
    count_ += o.count_;
}

// sum over series of sum_s dx_i(s + t) dx_j(s), t < lags.
std::vector<double> CorrelationSums::raw_lags(std::size_t i, std::size_t j,
                                              std::size_t lags) const {
    Inverse inv(m_);
    const bool swap = i > j;
    const std::complex<double>* s = &sums_[((swap ? j : i) * d_ + (swap ? i : j)) * h_];
    for (std::size_t k = 0; k < h_; ++k)
        inv.in[k] = swap ? std::conj(s[k]) : s[k];
    const double* out = inv();
    std::vector<double> r(lags);
    for (std::size_t t = 0; t < lags; ++t)
        r[t] = out[t] / static_cast<double>(m_);
    return r;
}

std::vector<double> CorrelationSums::sums() const {
    std::vector<double> out((L_ + 1) * d_ * d_, 0.0);
    if (count_ == 0) return out;
    for (std::size_t i = 0; i < d_; ++i)
        for (std::size_t j = 0; j < d_; ++j) {
            auto r = raw_lags(i, j, L_ + 1);
            for (std::size_t t = 0; t <= L_; ++t)
                out[(t * d_ + i) * d_ + j] = r[t];
        }
    return out;
}

std::vector<double> CorrelationSums::covariances() const {
    std::vector<double> out = sums();
    if (count_ == 0) return out;
    for (std::size_t t = 0; t <= L_; ++t)
        for (std::size_t q = 0; q < d_ * d_; ++q)
            out[t * d_ * d_ + q] =
                out[t * d_ * d_ + q] / static_cast<double>(n_ - t) / static_cast<double>(count_);
    return out;
}

std::vector<double> CorrelationSums::periodogram(std::size_t c, double dt) const {
    // P_k = dt / n sum_{|t| < n} a(t) e^{-2 pi i k t / n}, a(t) = sum_s dx(s) dx(s + t): on the
    // circle of length n, a(t) and a(-(n - t)) fall on the same point.
    auto a = raw_lags(c, c, n_);
    double* g = fftw_alloc_real(n_);
    std::complex<double>* G = alloc_complex(n_ / 2 + 1);
    fftw_plan p = cached_plan(true, n_);
    g[0] = a[0];
    for (std::size_t t = 1; t < n_; ++t)
        g[t] = a[t] + a[n_ - t];
    fftw_execute_dft_r2c(p, g, reinterpret_cast<fftw_complex*>(G));
    std::vector<double> out(n_ / 2 + 1);
    for (std::size_t k = 0; k < out.size(); ++k)
        out[k] = dt / static_cast<double>(n_) * G[k].real() /
                 static_cast<double>(std::max<std::size_t>(count_, 1));
    fftw_free(g);
    fftw_free(G);
    return out;
}

ConditionalCorrelationSums::ConditionalCorrelationSums(std::size_t n, std::size_t d,
                                                       std::size_t max_lag, std::size_t bins)
    : n_(n), d_(d), L_(std::min(max_lag, n ? n - 1 : 0)), B_(bins), m_(padded_size(n)),
      h_(m_ / 2 + 1), sums_(bins * d * d * h_), shift_sums_(bins * (L_ + 1) * d * d, 0.0),
      origins_(bins * (L_ + 1), 0.0) {
    buf_ = fftw_alloc_real(m_);
    for (std::size_t c = 0; c < 2 * d; ++c)
        spec_.push_back(alloc_complex(h_));
    fwd_ = cached_plan(true, m_);
}

ConditionalCorrelationSums::~ConditionalCorrelationSums() {
    fftw_free(buf_);
    for (auto* p : spec_)
        fftw_free(p);
}

void ConditionalCorrelationSums::add(const double* x, std::size_t stride, const std::size_t* bin,
                                     const double* shifts) {
    // X_i: the transform of the raw component (the shift of the origin's bin is removed from
    // the lagged factor afterwards, through prefix sums of y).
    for (std::size_t c = 0; c < d_; ++c) {
        for (std::size_t k = 0; k < m_; ++k)
            buf_[k] = k < n_ ? x[k * stride + c] : 0.0;
        r2c(fwd_, buf_, spec_[c]);
    }
    std::vector<std::size_t> occupied;
    {
        std::vector<char> seen(B_, 0);
        for (std::size_t s = 0; s < n_; ++s)
            if (bin[s] < B_ && !seen[bin[s]]) seen[bin[s]] = 1, occupied.push_back(bin[s]);
    }
    std::vector<double> tail(n_ + 1);
    for (std::size_t b : occupied) {
        const double* v = shifts + b * d_;
        // Origins per lag: sum over s < n - t of 1_b(s).
        tail[0] = 0;
        for (std::size_t s = 0; s < n_; ++s)
            tail[s + 1] = tail[s] + (bin[s] == b ? 1.0 : 0.0);
        for (std::size_t t = 0; t <= L_; ++t)
            origins_[b * (L_ + 1) + t] += tail[n_ - t];
        for (std::size_t j = 0; j < d_; ++j) {
            // y_j(s) = 1_b(s) (x_j(s) - v_bj)
            for (std::size_t k = 0; k < m_; ++k)
                buf_[k] = k < n_ && bin[k] == b ? x[k * stride + j] - v[j] : 0.0;
            tail[0] = 0;
            for (std::size_t s = 0; s < n_; ++s)
                tail[s + 1] = tail[s] + buf_[s];
            for (std::size_t i = 0; i < d_; ++i)
                for (std::size_t t = 0; t <= L_; ++t)
                    shift_sums_[((b * (L_ + 1) + t) * d_ + i) * d_ + j] += v[i] * tail[n_ - t];
            std::complex<double>* yj = spec_[d_ + j];
            r2c(fwd_, buf_, yj);
            for (std::size_t i = 0; i < d_; ++i)
                add_product(&sums_[((b * d_ + i) * d_ + j) * h_], spec_[i], yj, h_);
        }
    }
}

std::vector<double> ConditionalCorrelationSums::numerators() const {
    std::vector<double> out(B_ * (L_ + 1) * d_ * d_, 0.0);
    Inverse inv(m_);
    for (std::size_t b = 0; b < B_; ++b)
        for (std::size_t i = 0; i < d_; ++i)
            for (std::size_t j = 0; j < d_; ++j) {
                const std::complex<double>* s = &sums_[((b * d_ + i) * d_ + j) * h_];
                std::copy(s, s + h_, inv.in);
                const double* r = inv();
                for (std::size_t t = 0; t <= L_; ++t) {
                    std::size_t q = ((b * (L_ + 1) + t) * d_ + i) * d_ + j;
                    out[q] = r[t] / static_cast<double>(m_) - shift_sums_[q];
                }
            }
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

namespace {
// tau_int of one component's autocovariance `cov` (summed over the copies, each about its own
// mean; normalised here), kept in `worst` where it is the slowest so far (or the first that did
// not converge): the slowest decides the error bars. `between`: the copies' means' squared
// deviations from their mean, summed (0 where the means are all one value). Copies that differ
// but none of which moves (frozen atoms, each at its own place) never decorrelate: tau_int does
// not converge within the lags, and the errors come from groups of copies. (Their own
// autocovariance is zero, or the rounding of their means.)
void take_slowest(std::vector<double>& cov, IntegratedTime& worst, double between) {
    const double c0 = cov[0];
    if (between > 0 && !(c0 > 1e-20 * between)) {
        IntegratedTime it;
        it.window = cov.size() - 1;
        it.tau = 0.5 + static_cast<double>(it.window);
        it.converged = false;
        if (it.tau > worst.tau || worst.converged) worst = it;
        return;
    }
    if (!(c0 > 0)) return; // constant: no correlation to speak of
    for (auto& v : cov)
        v /= c0;
    auto it = integrated_time(cov);
    if (it.tau > worst.tau || (!it.converged && worst.converged)) worst = it;
}

// The squared deviations of the copies' means from their mean, summed; 0 where they are one.
double spread_of_means(const std::vector<double>& means) {
    if (means.empty() || *std::min_element(means.begin(), means.end()) ==
                             *std::max_element(means.begin(), means.end()))
        return 0;
    double m = 0, s = 0;
    for (double v : means)
        m += v;
    m /= static_cast<double>(means.size());
    for (double v : means)
        s += (v - m) * (v - m);
    return s;
}
} // namespace

IntegratedTime integrated_time(const std::vector<double>& x, std::size_t frames,
                               std::size_t replicas, std::size_t dim) {
    IntegratedTime worst;
    if (frames < 4) {
        worst.converged = false;
        return worst;
    }
    const std::size_t max_lag = frames / 2;
    std::vector<double> one_replica(frames);
    for (std::size_t c = 0; c < dim; ++c) {
        // In units of the component's spread about its mean: the same tau for x, x + 1e8 and
        // 1e300 x (products of raw values would cancel, overflow or underflow).
        const Scaling sc = scaling_of(x.data() + c, frames * replicas, 1, dim);
        std::vector<double> cov(max_lag + 1, 0.0), means(replicas, 0.0);
        for (std::size_t r = 0; r < replicas; ++r) {
            for (std::size_t t = 0; t < frames; ++t) {
                one_replica[t] = (x[(t * replicas + r) * dim + c] - sc.centre[0]) / sc.scale[0];
                means[r] += one_replica[t];
            }
            means[r] /= static_cast<double>(frames);
            auto one = autocovariance(one_replica.data(), frames, max_lag, 1);
            for (std::size_t t = 0; t <= max_lag; ++t)
                cov[t] += one[t];
        }
        take_slowest(cov, worst, spread_of_means(means));
    }
    return worst;
}

} // namespace cg::estimators

namespace cg::estimators {

IntegratedTimeStream::IntegratedTimeStream(std::size_t replicas, std::size_t dim,
                                           std::size_t frames, std::size_t max_lag)
    : R_(std::max<std::size_t>(replicas, 1)), d_(dim), L_(std::min(max_lag, frames / 2)),
      m_(padded_size(std::max<std::size_t>(L_, 1))),
      threads_(static_cast<std::size_t>(std::max(1, omp_get_max_threads()))) {
    const std::size_t copies = R_ * d_;
    shift_.assign(copies, 0.0);
    head_.assign(copies * L_, 0.0);
    ring_.assign(copies * 2 * L_, 0.0);
    total_.assign(copies, 0.0);
    spectra_.assign(threads_ * d_ * (m_ / 2 + 1), {0.0, 0.0});
}

void IntegratedTimeStream::add(const double* x, std::size_t frames) {
    const std::size_t copies = R_ * d_, L = L_;
    // Shifted by each copy's first value, the products keep their digits where the mean is far
    // from zero compared with the spread.
    if (n_ == 0 && frames > 0 && !shifted_) std::copy(x, x + copies, shift_.begin());
    for (std::size_t t = 0; t < frames; ++t) {
        const double* row = x + t * copies;
        for (std::size_t k = 0; k < copies; ++k) {
            const double y = row[k] - shift_[k];
            total_[k] += y;
            if (n_ < L) head_[k * L + n_] = y;
            if (L > 0) ring_[k * 2 * L + L + fill_] = y;
        }
        ++n_;
        if (L > 0 && ++fill_ == L) close_block();
    }
}

// The products of the block's values with those up to L frames before, for every copy: the
// correlation of the block with [the block before, the block], by FFT (padded to m >= 2L: no lag
// up to L wraps), its spectrum summed per component (the sums of products are transformed back
// once, at the end).
void IntegratedTimeStream::close_block() {
    const std::size_t copies = R_ * d_, L = L_, m = m_, h = m / 2 + 1;
    const std::size_t q = fill_;
    fftw_plan forward = cached_plan(true, m);
#pragma omp parallel num_threads(static_cast <int>(threads_))
    {
        double* z = fftw_alloc_real(m);
        double* b = fftw_alloc_real(m);
        std::complex<double>* fz = alloc_complex(h);
        std::complex<double>* fb = alloc_complex(h);
        const auto thread = static_cast<std::size_t>(omp_get_thread_num());
#pragma omp for schedule(static)
        for (std::size_t k = 0; k < copies; ++k) {
            double* ring = &ring_[k * 2 * L];
            std::copy(ring, ring + L + q, z);
            std::fill(z + L + q, z + m, 0.0);
            std::copy(ring + L, ring + L + q, b);
            std::fill(b + q, b + m, 0.0);
            r2c(forward, z, fz);
            r2c(forward, b, fb);
            add_product(&spectra_[(thread * d_ + k % d_) * h], fz, fb, h);
            if (q == L) std::copy(ring + L, ring + 2 * L, ring); // the one before the next
        }
        fftw_free(z);
        fftw_free(b);
        fftw_free(reinterpret_cast<fftw_complex*>(fz));
        fftw_free(reinterpret_cast<fftw_complex*>(fb));
    }
    if (q == L) fill_ = 0; // a shorter block is the last
}

double IntegratedTimeStream::last(std::size_t k, std::size_t j) const {
    if (!tail_.empty()) return tail_[k * L_ + (L_ - 1 - j)];
    const double* ring = &ring_[k * 2 * L_];
    return j < fill_ ? ring[L_ + fill_ - 1 - j] : ring[L_ - 1 - (j - fill_)];
}

std::vector<std::vector<double>> IntegratedTimeStream::covariances() {
    auto all = products(nullptr);
    const auto nd = static_cast<double>(n_);
    for (auto& cov : all)
        for (std::size_t m = 0; m < cov.size(); ++m)
            cov[m] /= nd - static_cast<double>(m);
    return all;
}

std::vector<std::vector<double>>
IntegratedTimeStream::products_about(const std::vector<double>& means) {
    if (means.size() != d_) throw std::logic_error("IntegratedTimeStream: a mean a component");
    return products(means.data());
}

std::vector<std::vector<double>> IntegratedTimeStream::products(const double* means) {
    const std::size_t n = n_;
    if (fill_ > 0 && !flushed_) close_block(); // the last block, shorter
    flushed_ = true;
    // The sums of products: the spectra of every thread, in thread order, transformed back.
    const std::size_t L = L_, fft = m_, h = fft / 2 + 1;
    std::vector<double> P(d_ * (L + 1), 0.0);
    {
        Inverse inverse(fft);
        for (std::size_t c = 0; c < d_; ++c) {
            std::fill(inverse.in, inverse.in + h, std::complex<double>(0.0, 0.0));
            for (std::size_t t = 0; t < threads_; ++t)
                for (std::size_t j = 0; j < h; ++j)
                    inverse.in[j] += spectra_[(t * d_ + c) * h + j];
            const double* out = inverse();
            for (std::size_t lag = 0; lag <= L; ++lag)
                P[c * (L + 1) + lag] = out[L - lag] / static_cast<double>(fft);
        }
    }
    // The lags integrated_time takes for n frames (n / 2), up to those summed.
    const std::size_t lags = std::min(L, n / 2);
    const auto nd = static_cast<double>(n);
    std::vector<std::vector<double>> all(d_);
    for (std::size_t c = 0; c < d_; ++c) {
        // (n - m) C(m), summed over the copies, with each copy's mean mu taken out:
        // P(m) - mu (2 T - head(m) - tail(m)) + (n - m) mu^2, head(m) and tail(m) the sums of
        // its first and last m values (all of the copy's values less its shift).
        auto& cov = all[c];
        cov.assign(lags + 1, 0.0);
        for (std::size_t m = 0; m <= lags; ++m)
            cov[m] = P[c * (L + 1) + m];
        for (std::size_t r = 0; r < R_; ++r) {
            const std::size_t k = r * d_ + c;
            const double T = total_[k], mu = means ? means[c] - shift_[k] : T / nd;
            double head = 0, tail = 0;
            for (std::size_t m = 0; m <= lags; ++m) {
                cov[m] -= mu * (2 * T - head - tail) - (nd - static_cast<double>(m)) * mu * mu;
                if (m < L) {
                    head += head_[k * L + m];
                    tail += last(k, m);
                }
            }
        }
    }
    return all;
}

IntegratedTime IntegratedTimeStream::finish() {
    IntegratedTime worst;
    if (n_ < 4) {
        worst.converged = false;
        return worst;
    }
    auto all = covariances();
    for (std::size_t c = 0; c < all.size(); ++c) {
        // The copies' means, for copies that differ but do not move.
        std::vector<double> means(R_);
        for (std::size_t r = 0; r < R_; ++r)
            means[r] = shift_[r * d_ + c] + total_[r * d_ + c] / static_cast<double>(n_);
        take_slowest(all[c], worst, spread_of_means(means));
    }
    return worst;
}

void IntegratedTimeStream::shift_by(const double* first) {
    if (n_ > 0) throw std::logic_error("IntegratedTimeStream::shift_by after add");
    std::copy(first, first + R_ * d_, shift_.begin());
    shifted_ = true;
}

bool IntegratedTimeStream::reduce(const Ranks& ranks) {
    const std::size_t copies = R_ * d_, L = L_, h = m_ / 2 + 1;
    if (fill_ > 0 && !flushed_) close_block(); // the last block, shorter
    flushed_ = true;
    // The L values of each copy before this rank's first frame, in time order, give the
    // products of its first L frames with them, which its first block took as zeros. Each rank
    // passes on the last L of the series up to its own end: its own last L, or where it has
    // fewer frames (zeros before them, as last() gives), the rest from what came to it. Every
    // round takes them one rank further, as many rounds on every rank as the ranks whose shares
    // are shorter than L need.
    std::vector<double> own(copies * L);
    for (std::size_t k = 0; k < copies; ++k)
        for (std::size_t i = 0; i < L; ++i)
            own[k * L + i] = last(k, L - 1 - i);
    // Only where this rank has fewer frames than L (else its own last L are passed on).
    auto up_to_here = [&](const std::vector<double>& before) {
        std::vector<double> out(own);
        for (std::size_t k = 0; k < copies && !before.empty(); ++k)
            for (std::size_t i = 0; i + n_ < L; ++i)
                out[k * L + i] = before[k * L + i + n_];
        return out;
    };
    // Every rank's frames, on every rank.
    std::vector<double> shares = ranks.gather({static_cast<double>(n_)});
    shares.resize(ranks.size);
    ranks.broadcast(shares);
    std::size_t rounds = 1;
    for (std::size_t k = 1; k < shares.size(); ++k) {
        double got = 0;
        std::size_t r = 0;
        while (r < k && got < static_cast<double>(L))
            got += shares[k - 1 - r], ++r;
        rounds = std::max(rounds, r);
    }
    std::vector<double> before;
    for (std::size_t r = 0; r < rounds; ++r)
        before = n_ >= L ? ranks.pass_on(own) : ranks.pass_on(up_to_here(before));
    // The last rank's is the series' last L values (the tail sums of covariances()).
    std::vector<double> tail;
    if (ranks.rank + 1 == ranks.size) tail = n_ >= L ? std::move(own) : up_to_here(before);
    own = {};
    if (!before.empty() && L > 0) {
        fftw_plan forward = cached_plan(true, m_);
        double* z = fftw_alloc_real(m_);
        double* b = fftw_alloc_real(m_);
        std::complex<double>* fz = alloc_complex(h);
        std::complex<double>* fb = alloc_complex(h);
        for (std::size_t k = 0; k < copies; ++k) {
            // As close_block: [the block before, this block] against this block, here with
            // this block's own values zero in the first (their products are counted).
            std::copy(&before[k * L], &before[k * L] + L, z);
            std::fill(z + L, z + m_, 0.0);
            std::copy(&head_[k * L], &head_[k * L] + L, b);
            std::fill(b + L, b + m_, 0.0);
            r2c(forward, z, fz);
            r2c(forward, b, fb);
            add_product(&spectra_[(k % d_) * h], fz, fb, h);
        }
        fftw_free(z);
        fftw_free(b);
        fftw_free(reinterpret_cast<fftw_complex*>(fz));
        fftw_free(reinterpret_cast<fftw_complex*>(fb));
    }
    before = {};
    // The sums: the spectra (each thread's added first: ranks may run different threads), the
    // copies' totals and the frames, summed at rank 0.
    std::vector<double> sums(2 * d_ * h + copies + 1, 0.0);
    for (std::size_t t = 0; t < threads_; ++t)
        for (std::size_t q = 0; q < d_ * h; ++q) {
            sums[2 * q] += spectra_[t * d_ * h + q].real();
            sums[2 * q + 1] += spectra_[t * d_ * h + q].imag();
        }
    std::copy(total_.begin(), total_.end(), sums.begin() + static_cast<std::ptrdiff_t>(2 * d_ * h));
    sums.back() = static_cast<double>(n_);
    ranks.sum(sums);
    auto last_tail = ranks.gather(tail);
    tail = {};
    // The series' first L values of each copy (the head sums of covariances()): rank 0's, and
    // where it has fewer frames, the next ranks' among them, gathered in rank order.
    if (shares[0] < static_cast<double>(L)) {
        std::size_t start = 0;
        for (std::size_t k = 0; k < ranks.rank; ++k)
            start += static_cast<std::size_t>(shares[k]);
        const std::size_t mine = ranks.rank > 0 && start < L ? std::min(n_, L - start) : 0;
        std::vector<double> first(copies * mine);
        for (std::size_t k = 0; k < copies; ++k)
            std::copy(head_.data() + k * L, head_.data() + k * L + mine,
                      first.data() + k * mine); // none where mine is 0
        const auto heads = ranks.gather(first);
        for (std::size_t j = 1, at = n_, from = 0; ranks.rank == 0 && j < shares.size() && at < L;
             ++j) {
            const std::size_t cnt = std::min(static_cast<std::size_t>(shares[j]), L - at);
            for (std::size_t k = 0; k < copies; ++k)
                std::copy(heads.data() + from + k * cnt, heads.data() + from + (k + 1) * cnt,
                          head_.data() + k * L + at);
            from += copies * cnt, at += cnt;
        }
    }
    if (ranks.rank != 0) return false;
    std::fill(spectra_.begin(), spectra_.end(), std::complex<double>(0.0, 0.0));
    for (std::size_t q = 0; q < d_ * h; ++q)
        spectra_[q] = {sums[2 * q], sums[2 * q + 1]};
    std::copy(sums.begin() + static_cast<std::ptrdiff_t>(2 * d_ * h), sums.end() - 1,
              total_.begin());
    n_ = static_cast<std::size_t>(sums.back());
    tail_ = std::move(last_tail);
    return true;
}

IntegratedTime IntegratedTimeStream::finish(const Ranks& ranks) {
    if (!ranks.parallel()) return finish();
    std::vector<double> out(3, 0.0);
    if (reduce(ranks)) {
        const auto it = finish();
        out = {it.tau, static_cast<double>(it.window), it.converged ? 1.0 : 0.0};
    }
    ranks.broadcast(out);
    IntegratedTime it;
    it.tau = out[0];
    it.window = static_cast<std::size_t>(out[1]);
    it.converged = out[2] != 0;
    return it;
}

std::vector<double> IntegratedTimeStream::summed_autocovariance(const Ranks& ranks) {
    if (ranks.parallel() && !reduce(ranks)) return {};
    return summed_autocovariance();
}

std::vector<double> IntegratedTimeStream::summed_autocovariance() {
    if (n_ == 0) return {};
    std::vector<double> sum;
    for (const auto& cov : covariances()) {
        sum.resize(cov.size(), 0.0);
        for (std::size_t m = 0; m < cov.size(); ++m)
            sum[m] += cov[m];
    }
    return sum;
}

} // namespace cg::estimators
