#include "io/topology.hpp"

#include "core/strings.hpp"
#include "io/reader.hpp"
#include "io/text_parse.hpp"
#include "io/text_source.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <numeric>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

extern char** environ;

namespace cg::io {

namespace {

// --- LAMMPS data files (read_data format) ----------------------------------------------------

struct AtomStyle {
    const char* name;
    int id, type, mol, q, x; // column of each (-1: absent)
    int columns;             // without the 3 optional image flags
};

// Columns of the Atoms section per atom style (LAMMPS read_data documentation).
constexpr AtomStyle atom_styles[] = {
    {"atomic", 0, 1, -1, -1, 2, 5},    {"charge", 0, 1, -1, 2, 3, 6},
    {"bond", 0, 2, 1, -1, 3, 6},       {"angle", 0, 2, 1, -1, 3, 6},
    {"molecular", 0, 2, 1, -1, 3, 6},  {"full", 0, 2, 1, 3, 4, 7},
    {"sphere", 0, 1, -1, -1, 4, 7},    {"dipole", 0, 1, -1, 2, 3, 9},
    {"ellipsoid", 0, 1, -1, -1, 4, 7},
};

class DataParser {
  public:
    DataParser(const std::string& path, const TopologyOptions& o) : src_(path), opt_(o) {
        t_.path = path;
        t_.format = "lammps-data";
    }

    Topology parse() {
        std::string_view line;
        if (!src_.next_line(line)) fail("empty file");
        std::size_t natoms = 0, ntypes = 0;
        double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0}, tilt[3] = {0, 0, 0};
        bool have_box = false;
        // Header: "N keyword" and "lo hi xlo xhi" lines until the first section keyword.
        std::string section;
        while (src_.next_line(line)) {
            auto s = strip_comment(line);
            if (s.empty()) continue;
            auto toks = split_tokens(s);
            if (is_section(toks)) {
                section = join(toks);
                note_style(line);
                break;
            }
            if (toks.size() >= 2 && toks.back() == "atoms" && toks.size() == 2)
                natoms = count(toks[0]);
            else if (toks.size() == 3 && toks[1] == "atom" && toks[2] == "types")
                ntypes = count(toks[0]);
            else if (toks.size() == 4 && toks[2].size() == 3 && toks[2].substr(1) == "lo" &&
                     toks[3].size() == 3 && toks[3].substr(1) == "hi") {
                int a = toks[2][0] - 'x';
                if (a < 0 || a > 2) fail("bad box line");
                lo[a] = number(toks[0]);
                hi[a] = number(toks[1]);
                have_box = true;
            } else if (toks.size() == 6 && toks[3] == "xy") {
                for (int k = 0; k < 3; ++k)
                    tilt[k] = number(toks[static_cast<std::size_t>(k)]);
            }
        }
        if (natoms == 0) fail("no 'N atoms' line in the header");
        t_.natoms = natoms;
        if (have_box) {
            Box b;
            b.matrix = {hi[0] - lo[0], 0, 0, tilt[0], hi[1] - lo[1], 0, tilt[1], tilt[2],
                        hi[2] - lo[2]};
            b.origin = {lo[0], lo[1], lo[2]};
            t_.box = b;
        }
        bool have_atoms = false;
        while (!section.empty()) {
            std::string style = section_style_;
            std::string next;
            if (section == "Masses")
                read_masses(ntypes, next);
            else if (section == "Atoms") {
                read_atoms(natoms, style, next);
                have_atoms = true;
            } else if (section == "Velocities") {
                // One line per atom: a file cut off inside it is no complete data file.
                std::size_t lines = 0;
                section_lines([&](std::string_view) { ++lines; }, next);
                if (lines != natoms)
                    fail(fmt::format("Velocities section has {} lines, the header says {} atoms "
                                     "(the file is cut off?)",
                                     lines, natoms));
            } else
                skip_section(next);
            section = next;
        }
        if (!have_atoms) fail("no Atoms section");
        if (!t_.type_masses.empty()) {
            t_.masses.resize(natoms);
            for (std::size_t i = 0; i < natoms; ++i) {
                auto it = t_.type_masses.find(t_.types[i]);
                if (it == t_.type_masses.end()) {
                    t_.masses.clear();
                    break;
                }
                t_.masses[i] = it->second;
            }
        }
        return std::move(t_);
    }

