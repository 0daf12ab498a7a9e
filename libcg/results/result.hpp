// The output of an estimator: named columns over bins (coordinates, values, errors, flags),
// scalars, provenance and warnings. Writers turn it into JSON, CSV and HDF5.
#pragma once

#include <deque>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace cg::results {

struct Result {
    std::string kind; ///< "histogram", "canonical", "drift", "conditional-average", "kramers-moyal"
    std::string variable; ///< what X is
    /// A deque: add_column keeps earlier columns (and references to them) in place.
    std::deque<std::pair<std::string, std::vector<double>>> columns;
    std::vector<std::pair<std::string, std::vector<std::string>>> labels; ///< per-row text (flags)
    std::vector<std::pair<std::string, double>> scalars;
    std::vector<std::pair<std::string, std::string>> info;
    std::vector<std::string> warnings;

    std::vector<double>& add_column(const std::string& name, std::vector<double> values = {});
    /// The column of that name; throws std::out_of_range naming it.
    const std::vector<double>& column(const std::string& name) const;
    std::vector<double>& column(const std::string& name);
    bool has_column(const std::string& name) const;
    double scalar(const std::string& name) const;
    const std::vector<std::string>& label(const std::string& name) const;
    /// The info entry of that key, or "" when there is none.
    std::string note(const std::string& key) const;
    std::size_t rows() const { return columns.empty() ? 0 : columns.front().second.size(); }
};

/// Whether row i of a binned diffusion coefficient (column `value` with `value`_error, flags in
/// the labels `flag_column`) is a value a model can take, and if not why. cg model and the
/// comparison plots judge by it. Left out: a flag that says there is no value, a value that is
/// not positive or has no error, an error above the value (not determined), and a Green-Kubo
/// bin under the plateau problem whose two-rate model did not fit (its plateau is biased).
enum class RowUse { usable, flagged, undetermined, biased };
RowUse row_use(const Result& r, const std::string& value, const std::string& flag_column,
               std::size_t i);

} // namespace cg::results
