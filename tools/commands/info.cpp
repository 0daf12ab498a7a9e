// cg info FILE...: what a trajectory holds.
#include "command.hpp"

#include "io/registry.hpp"
#include "io/summary.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include <iostream>

namespace cg::cli {

namespace {

nlohmann::json box_json(const Box& b) {
    return {{"matrix", {{b.matrix[0], b.matrix[1], b.matrix[2]},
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

std::string or_unknown(const std::string& s) { return s.empty() ? "unknown" : s; }

nlohmann::json units_json(const io::FileInfo& u) {
    if (u.units.empty() && u.length_unit.empty() && u.time_unit.empty()) return nullptr;
    auto str = [](const std::string& s) { return s.empty() ? nlohmann::json(nullptr) : nlohmann::json(s); };
    return {{"style", str(u.units)}, {"length", str(u.length_unit)}, {"time", str(u.time_unit)},
            {"velocity", str(u.velocity_unit)}, {"force", str(u.force_unit)}};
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

void print_text(const io::TrajectorySummary& s) {
    fmt::print("{}\n", s.path);
    fmt::print("  format     {}\n", s.format);
    fmt::print("  frames     {}{}\n", s.frames, s.checked ? " (all decoded)" : "");
    fmt::print("  atoms      {}\n", s.atoms);
    if (s.step_first >= 0)
        fmt::print("  steps      {} .. {}{}\n", s.step_first, s.step_last,
                   s.step_interval ? fmt::format(" (every {})", *s.step_interval) : "");
    if (s.time_first)
        fmt::print("  time       {} .. {}{}\n", *s.time_first, s.time_last.value_or(*s.time_first),
                   s.time_interval ? fmt::format(" (every {})", *s.time_interval) : "");
    else
        fmt::print("  time       not stored (give --timestep to use step x dt)\n");
    if (s.box_first) {
        const auto& b = *s.box_first;
        if (b.is_orthogonal())
            fmt::print("  box        orthogonal {:g} x {:g} x {:g}", b.matrix[0], b.matrix[4], b.matrix[8]);
        else {
            auto la = b.lengths_angles();
            fmt::print("  box        triclinic a={:g} b={:g} c={:g} alpha={:g} beta={:g} gamma={:g}", la[0], la[1],
                       la[2], la[3], la[4], la[5]);
        }
        if (b.origin != std::array<double, 3>{0, 0, 0})
            fmt::print(", origin ({:g}, {:g}, {:g})", b.origin[0], b.origin[1], b.origin[2]);
        fmt::print("{}\n", s.box_changes ? ", changes over the run" : "");
    } else {
        fmt::print("  box        none\n");
    }
    fmt::print("  fields     {}\n", fmt::join(fields(s), ", "));
    if (!s.extra_columns.empty()) fmt::print("  extra      {}\n", fmt::join(s.extra_columns, ", "));
    if (s.precision) fmt::print("  precision  {:g}\n", *s.precision);
    const auto& u = s.units;
    if (!u.units.empty() || !u.length_unit.empty())
        fmt::print("  units      {}{}\n", u.units.empty() ? "" : u.units + (u.length_unit.empty() ? "" : ": "),
                   u.length_unit.empty() ? "" : fmt::format("length {}, time {}, velocity {}, force {}", or_unknown(u.length_unit),
                                                            or_unknown(u.time_unit), or_unknown(u.velocity_unit),
                                                            or_unknown(u.force_unit)));
}

} // namespace

Command info_command() {
    struct Options {
        std::vector<std::string> files;
        std::string format;
        double timestep = 0;
        bool check = false;
    };
    return {"info", "Describe trajectory files: format, frames, atoms, times, box, fields",
            [](CLI::App& app, const Common& common) {
                auto o = std::make_shared<Options>();
                app.add_option("files", o->files, "Trajectory files")->required()->check(CLI::ExistingFile);
                app.add_option("--format", o->format, "Format name, when the file name does not tell");
                app.add_option("--timestep", o->timestep, "MD time step, for formats that store only steps");
                app.add_flag("--check", o->check, "Decode every frame (slower; validates the whole file)");
                return [o, &common]() -> int {
                    nlohmann::json all = nlohmann::json::array();
                    for (const auto& file : o->files) {
                        io::ReadOptions ro;
                        if (o->timestep > 0) ro.timestep = o->timestep;
                        ro.warn = [&common](const std::string& m) { warn(common, m); };
                        auto reader = io::open(file, o->format, ro);
                        auto s = io::summarize(*reader, o->check);
                        if (common.json) all.push_back(to_json(s));
                        else print_text(s);
                    }
                    if (common.json) std::cout << (all.size() == 1 ? all[0] : all).dump(2) << "\n";
                    return 0;
                };
            }};
}

} // namespace cg::cli
