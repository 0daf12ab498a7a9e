// The kinetics of a 1-D X, the observables a coarse-grained model must reproduce (the round trip
// of cg model and cg sde against the MD): the normalised autocorrelation rho(t) of X and its
// integral, the correlation time tau = int_0^W rho(t) dt; and, between two states (X below a and
// X above b, with the gap between them a dead zone), the transition counts, the rates
// k_AB = N_AB / T_A and k_BA = N_BA / T_B (T_A: the time whose last state visited was A) and the
// hop rate per replica and unit time. Errors by the jackknife over pieces: groups of replicas
// when there are 8 or more, else time blocks.
#pragma once

#include "estimators/correlation.hpp"
#include "estimators/descriptor.hpp"
#include "mapping/series.hpp"
#include "results/result.hpp"

#include <memory>
#include <optional>
#include <utility>

namespace cg::estimators {

struct KineticsOptions {
    std::size_t component = 0;
    /// The window W of tau in the series' time unit; none: Sokal's automatic window (c = 5) on
    /// the pooled rho. Compare two runs at one W: the MD's, given to the model's.
    std::optional<double> window;
    /// Lags of rho in the result, in frames; 0: up to 3 W (at most half a piece).
    std::size_t max_lag = 0;
    /// The states: X < first is A, X > second is B.
    std::optional<std::pair<double, double>> states;
    std::size_t min_transitions = 10; ///< fewer in either direction: flagged few-transitions
    std::size_t stream_above = 1000;  ///< MB of series above which a trajectory is read twice
};
/// The options of the estimator as the command line, scenes and Python take them.
inline const Schema<KineticsOptions>& kinetics_schema() {
    static const auto schema = [] {
        Schema<KineticsOptions> s("kinetics", "The autocorrelation and correlation time of a 1-D "
                                              "X, and the rates between two states");
        s.add(&KineticsOptions::window,
              opt("window", OptionType::number,
                  "The window W of tau = int_0^W rho(t) dt; give two runs the same W to "
                  "compare them")
                  .in_unit("time")
                  .above_zero()
                  .otherwise("Sokal's, c = 5"));
        s.add(&KineticsOptions::max_lag,
              opt("max_lag", OptionType::count, "Lags of rho(t) to report")
                  .in_unit("frames")
                  .at_least(1)
                  .otherwise("3 W"));
        s.add(opt("states", OptionType::numbers,
                  "Two states a,b: A is X < a, B is X > b (between: neither); gives the "
                  "transition rates, lifetimes and the hop rate")
                  .exactly(2),
              nullptr, [](KineticsOptions& o, const nlohmann::json& v) {
                  if (v.is_null())
                      o.states.reset();
                  else
                      o.states = std::make_pair(v[0].get<double>(), v[1].get<double>());
              });
        s.add(&KineticsOptions::min_transitions,
              opt("min_transitions", OptionType::count,
                  "Fewer transitions in either direction are flagged few-transitions")
                  .at_least(1));
        add_stream_option(s);
        s.in_scenes = false;
        return s;
    }();
    return schema;
}

results::Result kinetics(const mapping::Series& s, const KineticsOptions& options);

namespace detail {
struct KineticsPieces;
struct KineticsTransitions;
} // namespace detail
/// kinetics() of a series that comes in chunks, read twice, in memory independent of its length
/// (as HistogramStream): survey() takes every chunk first (the mean of X, and the sums of
/// products of each group of replicas up to as many lags as `tau_megabytes` hold, at most half
/// the run: rho(t) and the window, and with 8 replicas or more the pieces of the errors);
/// between() the first reading's header (the frame spacing); count() takes the chunks again in
/// the same order (the transitions, and with fewer than 8 replicas the time blocks of the
/// errors, one block held at a time); finish() gives the result for the whole series. Where
/// rho(t) is summed to fewer lags than the series held whole would take, and that matters (the
/// window not found within them, or 3 windows beyond them), the result says so.
class KineticsStream {
  public:
    KineticsStream(const KineticsOptions& options, std::size_t frames,
                   std::size_t tau_megabytes = 256);
    ~KineticsStream();
    KineticsStream(const KineticsStream&) = delete;
    KineticsStream& operator=(const KineticsStream&) = delete;
    void survey(const mapping::Series& chunk);
    void between(const mapping::Series& header);
    void count(const mapping::Series& chunk);
    results::Result finish(const mapping::Series& header);

  private:
    void close_block(); // the time block held, into its pieces
    KineticsOptions o_;
    std::size_t expected_, tau_megabytes_, frames_ = 0, counted_ = 0, R_ = 0, dim_ = 0;
    std::string source_;
    double sum_ = 0;
    std::vector<std::size_t> group_of_;                     // per replica
    std::vector<std::unique_ptr<IntegratedTimeStream>> by_; // per group of replicas
    std::vector<double> group_sum_, buf_;
    std::unique_ptr<detail::KineticsPieces> whole_, pieces_;
    std::unique_ptr<detail::KineticsTransitions> tr_;
    std::size_t window_ = 0, block_fill_ = 0, block_index_ = 0;
    std::string window_from_, window_flag_;
    bool have_window_ = false;
    double dt_ = 1;
    std::vector<double> block_; // with fewer than 8 replicas: the time block being filled
};

} // namespace cg::estimators
