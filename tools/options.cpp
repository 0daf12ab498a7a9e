#include "options.hpp"

#include "cli.hpp"

#include "core/staged_file.hpp"
#include "io/parts.hpp"
#include "io/text_parse.hpp"
#include "parallel.hpp"
#include "progress.hpp"
#include "results/plot.hpp"
#include "scene.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace cg::cli {

namespace {
CLI::Validator count_validator(long long least, const char* what) {
    return CLI::Validator(
        [least, what](std::string& text) -> std::string {
            long long v = 0;
            if (!io::parse_number(io::trim(text), v) || v < least)
                return fmt::format("'{}' is not {}", text, what);
            return {};
        },
        what);
}
} // namespace

const CLI::Validator& at_least_one() {
    static const CLI::Validator v = count_validator(1, "a whole number of at least 1");
    return v;
}
const CLI::Validator& non_negative_count() {
    static const CLI::Validator v = count_validator(0, "a whole number of at least 0");
    return v;
}
const CLI::Validator& positive_finite() {
    static const CLI::Validator v(
        [](std::string& text) -> std::string {
            double x = 0;
            if (!io::parse_number(io::trim(text), x) || !(x > 0) || !std::isfinite(x))
                return fmt::format("'{}' is not a finite number above 0", text);
            return {};
        },
        "a finite number above 0");
    return v;
}

const estimators::Schema<InputOptions>& input_schema() {
    using estimators::opt;
    using estimators::OptionType;
    using O = InputOptions;
    static const auto schema = [] {
        estimators::Schema<O> s("input", "The input file's format and the frames to visit");
        s.add(&O::format, opt("format", OptionType::text,
                              "Input format, when the file's name and content do not tell")
                              .otherwise("from the name and content"));
        s.add(&O::timestep,
              opt("timestep", OptionType::number,
                  "MD time step, for formats that store only steps (time = step x dt)")
                  .in_unit("time")
                  .above_zero()
                  .otherwise("the file's times"));
        s.add(&O::particles, opt("particles", OptionType::text, "H5MD: the particles group to read")
                                 .otherwise("the first, with a warning when there are several"));
        s.add_at(
            [](O & o) -> auto& { return o.every; },
            opt("every", OptionType::count,
                "lammps-run (in-situ): MD steps between the frames taken, a dump's N")
                .at_least(1)
                .otherwise("required with --format lammps-run"));
        s.add_at(
            [](O & o) -> auto& { return o.from_run; },
            opt("from_run", OptionType::count,
                "lammps-run: the first of the input's run commands to sample (those before, "
                "an equilibration, run unsampled)")
                .at_least(1)
                .otherwise("1, every run"));
        s.add(&O::lammps_args,
              opt("lammps_args", OptionType::text,
                  "lammps-run: LAMMPS command-line arguments, e.g. \"-var T 1.5 -log run.log\"")
                  .otherwise("none (LAMMPS logs to log.lammps, nothing on the screen)"));
        s.add_at(
            [](O & o) -> auto& { return o.selection.begin; },
            opt("begin", OptionType::count, "First frame (0-based index)").otherwise("the first"));
        s.add_at(
            [](O & o) -> auto& { return o.selection.end; },
            opt("end", OptionType::count, "Stop before this frame index").otherwise("the last"));
        s.add_at(
            [](O & o) -> auto& { return o.selection.stride; },
            opt("stride", OptionType::count, "Visit every n-th frame").at_least(1));
        s.add_at(
            [](O & o) -> auto& { return o.selection.time_begin; },
            opt("time_begin", OptionType::number, "First time to visit (needs frame times)")
                .in_unit("time"));
        s.add_at(
            [](O & o) -> auto& { return o.selection.time_end; },
            opt("time_end", OptionType::number, "Last time to visit (needs frame times)")
                .in_unit("time"));
        return s;
    }();
    return schema;
}

void InputOptions::add_to(CLI::App& app) {
    cli = std::make_shared<EstimatorArgs>(input_schema());
    cli->add_to(app);
}

std::vector<std::string> InputOptions::lammps_arguments() const {
    std::vector<std::string> out;
    std::istringstream in(lammps_args);
    for (std::string w; in >> w;)
        out.push_back(w);
    return out;
}

InputOptions InputOptions::given() const {
    InputOptions o = input_schema().make(cli->values());
    o.cli = cli;
    o.resolved = true;
    o.check("--begin", "--end", "--time-begin", "--time-end");
    return o;
}

void InputOptions::check(const std::string& begin, const std::string& end,
                         const std::string& time_begin, const std::string& time_end) const {
    const auto& s = selection;
    if (s.begin && s.end && *s.end <= *s.begin)
        throw InputError(fmt::format("{} {} and {} {}: no frame between them (the end is not "
                                     "included)",
                                     begin, *s.begin, end, *s.end));
    if (s.time_begin && s.time_end && *s.time_end < *s.time_begin)
        throw InputError(fmt::format("{} {:g} and {} {:g}: the end comes before the beginning",
                                     time_begin, *s.time_begin, time_end, *s.time_end));
}

std::unique_ptr<io::Reader> InputOptions::open(const std::vector<std::string>& paths,
                                               const Common& common) const {
    if (format == "lammps-run" && paths.size() > 1)
        throw InputError(fmt::format("{} and {}: --format lammps-run runs one LAMMPS input",
                                     paths[0], paths[1]));
    return io::open_parts(paths, format, open_options(common));
}

io::ReadOptions InputOptions::open_options(const Common& common) const {
    if (cli && !resolved) throw std::logic_error("InputOptions::open before given()");
    io::ReadOptions ro;
    if (timestep > 0) ro.timestep = timestep;
    ro.particle_group = particles;
    ro.warn = [&common](const std::string& m) { warn(common, m); };
    if (format == "lammps-run") {
        ro.lammps_every = every.value_or(0);
        ro.lammps_from_run = from_run.value_or(1);
        ro.lammps_args = lammps_arguments();
    } else if (every || from_run || !lammps_args.empty()) {
        throw InputError(std::string(every      ? "--every"
                                     : from_run ? "--from-run"
                                                : "--lammps-args") +
                         " is for a LAMMPS input run in-situ (--format lammps-run); a file's "
                         "frames are chosen with --stride");
    }
    return ro;
}

} // namespace cg::cli

#include "io/lammps_run.hpp"
#include "io/table.hpp"
#include "io/text_parse.hpp"
#include "io/topology.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cmath>
#include <filesystem>
#include <iostream>

