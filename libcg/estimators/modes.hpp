// The hydrodynamic modes of a fluid at the smallest wavevectors (the series of mapping kind
// "modes"): the autocorrelations of the transverse and longitudinal momentum currents and of the
// density, and from them the kinematic viscosity nu (the transverse current decays as
// exp(-nu k^2 t)), the sound speed (the zeros of the longitudinal current's autocorrelation are
// pi / (c k) apart), the mass-density fluctuation <|rho_k|^2> / V (k_B T rho^2 kappa_T as
// k -> 0) and the temperature by equipartition. Errors by the jackknife over time blocks.
#pragma once

#include "estimators/descriptor.hpp"
#include "mapping/series.hpp"
#include "results/result.hpp"

namespace cg::estimators {

struct ModesOptions {
    std::size_t blocks = 16; ///< time blocks of the jackknife, at most (fewer in short runs)
    /// Lags of the correlations in the result, in frames; 0: 3 windows of the transverse mode
    /// or twice the second zero of the longitudinal one, whichever is longer.
    std::size_t max_lag = 0;
};
/// The options of the estimator as the command line, scenes and Python take them.
inline const Schema<ModesOptions>& modes_schema() {
    static const auto schema = [] {
        Schema<ModesOptions> s("modes", "Hydrodynamic modes of a fluid at k = 2 pi n / L");
        s.add(&ModesOptions::max_lag,
              opt("max_lag", OptionType::count, "Lags of the correlations")
                  .in_unit("frames")
                  .at_least(1)
                  .otherwise("3 windows of the transverse decay, or twice the longitudinal "
                             "current's second zero"));
        s.add(
            &ModesOptions::blocks,
            opt("blocks", OptionType::count, "Time blocks of the jackknife, at most").at_least(2));
        s.in_scenes = false;
        return s;
    }();
    return schema;
}

results::Result modes(const mapping::Series& s, const ModesOptions& options);

} // namespace cg::estimators
