// The kinetics of a 1-D X, the observables a coarse-grained model must reproduce (the round trip
// of cg model and cg sde against the MD): the normalised autocorrelation rho(t) of X and its
// integral, the correlation time tau = int_0^W rho(t) dt; and, between two states (X below a and
// X above b, with the gap between them a dead zone), the transition counts, the rates
// k_AB = N_AB / T_A and k_BA = N_BA / T_B (T_A: the time whose last state visited was A) and the
// hop rate per replica and unit time. Errors by the jackknife over pieces: groups of replicas
// when there are 8 or more, else time blocks.
#pragma once

#include "estimators/descriptor.hpp"
#include "mapping/series.hpp"
#include "results/result.hpp"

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
        s.in_scenes = false;
        return s;
    }();
    return schema;
}

results::Result kinetics(const mapping::Series& s, const KineticsOptions& options);

} // namespace cg::estimators
