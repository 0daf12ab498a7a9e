#include "options.hpp"

#include "cli.hpp"

#include "core/staged_file.hpp"
#include "io/text_parse.hpp"
#include "progress.hpp"
#include "results/plot.hpp"
#include "scene.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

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

void InputOptions::add_to(CLI::App& app) {
    app.add_option("--format", format,
                   "Input format, when the file's name and content do not tell");
    app.add_option("--timestep", timestep,
                   "MD time step, for formats that store only steps (time = step x dt)")
        ->check(positive_finite());
    app.add_option("--particles", particles,
                   "H5MD: the particles group to read (default: the first, with a warning when "
                   "there are several)");
    app.add_option("--begin", begin, "First frame (0-based index)");
    app.add_option("--end", end, "Stop before this frame index");
    app.add_option("--stride", selection.stride, "Visit every n-th frame")->check(at_least_one());
    app.add_option("--time-begin", time_begin, "First time to visit (needs frame times)");
    app.add_option("--time-end", time_end, "Last time to visit (needs frame times)");
}

io::FrameSelection InputOptions::frames(const CLI::App& app) const {
    io::FrameSelection s = selection;
    if (app.count("--begin")) s.begin = begin;
    if (app.count("--end")) s.end = end;
    if (app.count("--time-begin")) s.time_begin = time_begin;
    if (app.count("--time-end")) s.time_end = time_end;
    return s;
}

std::unique_ptr<io::Reader> InputOptions::open(const std::string& path,
                                               const Common& common) const {
    io::ReadOptions ro;
    if (timestep > 0) ro.timestep = timestep;
    ro.particle_group = particles;
    ro.warn = [&common](const std::string& m) { warn(common, m); };
    return io::open(path, format, ro);
}

} // namespace cg::cli

#include "io/table.hpp"
#include "io/text_parse.hpp"
#include "io/topology.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cmath>
#include <iostream>

