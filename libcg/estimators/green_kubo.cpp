#include "estimators/green_kubo.hpp"

#include "core/error.hpp"
#include "estimators/correlation.hpp"
#include "estimators/statistics.hpp"

#include <Eigen/Dense>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <gsl/gsl_cdf.h>
#include <gsl/gsl_errno.h>
#include <gsl/gsl_multimin.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
#include <omp.h>
#include <optional>

namespace cg::estimators {

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

struct Plateau {
    double value = nan, error = nan;
    std::size_t a = 0, b = 0; // window [a, b] in lags
    std::string flag = "no-plateau";
    double tolerance = 1; // in sigma, of the flatness test that found the window
    /// The running integral's largest value, and whether it fell beyond its errors after it
    /// (whatever the flag: a fall that levels off is not the plateau problem by its shape alone).
    std::size_t peak = 0;
    bool fell = false;
};

// (a) The first plateau: the earliest start a for which some window [a, b] (b >= 2a, on a log
// grid) has every point of I within k sigma of the window's mean and its two ends within
// k sigma(b) of each other; of those windows the longest. The value is the plain mean over the
// window and its error the mean sigma (the points are strongly correlated: averaging them does
// not shrink the error). Measured on OU over 200 seeds (tests, docs/performance.md) this gives
// calibrated error bars; the 1/sigma^2-weighted mean and a 2-sigma tolerance, which favour the
// earliest, not yet converged lags, covered the exact value in only 41 % (1 sigma) and 76 %
// (2 sigma) of the runs. Later flat stretches, such as the zero a bounded variable's integral
// decays to, are not the plateau: the earliest one is.
Plateau flat_window(const std::vector<double>& I, const std::vector<double>& sig, double k) {
    Plateau best;
    const std::size_t L = I.size() - 1;
    std::vector<std::size_t> grid;
    for (double g = 1; g <= static_cast<double>(L); g *= 1.15) {
        auto q = static_cast<std::size_t>(std::lround(g));
        if (grid.empty() || q != grid.back()) grid.push_back(q);
    }
    if (grid.empty() || grid.back() != L) grid.push_back(L);
    for (std::size_t ia = 0; ia < grid.size() && best.flag != "ok"; ++ia)
        for (std::size_t ib = grid.size(); ib-- > ia + 1;) {
            std::size_t a = grid[ia], b = grid[ib];
            if (b < 2 * a) break;
            double sum = 0, sum_sig = 0;
            bool ok = true;
            for (std::size_t q = a; q <= b; ++q) {
                if (!(sig[q] > 0)) {
                    ok = false;
                    break;
                }
                sum += I[q], sum_sig += sig[q];
            }
            if (!ok) continue;
            const double count = static_cast<double>(b - a + 1), mean = sum / count;
            if (std::abs(I[b] - I[a]) > k * sig[b]) continue;
            for (std::size_t q = a; q <= b && ok; ++q)
                ok = std::abs(I[q] - mean) <= k * sig[q];
            if (!ok) continue;
            best.value = mean;
            best.error = sum_sig / count;
            best.a = a, best.b = b;
            best.flag = "ok";
            break; // the longest window from this start
        }
    return best;
}

// The strict test first; when no window passes it (a single realisation's running integral
// wanders like a random walk, and now and then leaves every 1-sigma window), 1.5 and then 2
// sigma: a curve flat within 2 sigma has a plateau, and saying "none" would be wrong. The
// tolerance used is reported.
Plateau statistical_plateau(const std::vector<double>& I, const std::vector<double>& sig) {
    Plateau p;
    for (double k : {1.0, 1.5, 2.0}) {
        p = flat_window(I, sig, k);
        p.tolerance = k;
        if (p.flag == "ok") break;
    }
    return p;
}

struct Spectral {
    double value = nan, error = nan;
    std::size_t cutoff = 0;
    bool ok = false;
};

// Weighted least-squares fit of 1 / S(w) = sum_{q < npar} c_q w^{2q} to P_1..P_K (each with
// variance S^2 / M), by Gauss-Newton. Returns false when it does not converge to a positive model.
struct PadeFit {
    Eigen::VectorXd c;
    double chi2 = 0, var_c0 = 0;
};
bool fit_pade(const std::vector<double>& P, double dw, double M, std::size_t K, int npar,
              PadeFit& f) {
    double mean = 0;
    for (std::size_t k = 1; k <= K; ++k)
        mean += P[k];
    mean /= static_cast<double>(K);
    if (!(mean > 0)) return false;
    Eigen::VectorXd& c = f.c;
    c = Eigen::VectorXd::Zero(npar);
    c[0] = 1 / mean;
    Eigen::MatrixXd A(npar, npar);
    Eigen::VectorXd g(npar), jac(npar);
    auto model = [&](double w2) {
        double den = 0, pw = 1;
        for (int q = 0; q < npar; ++q, pw *= w2)
            den += c[q] * pw, jac[q] = pw;
        return den;
    };
    for (int it = 0; it < 100; ++it) {
        A.setZero(), g.setZero();
        for (std::size_t k = 1; k <= K; ++k) {
            const double den = model(std::pow(static_cast<double>(k) * dw, 2));
            if (!(den > 0)) return false;
            const double m = 1 / den, wt = M / (m * m);
            jac *= -m * m;
            A += wt * jac * jac.transpose();
            g += wt * jac * (P[k] - m);
        }
        Eigen::LDLT<Eigen::MatrixXd> ldlt(A);
        if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0)) return false;
        Eigen::VectorXd step = ldlt.solve(g);
        c += step;
        if (std::abs(step[0]) < 1e-10 * std::abs(c[0])) break;
    }
    if (!(c[0] > 0)) return false;
    f.chi2 = 0;
    for (std::size_t k = 1; k <= K; ++k) {
        const double den = model(std::pow(static_cast<double>(k) * dw, 2));
        if (!(den > 0)) return false;
        f.chi2 += M * std::pow(P[k] * den - 1, 2);
    }
    f.var_c0 = A.inverse()(0, 0);
    return true;
}

// (b) S(0) from the averaged periodogram P(w_k), k >= 1, of M series (each P_k then has
// variance S_k^2 / M): a Pade model S(w) = 1 / (c0 + c1 w^2) fitted to the lowest K frequencies,
// K the largest (geometric steps) for which the model is still adequate: its chi^2 is within
// 3 sigma of the degrees of freedom, and one more term (c2 w^4) does not fit significantly
// better (a likelihood-ratio test, delta chi^2 < 4). The second test is the one that matters for
// spectra with a cusp at zero (the t^{-3/2} tail of a stress correlation): there a global chi^2
// still passes long after c0 has been pulled away by the higher frequencies. D = S(0) / 2.
Spectral spectral_zero(const std::vector<double>& P, double dw, double M) {
    Spectral out;
    const std::size_t n = P.size();
    for (std::size_t K = 6; K < n;
         K = std::max(K + 1, static_cast<std::size_t>(static_cast<double>(K) * 1.3))) {
        PadeFit two, three;
        if (!fit_pade(P, dw, M, K, 2, two)) break;
        const double dof = static_cast<double>(K) - 2;
        if (!(two.chi2 <= dof + 3 * std::sqrt(2 * dof))) break;
        if (fit_pade(P, dw, M, K, 3, three) && two.chi2 - three.chi2 > 4) break;
        out.value = 0.5 / two.c[0];
        out.error = 0.5 * std::sqrt(two.var_c0) / (two.c[0] * two.c[0]);
        out.cutoff = K;
        out.ok = true;
    }
    return out;
}

} // namespace

namespace detail {

// The flux, its mean, and the independent parts whose spread gives sigma.
struct Prepared {
    std::vector<double> own; // the finite-difference flux of the Einstein route
    const double* J = nullptr;
    std::size_t T = 0, R = 0, d = 0, L = 0;
    double dt = 1;
    std::vector<double> mean_flux;
    double flux_scale = 1; // J is the flux divided by this
    struct Part {
        std::size_t first, length;
    };
    std::vector<Part> parts; // time windows; with by_replica, each replica is a part
    bool by_replica = false;
    std::string flux;
    std::vector<std::string> notes; // warnings for the result
    std::size_t count() const { return by_replica ? R : parts.size(); }
    // The series of part p, replica r (of those in the part): pointer, length.
    const double* series(std::size_t p, std::size_t r) const {
        return J + ((by_replica ? 0 : parts[p].first) * R + (by_replica ? p : r)) * d;
    }
    std::size_t length(std::size_t p) const { return by_replica ? T : parts[p].length; }
    std::size_t members(std::size_t) const { return by_replica ? 1 : R; }
};

} // namespace detail

namespace {

using detail::Prepared;

// The independent parts whose spread gives sigma, and the longest lag, for a series of pr.T frames
// of pr.R replicas: each replica over the whole run, or time blocks of the replica average (few
// replicas, or replicas coupled to one another, such as the atoms of one liquid, whose collective
// motion their spread would miss). By default the lags reach a tenth of the run with replicas,
// and a fiftieth with time blocks (ten blocks of five times the longest lag).
void plan_parts(Prepared& pr, const GreenKuboOptions& o) {
    const std::size_t T = pr.T, R = pr.R;
    if (T < 20) throw InputError("a Green-Kubo integral needs a longer series");
    pr.by_replica = o.independent_replicas && R >= 8;
    if (o.max_lag >= T / 2)
        throw InputError(fmt::format("--max-lag {}: the series has {} frames; the lags reach at "
                                     "most half of it ({})",
                                     o.max_lag, T, T / 2 - 1));
    pr.L = o.max_lag ? o.max_lag : std::max<std::size_t>(T / (pr.by_replica ? 10 : 50), 2);
    if (o.blocks == 1)
        throw InputError("--blocks 1: the errors are the spread of at least 2 time blocks");
    if (!pr.by_replica) {
        // Each block at least twice the longest lag: a lag longer than its block has no pairs.
        const std::size_t most = T / (2 * pr.L);
        if (o.blocks > most || most < 2)
            throw InputError(fmt::format(
                "{}{} frames with --max-lag {} leave room for at most {} time blocks of twice the "
                "longest lag{}",
                o.blocks ? fmt::format("--blocks {}: ", o.blocks) : std::string(), T, pr.L, most,
                most < 2 ? ": give a shorter --max-lag (the errors need 2 blocks at least)" : ""));
        std::size_t B = o.blocks ? o.blocks : std::min<std::size_t>(50, T / (5 * pr.L));
        if (B < 2) {
            B = most;
            pr.notes.push_back(fmt::format(
                "only {} time blocks of {} frames fit the lags (the default asks blocks of 5 "
                "times --max-lag {}): the errors are rough",
                B, T / B, pr.L));
        }
        for (std::size_t b = 0; b < B; ++b)
            pr.parts.push_back({b * (T / B), T / B});
    }
}

// A flux of extreme scale (beyond 1e+-50) is divided by its largest value first: products of it
// would overflow or underflow. The integrals are multiplied back by the square. Returns the
// divisor: the largest |J| for such a flux, else 1.
double flux_scale(const double* J, std::size_t n) {
    // Four running maxima in registers: std::max through a reference stored `big` to memory on
    // every one of the 10^7 values.
    double m[4] = {0, 0, 0, 0};
    std::size_t k = 0;
    for (; k + 4 <= n; k += 4)
        for (int l = 0; l < 4; ++l) {
            const double a = std::abs(J[k + static_cast<std::size_t>(l)]);
            m[l] = a > m[l] ? a : m[l];
        }
    for (; k < n; ++k)
        m[0] = std::abs(J[k]) > m[0] ? std::abs(J[k]) : m[0];
    const double big = std::max({m[0], m[1], m[2], m[3]});
    return std::isfinite(big) && big > 0 && (big > 1e50 || big < 1e-50) ? big : 1.0;
}

std::string no_flux(const mapping::Series& s) {
    return (s.source.empty() ? "" : s.source + ": ") + s.name +
           ": no flux (Ẋ needs velocities; use --route einstein for positions only, or "
           "the column itself as the flux)";
}

// Velocities are per unit of time: integrated over lags counted in frames they would give
// D / dt, in no unit at all.
void check_flux_time(const mapping::Series& s, const GreenKuboOptions& o) {
    if (!o.use_x_as_flux && !s.dt && s.time_problem.empty() &&
        s.xdot_route.find("velocities") != std::string::npos)
        throw InputError(s.name + ": the frames have no time, and the Green-Kubo integral of "
                                  "velocities needs the time between frames: give --timestep DT "
                                  "(dumps without ITEM: TIME; [input] timestep in a scene), or "
                                  "use --route einstein");
}

Prepared prepare(const mapping::Series& s, const GreenKuboOptions& o) {
    Prepared pr;
    pr.d = s.dim, pr.R = s.replicas, pr.T = s.frames;
    pr.dt = mapping::time_step(s);
    if (o.route == GreenKuboOptions::Route::einstein) {
        // Helfand/Einstein: the rate of X over each sampling interval; the integral of its
        // correlation is half the slope of the MSD, exactly, whatever the interval.
        if (s.x.empty() || s.frames < 2) throw InputError(s.name + ": no positions");
        pr.T = s.frames - 1;
        pr.own.resize(pr.T * pr.R * pr.d);
        for (std::size_t k = 0; k < pr.own.size(); ++k)
            pr.own[k] = (s.x[k + pr.R * pr.d] - s.x[k]) / pr.dt;
        pr.J = pr.own.data();
        pr.flux = "finite differences of X (Einstein/Helfand route: D(tau) = (1/2) dMSD/dtau)";
    } else {
        const std::vector<double>& J = o.use_x_as_flux ? s.x : s.xdot;
        if (J.empty()) throw InputError(no_flux(s));
        pr.J = J.data();
        check_flux_time(s, o);
        pr.flux = o.use_x_as_flux ? "the variable itself" : s.xdot_route;
    }
    plan_parts(pr, o);
    const std::size_t T = pr.T, R = pr.R, d = pr.d;
    if (const double big = flux_scale(pr.J, T * R * d); big != 1) {
        if (pr.own.empty()) pr.own.assign(pr.J, pr.J + T * R * d);
        for (auto& v : pr.own)
            v /= big;
        pr.J = pr.own.data();
        pr.flux_scale = big;
    }
    // dJ = J - <J> with <J> pooled over every replica and frame: a per-series mean would bias
    // each integral by about -2 tau D / T_series.
    pr.mean_flux.assign(d, 0.0);
    for (std::size_t c = 0; c < d; ++c) {
        // Four partial sums in registers (one chain of 10^7 dependent additions is slow).
        double a[4] = {0, 0, 0, 0};
        const std::size_t n = T * R;
        std::size_t k = 0;
        for (; k + 4 <= n; k += 4)
            for (std::size_t l = 0; l < 4; ++l)
                a[l] += pr.J[(k + l) * d + c];
        for (; k < n; ++k)
            a[0] += pr.J[k * d + c];
        pr.mean_flux[c] = (a[0] + a[1] + a[2] + a[3]) / static_cast<double>(n);
    }
    return pr;
}

// Trapezoid running integral of C ((L + 1) x dd) times dt.
std::vector<double> running_integral(const std::vector<double>& C, std::size_t dd, double dt) {
    std::vector<double> I(C.size(), 0.0);
    for (std::size_t t = 1; t * dd < C.size(); ++t)
        for (std::size_t q = 0; q < dd; ++q)
            I[t * dd + q] = I[(t - 1) * dd + q] + 0.5 * dt * (C[(t - 1) * dd + q] + C[t * dd + q]);
    return I;
}

} // namespace

