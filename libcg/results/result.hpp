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

} // namespace cg::results
