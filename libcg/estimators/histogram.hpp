// Omega(x) by histograms (docs/physics.md §1): density-normalised 1-D, 2-D and sparse n-D
// histograms with block-average errors per bin, the integrated autocorrelation time, the effective
// sample count, and F(x) = -kT ln Omega(x) when kT is given. Empty and under-sampled bins are
// flagged.
#pragma once

#include "estimators/binning.hpp"
#include "estimators/descriptor.hpp"
#include "estimators/statistics.hpp"
#include "mapping/series.hpp"
#include "results/result.hpp"

#include <algorithm>
#include <cstdint>
#include <optional>

namespace cg::estimators {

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
