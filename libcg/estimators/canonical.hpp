// Omega(x) by the canonical route (docs/physics.md §2, eqs. 51-55). For a 1-D variable:
//   Z(lambda) = <exp(-lambda X)> over all samples, for a grid of lambda in one pass, in logs;
//   x*(lambda) = <X e^{-lambda X}> / <e^{-lambda X}>, decreasing (dx*/dlambda = -Cov_lambda(X));
//   lambda(x) by a bracketing root finder (GSL Brent) on the Hermite interpolant of x*(lambda);
//   ln Omega(x) = ln Z(lambda(x)) + lambda(x) x            (steepest descent, eq. 53)
//   and with the saddle-point prefactor  - 1/2 ln(2 pi Var_lambda(X)).
// For n-D variables lambda(x) = argmin [ln Z(lambda) + lambda . x] (convex) by Newton with the
// Hessian Cov_lambda, evaluated exactly over the samples, with the prefactor -1/2 ln det(2 pi Cov).
// Errors by block jackknife. Diagnosed, not hidden: the effective sample size (sum w)^2 / sum w^2
// per lambda (x is cut where it collapses), x outside the reachable range, and — given the
// histogram of the same series — the x where the two routes differ beyond errors (a bimodal
// Omega comes out as its concave hull).
#pragma once

#include "estimators/descriptor.hpp"
#include "mapping/series.hpp"
#include "results/result.hpp"

#include <optional>
#include <vector>

namespace cg::estimators {

struct CanonicalOptions {
    std::size_t grid = 201;     ///< lambda values
    double min_effective = 100; ///< effective sample size below which a point is cut
    std::vector<double> at; ///< 1-D x values; empty: the bin centres of `histogram`, else 50 points
    std::vector<std::vector<double>> points; ///< n-D x values when there is no histogram
};
/// The options of the estimator as the command line, scenes and Python take them.
inline const Schema<CanonicalOptions>& canonical_schema() {
    static const auto schema = [] {
        Schema<CanonicalOptions> s("canonical",
                                   "Omega(x) by the canonical route Z(lambda) (1-D variables)");
        s.add(&CanonicalOptions::grid,
              opt("grid", OptionType::count, "Points of the lambda grid").at_least(3));
        s.add(&CanonicalOptions::min_effective,
              opt("min_effective", OptionType::number,
                  "Effective sample size below which a lambda point is cut")
                  .above_zero());
        return s;
    }();
    return schema;
}

/// The canonical route for a series; `histogram` (the histogram result of the same series)
/// supplies the x values when none are given and the comparison flags.
results::Result canonical(const mapping::Series& s, const CanonicalOptions& options,
                          const results::Result* histogram = nullptr);

/// The kernel: for each lambda of `lambdas`, sum_k exp(-lambda x_k - shift) and the moments
/// sum x w, sum x^2 w, sum w^2 over n samples, into s0, s1, s2, w2 (added to). shift[g] must be
/// >= max_k(-lambda_g x_k) so that nothing overflows.
void canonical_sums(const double* x, std::size_t n, const std::vector<double>& lambdas,
                    const std::vector<double>& shift, double* s0, double* s1, double* s2,
                    double* w2);

} // namespace cg::estimators