namespace cg::cli {

void VariableOptions::add_to(CLI::App& app) {
    app.add_option("--column", columns,
                   "Table column(s) to use as X (name or 1-based number); repeat for n-D");
    app.add_flag("--finite-difference", finite_difference,
                 "Table input: Ẋ by central differences of the rows");
    app.add_option("--var", spec.kind, "Trajectory variable: position, com, distance or cells")
        ->check(CLI::IsMember({"position", "com", "distance", "cells"}));
    app.add_option("--cells", spec.cells, "cells: grid size NX,NY,NZ (>= 3 each)")->delimiter(',');
    app.add_option("--field", spec.field, "cells: mass, momentum (with --components) or energy")
        ->check(CLI::IsMember({"mass", "momentum", "energy"}));
    app.add_option("--energy-column", spec.energy_column,
                   "cells, energy: per-atom potential energy column (e.g. c_pe)");
    app.add_option("--select", spec.select,
                   "Atoms: all, 'type 1 2', 'id 1-10', 'mol 3', 'group NAME'");
    app.add_option("--select-b", spec.select_b, "Second group of a distance");
    app.add_option("--components", spec.components,
                   "Components of positions and centres of mass (x, y, z, xyz...)");
    app.add_flag("--per-molecule", spec.per_molecule,
                 "com: one centre of mass per molecule of the selection; distance: one distance "
                 "per molecule, between its atoms in --select and in --select-b");
    app.add_option("--index", spec.index_file, "GROMACS .ndx file for 'group NAME'")
        ->check(CLI::ExistingFile);
    app.add_option("--trajectory-group", spec.trajectory_group,
                   "Index group the trajectory was written from, when it holds part of the "
                   "topology's atoms and has no atom ids (e.g. an xtc of one group)");
    app.add_option("--topology", topology,
                   "Masses, types and molecules: LAMMPS data file, .tpr or .gro")
        ->check(CLI::ExistingFile);
    app.add_option("--atom-style", atom_style,
                   "Atom style of a LAMMPS data file whose Atoms section does not say (full, "
                   "molecular, bond, angle, atomic, charge, ...)");
    app.add_option("--mass", masses,
                   "Mass of an atom type, TYPE=MASS (repeat), or *=MASS for every atom");
    app.add_option("--unwrap", spec.unwrap,
                   "auto, images, continuity, none, or wrap (each centre folded into the box; "
                   "the default of omega, drift and average)")
        ->check(CLI::IsMember({"auto", "images", "continuity", "none", "wrap"}));
}

mapping::Series VariableOptions::series(const std::string& file, const InputOptions& in,
                                        const CLI::App& app, const Common& common,
                                        results::Provenance& provenance) const {
    io::require_regular_file(file); // before any sniffing opens it
    provenance.add_input(file);
    // A trajectory format named with --format wins over a table's name (a dump called x.csv).
    const bool trajectory_format = !in.format.empty() && in.format != "xvg" &&
                                   in.format != "lammps-ave-time" && in.format != "csv";
    if (!columns.empty() || (!trajectory_format && io::is_table(file))) {
        if (columns.empty()) throw InputError(file + " is a table: give --column NAME");
        auto table = io::read_table(file, "", [&common](const std::string& m) { warn(common, m); });
        io::select_rows(table, in.frames(app),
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
    if (wrap_by_default && !app.count("--unwrap") &&
        (spec2.kind == "position" || spec2.kind == "com"))
        spec2.unwrap = "wrap";
    for (const auto& m : masses) {
        auto eq = m.find('=');
        std::int32_t type = 0;
        double mass = 0;
        const bool all = eq == 1 && m[0] == '*';
        if (eq == std::string::npos ||
            (!all && !io::parse_number(std::string_view(m).substr(0, eq), type)) ||
            !io::parse_number(std::string_view(m).substr(eq + 1), mass) || !(mass > 0) ||
            !std::isfinite(mass))
            throw InputError(
                fmt::format("--mass {}: write TYPE=MASS (e.g. 1=39.948), or *=MASS for all", m));
        if (all)
            spec2.all_mass = mass;
        else
            spec2.type_masses[type] = mass;
    }
    std::optional<io::Topology> top;
    if (!topology.empty()) {
        io::TopologyOptions to;
        to.atom_style = atom_style;
        top = io::read_topology(topology, "", to);
        provenance.add_input(topology);
    }
    auto reader = in.open(file, common);
    ProgressLine progress(common, "reading " + file);
    auto s = mapping::map_trajectory(
        *reader, in.frames(app), spec2, top ? &*top : nullptr,
        [&common](const std::string& m) { warn(common, m); },
        [&progress](std::size_t n, std::uint64_t done, std::uint64_t total) {
            progress(n, done, total);
        });
    const auto& info = reader->info();
    if (spec2.kind != "cells") {
        const bool lj = info.units == "lj";
        s.x_unit = lj ? "σ" : info.length_unit;
        s.time_unit = lj ? "τ" : info.time_unit;
    }
    return s;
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
std::string type_name(const estimators::OptionSpec& s) {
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
                      ->type_name(type_name(spec));
            if (spec.required) opt->required();
        }
        flag_of[spec.key] = flag;
        declared[spec.key] = opt;
        if (!renamed) specs_declared()[opt] = &spec;
    }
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
        // At most the first 8 numeric columns, each as wide as its name, and of a long table
        // (a running integral) its first and last rows: the files and --json have them all.
        std::size_t shown = std::min<std::size_t>(r.columns.size(), 8);
        std::vector<std::size_t> width(shown);
        std::string head;
        for (std::size_t c = 0; c < shown; ++c) {
            width[c] = std::max<std::size_t>(14, r.columns[c].first.size());
            head += fmt::format("{:>{}} ", r.columns[c].first, width[c]);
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
                double v = r.columns[c].second[k];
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