namespace detail {

// What the parts give the conclusion: per part its running integral (L + 1) x dd and C(0); the
// mean correlation; with time blocks the running integral of the correlation over all time
// origins of the run; per component the sums over parts of the periodogram and of its square.
struct PartSums {
    std::vector<std::vector<double>> I, C0;
    std::vector<double> Cmean, Iall;
    std::vector<std::vector<double>> pgram, pg_sq;
    std::size_t npg = 0; // the length of the series each periodogram is of
};

// Time blocks one at a time, for a flux that comes in order, in chunks of any size: only the
// block being filled is held (and the last L frames of the one before), so a run too large to
// hold streams through. Each block gives its correlation (its running integral and C(0) are the
// pieces whose spread gives sigma) and its periodogram. The mean correlation over all time
// origins of the run is assembled from the blocks' own pairs, the pairs across each join (at most
// L frames either side, summed directly) and the pairs of the frames after the last block.
//
// The pooled mean <J> is known only at the end: the sums are of y = J - shift (the first frame's
// mean over the replicas), and finish() makes them those of J - <J>. Per series, with e = <J> -
// shift and S, H(t), Q(t) the sums of y over the whole segment, its first t and its last t frames,
//   sum_{s<n-t} (y_i(s+t) - e_i)(y_j(s) - e_j)
//     = W_ij(t) - e_j (S_i - H_i(t)) - e_i (S_j - Q_j(t)) + (n - t) e_i e_j,
// which needs only the sums over the replicas of y per frame, d values a frame. The periodogram
// of a block at w_k > 0 does not change when a constant is added (its e^{-i w_k s} sum to zero),
// and the spectral estimate takes k >= 1 only: it is used as it comes.
class TimeBlockSums {
  public:
    /// A run of T frames in `blocks` blocks of `block_length`. A part of it (one rank of a
    /// parallel run): the blocks [first, first + count), then the frames after the last block
    /// when `rest`; the `pre` frames before the first are given first, for the pairs across
    /// the join before it.
    TimeBlockSums(std::size_t T, std::size_t R, std::size_t d, std::size_t L, std::size_t blocks,
                  std::size_t block_length, std::size_t first = 0,
                  std::size_t count = std::size_t(-1), bool rest = true, std::size_t pre = 0)
        : T_(T), R_(R), d_(d), L_(L), B_(blocks), n_(block_length), first_(first),
          count_(std::min(count, blocks - std::min(first, blocks))), rest_(rest), pre_(pre),
          A_((L + 1) * d * d, 0.0), pgram_(d, std::vector<double>(block_length / 2 + 1, 0.0)),
          pg_sq_(pgram_) {
        frame_sums_.reserve(local() * d);
    }

    /// The shift removed from every value (else the first frame's mean over the replicas).
    void set_shift(std::vector<double> shift) { shift_ = std::move(shift); }
    const std::vector<double>& shift() const { return shift_; }
    /// The next `frames` frames of the run, R x d values each.
    void add(const double* J, std::size_t frames);
    /// Frames of the part given so far (not counting the `pre` ones), and how many it has.
    std::size_t frames() const { return seen_; }
    std::size_t local() const { return count_ * n_ + (rest_ ? T_ - B_ * n_ : 0); }
    /// The pooled mean <J> over every frame and replica, per component.
    std::vector<double> mean() const;
    PartSums finish(const std::vector<double>& mean, double dt);

    // A part's sums, for the reduction over the ranks: those that add (the correlation over all
    // origins, the periodograms), and those in the order of the frames (each block's
    // correlation, each frame's replica sums); merged() takes the reduced ones at rank 0.
    std::vector<double> summed();
    std::vector<double> blocks_ordered() const;
    const std::vector<double>& frames_ordered() const { return frame_sums_; }
    void merged(const std::vector<double>& summed, const std::vector<double>& blocks,
                std::vector<double> frames);

  private:
    void close(); // the pairs of the frames after the last block
    void close_block(const double* block);
    // sum_r y_i(later) y_j(earlier) over the pairs with the earlier frame among the `nb` frames
    // before a join and the later among the `na` after it, lags 1..L, into A_.
    void pairs_across(const double* before, std::size_t nb, const double* after, std::size_t na);
    // The same for pairs within the `n` frames of `seg`, lags 0..L.
    void pairs_within(const double* seg, std::size_t n);
    // sum over replicas r0 <= r < r1 of y_i(a) y_j(b).
    double pair_sum(const double* a, const double* b, std::size_t i, std::size_t j, std::size_t r0,
                    std::size_t r1) const;
    // The correction above, for a segment of `n` frames starting at frame `first`.
    std::vector<double> corrected(const std::vector<double>& W, std::size_t first, std::size_t n,
                                  const std::vector<double>& e) const;

    std::size_t T_, R_, d_, L_, B_, n_, first_, count_;
    bool rest_;
    std::size_t pre_;
    bool closed_ = false;
    std::vector<double> shift_;
    std::vector<double> buf_, prev_; // the block being filled; the last frames of the one before
    std::size_t fill_ = 0, prev_frames_ = 0, seen_ = 0, done_ = 0, pre_seen_ = 0;
    std::vector<double> A_;              // all origins: sum_r sum_s y_i(s + t) y_j(s)
    std::vector<std::vector<double>> W_; // per block: the same within the block
    std::vector<double> frame_sums_;     // per frame: sum_r y_c
    std::vector<std::vector<double>> pgram_, pg_sq_;
};

void TimeBlockSums::add(const double* J, std::size_t frames) {
    const std::size_t w = R_ * d_;
    if (shift_.empty() && frames > 0) {
        // The first frame's mean over the replicas, whatever the chunks.
        shift_.assign(d_, 0.0);
        for (std::size_t r = 0; r < R_; ++r)
            for (std::size_t c = 0; c < d_; ++c)
                shift_[c] += J[r * d_ + c];
        for (auto& v : shift_)
            v /= static_cast<double>(R_);
    }
    // The frames before the part: the last L of them join the first block's pairs.
    if (pre_seen_ < pre_) {
        const std::size_t k = std::min(pre_ - pre_seen_, frames);
        prev_.insert(prev_.end(), J, J + k * w);
        pre_seen_ += k, prev_frames_ += k;
        if (prev_frames_ > L_) {
            prev_.erase(prev_.begin(),
                        prev_.begin() + static_cast<std::ptrdiff_t>((prev_frames_ - L_) * w));
            prev_frames_ = L_;
        }
        J += k * w, frames -= k;
    }
    if (seen_ + frames > local())
        throw std::logic_error(
            fmt::format("TimeBlockSums: {} frames planned, {} given", local(), seen_ + frames));
    for (std::size_t f = 0; f < frames; ++f) {
        const double* y = J + f * w;
        for (std::size_t c = 0; c < d_; ++c) {
            double a = 0;
            for (std::size_t r = 0; r < R_; ++r)
                a += y[r * d_ + c] - shift_[c];
            frame_sums_.push_back(a);
        }
    }
    std::size_t f = 0;
    while (f < frames) {
        if (done_ < count_) {
            // A whole block in the input is taken where it lies; else it is gathered.
            const std::size_t k = std::min(n_ - fill_, frames - f);
            if (fill_ == 0 && k == n_) {
                close_block(J + f * w);
            } else {
                if (buf_.empty()) buf_.resize(n_ * w);
                std::copy(J + f * w, J + (f + k) * w,
                          buf_.begin() + static_cast<std::ptrdiff_t>(fill_ * w));
                fill_ += k;
                if (fill_ == n_) close_block(buf_.data()), fill_ = 0;
            }
            f += k;
        } else {
            // The frames after the last block (fewer than the blocks): their pairs at finish.
            const std::size_t k = frames - f;
            if (buf_.size() < (fill_ + k) * w) buf_.resize((fill_ + k) * w);
            std::copy(J + f * w, J + frames * w,
                      buf_.begin() + static_cast<std::ptrdiff_t>(fill_ * w));
            fill_ += k, f = frames;
        }
    }
    seen_ += frames;
}

void TimeBlockSums::close_block(const double* block) {
    const std::size_t w = R_ * d_;
    if (prev_frames_ > 0) pairs_across(prev_.data(), prev_frames_, block, n_);
    CorrelationSums total(n_, d_, L_);
#pragma omp parallel if (R_ >= 16)
    {
        CorrelationSums mine(n_, d_, L_);
#pragma omp for schedule(static)
        for (std::size_t r = 0; r < R_; ++r)
            mine.add(block + r * d_, w, shift_.data());
#pragma omp critical
        total.merge(mine);
    }
    W_.push_back(total.sums());
    for (std::size_t q = 0; q < A_.size(); ++q)
        A_[q] += W_.back()[q];
    for (std::size_t c = 0; c < d_; ++c) {
        auto pg = total.periodogram(c, 1.0);
        for (std::size_t k = 0; k < pg.size(); ++k)
            pgram_[c][k] += pg[k], pg_sq_[c][k] += pg[k] * pg[k];
    }
    prev_frames_ = std::min(L_, n_);
    prev_.assign(block + (n_ - prev_frames_) * w, block + n_ * w);
    ++done_;
}

double TimeBlockSums::pair_sum(const double* a, const double* b, std::size_t i, std::size_t j,
                               std::size_t r0, std::size_t r1) const {
    const double si = shift_[i], sj = shift_[j];
    double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    std::size_t r = r0;
    for (; r + 4 <= r1; r += 4) {
        s0 += (a[r * d_ + i] - si) * (b[r * d_ + j] - sj);
        s1 += (a[(r + 1) * d_ + i] - si) * (b[(r + 1) * d_ + j] - sj);
        s2 += (a[(r + 2) * d_ + i] - si) * (b[(r + 2) * d_ + j] - sj);
        s3 += (a[(r + 3) * d_ + i] - si) * (b[(r + 3) * d_ + j] - sj);
    }
    for (; r < r1; ++r)
        s0 += (a[r * d_ + i] - si) * (b[r * d_ + j] - sj);
    return (s0 + s1) + (s2 + s3);
}

void TimeBlockSums::pairs_across(const double* before, std::size_t nb, const double* after,
                                 std::size_t na) {
    const std::size_t w = R_ * d_, dd = d_ * d_;
    // The replicas in pieces whose rows (L frames either side) stay in the cache, shared out
    // over the threads in a fixed order, and the threads' sums added in a fixed order.
    const std::size_t piece = std::max<std::size_t>(1, 16384 / (d_ * (L_ + 1)));
    const std::size_t pieces = (R_ + piece - 1) / piece;
    const int threads = pieces >= 2 ? omp_get_max_threads() : 1;
    std::vector<std::vector<double>> part(static_cast<std::size_t>(threads),
                                          std::vector<double>(A_.size(), 0.0));
#pragma omp parallel num_threads(threads)
    {
        auto& mine = part[static_cast<std::size_t>(omp_get_thread_num())];
#pragma omp for schedule(static)
        for (std::size_t c = 0; c < pieces; ++c) {
            const std::size_t r0 = c * piece, r1 = std::min(R_, r0 + piece);
            for (std::size_t t = 1; t <= L_; ++t)
                for (std::size_t u = 1; u <= std::min(t, nb); ++u) {
                    if (t - u >= na) continue;
                    const double* late = after + (t - u) * w;
                    const double* early = before + (nb - u) * w;
                    for (std::size_t i = 0; i < d_; ++i)
                        for (std::size_t j = 0; j < d_; ++j)
                            mine[t * dd + i * d_ + j] += pair_sum(late, early, i, j, r0, r1);
                }
        }
    }
    for (const auto& p : part)
        for (std::size_t q = 0; q < A_.size(); ++q)
            A_[q] += p[q];
}

void TimeBlockSums::pairs_within(const double* seg, std::size_t n) {
    const std::size_t w = R_ * d_, dd = d_ * d_;
    for (std::size_t t = 0; t <= L_ && t < n; ++t)
        for (std::size_t s = 0; s + t < n; ++s)
            for (std::size_t i = 0; i < d_; ++i)
                for (std::size_t j = 0; j < d_; ++j)
                    A_[t * dd + i * d_ + j] +=
                        pair_sum(seg + (s + t) * w, seg + s * w, i, j, 0, R_);
}

std::vector<double> TimeBlockSums::mean() const {
    std::vector<double> out(d_, 0.0);
    for (std::size_t f = 0; f < seen_; ++f)
        for (std::size_t c = 0; c < d_; ++c)
            out[c] += frame_sums_[f * d_ + c];
    for (std::size_t c = 0; c < d_; ++c)
        out[c] = shift_[c] + out[c] / static_cast<double>(seen_ * R_);
    return out;
}

std::vector<double> TimeBlockSums::corrected(const std::vector<double>& W, std::size_t first,
                                             std::size_t n, const std::vector<double>& e) const {
    const std::size_t d = d_, dd = d * d;
    const double* fs = frame_sums_.data() + first * d;
    std::vector<double> S(d, 0.0), H(d, 0.0), Q(d, 0.0);
    for (std::size_t s = 0; s < n; ++s)
        for (std::size_t c = 0; c < d; ++c)
            S[c] += fs[s * d + c];
    std::vector<double> out(W);
    for (std::size_t t = 0; t <= L_ && t < n; ++t) {
        if (t > 0)
            for (std::size_t c = 0; c < d; ++c)
                H[c] += fs[(t - 1) * d + c], Q[c] += fs[(n - t) * d + c];
        const double pairs = static_cast<double>(R_ * (n - t));
        for (std::size_t i = 0; i < d; ++i)
            for (std::size_t j = 0; j < d; ++j)
                out[t * dd + i * d + j] +=
                    -e[j] * (S[i] - H[i]) - e[i] * (S[j] - Q[j]) + pairs * e[i] * e[j];
    }
    return out;
}

void TimeBlockSums::close() {
    if (closed_) return;
    closed_ = true;
    const std::size_t rest = T_ - B_ * n_;
    if (rest_ && rest > 0) {
        pairs_across(prev_.data(), prev_frames_, buf_.data(), rest);
        pairs_within(buf_.data(), rest);
    }
}

std::vector<double> TimeBlockSums::summed() {
    close();
    std::vector<double> out(A_);
    for (const auto* p : {&pgram_, &pg_sq_})
        for (const auto& v : *p)
            out.insert(out.end(), v.begin(), v.end());
    return out;
}

std::vector<double> TimeBlockSums::blocks_ordered() const {
    std::vector<double> out;
    for (const auto& v : W_)
        out.insert(out.end(), v.begin(), v.end());
    return out;
}

void TimeBlockSums::merged(const std::vector<double>& summed, const std::vector<double>& blocks,
                           std::vector<double> frames) {
    const std::size_t h = n_ / 2 + 1, per = A_.size();
    if (summed.size() != per + 2 * d_ * h || blocks.size() != B_ * per || frames.size() != T_ * d_)
        throw std::logic_error("TimeBlockSums::merged: the parts do not make the run");
    std::copy(summed.begin(), summed.begin() + static_cast<std::ptrdiff_t>(per), A_.begin());
    for (std::size_t c = 0; c < d_; ++c)
        for (std::size_t k = 0; k < h; ++k) {
            pgram_[c][k] = summed[per + c * h + k];
            pg_sq_[c][k] = summed[per + (d_ + c) * h + k];
        }
    W_.clear();
    for (std::size_t p = 0; p < B_; ++p)
        W_.emplace_back(blocks.begin() + static_cast<std::ptrdiff_t>(p * per),
                        blocks.begin() + static_cast<std::ptrdiff_t>((p + 1) * per));
    frame_sums_ = std::move(frames);
    first_ = 0, count_ = B_, rest_ = true, seen_ = T_, closed_ = true;
}

PartSums TimeBlockSums::finish(const std::vector<double>& mean, double dt) {
    if (seen_ != local() || count_ != B_ || !rest_)
        throw std::logic_error(
            fmt::format("TimeBlockSums: {} frames planned, {} given", T_, seen_));
    close();
    const std::size_t dd = d_ * d_;
    std::vector<double> e(d_);
    for (std::size_t c = 0; c < d_; ++c)
        e[c] = mean[c] - shift_[c];
    // Sums to correlations: divided by the origins of each lag and the replicas.
    auto normalised = [&](std::vector<double> C, std::size_t n) {
        for (std::size_t t = 0; t * dd < C.size(); ++t)
            for (std::size_t q = 0; q < dd; ++q)
                C[t * dd + q] =
                    C[t * dd + q] / static_cast<double>(n - t) / static_cast<double>(R_);
        return C;
    };
    PartSums out;
    for (std::size_t p = 0; p < B_; ++p) {
        auto C = normalised(corrected(W_[p], p * n_, n_, e), n_);
        out.C0.emplace_back(C.begin(), C.begin() + static_cast<std::ptrdiff_t>(dd));
        out.I.push_back(running_integral(C, dd, dt));
    }
    out.Cmean = normalised(corrected(A_, 0, T_, e), T_);
    out.Iall = running_integral(out.Cmean, dd, dt);
    out.npg = n_;
    for (std::size_t c = 0; c < d_; ++c) {
        for (auto& v : pgram_[c])
            v *= dt;
        for (auto& v : pg_sq_[c])
            v *= dt * dt;
    }
    out.pgram = std::move(pgram_), out.pg_sq = std::move(pg_sq_);
    return out;
}

} // namespace detail

