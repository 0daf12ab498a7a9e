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
#include <memory>
#include <optional>

namespace cg::estimators {

struct HistogramOptions {
    std::vector<std::size_t> bins{50}; ///< per axis (one value: the same for all)
    std::vector<double> range;         ///< lo, hi per component; empty: the data's range
    std::vector<Axis> axes;            ///< explicit axes (before `range`)
    std::optional<double> kT;          ///< gives F(x) = -kT ln Omega
    std::size_t min_count = 10;        ///< fewer samples in a bin: flagged under-sampled
    /// cg omega of a trajectory: the megabytes the series may take held whole; a larger one is
    /// read twice in chunks (HistogramStream).
    std::size_t stream_above = 1000;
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
        add_stream_option(s);
        return s;
    }();
    return schema;
}

results::Result histogram(const mapping::Series& s, const HistogramOptions& options);

namespace detail {
struct HistogramCounts;
}
/// histogram() of a series that comes in chunks, read twice, in memory independent of its
/// length: survey() takes every chunk first (SeriesSurvey: each component's range, tau_int),
/// count() takes them again in the same order, finish() gives histogram()'s result for the whole
/// series (the same to rounding where Sokal's window falls within the survey's lags; the result's
/// info says where tau_int was summed to fewer lags than the series held whole would be). Under
/// mpirun (`ranks`) each rank takes its own range of the frames, and finish() (a collective)
/// gives the result at rank 0 (an empty one elsewhere); dense bins only.
class HistogramStream {
  public:
    /// `frames`: how many will come (on all ranks together).
    HistogramStream(const HistogramOptions& options, std::size_t frames,
                    std::size_t tau_megabytes = 256, const Ranks* ranks = nullptr);
    /// With a survey shared by the streams of one series (a scene's): the caller adds each
    /// chunk of the first reading to it once, before survey().
    HistogramStream(const HistogramOptions& options, std::shared_ptr<SeriesSurvey> shared);
    ~HistogramStream();
    HistogramStream(const HistogramStream&) = delete;
    HistogramStream& operator=(const HistogramStream&) = delete;
    void survey(const mapping::Series& chunk);
    void count(const mapping::Series& chunk);
    results::Result finish();

  private:
    HistogramOptions o_;
    std::shared_ptr<SeriesSurvey> survey_;
    bool adds_ = true; // survey() adds the chunks to survey_ (not where it is shared)
    std::size_t counted_ = 0;
    std::unique_ptr<Binning> bins_;
    BlockPlan plan_;
    std::unique_ptr<detail::HistogramCounts> counts_;
};

/// The kernel: counts of n values x[0], x[stride], ... in `bins` equal bins over [lo, hi)
/// (hi itself counts in the last bin); values outside are not counted. Returns how many were.
std::size_t count_1d(const double* x, std::size_t n, std::size_t stride, double lo, double hi,
                     std::size_t bins, std::uint64_t* counts);

} // namespace cg::estimators
