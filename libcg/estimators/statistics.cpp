#include "estimators/statistics.hpp"

#include "estimators/correlation.hpp"

#include <fmt/format.h>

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