namespace {

using detail::PartSums;
using detail::TimeBlockSums;

// Each replica over the whole run.
PartSums replica_sums(const Prepared& pr) {
    const std::size_t d = pr.d, L = pr.L, P = pr.count(), dd = d * d, n = pr.T;
    PartSums out;
    out.I.resize(P), out.C0.resize(P), out.pgram.resize(d), out.pg_sq.resize(d);
    out.Cmean.assign((L + 1) * dd, 0.0);
    out.npg = n;
    for (std::size_t p = 0; p < P; ++p) {
        CorrelationSums sums(n, d, L);
        sums.add(pr.series(p, 0), pr.R * d, pr.mean_flux.data());
        auto C = sums.covariances();
        for (std::size_t q = 0; q < C.size(); ++q)
            out.Cmean[q] += C[q] / static_cast<double>(P);
        out.C0[p].assign(C.begin(), C.begin() + static_cast<std::ptrdiff_t>(dd));
        out.I[p] = running_integral(C, dd, pr.dt);
        for (std::size_t c = 0; c < d; ++c) {
            auto pg = sums.periodogram(c, pr.dt);
            if (out.pgram[c].empty()) out.pgram[c].assign(pg.size(), 0.0);
            if (out.pg_sq[c].empty()) out.pg_sq[c].assign(pg.size(), 0.0);
            for (std::size_t k = 0; k < pg.size(); ++k)
                out.pgram[c][k] += pg[k], out.pg_sq[c][k] += pg[k] * pg[k];
        }
    }
    return out;
}

// Time blocks of a series held whole: the same sums as a stream's, in the same order, to the
// bit (the shift from the first frame, the mean from the per-frame sums).
PartSums block_sums(const Prepared& pr) {
    TimeBlockSums sums(pr.T, pr.R, pr.d, pr.L, pr.parts.size(), pr.parts.front().length);
    sums.add(pr.J, pr.T);
    return sums.finish(sums.mean(), pr.dt);
}

// The shape of a running integral, found whether or not it has a flat window: the lag of its
// largest magnitude (the peak), whether it is significant (beyond 3 sigma of zero), whether it
// falls back from the peak beyond 3 sigma of the later point and is still falling over the
// later half of the lags after that (the turnover of the plateau problem, eq. 58: the slow
// variables' own relaxation eats the integral), and whether it is still rising at the end.
struct Shape {
    std::size_t peak = 0, fall = 0;
    bool significant = false, turns = false, rising = false;
};

Shape shape_of(const std::vector<double>& I, const std::vector<double>& sig, bool confined,
               double k = 3, bool long_time = false) {
    Shape sh;
    const std::size_t L = I.size() - 1;
    if (L < 2) return sh;
    for (std::size_t t = 1; t <= L; ++t)
        if (std::abs(I[t]) > std::abs(I[sh.peak])) sh.peak = t;
    const double sign = I[sh.peak] < 0 ? -1.0 : 1.0;
    sh.significant = sig[sh.peak] > 0 && std::abs(I[sh.peak]) > k * sig[sh.peak];
    for (std::size_t t = sh.peak + 1; t <= L && sh.significant; ++t)
        if (sig[t] > 0 && sign * (I[sh.peak] - I[t]) > k * sig[t]) {
            sh.turns = true;
            sh.fall = t;
            break;
        }
    // A liquid's integral also falls from an early peak (the velocity's backscattering) and
    // then levels off at D: only a fall that goes on over the later lags is the plateau problem.
    // A confined X (a position in a well: its range explored within the lags) has no such
    // excuse: any fall after the peak is its relaxation eating the integral, even when the
    // integral levels off later at the slower hopping between wells.
    // A liquid's fall is a fraction (LJ: a third); one that loses more than half the peak is
    // the slow variables' doing even where it levels off (hops between wells), unless the
    // coefficient is the long-time limit (self-diffusion: a strongly thermostatted liquid's
    // cage takes 60 % of the peak).
    if (sh.turns && !confined && (long_time || !(std::abs(I[L]) < 0.5 * std::abs(I[sh.peak])))) {
        const std::size_t m = (sh.fall + L) / 2;
        sh.turns = m < L && sig[L] > 0 && sign * (I[m] - I[L]) > k * sig[L];
    }
    sh.rising = sig[L] > 0 && sign * (I[L] - I[L / 2]) > k * sig[L] && sh.peak == L;
    return sh;
}

// The statistical plateau and its flag: ok, plateau-problem (the integral turns over beyond its
// errors, with or without a flat window before the turn), too-short (the error comparable to
// the value), no-plateau (noise, or still rising at the longest lag: the warning says which).
// Errors from P < 8 pieces are themselves uncertain: a deviation of "3 sigma" is then as likely
// as Student's t with P - 1 degrees of freedom makes it (6 % at P = 4), and the shape tests take
// that t's quantile of 3 sigma instead (9.2 at P = 4, 4.5 at P = 7). From 8 pieces on, 3.
double shape_threshold(std::size_t pieces) {
    if (pieces < 2 || pieces >= 8) return 3;
    return std::max(3.0, gsl_cdf_tdist_Pinv(0.99865, static_cast<double>(pieces - 1)));
}

Plateau diagnose(const std::vector<double>& mean, const std::vector<double>& err,
                 const std::vector<double>& tau, const std::string& name,
                 std::vector<std::string>* warnings, bool confined = false, std::size_t pieces = 0,
                 bool long_time = false) {
    Plateau pl = statistical_plateau(mean, err);
    const double k = shape_threshold(pieces);
    const Shape sh = shape_of(mean, err, confined, k, long_time);
    auto warn = [&](std::string w) {
        if (warnings) warnings->push_back(std::move(w));
    };
    if (long_time && !confined && sh.turns) {
        // The long-time limit of an integral still falling at the longest lag is not known (the
        // peak is no estimate of it: a caged atom's is its velocity's early memory, above D).
        warn(fmt::format("{}: no plateau: the running integral falls from its peak at tau = {:g} "
                         "and is still falling at the longest lag (tau = {:g}): raise --max-lag",
                         name, tau[sh.peak], tau.back()));
        Plateau none;
        none.peak = sh.peak, none.fell = true;
        return none;
    }
    if (long_time && !confined && sh.fall > 0 && !sh.turns) {
        // The long-time limit of an integral that fell from an early peak and levelled off: the
        // first flat window after the fall (a window at the peak is the cage's, not D).
        const std::size_t f = sh.fall;
        if (!(pl.flag == "ok" && pl.a >= f)) {
            const std::vector<double> tail(mean.begin() + static_cast<std::ptrdiff_t>(f),
                                           mean.end()),
                tail_err(err.begin() + static_cast<std::ptrdiff_t>(f), err.end());
            pl = tail.size() > 2 ? statistical_plateau(tail, tail_err) : Plateau{};
            pl.a += f, pl.b += f;
        }
        if (pl.flag != "ok") {
            warn(fmt::format("{}: no plateau: the running integral falls from its peak at tau = "
                             "{:g} and does not level off within its errors by the longest lag "
                             "(tau = {:g}): raise --max-lag, or the run is too short for it",
                             name, tau[sh.peak], tau.back()));
            Plateau none;
            none.peak = sh.peak, none.fell = true;
            return none;
        }
        // Said where the fall takes more than half the peak (a liquid's usual third is not news).
        if (std::abs(pl.value) < 0.5 * std::abs(mean[sh.peak]))
            warn(fmt::format("{}: the running integral peaks at {:.4g} at tau = {:g}, falls beyond "
                             "its errors and levels off at {:.4g} +- {:.2g} (tau in [{:g}, {:g}]): "
                             "that long-time level is the coefficient (the cage of neighbours "
                             "backscatters the velocity; the peak is not D)",
                             name, mean[sh.peak], tau[sh.peak], pl.value, pl.error, tau[pl.a],
                             tau[pl.b]));
    }
    if (sh.turns && (pl.flag != "ok" || pl.a > sh.peak)) {
        // No flat window before the turn (a thin error band, a short plateau): the value is the
        // peak of the running integral, which the slow decay has already lowered.
        pl.value = mean[sh.peak];
        pl.error = err[sh.peak];
        pl.a = pl.b = sh.peak;
        pl.tolerance = nan;
        pl.flag = "plateau-problem";
        warn(fmt::format("{}: the running integral rises to {:.4g} +- {:.2g} at tau = {:g} and "
                         "falls beyond its errors after it, with no flat window before the turn "
                         "(the plateau problem, eq. 58): that maximum is biased low by the slow "
                         "decay (D_headline says which estimate is the value)",
                         name, pl.value, pl.error, tau[sh.peak]));
    } else if (pl.flag == "ok") {
        // Also a fall below the window's value, beyond 3 sigma, after the window.
        bool below = false;
        for (std::size_t t = pl.b + 1; t < mean.size(); ++t)
            below = below || (std::abs(mean[t]) < std::abs(pl.value) - k * err[t] &&
                              std::abs(mean[t]) < std::abs(pl.value));
        if (below) {
            pl.flag = "plateau-problem";
            warn(fmt::format("{}: the running integral turns over toward zero after its plateau "
                             "(the plateau problem, eq. 58): the plateau before the turn, tau in "
                             "[{:g}, {:g}], is biased low (D_headline says which estimate is the "
                             "value)",
                             name, tau[pl.a], tau[pl.b]));
        } else if (!(std::abs(pl.value) > 2 * pl.error)) {
            pl.flag = "too-short";
            warn(fmt::format("{}: the error is comparable to the value: the series is too short",
                             name));
        }
    } else if (sh.rising) {
        warn(fmt::format("{}: no plateau: the running integral is still rising at the longest "
                         "lag (tau = {:g}): raise --max-lag, or the run is too short for it",
                         name, tau.back()));
    } else if (!sh.significant) {
        warn(fmt::format("{}: no plateau: the running integral is not beyond 3 sigma of zero at "
                         "any lag (noise; a longer run or more replicas): reported as no value",
                         name));
    } else {
        warn(fmt::format("{}: no plateau found (no window where the running integral is flat "
                         "within its errors, and no turnover beyond them): reported as no value",
                         name));
    }
    pl.peak = sh.peak, pl.fell = sh.fall > 0;
    return pl;
}

// (c) In the plateau-problem regime: a model of the running integral with a fast and a slow
// rate. If the flux, projected on the dynamics orthogonal to X (the part whose integral is D),
// decorrelates exponentially at a rate g, and X relaxes linearly, the correlation of the full
// flux has two rates l_f + l_s = g, and D = C(0) / g (the Laplace transform of the projected
// correlation, divided by 1 + its coupling to X's relaxation, has its poles there: for Langevin
// particles in a harmonic well g is the friction). A constant c absorbs slower processes (hops
// between wells):
//   I(t) = A (e^{-l_s t} - e^{-l_f t}) + c (1 - e^{-l_f t}),   D = C(0+) / (l_f + l_s),
// with C(0+) = A (l_f - l_s) + c l_f the model's own start. Fitted by weighted least squares (A,
// c linear for given rates; the rates on a log grid, then refined by the simplex of GSL) to the
// running integral without its lag-0 term, over the first half, three quarters and all of the
// lags: the spread of those values is the model's own uncertainty and goes into the error.
// Lag 0 is left out because an integrator's velocities can sit off the curve the later lags
// follow: LAMMPS's velocity Verlet with fix langevin (the friction on the half-step velocity)
// gives C(0) = kT / m but C(t > 0) = kT / m (1 - g dt / 2) / (1 - g dt) (1 - g dt)^(t / dt), and
// C(0) / rate was then 5-10 % low at g dt = 0.1-0.2 (C(0+) / rate is right to O((g dt)^2)).
struct RateFit {
    double rate = nan; // l_f + l_s
    double fast = nan, slow = nan, chi2 = nan;
    double C0 = nan; // the model's own C(0) = A (l_f - l_s) + c l_f
    bool ok = false;
};

// The model's running integral as the data's is made: the trapezoid rule over the sampled
// correlation C(t) = A (l_f e^{-l_f t} - l_s e^{-l_s t}) + c l_f e^{-l_f t} (so a fast decay
// that falls by e or more per frame biases the model as it biases the data).
double rates_chi2(const std::vector<double>& I, const std::vector<double>& w,
                  const std::vector<double>& tau, std::size_t end, double ls, double lf,
                  std::vector<double>& f1, std::vector<double>& f2, double* C0 = nullptr) {
    f1.assign(end + 1, 0.0), f2.assign(end + 1, 0.0);
    // Lag 0 is left out (the data's integral comes without it): the first interval holds only
    // its upper end.
    double gA0 = 0, gc0 = 0;
    for (std::size_t t = 1; t <= end; ++t) {
        const double ef = lf * std::exp(-lf * tau[t]);
        const double gA = ef - ls * std::exp(-ls * tau[t]), gc = ef;
        const double h = 0.5 * (tau[t] - tau[t - 1]);
        f1[t] = f1[t - 1] + h * (gA0 + gA), f2[t] = f2[t - 1] + h * (gc0 + gc);
        gA0 = gA, gc0 = gc;
    }
    // Normal equations for (A, c).
    double s11 = 0, s12 = 0, s22 = 0, b1 = 0, b2 = 0;
    for (std::size_t t = 1; t <= end; ++t) {
        s11 += w[t] * f1[t] * f1[t], s12 += w[t] * f1[t] * f2[t], s22 += w[t] * f2[t] * f2[t];
        b1 += w[t] * f1[t] * I[t], b2 += w[t] * f2[t] * I[t];
    }
    const double det = s11 * s22 - s12 * s12;
    // A large finite value, never inf: GSL's simplex aborts on a non-finite one.
    if (!(std::abs(det) > 1e-300 * (s11 * s22))) return 1e300;
    const double A = (b1 * s22 - b2 * s12) / det, c = (s11 * b2 - s12 * b1) / det;
    if (C0) *C0 = A * (lf - ls) + c * lf;
    double chi2 = 0;
    for (std::size_t t = 1; t <= end; ++t) {
        const double m = A * f1[t] + c * f2[t];
        chi2 += w[t] * (I[t] - m) * (I[t] - m);
    }
    return std::isfinite(chi2) ? chi2 : 1e300;
}

RateFit fit_rates(const std::vector<double>& I, const std::vector<double>& sig,
                  const std::vector<double>& tau, std::size_t end) {
    RateFit f;
    if (end < 8) return f;
    std::vector<double> w(end + 1, 0.0);
    for (std::size_t t = 1; t <= end; ++t)
        w[t] = sig[t] > 0 ? 1 / (sig[t] * sig[t]) : 0;
    const double dt = tau[1], span = tau[end];
    // The grid: the slow rate from 0.1 / span to 10 / dt, the fast one above it to 10 / dt.
    double best = std::numeric_limits<double>::infinity(), bu = 0, bv = 0;
    std::vector<double> f1, f2;
    const int G = 32;
    const double lo = std::log(0.1 / span), hi = std::log(10 / dt);
    for (int i = 0; i < G; ++i)
        for (int j = i + 1; j < G; ++j) {
            const double u = lo + (hi - lo) * i / (G - 1), v = lo + (hi - lo) * j / (G - 1);
            const double c2 = rates_chi2(I, w, tau, end, std::exp(u), std::exp(v), f1, f2);
            if (c2 < best) best = c2, bu = u, bv = v;
        }
    if (!(best < 1e300)) return f;
    struct Ctx {
        const std::vector<double>*I, *w, *tau;
        std::size_t end;
        std::vector<double>*f1, *f2;
    } ctx{&I, &w, &tau, end, &f1, &f2};
    gsl_multimin_function F;
    F.n = 2;
    F.params = &ctx;
    F.f = [](const gsl_vector* x, void* p) {
        auto* c = static_cast<Ctx*>(p);
        const double u = gsl_vector_get(x, 0), v = gsl_vector_get(x, 1);
        if (!(v > u) || u < -50 || v > 50) return 1e300;
        return rates_chi2(*c->I, *c->w, *c->tau, c->end, std::exp(u), std::exp(v), *c->f1, *c->f2);
    };
    gsl_vector* x = gsl_vector_alloc(2);
    gsl_vector* step = gsl_vector_alloc(2);
    gsl_vector_set(x, 0, bu), gsl_vector_set(x, 1, bv);
    gsl_vector_set_all(step, 0.3);
    gsl_multimin_fminimizer* m =
        gsl_multimin_fminimizer_alloc(gsl_multimin_fminimizer_nmsimplex2, 2);
    gsl_multimin_fminimizer_set(m, &F, x, step);
    for (int it = 0; it < 300; ++it) {
        if (gsl_multimin_fminimizer_iterate(m)) break;
        if (gsl_multimin_test_size(gsl_multimin_fminimizer_size(m), 1e-7) == GSL_SUCCESS) break;
    }
    const double u = gsl_vector_get(m->x, 0), v = gsl_vector_get(m->x, 1);
    f.chi2 = m->fval;
    gsl_multimin_fminimizer_free(m);
    gsl_vector_free(x);
    gsl_vector_free(step);
    f.slow = std::exp(u), f.fast = std::exp(v);
    f.rate = f.fast + f.slow;
    rates_chi2(I, w, tau, end, f.slow, f.fast, f1, f2, &f.C0);
    f.ok = f.chi2 < 1e300;
    return f;
}

struct ModelEstimate {
    double value = nan, error = nan, fast = nan, slow = nan;
    bool ok = false;
    std::string why; // when not ok
};

// The model estimate from the mean running integral and its error band, with C(0), C(1), C(2)
// of the mean and, for the jackknife, the leave-one-out integrals and C(0)s (each integral's
// lag-0 term is taken out with its own C(0)).
ModelEstimate model_estimate(const std::vector<double>& I_in, const std::vector<double>& sig_in,
                             const std::vector<double>& tau, double C0_in,
                             const std::vector<std::vector<double>>& loo_I_in,
                             const std::vector<double>& loo_C0_in, double C1_in, double C2_in) {
    ModelEstimate e;
    const std::size_t L = I_in.size() - 1;
    // In units of C(0): the fit's weights 1 / sigma^2 and its sums of squares neither overflow
    // nor underflow for fluxes of extreme scale.
    if (!(C0_in > 0) || !std::isfinite(C0_in)) {
        e.why = "C(0) is not positive";
        return e;
    }
    const double u = C0_in, C0 = 1, C1 = C1_in / u, C2 = C2_in / u;
    auto scaled = [u](std::vector<double> v) {
        for (auto& x : v)
            x /= u;
        return v;
    };
    const std::vector<double> sig = scaled(sig_in);
    // The running integral without its lag-0 term.
    auto blind = [&](const std::vector<double>& J, double c0) {
        std::vector<double> out = scaled(J);
        for (std::size_t t = 1; t <= L; ++t)
            out[t] -= 0.5 * tau[1] * c0 / u;
        return out;
    };
    if (!(C1 >= std::exp(-2.0))) {
        e.why = fmt::format("the correlation falls to {:.2g} of C(0) within one frame: the fast "
                            "decay is not resolved by the sampling (at most e^-2)",
                            C1);
        return e;
    }
    const std::vector<double> Ib = blind(I_in, C0_in);
    std::vector<double> values;
    RateFit full;
    for (std::size_t end : {L / 2, (3 * L) / 4, L}) {
        RateFit f = fit_rates(Ib, sig, tau, end);
        if (!f.ok) continue;
        if (end == L) full = f;
        values.push_back(f.C0 / f.rate);
    }
    // The decay over the second frame, extrapolated to 0+: C(0+) / g if the start were one
    // exponential; where the two-rate fit bends its rates to slow processes it does not
    // describe, the two part, and the spread counts in the error.
    if (C1 > 0 && C2 > 0 && C2 < C1) values.push_back(C1 * C1 / C2 * tau[1] / std::log(C1 / C2));
    // And over the first frame from the measured C(0): exact for Langevin dynamics when the
    // frame resolves the decay (-C'(0+) / C(0) = g whatever the potential). A flux whose start
    // is flat (Hamiltonian, no white friction) puts this far from the fit: the model's premise
    // fails there, and the spread says so.
    if (C1 > 0 && C1 < C0) values.push_back(C0 * tau[1] / -std::log(C1 / C0));
    if (!full.ok || values.size() < 3) {
        e.why = "the two-rate model did not fit";
        return e;
    }
    e.fast = full.fast, e.slow = full.slow;
    if (!(full.fast > 2 * full.slow)) {
        e.why = "the fitted rates are not separated (fast < 2 x slow)";
        return e;
    }
    if (!(full.fast * tau[1] <= 2)) {
        e.why = fmt::format("the fitted fast rate falls by e^{:.2g} per frame, beyond what the "
                            "frames resolve (at most e^2)",
                            full.fast * tau[1]);
        return e;
    }
    if (!(full.C0 > 0)) {
        e.why = "the fit's own C(0+) is not positive";
        return e;
    }
    e.value = full.C0 / full.rate;
    const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
    // The whole range of the variants: the two-rate value may sit at either end of it.
    const double model_spread = *hi - *lo;
    double jk = nan;
    if (loo_I_in.size() >= 2) {
        std::vector<double> v;
        for (std::size_t p = 0; p < loo_I_in.size(); ++p) {
            RateFit f = fit_rates(blind(loo_I_in[p], loo_C0_in[p]), sig, tau, L);
            if (f.ok) v.push_back(f.C0 / f.rate);
        }
        if (v.size() >= 2) {
            const double n = static_cast<double>(v.size());
            const double m = std::accumulate(v.begin(), v.end(), 0.0) / n;
            double ss = 0;
            for (double x : v)
                ss += (x - m) * (x - m);
            jk = jackknife_ss(ss, n);
        }
    }
    e.value *= u;
    e.error = u * std::hypot(jk, model_spread);
    e.ok = std::isfinite(e.error) && std::isfinite(e.value);
    if (!e.ok) e.why = "no error bar (fewer than 2 independent series)";
    return e;
}

// (d) The same physics read from the start of the correlation. If the flux's friction is white
// at the frame scale (Langevin dynamics; the fast, exponential decay the two-rate model assumes)
// the correlation of the full flux starts as
//   ln C(t) = ln C(0+) - g t - w t^2 / 2 - g w t^3 / 6 + O(t^4),
// whatever the potential: g is the friction, w the mean curvature of the potential over the
// mass (for the two-rate model g = l_f + l_s, w = l_f l_s; for Langevin dynamics g = gamma,
// w = <U''> / m), and D = C(0+) / g exactly, with no slow decay to model. Fitted through frames
// 1 to 3 (lag 0 left out: an integrator's velocities at lag 0 can sit off the curve the later
// lags follow, as LAMMPS's velocity Verlet with fix langevin leaves them, by a factor
// (1 - g dt / 2) / (1 - g dt)). It applies when those frames resolve the decay (g <= 0.6 / frame)
// and the decay starts as a cusp (the linear term dominates the quadratic one over the three
// frames: a Hamiltonian flux starts flat), and when its premise holds: the force on X beyond the
// friction is X's own potential, so that w = <U''> / m = <Xdot^2> I, I the Fisher information of
// X's density (<U''> / kT = <(d ln P / dx)^2>). An atom of a liquid under a Langevin thermostat
// fails it: its neighbours curve the start (w of 340 for LJ at density 0.8442, kT = 1) where its
// spread-out density explains nearly none, and C(0+) / g is the bare kT / (m gamma) (0.10 at
// gamma = 10) where its caged D is 0.016. The start may curve up to 3 times what the density
// explains (a histogram's Fisher information is noisy, biased up by its noise). Its model
// dependence is the shift from the same fit without the cubic term.
struct ShortTime {
    double value = nan, error = nan, rate = nan;
    bool ok = false;
    std::string why;
};

// ln C at frames 1, 2, 3 (in units of the frame): a, g, w of the form above, with or without the
// cubic term c3 = -g w / 6. The quadratic through the three points moves linearly with c3 (g by
// -11 c3, w by +12 c3 from the plain quadratic's g0, w0), so c3 solves
//   132 c3^2 - (6 + 12 g0 - 11 w0) c3 - g0 w0 = 0,
// the root that goes to 0 with g0 w0. False if it has none.
bool short_time_fit(const double* y, bool cubic, double& a, double& g, double& w) {
    auto quadratic = [&](double c3) {
        const double z1 = y[0] - c3, z2 = y[1] - 8 * c3, z3 = y[2] - 27 * c3;
        const double p2 = 0.5 * (z1 - 2 * z2 + z3), p1 = z2 - z1 - 3 * p2, p0 = z1 - p1 - p2;
        a = p0, g = -p1, w = -2 * p2;
    };
    quadratic(0);
    if (!cubic) return std::isfinite(a);
    const double B = 6 + 12 * g - 11 * w, disc = B * B + 528 * g * w;
    if (!(B > 0) || !(disc >= 0)) return false;
    quadratic(-2 * g * w / (B + std::sqrt(disc)));
    return std::isfinite(a);
}

// How far (in joint sigmas) a plateau without a turnover may lie from the short-time estimate
// before the plateau problem is named. Low on purpose: a false alarm only makes the short-time
// estimate, right where its premise holds, the headline; a miss reports a biased plateau as ok
// (50 tau runs with a 1 kT barrier, gamma = 5 and 10: the headline's 2 sigma covered 92 and
// 84 % of them at a threshold of 3 sigma, 92 and 92 % at 2; bench/plateau_matrix.cpp).
constexpr double short_time_threshold() {
    return 2.0;
}

// From C(1..3) of the mean and of the leave-one-out correlations.
// The premise is judged against `curvature`, X's own (infinite: judged by the caller).
ShortTime short_time_estimate(const double* C, const std::vector<std::array<double, 3>>& loo,
                              double dt, double curvature) {
    ShortTime e;
    if (!(C[0] > C[1] && C[1] > C[2] && C[2] > 0)) {
        e.why = "the correlation's first three frames are not positive and falling";
        return e;
    }
    const double y[3] = {std::log(C[0]), std::log(C[1]), std::log(C[2])};
    double a, g, w, a2, g2, w2;
    if (!short_time_fit(y, true, a, g, w) || !short_time_fit(y, false, a2, g2, w2) || !(g > 0) ||
        !(g2 > 0)) {
        e.why = "the start of the correlation does not fit";
        return e;
    }
    if (!(g <= 0.6)) {
        e.why = fmt::format("the frames do not resolve the start of the decay (it falls by "
                            "e^{:.2f} per frame; at most e^0.6)",
                            g);
        return e;
    }
    if (!(g > 1.5 * std::abs(w))) {
        e.why = "the correlation does not start as a cusp (no white friction at the frame scale)";
        return e;
    }
    if (!(w / (dt * dt) <= 3 * curvature)) {
        e.why = fmt::format("the correlation's start curves more than X's own potential explains "
                            "(w = {:.3g} against {:.3g} from X's density, at most 3 times): "
                            "forces beyond it may act (a liquid's neighbours), and C(0+) / g "
                            "would then be the bare friction's",
                            w / (dt * dt), curvature);
        return e;
    }
    e.rate = g / dt;
    e.value = std::exp(a) * dt / g;
    const double model = std::abs(e.value - std::exp(a2) * dt / g2);
    std::vector<double> v;
    for (const auto& c : loo) {
        if (!(c[0] > 0 && c[1] > 0 && c[2] > 0)) continue;
        const double yl[3] = {std::log(c[0]), std::log(c[1]), std::log(c[2])};
        double al, gl, wl;
        if (short_time_fit(yl, true, al, gl, wl) && gl > 0) v.push_back(std::exp(al) * dt / gl);
    }
    if (v.size() < 2) {
        e.why = "no error bar (fewer than 2 independent series)";
        return e;
    }
    // Relative to the value: squares of the values of a flux of extreme scale overflow.
    const double n = static_cast<double>(v.size());
    double m = 0, ss = 0;
    for (double x : v)
        m += x / e.value / n;
    for (double x : v)
        ss += (x / e.value - m) * (x / e.value - m);
    e.error = std::hypot(e.value * jackknife_ss(ss, n), model);
    e.ok = std::isfinite(e.value) && std::isfinite(e.error);
    if (!e.ok) e.why = "no finite value";
    return e;
}

// Per component of X: the curvature w = <U''> / m the start of its rate's correlation has if the
// only force on X beyond the friction is X's own potential U: <Xdot^2> times the Fisher
// information of X's density, <(d ln P / dx)^2>, from a 64-bin histogram over X's range (central
// differences, the end bins left out). 0 without X or its rate.
std::vector<double> own_curvature(const mapping::Series& s, const GreenKuboOptions& o) {
    std::vector<double> out(s.dim, 0.0);
    const std::size_t d = s.dim, n = s.frames * s.replicas;
    if (o.use_x_as_flux || n < 2 || s.x.size() < n * d || s.xdot.size() < n * d) return out;
    constexpr std::size_t B = 64;
    for (std::size_t c = 0; c < d; ++c) {
        double lo = s.x[c], hi = s.x[c], m = 0, m2 = 0;
        for (std::size_t k = 0; k < n; ++k) {
            lo = std::min(lo, s.x[k * d + c]), hi = std::max(hi, s.x[k * d + c]);
            m += s.xdot[k * d + c];
        }
        m /= static_cast<double>(n);
        for (std::size_t k = 0; k < n; ++k)
            m2 += (s.xdot[k * d + c] - m) * (s.xdot[k * d + c] - m);
        if (!(hi > lo) || !std::isfinite(hi - lo)) continue;
        const double width = (hi - lo) / static_cast<double>(B);
        std::vector<double> count(B, 0.0);
        for (std::size_t k = 0; k < n; ++k) {
            const double at = (s.x[k * d + c] - lo) / width;
            if (at >= 0) count[std::min(B - 1, static_cast<std::size_t>(at))] += 1; // NaN: no
        }
        double info = 0;
        for (std::size_t b = 1; b + 1 < B; ++b)
            if (count[b] > 0) {
                const double diff = count[b + 1] - count[b - 1];
                info += diff * diff / (4 * count[b]);
            }
        info /= static_cast<double>(n) * width * width;
        out[c] = m2 / static_cast<double>(n) * info;
    }
    return out;
}

// Per component of X: is X confined at these lags, i.e. has its mean squared displacement at
// the longest lag reached its variance (half the plateau 2 Var a bounded variable's MSD reaches)?
// Positions of a liquid's atoms, unwrapped, are not; a position in a well is. Fluxes given as
// table columns have no X: not confined.
} // namespace

