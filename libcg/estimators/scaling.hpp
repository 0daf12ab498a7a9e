#pragma once
// Centring and scaling of a series before sums of squares, so that estimators give the same
// answer (to the precision of the data) for x, x + 1e8 and 1e300 x: sums of (x - c) / s never
// overflow, underflow or cancel.
#include <cstddef>
#include <vector>

namespace cg::estimators {

struct Scaling {
    std::vector<double> centre, scale; ///< per component; scale > 0 (1 for a constant component)
};

/// The mean and root-mean-square deviation of each of `dim` components of `n` rows of `x`
/// (row k, component c at x[k * stride + c]), computed without overflow at any finite scale.
Scaling scaling_of(const double* x, std::size_t n, std::size_t dim, std::size_t stride);

/// `x` (n rows of dim components, contiguous) as (x - centre) / scale.
std::vector<double> standardised(const std::vector<double>& x, std::size_t dim, const Scaling& s);

} // namespace cg::estimators
