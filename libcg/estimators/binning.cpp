#include "estimators/binning.hpp"

#include <fmt/format.h>

#include "core/error.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cg::estimators {

Binning::Binning(std::vector<Axis> axes) : axes_(std::move(axes)) {
    if (axes_.empty() || axes_.size() > 8) throw InputError("a histogram has 1 to 8 dimensions");
    double cells = 1;
    for (const auto& a : axes_) {
        if (!(a.hi > a.lo) || a.bins == 0 || !std::isfinite(a.lo) || !std::isfinite(a.hi))
            throw InputError(fmt::format("bins from {} to {} in {} bins: the range (--range "
                                         "LO:HI) needs finite HI > LO, and at least one bin",
                                         a.lo, a.hi, a.bins));
        inv_width_.push_back(1.0 / a.width());
        cells *= static_cast<double>(a.bins);
    }
    if (cells >= 1.8e19) throw InputError("too many histogram cells");
    dense_ = cells <= static_cast<double>(std::size_t{1} << 22);
    cells_ = dense_ ? static_cast<std::size_t>(cells) : 0;
}

std::uint64_t Binning::cell(const double* x, bool& inside) const {
    std::uint64_t c = 0;
    inside = true;
    for (std::size_t d = 0; d < axes_.size(); ++d) {
        double u = (x[d] - axes_[d].lo) * inv_width_[d];
        if (!(u >= 0) || u >= static_cast<double>(axes_[d].bins)) {
            // x == hi belongs to the last bin
            if (x[d] == axes_[d].hi)
                u = static_cast<double>(axes_[d].bins) - 1;
            else {
                inside = false;
                return 0;
            }
        }
        c = c * axes_[d].bins + static_cast<std::uint64_t>(u);
    }
    return c;
}

std::size_t Binning::index(const double* x) {
    bool inside;
    std::uint64_t c = cell(x, inside);
    if (!inside) return npos;
    if (dense_) return static_cast<std::size_t>(c);
    auto [it, fresh] = sparse_index_.emplace(c, sparse_cells_.size());
    if (fresh) sparse_cells_.push_back(c);
    return it->second;
}

std::size_t Binning::index_of_cell(std::uint64_t c) {
    auto [it, fresh] = sparse_index_.emplace(c, sparse_cells_.size());
    if (fresh) sparse_cells_.push_back(c);
    return it->second;
}

std::size_t Binning::find(const double* x) const {
    bool inside;
    std::uint64_t c = cell(x, inside);
    if (!inside) return npos;
    if (dense_) return static_cast<std::size_t>(c);
    auto it = sparse_index_.find(c);
    return it == sparse_index_.end() ? npos : it->second;
}

std::vector<double> Binning::centre(std::size_t k) const {
    std::uint64_t c = dense_ ? k : sparse_cells_[k];
    std::vector<double> out(axes_.size());
    for (std::size_t d = axes_.size(); d-- > 0;) {
        out[d] = axes_[d].centre(static_cast<std::size_t>(c % axes_[d].bins));
        c /= axes_[d].bins;
    }
    return out;
}

double Binning::volume() const {
    double v = 1;
    for (const auto& a : axes_)
        v *= a.width();
    return v;
}

std::vector<Axis> auto_axes(const std::vector<double>& x, std::size_t dim,
                            const std::vector<std::size_t>& bins) {
    std::vector<double> lo(dim, std::numeric_limits<double>::infinity()),
        hi(dim, -std::numeric_limits<double>::infinity());
    for (std::size_t k = 0; k < x.size(); ++k) {
        lo[k % dim] = std::min(lo[k % dim], x[k]);
        hi[k % dim] = std::max(hi[k % dim], x[k]);
    }
    return auto_axes(lo, hi, bins);
}

std::vector<Axis> auto_axes(const std::vector<double>& lo, const std::vector<double>& hi,
                            const std::vector<std::size_t>& bins) {
    const std::size_t dim = lo.size();
    std::vector<Axis> axes(dim);
    for (std::size_t d = 0; d < dim; ++d) {
        if (!(hi[d] >= lo[d])) throw InputError("no samples to bin");
        std::size_t nb = bins.size() == dim ? bins[d] : (bins.empty() ? 50 : bins[0]);
        if (hi[d] == lo[d]) { // constant variable: one bin of unit width around it
            axes[d] = {lo[d] - 0.5, lo[d] + 0.5, 1};
            continue;
        }
        // The data's range, as numpy.histogram and gmx density take it: the edges at the extremes
        // (the largest sample inside the last bin), so that a uniform density reads uniform in
        // the edge bins too.
        axes[d] = {lo[d], hi[d] + 1e-9 * (hi[d] - lo[d]), nb};
    }
    return axes;
}

std::vector<Axis> bin_axes(const std::vector<double>& x, std::size_t dim,
                           const std::vector<std::size_t>& bins, const std::vector<double>& range,
                           const std::vector<Axis>& axes) {
    return bin_axes(dim, bins, range, axes, [&] { return auto_axes(x, dim, bins); });
}

std::vector<Axis> bin_axes(std::size_t dim, const std::vector<std::size_t>& bins,
                           const std::vector<double>& range, const std::vector<Axis>& axes,
                           const std::function<std::vector<Axis>()>& data_range) {
    if (!axes.empty()) return axes;
    if (bins.size() != 1 && bins.size() != dim)
        throw InputError(fmt::format("bins: {} values for a {}-component variable (one for all, "
                                     "or one per component)",
                                     bins.size(), dim));
    if (range.empty()) return data_range();
    if (range.size() != 2 * dim)
        throw InputError(fmt::format("range: {} LO:HI given for a {}-component variable (one "
                                     "per component)",
                                     range.size() / 2, dim));
    std::vector<Axis> out;
    for (std::size_t d = 0; d < dim; ++d) {
        const double lo = range[2 * d], hi = range[2 * d + 1];
        if (!std::isfinite(lo) || !std::isfinite(hi) || !(hi > lo))
            throw InputError(fmt::format("range {}:{}: finite numbers with HI > LO", lo, hi));
        out.push_back({lo, hi, bins.size() == dim ? bins[d] : bins.front()});
    }
    return out;
}

} // namespace cg::estimators