namespace detail {

// The sums this needs, gathered over frames that come in chunks: per component the sums of
// x - x0 and its square, and of the squared displacements over L frames (a ring of the last L
// frames of X).
class ConfinementSums {
  public:
    ConfinementSums(std::size_t R, std::size_t d, std::size_t L)
        : R_(R), d_(d), L_(L), x0_(d, 0.0), s1_(d, 0.0), s2_(d, 0.0), msd_(d, 0.0) {}
    void add(const double* x, std::size_t frames) {
        const std::size_t w = R_ * d_;
        // The ring only once X comes: a flux without its X (velocities alone) needs none.
        if (ring_.empty() && frames > 0) ring_.resize(L_ * w);
        for (std::size_t f = 0; f < frames; ++f, ++n_) {
            const double* y = x + f * w;
            if (n_ == 0)
                for (std::size_t k = 0; k < w; ++k)
                    x0_[k % d_] += y[k] / static_cast<double>(R_);
            double* old = ring_.data() + (n_ % L_) * w;
            for (std::size_t k = 0; k < w; ++k) {
                const double u = y[k] - x0_[k % d_];
                s1_[k % d_] += u, s2_[k % d_] += u * u;
                if (n_ >= L_) msd_[k % d_] += (y[k] - old[k]) * (y[k] - old[k]);
                old[k] = y[k];
            }
        }
    }
    std::vector<bool> confined() const {
        std::vector<bool> out(d_, false);
        if (n_ <= L_) return out;
        const double n = static_cast<double>(n_ * R_), m = static_cast<double>((n_ - L_) * R_);
        for (std::size_t c = 0; c < d_; ++c) {
            const double mean = s1_[c] / n, var = s2_[c] / n - mean * mean;
            out[c] = var > 0 && msd_[c] / m > var;
        }
        return out;
    }