namespace cg::cli {

const estimators::Schema<VariableOptions>& variable_schema() {
    using estimators::opt;
    using estimators::OptionType;
    using O = VariableOptions;
    static const auto schema = [] {
        estimators::Schema<O> s("variable", "What X is: table columns, or a variable of a "
                                            "trajectory");
        s.add(&O::columns,
              opt("column", OptionType::texts,
                  "Table column(s) to use as X (name or 1-based number); several for n-D"));
        s.add(&O::finite_difference, opt("finite_difference", OptionType::flag,
                                         "Table input: Xdot by central differences of the rows"));
        s.add(
            opt("kind", OptionType::choice, "Trajectory variable: position, com, distance or cells")
                .flag_is("--var")
                .one_of({"position", "com", "distance", "cells"}),
            mapping::to_string(mapping::VariableSpec{}.kind), [](O& o, const nlohmann::json& v) {
                o.spec.kind = mapping::parse_variable_kind(v.get<std::string>());
            });
        s.add_at(
            [](O & o) -> auto& { return o.spec.select; },
            opt("select", OptionType::text,
                "Atoms: all, 'type 1 2', 'id 1-10', 'mol 3', 'group NAME'"));
        s.add_at(
            [](O & o) -> auto& { return o.spec.select_b; },
            opt("select_b", OptionType::text, "Second group of a distance"));
        s.add_at(
            [](O & o) -> auto& { return o.spec.components; },
            opt("components", OptionType::text,
                "Components of positions and centres of mass (x, y, z, xyz...); a "
                "transport preset takes its own"));
        s.add_at(
            [](O & o) -> auto& { return o.spec.per_molecule; },
            opt("per_molecule", OptionType::flag,
                "com: one centre of mass per molecule of the selection; distance: one "
                "distance per molecule, between its atoms in select and in select_b"));
        s.add_at(
            [](O & o) -> auto& { return o.spec.index_file; },
            opt("index", OptionType::text, "GROMACS .ndx file for 'group NAME'"));
        s.add_at(
            [](O & o) -> auto& { return o.spec.trajectory_group; },
            opt("trajectory_group", OptionType::text,
                "Index group the trajectory was written from, when it holds part of the "
                "topology's atoms and has no atom ids (e.g. an xtc of one group)"));
        s.add(&O::topology, opt("topology", OptionType::text,
                                "Masses, types and molecules: LAMMPS data file, .tpr or .gro"));
        s.add(&O::atom_style,
              opt("atom_style", OptionType::text,
                  "Atom style of a LAMMPS data file whose Atoms section does not say (full, "
                  "molecular, bond, angle, atomic, charge, ...)"));
        s.add(&O::masses, opt("masses", OptionType::texts,
                              "Mass of an atom type, TYPE=MASS (several), or *=MASS for every "
                              "atom")
                              .flag_is("--mass"));
        s.add(opt("unwrap", OptionType::choice,
                  "auto (image flags, else the file's unwrapped coordinates, else continuity), "
                  "images, continuity, none, or wrap (each centre folded into the box)")
                  .one_of({"auto", "images", "continuity", "none", "wrap"})
                  .otherwise("wrap for omega, drift and average; auto for displacements"),
              nullptr, [](O& o, const nlohmann::json& v) {
                  o.spec.unwrap = mapping::parse_unwrap(v.get<std::string>());
                  o.unwrap_given = true;
              });
        s.add_at(
            [](O & o) -> auto& { return o.spec.cells; },
            opt("cells", OptionType::counts, "cells: grid size NX,NY,NZ").at_least(3).exactly(3));
        s.add(opt("field", OptionType::choice, "cells: mass, momentum (with components) or energy")
                  .one_of({"mass", "momentum", "energy"}),
              mapping::to_string(mapping::VariableSpec{}.field), [](O& o, const nlohmann::json& v) {
                  o.spec.field = mapping::parse_cell_field(v.get<std::string>());
              });
        s.add_at(
            [](O & o) -> auto& { return o.spec.energy_column; },
            opt("energy_column", OptionType::text,
                "cells, energy: per-atom potential energy column (e.g. c_pe)"));
        return s;
    }();
    return schema;
}

std::vector<const estimators::Descriptor*> all_descriptors() {
    std::vector<const estimators::Descriptor*> all = {&input_schema(), &variable_schema()};
    for (const auto* d : estimators::descriptors())
        all.push_back(d);
    return all;
}

void VariableOptions::add_to(CLI::App& app, const std::set<std::string>& only) {
    cli = std::make_shared<EstimatorArgs>(variable_schema());
    std::set<std::string> skip;
    if (!only.empty())
        for (const auto& o : variable_schema().options)
            if (!only.count(o.key)) skip.insert(o.key);
    cli->add_to(app, "", skip);
}

VariableOptions VariableOptions::given() const {
    VariableOptions o = variable_schema().make(cli->values());
    o.wrap_by_default = wrap_by_default;
    o.cli = cli;
    o.resolved = true;
    return o;
}

bool VariableOptions::given(const std::string& key) const {
    return cli && cli->given(key);
}

std::optional<std::size_t> VariableOptions::components_known() const {
    if (!columns.empty()) return columns.size();
    if (spec.kind == mapping::VariableKind::Distance) return 1;
    if (spec.kind == mapping::VariableKind::Position || spec.kind == mapping::VariableKind::Com)
        return spec.components.empty() ? 1 : spec.components.size();
    return std::nullopt;
}

RankWarnings::RankWarnings(bool on) : on_(on) {
    if (on_) before_ = set_warning_sink([this](const std::string& m) { held_.push_back(m); });
}

RankWarnings::~RankWarnings() {
    if (on_) set_warning_sink(before_);
}

void RankWarnings::release(const Common& common) {
    if (!on_) return;
    set_warning_sink(before_), on_ = false;
    for (const auto& m : held_)
        warn(common, m);
}

void RankWarnings::say(const estimators::Ranks& ranks, const Common& common,
                       const std::function<bool(const std::string&)>& drop) {
    if (!on_) return;
    set_warning_sink(before_), on_ = false;
    // A note a run gives once, which each rank gives at its own first frame (--timestep's
    // times in place of the stored ones): rank 0's, the one process's, alone.
    auto once_a_run = [](const std::string& m) {
        const auto k = m.find("in place of the stored times (");
        return k == std::string::npos ? std::string() : m.substr(0, k);
    };
    std::vector<std::string> said;
    for (const auto& m : ranks.gather_text(held_)) {
        const std::string key = once_a_run(m);
        const bool again = std::any_of(said.begin(), said.end(), [&](const std::string& t) {
            return t == m || (!key.empty() && once_a_run(t) == key);
        });
        if (!(drop && drop(m)) && !again) said.push_back(m), warn(common, m);
    }
}

namespace {

// Under mpirun the ranks count the frames of a file at once: each scans its own part of the
// bytes (io::IndexPart), and every rank takes the parts joined as its index. Where the reader
// does not count in parts (gzip, binary formats, whose count is cheap) or the parts do not meet,
// frame_count() scans the whole file on each rank, as without mpirun.
void share_count(io::Reader& reader, const estimators::Ranks& ranks) {
    // Every rank's values, concatenated in rank order, on every rank.
    auto everyone = [&ranks](const std::vector<double>& mine) {
        auto all = ranks.gather(mine);
        std::vector<double> n{static_cast<double>(all.size())};
        ranks.broadcast(n);
        all.resize(static_cast<std::size_t>(n[0]));
        ranks.broadcast(all);
        return all;
    };
    const std::uint64_t size = reader.progress().total;
    const auto start = size ? reader.part_start(size * ranks.rank / ranks.size) : std::nullopt;
    std::vector<std::uint64_t> starts;
    for (double v : everyone({start ? static_cast<double>(*start) : -1.0})) {
        if (v < 0) return;
        starts.push_back(static_cast<std::uint64_t>(v));
    }
    const io::PartRanges ranges = io::part_ranges(starts, size);
    // A part as numbers: ok, from, end, lines, natoms, first and last step, complete, the number
    // of marks, then their offsets, line numbers and times. Doubles hold all of them exactly
    // below 2^53 (a step beyond makes the part not ok).
    std::vector<double> mine;
    if (ranges.from[ranks.rank] < ranges.to[ranks.rank]) {
        const auto p = reader.index_part(ranges.from[ranks.rank], ranges.to[ranks.rank]);
        constexpr double exact = 9007199254740992.0;
        const bool ok = p.ok && std::abs(static_cast<double>(p.first_step)) < exact &&
                        std::abs(static_cast<double>(p.last_step)) < exact;
        mine = {ok ? 1.0 : 0.0,
                static_cast<double>(p.from),
                static_cast<double>(p.end),
                static_cast<double>(p.lines),
                static_cast<double>(p.natoms),
                static_cast<double>(p.first_step),
                static_cast<double>(p.last_step),
                static_cast<double>(p.complete),
                static_cast<double>(p.offsets.size())};
        for (auto v : p.offsets)
            mine.push_back(static_cast<double>(v));
        for (auto v : p.line_numbers)
            mine.push_back(static_cast<double>(v));
        mine.insert(mine.end(), p.times.begin(), p.times.end());
    }
    const auto all = everyone(mine);
    std::vector<io::IndexPart> parts;
    std::size_t at = 0;
    for (std::size_t k = 0; k < ranks.size; ++k) {
        if (ranges.from[k] >= ranges.to[k]) continue;
        if (at + 9 > all.size()) return;
        io::IndexPart p;
        const double* v = all.data() + at;
        p.ok = v[0] == 1.0;
        p.from = static_cast<std::uint64_t>(v[1]);
        p.end = static_cast<std::uint64_t>(v[2]);
        p.lines = static_cast<std::int64_t>(v[3]);
        p.natoms = static_cast<std::size_t>(v[4]);
        p.first_step = static_cast<std::int64_t>(v[5]);
        p.last_step = static_cast<std::int64_t>(v[6]);
        p.complete = static_cast<std::size_t>(v[7]);
        const auto n = static_cast<std::size_t>(v[8]);
        if (at + 9 + 3 * n > all.size()) return;
        for (std::size_t i = 0; i < n; ++i) {
            p.offsets.push_back(static_cast<std::uint64_t>(v[9 + i]));
            p.line_numbers.push_back(static_cast<std::int64_t>(v[9 + n + i]));
            p.times.push_back(v[9 + 2 * n + i]);
        }
        at += 9 + 3 * n;
        parts.push_back(std::move(p));
    }
    (void)reader.join_index(parts); // false: frame_count() scans the whole file
}

// Under mpirun (a command other than the streamed self-diffusion), each rank maps its share of
// the selected frames and rank 0 joins the parts in rank order: a rank's part as numbers, its
// header first (frames, replicas, dim, then the sizes of x, xdot, x_wrapped, a and time). Rank 0
// sends nothing: its part is its own series.
std::vector<double> pack(const mapping::Series& s) {
    std::vector<double> out{
        static_cast<double>(s.frames),      static_cast<double>(s.replicas),
        static_cast<double>(s.dim),         static_cast<double>(s.x.size()),
        static_cast<double>(s.xdot.size()), static_cast<double>(s.x_wrapped.size()),
        static_cast<double>(s.a.size()),    static_cast<double>(s.time.size()),
        static_cast<double>(s.steps.size())};
    std::size_t n = out.size() + s.steps.size();
    for (const auto* v : {&s.x, &s.xdot, &s.x_wrapped, &s.a, &s.time})
        n += v->size();
    out.reserve(n);
    for (const auto* v : {&s.x, &s.xdot, &s.x_wrapped, &s.a, &s.time})
        out.insert(out.end(), v->begin(), v->end());
    for (auto step : s.steps) // exact as doubles to 2^53
        out.push_back(static_cast<double>(step));
    return out;
}

// Rank 0's series `s` with the other ranks' parts (`others`, packed, in rank order) after it. A
// part whose first frame repeats the time of the frame before (a restart's repeated frame at a
// rank's first frame, which one process would have left out with the step it repeats) loses it.
void join_parts(mapping::Series& s, const std::vector<double>& others, std::size_t ranks,
                const Common& common) {
    struct Part {
        std::size_t frames;
        std::array<std::pair<std::size_t, std::size_t>, 6> spans; // offset, size in `others`
    };
    const std::size_t per_frame = s.replicas * s.dim;
    const std::size_t per_a = s.frames > 0 ? s.a.size() / s.frames : 0;
    bool velocities = s.xdot.size() == s.frames * per_frame,
         wrapped = s.x_wrapped.size() == s.frames * per_frame, times = s.time.size() == s.frames,
         steps = !times && s.steps.size() == s.frames;
    std::vector<Part> parts;
    std::size_t at = 0, total = s.frames;
    for (std::size_t r = 1; r < ranks; ++r) {
        if (at + 9 > others.size()) throw std::logic_error("join_parts: a part without its header");
        Part part{};
        part.frames = static_cast<std::size_t>(others[at]);
        const auto replicas = static_cast<std::size_t>(others[at + 1]),
                   dim = static_cast<std::size_t>(others[at + 2]);
        if (replicas != s.replicas || dim != s.dim)
            throw InputError(fmt::format(
                "{}: the frames rank {} read map to {} replicas of {} components, rank 0's to {} "
                "of {}: the atoms of the run change between its parts",
                s.source, r, replicas, dim, s.replicas, s.dim));
        std::size_t offset = at + 9;
        for (std::size_t v = 0; v < 6; ++v) {
            const auto n = static_cast<std::size_t>(others[at + 3 + v]);
            part.spans[v] = {offset, n};
            offset += n;
        }
        at = offset;
        const std::size_t values = part.frames * per_frame;
        velocities = velocities && part.spans[1].second == values;
        wrapped = wrapped && part.spans[2].second == values;
        times = times && part.spans[4].second == part.frames;
        steps = steps && part.spans[5].second == part.frames;
        total += part.frames;
        parts.push_back(part);
    }
    if (!velocities) s.xdot.clear(), s.xdot_route.clear();
    if (!wrapped) s.x_wrapped.clear();
    if (!times) s.time.clear();
    if (!steps) s.steps.clear();
    s.x.reserve(total * per_frame), s.a.reserve(total * per_a);
    if (velocities) s.xdot.reserve(total * per_frame);
    if (wrapped) s.x_wrapped.reserve(total * per_frame);
    if (times) s.time.reserve(total);
    for (std::size_t r = 0; r < parts.size(); ++r) {
        const Part& part = parts[r];
        std::size_t skip = 0;
        if (times && part.frames > 0 && !s.time.empty() &&
            others[part.spans[4].first] == s.time.back()) {
            skip = 1;
            warn(common, fmt::format("{}: the first frame rank {} read repeats the time {} of the "
                                     "frame before (a restarted run's repeated frame): the repeat "
                                     "is left out",
                                     s.source, r + 1, s.time.back()));
        }
        auto append = [&](std::vector<double>& to, std::size_t v, std::size_t per) {
            const auto [offset, n] = part.spans[v];
            const std::size_t from = std::min(n, skip * per);
            to.insert(to.end(), others.begin() + static_cast<std::ptrdiff_t>(offset + from),
                      others.begin() + static_cast<std::ptrdiff_t>(offset + n));
        };
        append(s.x, 0, per_frame);
        if (velocities) append(s.xdot, 1, per_frame);
        if (wrapped) append(s.x_wrapped, 2, per_frame);
        append(s.a, 3, per_a);
        if (times) append(s.time, 4, 1);
        if (steps)
            for (std::size_t k = skip; k < part.frames; ++k)
                s.steps.push_back(static_cast<std::int64_t>(others[part.spans[5].first + k]));
        s.frames += part.frames - skip;
    }
    auto spacing = mapping::time_spacing(s.time);
    if (const auto k = steps ? mapping::uneven_step(s.steps) : std::nullopt)
        spacing.problem = fmt::format(
            "{}: the frames have no times and their steps are unevenly spaced: frame {} of the "
            "selected frames (step {}) comes {} steps after the frame before, the frames before "
            "it {} apart",
            s.source, *k, s.steps[*k], s.steps[*k] - s.steps[*k - 1], s.steps[1] - s.steps[0]);
    s.dt = spacing.dt;
    s.time_problem = spacing.problem;
    if (!spacing.problem.empty())
        warn(common,
             spacing.problem + ": the time correlations (gk, km, kinetics) refuse this series");
    s.ranks = ranks;
}

} // namespace

mapping::Series VariableOptions::series(const std::vector<std::string>& files,
                                        const InputOptions& in, const Common& common,
                                        results::Provenance& provenance, Stream* stream) const {
    if (cli && !resolved) throw std::logic_error("VariableOptions::series before given()");
    if (stream && !streams(files, in))
        throw std::logic_error("VariableOptions::series: this input does not stream");
    if (files.empty()) throw InputError("no input file");
    (void)in.open_options(common); // --every and --lammps-args only with lammps-run
    for (const auto& f : files) {
        io::require_regular_file(f); // before any sniffing opens it
        provenance.add_input(f);
    }
    const std::string& file = files.front();
    // A trajectory format named with --format wins over a table's name (a dump called x.csv).
    const bool trajectory_format = !in.format.empty() && in.format != "xvg" &&
                                   in.format != "lammps-ave-time" && in.format != "csv";
    // Under mpirun (not the streamed self-diffusion, which shares its own work): the ranks
    // share the frames of a trajectory; what they cannot share, rank 0 reads alone.
    const estimators::Ranks* ranks = stream ? nullptr : parallel::ranks();
    const bool shared = ranks && ranks->parallel();
    bool split = shared; // the frames shared out among the ranks
    auto alone = [&](const std::string& why) {
        if (!shared) return;
        if (ranks->rank != 0) throw parallel::RankDone{};
        split = false;
        warn(common, fmt::format("under mpirun, {}: rank 0 reads it alone (the frames are shared "
                                 "out among the ranks for a position, centre of mass or distance "
                                 "of a trajectory, its frames selected by index)",
                                 why));
    };
    using Kind = mapping::VariableKind;
    if (shared) {
        if (in.format == "lammps-run")
            throw InputError(file + ": in-situ, LAMMPS runs in cg's one process: run cg without "
                                    "mpirun");
        else if (!columns.empty() || (!trajectory_format && io::is_table(file)))
            alone(file + " is a table");
        else if (spec.kind != Kind::Position && spec.kind != Kind::Com &&
                 spec.kind != Kind::Distance)
            alone("--var " + mapping::to_string(spec.kind));
    }

    if (in.format == "lammps-run" && !columns.empty()) {
        // In-situ global values (a pressure tensor, a heat flux): the rows a fix ave/time file of
        // the same run would hold.
        if (files.size() > 1)
            throw InputError(fmt::format("{} and {}: --format lammps-run runs one LAMMPS input",
                                         files[0], files[1]));
        std::vector<std::string> wanted = columns;
        for (const auto& a : averaged)
            if (std::find(wanted.begin(), wanted.end(), a) == wanted.end()) wanted.push_back(a);
        const auto ro = in.open_options(common);
        io::LammpsRunOptions lo;
        lo.every = ro.lammps_every;
        lo.from_run = ro.lammps_from_run;
        lo.args = ro.lammps_args;
        lo.global_values = wanted;
        lo.warn = [&common](const std::string& m) { warn(common, m); };
        auto table = io::run_lammps_table(file, lo);
        // --timestep: times are step x dt (as for the frames), for the selection too.
        const auto dt = in.timestep > 0 ? std::optional<double>(in.timestep) : std::nullopt;
        if (dt) table.time_column.reset();
        io::select_rows(table, in.frames(), dt);
        return mapping::map_columns(table, columns, finite_difference, dt, averaged);
    }
    if (!columns.empty() || (!trajectory_format && io::is_table(file))) {
        if (columns.empty()) throw InputError(file + " is a table: give --column NAME");
        if (files.size() > 1)
            throw InputError(fmt::format("{} and {}: several tables; give one (the runs split "
                                         "across files that cg joins are trajectories)",
                                         files[0], files[1]));
        auto table = io::read_table(file, "", [&common](const std::string& m) { warn(common, m); });
        io::select_rows(table, in.frames(),
                        in.timestep > 0 ? std::optional<double>(in.timestep) : std::nullopt);
        auto s = mapping::map_columns(
            table, columns, finite_difference,
            in.timestep > 0 ? std::optional<double>(in.timestep) : std::nullopt, averaged);
        if (table.units.size() == table.names.size()) {
            s.x_unit = table.units[table.index(columns.front())];
            if (table.time_column) s.time_unit = table.units[*table.time_column];
        }
        return s;
    }
    auto spec2 = spec;
    spec2.averaged = averaged;
    if (wrap_by_default && !unwrap_given &&
        (spec2.kind == mapping::VariableKind::Position || spec2.kind == mapping::VariableKind::Com))
        spec2.unwrap = mapping::Unwrap::Wrap;
    for (const auto& m : masses) {
        auto eq = m.find('=');
        std::int32_t type = 0;
        double mass = 0;
        const bool all = eq == 1 && m[0] == '*';
        if (eq == std::string::npos ||
            (!all && !io::parse_number(std::string_view(m).substr(0, eq), type)) ||
            !io::parse_number(std::string_view(m).substr(eq + 1), mass))
            throw InputError(fmt::format(
                "mass {}: write TYPE=MASS (e.g. 1=39.948), or *=MASS for all (--mass, [variable] "
                "masses)",
                m));
        if (!(mass > 0) || !std::isfinite(mass))
            throw InputError(fmt::format("mass {}: the mass must be a finite number above 0 "
                                         "(--mass, [variable] masses)",
                                         m));
        if (all)
            spec2.all_mass = mass;
        else
            spec2.type_masses[type] = mass;
    }
    mapping::check(spec2); // before a file is opened
    if (spec2.kind != mapping::VariableKind::Distance && !spec2.select_b.empty())
        warn(common, fmt::format("--select-b / [variable] select_b '{}' is for --var distance "
                                 "(ignored for {})",
                                 spec2.select_b, mapping::to_string(spec2.kind)));
    // Each rank's warnings are held, and rank 0 says each once (the spacing of the times is
    // judged again on the joined series: a rank's own names its frames from its first).
    const auto* all_ranks = parallel::ranks();
    const bool joined_spacing = stream && stream->joined_spacing && all_ranks &&
                                all_ranks->parallel() && in.format != "lammps-run";
    RankWarnings held(split || joined_spacing);
    std::optional<io::Topology> top;
    if (!topology.empty()) {
        io::TopologyOptions to;
        to.atom_style = atom_style;
        top = io::read_topology(topology, "", to);
        provenance.add_input(topology);
    }
    auto reader = in.open(files, common);
    if (const auto* all = parallel::ranks();
        all && all->parallel() && (stream || split) && in.format != "lammps-run")
        share_count(*reader, *all);
    io::FrameSelection selection = in.frames();
    // Where the frames cannot be counted before they are read, the stream is declined: the
    // series is mapped whole, said in a warning (`advice`: how to make it stream).
    auto decline = [&](const std::string& why, const std::string& advice) {
        if (stream->own_decline) {
            if (const auto* all = parallel::ranks(); all && all->parallel() && all->rank != 0)
                throw parallel::RankDone{};
        } else {
            warn(common, why + ": the series is held in memory, not streamed" + advice);
        }
        stream->declined = true;
        stream->why = why;
        stream = nullptr;
        held.release(common); // rank 0 alone: its own warnings
    };
    const bool by_time = selection.time_begin || selection.time_end;
    if (stream && by_time && in.format == "lammps-run")
        // In-situ, the times of the frames are LAMMPS's as it runs.
        decline(file + ": in-situ, the frames of a selection by time (--time-begin, --time-end) "
                       "are not counted before the run",
                " (leave out an equilibration with --from-run and --begin to stream it)");
    if ((stream || split) && by_time) {
        // A selection by time, made one by index from the frame times in the reader's index
        // (the frame headers it scans to count them): where those are not known or decrease, the
        // frames are not counted before they are read.
        if (const auto by_index = io::by_index(*reader, selection)) {
            selection = *by_index;
        } else {
            const std::string why =
                fmt::format("{}: the times of the frames selected by time (--time-begin, "
                            "--time-end) are not known before they are read, or they decrease",
                            file);
            if (stream) {
                decline(why, "");
            } else {
                if (ranks->rank != 0) throw parallel::RankDone{};
                held.release(common);
                split = false;
                warn(common, fmt::format("under mpirun, {}: rank 0 reads it alone", why));
            }
        }
    }
    if (stream && in.format == "lammps-run") {
        // In-situ, the frames are counted from the input's runs (after those before the first
        // sampled one have run).
        try {
            (void)reader->frame_count();
        } catch (const io::FramesNotKnownAhead& e) {
            decline(e.what(), " (write the later runs' steps as numbers to stream it)");
        }
    }
    if (stream || split) {
        // The frames [begin, end) with the stride, counted from the reader's index (a scan of
        // the file's frame headers, kept for the seeks).
        const std::size_t n = reader->frame_count();
        const std::size_t stride = std::max<std::size_t>(selection.stride, 1);
        const std::size_t b = selection.begin.value_or(0),
                          e = std::min(selection.end.value_or(n), n);
        const std::size_t count = e > b ? (e - b + stride - 1) / stride : 0;
        if (count == 0 && n == 0)
            throw FormatError(Place{file, 0, -1, 0},
                              "no complete frame: the file is cut off within its first frame");
        if (count == 0)
            throw InputError(fmt::format("{}: no frame selected (the run has {} frames)", file, n));
        if (split && count < 2 * ranks->size)
            throw InputError(fmt::format("{}: {} frames selected for {} ranks: each rank needs "
                                         "at least 2 (run with fewer ranks)",
                                         file, count, ranks->size));
        // A rank's share: the selected frames [count k / K, count (k + 1) / K).
        const auto [first, last] = stream ? stream->start(count)
                                          : std::pair{count * ranks->rank / ranks->size,
                                                      count * (ranks->rank + 1) / ranks->size};
        if (first > 0 || last < count) {
            // Selected frames [first, last): file frames b + first stride, ..., b + (last - 1)
            // stride. The last part reads on to the end, as one process does (a frame cut off
            // there is warned of).
            selection.begin = b + first * stride;
            if (last < count)
                selection.end = last > first ? b + (last - 1) * stride + 1 : b + first * stride;
        }
        if (((stream && all_ranks && all_ranks->parallel()) || split) && first > 0 &&
            last > first + 1 && !reader->in_order_only()) {
            // One process leaves out a frame that repeats the step of the selected frame before
            // it (a run continued into the same dump): at a rank's first frame the rank reads
            // the frame before to find it, and leaves it out too (the reading seeks to its
            // first frame again). A file read only in order (gzip) keeps it, flagged by the
            // times joined.
            Frame before, at;
            reader->seek(b + (first - 1) * stride);
            const bool got = reader->next(before);
            reader->seek(b + first * stride);
            if (got && reader->next(at) && at.step >= 0 && at.step == before.step) {
                warn(common, fmt::format("{}: frame {} repeats step {} of the frame before (a run "
                                         "continued into the same file?): the repeat is left out",
                                         reader->locate(b + first * stride).first,
                                         reader->locate(b + first * stride).second, at.step));
                selection.begin = b + (first + 1) * stride;
            }
        }
    }
    ProgressLine progress(common, files.size() > 1 ? fmt::format("reading {} parts", files.size())
                                                   : "reading " + file);
    auto s = mapping::map_trajectory(
        *reader, selection, spec2, top ? &*top : nullptr,
        [&common](const std::string& m) { warn(common, m); },
        [&progress](std::size_t n, std::uint64_t done, std::uint64_t total) {
            progress(n, done, total);
        },
        stream ? &stream->chunks : nullptr);
    // The end, for a progress callback (the terminal's line is cleared).
    if (const auto p = reader->progress(); p.total > 0) progress(s.frames, p.total, p.total);
    const auto& info = reader->info();
    if (spec2.kind != mapping::VariableKind::Cells) {
        const bool lj = info.units == "lj";
        s.x_unit = lj ? "σ" : info.length_unit;
        s.time_unit = lj ? "τ" : info.time_unit;
    }
    // Positions unwrapped by continuity start from a rank's first frame: they would differ from
    // one process's by whole boxes and jump at the joins, and a group would be made whole at
    // another frame (a single atom folded into the box, or in a distance, does not depend on
    // the frames before). Every rank meets it.
    if ((split || joined_spacing) && s.follows_frames)
        throw InputError(fmt::format(
            "{}: under mpirun each rank unwraps the positions of its own frames, and "
            "unwrapping by continuity needs every frame before: write image flags (LAMMPS: "
            "dump ... ix iy iz), or run without mpirun",
            file));
    const std::string spacing = ": the time correlations (gk, km, kinetics) refuse this series";
    auto about_spacing = [&spacing](const std::string& m) {
        return m.size() >= spacing.size() &&
               m.compare(m.size() - spacing.size(), spacing.size(), spacing) == 0;
    };
    if (joined_spacing && stream) {
        // Each rank judged the spacing of its own frames, from its first, and none the joins:
        // rank 0 judges every rank's times (else steps) joined, as one process would.
        held.say(*all_ranks, common, about_spacing);
        std::vector<double> mine;
        if (all_ranks->rank != 0) {
            mine = {static_cast<double>(s.frames), static_cast<double>(s.time.size()),
                    static_cast<double>(s.steps.size())};
            mine.insert(mine.end(), s.time.begin(), s.time.end());
            for (std::size_t k = 0; k < s.steps.size(); ++k) // exact as doubles to 2^53
                mine.push_back(static_cast<double>(s.steps[k])),
                    mine.push_back(static_cast<double>(s.step_index[k]));
        }
        const auto others = all_ranks->gather(mine);
        if (all_ranks->rank == 0) {
            mapping::Series joined;
            joined.frames = s.frames, joined.time = s.time, joined.steps = s.steps;
            joined.step_index = s.step_index;
            bool times = s.time.size() == s.frames, steps = s.steps.size() == s.frames;
            for (std::size_t at = 0; at + 3 <= others.size();) {
                const auto n = static_cast<std::size_t>(others[at]),
                           nt = static_cast<std::size_t>(others[at + 1]),
                           ns = static_cast<std::size_t>(others[at + 2]);
                at += 3;
                times = times && nt == n, steps = steps && ns == n;
                joined.time.insert(joined.time.end(),
                                   others.begin() + static_cast<std::ptrdiff_t>(at),
                                   others.begin() + static_cast<std::ptrdiff_t>(at + nt));
                at += nt;
                for (std::size_t k = 0; k < ns; ++k, at += 2)
                    joined.steps.push_back(static_cast<std::int64_t>(others[at])),
                        joined.step_index.push_back(static_cast<std::size_t>(others[at + 1]));
                joined.frames += n;
            }
            if (!times) joined.time.clear();
            if (!steps) joined.steps.clear(), joined.step_index.clear();
            mapping::judge_spacing(joined, *reader,
                                   [&common](const std::string& m) { warn(common, m); });
            s.time = std::move(joined.time), s.steps = std::move(joined.steps);
            s.step_index = std::move(joined.step_index);
            s.dt = joined.dt, s.time_problem = joined.time_problem;
        }
    }
    if (split) {
        held.say(*ranks, common, about_spacing);
        const std::vector<double> others =
            ranks->gather(ranks->rank == 0 ? std::vector<double>{} : pack(s));
        if (ranks->rank != 0) throw parallel::RankDone{};
        join_parts(s, others, ranks->size, common);
    }
    return s;
}

bool VariableOptions::streams(const std::vector<std::string>& files, const InputOptions& in) const {
    if (files.empty() || !columns.empty()) return false;
    // Not a FIFO or a folder (series() says what is wrong; sniffing a FIFO would block).
    for (const auto& f : files) {
        std::error_code ec;
        if (!std::filesystem::is_regular_file(f, ec)) return false;
    }
    const bool trajectory_format = !in.format.empty() && in.format != "xvg" &&
                                   in.format != "lammps-ave-time" && in.format != "csv";
    if (!trajectory_format && io::is_table(files.front())) return false;
    using K = mapping::VariableKind;
    return (spec.kind == K::Position || spec.kind == K::Com || spec.kind == K::Distance);
}

namespace {
std::map<const CLI::Option*, const estimators::OptionSpec*>& specs_declared() {
    static std::map<const CLI::Option*, const estimators::OptionSpec*> m;
    return m;
}
} // namespace

const estimators::OptionSpec* option_spec(const CLI::Option* option) {
    auto it = specs_declared().find(option);
    return it == specs_declared().end() ? nullptr : it->second;
}

namespace {
std::string cli_type_name(const estimators::OptionSpec& s) {
    using estimators::OptionType;
    switch (s.type) {
    case OptionType::count:
        return "N";
    case OptionType::counts:
        return "N[,N...]";
    case OptionType::number:
        return "X";
    case OptionType::numbers:
        return s.size == 2 ? "X,X" : "X[,X...]";
    case OptionType::interval:
    case OptionType::intervals:
        return "LO:HI";
    case OptionType::vectors:
        return "X,X,...";
    case OptionType::choice: {
        std::string c;
        for (const auto& v : s.choices)
            c += (c.empty() ? "" : ",") + v;
        return "{" + c + "}";
    }
    default:
        return "TEXT";
    }
}
} // namespace

void forget_option_specs() {
    specs_declared().clear();
}

nlohmann::json scene_values(const Scene& scene, const estimators::Descriptor& d) {
    nlohmann::json out = nlohmann::json::object();
    const char* section = d.name.c_str();
    for (const auto& spec : d.options) {
        auto v = scene.json_value(section, spec.key.c_str());
        if (!v) {
            if (spec.required && scene.has(section))
                throw InputError(fmt::format("{}: [{}] needs {} ({})", scene.path(), d.name,
                                             spec.key, spec.help));
            continue;
        }
        out[spec.key] = estimators::check(
            spec, v->first,
            fmt::format("{}, line {}: [{}] {}", scene.path(), v->second, d.name, spec.key));
    }
    return out;
}

void EstimatorArgs::add_to(CLI::App& app, const std::string& prefix,
                           const std::set<std::string>& skip,
                           const std::map<std::string, std::string>& rename) {
    using estimators::OptionType;
    for (const auto& spec : descriptor->options) {
        if (skip.count(spec.key)) continue;
        std::string flag = spec.cli_flag();
        // A renamed option is a switch with a value (km's --propagator 10,20,40): absent, it
        // is off, so it shows no default.
        const bool renamed = rename.count(spec.key) > 0;
        if (renamed)
            flag = rename.at(spec.key);
        else if (!prefix.empty())
            flag = "--" + prefix + flag.substr(2);
        std::string help = spec.help;
        if (!spec.unit.empty()) help += ", in " + spec.unit;
        if (renamed)
            help = "Also " + descriptor->summary + ", with these " + spec.key + ": " + help;
        if (spec.type != OptionType::flag && !renamed) {
            const std::string d = spec.default_text();
            if (d != "none") help += "; default: " + d;
        }
        CLI::Option* opt = nullptr;
        if (spec.type == OptionType::flag) {
            opt = app.add_flag(flag, flags[spec.key], help);
        } else {
            // One value per occurrence (a list option taking every word would swallow the file
            // name after it); lists are comma-separated or repeated.
            opt = app.add_option(flag, texts[spec.key], help)
                      ->expected(1)
                      ->allow_extra_args(false)
                      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll)
                      ->type_name(cli_type_name(spec));
            if (spec.required) opt->required();
        }
        flag_of[spec.key] = flag;
        declared[spec.key] = opt;
        if (!renamed) specs_declared()[opt] = &spec;
    }
}