  private:
    [[noreturn]] void fail(const std::string& why) const { throw FormatError(src_.place(), why); }
    std::string_view strip_comment(std::string_view line) {
        auto h = line.find('#');
        return trim(h == std::string_view::npos ? line : line.substr(0, h));
    }
    static std::string join(const std::vector<std::string_view>& t) {
        std::string s;
        for (auto x : t) {
            if (!s.empty()) s.push_back(' ');
            s.append(x);
        }
        return s;
    }
    // Header lines start with numbers; section keywords (Masses, Atoms, ...) with a capital.
    static bool is_section(const std::vector<std::string_view>& toks) {
        return !toks.empty() && std::isupper(static_cast<unsigned char>(toks[0][0]));
    }
    // The style comment of a keyword line: "Atoms # full".
    void note_style(std::string_view line) {
        auto h = line.find('#');
        section_style_ = h == std::string_view::npos ? "" : std::string(trim(line.substr(h + 1)));
    }
    std::size_t count(std::string_view t) {
        long long n;
        if (!parse_number(t, n) || n < 0) fail(fmt::format("'{}' is not a count", std::string(t)));
        return static_cast<std::size_t>(n);
    }
    double number(std::string_view t) {
        double v;
        if (!parse_number(t, v) || !std::isfinite(v))
            fail(fmt::format("'{}' is not a finite number", std::string(t)));
        return v;
    }

    // Reads the blank line after a keyword, then data lines until a blank line; returns the next
    // section's keyword in `next` (empty at the end of the file).
    template <class F> void section_lines(F&& each, std::string& next) {
        std::string_view line;
        bool data = false;
        while (src_.next_line(line)) {
            auto s = strip_comment(line);
            if (s.empty()) {
                if (data) break;
                continue;
            }
            data = true;
            each(s);
        }
        next.clear();
        while (src_.next_line(line)) {
            auto s = strip_comment(line);
            if (s.empty()) continue;
            next = join(split_tokens(s));
            note_style(line);
            return;
        }
    }
    void skip_section(std::string& next) {
        section_lines([](std::string_view) {}, next);
    }
    void read_masses(std::size_t ntypes, std::string& next) {
        section_lines(
            [&](std::string_view s) {
                auto t = split_tokens(s);
                if (t.size() < 2) fail("Masses line needs 'type mass'");
                long long type;
                if (!parse_number(t[0], type))
                    fail(fmt::format("bad atom type '{}'", std::string(t[0])));
                t_.type_masses[static_cast<std::int32_t>(type)] = number(t[1]);
            },
            next);
        if (ntypes && t_.type_masses.size() != ntypes)
            fail(fmt::format("Masses section has {} types, the header says {}",
                             t_.type_masses.size(), ntypes));
    }
    void read_atoms(std::size_t natoms, std::string style, std::string& next) {
        if (!opt_.atom_style.empty()) style = opt_.atom_style;
        const AtomStyle* st = nullptr;
        struct Row {
            std::int64_t id, mol;
            std::int32_t type;
            double q;
        };
        std::vector<Row> rows;
        rows.reserve(std::min<std::size_t>(natoms, src_.max_text_size() / 8));
        section_lines(
            [&](std::string_view s) {
                auto t = split_tokens(s);
                if (!st) st = choose_style(style, t.size());
                if (t.size() != static_cast<std::size_t>(st->columns) &&
                    t.size() != static_cast<std::size_t>(st->columns + 3))
                    fail(fmt::format(
                        "Atoms line has {} values; atom style {} has {} (or {} with image flags)",
                        t.size(), st->name, st->columns, st->columns + 3));
                Row r{0, 0, 0, 0.0};
                if (!parse_number(t[static_cast<std::size_t>(st->id)], r.id)) fail("bad atom id");
                long long type;
                if (!parse_number(t[static_cast<std::size_t>(st->type)], type))
                    fail("bad atom type");
                r.type = static_cast<std::int32_t>(type);
                if (st->mol >= 0 && !parse_number(t[static_cast<std::size_t>(st->mol)], r.mol))
                    fail("bad molecule id");
                if (st->q >= 0) r.q = number(t[static_cast<std::size_t>(st->q)]);
                for (int k = 0; k < 3; ++k)
                    number(t[static_cast<std::size_t>(st->x + k)]);
                rows.push_back(r);
            },
            next);
        if (rows.size() != natoms)
            fail(fmt::format("Atoms section has {} lines, the header says {} atoms", rows.size(),
                             natoms));
        std::sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) { return a.id < b.id; });
        for (std::size_t i = 1; i < rows.size(); ++i)
            if (rows[i].id == rows[i - 1].id)
                fail(fmt::format("atom id {} appears twice", rows[i].id));
        for (const auto& r : rows) {
            t_.ids.push_back(r.id);
            t_.types.push_back(r.type);
            if (st->mol >= 0) t_.molecules.push_back(r.mol);
            if (st->q >= 0) t_.charges.push_back(r.q);
        }
    }
    const AtomStyle* choose_style(const std::string& style, std::size_t ncols) {
        if (!style.empty()) {
            for (const auto& s : atom_styles)
                if (style == s.name) return &s;
            std::vector<std::string> names;
            for (const auto& s : atom_styles)
                names.emplace_back(s.name);
            fail(fmt::format("atom style '{}' is not one cg reads (did you mean '{}'?)", style,
                             nearest(style, names)));
        }
        // No style comment: only unambiguous column counts are accepted.
        if (ncols == 5 || ncols == 8) return &atom_styles[0];
        if (ncols == 7 || ncols == 10) return &atom_styles[5];
        fail(fmt::format("cannot tell the atom style of {} columns: write 'Atoms # style' or give "
                         "--atom-style STYLE",
                         ncols));
    }

    TextSource src_;
    TopologyOptions opt_;
    Topology t_;
    std::string section_style_;
};