  private:
    std::size_t R_, d_, L_, n_ = 0;
    std::vector<double> ring_, x0_, s1_, s2_, msd_;
};

} // namespace detail

namespace {

std::vector<bool> confinement(const mapping::Series& s, const GreenKuboOptions& o, std::size_t L) {
    std::vector<bool> out(s.dim, false);
    if (o.use_x_as_flux || s.x.empty() || s.frames <= L) return out;
    const std::size_t R = s.replicas, d = s.dim;
    for (std::size_t c = 0; c < d; ++c) {
        double mean = 0, var = 0, msd = 0;
        const double n = static_cast<double>(s.frames * R);
        for (std::size_t k = 0; k < s.frames * R; ++k)
            mean += s.x[k * d + c] / n;
        for (std::size_t k = 0; k < s.frames * R; ++k)
            var += (s.x[k * d + c] - mean) * (s.x[k * d + c] - mean) / n;
        const double m = static_cast<double>((s.frames - L) * R);
        for (std::size_t t = 0; t + L < s.frames; ++t)
            for (std::size_t r = 0; r < R; ++r) {
                const double dx = s.at(t + L, r, c) - s.at(t, r, c);
                msd += dx * dx / m;
            }
        out[c] = var > 0 && msd > var;
    }
    return out;
}

// The warning for errors that rest on few independent pieces: a standard deviation from P
// values is itself uncertain by about 1 / sqrt(2 (P - 1)).
std::string few_pieces(std::size_t P) {
    return fmt::format("the errors rest on only {} independent series (replicas or time blocks): "
                       "they are themselves uncertain by about {:.0f} % (flag few-error-blocks; "
                       "8 or more are needed for error bars to trust: a shorter --max-lag leaves "
                       "more time blocks)",
                       P, 100 / std::sqrt(2.0 * static_cast<double>(P - 1)));
}

std::string element_name(const mapping::Series& s, std::size_t i, std::size_t j) {
    return s.dim == 1 ? "D" : fmt::format("D_{}{}", s.components[i], s.components[j]);
}

// Symmetric and antisymmetric parts, eigenvalues of the symmetric part (the smallest with a
// jackknife error over the parts), and the degeneracy for named invariants (docs/physics.md §6).
// The tensor of each part is its running integral averaged over the plateau window of the trace.
void tensor_properties(const mapping::Series& s, const std::vector<std::vector<double>>& I,
                       const std::vector<double>& tau, const GreenKuboOptions& o,
                       results::Result& r) {
    const std::size_t d = s.dim, dd = d * d, P = I.size(), L = tau.size() - 1;
    if (P < 2) return;
    auto spread = [P](const std::vector<double>& v, double& mean) {
        mean = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(P);
        double ss = 0;
        for (double x : v)
            ss += (x - mean) * (x - mean);
        return block_mean_error(ss, static_cast<double>(P));
    };
    std::vector<double> tr(L + 1), tr_err(L + 1);
    for (std::size_t t = 0; t <= L; ++t) {
        std::vector<double> v(P);
        for (std::size_t p = 0; p < P; ++p)
            for (std::size_t i = 0; i < d; ++i)
                v[p] += o.prefactor * I[p][t * dd + i * d + i];
        tr_err[t] = spread(v, tr[t]);
    }
    Plateau pl = diagnose(tr, tr_err, tau, "trace", nullptr, false, P, o.long_time);
    if (pl.flag == "no-plateau") {
        r.info.emplace_back("tensor", "not analysed: the trace of the running integral has no "
                                      "plateau, so there is no common window");
        return;
    }
    r.scalars.emplace_back("trace_plateau", pl.value);
    r.scalars.emplace_back("trace_plateau_error", pl.error);
    r.scalars.emplace_back("tensor_window_start", tau[pl.a]);
    r.scalars.emplace_back("tensor_window_end", tau[pl.b]);
    r.info.emplace_back("tensor_flag", pl.flag);
    if (pl.flag == "plateau-problem")
        r.warnings.push_back(fmt::format(
            "the tensor's parts and eigenvalues (sym_, anti_, eigenvalue_) are read at the trace's "
            "window, tau in [{:g}, {:g}], where the plateau problem biases them low: the "
            "elements' headlines (D_ij_value) are the estimates",
            tau[pl.a], tau[pl.b]));
    // Per part: the tensor averaged over the window.
    std::vector<Eigen::MatrixXd> Dp(
        P, Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(d), static_cast<Eigen::Index>(d)));
    for (std::size_t p = 0; p < P; ++p) {
        for (std::size_t t = pl.a; t <= pl.b; ++t)
            for (std::size_t i = 0; i < d; ++i)
                for (std::size_t j = 0; j < d; ++j)
                    Dp[p](static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) +=
                        o.prefactor * I[p][t * dd + i * d + j];
        Dp[p] /= static_cast<double>(pl.b - pl.a + 1);
    }
    Eigen::MatrixXd mean =
        Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(d), static_cast<Eigen::Index>(d));
    for (const auto& m : Dp)
        mean += m / static_cast<double>(P);
    auto comp = [&](std::size_t i) { return s.components[i]; };
    for (std::size_t i = 0; i < d; ++i)
        for (std::size_t j = i; j < d; ++j) {
            auto ii = static_cast<Eigen::Index>(i), jj = static_cast<Eigen::Index>(j);
            std::vector<double> sym(P), anti(P);
            for (std::size_t p = 0; p < P; ++p)
                sym[p] = 0.5 * (Dp[p](ii, jj) + Dp[p](jj, ii)),
                anti[p] = 0.5 * (Dp[p](ii, jj) - Dp[p](jj, ii));
            double ms, ma;
            double es = spread(sym, ms), ea = spread(anti, ma);
            r.scalars.emplace_back(fmt::format("sym_{}{}", comp(i), comp(j)), ms);
            r.scalars.emplace_back(fmt::format("sym_{}{}_error", comp(i), comp(j)), es);
            if (i != j) {
                r.scalars.emplace_back(fmt::format("anti_{}{}", comp(i), comp(j)), ma);
                r.scalars.emplace_back(fmt::format("anti_{}{}_error", comp(i), comp(j)), ea);
            }
        }
    auto eig = [](const Eigen::MatrixXd& m) {
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (m + m.transpose()),
                                                          Eigen::EigenvaluesOnly);
        return Eigen::VectorXd(es.eigenvalues()); // ascending
    };
    Eigen::VectorXd lam = eig(mean);
    for (std::size_t k = 0; k < d; ++k)
        r.scalars.emplace_back(fmt::format("eigenvalue_{}", k + 1),
                               lam[static_cast<Eigen::Index>(k)]);
    // Jackknife: leave one part out.
    std::vector<double> loo(P);
    for (std::size_t p = 0; p < P; ++p)
        loo[p] = eig((mean * static_cast<double>(P) - Dp[p]) / static_cast<double>(P - 1))[0];
    double lm = std::accumulate(loo.begin(), loo.end(), 0.0) / static_cast<double>(P), ss = 0;
    for (double v : loo)
        ss += (v - lm) * (v - lm);
    const double lam_err = jackknife_ss(ss, static_cast<double>(P));
    r.scalars.emplace_back("eigenvalue_min_error", lam_err);
    if (lam[0] >= 0)
        r.info.emplace_back("positive_semidefinite", "yes");
    else if (lam[0] >= -2 * lam_err)
        r.info.emplace_back("positive_semidefinite",
                            fmt::format("yes within errors (smallest eigenvalue {:.3g} +- {:.2g})",
                                        lam[0], lam_err));
    else {
        r.info.emplace_back("positive_semidefinite", "no");
        r.warnings.push_back(fmt::format(
            "the symmetric part is not positive semidefinite: its smallest eigenvalue {:.3g} is "
            "{:.1f} sigma below zero (too short a run, or a flux that is not Ẋ)",
            lam[0], -lam[0] / lam_err));
    }
    // Degeneracy M g = 0 for each named invariant's gradient g.
    for (std::size_t k = 0; k < o.invariants.size(); ++k) {
        const auto& g = o.invariants[k];
        if (g.size() != d)
            throw InputError(fmt::format("invariant {}: its gradient needs {} numbers, not {}",
                                         k + 1, d, g.size()));
        Eigen::Map<const Eigen::VectorXd> gv(g.data(), static_cast<Eigen::Index>(d));
        double chi2 = 0, norm = 0;
        for (std::size_t i = 0; i < d; ++i) {
            std::vector<double> v(P);
            for (std::size_t p = 0; p < P; ++p)
                v[p] = Dp[p].row(static_cast<Eigen::Index>(i)).dot(gv);
            double m;
            double e = spread(v, m);
            chi2 += e > 0 ? (m / e) * (m / e) : 0;
            norm += m * m;
        }
        const double rel = std::sqrt(norm) / (mean.norm() * gv.norm());
        r.scalars.emplace_back(fmt::format("invariant_{}_chi2", k + 1), chi2);
        r.scalars.emplace_back(fmt::format("invariant_{}_relative", k + 1), rel);
        const bool ok =
            chi2 <= static_cast<double>(d) + 4 * std::sqrt(2.0 * static_cast<double>(d));
        r.info.emplace_back(fmt::format("invariant_{}", k + 1),
                            ok ? "degenerate within errors (M g = 0)"
                               : "NOT degenerate: M g differs from 0 beyond errors");
        if (!ok)
            r.warnings.push_back(fmt::format(
                "invariant {}: M g = 0 fails (chi2 = {:.1f} for {} components, |M g| / (|M| |g|) "
                "= {:.2g})",
                k + 1, chi2, d, rel));
    }
}

