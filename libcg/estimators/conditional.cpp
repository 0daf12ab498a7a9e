#include "estimators/conditional.hpp"

#include "core/error.hpp"
#include "estimators/histogram.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>

namespace cg::estimators {

results::Result conditional_average(const mapping::Series& s, const std::vector<double>& a,
                                    std::size_t a_dim, const std::vector<std::string>& a_names,
                                    const ConditionalOptions& o, const std::string& kind) {
    if (a.size() != s.samples() * a_dim)
        throw InputError("the averaged quantity does not match the series");
    Binning bins(bin_axes(s.x, s.dim, o.bins, o.range, o.axes));
    BlockPlan plan = plan_blocks(s);
    const std::size_t B = plan.blocks();
    // Per block and bin: count and sum of each component of A.
    std::vector<std::vector<double>> cnt(B), sum(B);
    std::size_t nb = bins.dense() ? bins.size() : 0;
    auto grow = [&](std::size_t need) {
        if (need <= nb) return;
        nb = need;
        for (std::size_t b = 0; b < B; ++b) {
            cnt[b].resize(nb, 0.0);
            sum[b].resize(nb * a_dim, 0.0);
        }
    };
    for (std::size_t b = 0; b < B; ++b) {
        cnt[b].resize(nb, 0.0);
        sum[b].resize(nb * a_dim, 0.0);
    }
    for (std::size_t t = 0; t < s.frames; ++t) {
        for (std::size_t r = 0; r < s.replicas; ++r) {
            const std::size_t b = plan.block(t, r);
            std::size_t i = t * s.replicas + r;
            std::size_t k = bins.index(&s.x[i * s.dim]);
            if (k == Binning::npos) continue;
            grow(k + 1);
            cnt[b][k] += 1;
            for (std::size_t c = 0; c < a_dim; ++c)
                sum[b][k * a_dim + c] += a[i * a_dim + c];
        }
    }
    nb = bins.size();
    grow(nb);
    results::Result res;
    res.kind = kind;
    res.variable = s.name;
    for (std::size_t d = 0; d < s.dim; ++d)
        res.add_column(s.components[d]);
    std::vector<std::size_t> mean_col(a_dim), err_col(a_dim);
    for (std::size_t c = 0; c < a_dim; ++c) {
        mean_col[c] = res.columns.size();
        res.add_column(a_names[c]);
        err_col[c] = res.columns.size();
        res.add_column(a_names[c] + "_error");
    }
    auto& count = res.add_column("count");
    std::vector<std::string> flags;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (std::size_t k = 0; k < nb; ++k) {
        auto centre = bins.centre(k);
        for (std::size_t d = 0; d < s.dim; ++d)
            res.columns[d].second.push_back(centre[d]);
        double n = 0;
        for (std::size_t b = 0; b < B; ++b)
            n += cnt[b][k];
        count.push_back(n);
        for (std::size_t c = 0; c < a_dim; ++c) {
            double total = 0;
            for (std::size_t b = 0; b < B; ++b)
                total += sum[b][k * a_dim + c];
            double mean = n > 0 ? total / n : nan;
            // Block error of a ratio: jackknife over blocks (handles unequal counts per block).
            double err = nan;
            if (n > 0 && plan.count >= 2) {
                double m = 0, m2 = 0;
                std::size_t used = 0;
                for (std::size_t b = 0; b < B; ++b) {
                    double nr = n - cnt[b][k];
                    if (nr <= 0) continue;
                    double v = (total - sum[b][k * a_dim + c]) / nr;
                    m += v, m2 += v * v;
                    ++used;
                }
                if (used >= 2) {
                    double u = static_cast<double>(used);
                    err = jackknife_sums(m, m2, u);
                }
            }
            res.columns[mean_col[c]].second.push_back(mean);
            res.columns[err_col[c]].second.push_back(err);
        }
        flags.push_back(n == 0                                 ? "empty"
                        : n < static_cast<double>(o.min_count) ? "under-sampled"
                                                               : "ok");
    }
    res.labels.emplace_back("flag", std::move(flags));
    describe_blocks(plan, res);
    return res;
}

results::Result drift(const mapping::Series& s, const ConditionalOptions& o) {
    if (s.xdot.empty())
        throw InputError(s.name + ": no Ẋ (the trajectory has no velocities); use the "
                                  "Kramers-Moyal route from positions");
    std::vector<std::string> names;
    for (const auto& c : s.components)
        names.push_back("drift_" + c);
    auto r = conditional_average(s, s.xdot, s.dim, names, o, "drift");
    r.info.emplace_back("xdot_route", s.xdot_route);
    if (s.even) {
        // Zero-drift check: chi^2 of the drift against 0 over well-sampled bins with errors.
        double chi2 = 0;
        std::size_t dof = 0;
        double worst = 0;
        const auto& flags = r.label("flag");
        for (std::size_t c = 0; c < s.dim; ++c) {
            const auto& v = r.column(names[c]);
            const auto& e = r.column(names[c] + "_error");
            for (std::size_t k = 0; k < v.size(); ++k) {
                if (flags[k] != "ok" || !(e[k] > 0)) continue;
                double z = v[k] / e[k];
                chi2 += z * z;
                worst = std::max(worst, std::abs(z));
                ++dof;
            }
        }
        r.scalars.emplace_back("zero_drift_chi2", chi2);
        r.scalars.emplace_back("zero_drift_dof", static_cast<double>(dof));
        r.scalars.emplace_back("zero_drift_max_sigma", worst);
        // chi^2 with dof degrees of freedom: mean dof, sd sqrt(2 dof); 4 sd is far out.
        bool ok = dof == 0 ||
                  chi2 <= static_cast<double>(dof) + 4 * std::sqrt(2.0 * static_cast<double>(dof));
        r.info.emplace_back("zero_drift_check",
                            dof == 0 ? "not possible (no bin with an error bar)"
                            : ok ? "passed: the drift of this even variable is zero within errors"
                                 : "FAILED: the drift of an even variable is not zero");
        if (!ok)
            r.warnings.push_back(fmt::format(
                "the drift of {} is not zero (chi2 = {:.1f} for {} bins): the data may not be "
                "at equilibrium, or were not read right",
                s.name, chi2, dof));
    }
    return r;
}

} // namespace cg::estimators
