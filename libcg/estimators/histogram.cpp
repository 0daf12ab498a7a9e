#include "estimators/histogram.hpp"

#include "core/error.hpp"
#include "estimators/correlation.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <stdexcept>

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

namespace detail {

// Counts per bin, and per block of the plan for the errors.
struct HistogramCounts {
    std::vector<std::vector<std::uint64_t>> block;
    std::vector<double> in_block;
    std::vector<std::uint64_t> total;
    std::size_t outside = 0;
    explicit HistogramCounts(std::size_t blocks) : block(blocks), in_block(blocks, 0.0) {}

    // Frames first, first + 1, ... of the series: x holds `frames` x replicas x dim values.
    void add(const double* x, std::size_t first, std::size_t frames, std::size_t replicas,
             std::size_t dim, Binning& bins, const BlockPlan& plan) {
        for (std::size_t t = 0; t < frames; ++t) {
            for (std::size_t r = 0; r < replicas; ++r) {
                const std::size_t b = plan.block(first + t, r);
                in_block[b] += 1;
                std::size_t k = bins.index(&x[(t * replicas + r) * dim]);
                if (k == Binning::npos) {
                    ++outside;
                    continue;
                }
                if (k >= total.size()) {
                    total.resize(std::max(k + 1, bins.dense() ? bins.size() : k + 1), 0);
                }
                ++total[k];
                auto& bc = block[b];
                if (k >= bc.size()) bc.resize(total.size(), 0);
                ++bc[k];
            }
        }
    }
};

} // namespace detail