// The invariants' degeneracy needs a tensor.
void check_invariants(const mapping::Series& s, const GreenKuboOptions& options) {
    if (!options.invariants.empty() && s.dim < 2)
        throw InputError(fmt::format(
            "{}: an invariant's degeneracy D g = 0 needs a tensor, and X has one component per "
            "replica ({} replicas{}): give a variable of several components",
            s.name, s.replicas,
            s.name.find("cell") != std::string::npos
                ? "; the cells of a field are replicas, not components"
                : ""));
}

// The running integrals, their errors, plateaus, spectral and model estimates and flags, from
// the parts' sums.
results::Result conclude(const mapping::Series& s, const GreenKuboOptions& options,
                         const Prepared& pr, PartSums sums, const std::vector<bool>& confined) {
    GreenKuboOptions o = options;
    o.prefactor *= pr.flux_scale * pr.flux_scale;
    const std::size_t d = pr.d, L = pr.L, P = pr.count(), dd = d * d;
    const double dt = pr.dt;
    const bool einstein = o.route == GreenKuboOptions::Route::einstein;
    // Named references, not a structured binding: lambdas below capture them (clang rejects
    // capturing a structured binding before C++20).
    auto& I = sums.I;
    auto& C0part = sums.C0;
    auto& Cmean = sums.Cmean;
    auto& Iall = sums.Iall;
    auto& pgram = sums.pgram;
    auto& pg_sq = sums.pg_sq;
    const std::size_t npg = sums.npg;
    const bool exact_flux = !einstein && (o.use_x_as_flux || pr.flux.rfind("exact", 0) == 0);
    const std::vector<double> curvature =
        o.short_time ? own_curvature(s, o) : std::vector<double>(s.dim, 0.0);
    // The averaged periodogram's noise: var(P_k) = S_k^2 / M_eff, with M_eff measured from the
    // spread of the parts over the lower half of the frequencies (one part: M = 1, a single
    // periodogram).
    std::vector<double> effective_periodograms(d, 1.0);
    for (std::size_t c = 0; c < d; ++c) {
        double rel = 0;
        std::size_t used = 0;
        for (std::size_t k = 1; k < pgram[c].size() / 2; ++k) {
            double m = pgram[c][k] / static_cast<double>(P);
            if (!(m > 0) || P < 2) continue;
            double var = (pg_sq[c][k] / static_cast<double>(P) - m * m) * static_cast<double>(P) /
                         static_cast<double>(P - 1);
            rel += var / (m * m), ++used;
        }
        if (used && rel > 0)
            effective_periodograms[c] = static_cast<double>(P) / (rel / static_cast<double>(used));
        for (auto& v : pgram[c])
            v /= static_cast<double>(P);
    }

    results::Result r;
    r.kind = "green-kubo";
    r.variable = s.name;
    auto& tau = r.add_column("tau");
    for (std::size_t t = 0; t <= L; ++t)
        tau.push_back(static_cast<double>(t) * dt);
    // The lags of a window the user gave: at least two, inside the running integral.
    std::pair<std::size_t, std::size_t> window_lags{0, 0};
    if (std::isfinite(o.window_start) || std::isfinite(o.window_end)) {
        const double a = o.window_start, b = o.window_end;
        if (!(std::isfinite(a) && std::isfinite(b) && a >= 0 && b > a))
            throw InputError(fmt::format("{} {}:{}: give START:END in units of tau with "
                                         "0 <= START < END",
                                         o.window_source, a, b));
        if (b > tau.back() * (1 + 1e-12))
            throw InputError(fmt::format("{} {}:{}: the running integral reaches tau = {:g} "
                                         "(raise the maximum lag)",
                                         o.window_source, a, b, tau.back()));
        window_lags.first = static_cast<std::size_t>(std::ceil(a / dt - 1e-9));
        window_lags.second = std::min(L, static_cast<std::size_t>(std::floor(b / dt + 1e-9)));
        if (window_lags.second < window_lags.first + 1)
            throw InputError(fmt::format("{} {}:{}: holds fewer than two lags (the lags "
                                         "are {:g} apart)",
                                         o.window_source, a, b, dt));
        r.info.emplace_back("window", fmt::format("given by the user: tau in [{:g}, {:g}]",
                                                  tau[window_lags.first], tau[window_lags.second]));
    }
    for (std::size_t i = 0; i < d; ++i)
        for (std::size_t j = 0; j < d; ++j) {
            const std::size_t q = i * d + j;
            const std::string name = element_name(s, i, j);
            std::vector<double> mean(L + 1, 0.0), err(L + 1, 0.0), corr(L + 1);
            for (std::size_t t = 0; t <= L; ++t) {
                // Two passes: the spread is a small difference of values near the mean.
                double m = 0, m2 = 0;
                for (std::size_t p = 0; p < P; ++p)
                    m += I[p][t * dd + q];
                m /= static_cast<double>(P);
                for (std::size_t p = 0; p < P; ++p)
                    m2 += (I[p][t * dd + q] - m) * (I[p][t * dd + q] - m);
                const double var = P > 1 ? m2 / static_cast<double>(P - 1) : nan;
                mean[t] = o.prefactor * (Iall.empty() ? m : Iall[t * dd + q]);
                err[t] = o.prefactor * std::sqrt(var / static_cast<double>(P));
                corr[t] = o.prefactor * Cmean[t * dd + q];
            }
            r.add_column(d == 1 ? "C" : "C_" + name.substr(2), corr);
            r.add_column(name, mean);
            r.add_column(name + "_error", err);
            if (einstein && i == j) {
                // The mean squared displacement the correlation implies, MSD(m dt) =
                // dt^2 [m C(0) + 2 sum_{0<t<m} (m - t) C(t)], and its plain Einstein ratio
                // MSD / (2 tau), which converges only as 1/tau.
                std::vector<double> msd(L + 1, 0.0), ratio(L + 1, nan);
                for (std::size_t m = 1; m <= L; ++m) {
                    double v = static_cast<double>(m) * corr[0];
                    for (std::size_t t = 1; t < m; ++t)
                        v += 2 * static_cast<double>(m - t) * corr[t];
                    msd[m] = dt * dt * v / options.prefactor; // corr: the flux's own, unscaled
                    ratio[m] = options.prefactor * msd[m] / (2 * tau[m]);
                }
                r.add_column(d == 1 ? "MSD" : "MSD_" + name.substr(2), msd);
                r.add_column(d == 1 ? "D_msd_ratio" : name + "_msd_ratio", ratio);
            }
            // The trapezoid rule needs the correlation resolved: it must not lose half its value
            // within one sampling interval (the Einstein route has no such bias).
            if (!einstein && i == j && L >= 1 && corr[0] > 0 && corr[1] < 0.5 * corr[0])
                r.warnings.push_back(fmt::format(
                    "{}: the correlation falls to {:.2f} of its start within one frame: "
                    "the sampling is too coarse to resolve it and the integral is biased "
                    "(sample the flux more often, or use the Einstein route from positions)",
                    name, corr[1] / corr[0]));
            Plateau pl = diagnose(mean, err, tau, name, &r.warnings, confined[i] || confined[j], P,
                                  o.long_time);
            const bool user_window = std::isfinite(o.window_start);
            if (user_window) {
                // The user's window: its mean and mean sigma, as for a found plateau. The
                // diagnosis still names a plateau problem.
                pl.a = window_lags.first, pl.b = window_lags.second;
                double sum = 0, sum_sig = 0;
                for (std::size_t t = pl.a; t <= pl.b; ++t)
                    sum += mean[t], sum_sig += err[t];
                const double count = static_cast<double>(pl.b - pl.a + 1);
                pl.value = sum / count, pl.error = sum_sig / count;
                pl.tolerance = nan;
                if (pl.flag != "plateau-problem") pl.flag = "user-window";
            }
            const bool none = pl.flag == "no-plateau";
            const std::size_t plateau_at = r.scalars.size();
            r.scalars.emplace_back(name + "_plateau", none ? nan : pl.value);
            r.scalars.emplace_back(name + "_plateau_error", none ? nan : pl.error);
            r.scalars.emplace_back(name + "_window_start", none ? nan : tau[pl.a]);
            r.scalars.emplace_back(name + "_window_end", none ? nan : tau[pl.b]);
            r.scalars.emplace_back(name + "_window_tolerance", none ? nan : pl.tolerance);
            std::string flag = pl.flag;
            if (i == j && npg > 0) {
                double dw = 2 * std::numbers::pi / (static_cast<double>(npg) * dt);
                Spectral sp = spectral_zero(pgram[i], dw, effective_periodograms[i]);
                double v = sp.ok ? o.prefactor * sp.value : nan,
                       e = sp.ok ? o.prefactor * sp.error : nan;
                r.scalars.emplace_back(name + "_spectral", v);
                r.scalars.emplace_back(name + "_spectral_error", e);
                r.scalars.emplace_back(name + "_spectral_cutoff",
                                       sp.ok ? static_cast<double>(sp.cutoff) * dw : nan);
                // Under the plateau problem the zero frequency holds the long-time level (none
                // for a bounded X): that it differs from the plateau is expected, not news.
                if (sp.ok && !none && pl.flag != "plateau-problem" &&
                    std::abs(v - pl.value) > 3 * std::hypot(e, pl.error)) {
                    r.warnings.push_back(fmt::format(
                        "{}: the statistical plateau ({:.4g} +- {:.2g}) and the spectral "
                        "estimate ({:.4g} +- {:.2g}) disagree",
                        name, pl.value, pl.error, v, e));
                    if (flag == "ok") flag = "methods-disagree";
                }
            }
            // The headline: the plateau, or in the plateau-problem regime (the plateau is
            // biased low there) the short-time estimate where the start of the correlation
            // resolves a white friction, else the two-rate model when it fits and its rates are
            // resolved.
            double value = none ? nan : pl.value, value_error = none ? nan : pl.error;
            std::string headline = none          ? "none (no plateau)"
                                   : user_window ? "the window given (--window)"
                                                 : "plateau";
            // Delete-a-group jackknife inputs over at most 32 groups of parts (each refit of
            // the model costs a grid of rates): the leave-out running integrals and C(0)s.
            std::vector<std::vector<double>> loo_I;
            std::vector<double> loo_C0;
            auto jackknife_inputs = [&] {
                const std::size_t G = std::min<std::size_t>(P, 32);
                for (std::size_t g = 0; g < G && P >= 2; ++g) {
                    const std::size_t first = g * P / G, last = (g + 1) * P / G;
                    std::vector<double> v(L + 1);
                    for (std::size_t t = 0; t <= L; ++t) {
                        double out = 0;
                        for (std::size_t p = first; p < last; ++p)
                            out += o.prefactor * I[p][t * dd + q];
                        v[t] = (static_cast<double>(P) * mean[t] - out) /
                               static_cast<double>(P - (last - first));
                    }
                    double out0 = 0;
                    for (std::size_t p = first; p < last; ++p)
                        out0 += o.prefactor * C0part[p][q];
                    loo_I.push_back(std::move(v));
                    loo_C0.push_back((static_cast<double>(P) * corr[0] - out0) /
                                     static_cast<double>(P - (last - first)));
                }
            };
            // The start of the correlation, where the flux is exact (finite differences of X
            // smear it over a frame): the leave-one-out C(1..3) from their integrals.
            auto short_time = [&] {
                ShortTime st;
                st.why = !exact_flux           ? "the flux is not exact (finite differences of X)"
                         : !o.short_time       ? "not for the self-diffusion preset"
                         : !(curvature[i] > 0) ? "no X to judge its premise by"
                                               : "fewer than 4 lags";
                if (exact_flux && o.short_time && curvature[i] > 0 && L >= 3) {
                    std::vector<std::array<double, 3>> loo_C;
                    for (std::size_t g = 0; g < loo_I.size(); ++g) {
                        double prev = loo_C0[g];
                        std::array<double, 3> c{};
                        for (std::size_t t = 1; t <= 3; ++t)
                            prev = c[t - 1] = 2 * (loo_I[g][t] - loo_I[g][t - 1]) / dt - prev;
                        loo_C.push_back(c);
                    }
                    st = short_time_estimate(&corr[1], loo_C, dt, curvature[i]);
                }
                r.scalars.emplace_back(name + "_short_time", st.ok ? st.value : nan);
                r.scalars.emplace_back(name + "_short_time_error", st.ok ? st.error : nan);
                r.scalars.emplace_back(name + "_short_time_rate", st.ok ? st.rate : nan);
                return st;
            };
            // An X whose running integral shows no turnover beyond its errors (a short run, a
            // low barrier) may still be under the plateau problem: where the short-time
            // estimate's premise holds, a plateau beyond its joint error from it is the biased
            // plateau, and the run is flagged so (the short-time estimate is then the headline).
            std::optional<ShortTime> checked;
            // The same where the integral fell from its peak beyond its errors and levelled off
            // with no flat window before the fall (no-plateau: a liquid's backscattering has that
            // shape too, but no short-time estimate, its premise failing): against the peak.
            const bool fell_only = none && pl.fell && !o.long_time;
            if (i == j && (!none || fell_only) && !user_window && pl.flag != "plateau-problem" &&
                exact_flux && o.short_time) {
                jackknife_inputs();
                checked = short_time();
                const double k = short_time_threshold();
                const double v = fell_only ? mean[pl.peak] : pl.value,
                             e = fell_only ? err[pl.peak] : pl.error;
                if (checked->ok &&
                    std::abs(checked->value - v) > k * std::hypot(checked->error, e)) {
                    r.warnings.push_back(
                        fell_only
                            ? fmt::format("{}: the running integral falls from its peak ({:.4g} "
                                          "+- {:.2g}) and levels off, and the short-time estimate "
                                          "({:.4g} +- {:.2g}) is far from the peak: X relaxes in "
                                          "its own potential, and the fall is the plateau "
                                          "problem's",
                                          name, v, e, checked->value, checked->error)
                            : fmt::format("{}: the running integral shows no turnover beyond its "
                                          "errors, but its plateau ({:.4g} +- {:.2g}) and the "
                                          "short-time estimate ({:.4g} +- {:.2g}) disagree: a "
                                          "plateau so far from it is the plateau problem's (a "
                                          "longer run would show the turnover)",
                                          name, v, e, checked->value, checked->error));
                    if (fell_only) {
                        pl.value = v, pl.error = e, pl.a = pl.b = pl.peak;
                        pl.tolerance = nan;
                        r.scalars[plateau_at].second = v;
                        r.scalars[plateau_at + 1].second = e;
                        r.scalars[plateau_at + 2].second = tau[pl.peak];
                        r.scalars[plateau_at + 3].second = tau[pl.peak];
                    }
                    pl.flag = flag = "plateau-problem";
                }
            }
            if (i == j && pl.flag == "plateau-problem" && !user_window) {
                if (!checked) jackknife_inputs();
                ModelEstimate me = model_estimate(mean, err, tau, corr[0], loo_I, loo_C0, corr[1],
                                                  L >= 2 ? corr[2] : nan);
                r.scalars.emplace_back(name + "_model", me.ok ? me.value : nan);
                r.scalars.emplace_back(name + "_model_error", me.ok ? me.error : nan);
                r.scalars.emplace_back(name + "_fast_rate", me.fast);
                r.scalars.emplace_back(name + "_slow_rate", me.slow);
                const ShortTime st = checked ? *checked : short_time();
                if (st.ok) {
                    value = st.value, value_error = st.error;
                    headline = "short-time (plateau problem: C(0+) / g from the correlation's "
                               "first three frames, g its initial decay rate, for Langevin "
                               "dynamics of X in its own potential; the plateau is biased low)";
                    if (me.ok && std::abs(st.value - me.value) > 3 * std::hypot(st.error, me.error))
                        r.warnings.push_back(fmt::format(
                            "{}: the short-time estimate ({:.4g} +- {:.2g}) and the two-rate "
                            "model ({:.4g} +- {:.2g}) disagree: the friction may not be white "
                            "at the frame scale, or X may not relax as one rate",
                            name, st.value, st.error, me.value, me.error));
                } else if (me.ok) {
                    value = me.value, value_error = me.error;
                    headline = "model (plateau problem: C(0+) / (fast + slow rate) of the "
                               "running integral's two-rate fit; the plateau is biased low; no "
                               "short-time estimate: " +
                               st.why + ")";
                } else {
                    headline = "plateau (biased low; the two-rate model was not used: " + me.why +
                               "; no short-time estimate: " + st.why + ")";
                }
            }
            r.scalars.emplace_back(name + "_value", value);
            r.scalars.emplace_back(name + "_value_error", value_error);
            r.info.emplace_back(name + "_headline", headline);
            if (flag == "ok" && P < 8) flag = "few-error-blocks";
            r.info.emplace_back(name + "_flag", flag);
        }
    if (d > 1) tensor_properties(s, I, tau, o, r);
    r.scalars.emplace_back("dt", dt);
    r.scalars.emplace_back("series_for_errors", static_cast<double>(P));
    r.info.emplace_back("route", einstein ? "einstein" : "green-kubo");
    r.info.emplace_back(
        "errors", pr.by_replica
                      ? fmt::format("spread of {} replicas", pr.R)
                      : fmt::format("spread of {} time blocks of the average over {} replica{}", P,
                                    pr.R, pr.R == 1 ? "" : "s"));
    r.info.emplace_back("flux", pr.flux);
    std::vector<std::string> bounded;
    for (std::size_t c = 0; c < d; ++c)
        if (confined[c]) bounded.push_back(s.components.size() == d ? s.components[c] : "X");
    if (!bounded.empty())
        r.info.emplace_back("confined",
                            fmt::format("{}: the mean squared displacement over the longest lag "
                                        "exceeds the variance (X bounded at these lags: a fall of "
                                        "the running integral after its peak is the plateau "
                                        "problem)",
                                        fmt::join(bounded, ", ")));
    if (!s.dt) r.warnings.push_back("the series has no time step: times are in frames");
    for (const auto& n : pr.notes)
        r.warnings.push_back(n);
    if (P < 2)
        r.warnings.push_back("fewer than 2 independent series: no error bars");
    else if (P < 8)
        r.warnings.push_back(few_pieces(P));
    return r;
}

} // namespace

