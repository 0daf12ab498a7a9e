#include "estimators/scaling.hpp"

#include <algorithm>
#include <cmath>

namespace cg::estimators {

Scaling scaling_of(const double* x, std::size_t n, std::size_t dim, std::size_t stride) {
    Scaling s;
    s.centre.assign(dim, 0.0);
    s.scale.assign(dim, 1.0);
    for (std::size_t c = 0; c < dim; ++c) {
        // A running mean cannot overflow where the plain sum of 1e300s would.
        double mean = 0;
        for (std::size_t k = 0; k < n; ++k)
            mean += (x[k * stride + c] - mean) / static_cast<double>(k + 1);
        // The largest deviation first, then the mean square in its units.
        double big = 0;
        for (std::size_t k = 0; k < n; ++k)
            big = std::max(big, std::abs(x[k * stride + c] - mean));
        s.centre[c] = mean;
        if (!(big > 0) || !std::isfinite(big)) continue;
        double m2 = 0;
        for (std::size_t k = 0; k < n; ++k) {
            const double u = (x[k * stride + c] - mean) / big;
            m2 += u * u;
        }
        const double rms = big * std::sqrt(m2 / static_cast<double>(n));
        if (rms > 0 && std::isfinite(rms)) s.scale[c] = rms;
    }
    return s;
}

std::vector<double> standardised(const std::vector<double>& x, std::size_t dim, const Scaling& s) {
    std::vector<double> out(x.size());
    for (std::size_t k = 0; k < x.size(); ++k) {
        const std::size_t c = k % dim;
        out[k] = (x[k] - s.centre[c]) / s.scale[c];
    }
    return out;
}

} // namespace cg::estimators