void check_bin_counts(const nlohmann::json& values, std::optional<std::size_t> dim,
                      const std::string& bins, const std::string& range) {
    if (!dim) return;
    const std::size_t d = *dim;
    if (auto b = values.find("bins"); b != values.end() && b->size() != 1 && b->size() != d)
        throw InputError(fmt::format("{} {}: {} values for a {}-component variable (one for all, "
                                     "or one per component)",
                                     bins, fmt::join(b->get<std::vector<std::size_t>>(), ","),
                                     b->size(), d));
    if (auto r = values.find("range"); r != values.end() && r->size() != 2 * d)
        throw InputError(fmt::format("{}: {} LO:HI for a {}-component variable (one per "
                                     "component)",
                                     range, r->size() / 2, d));
}

void EstimatorArgs::check_bins(std::optional<std::size_t> dim) const {
    const auto v = values();
    check_bin_counts(v, dim, flag_of.count("bins") ? flag_of.at("bins") : "bins",
                     flag_of.count("range") ? flag_of.at("range") : "range");
}

bool EstimatorArgs::given(const std::string& key) const {
    auto it = declared.find(key);
    return it != declared.end() && it->second->count() > 0;
}

nlohmann::json EstimatorArgs::values() const {
    nlohmann::json out = nlohmann::json::object();
    for (const auto& spec : descriptor->options) {
        if (!given(spec.key)) continue;
        const std::string& flag = flag_of.at(spec.key);
        if (spec.type == estimators::OptionType::flag)
            out[spec.key] = flags.at(spec.key);
        else
            out[spec.key] = estimators::parse(spec, texts.at(spec.key), flag);
    }
    return out;
}

