// String helpers for messages: "did you mean" suggestions.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace cg {

/// Levenshtein distance between a and b.
std::size_t edit_distance(std::string_view a, std::string_view b);

/// The candidate nearest to `name` (case-insensitive edit distance); empty if there are none.
std::string nearest(std::string_view name, const std::vector<std::string>& candidates);

} // namespace cg
