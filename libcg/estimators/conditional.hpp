// Conditional averages on bins of X (docs/physics.md §3, eq. 46): the drift v(x) = <iLX>^x (the
// mean of Ẋ in the bin of x) and <A>^x of any quantity A mapped on the same frames, with block
// errors. For a variable even under time reversal the drift must vanish at equilibrium: the result
// says whether it does (chi^2 over the bins against zero).
#pragma once

#include "estimators/binning.hpp"
#include "estimators/descriptor.hpp"
#include "estimators/statistics.hpp"
#include "mapping/series.hpp"
#include "results/result.hpp"

#include <memory>

namespace cg::estimators {

struct ConditionalOptions {
    std::vector<std::size_t> bins{20};
    std::vector<double> range;  ///< lo, hi per component; empty: the data's range
    std::vector<Axis> axes;     ///< explicit axes (before `range`)
    std::size_t min_count = 10; ///< fewer: flagged, left out of the zero-drift check
    /// cg drift and average of a trajectory: the megabytes the series may take held whole; a
    /// larger one is read twice in chunks (ConditionalStream).
    std::size_t stream_above = 1000;
};
/// The options of the estimator as the command line, scenes and Python take them.
inline const Schema<ConditionalOptions>& drift_schema() {
    static const auto schema = [] {
        Schema<ConditionalOptions> s(
            "drift", "The drift v(x) = <Xdot>^x, with the zero-drift check for even variables");
        add_bin_options(s);
        s.add(&ConditionalOptions::min_count,
              opt("min_count", OptionType::count,
                  "Samples below which a bin is flagged and left out of the zero-drift check"));
        add_stream_option(s);
        return s;
    }();
    return schema;
}

/// The conditional averages of cg average and a scene's [average]: the quantities A and the
/// bins, and whether <A> by canonical reweighting is wanted too.
struct AverageOptions : ConditionalOptions {
    std::vector<std::string> of; ///< the quantities A (columns)
    bool canonical = false;
};
/// The options of the estimator as the command line, scenes and Python take them.
inline const Schema<AverageOptions>& average_schema() {
    static const auto schema = [] {
        Schema<AverageOptions> s("average",
                                 "Constrained averages <A>^x of other columns on bins of X");
        s.add(&AverageOptions::of,
              opt("of", OptionType::texts,
                  "Quantity A: a table column, or with positions a per-atom dump column or "
                  "a velocity or force component (vx ... fz)")
                  .needed());
        add_bin_options(s);
        s.add(&AverageOptions::min_count,
              opt("min_count", OptionType::count, "Samples below which a bin is flagged"));
        add_stream_option(s);
        s.add(&AverageOptions::canonical,
              opt("canonical", OptionType::flag,
                  "Also <A>^lambda(x) by canonical reweighting (1-D X)"));
        return s;
    }();
    return schema;
}

/// <A>^x for A given as values with the layout of s.x but `a_dim` components per replica.
results::Result conditional_average(const mapping::Series& s, const std::vector<double>& a,
                                    std::size_t a_dim, const std::vector<std::string>& a_names,
                                    const ConditionalOptions& options,
                                    const std::string& kind = "conditional-average");

/// The drift v(x) = <Ẋ>^x; needs s.xdot. For an even variable adds the zero-drift check.
results::Result drift(const mapping::Series& s, const ConditionalOptions& options);

namespace detail {
struct ConditionalSums;
}
/// conditional_average() or drift() of a series that comes in chunks, read twice, in memory
/// independent of its length (as HistogramStream): survey() takes every chunk first (the range
/// and tau_int of X), count() takes them again in the same order, finish() gives the result for
/// the whole series. `drift`: A is the chunks' Ẋ (with drift()'s zero-drift check), else their
/// `a` (the columns a_names). Under mpirun (`ranks`) each rank takes its own range of the
/// frames, and finish() (a collective) gives the result at rank 0 (an empty one elsewhere);
/// dense bins only.
class ConditionalStream {
  public:
    /// `frames`: how many will come (on all ranks together).
    ConditionalStream(const ConditionalOptions& options, std::size_t frames, bool drift,
                      std::size_t tau_megabytes = 256, const Ranks* ranks = nullptr);
    /// With a survey shared by the streams of one series (as HistogramStream's).
    ConditionalStream(const ConditionalOptions& options, bool drift,
                      std::shared_ptr<SeriesSurvey> shared);
    ~ConditionalStream();
    ConditionalStream(const ConditionalStream&) = delete;
    ConditionalStream& operator=(const ConditionalStream&) = delete;
    void survey(const mapping::Series& chunk);
    void count(const mapping::Series& chunk);
    results::Result finish();

  private:
    const std::vector<double>& averaged(const mapping::Series& chunk) const;
    ConditionalOptions o_;
    bool drift_, even_ = false, surveyed_ = false;
    std::shared_ptr<SeriesSurvey> survey_;
    bool adds_ = true; // survey() adds the chunks to survey_ (not where it is shared)
    std::vector<std::string> a_names_;
    std::string xdot_route_;
    std::size_t counted_ = 0;
    std::unique_ptr<Binning> bins_;
    BlockPlan plan_;
    std::unique_ptr<detail::ConditionalSums> sums_;
};

} // namespace cg::estimators
