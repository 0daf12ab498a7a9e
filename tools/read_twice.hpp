// Reading a trajectory twice in chunks (cg omega, drift, average, km, kinetics and analyze): a
// series too large to hold is surveyed by a stream in its first reading and counted in its
// second, in memory flat in the number of frames; under mpirun each rank reads its own share.
#pragma once

#include "command.hpp"
#include "options.hpp"
#include "parallel.hpp"

#include "estimators/canonical.hpp"
#include "estimators/conditional.hpp"
#include "estimators/histogram.hpp"
#include "estimators/kramers_moyal.hpp"
#include "estimators/propagator.hpp"
#include "estimators/transport.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <memory>
#include <utility>
#include <vector>

namespace cg::cli {

/// The files' sizes and modification times, to tell whether they changed between two readings.
std::vector<std::pair<std::uintmax_t, std::filesystem::file_time_type>>
file_states(const std::vector<std::string>& files);

/// A file rewritten or cut since `before` (a file that only grew, a run still writing it, is read
/// to its first reading's frames): an InputError naming it.
void check_unchanged(
    const std::vector<std::string>& files,
    const std::vector<std::pair<std::uintmax_t, std::filesystem::file_time_type>>& before);

/// Whether a command reads its trajectory twice where the series is large: not in-situ (a second
/// reading would run LAMMPS again), and under mpirun only where its stream shares the work among
/// the ranks (`shared`); else the ranks share one reading (VariableOptions::series).
bool may_read_twice(const VariableOptions& var, const std::vector<std::string>& files,
                    const InputOptions& in, bool shared);

/// One result, or several (a scene's), as a list.
inline std::vector<results::Result> as_results(results::Result r) {
    std::vector<results::Result> out;
    out.push_back(std::move(r));
    return out;
}
inline std::vector<results::Result> as_results(std::vector<results::Result> r) {
    return r;
}

/// Several estimators of one series in one pair of readings (a scene's, cg km with --propagator,
/// cg omega and average with --canonical), for read_twice: Omega(x), its canonical route, the
/// drift and <A>^x (and its canonical route) by their streams on X folded into the box where the
/// mapping kept it so (x_wrapped), sharing one survey of it; Kramers-Moyal and the propagator on
/// X as mapped, sharing another; each surveys the first reading and counts the second (the
/// canonical routes a third too). The self-diffusion preset's Green-Kubo takes the first
/// reading alone (with nothing else: one reading). Under mpirun (not with green_kubo, the
/// propagator or a canonical route) each rank takes its share of the frames, the Kramers-Moyal
/// displacements reading on past it.
class EstimatorsStream {
  public:
    struct Named { // the estimators to run (null: not)
        const estimators::HistogramOptions* histogram = nullptr;
        const estimators::CanonicalOptions* canonical = nullptr; // beside the histogram
        const estimators::ConditionalOptions *drift = nullptr, *average = nullptr;
        /// <A>^x by canonical reweighting, at the bins of <A>^x (beside `average`).
        const estimators::CanonicalOptions* average_canonical = nullptr;
        const estimators::KramersMoyalOptions* km = nullptr;
        const estimators::PropagatorOptions* propagator = nullptr;
        const estimators::TransportOptions* gk = nullptr;
    };
    EstimatorsStream(const Named& named, std::size_t frames, const estimators::Ranks* ranks);
    ~EstimatorsStream();
    void survey(const mapping::Series& chunk);
    void between(const mapping::Series& header);
    void count(const mapping::Series& chunk);
    /// The frames read past this rank's share (the Kramers-Moyal lags).
    std::size_t reach() const { return km_ ? km_->reach() : 0; }
    /// Whether the first reading did all (Green-Kubo alone).
    bool once() const { return !binned_survey_ && !km_ && !propagator_; }
    /// After the second reading: whether a third is to come (the canonical routes').
    bool again();
    /// The results in the order of the estimators held whole: Omega, its canonical route, the
    /// drift, <A>^x, its canonical route, Kramers-Moyal, the propagator, Green-Kubo.
    std::vector<results::Result> finish(const mapping::Series& header);

  private:
    const mapping::Series& binned(const mapping::Series& chunk);
    const mapping::Series& head(const mapping::Series& chunk, std::size_t n);

