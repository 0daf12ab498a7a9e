// Small, allocation-free helpers for whitespace-separated text (std::from_chars underneath).
#pragma once

#include <charconv>
#include <cstdint>
#include <string_view>
#include <system_error>
#include <type_traits>
#include <vector>

namespace cg::io {

inline bool is_blank(char c) {
    return c == ' ' || c == '\t' || c == '\r';
}

/// Moves `p` over blanks, then returns the next token in [p, end) (empty at the end of the line).
inline std::string_view next_token(const char*& p, const char* end) {
    while (p < end && is_blank(*p))
        ++p;
    const char* b = p;
    while (p < end && !is_blank(*p))
        ++p;
    return {b, static_cast<std::size_t>(p - b)};
}

/// The whitespace-separated tokens of s (views into it).
inline std::vector<std::string_view> split_tokens(std::string_view s) {
    std::vector<std::string_view> out;
    const char* p = s.data();
    const char* e = p + s.size();
    for (auto t = next_token(p, e); !t.empty(); t = next_token(p, e))
        out.push_back(t);
    return out;
}

/// Parses a decimal number at [p, e) like std::from_chars (the same, correctly rounded double),
/// faster for the short numbers MD programs print: when the digits fit in 2^53 and the power of
/// ten is at most 22, m * 10^k is one correctly rounded operation (Clinger's fast path); every
/// other input goes to std::from_chars. Returns the end of the number, or nullptr if none.
inline const char* parse_double(const char* p, const char* e, double& value) {
    static constexpr double pow10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                       1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                       1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
    const char* s = p;
    bool negative = false;
    if (s < e && (*s == '-' || *s == '+')) negative = *s++ == '-';
    // Up to 19 digits cannot overflow 64 bits; longer mantissas go to from_chars.
    std::uint64_t m = 0;
    const char* d0 = s;
    while (s < e && static_cast<unsigned>(*s - '0') < 10)
        m = 10 * m + static_cast<unsigned>(*s++ - '0');
    std::ptrdiff_t digits = s - d0;
    int exp10 = 0;
    if (s < e && *s == '.') {
        const char* f0 = ++s;
        while (s < e && static_cast<unsigned>(*s - '0') < 10)
            m = 10 * m + static_cast<unsigned>(*s++ - '0');
        exp10 = -static_cast<int>(s - f0);
        digits += s - f0;
    }
    bool ok = digits > 0 && digits <= 19;
    if (ok && s < e && (*s == 'e' || *s == 'E')) {
        const char* x = s + 1;
        bool eneg = false;
        if (x < e && (*x == '-' || *x == '+')) eneg = *x++ == '-';
        int ev = 0;
        const char* x0 = x;
        while (x < e && static_cast<unsigned>(*x - '0') < 10 && x - x0 < 6)
            ev = 10 * ev + (*x++ - '0');
        ok = x > x0 && !(x < e && static_cast<unsigned>(*x - '0') < 10);
        exp10 += eneg ? -ev : ev;
        s = x;
    }
    if (ok && m <= (std::uint64_t{1} << 53) && exp10 >= -22 && exp10 <= 22) {
        double v = static_cast<double>(m);
        v = exp10 < 0 ? v / pow10[-exp10] : v * pow10[exp10];
        value = negative ? -v : v;
        return s;
    }
    const char* b = (p < e && *p == '+') ? p + 1 : p;
    auto [q, ec] = std::from_chars(b, e, value);
    if (ec != std::errc() || q == b) return nullptr;
    return q;
}

/// Parses the whole token as a number; false if it is not one (or has trailing characters).
template <class T> inline bool parse_number(std::string_view tok, T& value) {
    if constexpr (std::is_same_v<T, double>) {
        const char* end = tok.data() + tok.size();
        return !tok.empty() && parse_double(tok.data(), end, value) == end;
    }
    const char* b = tok.data();
    const char* e = b + tok.size();
    if (b < e && *b == '+') ++b;
    auto [ptr, ec] = std::from_chars(b, e, value);
    return ec == std::errc() && ptr == e && b != e;
}

inline std::string_view trim(std::string_view s) {
    while (!s.empty() && (is_blank(s.front()) || s.front() == '\n'))
        s.remove_prefix(1);
    while (!s.empty() && (is_blank(s.back()) || s.back() == '\n'))
        s.remove_suffix(1);
    return s;
}

inline bool starts_with(std::string_view s, std::string_view prefix) {
    return s.substr(0, prefix.size()) == prefix;
}

} // namespace cg::io
