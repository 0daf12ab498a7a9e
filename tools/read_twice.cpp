// The helpers of read_twice.hpp.
#include "read_twice.hpp"

namespace cg::cli {

std::vector<std::pair<std::uintmax_t, std::filesystem::file_time_type>>
file_states(const std::vector<std::string>& files) {
    std::vector<std::pair<std::uintmax_t, std::filesystem::file_time_type>> out;
    for (const auto& f : files) {
        std::error_code e1, e2;
        out.emplace_back(std::filesystem::file_size(f, e1),
                         std::filesystem::last_write_time(f, e2));
    }
    return out;
}

void check_unchanged(
    const std::vector<std::string>& files,
    const std::vector<std::pair<std::uintmax_t, std::filesystem::file_time_type>>& before) {
    const auto now = file_states(files);
    for (std::size_t k = 0; k < files.size(); ++k) {
        const bool shorter = now[k].first < before[k].first,
                   rewritten = now[k].first == before[k].first && now[k].second != before[k].second;
        if (shorter || rewritten)
            throw InputError(fmt::format(
                "{}: the file {} between cg's two readings of it (a large series is read twice): "
                "run cg again on the file as it is now, or on a copy that stays",
                files[k], shorter ? "became shorter" : "was written again"));
    }
}

bool may_read_twice(const VariableOptions& var, const std::vector<std::string>& files,
                    const InputOptions& in, bool shared) {
    const auto* ranks = parallel::ranks();
    return (shared || !(ranks && ranks->parallel())) && in.format != "lammps-run" &&
           var.streams(files, in);
}

EstimatorsStream::EstimatorsStream(const Named& named, std::size_t frames,
                                   const estimators::Ranks* ranks) {
    using namespace estimators;
    const bool parallel = ranks && ranks->parallel();
    if (parallel && (named.gk || named.propagator || named.canonical || named.average_canonical))
        throw std::logic_error("EstimatorsStream: green_kubo, the propagator and the canonical "
                               "routes on one process");
    // The binned estimators share the survey of X as they bin it (its range and tau_int: summed
    // once, in one budget of lags).
    if (named.histogram || named.drift || named.average)
        binned_survey_ = std::make_shared<SeriesSurvey>(frames, 256, ranks);
    if (named.histogram)
        histogram_ = std::make_unique<HistogramStream>(*named.histogram, binned_survey_);
    if (named.canonical && named.histogram)
        canonical_ = std::make_unique<CanonicalStream>(*named.canonical, binned_survey_);
    if (named.average_canonical && named.average)
        average_canonical_ =
            std::make_unique<CanonicalStream>(*named.average_canonical, binned_survey_);
    if (named.drift)
        drift_ = std::make_unique<ConditionalStream>(*named.drift, true, binned_survey_);
    if (named.average)
        average_ = std::make_unique<ConditionalStream>(*named.average, false, binned_survey_);
    // Kramers-Moyal and the propagator share the survey of X as mapped (one process).
    if (named.km && named.propagator) {
        km_survey_ = std::make_shared<SeriesSurvey>(frames, 256);
        km_ = std::make_unique<KramersMoyalStream>(*named.km, frames, km_survey_);
        propagator_ = std::make_unique<PropagatorStream>(*named.propagator, km_survey_);
    } else if (named.km) {
        km_ = std::make_unique<KramersMoyalStream>(*named.km, frames, 256, ranks);
    } else if (named.propagator) {
        propagator_ = std::make_unique<PropagatorStream>(*named.propagator, frames);
    }
    if (named.gk) {
        gk_ = std::make_unique<TransportStream>(*named.gk);
        gk_->start(frames);
    }
    km_lags_ = named.km && !parallel ? named.km->lags : std::vector<std::size_t>{};
    share_ = parallel
                 ? frames * (ranks->rank + 1) / ranks->size - frames * ranks->rank / ranks->size
                 : frames;
}

EstimatorsStream::~EstimatorsStream() = default;

void EstimatorsStream::survey(const mapping::Series& chunk) {
    if (binned_survey_) {
        const mapping::Series& b = binned(chunk);
        binned_survey_->add(b);
        if (histogram_) histogram_->survey(b);
        if (canonical_) canonical_->survey(b);
        if (drift_) drift_->survey(b);
        if (average_) average_->survey(b);
        if (average_canonical_) average_canonical_->survey(b);
    }
    if (km_survey_) km_survey_->add(chunk);
    if (km_) km_->survey(chunk);
    if (propagator_) propagator_->survey(chunk);
    if (gk_) gk_->add(chunk);
}

void EstimatorsStream::between(const mapping::Series& header) {
    // Kramers-Moyal's lags checked first, as held whole (its stream checks them later).
    if (!km_lags_.empty()) (void)estimators::checked_lags(km_lags_, header);
    if (propagator_) propagator_->between(header);
}

void EstimatorsStream::count(const mapping::Series& chunk) {
    if (reading_ == 3) { // the canonical routes' grid alone
        const mapping::Series& b = binned(chunk);
        if (canonical_) canonical_->count(b);
        if (average_canonical_) average_canonical_->count(b);
        return;
    }
    if (km_) km_->count(chunk);
    if (propagator_) propagator_->count(chunk);
    // The binned estimators count this rank's share, not the frames read past it.
    const std::size_t take = std::min(chunk.frames, share_ - counted_);
    counted_ += take;
    if (take == 0 || !binned_survey_) return;
    const mapping::Series& b = binned(take == chunk.frames ? chunk : head(chunk, take));
    if (histogram_) histogram_->count(b);
    if (canonical_) canonical_->count(b);
    if (drift_) drift_->count(b);
    if (average_) average_->count(b);
    if (average_canonical_) average_canonical_->count(b);
}

bool EstimatorsStream::again() {
    if (reading_ != 2 || (!canonical_ && !average_canonical_)) return false;
    if (canonical_) (void)canonical_->again();
    if (average_canonical_) (void)average_canonical_->again();
    reading_ = 3;
    return true;
}

std::vector<results::Result> EstimatorsStream::finish(const mapping::Series& header) {
    std::vector<results::Result> out;
    if (histogram_) out.push_back(histogram_->finish());
    if (canonical_) {
        const auto hist = out.back();
        out.push_back(canonical_->finish(&hist));
    }
    if (drift_) out.push_back(drift_->finish());
    if (average_) out.push_back(average_->finish());
    if (average_canonical_) {
        const auto at = out.back().columns.front().second;
        out.push_back(average_canonical_->finish(nullptr, at));
    }
    if (wrapped_)
        for (auto& r : out)
            r.info.emplace_back("unwrapping", "wrapped into the box (each centre folded after its "
                                              "group is made whole)");
    if (km_) out.push_back(km_->finish(header));
    if (propagator_) out.push_back(propagator_->finish());
    if (gk_)
        for (auto& r : gk_->finish(header))
            out.push_back(std::move(r));
    return out;
}

// The chunk the binned estimators take: X folded into the box where the mapping kept it.
const mapping::Series& EstimatorsStream::binned(const mapping::Series& chunk) {
    if (chunk.x_wrapped.empty()) return chunk;
    wrapped_ = true;
    view_ = chunk;
    view_.x.swap(view_.x_wrapped);
    view_.x_wrapped.clear();
    return view_;
}

// The chunk's first `n` frames.
const mapping::Series& EstimatorsStream::head(const mapping::Series& chunk, std::size_t n) {
    head_ = chunk;
    head_.frames = n;
    const std::size_t per = chunk.replicas * chunk.dim;
    for (auto* v : {&head_.x, &head_.xdot, &head_.x_wrapped})
        if (!v->empty()) v->resize(n * per);
    if (!head_.a.empty()) head_.a.resize(n * chunk.replicas * chunk.a_names.size());
    if (!head_.time.empty()) head_.time.resize(n);
    return head_;
}

} // namespace cg::cli
