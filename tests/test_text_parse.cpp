// The fast decimal parser must give exactly std::from_chars's (correctly rounded) double.
#include "io/text_parse.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <random>

using cg::io::parse_double;

namespace {
void expect_same(const std::string& text) {
    double mine = 0, ref = 0;
    const char* e = text.data() + text.size();
    const char* q = parse_double(text.data(), e, mine);
    const char* b = text[0] == '+' ? text.data() + 1 : text.data();
    auto [r, ec] = std::from_chars(b, e, ref);
    if (ec != std::errc()) {
        EXPECT_EQ(q, nullptr) << text;
        return;
    }
    ASSERT_NE(q, nullptr) << text;
    EXPECT_EQ(q, r) << text;
    EXPECT_EQ(std::memcmp(&mine, &ref, sizeof mine), 0) << text << ": " << mine << " vs " << ref;
}
} // namespace

TEST(TextParse, FastDoubleEqualsFromChars) {
    std::mt19937_64 rng(42);
    std::uniform_real_distribution<double> u(-1, 1);
    std::uniform_int_distribution<int> ex(-30, 30);
    const char* formats[] = {"%g",    "%.6g", "%.9g", "%.12g", "%.15g",  "%.16g",
                             "%.17g", "%e",   "%.3f", "%.10f", "%20.15g"};
    char buf[64];
    for (int k = 0; k < 200000; ++k) {
        double x = u(rng) * std::pow(10.0, ex(rng));
        std::snprintf(buf, sizeof buf, formats[k % std::size(formats)], x);
        std::string s(buf);
        s.erase(0, s.find_first_not_of(' '));
        expect_same(s);
    }
    for (const char* s : {"0",
                          "-0",
                          "0.0",
                          "1.",
                          ".5",
                          "-.5",
                          "+1.5",
                          "1e5",
                          "1E-5",
                          "1e+22",
                          "1e23",
                          "9007199254740993",
                          "12345678901234567890",
                          "0.000000000000000000000000001",
                          "1e-400",
                          "1e400",
                          "nan",
                          "inf",
                          "-",
                          ".",
                          "e5",
                          "1e",
                          "2.5e-17",
                          "123456789012345678",
                          "4.9e-324",
                          "1.7976931348623157e308"})
        expect_same(s);
}
