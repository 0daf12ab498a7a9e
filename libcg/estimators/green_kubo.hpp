// Green-Kubo running integrals and the plateau problem (SPEC §4, eqs. 45, 56-58):
//   D_ij(tau) = int_0^tau <dJ_j(0) dJ_i(t)> dt,   dJ = J - <J>,
// for a flux J (Ẋ of a CG variable, or a table column that is a flux), averaged over replicas,
// with sigma(tau) from the spread of replicas (or of time blocks for one series). The plateau is
// found by two independent methods, and named when it is not there:
//  (a) statistical: the first window of the running integral that is flat within its errors,
//      as long as it stays flat; the value is the mean over the window (the 1/sigma^2 weighting
//      under-covered on OU: see green_kubo.cpp);
//  (b) spectral: the zero-frequency limit of the averaged periodogram, S(0) = 2 D, from a Pade
//      model 1 / (c0 + c1 w^2) fitted to its lowest frequencies, as many as still fit (a
//      model-spectrum fit in the spirit of STACIE; exact in form for exponential memory).
// Flags: ok, no-plateau, plateau-problem (the integral turns over toward zero after the plateau:
// the plateau before the turn is reported, with a warning), too-short (sigma comparable to the
// value), methods-disagree.
#pragma once

#include "mapping/series.hpp"
#include "results/result.hpp"

namespace cg::estimators {

struct GreenKuboOptions {
    std::size_t max_lag = 0; ///< frames of the correlation and running integral; 0: frames / 10
    double prefactor = 1.0;  ///< multiplies the integrals (V / kT for a viscosity, 1/d for D, ...)
    bool use_x_as_flux = false; ///< the series' X is the flux (a table column), else its Ẋ
    std::size_t blocks = 0;     ///< time blocks for sigma when they are used; 0: automatic
    /// Replicas are independent copies (separate runs, non-interacting particles): with 8 or more
    /// their spread gives sigma. False for coupled ones (atoms of one liquid): time blocks of
    /// their average then give it.
    bool independent_replicas = true;
};

results::Result green_kubo(const mapping::Series& s, const GreenKuboOptions& options);

} // namespace cg::estimators
