// Error statistics shared by the estimators: how a series is cut into independent blocks, and
// the errors from blocks' spread or a jackknife's leave-one-out values (docs/physics.md §1).
#pragma once

#include "estimators/binning.hpp"
#include "estimators/correlation.hpp"
#include "estimators/ranks.hpp"
#include "mapping/series.hpp"
#include "results/result.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace cg::estimators {

/// How samples are cut into blocks for error bars: time blocks of >= 10 tau_int frames, times
/// groups of replicas (independent copies: atoms, molecules), at most about 100 blocks in all.
/// Every block is one independent estimate; the spread of the blocks gives the error.
struct BlockPlan {
    std::size_t length = 1; ///< frames per time block
    std::size_t time_blocks = 0;
    std::size_t replica_groups = 1;
    std::size_t replicas = 1;
    std::size_t count = 0; ///< time_blocks * replica_groups
    double tau = 0.5;      ///< tau_int of X in frames
    bool tau_converged = true;
    double effective_samples = 0; ///< frames * replicas / (2 tau)
    /// The block of the sample of replica r at frame t (the last time block takes leftovers).
    std::size_t block(std::size_t t, std::size_t r) const {
        std::size_t bt = std::min(t / length, std::max<std::size_t>(time_blocks, 1) - 1);
        return bt * replica_groups + r * replica_groups / replicas;
    }
    std::size_t blocks() const { return std::max<std::size_t>(count, 1); }
};
BlockPlan plan_blocks(const mapping::Series& s);
/// The same from tau_int (found for the series, whole or streamed) and its shape.
BlockPlan plan_blocks(const IntegratedTime& tau, std::size_t frames, std::size_t replicas);
/// Adds tau, blocks and effective samples to a result, with warnings for short series.
void describe_blocks(const BlockPlan& plan, results::Result& r);

/// Under mpirun with sparse bins (each rank numbers the cells in the order it meets them): a
/// collective that adds every rank's per-bin arrays into rank 0's, the other ranks' cells merged
/// into rank 0's binning in rank order, the order one process meets them in. `arrays[i]` holds
/// `strides[i]` values a bin, for the bins of this rank's binning (grown to them first).
void merge_sparse(const Ranks& ranks, Binning& bins,
                  const std::vector<std::vector<double>*>& arrays,
                  const std::vector<std::size_t>& strides);

/// The first reading of a series that comes in chunks and is read twice (cg omega, drift,
/// average and km of a run too large to hold): each component's smallest and largest value, and
/// tau_int by IntegratedTimeStream to as many lags as `tau_megabytes` hold (5208 for 2048 copies
/// of one component at 256 MB). add() takes every chunk in order; plan() and tau_note(), after
/// the last. Under mpirun (`ranks`) each rank surveys its own range of the frames, the ranks in
/// frame order, and plan() (a collective) gives every rank the plan of the whole series; tau_int
/// is then summed to at most as many lags as the shortest range has frames.
class SeriesSurvey {
  public:
    /// `frames`: how many will come (on all ranks together).
    explicit SeriesSurvey(std::size_t frames, std::size_t tau_megabytes = 256,
                          const Ranks* ranks = nullptr);
    /// Throws NumericalError for a value that is not finite, logic_error for a chunk of another
    /// shape than the first.
    void add(const mapping::Series& chunk);
    std::size_t frames() const { return frames_; } ///< surveyed so far (by this rank)
    std::size_t dim() const { return dim_; }
    std::size_t replicas() const { return replicas_; }
    const std::string& name() const { return name_; }
    const std::vector<std::string>& components() const { return components_; }
    /// After plan(): each component's range, over every rank's frames.
    const std::vector<double>& lo() const { return lo_; }
    const std::vector<double>& hi() const { return hi_; }
    /// The blocks of plan_blocks() for the whole series (the first call finishes tau_int, a
    /// collective under mpirun; later ones give the same plan).
    BlockPlan plan();
    /// After plan(): the bins an estimator's options give on the series' range (bin_axes), the
    /// same on every rank; under mpirun only dense ones (an InputError for more than 2^22).
    std::unique_ptr<Binning> bins(const std::vector<std::size_t>& bins,
                                  const std::vector<double>& range,
                                  const std::vector<Axis>& axes) const;
    /// After plan(): the frames of every rank, and the first of this rank's in the series.
    std::size_t total_frames() const { return total_; }
    std::size_t first_frame() const { return first_; }
    /// Where tau_int did not converge within fewer lags than the series held whole would sum
    /// (which might converge): the result's info line for it, else empty.
    std::string tau_note() const;
    const Ranks* ranks() const { return ranks_; }
    bool parallel() const { return ranks_ && ranks_->parallel(); }

  private:
    std::size_t expected_, tau_megabytes_, frames_ = 0, dim_ = 0, replicas_ = 0;
    std::size_t total_ = 0, first_ = 0;
    bool tau_converged_ = true;
    const Ranks* ranks_;
    std::string name_;
    std::vector<std::string> components_;
    std::vector<double> lo_, hi_;
    std::unique_ptr<IntegratedTimeStream> tau_;
    std::optional<BlockPlan> planned_;
    BlockPlan plan_once();
};

/// The jackknife error sqrt((u - 1)/u sum (v - mean)^2) of a statistic from its u leave-one-out
/// values given as their sum s1 and sum of squares s2 (0 when rounding makes it negative).
inline double jackknife_sums(double s1, double s2, double u) {
    return std::sqrt(std::max(0.0, (u - 1) / u * (s2 - s1 * s1 / u)));
}

/// The jackknife error from the sum of squared deviations `ss` of u leave-one-out values.
inline double jackknife_ss(double ss, double u) {
    return std::sqrt((u - 1) / u * ss);
}

/// The standard error of a mean of u independent blocks from the sum of squared deviations `ss`
/// of the blocks' values: sqrt(ss / ((u - 1) u)).
inline double block_mean_error(double ss, double u) {
    return std::sqrt(ss / (u - 1) / u);
}

/// The jackknife error from the leave-one-out values themselves, over the finite ones; NaN with
/// fewer than two.
inline double jackknife(const std::vector<double>& left_out) {
    // Two passes: the squares about the mean keep the digits of a spread far below the values.
    double s1 = 0, u = 0;
    for (double v : left_out)
        if (std::isfinite(v)) s1 += v, u += 1;
    if (u < 2) return std::numeric_limits<double>::quiet_NaN();
    const double mean = s1 / u;
    double ss = 0;
    for (double v : left_out)
        if (std::isfinite(v)) ss += (v - mean) * (v - mean);
    return jackknife_ss(ss, u);
}

} // namespace cg::estimators
