// Drift and diffusion from positions only (docs/physics.md §5): conditional moments at lags tau,
//   M1 = <dX>^x, M2 = <dX dX^T>^x (dX = X(t + tau) - X(t), conditioned on X(t) in the bin of x),
// naive D1 = M1 / tau and D2 = M2 / (2 tau), and the finite-lag correction: the naive values at
// several lags extrapolated to tau -> 0 (they are biased at first order in tau: M1 = tau D1 + tau^2
// (D1 D1' + D2 D1'') / 2 + O(tau^3)), by a line through two lags and a parabola through three or
// more, whose error adds its difference from the line's and from the parabola through all but the
// longest lag. Block-jackknife errors, the extrapolation included.
#pragma once

#include "estimators/binning.hpp"
#include "estimators/descriptor.hpp"
#include "estimators/statistics.hpp"
#include "mapping/series.hpp"
#include "results/result.hpp"

#include <memory>

namespace cg::estimators {

struct KramersMoyalOptions {
    std::vector<std::size_t> lags{1, 2, 3, 4}; ///< in frames
    std::vector<std::size_t> bins{20};
    std::vector<double> range; ///< lo, hi per component; empty: the data's range
    std::vector<Axis> axes;    ///< explicit axes (before `range`)
    std::size_t min_count = 10;
    /// cg km of a trajectory: the megabytes the series may take held whole; a larger one is read
    /// twice in chunks (KramersMoyalStream).
    std::size_t stream_above = 1000;
};
/// The options of the estimator as the command line, scenes and Python take them.
inline const Schema<KramersMoyalOptions>& kramers_moyal_schema() {
    static const auto schema = [] {
        Schema<KramersMoyalOptions> s("kramers_moyal",
                                      "Kramers-Moyal drift and diffusion from positions only, "
                                      "naive and corrected to lag 0");
        add_bin_options(s);
        s.add(&KramersMoyalOptions::lags,
              opt("lags", OptionType::counts, "Lags (at least two for the correction)")
                  .each_once()
                  .in_unit("frames")
                  .at_least(1));
        s.add(&KramersMoyalOptions::min_count,
              opt("min_count", OptionType::count,
                  "Samples below which a bin is flagged under-sampled"));
        add_stream_option(s);
        return s;
    }();
    return schema;
}

results::Result kramers_moyal(const mapping::Series& s, const KramersMoyalOptions& options);

namespace detail {
struct MomentSums;
}
/// kramers_moyal() of a series that comes in chunks, read twice, in memory independent of its
/// length (as HistogramStream): survey() takes every chunk first (the range, tau_int and mean of
/// X, and the autocovariance of exact velocities to as many lags as a quarter of
/// `tau_megabytes` hold, at most 2000), count() takes them again in the same order (the last
/// `longest lag` frames kept for the displacements), finish() gives the result for the whole
/// series, whose header (its times and unwrapping, from the reading) it takes.
class KramersMoyalStream {
  public:
    /// `frames`: how many will come (on all ranks together). Under mpirun (`ranks`) each rank
    /// surveys its own range of the frames, the ranks in frame order, and counts that range
    /// and the reach() frames after it (the displacements from its last origins); finish()
    /// adds the ranks' sums at rank 0, which alone has the result.
    KramersMoyalStream(const KramersMoyalOptions& options, std::size_t frames,
                       std::size_t tau_megabytes = 256, const Ranks* ranks = nullptr);
    /// With a survey shared by the streams of one series (the propagator's): the caller adds
    /// each chunk of the first reading to it once, before survey().
    KramersMoyalStream(const KramersMoyalOptions& options, std::size_t frames,
                       std::shared_ptr<SeriesSurvey> shared, std::size_t tau_megabytes = 256);
    ~KramersMoyalStream();
    KramersMoyalStream(const KramersMoyalStream&) = delete;
    KramersMoyalStream& operator=(const KramersMoyalStream&) = delete;
    void survey(const mapping::Series& chunk);
    void count(const mapping::Series& chunk);
    results::Result finish(const mapping::Series& header);
    /// The frames past its own that a rank's second reading takes: the longest lag.
    std::size_t reach() const;

  private:
    void origin(std::size_t t, std::size_t within); // the displacements from frame t
    const double* kept(std::size_t t) const;        // frame t's X, from the ring
    void make_velocity_stream(const mapping::Series& chunk);
    KramersMoyalOptions o_;
    std::size_t expected_, tau_megabytes_;
    std::shared_ptr<SeriesSurvey> survey_;
    bool adds_ = true, surveyed_ = false;       // survey() adds to survey_; a chunk came
    double sum_ = 0, var_ = 0, msd_ = 0;        // of X: lags_beyond_relaxation's sums
    std::unique_ptr<IntegratedTimeStream> vel_; // of Ẋ from velocities, else none
    bool vel_lost_ = false;                     // a chunk without them after one with
    std::vector<std::size_t> lags_;
    std::size_t counted_ = 0;
    std::size_t first_ = 0, own_ = 0, end_ = 0; // this rank's frames [first_, own_), read to end_
    std::string source_;
    std::vector<double> ring_; // the last lags_.back() + 1 frames of X
    std::unique_ptr<Binning> bins_;
    BlockPlan plan_;
    std::unique_ptr<detail::MomentSums> sums_;
};

/// Lags in frames sorted, without repeats, each from 1 to below the series' frames; throws
/// InputError naming the series.
std::vector<std::size_t> checked_lags(std::vector<std::size_t> lags, const mapping::Series& s);

/// Kramers-Moyal against Green-Kubo on the same 1-D variable: the error-weighted mean of D2 over
/// the bins flagged ok against the Green-Kubo headline D_value (the diffusion of X does not
/// depend on the method). Adds the info "cross_check" to `km`, and beyond 3 sigma combined a
/// warning and the info "cross_check_flag" = methods-disagree.
void cross_check(results::Result& km, const results::Result& gk);

} // namespace cg::estimators