// --- .tpr through the cg-tpr-dump helper -----------------------------------------------------

std::string helper_path() {
    if (const char* env = std::getenv("CG_TPR_HELPER")) return env;
    // Next to the running executable (installed layout), else the build tree's.
    char self[4096];
    ssize_t n = readlink("/proc/self/exe", self, sizeof(self) - 1);
    if (n > 0) {
        self[n] = '\0';
        std::string dir(self);
        dir = dir.substr(0, dir.find_last_of('/'));
        for (const char* rel : {"/cg-tpr-dump", "/../tools/cg-tpr-dump"}) {
            std::string p = dir + rel;
            if (access(p.c_str(), X_OK) == 0) return p;
        }
    }
#ifdef CG_TPR_HELPER_BUILD
    return CG_TPR_HELPER_BUILD;
#else
    return {};
#endif
}

Topology read_tpr(const std::string& path) {
    // The file must start as every .tpr does (an XDR string "VERSION ...") before libgromacs sees
    // it.
    std::string head = TextSource::head(path, 16);
    if (head.size() < 16 || head.substr(8, 8) != "VERSION ")
        throw FormatError(Place{path, -1, -1, 8},
                          "not a GROMACS .tpr file (no 'VERSION' string at byte 8)");
    std::string helper = helper_path();
    if (helper.empty() || access(helper.c_str(), X_OK) != 0)
        throw FileError(
            path,
            "reading .tpr needs the cg-tpr-dump helper (built with libgromacs); it was not found");
    int out[2], err[2];
    if (pipe(out) != 0 || pipe(err) != 0) throw FileError(path, "cannot create a pipe");
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, out[1], 1);
    posix_spawn_file_actions_adddup2(&fa, err[1], 2);
    posix_spawn_file_actions_addclose(&fa, out[0]);
    posix_spawn_file_actions_addclose(&fa, err[0]);
    std::string arg = path;
    char* argv[] = {helper.data(), arg.data(), nullptr};
    pid_t pid;
    int rc = posix_spawn(&pid, helper.c_str(), &fa, nullptr, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    close(out[1]);
    close(err[1]);
    if (rc != 0) {
        close(out[0]);
        close(err[0]);
        throw FileError(path, std::string("cannot start cg-tpr-dump: ") + std::strerror(rc));
    }
    auto drain = [](int fd) {
        std::string s;
        char buf[65536];
        ssize_t n;
        while ((n = read(fd, buf, sizeof buf)) > 0)
            s.append(buf, static_cast<std::size_t>(n));
        close(fd);
        return s;
    };
    // The helper's stderr is small; read stdout fully first, then stderr.
    std::string text = drain(out[0]);
    std::string errors = drain(err[0]);
    int status = 0;
    waitpid(pid, &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || !text.starts_with("cg-tpr 1\n")) {
        // libgromacs explains itself between dashed lines; keep the gist.
        std::string why;
        for (auto pos = errors.find("Fatal error:"); pos != std::string::npos;) {
            auto end = errors.find("\nFor more information", pos);
            why = std::string(
                trim(errors.substr(pos + 12, end == std::string::npos ? 300 : end - pos - 12)));
            break;
        }
        std::replace(why.begin(), why.end(), '\n', ' ');
        throw FormatError(Place{path, -1, -1, -1}, "libgromacs cannot read this .tpr" +
                                                       (why.empty() ? std::string() : ": " + why));
    }
    Topology t;
    t.path = path;
    t.format = "tpr";
    const char* p = text.data();
    const char* e = p + text.size();
    auto line_end = [&]() {
        const char* nl =
            static_cast<const char*>(std::memchr(p, '\n', static_cast<std::size_t>(e - p)));
        return nl ? nl : e;
    };
    while (p < e) {
        const char* le = line_end();
        const char* q = p;
        auto key = next_token(q, le);
        if (key == "natoms") {
            std::size_t n = 0;
            parse_number(next_token(q, le), n);
            t.natoms = n;
        } else if (key == "box") {
            Box b;
            for (auto& v : b.matrix)
                parse_number(next_token(q, le), v);
            t.box = b;
        } else if (key == "atom") {
            double m = 0, charge = 0;
            std::int32_t type = 0;
            std::int64_t resnr = 0, mol = 0;
            parse_number(next_token(q, le), m);
            parse_number(next_token(q, le), charge);
            parse_number(next_token(q, le), type);
            parse_number(next_token(q, le), resnr);
            parse_number(next_token(q, le), mol);
            t.masses.push_back(m);
            t.charges.push_back(charge);
            t.types.push_back(type);
            t.molecules.push_back(mol);
            t.names.emplace_back(next_token(q, le));
            t.residues.emplace_back(next_token(q, le));
        }
        p = le + 1;
    }
    if (t.masses.size() != t.natoms)
        throw FormatError(Place{path, -1, -1, -1}, "cg-tpr-dump gave an incomplete atom list");
    // libgromacs reads a .tpr cut off after its header as a system of no atoms.
    if (t.natoms == 0)
        throw FormatError(Place{path, -1, -1, -1},
                          "the .tpr holds no atoms: it is cut off, or not a run input file");
    return t;
}