results::Result green_kubo(const mapping::Series& s, const GreenKuboOptions& options) {
    check_invariants(s, options);
    const Prepared pr = prepare(s, options);
    return conclude(s, options, pr, pr.by_replica ? replica_sums(pr) : block_sums(pr),
                    confinement(s, options, pr.L));
}

namespace {

// The blocks of rank k of K: [B k / K, B (k + 1) / K); the last also takes the frames after the
// last block.
struct RankPart {
    std::size_t first, count, pre, begin, end;
    bool rest;
};
RankPart rank_part(const detail::Prepared& plan, const Ranks* ranks) {
    const std::size_t B = plan.parts.size(), n = plan.parts.front().length;
    const std::size_t k = ranks ? ranks->rank : 0, K = ranks ? ranks->size : 1;
    RankPart r;
    r.first = B * k / K, r.count = B * (k + 1) / K - r.first, r.rest = k + 1 == K;
    r.begin = r.first * n;
    r.end = r.rest ? plan.T : (r.first + r.count) * n;
    r.pre = std::min(plan.L, r.begin);
    return r;
}

} // namespace

GreenKuboStream::GreenKuboStream(const mapping::Series& header, std::size_t frames,
                                 const GreenKuboOptions& options, const Ranks* ranks)
    : plan_(std::make_unique<detail::Prepared>()), options_(options), ranks_(ranks),
      einstein_(options.route == GreenKuboOptions::Route::einstein) {
    if (!applies(header, options))
        throw std::logic_error("GreenKuboStream: the errors come from replicas: use green_kubo on "
                               "the whole series");
    if (ranks && ranks->parallel() && einstein_)
        throw std::logic_error("GreenKuboStream: the Einstein route runs on one rank");
    check_invariants(header, options);
    plan_->d = header.dim, plan_->R = header.replicas;
    // The Einstein route's flux is the rate of X over each interval: one frame fewer.
    plan_->T = einstein_ && frames > 0 ? frames - 1 : frames;
    plan_parts(*plan_, options);
    const RankPart part = rank_part(*plan_, ranks);
    pre_ = part.pre;
    sums_ = std::make_unique<detail::TimeBlockSums>(
        plan_->T, plan_->R, plan_->d, plan_->L, plan_->parts.size(), plan_->parts.front().length,
        part.first, part.count, part.rest, part.pre);
    if (!options.use_x_as_flux)
        confinement_ = std::make_unique<detail::ConfinementSums>(plan_->R, plan_->d, plan_->L);
}

GreenKuboStream::~GreenKuboStream() = default;

std::pair<std::size_t, std::size_t> GreenKuboStream::frames_to_read(std::size_t frames,
                                                                    const GreenKuboOptions& options,
                                                                    const Ranks& ranks) {
    detail::Prepared plan;
    plan.T = frames, plan.R = 1, plan.d = 1;
    GreenKuboOptions o = options;
    o.independent_replicas = false;
    plan_parts(plan, o);
    if (ranks.size > plan.parts.size())
        throw InputError(fmt::format(
            "{} ranks share out {} time blocks: give at most {} ranks, or more blocks (--blocks; "
            "each at least twice --max-lag, here {} frames)",
            ranks.size, plan.parts.size(), plan.parts.size(), 2 * plan.L));
    const RankPart part = rank_part(plan, &ranks);
    return {part.begin - part.pre, part.end};
}

bool GreenKuboStream::applies(const mapping::Series& header, const GreenKuboOptions& options) {
    return !(options.independent_replicas && header.replicas >= 8);
}

std::size_t GreenKuboStream::frames() const {
    return sums_->frames();
}

void GreenKuboStream::add(const mapping::Series& chunk) {
    if (chunk.dim != plan_->d || chunk.replicas != plan_->R)
        throw std::logic_error("GreenKuboStream: a chunk of another shape");
    const std::size_t n = chunk.frames * plan_->R * plan_->d;
    if (!options_.use_x_as_flux && chunk.x.size() == n) {
        if (einstein_) return add_positions(chunk.x.data(), chunk.frames);
        confinement_->add(chunk.x.data(), chunk.frames);
    }
    if (einstein_ && chunk.frames > 0) throw InputError(chunk.name + ": no positions");
    const std::vector<double>& J = options_.use_x_as_flux ? chunk.x : chunk.xdot;
    if (J.size() != n) throw InputError(no_flux(chunk));
    add(J.data(), chunk.frames);
}

void GreenKuboStream::add_positions(const double* x, std::size_t frames) {
    const std::size_t w = plan_->R * plan_->d;
    confinement_->add(x, frames);
    if (frames == 0) return;
    // The displacement over each interval, the first from the last frame of the chunk before.
    std::vector<double> J;
    J.reserve(frames * w);
    const bool first = last_x_.empty();
    if (!first)
        for (std::size_t k = 0; k < w; ++k)
            J.push_back(x[k] - last_x_[k]);
    for (std::size_t k = w; k < frames * w; ++k)
        J.push_back(x[k] - x[k - w]);
    last_x_.assign(x + (frames - 1) * w, x + frames * w);
    add(J.data(), J.size() / w);
}

void GreenKuboStream::add(const double* J, std::size_t frames) {
    if (sums_->frames() + frames > plan_->T)
        throw StreamPlanChanged(
            fmt::format("more frames came than the {} counted before reading", plan_->T));
    const std::size_t n = frames * plan_->R * plan_->d;
    if (!started_ && frames > 0) {
        // The scale of an extreme flux from the first chunk (the whole series is not there),
        // and the shift from the first frame: rank 0's on every rank of a parallel run.
        started_ = true;
        std::vector<double> agreed{flux_scale(J, n)};
        for (std::size_t c = 0; c < plan_->d; ++c) {
            double a = 0;
            for (std::size_t r = 0; r < plan_->R; ++r)
                a += J[r * plan_->d + c];
            agreed.push_back(a / static_cast<double>(plan_->R));
        }
        if (ranks_ && ranks_->parallel()) ranks_->broadcast(agreed);
        plan_->flux_scale = agreed[0];
        std::vector<double> shift(agreed.begin() + 1, agreed.end());
        for (auto& v : shift)
            v /= plan_->flux_scale;
        sums_->set_shift(shift);
    }
    if (plan_->flux_scale == 1) return sums_->add(J, frames);
    std::vector<double> scaled(J, J + n);
    for (auto& v : scaled)
        v /= plan_->flux_scale;
    sums_->add(scaled.data(), frames);
}

std::size_t GreenKuboStream::block_frames() const {
    return plan_->parts.front().length;
}

results::Result GreenKuboStream::finish(const mapping::Series& mapped) {
    if (sums_->frames() != sums_->local())
        throw StreamPlanChanged(fmt::format(
            "{}: {} frames were counted before reading and {} mapped (a frame repeated within "
            "the file left out, or an in-situ run stopped early)",
            mapped.source, sums_->local(), sums_->frames()));
    mapping::Series header = mapped;
    if (ranks_ && ranks_->parallel()) {
        // Every rank's sums to rank 0, and its frames' times (without those before its part).
        std::vector<double> summed = sums_->summed();
        ranks_->sum(summed);
        const auto blocks = ranks_->gather(sums_->blocks_ordered());
        auto frames = ranks_->gather(sums_->frames_ordered());
        std::vector<double> times;
        if (header.time.size() == pre_ + sums_->local())
            times.assign(header.time.begin() + static_cast<std::ptrdiff_t>(pre_),
                         header.time.end());
        times = ranks_->gather(times);
        if (ranks_->rank != 0) return {};
        sums_->merged(summed, blocks, std::move(frames));
        header.frames = plan_->T;
        header.time = times.size() == plan_->T ? times : std::vector<double>{};
        const auto sp = mapping::time_spacing(header.time);
        header.dt = sp.dt, header.time_problem = sp.problem;
    }
    plan_->dt = mapping::time_step(header);
    if (einstein_) {
        plan_->flux = "finite differences of X (Einstein/Helfand route: D(tau) = (1/2) dMSD/dtau)";
        plan_->flux_scale /= plan_->dt; // the sums are of displacements, not rates
    } else {
        check_flux_time(header, options_);
        plan_->flux = options_.use_x_as_flux ? "the variable itself" : header.xdot_route;
    }
    const std::vector<double> mean = sums_->mean();
    plan_->mean_flux = mean;
    auto r = conclude(header, options_, *plan_, sums_->finish(mean, plan_->dt),
                      confinement_ ? confinement_->confined() : std::vector<bool>(plan_->d, false));
    if (ranks_ && ranks_->parallel())
        r.info.emplace_back("ranks", fmt::format("{} (MPI): each summed its time blocks, rank 0 "
                                                 "reduced them",
                                                 ranks_->size));
    return r;
}