nlohmann::json given_options(const CLI::App& app) {
    nlohmann::json out = nlohmann::json::object();
    for (const CLI::Option* opt : app.get_options()) {
        if (opt->count() == 0 || opt->get_name() == "--help") continue;
        const auto& values = opt->results();
        std::string name = opt->get_name();
        if (name.empty()) name = opt->get_name(true);
        if (values.empty() || opt->get_type_size() == 0)
            out[name] = true;
        else if (values.size() == 1)
            out[name] = values.front();
        else
            out[name] = values;
    }
    return out;
}

namespace {
std::vector<results::Result>* result_sink = nullptr;
} // namespace

std::vector<results::Result>* set_result_sink(std::vector<results::Result>* sink) {
    std::swap(sink, result_sink);
    return sink;
}

void report(std::vector<results::Result> results, const results::Provenance& provenance,
            const Common& common, const std::string& output_prefix, const mapping::Series* series,
            bool summary) {
    if (series)
        for (auto& r : results) {
            const bool has_unwrapping =
                std::any_of(r.info.begin(), r.info.end(),
                            [](const auto& i) { return i.first == "unwrapping"; });
            if (!series->unwrapping.empty() && series->unwrapping != "none" && !has_unwrapping)
                r.info.emplace_back("unwrapping", series->unwrapping);
            if (!series->x_unit.empty()) r.info.emplace_back("x_unit", series->x_unit);
            if (!series->time_unit.empty()) r.info.emplace_back("time_unit", series->time_unit);
            if (series->ranks > 1)
                r.info.emplace_back("ranks", fmt::format("{} (MPI): each read and mapped its "
                                                         "share of the frames, rank 0 ran the "
                                                         "estimators",
                                                         series->ranks));
        }
    std::vector<std::string> files;
    if (common.plot && output_prefix.empty())
        throw InputError("--plot needs -o PREFIX (the plots go next to the result files)");
    if (!output_prefix.empty()) {
        const std::filesystem::path pp(output_prefix);
        if (output_prefix.back() == '/' || pp.filename() == "." || pp.filename() == ".." ||
            std::filesystem::is_directory(pp))
            throw InputError(fmt::format("-o {}: a folder; give a prefix for the file names, such "
                                         "as {}/run",
                                         output_prefix,
                                         output_prefix.back() == '/'
                                             ? output_prefix.substr(0, output_prefix.size() - 1)
                                             : output_prefix));
        const auto dir = pp.parent_path();
        if (!dir.empty()) std::filesystem::create_directories(dir);
        // The tables, the HDF5 file and the report are written under temporary names and
        // renamed together at the end: a run that fails or is killed leaves the previous
        // results whole, never a mix of new and old.
        std::vector<std::string> inputs;
        for (const auto& in : provenance.inputs)
            inputs.push_back(in.path);
        StagedFiles staged;
        try {
            for (std::size_t i = 0; i < results.size(); ++i) {
                std::string path = fmt::format("{}.{}.csv", output_prefix, results[i].kind);
                results::write_csv(results[i], staged.stage(path, inputs));
                files.push_back(path);
            }
            results::write_hdf5(results, provenance, staged.stage(output_prefix + ".h5", inputs));
            files.push_back(output_prefix + ".h5");
            if (common.plot) {
                results::PlotOptions po;
                po.stage = [&](const std::string& f) { return staged.stage(f, inputs); };
                for (auto& f : results::plot(results, output_prefix, po))
                    files.push_back(std::move(f));
            }
            const std::string path = output_prefix + ".report.txt";
            files.push_back(path);
            {
                const std::string tmp = staged.stage(path, inputs);
                std::ofstream out(tmp);
                out << results::report_text(results, provenance, files);
                out.close();
                if (!out) throw FileError(path, "cannot write the report (is the disk full?)");
            }
            staged.commit();
        } catch (const FileError& e) {
            throw Error(staged.final_names(e.what()));
        }
    }
    if (result_sink) {
        for (auto& r : results)
            result_sink->push_back(std::move(r));
        return;
    }
    if (summary && !common.json) {
        fmt::print("{}", results::report_text(results, provenance, files));
        return;
    }
    if (common.json) {
        nlohmann::json j{{"provenance", results::to_json(provenance)},
                         {"results", nlohmann::json::array()},
                         {"files", files}};
        for (const auto& r : results)
            j["results"].push_back(results::to_json(r));
        std::cout << j.dump(1) << "\n";
        return;
    }
    for (const auto& r : results) {
        fmt::print("# {} of {}\n", r.kind, r.variable);
        for (const auto& [k, v] : r.info)
            fmt::print("#   {}: {}\n", k, v);
        for (const auto& [k, v] : r.scalars)
            fmt::print("#   {} = {:.6g}\n", k, v);
        for (const auto& w : r.warnings)
            fmt::print("#   warning: {}\n", w);
        std::vector<std::string> names;
        for (const auto& c : r.columns)
            names.push_back(c.first);
        for (const auto& l : r.labels)
            names.push_back(l.first);
        // At most 8 numeric columns, each as wide as its name: the coordinates, then the headline's
        // (D_value and its error of D(x)), then the others in order; and of a long table (a
        // running integral) its first and last rows: the files and --json have them all.
        std::vector<std::size_t> order;
        auto headline = [&](std::size_t c) {
            const auto& n = r.columns[c].first;
            return n.ends_with("_value") || n.ends_with("_value_error");
        };
        const std::size_t coordinates = std::max<std::size_t>(1, results::coordinate_columns(r));
        for (std::size_t c = 0; c < r.columns.size(); ++c)
            if (c < coordinates || headline(c)) order.push_back(c);
        for (std::size_t c = coordinates; c < r.columns.size(); ++c)
            if (!headline(c)) order.push_back(c);
        const std::size_t shown = std::min<std::size_t>(order.size(), 8);
        std::vector<std::size_t> width(shown);
        std::string head;
        for (std::size_t c = 0; c < shown; ++c) {
            width[c] = std::max<std::size_t>(14, r.columns[order[c]].first.size());
            head += fmt::format("{:>{}} ", r.columns[order[c]].first, width[c]);
        }
        for (const auto& l : r.labels)
            head += l.first;
        fmt::print("{}\n", head);
        const std::size_t rows = r.rows(), first = 12, last = 6;
        const bool cut = rows > first + last + 2 && !common.full_tables;
        for (std::size_t k = 0; k < rows; ++k) {
            if (cut && k == first) {
                fmt::print(
                    "{:>{}} ({} rows more: -o PREFIX writes every row, --json prints them)\n",
                    "...", width.empty() ? 14 : width[0], rows - first - last);
                k = rows - last - 1;
                continue;
            }
            std::string line;
            for (std::size_t c = 0; c < shown; ++c) {
                double v = r.columns[order[c]].second[k];
                line += std::isfinite(v) ? fmt::format("{:>{}.6g} ", v, width[c])
                                         : fmt::format("{:>{}} ", "-", width[c]);
            }
            for (const auto& l : r.labels)
                line += l.second[k];
            fmt::print("{}\n", line);
        }
        fmt::print("\n");
    }
    for (const auto& f : files)
        fmt::print("wrote {}\n", f);
}

} // namespace cg::cli
