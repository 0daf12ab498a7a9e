#include "results/result.hpp"

#include <stdexcept>
#include <utility>

namespace cg::results {

std::vector<double>& Result::add_column(const std::string& name, std::vector<double> values) {
    columns.emplace_back(name, std::move(values));
    return columns.back().second;
}

const std::vector<double>& Result::column(const std::string& name) const {
    for (const auto& [n, v] : columns)
        if (n == name) return v;
    throw std::out_of_range(kind + " result has no column " + name);
}

std::vector<double>& Result::column(const std::string& name) {
    return const_cast<std::vector<double>&>(std::as_const(*this).column(name));
}

bool Result::has_column(const std::string& name) const {
    for (const auto& [n, v] : columns)
        if (n == name) return true;
    return false;
}

double Result::scalar(const std::string& name) const {
    for (const auto& [n, v] : scalars)
        if (n == name) return v;
    throw std::out_of_range(kind + " result has no scalar " + name);
}

const std::vector<std::string>& Result::label(const std::string& name) const {
    for (const auto& [n, v] : labels)
        if (n == name) return v;
    throw std::out_of_range(kind + " result has no labels " + name);
}

std::string Result::note(const std::string& key) const {
    for (const auto& [k, v] : info)
        if (k == key) return v;
    return {};
}

} // namespace cg::results