std::vector<results::Result> green_kubo_conditional(const mapping::Series& s,
                                                    const GreenKuboOptions& options,
                                                    const ConditionalGreenKuboOptions& co) {
    const Prepared pr = prepare(s, options);
    GreenKuboOptions o = options;
    o.prefactor *= pr.flux_scale * pr.flux_scale;
    const std::size_t d = pr.d, L = pr.L, P = pr.count(), dd = d * d, R = pr.R;
    const double dt = pr.dt;
    const std::vector<bool> confined = confinement(s, o, L);
    Binning bins(bin_axes(s.x, s.dim, co.bins, co.range, co.axes));
    if (!bins.dense()) throw InputError("D(x) needs a grid of at most 2^22 bins");
    const std::size_t B = bins.size();
    const bool exact_flux = o.route != GreenKuboOptions::Route::einstein &&
                            (o.use_x_as_flux || pr.flux.rfind("exact", 0) == 0);
    const std::vector<double> curvature =
        o.short_time ? own_curvature(s, o) : std::vector<double>(s.dim, 0.0);
    // The bin of every origin (frames of the flux x replicas), and the drift v_b of each bin
    // (the mean flux of the origins in it), removed from both factors (docs/physics.md §4).
    std::vector<std::size_t> label(pr.T * R);
    std::vector<double> shift(B * d, 0.0), cnt(B, 0.0);
    for (std::size_t k = 0; k < pr.T * R; ++k) {
        label[k] = bins.find(&s.x[k * d]);
        if (label[k] == Binning::npos) continue;
        cnt[label[k]] += 1;
        for (std::size_t c = 0; c < d; ++c)
            shift[label[k] * d + c] += pr.J[k * d + c];
    }
    for (std::size_t b = 0; b < B; ++b)
        for (std::size_t c = 0; c < d; ++c)
            shift[b * d + c] = cnt[b] > 0 ? shift[b * d + c] / cnt[b] : 0.0;
    // Per part: numerators and origins; then pooled ratios and leave-one-part-out ratios.
    std::vector<std::vector<double>> num(P), org(P);
    for (std::size_t p = 0; p < P; ++p) {
        const std::size_t n = pr.length(p);
        ConditionalCorrelationSums sums(n, d, L, B);
        std::vector<std::size_t> lab(n);
        for (std::size_t r = 0; r < pr.members(p); ++r) {
            const double* x = pr.series(p, r);
            const std::size_t offset = static_cast<std::size_t>(x - pr.J) / d; // frame*R + rep
            for (std::size_t t = 0; t < n; ++t)
                lab[t] = label[offset + t * R];
            sums.add(x, R * d, lab.data(), shift.data());
        }
        num[p] = sums.numerators();
        org[p] = sums.origins();
    }
    std::vector<double> num_all(B * (L + 1) * dd, 0.0), org_all(B * (L + 1), 0.0);
    for (std::size_t p = 0; p < P; ++p) {
        for (std::size_t q = 0; q < num_all.size(); ++q)
            num_all[q] += num[p][q];
        for (std::size_t q = 0; q < org_all.size(); ++q)
            org_all[q] += org[p][q];
    }
    // Running integrals of bin b from numerators and origins (leaving part `skip` out).
    auto correlation = [&](std::size_t b, std::size_t skip) {
        std::vector<double> C((L + 1) * dd, nan);
        for (std::size_t t = 0; t <= L; ++t) {
            double n = org_all[b * (L + 1) + t] - (skip < P ? org[skip][b * (L + 1) + t] : 0.0);
            for (std::size_t q = 0; q < dd; ++q) {
                std::size_t k = (b * (L + 1) + t) * dd + q;
                double v = num_all[k] - (skip < P ? num[skip][k] : 0.0);
                C[t * dd + q] = n > 0 ? o.prefactor * v / n : nan;
            }
        }
        return C;
    };
    results::Result r, run;
    r.kind = "green-kubo-conditional";
    run.kind = "green-kubo-conditional-running";
    r.variable = run.variable = s.name;
    for (std::size_t c = 0; c < d; ++c)
        r.add_column(s.components[c]);
    auto& count = r.add_column("origins");
    auto& tau = run.add_column("tau");
    for (std::size_t t = 0; t <= L; ++t)
        tau.push_back(static_cast<double>(t) * dt);
    std::vector<std::vector<std::string>> flags(dd);
    std::vector<std::size_t> value_col(dd);
    for (std::size_t q = 0; q < dd; ++q) {
        const std::string name = element_name(s, q / d, q % d);
        value_col[q] = r.columns.size();
        for (const char* suffix :
             {"", "_error", "_window_start", "_window_end", "_model", "_model_error", "_short_time",
              "_short_time_error", "_value", "_value_error"})
            r.add_column(name + suffix);
    }
    std::size_t missing = 0, modelled = 0, from_short_time = 0;
    // The bins' common diagnosis: their pooled running integral (all bins' numerators over all
    // their origins, per part for the errors). Where it shows the plateau problem, so does
    // every bin: a bin at a barrier top may not turn over itself (X leaves it before its
    // relaxation shows), yet its integral is shaped by the same slow relaxation.
    std::vector<bool> pooled_problem(dd, false);
    // The short-time estimate's premise (the force beyond the friction is X's own potential) is
    // the dynamics', not a bin's: judged once, on the start of the bins' pooled correlation
    // against X's whole density (a bin's own curvature, U''(x) / m, varies across X).
    std::vector<bool> premise(dd, false);
    for (std::size_t q = 0; q < dd && exact_flux && o.short_time && L >= 3; q += d + 1) {
        double y[3];
        bool positive = true;
        for (std::size_t t = 1; t <= 3; ++t) {
            double pooled_num = 0, pooled_org = 0;
            for (std::size_t b = 0; b < B; ++b) {
                pooled_num += num_all[(b * (L + 1) + t) * dd + q];
                pooled_org += org_all[b * (L + 1) + t];
            }
            positive = positive && pooled_org > 0 && pooled_num > 0;
            y[t - 1] = positive ? std::log(pooled_num / pooled_org) : 0.0;
        }
        double a, g, w;
        premise[q] =
            positive && short_time_fit(y, true, a, g, w) && w / (dt * dt) <= 3 * curvature[q / d];
    }
    if (P >= 2) {
        auto pooled = [&](const std::vector<double>& nums, const std::vector<double>& orgs) {
            std::vector<double> C((L + 1) * dd, 0.0);
            for (std::size_t t = 0; t <= L; ++t) {
                double n = 0;
                for (std::size_t b = 0; b < B; ++b)
                    n += orgs[b * (L + 1) + t];
                for (std::size_t q = 0; q < dd; ++q) {
                    double v = 0;
                    for (std::size_t b = 0; b < B; ++b)
                        v += nums[(b * (L + 1) + t) * dd + q];
                    C[t * dd + q] = n > 0 ? o.prefactor * v / n : 0.0;
                }
            }
            return running_integral(C, dd, dt);
        };
        const auto Iall = pooled(num_all, org_all);
        std::vector<std::vector<double>> Ip;
        for (std::size_t p = 0; p < P; ++p)
            Ip.push_back(pooled(num[p], org[p]));
        for (std::size_t q = 0; q < dd; ++q) {
            std::vector<double> mean(L + 1), err(L + 1);
            for (std::size_t t = 0; t <= L; ++t) {
                double m = 0, ss = 0;
                for (const auto& v : Ip)
                    m += v[t * dd + q] / static_cast<double>(P);
                for (const auto& v : Ip)
                    ss += (v[t * dd + q] - m) * (v[t * dd + q] - m);
                mean[t] = Iall[t * dd + q];
                err[t] = block_mean_error(ss, static_cast<double>(P));
            }
            const Plateau pl = diagnose(mean, err, tau, "pooled", nullptr,
                                        confined[q / d] || confined[q % d], P, o.long_time);
            pooled_problem[q] = pl.flag == "plateau-problem";
            // No turnover beyond the errors, but a plateau beyond its joint error from the
            // short-time estimate: the plateau problem, as for the global D.
            const bool fell_only = pl.flag == "no-plateau" && pl.fell && !o.long_time;
            if (pooled_problem[q] || (pl.flag == "no-plateau" && !fell_only) || !premise[q])
                continue;
            const double pv = fell_only ? mean[pl.peak] : pl.value,
                         pe = fell_only ? err[pl.peak] : pl.error;
            auto start = [&](std::size_t skip) {
                std::array<double, 3> c{};
                for (std::size_t t = 1; t <= 3; ++t) {
                    double v = 0, n = 0;
                    for (std::size_t b = 0; b < B; ++b) {
                        v += num_all[(b * (L + 1) + t) * dd + q] -
                             (skip < P ? num[skip][(b * (L + 1) + t) * dd + q] : 0.0);
                        n += org_all[b * (L + 1) + t] -
                             (skip < P ? org[skip][b * (L + 1) + t] : 0.0);
                    }
                    c[t - 1] = n > 0 ? o.prefactor * v / n : nan;
                }
                return c;
            };
            std::vector<std::array<double, 3>> loo_start;
            for (std::size_t p = 0; p < P; ++p)
                loo_start.push_back(start(p));
            const auto all = start(P);
            const ShortTime st = short_time_estimate(all.data(), loo_start, dt,
                                                     std::numeric_limits<double>::infinity());
            if (st.ok &&
                std::abs(st.value - pv) > short_time_threshold() * std::hypot(st.error, pe)) {
                pooled_problem[q] = true;
                r.warnings.push_back(fmt::format(
                    "{}: the bins' pooled running integral shows no turnover beyond its errors, "
                    "but its {} ({:.4g} +- {:.2g}) and the short-time estimate ({:.4g} +- "
                    "{:.2g}) disagree: every bin is taken as under the plateau problem",
                    element_name(s, q / d, q % d), fell_only ? "peak" : "plateau", pv, pe, st.value,
                    st.error));
            }
        }
    }
    for (std::size_t b = 0; b < B; ++b) {
        auto centre = bins.centre(b);
        for (std::size_t c = 0; c < d; ++c)
            r.columns[c].second.push_back(centre[c]);
        count.push_back(org_all[b * (L + 1)]);
        const bool sampled = org_all[b * (L + 1) + L] >= static_cast<double>(co.min_origins);
        std::vector<double> Ib, Cb;
        std::vector<std::vector<double>> loo, loo_C;
        if (sampled) {
            Cb = correlation(b, P);
            Ib = running_integral(Cb, dd, dt);
            for (std::size_t p = 0; p < P; ++p) {
                loo_C.push_back(correlation(b, p));
                loo.push_back(running_integral(loo_C.back(), dd, dt));
            }
        }
        for (std::size_t q = 0; q < dd; ++q) {
            const std::string name = element_name(s, q / d, q % d);
            std::vector<double> mean(L + 1, nan), err(L + 1, nan);
            Plateau pl;
            if (sampled) {
                for (std::size_t t = 0; t <= L; ++t) {
                    mean[t] = Ib[t * dd + q];
                    double m = 0, ss = 0;
                    std::size_t used = 0;
                    for (const auto& v : loo)
                        if (std::isfinite(v[t * dd + q])) m += v[t * dd + q], ++used;
                    if (used < 2) continue;
                    m /= static_cast<double>(used);
                    for (const auto& v : loo)
                        if (std::isfinite(v[t * dd + q]))
                            ss += (v[t * dd + q] - m) * (v[t * dd + q] - m);
                    err[t] = jackknife_ss(ss, static_cast<double>(used));
                }
                pl = diagnose(mean, err, tau, name, nullptr, confined[q / d] || confined[q % d], P,
                              o.long_time);
                if (pooled_problem[q] && (pl.flag == "ok" || pl.flag == "too-short"))
                    pl.flag = "plateau-problem";
                if (pooled_problem[q] && pl.flag == "no-plateau" && pl.fell && !o.long_time) {
                    // A bin whose integral fell from its peak and levelled off: its peak.
                    pl.value = mean[pl.peak], pl.error = err[pl.peak], pl.a = pl.b = pl.peak;
                    pl.flag = "plateau-problem";
                }
            } else {
                pl.flag = "under-sampled";
            }
            const bool has = pl.flag != "no-plateau" && pl.flag != "under-sampled";
            r.columns[value_col[q]].second.push_back(has ? pl.value : nan);
            r.columns[value_col[q] + 1].second.push_back(has ? pl.error : nan);
            r.columns[value_col[q] + 2].second.push_back(has ? tau[pl.a] : nan);
            r.columns[value_col[q] + 3].second.push_back(has ? tau[pl.b] : nan);
            // The headline per bin as for the global D: in the plateau-problem regime the
            // short-time estimate where it applies, else the two-rate model where it fits, else
            // the plateau.
            double model = nan, model_error = nan, short_time = nan, short_time_error = nan,
                   value = has ? pl.value : nan, value_error = has ? pl.error : nan;
            if (pl.flag == "plateau-problem" && q / d == q % d) {
                std::vector<std::vector<double>> li;
                std::vector<double> lc;
                for (std::size_t p = 0; p < loo.size(); ++p) {
                    std::vector<double> v(L + 1);
                    for (std::size_t t = 0; t <= L; ++t)
                        v[t] = loo[p][t * dd + q];
                    li.push_back(std::move(v));
                    lc.push_back(loo_C[p][q]);
                }
                ModelEstimate me = model_estimate(mean, err, tau, Cb[q], li, lc, Cb[dd + q],
                                                  L >= 2 ? Cb[2 * dd + q] : nan);
                // The start of the bin's correlation, as for the global D (the identity
                // -C'(0+) / C(0) = g holds per bin; w is U''(x) / m there, negative at a
                // barrier top).
                ShortTime st;
                if (premise[q]) {
                    std::vector<std::array<double, 3>> lt;
                    for (const auto& c : loo_C)
                        lt.push_back({c[dd + q], c[2 * dd + q], c[3 * dd + q]});
                    const double start[3] = {Cb[dd + q], Cb[2 * dd + q], Cb[3 * dd + q]};
                    st =
                        short_time_estimate(start, lt, dt, std::numeric_limits<double>::infinity());
                }
                if (st.ok) short_time = st.value, short_time_error = st.error;
                if (me.ok) model = me.value, model_error = me.error;
                if (st.ok) {
                    value = short_time, value_error = short_time_error;
                    ++from_short_time;
                } else if (me.ok) {
                    value = model, value_error = model_error;
                    ++modelled;
                }
            }
            r.columns[value_col[q] + 4].second.push_back(model);
            r.columns[value_col[q] + 5].second.push_back(model_error);
            r.columns[value_col[q] + 6].second.push_back(short_time);
            r.columns[value_col[q] + 7].second.push_back(short_time_error);
            r.columns[value_col[q] + 8].second.push_back(value);
            r.columns[value_col[q] + 9].second.push_back(value_error);
            flags[q].push_back(pl.flag == "ok" && P < 8 ? "few-error-blocks" : pl.flag);
            if (!has) ++missing;
            if (q / d == q % d) {
                run.add_column(fmt::format("{}@bin{}", name, b), mean);
                run.add_column(fmt::format("{}@bin{}_error", name, b), err);
            }
        }
    }
    for (std::size_t q = 0; q < dd; ++q)
        r.labels.emplace_back(element_name(s, q / d, q % d) + "_flag", std::move(flags[q]));
    if (missing)
        r.warnings.push_back(fmt::format(
            "D(x): {} of {} bin values have no plateau or too few origins (flagged, no value)",
            missing, B * dd));
    r.scalars.emplace_back("dt", dt);
    r.scalars.emplace_back("series_for_errors", static_cast<double>(P));
    r.info.emplace_back("route",
                        o.route == GreenKuboOptions::Route::einstein ? "einstein" : "green-kubo");
    r.info.emplace_back("errors", fmt::format("jackknife over {} {}", P,
                                              pr.by_replica ? "replicas" : "time blocks"));
    r.info.emplace_back("flux", pr.flux);
    r.info.emplace_back("conditioning", "on X(0) in the bin; the bin's drift removed from both "
                                        "factors");
    if (P >= 2 && P < 8) r.warnings.push_back(few_pieces(P));
    r.info.emplace_back("headline",
                        fmt::format("D_value per bin: the plateau, or in the plateau-problem "
                                    "regime the short-time estimate C(0+) / g of the bin's "
                                    "correlation where its start resolves a white friction (here "
                                    "{} bin values), else the two-rate model of the running "
                                    "integral where it fits (here {})",
                                    from_short_time, modelled));
    return {r, run};
}

} // namespace cg::estimators
