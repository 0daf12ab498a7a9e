// D(x) and F(x) of a 1-D variable from its propagator (Hummer, New J. Phys. 7, 34 (2005)): the
// Smoluchowski equation discretised on bins of x is a rate matrix R that hops between
// neighbouring bins, R_{i+1,i} = D_{i+1/2} / dx^2 sqrt(p_{i+1} / p_i) and the reverse with the
// ratio inverted (detailed balance with the populations p_i, F_i = -ln p_i in kT). The D_{i+1/2}
// on the bin boundaries maximise the likelihood sum_ij N_ji(tau) ln [exp(R tau)]_ji of the
// transition counts at each lag tau. There is no running integral and so no plateau to find; the
// slow relaxation of X is the propagator's own. D is reported per lag: a D that still changes
// with the lag means X is not yet Markovian there (inertia, memory), flag lag-dependent.
// Errors: the jackknife over the error blocks, refitting without each.
#pragma once

#include "estimators/binning.hpp"
#include "estimators/descriptor.hpp"
#include "estimators/statistics.hpp"
#include "mapping/series.hpp"
#include "results/result.hpp"

#include <memory>
#include <vector>

namespace cg::estimators {

struct PropagatorOptions {
    std::vector<std::size_t> lags{10, 20, 40}; ///< in frames
    std::vector<std::size_t> bins{16};
    std::vector<double> range;  ///< lo, hi; empty: the data's range
    std::vector<Axis> axes;     ///< explicit axes (before `range`)
    std::size_t min_count = 20; ///< samples below which a bin ends the grid
    /// MB of series above which a trajectory is read twice (a scene's; cg km's --stream-above)
    std::size_t stream_above = 1000;
};
/// The options of the estimator as the command line, scenes and Python take them.
inline const Schema<PropagatorOptions>& propagator_schema() {
    static const auto schema = [] {
        Schema<PropagatorOptions> s("propagator",
                                    "D(x) and F(x) from the transition counts at several lags "
                                    "(Hummer 2005; 1-D variables)");
        add_bin_options(s);
        s.add(&PropagatorOptions::lags,
              opt("lags", OptionType::counts, "Lags, of the order of the relaxation of X")
                  .each_once()
                  .in_unit("frames")
                  .at_least(1));
        s.add(&PropagatorOptions::min_count,
              opt("min_count", OptionType::count, "Samples below which a bin ends the grid"));
        add_stream_option(s);
        return s;
    }();
    return schema;
}

/// Result "propagator": per bin boundary x_{i+1/2}, D at each lag with its error, the headline
/// D (the longest lag) and a flag; per bin F in the info. Needs a 1-D variable.
/// The scalars D_uniform and D_uniform_error are the maximum likelihood of one D for every
/// boundary, at the longest lag (and per lag); info D_uniform_flag.
results::Result propagator(const mapping::Series& s, const PropagatorOptions& options);

namespace detail {
struct PropagatorCounts;
}
/// propagator() of a series that comes in chunks, read twice, in memory independent of its
/// length (as KramersMoyalStream): survey() takes every chunk first (the range, tau_int),
/// between() the first reading's header (the lags checked against its frames, its time step),
/// count() takes the chunks again in the same order (the last `longest lag` frames kept for the
/// transitions), finish() gives propagator()'s result for the whole series, counted in the same
/// order (the same where Sokal's window falls within the survey's lags). One process.
class PropagatorStream {
  public:
    PropagatorStream(const PropagatorOptions& options, std::size_t frames,
                     std::size_t tau_megabytes = 256);
    /// With a survey shared by the streams of one series (Kramers-Moyal's): the caller adds each
    /// chunk of the first reading to it once, before survey().
    PropagatorStream(const PropagatorOptions& options, std::shared_ptr<SeriesSurvey> shared);
    ~PropagatorStream();
    PropagatorStream(const PropagatorStream&) = delete;
    PropagatorStream& operator=(const PropagatorStream&) = delete;
    void survey(const mapping::Series& chunk);
    void between(const mapping::Series& header);
    void count(const mapping::Series& chunk);
    results::Result finish();

  private:
    PropagatorOptions o_;
    std::shared_ptr<SeriesSurvey> survey_;
    bool adds_ = true; // survey() adds the chunks to survey_ (not where it is shared)
    std::vector<std::size_t> lags_;
    double dt_ = 1;
    bool has_dt_ = false;
    BlockPlan plan_;
    std::unique_ptr<detail::PropagatorCounts> counts_;
    std::vector<double> ring_; // the last longest-lag + 1 frames
    std::size_t counted_ = 0;
};

/// The propagator's D_uniform against the Green-Kubo headline D_value of the same variable: adds
/// the info "cross_check" to `prop`, and beyond 3 sigma combined a warning and the info
/// "cross_check_flag" = methods-disagree.
void cross_check_propagator(results::Result& prop, const results::Result& gk);

} // namespace cg::estimators
