#include "results/result.hpp"

#include <cmath>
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

RowUse row_use(const Result& r, const std::string& value, const std::string& flag_column,
               std::size_t i) {
    std::string f = "ok";
    for (const auto& [n, rows] : r.labels)
        if (n == flag_column && rows.size() == r.rows() && i < rows.size()) f = rows[i];
    // A plateau-problem bin with neither a short-time estimate nor a two-rate model has its
    // plateau as the value, biased by the slow decay beyond its error (a distance in a liquid:
    // 0.152 +- 0.003 at the barrier for a D of about 0.09).
    auto missing = [&](const char* c) {
        return !r.has_column(c) || !std::isfinite(r.column(c)[i]);
    };
    if (r.kind == "green-kubo-conditional" && f == "plateau-problem" && r.has_column("D_model") &&
        missing("D_model") && missing("D_short_time"))
        return RowUse::biased;
    const bool flag_ok = f == "ok" || f == "plateau-problem" || f == "lag-nonlinear" ||
                         f == "large-extrapolation" || f == "few-error-blocks" ||
                         f == "user-window";
    const double v = r.column(value)[i];
    const double e = r.has_column(value + "_error") ? r.column(value + "_error")[i] : NAN;
    if (!flag_ok || !(v > 0) || !(e > 0) || !std::isfinite(e)) return RowUse::flagged;
    // An error above the value is no value: models drawn from ln D's error spanned factors of
    // e^10 in D (a Green-Kubo two-rate fit of 0.10 +- 0.37).
    if (e > v) return RowUse::undetermined;
    return RowUse::usable;
}

} // namespace cg::results
