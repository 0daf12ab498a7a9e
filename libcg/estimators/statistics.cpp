#include "estimators/statistics.hpp"

#include "estimators/correlation.hpp"

#include "core/error.hpp"

#include <fmt/format.h>

#include <stdexcept>

namespace cg::estimators {

BlockPlan plan_blocks(const mapping::Series& s) {
    return plan_blocks(integrated_time(s.x, s.frames, s.replicas, s.dim), s.frames, s.replicas);
}

BlockPlan plan_blocks(const IntegratedTime& it, std::size_t frames, std::size_t replicas) {
    BlockPlan p;
    p.tau = it.tau;
    p.tau_converged = it.converged;
    // Blocks of at least 10 tau_int frames, and at most 100 blocks: more add little to the
    // error estimate and cost memory (the canonical route keeps sums per block).
    p.length = std::max<std::size_t>(
        {1, static_cast<std::size_t>(std::ceil(10 * p.tau)), (frames + 99) / 100});
    p.time_blocks = frames / p.length;
    p.replicas = std::max<std::size_t>(replicas, 1);
    // Replicas are independent copies: groups of them add independent blocks, up to ~100 in all.
    p.replica_groups = std::min(
        p.replicas, std::max<std::size_t>(1, 100 / std::max<std::size_t>(p.time_blocks, 1)));
    if (p.time_blocks == 0 && p.replica_groups < 2) p.replica_groups = 1;
    p.count = std::max<std::size_t>(p.time_blocks, 1) * p.replica_groups;
    if (p.time_blocks == 0 && p.replica_groups == 1) p.count = 0;
    p.effective_samples = static_cast<double>(frames * replicas) / (2 * p.tau);
    return p;
}

SeriesSurvey::SeriesSurvey(std::size_t frames, std::size_t tau_megabytes, const Ranks* ranks)
    : expected_(frames), tau_megabytes_(tau_megabytes), ranks_(ranks) {}

void SeriesSurvey::add(const mapping::Series& chunk) {
    if (!tau_) {
        name_ = chunk.name;
        components_ = chunk.components;
        dim_ = chunk.dim;
        replicas_ = chunk.replicas;
        lo_.assign(dim_, std::numeric_limits<double>::infinity());
        hi_.assign(dim_, -std::numeric_limits<double>::infinity());
        // As many lags as 3 values a lag of each copy in tau_megabytes allow, at least 64.
        const std::size_t copies =
            std::max<std::size_t>(replicas_, 1) * std::max<std::size_t>(dim_, 1);
        const std::size_t lags =
            std::max<std::size_t>(64, tau_megabytes_ * 1000000 / (24 * copies));
        tau_ = std::make_unique<IntegratedTimeStream>(replicas_, dim_, expected_, lags);
        if (parallel()) {
            // Every rank's shift is rank 0's first frame (a collective on the first chunk).
            std::vector<double> first(copies, 0.0);
            if (chunk.x.size() >= copies)
                std::copy(chunk.x.begin(), chunk.x.begin() + static_cast<std::ptrdiff_t>(copies),
                          first.begin());
            ranks_->broadcast(first);
            tau_->shift_by(first.data());
        }
    }
    if (chunk.dim != dim_ || chunk.replicas != replicas_ ||
        chunk.x.size() != chunk.frames * replicas_ * dim_)
        throw std::logic_error("SeriesSurvey: chunks of another shape");
    for (std::size_t k = 0; k < chunk.x.size(); ++k) {
        const double v = chunk.x[k];
        if (!std::isfinite(v)) throw NumericalError("the series has a value that is not finite");
        lo_[k % dim_] = std::min(lo_[k % dim_], v);
        hi_[k % dim_] = std::max(hi_[k % dim_], v);
    }
    tau_->add(chunk.x.data(), chunk.frames);
    frames_ += chunk.frames;
}

BlockPlan SeriesSurvey::plan() {
    if (!planned_) planned_ = plan_once();
    return *planned_;
}

BlockPlan SeriesSurvey::plan_once() {
    if (!tau_) throw std::logic_error("SeriesSurvey::plan before any chunk");
    total_ = frames_;
    first_ = 0;
    if (!parallel()) {
        const auto it = tau_->finish();
        tau_converged_ = it.converged;
        return plan_blocks(it, frames_, replicas_);
    }
    const auto it = tau_->finish(*ranks_);
    tau_converged_ = it.converged;
    // Every rank's frames and range at rank 0; the first frames, the total and the range back.
    std::vector<double> mine{static_cast<double>(frames_)};
    mine.insert(mine.end(), lo_.begin(), lo_.end());
    mine.insert(mine.end(), hi_.begin(), hi_.end());
    const std::size_t per = mine.size(), K = ranks_->size;
    const auto all = ranks_->gather(mine);
    std::vector<double> agreed(K + 1 + 2 * dim_, 0.0);
    if (ranks_->rank == 0) {
        double first = 0;
        std::vector<double> lo(dim_, std::numeric_limits<double>::infinity()),
            hi(dim_, -std::numeric_limits<double>::infinity());
        for (std::size_t k = 0; k < K; ++k) {
            agreed[k] = first;
            first += all[k * per];
            for (std::size_t c = 0; c < dim_; ++c) {
                lo[c] = std::min(lo[c], all[k * per + 1 + c]);
                hi[c] = std::max(hi[c], all[k * per + 1 + dim_ + c]);
            }
        }
        agreed[K] = first;
        std::copy(lo.begin(), lo.end(), agreed.begin() + static_cast<std::ptrdiff_t>(K + 1));
        std::copy(hi.begin(), hi.end(), agreed.begin() + static_cast<std::ptrdiff_t>(K + 1 + dim_));
    }
    ranks_->broadcast(agreed);
    first_ = static_cast<std::size_t>(agreed[ranks_->rank]);
    total_ = static_cast<std::size_t>(agreed[K]);
    lo_.assign(agreed.begin() + static_cast<std::ptrdiff_t>(K + 1),
               agreed.begin() + static_cast<std::ptrdiff_t>(K + 1 + dim_));
    hi_.assign(agreed.begin() + static_cast<std::ptrdiff_t>(K + 1 + dim_), agreed.end());
    return plan_blocks(it, total_, replicas_);
}

std::unique_ptr<Binning> SeriesSurvey::bins(const std::vector<std::size_t>& bins,
                                            const std::vector<double>& range,
                                            const std::vector<Axis>& axes) const {
    auto b = std::make_unique<Binning>(
        bin_axes(dim_, bins, range, axes, [&] { return auto_axes(lo_, hi_, bins); }));
    if (b->dim() != dim_)
        throw InputError(fmt::format("{} axes for a {}-component variable", b->dim(), dim_));
    return b;
}

void merge_sparse(const Ranks& ranks, Binning& bins,
                  const std::vector<std::vector<double>*>& arrays,
                  const std::vector<std::size_t>& strides) {
    // Each cell as its two 32-bit halves (exact as doubles), then each array's values.
    const auto& cells = bins.cells();
    std::vector<double> mine;
    if (ranks.rank != 0) {
        mine.push_back(static_cast<double>(cells.size()));
        for (auto c : cells)
            mine.push_back(static_cast<double>(c >> 32)),
                mine.push_back(static_cast<double>(c & 0xffffffffu));
        for (std::size_t i = 0; i < arrays.size(); ++i) {
            arrays[i]->resize(cells.size() * strides[i], 0.0);
            mine.insert(mine.end(), arrays[i]->begin(), arrays[i]->end());
        }
    }
    const auto all = ranks.gather(mine);
    if (ranks.rank != 0) return;
    for (std::size_t at = 0; at < all.size();) {
        const auto n = static_cast<std::size_t>(all[at++]);
        std::vector<std::size_t> to(n);
        for (std::size_t k = 0; k < n; ++k, at += 2)
            to[k] = bins.index_of_cell((static_cast<std::uint64_t>(all[at]) << 32) |
                                       static_cast<std::uint64_t>(all[at + 1]));
        for (std::size_t i = 0; i < arrays.size(); ++i) {
            const std::size_t w = strides[i];
            arrays[i]->resize(bins.size() * w, 0.0);
            for (std::size_t k = 0; k < n; ++k)
                for (std::size_t q = 0; q < w; ++q)
                    (*arrays[i])[to[k] * w + q] += all[at + k * w + q];
            at += n * w;
        }
    }
    for (std::size_t i = 0; i < arrays.size(); ++i)
        arrays[i]->resize(bins.size() * strides[i], 0.0);
}

std::string SeriesSurvey::tau_note() const {
    if (!tau_ || tau_converged_ || tau_->max_lag() >= total_ / 2) return {};
    return fmt::format("summed to at most {} lags (streamed), not to the {} of the series held "
                       "whole",
                       tau_->max_lag(), total_ / 2);
}

void describe_blocks(const BlockPlan& plan, results::Result& r) {
    r.scalars.emplace_back("tau_int_frames", plan.tau);
    r.scalars.emplace_back("effective_samples", plan.effective_samples);
    r.scalars.emplace_back("blocks", static_cast<double>(plan.count));
    r.scalars.emplace_back("block_frames", static_cast<double>(std::min(
                                               plan.length, plan.time_blocks ? plan.length : 0)));
    r.scalars.emplace_back("replica_groups", static_cast<double>(plan.replica_groups));
    if (plan.replica_groups > 1)
        r.info.emplace_back(
            "error_blocks",
            fmt::format("{} time blocks x {} groups of replicas (replicas taken as independent)",
                        std::max<std::size_t>(plan.time_blocks, 1), plan.replica_groups));
    if (!plan.tau_converged)
        r.warnings.push_back(
            "the integrated autocorrelation time did not converge: the series is too short for its "
            "correlations, and the error bars are lower bounds");
    if (plan.count < 2)
        r.warnings.push_back("fewer than 2 independent blocks (10 tau_int each): no error bars");
    else if (plan.count < 10)
        r.warnings.push_back(fmt::format(
            "only {} independent blocks: the error bars are themselves uncertain", plan.count));
}

} // namespace cg::estimators
