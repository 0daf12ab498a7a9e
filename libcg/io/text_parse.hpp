// Small, allocation-free helpers for whitespace-separated text (std::from_chars underneath).
#pragma once

#include <charconv>
#include <cstdint>
#include <string_view>
#include <system_error>

namespace cg::io {

inline bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r'; }

/// Moves `p` over blanks, then returns the next token in [p, end) (empty at the end of the line).
inline std::string_view next_token(const char*& p, const char* end) {
    while (p < end && is_blank(*p)) ++p;
    const char* b = p;
    while (p < end && !is_blank(*p)) ++p;
    return {b, static_cast<std::size_t>(p - b)};
}

/// Parses the whole token as a number; false if it is not one (or has trailing characters).
template <class T> inline bool parse_number(std::string_view tok, T& value) {
    const char* b = tok.data();
    const char* e = b + tok.size();
    if (b < e && *b == '+') ++b;
    auto [ptr, ec] = std::from_chars(b, e, value);
    return ec == std::errc() && ptr == e && b != e;
}

inline std::string_view trim(std::string_view s) {
    while (!s.empty() && (is_blank(s.front()) || s.front() == '\n')) s.remove_prefix(1);
    while (!s.empty() && (is_blank(s.back()) || s.back() == '\n')) s.remove_suffix(1);
    return s;
}

inline bool starts_with(std::string_view s, std::string_view prefix) {
    return s.substr(0, prefix.size()) == prefix;
}

} // namespace cg::io
