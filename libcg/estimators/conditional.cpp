#include "estimators/conditional.hpp"

#include "core/error.hpp"
#include "estimators/histogram.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>

namespace cg::estimators {

namespace detail {

// Per block of the plan and bin: the count of samples and the sum of each component of A.
struct ConditionalSums {
    std::size_t a_dim, nb;
    std::vector<std::vector<double>> cnt, sum;
    ConditionalSums(std::size_t blocks, std::size_t components, const Binning& bins)
        : a_dim(components), nb(bins.dense() ? bins.size() : 0), cnt(blocks), sum(blocks) {
        for (std::size_t b = 0; b < blocks; ++b) {
            cnt[b].resize(nb, 0.0);
            sum[b].resize(nb * a_dim, 0.0);
        }
    }
    void grow(std::size_t need) {
        if (need <= nb) return;
        nb = need;
        for (std::size_t b = 0; b < cnt.size(); ++b) {
            cnt[b].resize(nb, 0.0);
            sum[b].resize(nb * a_dim, 0.0);
        }
    }
    // Frames first, first + 1, ... of the series: x holds `frames` x replicas x dim values, a
    // as many x a_dim.
    void add(const double* x, const double* a, std::size_t first, std::size_t frames,
             std::size_t replicas, std::size_t dim, Binning& bins, const BlockPlan& plan) {
        for (std::size_t t = 0; t < frames; ++t) {
            for (std::size_t r = 0; r < replicas; ++r) {
                const std::size_t b = plan.block(first + t, r);
                std::size_t i = t * replicas + r;
                std::size_t k = bins.index(&x[i * dim]);
                if (k == Binning::npos) continue;
                grow(k + 1);
                cnt[b][k] += 1;
                for (std::size_t c = 0; c < a_dim; ++c)
                    sum[b][k * a_dim + c] += a[i * a_dim + c];
            }
        }
    }
};

} // namespace detail

namespace {

results::Result conditional_result(const std::string& name,
                                   const std::vector<std::string>& components, Binning& bins,
                                   const BlockPlan& plan, detail::ConditionalSums& sums,
                                   const std::vector<std::string>& a_names,
                                   const ConditionalOptions& o, const std::string& kind) {
    const std::size_t B = plan.blocks(), a_dim = sums.a_dim, dim = components.size();
    const std::size_t nb = bins.size();
    sums.grow(nb);
    const auto& cnt = sums.cnt;
    const auto& sum = sums.sum;
    results::Result res;
    res.kind = kind;
    res.variable = name;
    for (std::size_t d = 0; d < dim; ++d)
        res.add_column(components[d]);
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
    std::vector<double> left_out;
    for (std::size_t k = 0; k < nb; ++k) {
        auto centre = bins.centre(k);
        for (std::size_t d = 0; d < dim; ++d)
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
            // Block error of a ratio: jackknife over blocks (handles unequal counts per block),
            // its squares summed about the leave-one-out values' mean (a sum of squares less
            // the square of the sum would lose the digits of a mean far larger than its error).
            double err = nan;
            if (n > 0 && plan.count >= 2) {
                left_out.clear();
                for (std::size_t b = 0; b < B; ++b) {
                    double nr = n - cnt[b][k];
                    if (nr > 0) left_out.push_back((total - sum[b][k * a_dim + c]) / nr);
                }
                if (left_out.size() >= 2) {
                    const double u = static_cast<double>(left_out.size());
                    double m = 0, ss = 0;
                    for (double v : left_out)
                        m += v;
                    m /= u;
                    for (double v : left_out)
                        ss += (v - m) * (v - m);
                    err = jackknife_ss(ss, u);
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

std::vector<std::string> drift_names(const std::vector<std::string>& components) {
    std::vector<std::string> names;
    for (const auto& c : components)
        names.push_back("drift_" + c);
    return names;
}

// For a variable even under time reversal: chi^2 of the drift against 0 over well-sampled bins
// with errors, and whether it passes.
void check_zero_drift(results::Result& r, const std::string& name,
                      const std::vector<std::string>& names) {
    double chi2 = 0;
    std::size_t dof = 0;
    double worst = 0;
    const auto& flags = r.label("flag");
    for (const auto& n : names) {
        const auto& v = r.column(n);
        const auto& e = r.column(n + "_error");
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
                        : ok     ? "passed: the drift of this even variable is zero within errors"
                                 : "FAILED: the drift of an even variable is not zero");
    if (!ok)
        r.warnings.push_back(fmt::format(
            "the drift of {} is not zero (chi2 = {:.1f} for {} bins): the data may not be "
            "at equilibrium, or were not read right",
            name, chi2, dof));
}

std::string no_xdot(const mapping::Series& s) {
    return (s.source.empty() ? "" : s.source + ": ") + s.name +
           ": no Ẋ (the trajectory has no velocities); use the Kramers-Moyal route from "
           "positions";
}

} // namespace

results::Result conditional_average(const mapping::Series& s, const std::vector<double>& a,
                                    std::size_t a_dim, const std::vector<std::string>& a_names,
                                    const ConditionalOptions& o, const std::string& kind) {
    if (a.size() != s.samples() * a_dim)
        throw InputError("the averaged quantity does not match the series");
    Binning bins(bin_axes(s.x, s.dim, o.bins, o.range, o.axes));
    BlockPlan plan = plan_blocks(s);
    detail::ConditionalSums sums(plan.blocks(), a_dim, bins);
    sums.add(s.x.data(), a.data(), 0, s.frames, s.replicas, s.dim, bins, plan);
    return conditional_result(s.name, s.components, bins, plan, sums, a_names, o, kind);
}

results::Result drift(const mapping::Series& s, const ConditionalOptions& o) {
    if (s.xdot.empty()) throw InputError(no_xdot(s));
    const auto names = drift_names(s.components);
    auto r = conditional_average(s, s.xdot, s.dim, names, o, "drift");
    r.info.emplace_back("xdot_route", s.xdot_route);
    if (s.even) check_zero_drift(r, s.name, names);
    return r;
}

ConditionalStream::ConditionalStream(const ConditionalOptions& o, std::size_t frames, bool drift,
                                     std::size_t tau_megabytes, const Ranks* ranks)
    : o_(o), drift_(drift), survey_(std::make_shared<SeriesSurvey>(frames, tau_megabytes, ranks)) {}

ConditionalStream::ConditionalStream(const ConditionalOptions& o, bool drift,
                                     std::shared_ptr<SeriesSurvey> shared)
    : o_(o), drift_(drift), survey_(std::move(shared)), adds_(false) {}

ConditionalStream::~ConditionalStream() = default;

const std::vector<double>& ConditionalStream::averaged(const mapping::Series& chunk) const {
    const auto& a = drift_ ? chunk.xdot : chunk.a;
    const std::size_t a_dim = drift_ ? chunk.dim : chunk.a_names.size();
    if (drift_ && a.size() != chunk.x.size()) throw InputError(no_xdot(chunk));
    if (a.size() != chunk.frames * chunk.replicas * a_dim)
        throw InputError("the averaged quantity does not match the series");
    return a;
}

void ConditionalStream::survey(const mapping::Series& chunk) {
    if (sums_) throw std::logic_error("ConditionalStream::survey after count");
    (void)averaged(chunk);
    if (!surveyed_) {
        surveyed_ = true;
        a_names_ = drift_ ? drift_names(chunk.components) : chunk.a_names;
        xdot_route_ = chunk.xdot_route;
        even_ = chunk.even;
    }
    if (adds_) survey_->add(chunk);
}

void ConditionalStream::count(const mapping::Series& chunk) {
    const std::size_t dim = survey_->dim(), replicas = survey_->replicas();
    if (!sums_) {
        if (survey_->frames() == 0 || replicas == 0)
            throw InputError("conditional average of an empty series");
        plan_ = survey_->plan(); // under mpirun it also gives the range of every rank's frames
        bins_ = survey_->bins(o_.bins, o_.range, o_.axes);
        sums_ = std::make_unique<detail::ConditionalSums>(plan_.blocks(), a_names_.size(), *bins_);
    }
    const auto& a = averaged(chunk);
    if (chunk.dim != dim || chunk.replicas != replicas ||
        chunk.x.size() != chunk.frames * replicas * dim ||
        a.size() / chunk.frames / replicas != a_names_.size())
        throw std::logic_error("ConditionalStream: chunks of another shape");
    if (counted_ + chunk.frames > survey_->frames())
        throw InputError(fmt::format("{}: the second reading gives more than the {} frames of "
                                     "the first (the file changed in between?)",
                                     chunk.source, survey_->frames()));
    sums_->add(chunk.x.data(), a.data(), survey_->first_frame() + counted_, chunk.frames, replicas,
               dim, *bins_, plan_);
    counted_ += chunk.frames;
}

results::Result ConditionalStream::finish() {
    if (!sums_ || counted_ != survey_->frames())
        throw InputError(fmt::format("the second reading of the series gave {} frames, the first "
                                     "{} (the file changed in between?)",
                                     counted_, survey_->frames()));
    if (survey_->parallel() && !bins_->dense()) {
        // Sparse bins: each rank's cells merged at rank 0.
        auto& c = *sums_;
        c.grow(bins_->size());
        std::vector<std::vector<double>*> arrays;
        std::vector<std::size_t> strides;
        for (std::size_t b = 0; b < c.cnt.size(); ++b)
            arrays.push_back(&c.cnt[b]), arrays.push_back(&c.sum[b]), strides.push_back(1),
                strides.push_back(c.a_dim);
        merge_sparse(*survey_->ranks(), *bins_, arrays, strides);
        if (survey_->ranks()->rank != 0) return {};
        c.nb = bins_->size();
    } else if (survey_->parallel()) {
        // Every rank's counts and sums added at rank 0 (dense bins: the same on every rank).
        auto& c = *sums_;
        c.grow(bins_->size());
        const std::size_t B = c.cnt.size(), nc = c.nb, ns = c.nb * c.a_dim;
        std::vector<double> all(B * (nc + ns));
        for (std::size_t b = 0; b < B; ++b) {
            std::copy(c.cnt[b].begin(), c.cnt[b].end(),
                      all.begin() + static_cast<std::ptrdiff_t>(b * (nc + ns)));
            std::copy(c.sum[b].begin(), c.sum[b].end(),
                      all.begin() + static_cast<std::ptrdiff_t>(b * (nc + ns) + nc));
        }
        survey_->ranks()->sum(all);
        if (survey_->ranks()->rank != 0) return {};
        for (std::size_t b = 0; b < B; ++b) {
            const auto at = all.begin() + static_cast<std::ptrdiff_t>(b * (nc + ns));
            std::copy(at, at + static_cast<std::ptrdiff_t>(nc), c.cnt[b].begin());
            std::copy(at + static_cast<std::ptrdiff_t>(nc),
                      at + static_cast<std::ptrdiff_t>(nc + ns), c.sum[b].begin());
        }
    }
    auto r = conditional_result(survey_->name(), survey_->components(), *bins_, plan_, *sums_,
                                a_names_, o_, drift_ ? "drift" : "conditional-average");
    if (drift_) {
        r.info.emplace_back("xdot_route", xdot_route_);
        if (even_) check_zero_drift(r, survey_->name(), a_names_);
    }
    if (auto note = survey_->tau_note(); !note.empty()) r.info.emplace_back("tau_int", note);
    return r;
}

} // namespace cg::estimators
