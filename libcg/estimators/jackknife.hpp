// The jackknife error of a statistic from its leave-one-out values, shared by the estimators that
// leave out pieces of a run (kinetics, modes).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace cg::estimators {

/// sqrt((u - 1)/u sum (v - mean)^2) over the u finite values; NaN with fewer than two.
inline double jackknife(const std::vector<double>& left_out) {
    double s1 = 0, s2 = 0, u = 0;
    for (double v : left_out)
        if (std::isfinite(v)) s1 += v, s2 += v * v, u += 1;
    if (u < 2) return std::numeric_limits<double>::quiet_NaN();
    return std::sqrt(std::max(0.0, (u - 1) / u * (s2 - s1 * s1 / u)));
}

} // namespace cg::estimators
