// Bins of an n-D variable: dense for 1-D and 2-D grids (and any grid of at most 2^22 cells),
// sparse (only occupied bins, by hashing the cell) beyond.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <unordered_map>
#include <vector>

namespace cg::estimators {

struct Axis {
    double lo = 0, hi = 1;
    std::size_t bins = 50;
    double width() const { return (hi - lo) / static_cast<double>(bins); }
    /// Interpolated between the edges, so that a centre at zero is zero (-0.5:0.5 in 2 bins
    /// gives 0 and not 2.8e-17).
    double centre(std::size_t k) const {
        const double f = (static_cast<double>(k) + 0.5) / static_cast<double>(bins);
        const double c = (1 - f) * lo + f * hi;
        return std::abs(c) < 1e-12 * (hi - lo) ? 0.0 : c;
    }
};

class Binning {
  public:
    explicit Binning(std::vector<Axis> axes);
    std::size_t dim() const { return axes_.size(); }
    const std::vector<Axis>& axes() const { return axes_; }
    /// Index of the bin holding x (dim values), or npos when x is outside the grid. Sparse
    /// grids assign indices to cells in the order they are first met.
    std::size_t index(const double* x);
    /// Index without assigning a new one (npos for an unvisited cell).
    std::size_t find(const double* x) const;
    std::size_t size() const { return dense_ ? cells_ : sparse_cells_.size(); }
    bool dense() const { return dense_; }
    /// Centre of bin k (dim values).
    std::vector<double> centre(std::size_t k) const;
    /// Volume of one bin (the product of the widths).
    double volume() const;
    /// Sparse grids: the cells met, in the order of their indices.
    const std::vector<std::uint64_t>& cells() const { return sparse_cells_; }
    /// Sparse grids: the index of a cell (as cell() numbers them), a new one if not yet met.
    std::size_t index_of_cell(std::uint64_t c);
    static constexpr std::size_t npos = static_cast<std::size_t>(-1);

  private:
    std::uint64_t cell(const double* x, bool& inside) const;
    std::vector<Axis> axes_;
    std::vector<double> inv_width_;
    bool dense_ = true;
    std::size_t cells_ = 1;
    std::unordered_map<std::uint64_t, std::size_t> sparse_index_;
    std::vector<std::uint64_t> sparse_cells_;
};

/// Axes covering the data of each component (edges at min and max, max inside the last bin) when
/// lo/hi are not given.
std::vector<Axis> auto_axes(const std::vector<double>& x, std::size_t dim,
                            const std::vector<std::size_t>& bins);
/// The same from the smallest and largest value of each component.
std::vector<Axis> auto_axes(const std::vector<double>& lo, const std::vector<double>& hi,
                            const std::vector<std::size_t>& bins);

/// The axes an estimator bins on: `axes` when given, else `range` (lo, hi per component, the
/// options' form) with `bins`, else the data's range. Throws InputError when `range` or `bins`
/// do not fit `dim` components.
std::vector<Axis> bin_axes(const std::vector<double>& x, std::size_t dim,
                           const std::vector<std::size_t>& bins, const std::vector<double>& range,
                           const std::vector<Axis>& axes);
/// The same with the data's axes made by `data_range` (auto_axes), called only when needed.
std::vector<Axis> bin_axes(std::size_t dim, const std::vector<std::size_t>& bins,
                           const std::vector<double>& range, const std::vector<Axis>& axes,
                           const std::function<std::vector<Axis>()>& data_range);

} // namespace cg::estimators