namespace {

void check_finite(const std::vector<double>& x) {
    for (double v : x)
        if (!std::isfinite(v)) throw NumericalError("the series has a value that is not finite");
}

results::Result histogram_result(const std::string& name,
                                 const std::vector<std::string>& components, std::size_t dim,
                                 double N, Binning& bins, const BlockPlan& plan,
                                 detail::HistogramCounts& c, const HistogramOptions& o) {
    const std::size_t B = plan.blocks();
    auto& total = c.total;
    const std::size_t nbins = bins.size();
    total.resize(nbins, 0);
    const double vol = bins.volume();

    results::Result r;
    r.kind = "histogram";
    r.variable = name;
    for (std::size_t d = 0; d < dim; ++d)
        r.add_column(components[d]);
    auto& density = r.add_column("density");
    auto& error = r.add_column("density_error");
    auto& count = r.add_column("count");
    std::vector<std::string> flags;
    for (std::size_t k = 0; k < nbins; ++k) {
        auto centre = bins.centre(k);
        for (std::size_t d = 0; d < dim; ++d)
            r.columns[d].second.push_back(centre[d]);
        double rho = static_cast<double>(total[k]) / (N * vol);
        density.push_back(rho);
        count.push_back(static_cast<double>(total[k]));
        double err = std::numeric_limits<double>::quiet_NaN();
        if (plan.count >= 2) {
            // The spread of the blocks' fractions in the bin, divided by the volume last: the
            // same relative error for any scale of x (squares of densities of 1e-300 vanish).
            double m = 0, m2 = 0;
            for (std::size_t b = 0; b < B; ++b) {
                double v = (k < c.block[b].size() ? static_cast<double>(c.block[b][k]) : 0.0) /
                           c.in_block[b];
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
    r.scalars.emplace_back("outside", static_cast<double>(c.outside));
    r.scalars.emplace_back("bin_volume", vol);
    if (c.outside)
        r.warnings.push_back(fmt::format(
            "{} samples fall outside the histogram range and are not counted", c.outside));
    r.info.emplace_back("binning", bins.dense() ? "dense" : "sparse (occupied bins only)");
    return r;
}

} // namespace

results::Result histogram(const mapping::Series& s, const HistogramOptions& o) {
    if (s.samples() == 0) throw InputError("histogram of an empty series");
    check_finite(s.x);
    Binning bins(bin_axes(s.x, s.dim, o.bins, o.range, o.axes));
    if (bins.dim() != s.dim)
        throw InputError(
            fmt::format("{} histogram axes for a {}-component variable", bins.dim(), s.dim));
    BlockPlan plan = plan_blocks(s);
    detail::HistogramCounts counts(plan.blocks());
    counts.add(s.x.data(), 0, s.frames, s.replicas, s.dim, bins, plan);
    return histogram_result(s.name, s.components, s.dim, static_cast<double>(s.samples()), bins,
                            plan, counts, o);
}

HistogramStream::HistogramStream(const HistogramOptions& o, std::size_t frames,
                                 std::size_t tau_megabytes, const Ranks* ranks)
    : o_(o), survey_(std::make_shared<SeriesSurvey>(frames, tau_megabytes, ranks)) {}

HistogramStream::HistogramStream(const HistogramOptions& o, std::shared_ptr<SeriesSurvey> shared)
    : o_(o), survey_(std::move(shared)), adds_(false) {}

HistogramStream::~HistogramStream() = default;

void HistogramStream::survey(const mapping::Series& chunk) {
    if (counts_) throw std::logic_error("HistogramStream::survey after count");
    if (adds_) survey_->add(chunk);
}

void HistogramStream::count(const mapping::Series& chunk) {
    const std::size_t dim = survey_->dim(), replicas = survey_->replicas();
    if (!counts_) {
        if (survey_->frames() == 0 || replicas == 0)
            throw InputError("histogram of an empty series");
        plan_ = survey_->plan(); // under mpirun it also gives the range of every rank's frames
        bins_ = survey_->bins(o_.bins, o_.range, o_.axes);
        counts_ = std::make_unique<detail::HistogramCounts>(plan_.blocks());
    }
    if (chunk.dim != dim || chunk.replicas != replicas ||
        chunk.x.size() != chunk.frames * replicas * dim)
        throw std::logic_error("HistogramStream: chunks of another shape");
    if (counted_ + chunk.frames > survey_->frames())
        throw InputError(fmt::format("{}: the second reading gives more than the {} frames of "
                                     "the first (the file changed in between?)",
                                     chunk.source, survey_->frames()));
    counts_->add(chunk.x.data(), survey_->first_frame() + counted_, chunk.frames, replicas, dim,
                 *bins_, plan_);
    counted_ += chunk.frames;
}

results::Result HistogramStream::finish() {
    if (!counts_ || counted_ != survey_->frames())
        throw InputError(fmt::format("the second reading of the series gave {} frames, the first "
                                     "{} (the file changed in between?)",
                                     counted_, survey_->frames()));
    if (survey_->parallel() && !bins_->dense()) {
        // Sparse bins: each rank's cells merged at rank 0 (counts exact as doubles to 2^53).
        const std::size_t B = plan_.blocks();
        auto& c = *counts_;
        std::vector<double> scalars(c.in_block);
        scalars.push_back(static_cast<double>(c.outside));
        survey_->ranks()->sum(scalars);
        std::vector<std::vector<double>> per_bin(B + 1);
        for (std::size_t b = 0; b <= B; ++b) {
            const auto& from = b < B ? c.block[b] : c.total;
            per_bin[b].assign(from.begin(), from.end());
        }
        std::vector<std::vector<double>*> arrays;
        for (auto& v : per_bin)
            arrays.push_back(&v);
        merge_sparse(*survey_->ranks(), *bins_, arrays, std::vector<std::size_t>(B + 1, 1));
        if (survey_->ranks()->rank != 0) return {};
        for (std::size_t b = 0; b <= B; ++b) {
            auto& to = b < B ? c.block[b] : c.total;
            to.assign(per_bin[b].size(), 0);
            for (std::size_t k = 0; k < to.size(); ++k)
                to[k] = static_cast<std::uint64_t>(per_bin[b][k]);
        }
        std::copy(scalars.begin(), scalars.end() - 1, c.in_block.begin());
        c.outside = static_cast<std::size_t>(scalars.back());
    } else if (survey_->parallel()) {
        // Every rank's counts summed at rank 0 (dense bins: the same on every rank; counts are
        // whole numbers, exact as doubles to 2^53).
        const std::size_t B = plan_.blocks(), nb = bins_->size();
        auto& c = *counts_;
        std::vector<double> all(B * nb + B + nb + 1, 0.0);
        for (std::size_t b = 0; b < B; ++b) {
            for (std::size_t k = 0; k < c.block[b].size(); ++k)
                all[b * nb + k] = static_cast<double>(c.block[b][k]);
            all[B * nb + b] = c.in_block[b];
        }
        for (std::size_t k = 0; k < c.total.size(); ++k)
            all[B * nb + B + k] = static_cast<double>(c.total[k]);
        all.back() = static_cast<double>(c.outside);
        survey_->ranks()->sum(all);
        if (survey_->ranks()->rank != 0) return {};
        for (std::size_t b = 0; b < B; ++b) {
            c.block[b].resize(nb);
            for (std::size_t k = 0; k < nb; ++k)
                c.block[b][k] = static_cast<std::uint64_t>(all[b * nb + k]);
            c.in_block[b] = all[B * nb + b];
        }
        c.total.resize(nb);
        for (std::size_t k = 0; k < nb; ++k)
            c.total[k] = static_cast<std::uint64_t>(all[B * nb + B + k]);
        c.outside = static_cast<std::size_t>(all.back());
    }
    auto r = histogram_result(survey_->name(), survey_->components(), survey_->dim(),
                              static_cast<double>(survey_->total_frames() * survey_->replicas()),
                              *bins_, plan_, *counts_, o_);
    if (auto note = survey_->tau_note(); !note.empty()) r.info.emplace_back("tau_int", note);
    return r;
}

} // namespace cg::estimators
