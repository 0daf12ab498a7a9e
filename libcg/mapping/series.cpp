#include "mapping/series.hpp"

#include "core/error.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>

namespace cg::mapping {

namespace {

// Relative rounding of the stored times: 2^-24 when every time is a float32 (xtc, trr, most
// H5MD writers), 0.5 x 10^(1-p) when every time is printed with p significant digits (text
// tables), else the rounding of a double.
double stored_precision(const std::vector<double>& t) {
    if (std::all_of(t.begin(), t.end(),
                    [](double v) { return static_cast<double>(static_cast<float>(v)) == v; }))
        return 0x1p-24;
    char buf[64];
    for (int p = 1; p <= 15; ++p) {
        bool all = true;
        for (double v : t) {
            auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, p);
            double back = 0;
            std::from_chars(buf, r.ptr, back);
            if (back != v) {
                all = false;
                break;
            }
        }
        if (all) return 0.5 * std::pow(10.0, 1 - p);
    }
    return std::numeric_limits<double>::epsilon();
}

} // namespace

TimeSpacing time_spacing(const std::vector<double>& t, const std::string& row) {
    TimeSpacing out;
    const std::size_t n = t.size();
    if (n < 2) return out;
    // The spacing is the slope through the ends: each stored time is off by at most its rounding,
    // so the slope is good to 2 roundings / (n - 1) and every time must lie on the line within
    // twice its rounding (four, for the slope's own error and slack).
    const double dt = (t[n - 1] - t[0]) / static_cast<double>(n - 1);
    double tmax = 0;
    for (double v : t)
        tmax = std::max(tmax, std::abs(v));
    const double strict = 1e-6 * std::abs(dt);
    auto worst = [&](double tol) -> std::size_t {
        for (std::size_t k = 1; k < n; ++k) {
            const double gap = t[k] - t[k - 1];
            if (!(gap > 0) || std::abs(t[k] - (t[0] + static_cast<double>(k) * dt)) > tol ||
                std::abs(gap - dt) > tol + strict)
                return k;
        }
        return 0;
    };
    std::vector<double> gaps(n - 1);
    for (std::size_t k = 1; k < n; ++k)
        gaps[k - 1] = t[k] - t[k - 1];
    std::vector<double> sorted(gaps);
    std::nth_element(sorted.begin(),
                     sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    const double typical = sorted[sorted.size() / 2];
    auto uneven = [&](std::size_t bad) {
        const double gap = t[bad] - t[bad - 1];
        const std::string how =
            gap == 0  ? fmt::format("repeats the time of {} {}", row, bad - 1)
            : gap < 0 ? fmt::format("goes back by {:.9g} from {} {}", -gap, row, bad - 1)
                      : fmt::format("comes {:.9g} after {} {}", gap, row, bad - 1);
        out.problem = fmt::format("the {} times are not evenly spaced: {} {} (t = {:.9g}) {}, "
                                  "where most {}s are {:.9g} apart",
                                  row, row, bad, t[bad], how, row, typical);
        return out;
    };
    // A gap (frames missing, a time repeated) off the typical spacing by half of it is uneven
    // whatever the rounding: it is named before the rounding is looked at.
    for (std::size_t k = 1; k < n; ++k)
        if (!(std::abs(gaps[k - 1] - typical) <= 0.5 * std::abs(typical))) return uneven(k);
    std::size_t bad = dt > 0 ? worst(strict) : 1;
    if (bad != 0 && dt > 0) {
        const double u = stored_precision(t);
        const double tol = std::max(strict, 4 * u * tmax);
        out.resolution = u * tmax;
        if (tol > 0.25 * dt) {
            out.problem = fmt::format(
                "the {} times cannot resolve the spacing: they are stored to {:.2g} relative "
                "precision, about {:.3g} at t = {:.6g}, against {}s {:.6g} apart",
                row, u, u * tmax, tmax, row, dt);
            return out;
        }
        bad = worst(tol);
    }
    if (bad == 0) {
        out.dt = dt;
        return out;
    }
    // The first frame off the typical spacing (the line through the ends can be off everywhere).
    for (std::size_t k = 1; k < n; ++k)
        if (std::abs(t[k] - t[k - 1] - typical) >
            std::max(strict, 4 * stored_precision(t) * tmax)) {
            bad = k;
            break;
        }
    return uneven(bad);
}

std::optional<std::size_t> uneven_step(const std::vector<std::int64_t>& steps) {
    if (steps.size() < 3 ||
        std::any_of(steps.begin(), steps.end(), [](std::int64_t v) { return v < 0; }))
        return std::nullopt;
    const std::int64_t d = steps[1] - steps[0];
    for (std::size_t k = 2; k < steps.size(); ++k)
        if (steps[k] - steps[k - 1] != d) return k;
    return std::nullopt;
}

double time_step(const Series& s) {
    if (s.dt) return *s.dt;
    if (!s.time_problem.empty())
        throw InputError(fmt::format(
            "{}{}: {}; time correlations need evenly spaced samples (select "
            "an evenly spaced part with "
            "--begin/--end; where the steps are even but the times are not, give --timestep DT "
            "to use step x DT; in a scene, [input] begin, end and timestep)",
            s.source.empty() || s.name.find(s.source) != std::string::npos ? "" : s.source + ": ",
            s.name, s.time_problem));
    return 1.0;
}

} // namespace cg::mapping