Topology read_gro_topology(const std::string& path) {
    auto reader = open(path, "gro");
    Frame f;
    if (!reader->next(f)) throw FormatError(Place{path, 0, -1, -1}, "no complete frame");
    Topology t;
    t.path = path;
    t.format = "gro";
    t.natoms = f.natoms;
    t.names = std::move(f.names);
    t.residues = std::move(f.residues);
    t.molecules = std::move(f.molecules);
    t.box = f.box;
    return t;
}

bool looks_like_data(const std::string& path) {
    TextSource src(path);
    std::string_view line;
    if (!src.next_line(line)) return false;
    for (int i = 0; i < 30 && src.next_line(line); ++i) {
        // "N atoms", with any blanks (the official examples use tabs: "81\tatoms\t\t").
        const char* p = line.data();
        const char* e = p + line.size();
        auto count = next_token(p, e), word = next_token(p, e);
        long long n;
        if (word == "atoms" && next_token(p, e).empty()) return parse_number(count, n);
    }
    return false;
}

} // namespace

Topology read_topology(const std::string& path, const std::string& format,
                       const TopologyOptions& options) {
    require_regular_file(path);
    std::string f = format;
    if (f.empty()) {
        if (path.ends_with(".tpr"))
            f = "tpr";
        else if (path.ends_with(".gro"))
            f = "gro";
        else if (looks_like_data(path))
            f = "lammps-data";
        else
            throw InputError(path + ": not a topology cg reads (LAMMPS data file, .gro, .tpr)");
    }
    if (f == "lammps-data") return DataParser(path, options).parse();
    if (f == "tpr") return read_tpr(path);
    if (f == "gro") return read_gro_topology(path);
    throw InputError(fmt::format("unknown topology format '{}' (lammps-data, gro, tpr)", f));
}

bool is_topology(const std::string& path) {
    if (path.ends_with(".tpr")) return true;
    return looks_like_data(path);
}

std::vector<IndexGroup> read_index(const std::string& path) {
    require_regular_file(path);
    TextSource src(path);
    std::vector<IndexGroup> groups;
    std::string_view line;
    while (src.next_line(line)) {
        auto s = trim(line);
        if (s.empty()) continue;
        auto fail = [&](const std::string& why) {
            throw FormatError(
                Place{path, -1, src.line_number(), static_cast<std::int64_t>(src.line_offset())},
                why);
        };
        if (s.front() == '[') {
            if (s.back() != ']') fail("group header must be '[ name ]'");
            groups.push_back({std::string(trim(s.substr(1, s.size() - 2))), {}});
            continue;
        }
        if (groups.empty()) fail("atom numbers before the first '[ group ]'");
        const char* p = s.data();
        const char* e = p + s.size();
        for (auto t = next_token(p, e); !t.empty(); t = next_token(p, e)) {
            std::int64_t a;
            if (!parse_number(t, a) || a < 1)
                fail(fmt::format("'{}' is not an atom number (1-based)", std::string(t)));
            groups.back().atoms.push_back(a);
        }
    }
    return groups;
}

const IndexGroup& find_group(const std::vector<IndexGroup>& groups, const std::string& name,
                             const std::string& path) {
    for (const auto& g : groups)
        if (g.name == name) return g;
    std::vector<std::string> names;
    for (const auto& g : groups)
        names.push_back(g.name);
    throw InputError(fmt::format("{}: no index group '{}' (did you mean '{}'?)", path, name,
                                 nearest(name, names)));
}

} // namespace cg::io
