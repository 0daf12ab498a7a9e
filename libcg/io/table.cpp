#include "io/table.hpp"

#include "core/strings.hpp"
#include "io/reader.hpp"
#include "io/text_parse.hpp"
#include "io/text_source.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>

namespace cg::io {

namespace {

std::string lower(std::string_view s) {
    std::string out(s);
    std::transform(out.begin(), out.end(), out.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return out;
}

std::string first_lines(const std::string& path) {
    TextSource src(path);
    std::string head;
    std::string_view line;
    for (int i = 0; i < 40 && src.next_line(line); ++i)
        head.append(line).push_back('\n');
    return head;
}

// fix ave/time, and the files of fix ave/correlate and fix ave/chunk, which have the blocks of
// ave/time's vector mode.
bool looks_like_ave_time(std::string_view head) {
    return starts_with(head, "# Time-averaged data for fix") ||
           starts_with(head, "# Time-correlated data for fix") ||
           starts_with(head, "# Chunk-averaged data for fix");
}

bool looks_like_xvg(std::string_view head) {
    // gmx tools start with '#' comment lines and '@' directives.
    std::size_t pos = 0;
    while (pos < head.size()) {
        auto nl = head.find('\n', pos);
        auto line = trim(
            head.substr(pos, nl == std::string_view::npos ? std::string_view::npos : nl - pos));
        if (!line.empty() && line[0] == '@') return true;
        if (!line.empty() && line[0] != '#') return false;
        if (nl == std::string_view::npos) break;
        pos = nl + 1;
    }
    return false;
}

// xmgrace's text codes out of a label: \s and \S (sub- and superscript), \N (normal), \f{...}
// (font), \x (symbol font): GROMACS writes "R\sg\N X" for "Rg X".
std::string plain_label(std::string_view s) {
    std::string out;
    for (std::size_t i = 0; i < s.size(); ++i) {
        if (s[i] == '\\' && i + 1 < s.size()) {
            const char c = s[i + 1];
            if (c == 's' || c == 'S' || c == 'N' || c == 'x' || c == 'X') {
                ++i;
                continue;
            }
            if (c == 'f') {
                auto close = s.find('}', i);
                i = close == std::string_view::npos ? i + 1 : close;
                continue;
            }
        }
        out += s[i];
    }
    return out;
}

// "label (unit)" -> ("label", "unit"); the unit's parenthesis follows a blank, so that "g(r)" is
// a name.
std::pair<std::string, std::string> split_unit(std::string_view label) {
    label = trim(label);
    auto open = label.rfind('(');
    if (open != std::string_view::npos && open > 0 && is_blank(label[open - 1]) &&
        label.back() == ')')
        return {std::string(trim(label.substr(0, open))),
                std::string(label.substr(open + 1, label.size() - open - 2))};
    return {std::string(label), ""};
}

std::string quoted(std::string_view s) {
    auto a = s.find('"');
    auto b = s.rfind('"');
    if (a == std::string_view::npos || b == a) return std::string(trim(s));
    return std::string(s.substr(a + 1, b - a - 1));
}

class TableParser {
  public:
    TableParser(const std::string& path, const WarningHandler& warn) : src_(path), warn_(warn) {
        t_.path = path;
    }

    Table xvg() {
        t_.format = "xvg";
        std::string xlabel, ylabel;
        std::map<int, std::string> legends;
        std::string_view line;
        bool data = false;
        while (src_.next_line(line)) {
            auto s = trim(line);
            if (s.empty() || s[0] == '#') continue;
            if (s[0] == '@') {
                if (data) continue;
                auto body = trim(s.substr(1));
                auto words = lower(body);
                if (starts_with(words, "title"))
                    t_.title = quoted(body);
                else if (starts_with(words, "xaxis") && words.find("label") != std::string::npos)
                    xlabel = plain_label(quoted(body));
                else if (starts_with(words, "yaxis") && words.find("label") != std::string::npos)
                    ylabel = plain_label(quoted(body));
                else if (body.size() > 1 && (body[0] == 's' || body[0] == 'S') &&
                         std::isdigit(static_cast<unsigned char>(body[1]))) {
                    const char* p = body.data() + 1;
                    int k = 0;
                    while (p < body.data() + body.size() &&
                           std::isdigit(static_cast<unsigned char>(*p)))
                        k = 10 * k + (*p++ - '0');
                    auto rest = lower(std::string_view(
                        p, static_cast<std::size_t>(body.data() + body.size() - p)));
                    if (trim(rest).substr(0, 6) == "legend")
                        legends[k] = plain_label(quoted(std::string_view(
                            p, static_cast<std::size_t>(body.data() + body.size() - p))));
                }
                continue;
            }
            if (s == "&") {
                if (warn_)
                    warn_(fmt::format("{}, line {}: only the first data set of the file is read",
                                      t_.path, src_.line_number()));
                break;
            }
            if (!data) {
                data = true;
                start_columns(count_tokens(s));
                auto [xn, xu] = split_unit(xlabel.empty() ? "x" : xlabel);
                auto [yn, yu] = split_unit(ylabel);
                t_.names[0] = xn;
                t_.units[0] = xu;
                if (lower(xn).starts_with("time")) t_.time_column = 0;
                for (std::size_t c = 1; c < t_.names.size(); ++c) {
                    auto it = legends.find(static_cast<int>(c - 1));
                    t_.names[c] = it != legends.end()                   ? it->second
                                  : t_.names.size() == 2 && !yn.empty() ? yn
                                                                        : fmt::format("y{}", c);
                    t_.units[c] = yu;
                }
            }
            if (!row(s)) break;
        }
        dedupe_names();
        return std::move(t_);
    }

    Table ave_time() {
        t_.format = "lammps-ave-time";
        std::string_view line;
        std::vector<std::string> header[2];
        int nheader = 0;
        while (src_.next_line(line)) {
            auto s = trim(line);
            if (s.empty()) continue;
            if (s[0] == '#') {
                if (src_.line_number() == 1) {
                    t_.title = std::string(trim(s.substr(1)));
                    continue;
                }
                if (nheader < 2) header[nheader++] = tokens(trim(s.substr(1)));
                continue;
            }
            // Scalar mode: "# TimeStep name..." then one row per step. Vector mode:
            // "# TimeStep Number-of-rows" / "# Row name..." then blocks "step n" + n rows.
            // ave/correlate: "# Timestep Number-of-time-windows"; ave/chunk: "# Timestep
            // Number-of-chunks Total-count".
            bool vector_mode =
                nheader == 2 && header[0].size() >= 2 &&
                (header[0][1] == "Number-of-rows" || header[0][1] == "Number-of-time-windows" ||
                 header[0][1] == "Number-of-chunks");
            if (!vector_mode) {
                if (nheader < 1) fail("no '# TimeStep ...' column header");
                start_columns(header[0].size());
                t_.names = header[0];
                t_.step_column = 0;
                if (!row(s)) break;
                while (src_.next_line(line)) {
                    auto r = trim(line);
                    if (r.empty() || r[0] == '#') continue;
                    if (!row(r)) break;
                }
            } else {
                read_vector_blocks(s, header[1]);
            }
            break;
        }
        dedupe_names();
        return std::move(t_);
    }

    // Comma-separated values under one header row of names ('#' lines skipped); a column
    // named time or step is the table's time or step.
    Table csv() {
        t_.format = "csv";
        std::string_view line;
        std::string buf;
        bool header = false;
        while (src_.next_line(line)) {
            auto s = trim(line);
            if (s.empty() || s[0] == '#') continue;
            if (!header) {
                std::vector<std::string> names;
                for (std::size_t a = 0;;) {
                    const auto b = s.find(',', a);
                    names.emplace_back(trim(s.substr(a, b == std::string_view::npos ? b : b - a)));
                    if (b == std::string_view::npos) break;
                    a = b + 1;
                }
                start_columns(names.size());
                t_.names = names;
                for (std::size_t c = 0; c < names.size(); ++c) {
                    if (lower(names[c]) == "time" || lower(names[c]) == "t") t_.time_column = c;
                    if (lower(names[c]) == "step") t_.step_column = c;
                }
                header = true;
                continue;
            }
            buf.assign(s);
            std::replace(buf.begin(), buf.end(), ',', ' ');
            if (!row(buf)) break;
        }
        if (!header) fail("no header row of column names");
        dedupe_names();
        return std::move(t_);
    }

  private:
    [[noreturn]] void fail(const std::string& why) const { throw FormatError(src_.place(), why); }

    static std::vector<std::string> tokens(std::string_view s) {
        auto views = split_tokens(s);
        return {views.begin(), views.end()};
    }
    static std::size_t count_tokens(std::string_view s) {
        const char* p = s.data();
        const char* e = p + s.size();
        std::size_t n = 0;
        while (!next_token(p, e).empty())
            ++n;
        return n;
    }

    void start_columns(std::size_t n) {
        t_.names.assign(n, "");
        t_.units.assign(n, "");
        t_.columns.assign(n, {});
    }

    // Appends one data row; false when it is a cut-off last line (dropped with a warning).
    bool row(std::string_view s) {
        const char* p = s.data();
        const char* e = p + s.size();
        std::size_t c = 0;
        values_.clear();
        for (auto tok = next_token(p, e); !tok.empty(); tok = next_token(p, e), ++c) {
            double v;
            if (c >= t_.columns.size())
                fail(fmt::format("row has more than the {} columns of the table",
                                 t_.columns.size()));
            if (!parse_number(tok, v)) {
                if (!src_.last_line_complete()) return cut();
                fail(fmt::format("column {} ('{}'): '{}' is not a number", c + 1, t_.names[c],
                                 std::string(tok.substr(0, 40))));
            }
            values_.push_back(v);
        }
        if (c != t_.columns.size()) {
            if (!src_.last_line_complete()) return cut();
            fail(fmt::format("row has {} values, the table has {} columns", c, t_.columns.size()));
        }
        if (!src_.last_line_complete()) return cut();
        for (std::size_t k = 0; k < c; ++k)
            t_.columns[k].push_back(values_[k]);
        return true;
    }

    bool cut() {
        if (warn_)
            warn_(fmt::format(
                "{}, line {} (byte {}): the last row is cut off and is not read; {} complete rows",
                t_.path, src_.line_number(), src_.line_offset(), t_.rows()));
        return false;
    }

    void read_vector_blocks(std::string_view first, const std::vector<std::string>& row_header) {
        // Columns: TimeStep, then name@row for each row of the first block.
        std::string_view s = first;
        std::size_t nrows = 0;
        bool started = false;
        std::string_view line;
        for (;;) {
            auto head = tokens(s);
            long long step = 0, n = 0;
            if (head.size() < 2 || head.size() > 3 || !parse_number(head[0], step) ||
                !parse_number(head[1], n) || n < 0)
                fail("expected a block header 'TimeStep Number-of-rows' (ave/chunk: and the "
                     "total count)");
            if (!started) {
                nrows = static_cast<std::size_t>(n);
                std::vector<std::string> names{"TimeStep"};
                for (std::size_t r = 1; r <= nrows; ++r)
                    for (std::size_t c = 1; c < row_header.size(); ++c)
                        names.push_back(fmt::format("{}@{}", row_header[c], r));
                start_columns(names.size());
                t_.names = names;
                t_.step_column = 0;
                started = true;
            } else if (static_cast<std::size_t>(n) != nrows) {
                fail(fmt::format("block has {} rows, the first had {}", n, nrows));
            }
            std::vector<double> flat{static_cast<double>(step)};
            for (std::size_t r = 0; r < nrows; ++r) {
                if (!src_.next_line(line) || !src_.last_line_complete()) {
                    cut();
                    return;
                }
                auto vals = tokens(line);
                if (vals.size() != row_header.size())
                    fail(fmt::format("row has {} values, the header names {}", vals.size(),
                                     row_header.size()));
                for (std::size_t c = 1; c < vals.size(); ++c) {
                    double v;
                    if (!parse_number(vals[c], v))
                        fail(fmt::format("'{}' is not a number", vals[c]));
                    flat.push_back(v);
                }
            }
            for (std::size_t k = 0; k < flat.size(); ++k)
                t_.columns[k].push_back(flat[k]);
            do {
                if (!src_.next_line(line)) return;
            } while (trim(line).empty());
            s = trim(line);
        }
    }

    void dedupe_names() {
        for (std::size_t i = 0; i < t_.names.size(); ++i) {
            if (t_.names[i].empty()) t_.names[i] = fmt::format("column{}", i + 1);
            int k = 2;
            for (std::size_t j = 0; j < i; ++j)
                if (t_.names[j] == t_.names[i]) {
                    t_.names[i] = fmt::format("{} ({})", t_.names[i], k++);
                    j = static_cast<std::size_t>(-1);
                }
        }
    }

    TextSource src_;
    const WarningHandler& warn_;
    Table t_;
    std::vector<double> values_;
};

} // namespace

std::size_t Table::index(std::string_view name) const {
    // Repeated legends are renamed "NAME (2)", ...: NAME alone is then ambiguous.
    const std::string second = fmt::format("{} (2)", name);
    if (std::find(names.begin(), names.end(), second) != names.end()) {
        std::vector<std::string> same;
        for (std::size_t i = 0; i < names.size(); ++i)
            if (names[i] == name || names[i].starts_with(std::string(name) + " ("))
                same.push_back(fmt::format("{} = column {}", names[i], i + 1));
        throw InputError(
            fmt::format("{}: column '{}' is ambiguous: {} columns have that name ({}); "
                        "give the name with its (2), or the column number",
                        path, name, same.size(), fmt::join(same, ", ")));
    }
    for (std::size_t i = 0; i < names.size(); ++i)
        if (names[i] == name) return i;
    for (std::size_t i = 0; i < names.size(); ++i)
        if (lower(names[i]) == lower(name)) return i;
    std::size_t k = 0;
    if (parse_number(name, k) && k >= 1 && k <= names.size()) return k - 1;
    std::string best = nearest(name, names);
    throw InputError(fmt::format("{}: no column '{}'{}; columns: {}", path, name,
                                 best.empty() ? "" : fmt::format(" (did you mean '{}'?)", best),
                                 fmt::join(names, ", ")));
}

Table read_table(const std::string& path, const std::string& format, const WarningHandler& warn) {
    require_regular_file(path);
    std::string f = format;
    if (f.empty()) {
        std::string head = first_lines(path);
        if (looks_like_ave_time(head))
            f = "lammps-ave-time";
        else if (looks_like_xvg(head) || path.ends_with(".xvg"))
            f = "xvg";
        else if (path.ends_with(".csv"))
            f = "csv";
        else
            throw InputError(path + ": not a table cg knows (GROMACS .xvg, LAMMPS fix ave/time, "
                                    ".csv with a header row)");
    }
    TableParser parser(path, warn);
    if (f == "xvg") return parser.xvg();
    if (f == "lammps-ave-time") return parser.ave_time();
    if (f == "csv") return parser.csv();
    throw InputError(fmt::format("unknown table format '{}' (xvg, lammps-ave-time or csv)", f));
}

bool is_table(const std::string& path) {
    std::string head = first_lines(path);
    return looks_like_ave_time(head) || looks_like_xvg(head) || path.ends_with(".csv");
}

void select_rows(Table& t, const FrameSelection& sel, std::optional<double> timestep) {
    const bool by_time = sel.time_begin || sel.time_end;
    if (by_time && !t.time_column && !(t.step_column && timestep))
        throw InputError(t.path + ": a time range needs times (a time column, or steps and "
                                  "--timestep)");
    const std::size_t n = t.rows(), end = std::min(sel.end.value_or(n), n);
    std::vector<std::size_t> keep;
    // The stride counts from the first row selected (the first at or after time_begin), as for
    // trajectories.
    bool searching = sel.time_begin.has_value();
    for (std::size_t r = sel.begin.value_or(0); r < end;
         r += searching ? 1 : std::max<std::size_t>(sel.stride, 1)) {
        if (by_time) {
            double time = t.time_column ? t.columns[*t.time_column][r]
                                        : t.columns[*t.step_column][r] * *timestep;
            if ((sel.time_begin && time < *sel.time_begin) ||
                (sel.time_end && time > *sel.time_end))
                continue;
        }
        searching = false;
        keep.push_back(r);
    }
    if (keep.size() == n) return;
    for (auto& c : t.columns) {
        std::vector<double> kept(keep.size());
        for (std::size_t k = 0; k < keep.size(); ++k)
            kept[k] = c[keep[k]];
        c = std::move(kept);
    }
}

} // namespace cg::io
