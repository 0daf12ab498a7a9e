// From results to a model (issue 15): F(x) = -ln Omega(x) from a histogram and D(x) from
// Green-Kubo per bin, the propagator or Kramers-Moyal, each as a smooth function with its
// derivative, for the Fokker-Planck SDE (sim/fokker_planck.hpp).
//
// Smoothing (1-D): a weighted least-squares cubic B-spline through the binned values, each weighted
// by its error (F by sigma_rho / rho; D fitted as ln D, which keeps it positive). The number of
// coefficients is the one with the smallest leave-one-out cross-validation error (the hat
// matrix gives it without refitting), from 4 up to one fewer than the points. The fit's
// uncertainty comes from the coefficients' covariance: F_error and D_error on the nodes.
#pragma once

#include "results/result.hpp"
#include "sim/fokker_planck.hpp"

#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace cg::model {

struct ModelOptions {
    /// Where D(x) comes from: "green-kubo" (D_value per bin), "propagator" (D per boundary),
    /// "kramers-moyal" (D2 per bin), or "auto": the first of these among the results.
    std::string diffusion = "auto";
    std::size_t nodes = 201;
    /// "reflecting" or "periodic" (a periodic X: the fit and the ends must match).
    std::string boundary = "reflecting";
    /// 0: the best fit. Else a model drawn from the fit's uncertainty with this seed: the
    /// spline coefficients of F and of ln D drawn from their Gaussian covariance (widened by
    /// chi2/dof where that exceeds 1). An ensemble of draws carries the uncertainty of F and D
    /// into what the model predicts.
    std::uint64_t draw = 0;
    /// n-D: nodes per axis (0: about 121 in 2-D, 41 in 3-D, a whole number per bin).
    std::size_t nodes_per_axis = 0;
    /// n-D: one constant D tensor, the error-weighted mean of the bins, in place of D(x).
    bool constant_diffusion = false;
};

/// The model as a result of kind "fokker-planck-model": columns x, F, F_error, dF, D, D_error,
/// dD on `nodes` points across the histogram's filled range; info: the sources and the
/// smoothing chosen. Throws InputError naming what is missing. Without a 1-D histogram but
/// with a dense 2-D or 3-D one, the n-D model (fit_model_nd).
results::Result fit_model(const std::vector<results::Result>& results, const ModelOptions& o);

/// The n-D model (grid_model.cpp), kind "fokker-planck-model-nd": on a grid that refines the
/// histogram's bins (nodes_<c> per axis, row-major, the last axis fastest), the columns of the
/// components, F, F_error, dF_<c>, D_<ab> and D_<ab>_error (a <= b), divD_<c>, v_<c> and
/// v_<c>_error where the drift is not zero, and domain (1 where the cell whose lowest corner
/// is the node lies in a filled bin). F: a tensor-product cubic B-spline through -ln density,
/// with the bin-average shift of the 1-D fit. D: Kramers-Moyal's D2 tensor of the same
/// variable, ln D_aa and D_ab by tensor splines (or their weighted means). v: cg drift's, when
/// its chi2 against zero is beyond dof + 4 sqrt(2 dof).
results::Result fit_model_nd(const std::vector<results::Result>& results, const ModelOptions& o,
                             const results::Result& histogram);

/// The tabulated model of such a result, for the SDE integrator.
sim::FokkerPlanckModel to_sde_model(const results::Result& model);
sim::FokkerPlanckGridModel to_sde_grid_model(const results::Result& model);

/// Adds to `coef` a draw from the Gaussian of covariance `cov` (p x p, row-major) times
/// `inflate`. Throws Error when the covariance is not positive definite.
void draw_coefficients(const std::vector<double>& cov, double inflate, std::vector<double>& coef,
                       std::mt19937_64& rng);

/// A smooth fit of y(x) with errors e: the values and first derivatives at `at`, their errors,
/// and the number of coefficients chosen. Points with a non-finite value or error, or e <= 0,
/// are left out.
struct SmoothFit {
    std::vector<double> value, slope, error;
    std::size_t coefficients = 0;
    double chi2_per_dof = 0;
};
/// With `draw`, the coefficients are drawn from their covariance before evaluating (a sample of
/// the fit's uncertainty) and `value`/`slope` are that sample's.
SmoothFit smooth(const std::vector<double>& x, const std::vector<double>& y,
                 const std::vector<double>& e, double lo, double hi, const std::vector<double>& at,
                 std::mt19937_64* draw = nullptr);

} // namespace cg::model
