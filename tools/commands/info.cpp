// cg info FILE...: what a trajectory holds.
#include "command.hpp"
#include "progress.hpp"

#include "io/registry.hpp"
#include "io/summary.hpp"
#include "io/table.hpp"
#include "io/topology.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include <iostream>
#include <map>
#include <set>

namespace cg::cli {

namespace {

nlohmann::json box_json(const Box& b) {
    return {{"matrix",
             {{b.matrix[0], b.matrix[1], b.matrix[2]},
              {b.matrix[3], b.matrix[4], b.matrix[5]},
              {b.matrix[6], b.matrix[7], b.matrix[8]}}},
            {"origin", b.origin},
            {"orthogonal", b.is_orthogonal()},
            {"periodic", b.periodic},
            {"volume", b.volume()}};
}

template <class T> nlohmann::json opt(const std::optional<T>& v) {
    return v ? nlohmann::json(*v) : nlohmann::json(nullptr);
}

std::string or_unknown(const std::string& s) {
    return s.empty() ? "unknown" : s;
}

nlohmann::json units_json(const io::FileInfo& u) {
    if (u.units.empty() && u.length_unit.empty() && u.time_unit.empty()) return nullptr;
    auto str = [](const std::string& s) {
        return s.empty() ? nlohmann::json(nullptr) : nlohmann::json(s);
    };
    return {{"style", str(u.units)},
            {"length", str(u.length_unit)},
            {"time", str(u.time_unit)},
            {"velocity", str(u.velocity_unit)},
            {"force", str(u.force_unit)}};
}

std::vector<std::string> fields(const io::TrajectorySummary& s) {
    std::vector<std::string> out;
    if (s.has_ids) out.push_back("ids");
    if (s.has_types) out.push_back("types");
    if (s.has_names) out.push_back("names");
    if (s.has_molecules) out.push_back("molecules");
    if (s.has_masses) out.push_back("masses");
    if (s.has_positions) out.push_back(s.wrapped ? "positions" : "positions (unwrapped)");
    if (s.has_images) out.push_back("images");
    if (s.has_velocities) out.push_back("velocities");
    if (s.has_forces) out.push_back("forces");
    return out;
}

nlohmann::json to_json(const io::TrajectorySummary& s) {
    return {{"file", s.path},
            {"format", s.format},
            {"frames", s.frames},
            {"atoms", s.atoms},
            {"step_first", s.step_first},
            {"step_last", s.step_last},
            {"step_interval", opt(s.step_interval)},
            {"time_first", opt(s.time_first)},
            {"time_last", opt(s.time_last)},
            {"time_interval", opt(s.time_interval)},
            {"box", s.box_first ? box_json(*s.box_first) : nlohmann::json(nullptr)},
            {"box_changes", s.checked ? nlohmann::json(s.box_changes) : nlohmann::json(nullptr)},
            {"box_turns_triclinic",
             s.checked ? nlohmann::json(s.box_turns_triclinic) : nlohmann::json(nullptr)},
            {"problems", s.problems},
            {"has_positions", s.has_positions},
            {"has_velocities", s.has_velocities},
            {"has_forces", s.has_forces},
            {"has_images", s.has_images},
            {"wrapped", s.wrapped},
            {"fields", fields(s)},
            {"extra_columns", s.extra_columns},
            {"precision", opt(s.precision)},
            {"units", units_json(s.units)},
            {"checked", s.checked}};
}

// A time as it was stored: float32 times (xtc, trr) in float32's shortest form (0.1, not
// 0.10000000149011612), others to 10 digits (differences of printed doubles: 0.1, not
// 0.09999999999999964).
std::string time_text(double t) {
    if (static_cast<double>(static_cast<float>(t)) == t)
        return fmt::format("{}", static_cast<float>(t));
    return fmt::format("{:.10g}", t);
}

void print_text(const io::TrajectorySummary& s) {
    fmt::print("{}\n", s.path);
    fmt::print("  format     {}\n", s.format);
    fmt::print("  frames     {}{}\n", s.frames, s.checked ? " (all decoded)" : "");
    fmt::print("  atoms      {}\n", s.atoms);
    if (s.step_first >= 0)
        fmt::print("  steps      {} .. {}{}\n", s.step_first, s.step_last,
                   s.step_interval ? fmt::format(" (every {})", *s.step_interval) : "");
    if (s.time_first)
        fmt::print("  time       {} .. {}{}\n", time_text(*s.time_first),
                   time_text(s.time_last.value_or(*s.time_first)),
                   s.time_interval ? fmt::format(" (every {})", time_text(*s.time_interval)) : "");
    else
        fmt::print("  time       not stored (give --timestep to use step x dt)\n");
    if (s.box_first) {
        const auto& b = *s.box_first;
        if (b.is_orthogonal())
            fmt::print("  box        orthogonal {:g} x {:g} x {:g}", b.matrix[0], b.matrix[4],
                       b.matrix[8]);
        else {
            auto la = b.lengths_angles();
            fmt::print(
                "  box        triclinic a={:g} b={:g} c={:g} alpha={:g} beta={:g} gamma={:g}",
                la[0], la[1], la[2], la[3], la[4], la[5]);
        }
        if (b.origin != std::array<double, 3>{0, 0, 0})
            fmt::print(", origin ({:g}, {:g}, {:g})", b.origin[0], b.origin[1], b.origin[2]);
        fmt::print("{}\n", s.box_turns_triclinic ? ", changes over the run (becomes triclinic)"
                           : s.box_changes       ? ", changes over the run"
                                                 : "");
    } else {
        fmt::print("  box        none\n");
    }
    fmt::print("  fields     {}\n", fmt::join(fields(s), ", "));
    if (!s.extra_columns.empty()) fmt::print("  extra      {}\n", fmt::join(s.extra_columns, ", "));
    if (s.precision) fmt::print("  precision  {:g}\n", *s.precision);
    const auto& u = s.units;
    if (!u.units.empty() || !u.length_unit.empty())
        fmt::print("  units      {}{}\n",
                   u.units.empty() ? "" : u.units + (u.length_unit.empty() ? "" : ": "),
                   u.length_unit.empty()
                       ? ""
                       : fmt::format("length {}, time {}, velocity {}, force {}",
                                     or_unknown(u.length_unit), or_unknown(u.time_unit),
                                     or_unknown(u.velocity_unit), or_unknown(u.force_unit)));
}

nlohmann::json table_json(const io::Table& t) {
    nlohmann::json cols = nlohmann::json::array();
    for (std::size_t c = 0; c < t.names.size(); ++c) {
        nlohmann::json col{
            {"name", t.names[c]},
            {"unit", t.units[c].empty() ? nlohmann::json(nullptr) : nlohmann::json(t.units[c])}};
        if (t.rows()) {
            col["first"] = t.columns[c].front();
            col["last"] = t.columns[c].back();
        }
        cols.push_back(col);
    }
    return {{"file", t.path},
            {"format", t.format},
            {"title", t.title},
            {"rows", t.rows()},
            {"columns", cols},
            {"time_column",
             t.time_column ? nlohmann::json(t.names[*t.time_column]) : nlohmann::json(nullptr)},
            {"step_column",
             t.step_column ? nlohmann::json(t.names[*t.step_column]) : nlohmann::json(nullptr)}};
}

void print_table(const io::Table& t) {
    fmt::print("{}\n  format     {}\n", t.path, t.format);
    if (!t.title.empty()) fmt::print("  title      {}\n", t.title);
    fmt::print("  rows       {}\n  columns    {}\n", t.rows(), t.names.size());
    for (std::size_t c = 0; c < t.names.size() && c < 12; ++c)
        fmt::print(
            "    {:<24} {}{}\n", t.names[c], t.units[c].empty() ? "" : "[" + t.units[c] + "] ",
            t.rows() ? fmt::format("{:g} .. {:g}", t.columns[c].front(), t.columns[c].back()) : "");
    if (t.names.size() > 12) fmt::print("    ... and {} more\n", t.names.size() - 12);
}

nlohmann::json topology_json(const io::Topology& t) {
    std::map<std::int32_t, std::size_t> per_type;
    for (auto ty : t.types)
        ++per_type[ty];
    nlohmann::json types = nlohmann::json::array();
    for (auto [ty, n] : per_type) {
        nlohmann::json e{{"type", ty}, {"atoms", n}};
        if (auto it = t.type_masses.find(ty); it != t.type_masses.end()) e["mass"] = it->second;
        types.push_back(e);
    }
    std::set<std::int64_t> mols(t.molecules.begin(), t.molecules.end());
    double total_mass = 0;
    for (double m : t.masses)
        total_mass += m;
    return {
        {"file", t.path},
        {"format", t.format},
        {"atoms", t.natoms},
        {"types", types},
        {"molecules", t.molecules.empty() ? nlohmann::json(nullptr) : nlohmann::json(mols.size())},
        {"has_masses", !t.masses.empty()},
        {"has_charges", !t.charges.empty()},
        {"total_mass", t.masses.empty() ? nlohmann::json(nullptr) : nlohmann::json(total_mass)},
        {"box", t.box ? box_json(*t.box) : nlohmann::json(nullptr)}};
}

void print_topology(const io::Topology& t) {
    auto j = topology_json(t);
    fmt::print("{}\n  format     {}\n  atoms      {}\n", t.path, t.format, t.natoms);
    for (const auto& e : j["types"])
        fmt::print("    type {:<6} {} atoms{}\n", e["type"].get<int>(),
                   e["atoms"].get<std::size_t>(),
                   e.contains("mass") ? fmt::format(", mass {:g}", e["mass"].get<double>()) : "");
    if (!j["molecules"].is_null())
        fmt::print("  molecules  {}\n", j["molecules"].get<std::size_t>());
    if (!t.masses.empty()) fmt::print("  mass       {:g} in all\n", j["total_mass"].get<double>());
    if (!t.charges.empty()) fmt::print("  charges    yes\n");
}

nlohmann::json index_json(const std::string& path, const std::vector<io::IndexGroup>& groups) {
    nlohmann::json g = nlohmann::json::array();
    for (const auto& x : groups)
        g.push_back({{"name", x.name}, {"atoms", x.atoms.size()}});
    return {{"file", path}, {"format", "ndx"}, {"groups", g}};
}

bool is_index(const std::string& path) {
    return path.ends_with(".ndx");
}

} // namespace

Command info_command() {
    struct Options {
        std::vector<std::string> files;
        std::string format, atom_style, particles;
        double timestep = 0;
        bool check = false;
    };
    return {
        "info",
        "Describe trajectories (format, frames, atoms, times, box, fields) and tables (columns)",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            app.add_option("files", o->files, "Trajectory files")
                ->required()
                ->check(CLI::ExistingFile);
            app.add_option("--format", o->format, "Format name, when the file name does not tell");
            app.add_option("--timestep", o->timestep,
                           "MD time step, for formats that store only steps");
            app.add_option("--atom-style", o->atom_style,
                           "LAMMPS data files: the atom style, when the Atoms section does not "
                           "say ('Atoms # full')");
            app.add_option("--particles", o->particles, "H5MD: the particles group to read");
            app.add_flag("--check", o->check,
                         "Decode every frame (slower; validates the whole file)");
            return [o, &common]() -> int {
                nlohmann::json all = nlohmann::json::array();
                for (const auto& file : o->files) {
                    io::require_regular_file(file); // before any sniffing opens it
                    if (o->format == "ndx" || (o->format.empty() && is_index(file))) {
                        auto groups = io::read_index(file);
                        if (common.json)
                            all.push_back(index_json(file, groups));
                        else {
                            fmt::print("{}\n  format     ndx\n", file);
                            for (const auto& g : groups)
                                fmt::print("    [ {} ] {} atoms\n", g.name, g.atoms.size());
                        }
                        continue;
                    }
                    if (o->format == "lammps-data" || o->format == "tpr" ||
                        (o->format.empty() && io::is_topology(file))) {
                        io::TopologyOptions to;
                        to.atom_style = o->atom_style;
                        auto t = io::read_topology(file, o->format, to);
                        if (common.json)
                            all.push_back(topology_json(t));
                        else
                            print_topology(t);
                        continue;
                    }
                    if (o->format.empty()
                            ? io::is_table(file)
                            : (o->format == "xvg" || o->format == "lammps-ave-time")) {
                        auto t = io::read_table(
                            file, o->format, [&common](const std::string& m) { warn(common, m); });
                        if (common.json)
                            all.push_back(table_json(t));
                        else
                            print_table(t);
                        continue;
                    }
                    io::ReadOptions ro;
                    if (o->timestep > 0) ro.timestep = o->timestep;
                    ro.warn = [&common](const std::string& m) { warn(common, m); };
                    ro.particle_group = o->particles;
                    auto reader = io::open(file, o->format, ro);
                    ProgressLine progress(common, "reading " + file);
                    auto s = io::summarize(
                        *reader, o->check,
                        [&progress](std::size_t n, std::uint64_t done, std::uint64_t total) {
                            progress(n, done, total);
                        });
                    for (const auto& p : s.problems)
                        warn(common, file + ": " + p);
                    if (common.json)
                        all.push_back(to_json(s));
                    else
                        print_text(s);
                }
                if (common.json) std::cout << (all.size() == 1 ? all[0] : all).dump(2) << "\n";
                return 0;
            };
        },
        false};
}

} // namespace cg::cli