    std::shared_ptr<estimators::SeriesSurvey> binned_survey_;
    std::shared_ptr<estimators::SeriesSurvey> km_survey_; // X as mapped: km and the propagator
    std::unique_ptr<estimators::HistogramStream> histogram_;
    std::unique_ptr<estimators::ConditionalStream> drift_, average_;
    std::unique_ptr<estimators::CanonicalStream> canonical_, average_canonical_;
    int reading_ = 2; // of count()
    std::unique_ptr<estimators::KramersMoyalStream> km_;
    std::unique_ptr<estimators::PropagatorStream> propagator_;
    std::unique_ptr<estimators::TransportStream> gk_;
    std::size_t share_ = 0, counted_ = 0;
    std::vector<std::size_t> km_lags_; // checked in between() on one process
    bool wrapped_ = false;
    mapping::Series view_, head_;
};

// An estimator on a trajectory's variable mapped in chunks: held whole where the series takes
// at most stream_above MB (one reading, `held`), else read twice by the stream that `make` gives
// for the number of frames (survey() of every chunk, then count(), then finish()), the second
// reading quiet (its warnings were said by the first). A stream whose once() says so reads only
// once; one whose again() says so, a third time (count() again). Ẋ is held (and counted in the
// megabytes) only `with_xdot`. Under mpirun it is always read twice, each rank its own range of the
// frames (the stream shares its work among them), and rank 0 reports: the results are empty on the
// others. Returns the results and the series' header.
template <class Stream, class Held>
std::pair<std::vector<results::Result>, mapping::Series> read_twice(
    const VariableOptions& var, const std::vector<std::string>& files, const InputOptions& in,
    const Common& common, results::Provenance& prov, std::size_t stream_above, bool with_xdot,
    const std::function<std::unique_ptr<Stream>(std::size_t, const estimators::Ranks*)>& make,
    const Held& held) {
    const estimators::Ranks* ranks = parallel::ranks();
    const bool parallel = ranks && ranks->parallel();
    // A rank's share: the frames [n k / K, n (k + 1) / K), at least 2 each.
    auto share = [ranks, parallel, &files](std::size_t n) {
        if (!parallel) return std::pair<std::size_t, std::size_t>{0, n};
        if (n < 2 * ranks->size)
            throw InputError(fmt::format("{}: {} frames selected for {} ranks: each rank needs "
                                         "at least 2 (run with fewer ranks)",
                                         files.front(), n, ranks->size));
        return std::pair<std::size_t, std::size_t>{n * ranks->rank / ranks->size,
                                                   n * (ranks->rank + 1) / ranks->size};
    };
    std::size_t expected = 0;
    bool decided = false, holding = true, every_xdot = true;
    std::vector<double> x, xdot, a, wrapped;
    std::unique_ptr<Stream> stream;
    double mb = 0;
    VariableOptions::Stream first{
        [&expected, &share](std::size_t n) {
            expected = n;
            return share(n);
        },
        {256,
         [&](const mapping::Series& c) {
             if (!decided) { // the first chunk gives the shape
                 decided = true;
                 const auto per_frame =
                     static_cast<double>(c.x.size() + (with_xdot ? c.xdot.size() : 0) + c.a.size() +
                                         c.x_wrapped.size()) /
                     static_cast<double>(std::max<std::size_t>(c.frames, 1));
                 mb = 8e-6 * static_cast<double>(expected) * per_frame;
                 holding = !parallel && mb <= static_cast<double>(stream_above);
                 if (!holding) stream = make(expected, ranks);
             }
             if (!holding) return stream->survey(c);
             x.insert(x.end(), c.x.begin(), c.x.end());
             every_xdot = every_xdot && c.xdot.size() == c.x.size();
             if (with_xdot) xdot.insert(xdot.end(), c.xdot.begin(), c.xdot.end());
             a.insert(a.end(), c.a.begin(), c.a.end());
             wrapped.insert(wrapped.end(), c.x_wrapped.begin(), c.x_wrapped.end());
         }},
        false,
        {},
        true,
        true};
    // Under mpirun each rank's warnings go to rank 0, which says each once.
    RankWarnings warnings(parallel);
    const auto states = file_states(files);
    auto s = var.series(files, in, common, prov, &first);
    if (first.declined) {
        // The frames not counted before reading: read once, whole (under mpirun by rank 0
        // alone, the other ranks ended), said where it matters.
        warnings.release(common);
        const double whole =
            8e-6 * static_cast<double>(s.x.size() + (with_xdot ? s.xdot.size() : 0) + s.a.size() +
                                       s.x_wrapped.size());
        if (parallel)
            warn(common, fmt::format("under mpirun, {}: rank 0 reads it alone", first.why));
        else if (whole > static_cast<double>(stream_above))
            warn(common, fmt::format("{}: the series ({:.3g} MB) is held in memory, not streamed",
                                     first.why, whole));
        return {as_results(held(s)), std::move(s)};
    }
    if (holding) {
        s.x = std::move(x);
        // Velocities that stop part way (H5MD) leave no Ẋ, as the series mapped whole.
        if (with_xdot && every_xdot) s.xdot = std::move(xdot);
        s.a = std::move(a);
        s.x_wrapped = std::move(wrapped);
    }
    if (holding) return {as_results(held(s)), std::move(s)};
    // The frames of the first reading: a file that has grown since (a run still writing it) is
    // read to there again. A stream that looks ahead (km's lags) reads past its rank's share.
    VariableOptions::Stream second{[&share, &stream, expected](std::size_t) {
                                       auto range = share(expected);
                                       if constexpr (requires { stream->reach(); })
                                           range.second =
                                               std::min(expected, range.second + stream->reach());
                                       return range;
                                   },
                                   {256, [&stream](const mapping::Series& c) { stream->count(c); }},
                                   false,
                                   {}};
    // A stream that needs the first reading's header before it counts (kinetics: the spacing).
    if constexpr (requires { stream->between(s); }) stream->between(s);
    Common quiet = common;
    quiet.quiet = true;
    results::Provenance again;
    // A stream whose first reading did all (a scene of self-diffusion alone) reads once.
    bool again_needed = true;
    if constexpr (requires { stream->once(); }) again_needed = !stream->once();
    std::size_t readings = 1;
    auto read_again = [&] {
        check_unchanged(files, states);
        (void)var.series(files, in, quiet, again, &second);
        check_unchanged(files, states);
        ++readings;
    };
    if (again_needed) read_again();
    // A stream that reads a third time (the canonical route's grid).
    if constexpr (requires { stream->again(); })
        while (!second.declined && stream->again())
            read_again();
    if (second.declined)
        throw InputError(files.front() +
                         ": the second reading could not be streamed: " + second.why);
    // The stream's own result, with the header of the reading where it takes one (its times).
    std::vector<results::Result> out = [&] {
        if constexpr (requires { stream->finish(s); })
            return as_results(stream->finish(s));
        else
            return as_results(stream->finish());
    }();
    if (parallel) {
        warnings.say(*ranks, common);
        if (ranks->rank != 0) return {{}, std::move(s)};
        s.frames = expected;
        for (auto& r : out)
            r.info.emplace_back("ranks", fmt::format("{} (MPI): each read its share of the "
                                                     "frames twice and summed its counts, rank 0 "
                                                     "reduced them",
                                                     ranks->size));
    }
    for (auto& r : out)
        if (std::none_of(r.info.begin(), r.info.end(),
                         [](const auto& kv) { return kv.first == "memory"; }))
            r.info.emplace_back("memory", fmt::format("streamed: read {} in chunks of 256 frames "
                                                      "(held whole, the series of {} frames x {} "
                                                      "copies would take {:.3g} MB)",
                                                      readings == 1   ? "once"
                                                      : readings == 2 ? "twice"
                                                                      : "three times",
                                                      expected, s.replicas, mb));
    return {std::move(out), std::move(s)};
}

/// read_twice of the estimators `named` on one set of readings (EstimatorsStream).
template <class Held>
std::pair<std::vector<results::Result>, mapping::Series>
read_estimators(const EstimatorsStream::Named& named, const VariableOptions& var,
                const std::vector<std::string>& files, const InputOptions& in, const Common& common,
                results::Provenance& prov, std::size_t stream_above, bool with_xdot,
                const Held& held) {
    return read_twice<EstimatorsStream>(
        var, files, in, common, prov, stream_above, with_xdot,
        [&named](std::size_t n, const estimators::Ranks* ranks) {
            return std::make_unique<EstimatorsStream>(named, n, ranks);
        },
        held);
}

} // namespace cg::cli
