#include "estimators/histogram.hpp"

#include "core/error.hpp"
#include "estimators/correlation.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>

namespace cg::estimators {

std::size_t count_1d(const double* x, std::size_t n, std::size_t stride, double lo, double hi,
                     std::size_t bins, std::uint64_t* counts) {
    const double scale = static_cast<double>(bins) / (hi - lo);
    const auto last = static_cast<std::int64_t>(bins) - 1;
    std::size_t inside = 0;
    for (std::size_t k = 0; k < n; ++k) {
        const double v = x[k * stride];
        const double u = (v - lo) * scale;
        // u in [0, bins]: the branch-free clamp puts hi into the last bin.
        if (u >= 0 && u <= static_cast<double>(bins)) {
            auto b = static_cast<std::int64_t>(u);
            counts[b > last ? last : b] += 1;
            ++inside;
        }
    }
    return inside;
}

results::Result histogram(const mapping::Series& s, const HistogramOptions& o) {
    if (s.samples() == 0) throw InputError("histogram of an empty series");
    for (double v : s.x)
        if (!std::isfinite(v)) throw NumericalError("the series has a value that is not finite");
    Binning bins(bin_axes(s.x, s.dim, o.bins, o.range, o.axes));
    if (bins.dim() != s.dim)
        throw InputError(
            fmt::format("{} histogram axes for a {}-component variable", bins.dim(), s.dim));
    BlockPlan plan = plan_blocks(s);

    // Counts per bin, and per block for the errors.
    const std::size_t B = plan.blocks();
    std::vector<std::vector<std::uint64_t>> block_counts(B);
    std::vector<double> samples_in_block(B, 0.0);
    std::vector<std::uint64_t> total;
    std::size_t outside = 0;
    for (std::size_t t = 0; t < s.frames; ++t) {
        for (std::size_t r = 0; r < s.replicas; ++r) {
            const std::size_t b = plan.block(t, r);
            samples_in_block[b] += 1;
            std::size_t k = bins.index(&s.x[(t * s.replicas + r) * s.dim]);
            if (k == Binning::npos) {
                ++outside;
                continue;
            }
            if (k >= total.size()) {
                total.resize(std::max(k + 1, bins.dense() ? bins.size() : k + 1), 0);
            }
            ++total[k];
            auto& bc = block_counts[b];
            if (k >= bc.size()) bc.resize(total.size(), 0);
            ++bc[k];
        }
    }
    const std::size_t nbins = bins.size();
    total.resize(nbins, 0);
    const double N = static_cast<double>(s.samples());
    const double vol = bins.volume();

    results::Result r;
    r.kind = "histogram";
    r.variable = s.name;
    for (std::size_t d = 0; d < s.dim; ++d)
        r.add_column(s.components[d]);
    auto& density = r.add_column("density");
    auto& error = r.add_column("density_error");
    auto& count = r.add_column("count");
    std::vector<std::string> flags;
    for (std::size_t k = 0; k < nbins; ++k) {
        auto c = bins.centre(k);
        for (std::size_t d = 0; d < s.dim; ++d)
            r.columns[d].second.push_back(c[d]);
        double rho = static_cast<double>(total[k]) / (N * vol);
        density.push_back(rho);
        count.push_back(static_cast<double>(total[k]));
        double err = std::numeric_limits<double>::quiet_NaN();
        if (plan.count >= 2) {
            // The spread of the blocks' fractions in the bin, divided by the volume last: the
            // same relative error for any scale of x (squares of densities of 1e-300 vanish).
            double m = 0, m2 = 0;
            for (std::size_t b = 0; b < B; ++b) {
                double v =
                    (k < block_counts[b].size() ? static_cast<double>(block_counts[b][k]) : 0.0) /
                    samples_in_block[b];
                m += v;
                m2 += v * v;
            }
            m /= static_cast<double>(B);
            double var = std::max(0.0, m2 / static_cast<double>(B) - m * m) *
                         static_cast<double>(B) / static_cast<double>(B - 1);
            err = std::sqrt(var / static_cast<double>(B)) / vol;
        }
        error.push_back(err);
        flags.push_back(total[k] == 0 ? "empty" : total[k] < o.min_count ? "under-sampled" : "ok");
    }
    if (o.kT) {
        auto& F = r.add_column("free_energy");
        auto& Fe = r.add_column("free_energy_error");
        for (std::size_t k = 0; k < nbins; ++k) {
            bool usable = total[k] > 0;
            F.push_back(usable ? -*o.kT * std::log(density[k])
                               : std::numeric_limits<double>::quiet_NaN());
            Fe.push_back(usable ? *o.kT * error[k] / density[k]
                                : std::numeric_limits<double>::quiet_NaN());
        }
        r.scalars.emplace_back("kT", *o.kT);
    }
    r.labels.emplace_back("flag", std::move(flags));
    describe_blocks(plan, r);
    r.scalars.emplace_back("samples", N);
    r.scalars.emplace_back("outside", static_cast<double>(outside));
    r.scalars.emplace_back("bin_volume", vol);
    if (outside)
        r.warnings.push_back(fmt::format(
            "{} samples fall outside the histogram range and are not counted", outside));
    r.info.emplace_back("binning", bins.dense() ? "dense" : "sparse (occupied bins only)");
    return r;
}

} // namespace cg::estimators
