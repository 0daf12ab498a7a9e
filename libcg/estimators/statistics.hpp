// Error statistics shared by the estimators: how a series is cut into independent blocks, and
// the errors from blocks' spread or a jackknife's leave-one-out values (docs/physics.md §1).
#pragma once

#include "estimators/correlation.hpp"
#include "mapping/series.hpp"
#include "results/result.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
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
    double s1 = 0, s2 = 0, u = 0;
    for (double v : left_out)
        if (std::isfinite(v)) s1 += v, s2 += v * v, u += 1;
    if (u < 2) return std::numeric_limits<double>::quiet_NaN();
    return jackknife_sums(s1, s2, u);
}

} // namespace cg::estimators
