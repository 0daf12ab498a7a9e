#include "estimators/transport.hpp"

#include "core/error.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cmath>
#include <numbers>
#include <sstream>

namespace cg::estimators {

namespace {

// Components of one replica become replicas of a 1-D flux (isotropic systems: each Cartesian
// component of each atom, or each off-diagonal stress component, is an equivalent copy). The
// layout frames x replicas x dim is already frames x (replicas * dim) x 1.
mapping::Series pool_components(mapping::Series s) {
    s.replicas *= s.dim;
    s.dim = 1;
    s.components = {"pooled"};
    s.name += " (components pooled)";
    return s;
}

// The shear-viscosity copies of the stress: from Pxy Pxz Pyz alone, or from all six components
// through the traceless symmetric tensor P° (docs/physics.md §4): eta = V / (10 kT) int
// <P°(0):P°(t)> dt = V/kT int (1/10) [2 sum_{a<b} C_ab + sum_a C°_aa]. As a mean over six copies
// that is the off-diagonal components scaled by sqrt(6 * 2/10) and the diagonal of P° by
// sqrt(6/10); for an isotropic fluid each copy then has the correlation of P_xy, and five
// independent components instead of three shrink the error.
mapping::Series stress_copies(mapping::Series s) {
    if (s.dim == 3) return pool_components(std::move(s));
    if (s.dim != 6)
        throw InputError(s.name +
                         ": viscosity takes 3 columns (Pxy Pxz Pyz) or 6 (Pxx Pyy Pzz "
                         "Pxy Pxz Pyz), not " +
                         std::to_string(s.dim));
    const double off = std::sqrt(1.2), diag = std::sqrt(0.6);
    for (std::size_t k = 0; k < s.frames * s.replicas; ++k) {
        double* p = &s.x[k * 6];
        const double mean = (p[0] + p[1] + p[2]) / 3;
        for (int c = 0; c < 3; ++c)
            p[c] = diag * (p[c] - mean), p[3 + c] *= off;
    }
    const std::string name = s.name;
    s = pool_components(std::move(s));
    s.name = name + " (traceless symmetric stress, 5 independent components)";
    return s;
}

// The components along which nothing moves (the z of a 2-D run): every replica's X, or Ẋ, the
// same in every frame as in `first` (the first frame's R x d values). Self-diffusion is the mean
// over the components that move; a frozen one would pull it down by a factor (d - 1) / d without
// a word. Returns the frozen ones' indices.
std::vector<std::size_t> frozen_components(const std::vector<double>& v, std::size_t frames,
                                           std::size_t R, std::size_t d, const double* first) {
    std::vector<std::size_t> out;
    for (std::size_t c = 0; c < d; ++c) {
        bool frozen = true;
        for (std::size_t k = 0; k < frames * R && frozen; ++k)
            frozen = v[k * d + c] == first[(k % R) * d + c];
        if (frozen) out.push_back(c);
    }
    return out;
}

// X and Ẋ of the components `keep` only (all of them: s as it is).
mapping::Series keep_components(mapping::Series s, const std::vector<std::size_t>& keep) {
    const std::size_t d = s.dim, n = s.frames * s.replicas;
    if (keep.size() == d) return s;
    auto select = [&](std::vector<double>& a) {
        if (a.empty()) return;
        std::vector<double> out;
        out.reserve(n * keep.size());
        for (std::size_t k = 0; k < n; ++k)
            for (auto c : keep)
                out.push_back(a[k * d + c]);
        a = std::move(out);
    };
    select(s.x);
    select(s.xdot);
    std::vector<std::string> names;
    for (auto c : keep)
        names.push_back(s.components[c]);
    s.components = names;
    s.dim = keep.size();
    return s;
}

// The components that move, given the frozen ones (none move: all are kept, and the estimator
// says what is missing).
std::vector<std::size_t> moving(std::size_t d, const std::vector<std::size_t>& frozen) {
    std::vector<std::size_t> keep;
    for (std::size_t c = 0; c < d; ++c)
        if (std::find(frozen.begin(), frozen.end(), c) == frozen.end()) keep.push_back(c);
    if (keep.empty() || d < 2) {
        keep.clear();
        for (std::size_t c = 0; c < d; ++c)
            keep.push_back(c);
    }
    return keep;
}

// The Green-Kubo options a transport request asks for.
GreenKuboOptions gk_options(const TransportOptions& o, bool table) {
    GreenKuboOptions go;
    go.max_lag = o.max_lag;
    go.blocks = o.blocks;
    go.prefactor = o.prefactor;
    if (!o.window.empty()) {
        go.window_start = o.window[0];
        go.window_end = o.window[1];
        go.window_source = o.window_source;
    }
    go.invariants = o.invariants;
    go.use_x_as_flux =
        table && (o.flux || o.preset == "viscosity" || o.preset == "thermal-conductivity");
    if (o.route == "einstein") go.route = GreenKuboOptions::Route::einstein;
    go.short_time = o.preset != "self-diffusion";
    go.long_time = o.preset == "self-diffusion";
    return go;
}

// Self-diffusion: D = (1/d) sum_a int <v_a v_a>, the pooled mean over the components that move.
// The atoms of one fluid move together (hydrodynamics): their spread would miss that, time
// blocks do not. `s` (its frames or only its header) becomes the pooled series; `what` and
// `note` say what was computed.
mapping::Series self_diffusion(mapping::Series s, const std::vector<std::size_t>& keep,
                               bool einstein, GreenKuboOptions& go, std::string& what,
                               std::string& note) {
    std::vector<std::string> frozen;
    for (std::size_t c = 0; c < s.dim; ++c)
        if (std::find(keep.begin(), keep.end(), c) == keep.end()) frozen.push_back(s.components[c]);
    s = keep_components(std::move(s), keep);
    const std::string comps = fmt::format("{}", fmt::join(s.components, ""));
    const std::size_t d = s.dim;
    s = pool_components(std::move(s));
    go.independent_replicas = false;
    what = einstein ? fmt::format("self-diffusion coefficient D = (1/{}) dMSD/dtau (Einstein; "
                                  "components {})",
                                  2 * d, comps)
                    : fmt::format("self-diffusion coefficient D = (1/{}) int <v(0).v(t)> dt "
                                  "(components {})",
                                  d, comps);
    if (!frozen.empty())
        note = fmt::format("{} constant in every frame (a {}-D run?): D from {} alone",
                           fmt::join(frozen, ", "), d, comps);
    return s;
}

// The coefficient under its own name, the quantity, the Yeh-Hummer term.
void name_result(results::Result& r, const TransportOptions& o, const std::string& what,
                 const std::string& note) {
    r.info.emplace_back("quantity", what);
    if (!note.empty()) r.warnings.push_back(note);
    // The coefficient under its own name (the D_* scalars are the generic running integral's).
    if (o.preset == "viscosity" || o.preset == "thermal-conductivity") {
        const bool eta = o.preset == "viscosity";
        const std::string c = eta ? "eta" : "kappa";
        r.scalars.emplace_back(c, r.scalar("D_value"));
        r.scalars.emplace_back(c + "_error", r.scalar("D_value_error"));
        r.info.emplace_back(c + "_flag", r.note("D_flag"));
        r.info.emplace_back(
            c + "_unit",
            eta ? "pressure x time, in the units of the columns, --volume and --kT (LAMMPS lj: "
                  "epsilon tau sigma^-3; real and metal mix units: convert as LAMMPS's "
                  "examples/VISCOSITY does)"
                : "energy / (time length temperature) with k_B = 1 in the units of --kT, from the "
                  "columns' units (LAMMPS lj: k_B tau^-1 sigma^-1)");
    }
    if (o.yeh_hummer_eta > 0) {
        // Yeh & Hummer (2004): the periodic images slow diffusion by kT xi / (6 pi eta L).
        const double xi = 2.837298;
        const double shift = o.kT * xi / (6 * std::numbers::pi * o.yeh_hummer_eta * o.box_length);
        for (const char* m : {"D_value", "D_plateau", "D_spectral"})
            r.scalars.emplace_back(std::string(m) + "_infinite_box", r.scalar(m) + shift);
        r.scalars.emplace_back("yeh_hummer_correction", shift);
        r.info.emplace_back(
            "finite_size",
            "D_*_infinite_box = D + kT xi / (6 pi eta L), xi = 2.837298 (cubic box)");
    }
}
} // namespace

void TransportOptions::prepare(mapping::VariableSpec& spec, bool table) const {
    if (route == "einstein" && preset != "none" && preset != "self-diffusion")
        throw InputError("the Einstein route takes positions: preset self-diffusion or none");
    if (preset == "self-diffusion") {
        if (table)
            throw InputError("self-diffusion takes velocities (or positions) from a trajectory, "
                             "not table columns");
        spec.kind = mapping::VariableKind::Position;
        if (spec.components.empty()) spec.components = "xyz";
        // The velocity route needs no positions: they are neither unwrapped nor kept; the
        // Einstein route no velocities.
        spec.positions = route == "einstein";
        spec.velocities = route != "einstein";
    }
    if (preset == "viscosity" || preset == "thermal-conductivity") {
        if (!table) throw InputError(fmt::format("{} needs flux columns (--column ...)", preset));
        if (!(volume > 0) || !(kT > 0))
            throw InputError(fmt::format("{} needs the volume and kT", preset));
    }
    if (yeh_hummer_eta > 0) {
        if (preset != "self-diffusion")
            throw InputError("the Yeh-Hummer term goes with the self-diffusion preset");
        if (!(kT > 0) || !(box_length > 0))
            throw InputError("the Yeh-Hummer term needs kT and the box length");
    }
    if (conditional && preset != "none")
        throw InputError("D(x) goes with a CG variable, not a transport preset");
    if (spec.components.empty()) spec.components = "x";
}

std::vector<results::Result> transport(mapping::Series s, const TransportOptions& o, bool table) {
    const auto& [preset, route, max_lag, blocks, window, prefactor, flux_columns, volume, kT,
                 heat_flux, yeh_hummer_eta, box_length, conditional, in_memory, bins, range,
                 invariants, window_source] = o;
    (void)in_memory; // here the series is whole: in_memory chose this over TransportStream
    GreenKuboOptions go = gk_options(o, table);
    const bool einstein = route == "einstein";
    std::string what = "diffusion tensor", note, memory;
    if (preset == "self-diffusion") {
        // Said as the streamed route says "streamed: ..." (1 MB = 1e6 bytes).
        const char* held = !s.x.empty() && !s.xdot.empty() ? "positions and velocities"
                           : s.xdot.empty()                ? "positions"
                                                           : "velocities";
        memory = fmt::format(
            "held whole: {} frames x {} atoms, {:.3g} MB of {}", s.frames, s.replicas,
            8e-6 * static_cast<double>(s.x.size() + s.xdot.size() + s.x_wrapped.size()), held);
        std::vector<std::size_t> frozen;
        // Judged on what is integrated: the positions (Einstein), else the velocities.
        const std::vector<double>& v = einstein || s.xdot.empty() ? s.x : s.xdot;
        if (s.dim >= 2 && s.frames >= 2 && v.size() >= s.frames * s.replicas * s.dim)
            frozen = frozen_components(v, s.frames, s.replicas, s.dim, v.data());
        const auto keep = moving(s.dim, frozen);
        s = self_diffusion(std::move(s), keep, einstein, go, what, note);
    } else if (preset == "viscosity" || preset == "thermal-conductivity") {
        if (!s.dt && s.time_problem.empty())
            throw InputError(fmt::format(
                "{}: {} needs the time between rows: a time column, or the step column with "
                "--timestep DT",
                s.name, preset));
    }
    if (preset == "viscosity") {
        const bool six = s.dim == 6;
        s = stress_copies(std::move(s));
        go.independent_replicas = false; // the components come from one system
        go.prefactor *= volume / kT;
        what = six ? "shear viscosity eta = V/(10 kT) int <P°(0):P°(t)> dt (P° the traceless "
                     "symmetric stress)"
                   : "shear viscosity eta = V/kT int <P_ab(0) P_ab(t)> dt, off-diagonal "
                     "components pooled";
    } else if (preset == "thermal-conductivity") {
        // kappa = V / (kT^2) (1/d) int <J(0).J(t)> dt with k_B T given as kT in energy units: the
        // columns are J V (LAMMPS) or J.
        s = pool_components(std::move(s));
        go.independent_replicas = false;
        const double v2 = heat_flux == "JV" ? 1.0 / (volume * volume) : 1.0;
        go.prefactor *= volume / (kT * kT) * v2;
        what = fmt::format("thermal conductivity kappa = V/(k_B T^2) (1/3) int <J(0).J(t)> dt "
                           "(columns hold {}; k_B = 1 in the units of kT)",
                           heat_flux == "JV" ? "J*V" : "J");
    }
    // An invariant of cell fields (the total mass: g = 1 in every cell) couples the cells: they
    // become the components of one tensor D_ij between cells instead of pooled replicas.
    if (!invariants.empty() && s.dim == 1 && s.replicas > 1 &&
        s.name.find("cell") != std::string::npos && invariants.front().size() == s.replicas) {
        s.dim = s.replicas;
        s.replicas = 1;
        s.components.clear();
        for (std::size_t c = 0; c < s.dim; ++c)
            s.components.push_back(fmt::format("c{}", c + 1));
        go.independent_replicas = false;
    }
    std::vector<results::Result> out{green_kubo(s, go)};
    name_result(out.front(), o, what, note);
    if (!memory.empty()) out.front().info.emplace_back("memory", memory);
    if (conditional) {
        ConditionalGreenKuboOptions co;
        co.bins = bins;
        co.range = range;
        for (auto& c : green_kubo_conditional(s, go, co))
            out.push_back(std::move(c));
    }
    return out;
}

bool TransportStream::applies(const TransportOptions& o, bool table) {
    return !table && o.preset == "self-diffusion" && !o.conditional && !o.in_memory;
}

TransportStream::TransportStream(const TransportOptions& o, const Ranks* ranks)
    : o_(o), go_(gk_options(o, false)), ranks_(ranks) {
    if (!applies(o, false))
        throw std::logic_error("TransportStream: the self-diffusion preset only");
    go_.independent_replicas = false; // as self_diffusion() sets it
    if (ranks && ranks->parallel() && o.route != "green-kubo")
        throw InputError("the Einstein route runs on one process: run it without mpirun");
}

std::pair<std::size_t, std::size_t> TransportStream::frames_to_read(std::size_t frames) {
    if (!ranks_ || !ranks_->parallel()) return {0, frames};
    const auto range = GreenKuboStream::frames_to_read(frames, go_, *ranks_);
    offset_ = range.first;
    return range;
}

TransportStream::~TransportStream() = default;

void TransportStream::add(const mapping::Series& chunk) {
    const std::size_t R = chunk.replicas, d = chunk.dim, n = chunk.frames * R * d;
    const bool einstein = o_.route == "einstein";
    // What says which components move: what is integrated, as in transport().
    const std::vector<double>& v = !einstein && chunk.xdot.size() == n ? chunk.xdot : chunk.x;
    const bool have = v.size() == n && n > 0;
    if (!gk_) {
        // The components that move, judged on the first chunk (and checked on every later one).
        if (have) first_.assign(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(R * d));
        if (have && d >= 2 && chunk.frames >= 2)
            frozen_ = frozen_components(v, chunk.frames, R, d, first_.data());
        if (ranks_ && ranks_->parallel()) {
            // Rank 0's first frame and judgement on every rank (each checks its own frames).
            std::vector<double> agreed(first_);
            agreed.resize(R * d + d, 0.0);
            for (std::size_t c : frozen_)
                agreed[R * d + c] = 1;
            ranks_->broadcast(agreed);
            first_.assign(agreed.begin(), agreed.begin() + static_cast<std::ptrdiff_t>(R * d));
            frozen_.clear();
            for (std::size_t c = 0; c < d; ++c)
                if (agreed[R * d + c] != 0) frozen_.push_back(c);
        }
        keep_ = moving(d, frozen_);
        if (keep_.size() == d) frozen_.clear();
        mapping::Series header = chunk;
        header.x.clear(), header.xdot.clear(), header.a.clear(), header.frames = 0;
        std::string what, note;
        GreenKuboOptions go = go_;
        header = self_diffusion(std::move(header), keep_, einstein, go, what, note);
        gk_ = std::make_unique<GreenKuboStream>(header, frames_, go, ranks_);
        first_frames_ = chunk.frames;
    }
    if (have)
        for (std::size_t c : frozen_)
            for (std::size_t k = 0; k < chunk.frames * R; ++k)
                if (v[k * d + c] != first_[(k % R) * d + c])
                    throw StreamPlanChanged(fmt::format(
                        "{}: {} {} was the same in each of the first {} frames and changes at "
                        "frame {}",
                        chunk.source, &v == &chunk.xdot ? "velocity" : "position",
                        chunk.components[c], first_frames_, offset_ + seen_ + k / R));
    seen_ += chunk.frames;
    if (frozen_.empty() && chunk.frames > 0) {
        // Pooled, the layout frames x replicas x dim is frames x (replicas dim) x 1 already.
        if (einstein && chunk.x.size() == n)
            return gk_->add_positions(chunk.x.data(), chunk.frames);
        if (!einstein && chunk.xdot.size() == n) return gk_->add(chunk.xdot.data(), chunk.frames);
    }
    // Components left out, or something missing (the stream says what).
    mapping::Series pooled = chunk;
    std::string what, note;
    GreenKuboOptions go = go_;
    pooled = self_diffusion(std::move(pooled), keep_, einstein, go, what, note);
    gk_->add(pooled);
}

std::vector<results::Result> TransportStream::finish(mapping::Series header) {
    if (!gk_) throw InputError(header.source + ": no frame came");
    std::string what, note;
    GreenKuboOptions go = go_;
    header = self_diffusion(std::move(header), keep_, o_.route == "einstein", go, what, note);
    std::vector<results::Result> out{gk_->finish(header)};
    if (ranks_ && ranks_->parallel() && ranks_->rank != 0) return {};
    name_result(out.front(), o_, what, note);
    out.front().info.emplace_back(
        "memory", fmt::format("streamed: {} held {} frames at a time (one time block)",
                              o_.route == "einstein" ? "the displacements" : "the velocities",
                              gk_->block_frames()));
    return out;
}

} // namespace cg::estimators
