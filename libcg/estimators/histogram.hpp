// Omega(x) by histograms (docs/physics.md §1): density-normalised 1-D, 2-D and sparse n-D
// histograms with block-average errors per bin, the integrated autocorrelation time, the effective
// sample count, and F(x) = -kT ln Omega(x) when kT is given. Empty and under-sampled bins are
// flagged.
#pragma once

#include "estimators/binning.hpp"
#include "estimators/descriptor.hpp"
#include "mapping/series.hpp"
#include "results/result.hpp"

#include <algorithm>
#include <cstdint>
#include <optional>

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
/// Adds tau, blocks and effective samples to a result, with warnings for short series.
void describe_blocks(const BlockPlan& plan, results::Result& r);

struct HistogramOptions {
    std::vector<std::size_t> bins{50}; ///< per axis (one value: the same for all)
    std::vector<double> range;         ///< lo, hi per component; empty: the data's range
    std::vector<Axis> axes;            ///< explicit axes (before `range`)
    std::optional<double> kT;          ///< gives F(x) = -kT ln Omega
    std::size_t min_count = 10;        ///< fewer samples in a bin: flagged under-sampled
};
/// The options of the estimator as the command line, scenes and Python take them.
inline const Schema<HistogramOptions>& histogram_schema() {
    static const auto schema = [] {
        Schema<HistogramOptions> s("histogram", "Omega(x) by a histogram, with block errors");
        add_bin_options(s);
        s.add(&HistogramOptions::kT,
              opt("kT", OptionType::number, "Thermal energy: also F(x) = -kT ln Omega(x)")
                  .in_unit("energy")
                  .above_zero());
        s.add(&HistogramOptions::min_count,
              opt("min_count", OptionType::count,
                  "Samples below which a bin is flagged under-sampled"));
        return s;
    }();
    return schema;
}

results::Result histogram(const mapping::Series& s, const HistogramOptions& options);

/// The kernel: counts of n values x[0], x[stride], ... in `bins` equal bins over [lo, hi)
/// (hi itself counts in the last bin); values outside are not counted. Returns how many were.
std::size_t count_1d(const double* x, std::size_t n, std::size_t stride, double lo, double hi,
                     std::size_t bins, std::uint64_t* counts);

} // namespace cg::estimators
