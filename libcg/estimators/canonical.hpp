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
#include "estimators/statistics.hpp"
#include "mapping/series.hpp"
#include "results/result.hpp"

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace cg::estimators {

struct CanonicalOptions {
    std::size_t grid = 201;     ///< lambda values
    double min_effective = 100; ///< effective sample size below which a point is cut
    std::vector<double> at; ///< 1-D x values; empty: the bin centres of `histogram`, else 50 points
    std::vector<std::vector<double>> points; ///< n-D x values when there is no histogram
    /// MB of series above which a trajectory is read in chunks (a scene's; cg omega's
    /// --stream-above)
    std::size_t stream_above = 1000;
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
        add_stream_option(s);
        return s;
    }();
    return schema;
}

/// The canonical route for a series; `histogram` (the histogram result of the same series)
/// supplies the x values when none are given and the comparison flags.
results::Result canonical(const mapping::Series& s, const CanonicalOptions& options,
                          const results::Result* histogram = nullptr);

namespace detail {
struct CanonicalSums;
}
/// canonical() of a 1-D series that comes in chunks, read three times, in memory independent of
/// its length: survey() takes every chunk first (the mean and spread of X by Welford's
/// recurrence, its range, and tau_int for the error blocks); count() takes them again twice, the
/// second reading to probe the ends of the lambda grid (the sums at 20 lambdas each way) and the
/// third to sum the grid per error block; again(), after the second, says that the third is to
/// come (false after the third). finish() gives the result. canonical() runs these steps over a
/// held 1-D series in chunks of 256 frames, so the two agree to the last digit where their error
/// blocks do (the series mapped in chunks comes in chunks of 256 frames too).
class CanonicalStream {
  public:
    /// With the survey of the series shared with its other streams (the histogram's, <A>^x's):
    /// the caller adds each chunk of the first reading to it once, before survey().
    CanonicalStream(const CanonicalOptions& options, std::shared_ptr<SeriesSurvey> shared);
    /// With the error blocks given (the series held whole: plan_blocks()).
    CanonicalStream(const CanonicalOptions& options, const BlockPlan& plan);
    ~CanonicalStream();
    CanonicalStream(const CanonicalStream&) = delete;
    CanonicalStream& operator=(const CanonicalStream&) = delete;
    void survey(const mapping::Series& chunk);
    void count(const mapping::Series& chunk);
    bool again();
    /// `histogram`: the histogram result of the same series (the x values where none are given,
    /// and the comparison flags); `at`: the x values, before the options' and the histogram's.
    results::Result finish(const results::Result* histogram = nullptr,
                           const std::vector<double>& at = {});

  private:
    void standardise(const mapping::Series& chunk);
    CanonicalOptions o_;
    std::shared_ptr<SeriesSurvey> survey_;
    BlockPlan plan_;
    bool planned_ = false;
    int reading_ = 1;
    std::string name_;
    std::vector<std::string> components_, a_names_;
    std::size_t n_ = 0, counted_ = 0;
    double unit_ = 1, mean_ = 0, m2_ = 0, lo_ = 0, hi_ = 0;
    double centre_ = 0, scale_ = 1, lo_u_ = 0, hi_u_ = 0, lmin_ = 0, lmax_ = 0;
    std::vector<double> u_, probes_, probe_shift_, probe_sums_, lambdas_, shift_;
    std::vector<detail::CanonicalSums> blocks_;
    std::vector<std::vector<double>> members_, avals_;
};

/// The kernel: for each lambda of `lambdas`, sum_k exp(-lambda x_k - shift) and the moments
/// sum x w, sum x^2 w, sum w^2 over n samples, into s0, s1, s2, w2 (added to). shift[g] must be
/// >= max_k(-lambda_g x_k) so that nothing overflows.
void canonical_sums(const double* x, std::size_t n, const std::vector<double>& lambdas,
                    const std::vector<double>& shift, double* s0, double* s1, double* s2,
                    double* w2);

} // namespace cg::estimators
