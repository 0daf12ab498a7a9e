#include "io/lammps_run.hpp"

#include "io/text_parse.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numeric>
#include <optional>
#include <regex>
#include <sstream>

#ifdef CG_WITH_LAMMPS
#include <lammps/library.h>
// MPI's C interface only (Open MPI's header would bring its C++ bindings).
#define OMPI_SKIP_MPICXX 1
#include <mpi.h>
#endif

namespace cg::io {

namespace {

std::vector<std::string> words_of(const std::string& s) {
    std::istringstream in(s);
    std::vector<std::string> w;
    for (std::string t; in >> t;)
        w.push_back(t);
    return w;
}

// The text of a line before its comment: '#' outside quotes.
std::string strip_comment(const std::string& s) {
    char quote = 0;
    for (std::size_t i = 0; i < s.size(); ++i) {
        if (s.compare(i, 3, "\"\"\"") == 0) {
            if (quote == 0)
                quote = 'T';
            else if (quote == 'T')
                quote = 0;
            i += 2;
            continue;
        }
        const char c = s[i];
        if (quote == 0 && (c == '"' || c == '\''))
            quote = c;
        else if (quote == c)
            quote = 0;
        else if (quote == 0 && c == '#')
            return s.substr(0, i);
    }
    return s;
}

// A word without the quotes around it ("1500" is 1500).
std::string_view unquoted(std::string_view w) {
    if (w.size() >= 2 && (w.front() == '"' || w.front() == '\'') && w.back() == w.front())
        w = w.substr(1, w.size() - 2);
    return w;
}

// The words of a command with its quotes taken as spaces: the commands an `if` or a
// `partition` gives LAMMPS, word by word.
std::vector<std::string> unquoted_words(const std::string& text) {
    std::string spaced = text;
    for (char& ch : spaced)
        if (ch == '"' || ch == '\'') ch = ' ';
    return words_of(spaced);
}

// An `if` or `partition` whose commands include a run or an include ("run 100" among its
// quoted commands): LAMMPS would run it whole, unsampled.
std::string runs_inside(const std::vector<std::string>& w) {
    for (const char* word : {"run", "include"})
        if (std::find(w.begin() + 1, w.end(), word) != w.end()) return word;
    return {};
}

// What would end a run early, which acts on one of cg's pieces at a time (each a run of its
// own): a fix halt whose error is soft or continue (or a variable), a timer timeout that is not
// off. Found in a command's words, those of an `if` included. Empty where there is none.
std::string ends_runs_early(const std::vector<std::string>& w) {
    auto lower = [](std::string v) {
        for (char& ch : v)
            ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
        return v;
    };
    for (std::size_t k = 0; k < w.size(); ++k) {
        if (w[k] == "halt")
            for (std::size_t e = k + 1; e + 1 < w.size(); ++e)
                if (w[e] == "error" &&
                    (w[e + 1] == "soft" || w[e + 1] == "continue" ||
                     w[e + 1].find('$') != std::string::npos || w[e + 1].rfind("v_", 0) == 0))
                    return fmt::format("a fix halt with `error {}`", w[e + 1]);
        if (w[k] == "timer")
            for (std::size_t e = k + 1; e + 1 < w.size(); ++e)
                if (w[e] == "timeout" && lower(w[e + 1]) != "off" && lower(w[e + 1]) != "unlimited")
                    return fmt::format("a timer timeout of {}", w[e + 1]);
    }
    return {};
}

std::size_t count_triple_quotes(const std::string& s) {
    std::size_t n = 0;
    for (std::size_t i = s.find("\"\"\""); i != std::string::npos; i = s.find("\"\"\"", i + 3))
        ++n;
    return n;
}

void read_into(const std::string& path, std::vector<LammpsCommand>& out, int depth,
               const std::string& from) {
    std::ifstream in(path);
    if (!in)
        throw FileError(path, from.empty() ? "cannot open the LAMMPS input"
                                           : "cannot open it (included at " + from + ")");
    std::string line;
    std::size_t number = 0;
    while (std::getline(in, line)) {
        ++number;
        const std::size_t first = number;
        // Continuation lines (a last printable '&') and a """ ... """ block are one command.
        auto last_printable = [](const std::string& s) {
            const auto e = s.find_last_not_of(" \t\r");
            return e == std::string::npos ? '\0' : s[e];
        };
        std::string text = line;
        while (last_printable(text) == '&') {
            text.erase(text.find_last_of('&'));
            if (!std::getline(in, line)) break;
            ++number;
            text += " " + line;
        }
        while (count_triple_quotes(text) % 2 == 1) {
            if (!std::getline(in, line))
                throw InputError(
                    fmt::format("{}:{}: a \"\"\" block that is not closed", path, first));
            ++number;
            text += "\n" + line;
        }
        text = strip_comment(text);
        const auto w = words_of(text);
        if (w.empty()) continue;
        const std::string where = fmt::format("{}:{}", path, first);
        LammpsCommand c{text, path, first, w.front()};
        if (c.word == "include") {
            if (w.size() != 2 || w[1].find('$') != std::string::npos)
                throw InputError(fmt::format(
                    "{}: `{}`: in-situ, cg reads the included file itself and needs its name as "
                    "it is (no variable in it)",
                    where, trim(text)));
            if (depth > 16) throw InputError(where + ": includes nested more than 16 deep");
            read_into(w[1], out, depth + 1, where);
            continue;
        }
        if (c.word == "jump")
            throw InputError(fmt::format(
                "{}: `{}`: in-situ, cg runs the input command by command and cannot follow a jump "
                "(a loop, or another file): unroll the loop, or write a dump and read that",
                where, trim(text)));
        if (c.word == "rerun")
            throw InputError(
                fmt::format("{}: `rerun` reads a dump: read that dump with cg instead", where));
        if (c.word == "run") {
            if (w.size() < 2) throw InputError(where + ": `run` needs a number of steps");
            for (std::size_t k = 2; k < w.size(); ++k) {
                const std::string& kw = w[k];
                if (kw == "upto") continue;
                if (kw == "start" || kw == "stop" || kw == "pre" || kw == "post") {
                    if (++k == w.size())
                        throw InputError(fmt::format("{}: `run ... {}` needs a value", where, kw));
                    continue;
                }
                throw InputError(fmt::format(
                    "{}: `run ... {}`: in-situ, cg runs `run N [upto] [start S] [stop S] "
                    "[pre ...] [post ...]`; it samples every N steps itself (no `every`)",
                    where, kw));
            }
        }
        const auto uw = unquoted_words(text);
        if (c.word == "if" || c.word == "partition")
            if (const auto inside = runs_inside(uw); !inside.empty())
                throw InputError(fmt::format(
                    "{}: `{}`: {} inside `{}` would not be sampled: write it as a command of "
                    "its own",
                    where, trim(text), inside == "run" ? "a run" : "an include", c.word));
        // What ends a run early acts on one of cg's pieces at a time, each a run of its own:
        // the run would go on to its end, or never end.
        if (c.word == "fix" || c.word == "timer" || c.word == "if")
            if (const auto early = ends_runs_early(uw); !early.empty())
                throw InputError(fmt::format(
                    "{}: `{}`: in-situ, cg runs each run in pieces of --every steps, and {} "
                    "would end or skip only the pieces: leave it out, or give a fix halt "
                    "`error hard` (LAMMPS then stops, and cg with it), or write a dump and read "
                    "that",
                    where, trim(text), early));
        const bool quit = c.word == "quit";
        out.push_back(std::move(c));
        if (quit) break;
    }
}

} // namespace

std::vector<LammpsCommand> read_lammps_input(const std::string& path) {
    std::vector<LammpsCommand> out;
    read_into(path, out, 0, "");
    return out;
}

#ifndef CG_WITH_LAMMPS

bool lammps_available() {
    return false;
}

namespace {
[[noreturn]] void unavailable(const std::string& path) {
    throw InputError(fmt::format("{}: this cg was built without liblammps (install Debian's "
                                 "liblammps-dev and build again) and cannot run a LAMMPS input",
                                 path));
}
} // namespace

Table run_lammps_table(const std::string& path, const LammpsRunOptions&) {
    unavailable(path);
}
std::unique_ptr<Reader> open_lammps_run(const std::string& path, ReadOptions) {
    unavailable(path);
}

#else

bool lammps_available() {
    return true;
}

namespace {

// What LAMMPS is doing, for the message cg adds when LAMMPS ends the process on an error of its
// own (this build of LAMMPS has no exceptions: Error::all closes its log and calls exit(),
// Error::one calls MPI_Abort). Never destroyed: it is read at exit.
struct Running {
    bool active = false, starting = false;
    std::string where, command, log;
    std::filesystem::file_time_type since; ///< when LAMMPS was started (a log older is not its)
};
Running& running() {
    static auto* r = new Running;
    return *r;
}

} // namespace

void report_lammps_error() {
    Running& r = running();
    if (!r.active) return;
    std::string error;
    std::error_code ec;
    const bool fresh = !r.log.empty() && r.log != "none" &&
                       std::filesystem::last_write_time(r.log, ec) >= r.since && !ec;
    if (fresh) {
        std::ifstream in(r.log);
        for (std::string line; std::getline(in, line);)
            if (line.rfind("ERROR", 0) == 0) error = line;
    }
    if (r.starting) {
        std::fprintf(stderr, "cg: LAMMPS did not start with %s%s%s\n", r.command.c_str(),
                     error.empty() ? " (an argument it does not take? Debian's LAMMPS has no "
                                     "OPENMP or KOKKOS package: no -sf omp, -k on)"
                                   : ": ",
                     error.c_str());
        r.active = false;
        return;
    }
    std::fprintf(stderr, "cg: LAMMPS stopped with an error at %s (`%s`)%s%s\n", r.where.c_str(),
                 r.command.c_str(), error.empty() ? "" : ": ", error.c_str());
    if (error.empty())
        std::fprintf(stderr, "cg: LAMMPS's own message is in %s\n",
                     r.log == "none" ? "its screen output (-screen)" : r.log.c_str());
    r.active = false;
}

namespace {

void at_exit() {
    report_lammps_error();
}

constexpr int image_bits = 10, image_mask = (1 << image_bits) - 1,
              image_max = 1 << (image_bits - 1);

class LammpsRun {
  public:
    LammpsRun(const std::string& path, const LammpsRunOptions& o)
        : path_(path), every_(static_cast<std::int64_t>(o.every)), from_run_(o.from_run),
          script_(read_lammps_input(path)), globals_(o.global_values), warn_(o.warn) {
        running().log.clear();
        if (o.every == 0)
            throw InputError(path + ": a LAMMPS input read in-situ needs --every N (a scene's "
                                    "[input] every: the MD steps between the frames cg takes)");
        std::size_t runs = 0;
        for (const auto& c : script_)
            runs += c.word == "run" ? 1 : 0;
        if (runs == 0)
            throw InputError(path + ": the LAMMPS input has no `run` command: nothing to sample");
        if (from_run_ == 0 || from_run_ > runs)
            throw InputError(fmt::format("{}: --from-run ([input] from_run) {}: the input has {} "
                                         "run command{} (at the top level, includes expanded)",
                                         path, from_run_, runs, runs == 1 ? "" : "s"));
        // LAMMPS writes its log (log.lammps unless -log says) and, unless -screen says, nothing
        // to the terminal: cg's own progress line and results stay readable.
        std::vector<std::string> args = {"cg"};
        bool screen = false;
        log_ = "log.lammps";
        for (std::size_t k = 0; k < o.args.size(); ++k) {
            if (o.args[k] == "-screen" || o.args[k] == "-sc") screen = true;
            if ((o.args[k] == "-log" || o.args[k] == "-l") && k + 1 < o.args.size())
                log_ = o.args[k + 1];
            if (o.args[k] == "-in" || o.args[k] == "-i")
                throw InputError("the LAMMPS arguments name an input (-in): the input is " + path);
        }
        if (!screen) args.insert(args.end(), {"-screen", "none"});
        args.insert(args.end(), o.args.begin(), o.args.end());
        std::vector<char*> argv;
        for (auto& a : args)
            argv.push_back(a.data());
        static const bool registered = [] {
            running();
            std::atexit(at_exit);
            std::atexit(lammps_mpi_finalize);
            return true;
        }();
        (void)registered;
        // LAMMPS checks its arguments as it starts and ends the process on a bad one.
        running().active = running().starting = true;
        running().where = "the start of LAMMPS";
        running().command = "--lammps-args \"" + fmt::format("{}", fmt::join(o.args, " ")) + "\"";
        running().log = log_;
        running().since = std::filesystem::file_time_type::clock::now();
        lmp_ = lammps_open_no_mpi(static_cast<int>(argv.size()), argv.data(), nullptr);
        running().active = running().starting = false;
        if (!lmp_) throw InputError(path + ": LAMMPS could not be started");
        running().log = log_;
        if (lammps_extract_setting(lmp_, "world_size") > 1) {
            lammps_close(lmp_);
            throw InputError(path + ": in-situ, LAMMPS runs in cg's one process: run cg without "
                                    "mpirun");
        }
    }
    ~LammpsRun() {
        if (lmp_) lammps_close(lmp_);
    }
    LammpsRun(const LammpsRun&) = delete;
    LammpsRun& operator=(const LammpsRun&) = delete;

    /// Runs on to the next step to sample; false at the end of the input.
    bool advance() {
        for (;;) {
            if (stopped_) {
                // The rest of the input as LAMMPS runs it after a timeout: its runs skipped.
                while (next_ < script_.size() && script_[next_].word != "quit")
                    execute(script_[next_].text, script_[next_]), ++next_;
                return false;
            }
            if (in_run_) {
                const std::int64_t now = step();
                if (now >= run_end_) {
                    end_run();
                    continue;
                }
                const std::int64_t target = std::min(run_end_, (now / every_ + 1) * every_);
                execute(fmt::format("run {} start {} stop {} pre no post no", target - now,
                                    run_start_, run_stop_),
                        *run_command_);
                if (step() == now) {
                    // LAMMPS skipped the piece: a fix halt or a timeout (one cg did not see in
                    // the input) ended the run, and LAMMPS skips every run after it.
                    if (warn_)
                        warn_(fmt::format(
                            "{}:{}: LAMMPS stopped the run at step {} (a fix halt or a timer "
                            "timeout): the frames end there",
                            run_command_->file, run_command_->line, now));
                    end_run();
                    stopped_ = true;
                    continue;
                }
                if (sample_here()) return true;
                continue;
            }
            if (next_ == script_.size()) return false;
            const LammpsCommand& c = script_[next_++];
            if (c.word == "quit") return false;
            // The runs before --from-run (an equilibration) are run as the input has them.
            if (c.word != "run" || ++runs_seen_ < from_run_) {
                unsampled(c);
                continue;
            }
            begin_run(c);
            if (sample_here()) return true;
        }
    }

    /// The number of frames the input will give, before the first: the commands before the
    /// first sampled run are run (an equilibration), then the steps of the runs to come are
    /// counted. Known where each run after the first sampled one has a number of steps written
    /// out, and nothing between them moves the step (reset_timestep, minimize, a restart, a
    /// dump read, clear); else nullopt, with `why` naming the command.
    std::optional<std::size_t> frames_ahead(std::string& why) {
        if (counted_) return *counted_;
        if (in_run_ || last_sample_ >= 0)
            throw std::logic_error("LammpsRun::frames_ahead after the first frame");
        while (next_ < script_.size()) {
            const LammpsCommand& c = script_[next_];
            if (c.word == "quit" || (c.word == "run" && runs_seen_ + 1 >= from_run_)) break;
            ++next_;
            if (c.word == "run") ++runs_seen_;
            unsampled(c);
        }
        static const std::vector<std::string> moves_step = {
            "reset_timestep", "minimize", "read_restart", "read_data",
            "read_dump",      "clear",    "rerun"};
        auto moves = [&](const LammpsCommand& c) {
            const auto w = words_of(c.text);
            for (const auto& m : moves_step)
                if (c.word == m || (c.word == "if" && std::find(w.begin(), w.end(), m) != w.end()))
                    return m;
            return std::string{};
        };
        std::int64_t now = step(), last = last_sample_;
        std::size_t frames = 0;
        std::string moved; // a command that moves the step, before a run to come
        for (std::size_t k = next_; k < script_.size(); ++k) {
            const LammpsCommand& c = script_[k];
            if (c.word == "quit") break;
            if (c.word != "run") {
                if (const auto m = moves(c); !m.empty() && moved.empty())
                    moved = fmt::format("{}:{} (`{}`)", c.file, c.line, m);
                continue;
            }
            const auto w = words_of(c.text);
            if (!moved.empty()) {
                why = fmt::format("{} comes before the run at {}:{}", moved, c.file, c.line);
                return std::nullopt;
            }
            std::int64_t n = 0;
            if (k == next_) {
                n = evaluate(w[1], c); // as begin_run will, at the same point of the input
            } else if (std::string_view a = unquoted(w[1]); !parse_number(a, n) || n < 0) {
                why = fmt::format("the run at {}:{} (`{}`) has its number of steps from a "
                                  "variable, known only when it comes",
                                  c.file, c.line, shown(c.text));
                return std::nullopt;
            }
            const bool upto = std::find(w.begin() + 2, w.end(), "upto") != w.end();
            const std::int64_t end = upto ? n : now + n;
            if (end < now) {
                why = fmt::format("the run at {}:{} ends before it starts", c.file, c.line);
                return std::nullopt;
            }
            // The multiples of N in [now, end], the first once (as sample_here takes them).
            const std::int64_t first = (now + every_ - 1) / every_ * every_;
            if (first <= end) {
                frames += static_cast<std::size_t>((end - first) / every_ + 1);
                if (first == last) --frames;
                last = end / every_ * every_;
            }
            now = end;
        }
        counted_ = frames;
        return frames;
    }

    std::int64_t step() const {
        return *static_cast<std::int64_t*>(lammps_extract_global(lmp_, "ntimestep"));
    }
    /// LAMMPS's time as a dump of the user's run gives it: the time and step where that run
    /// began (LAMMPS moves them on at the end of each run, so each piece would round anew).
    double time() const {
        const double dt = *static_cast<double*>(lammps_extract_global(lmp_, "dt"));
        return run_atime_ + static_cast<double>(step() - run_atimestep_) * dt;
    }
    std::string units() const {
        const char* u = static_cast<const char*>(lammps_extract_global(lmp_, "units"));
        return u ? u : "";
    }

    /// The state now, ordered by atom id, as a dump of id type x y z ix iy iz vx vy vz fx fy fz
    /// (and the masses) gives it.
    void fill(Frame& f) const {
        f.clear();
        const int nlocal = *static_cast<int*>(lammps_extract_global(lmp_, "nlocal"));
        const auto n = static_cast<std::size_t>(nlocal);
        const int* id = static_cast<int*>(lammps_extract_atom(lmp_, "id"));
        const int* type = static_cast<int*>(lammps_extract_atom(lmp_, "type"));
        const int* image = static_cast<int*>(lammps_extract_atom(lmp_, "image"));
        auto** x = static_cast<double**>(lammps_extract_atom(lmp_, "x"));
        auto** v = static_cast<double**>(lammps_extract_atom(lmp_, "v"));
        auto** force = static_cast<double**>(lammps_extract_atom(lmp_, "f"));
        const double* rmass = static_cast<double*>(lammps_extract_atom(lmp_, "rmass"));
        const double* mass = static_cast<double*>(lammps_extract_atom(lmp_, "mass"));
        f.step = step();
        f.time = time();
        f.natoms = n;
        std::vector<std::size_t> order(n);
        std::iota(order.begin(), order.end(), std::size_t{0});
        if (id)
            std::sort(order.begin(), order.end(), [id](auto a, auto b) { return id[a] < id[b]; });
        f.ids.resize(id ? n : 0);
        f.types.resize(type ? n : 0);
        f.masses.resize(rmass || (mass && type) ? n : 0);
        f.positions.resize(3 * n);
        f.velocities.resize(v ? 3 * n : 0);
        f.forces.resize(force ? 3 * n : 0);
        f.images.resize(image ? 3 * n : 0);
        for (std::size_t k = 0; k < n; ++k) {
            const std::size_t i = order[k];
            if (id) f.ids[k] = id[i];
            if (type) f.types[k] = type[i];
            if (rmass)
                f.masses[k] = rmass[i];
            else if (mass && type)
                f.masses[k] = mass[type[i]];
            for (std::size_t c = 0; c < 3; ++c) {
                f.positions[3 * k + c] = x[i][c];
                if (v) f.velocities[3 * k + c] = v[i][c];
                if (force) f.forces[3 * k + c] = force[i][c];
            }
            if (image) {
                const int m = image[i];
                f.images[3 * k] = (m & image_mask) - image_max;
                f.images[3 * k + 1] = (m >> image_bits & image_mask) - image_max;
                f.images[3 * k + 2] = (m >> (2 * image_bits)) - image_max;
            }
        }
        double lo[3], hi[3], xy = 0, yz = 0, xz = 0;
        int periodic[3], changed = 0;
        lammps_extract_box(lmp_, lo, hi, &xy, &yz, &xz, periodic, &changed);
        Box b;
        b.matrix = {hi[0] - lo[0], 0, 0, xy, hi[1] - lo[1], 0, xz, yz, hi[2] - lo[2]};
        b.origin = {lo[0], lo[1], lo[2]};
        for (std::size_t c = 0; c < 3; ++c)
            b.periodic[c] = periodic[c] != 0;
        f.box = b;
        f.wrapped = true;
    }

    /// The global values named, at this step (from cg's fix ave/time, which LAMMPS evaluates
    /// at the end of each step to sample, as a fix ave/time of the user's own would).
    std::vector<double> globals() const {
        std::vector<double> out;
        for (std::size_t k = 0; k < globals_.size(); ++k) {
            const int type = globals_.size() == 1 ? LMP_TYPE_SCALAR : LMP_TYPE_VECTOR;
            auto* p = static_cast<double*>(lammps_extract_fix(lmp_, "cg_insitu", LMP_STYLE_GLOBAL,
                                                              type, static_cast<int>(k), 0));
            out.push_back(p ? *p : std::numeric_limits<double>::quiet_NaN());
            lammps_free(p);
        }
        return out;
    }

    const std::string& path() const { return path_; }

  private:
    void execute(const std::string& text, const LammpsCommand& from, const std::string& why = {}) {
        running().active = true;
        running().where = why.empty() ? fmt::format("{}:{}", from.file, from.line)
                                      : fmt::format("{}:{}, {}", from.file, from.line, why);
        running().command = shown(text);
        if (text.find('\n') != std::string::npos)
            lammps_commands_string(lmp_, text.c_str());
        else
            lammps_command(lmp_, text.c_str());
        running().active = false;
    }

    // A command as a message shows it: on one line, white space collapsed, clipped.
    static std::string shown(const std::string& text) {
        std::string out;
        for (const auto& w : words_of(text))
            out += (out.empty() ? "" : " ") + w;
        if (out.size() > 100) out = out.substr(0, 97) + "...";
        return out;
    }

    // A command of the input run as it is, unsampled.
    void unsampled(const LammpsCommand& c) {
        execute(c.text, c);
        if (c.word == "thermo_style") thermo_style_ = c.text, thermo_modify_.clear();
        if (c.word == "thermo_modify") thermo_modify_.push_back(c.text);
        // `clear` deletes cg's fix with everything else: it is defined again.
        if (c.word == "clear") globals_defined_ = false;
    }

    // The value of a run's argument (a number or a $-expression) as LAMMPS evaluates it.
    std::int64_t evaluate(const std::string& arg, const LammpsCommand& c) {
        execute("variable cg_insitu_value equal " + arg, c);
        auto* p = static_cast<double*>(lammps_extract_variable(lmp_, "cg_insitu_value", nullptr));
        const double v = p ? *p : std::numeric_limits<double>::quiet_NaN();
        lammps_free(p);
        execute("variable cg_insitu_value delete", c);
        if (!(v >= 0) || v != std::floor(v) || v > 9e15)
            throw InputError(fmt::format("{}:{}: `{}`: {} is {:g}, not a number of steps", c.file,
                                         c.line, trim(c.text), arg, v));
        return static_cast<std::int64_t>(v);
    }

    void begin_run(const LammpsCommand& c) {
        const auto w = words_of(c.text);
        std::optional<std::int64_t> start, stop;
        bool upto = false;
        std::string pre = "yes";
        for (std::size_t k = 2; k < w.size(); ++k) {
            if (w[k] == "upto")
                upto = true;
            else if (w[k] == "start")
                start = evaluate(w[++k], c);
            else if (w[k] == "stop")
                stop = evaluate(w[++k], c);
            else if (w[k] == "pre")
                pre = w[++k];
            else
                ++k; // post: cg ends each piece with `post no`
        }
        if (!globals_defined_ && !globals_.empty()) {
            // Thermo keywords through variables of their own; c_, v_ and f_ names as they are.
            std::string values;
            for (std::size_t k = 0; k < globals_.size(); ++k) {
                const std::string& g = globals_[k];
                if (g.rfind("c_", 0) == 0 || g.rfind("v_", 0) == 0 || g.rfind("f_", 0) == 0) {
                    values += " " + g;
                } else {
                    execute(fmt::format("variable cg_insitu_{} equal {}", k, g), c,
                            "cg's variable for --column " + g);
                    values += fmt::format(" v_cg_insitu_{}", k);
                }
            }
            execute(fmt::format("fix cg_insitu all ave/time {} 1 {}{}", every_, every_, values), c,
                    "cg's fix ave/time for the --column values");
            globals_defined_ = true;
        }
        const std::int64_t now = step(), n = evaluate(w[1], c);
        run_end_ = upto ? n : now + n;
        if (run_end_ < now)
            throw InputError(fmt::format("{}:{}: `{}`: step {} is already past {}", c.file, c.line,
                                         trim(c.text), now, run_end_));
        run_start_ = start.value_or(now);
        run_stop_ = stop.value_or(run_end_);
        run_command_ = &c;
        run_atime_ = *static_cast<double*>(lammps_extract_global(lmp_, "atime"));
        run_atimestep_ = *static_cast<std::int64_t*>(lammps_extract_global(lmp_, "atimestep"));
        // Each piece writes thermo output at its first and last steps, off the input's thermo
        // interval: a thermo_style of the input's with a variable of a fix (v_x = f_ID, valid
        // only every Nfreq steps) would then stop LAMMPS. During the pieces thermo prints
        // LAMMPS's default style; the input's own is given back when the run ends.
        if (!thermo_style_.empty()) {
            execute("thermo_style one", c, "cg's default thermo output during the pieces");
            for (const auto& m : thermo_modify_)
                if (const auto safe = behaviour_of(m); !safe.empty())
                    execute("thermo_modify " + safe, c, "the input's thermo_modify, again");
        }
        // The setup (forces, the first thermo line, the fixes' setup) at the step the run starts.
        execute(fmt::format("run 0 start {} stop {} pre {} post no", run_start_, run_stop_, pre), c,
                globals_.empty() ? "cg's setup of this run"
                                 : "cg's setup of this run, where the --column values are first "
                                   "evaluated");
        in_run_ = true;
    }

    // The input's thermo output again, after the pieces of a run.
    void end_run() {
        in_run_ = false;
        if (thermo_style_.empty()) return;
        execute(thermo_style_, *run_command_, "the input's thermo_style, given back");
        for (const auto& m : thermo_modify_)
            execute(m, *run_command_, "the input's thermo_modify, given back");
    }

    // The options of a thermo_modify that change what LAMMPS does or the values of thermo
    // keywords (lost atoms, normalisation, the temperature and pressure computes), not the
    // columns of a style: they hold under `thermo_style one` too.
    static std::string behaviour_of(const std::string& command) {
        const auto w = words_of(command);
        std::string out;
        for (std::size_t k = 1; k + 1 < w.size(); ++k) {
            const std::string& key = w[k];
            if (key == "lost" || key == "lost/bond" || key == "norm" || key == "flush" ||
                key == "temp" || key == "press" || key == "warn")
                out += (out.empty() ? "" : " ") + key + " " + w[++k];
            else if (key == "format")
                k += w[k + 1] == "none" ? 1 : 2;
            else
                ++k;
        }
        return out;
    }

    // A step to sample: a multiple of N, once (a run that starts where the last ended gives its
    // first step again, as a dump does not).
    bool sample_here() {
        const std::int64_t now = step();
        if (now % every_ != 0 || now == last_sample_) return false;
        last_sample_ = now;
        return true;
    }

    std::string path_, log_;
    std::int64_t every_;
    std::size_t from_run_, runs_seen_ = 0;
    std::string thermo_style_;               ///< the input's last thermo_style, if any
    std::vector<std::string> thermo_modify_; ///< and the input's thermo_modify after it
    std::vector<LammpsCommand> script_;
    std::vector<std::string> globals_;
    void* lmp_ = nullptr;
    std::size_t next_ = 0;
    bool in_run_ = false, globals_defined_ = false;
    std::int64_t run_end_ = 0, run_start_ = 0, run_stop_ = 0, last_sample_ = -1;
    double run_atime_ = 0;
    std::int64_t run_atimestep_ = 0;
    const LammpsCommand* run_command_ = nullptr;
    std::optional<std::size_t> counted_;
    WarningHandler warn_;
    bool stopped_ = false; ///< LAMMPS ended the runs early (a halt or a timeout)
};

class LammpsRunReader final : public Reader {
  public:
    LammpsRunReader(const std::string& path, ReadOptions o) : Reader(path, o) {
        LammpsRunOptions ro;
        ro.every = o.lammps_every;
        ro.from_run = o.lammps_from_run;
        ro.args = o.lammps_args;
        ro.warn = o.warn;
        run_ = std::make_unique<LammpsRun>(path, ro);
    }
    std::string format() const override { return "lammps-run"; }
    bool in_order_only() const override { return true; }
    bool next(Frame& frame) override {
        if (!run_->advance()) return false;
        run_->fill(frame);
        // --timestep: step x dt, as the mapping takes it, already for a selection by time.
        if (options_.timestep) frame.time = static_cast<double>(frame.step) * *options_.timestep;
        if (position_ == 0) info_.set_lammps_units(run_->units());
        ++position_;
        return true;
    }
    bool skip() override {
        if (!run_->advance()) return false;
        ++position_;
        return true;
    }
    std::size_t frame_count() override {
        if (position_ > 0)
            throw InputError(path_ + ": in-situ, the frames are counted before the first only");
        std::string why;
        if (const auto n = run_->frames_ahead(why)) return *n;
        throw FramesNotKnownAhead(fmt::format(
            "{}: in-situ, the number of frames is not known before the run: {}", path_, why));
    }
    void seek(std::size_t index) override {
        if (index == position_) return;
        throw InputError(fmt::format("{}: in-situ, frames come in order (frame {} asked, frame {} "
                                     "next)",
                                     path_, index, position_));
    }

  private:
    std::unique_ptr<LammpsRun> run_;
};

} // namespace

Table run_lammps_table(const std::string& path, const LammpsRunOptions& options) {
    if (options.global_values.empty())
        throw InputError(path + ": no global value named (--column c_ID[i], v_name or a thermo "
                                "keyword)");
    // A name, not a table's column number or a formula (which LAMMPS would evaluate as one).
    static const std::regex name(R"(([cvf]_[A-Za-z0-9_]+(\[[0-9]+\])?)|[A-Za-z][A-Za-z0-9_/]*)");
    for (const auto& g : options.global_values)
        if (!std::regex_match(g, name))
            throw InputError(fmt::format(
                "--column {}: in-situ, a column is a global value of the run: c_ID, c_ID[i], "
                "v_name, f_ID, f_ID[i] or a thermo keyword such as pxy (not a number or a "
                "formula: define a variable in the input and give v_name)",
                g));
    LammpsRun run(path, options);
    Table t;
    t.path = path;
    t.format = "lammps-run";
    t.title = "in-situ: " + path;
    t.names = {"TimeStep", "Time"};
    t.names.insert(t.names.end(), options.global_values.begin(), options.global_values.end());
    t.columns.resize(t.names.size());
    t.step_column = 0;
    t.time_column = 1;
    while (run.advance()) {
        t.columns[0].push_back(static_cast<double>(run.step()));
        t.columns[1].push_back(run.time());
        const auto g = run.globals();
        for (std::size_t k = 0; k < g.size(); ++k)
            t.columns[2 + k].push_back(g[k]);
    }
    return t;
}

std::unique_ptr<Reader> open_lammps_run(const std::string& path, ReadOptions options) {
    return std::make_unique<LammpsRunReader>(path, std::move(options));
}

#endif

} // namespace cg::io

#ifdef CG_WITH_LAMMPS
// LAMMPS's Error::one ends the process through MPI_Abort, which runs no exit handler: this
// definition (MPI's profiling interface: the program's MPI_Abort is the one liblammps calls)
// says where in the input LAMMPS stopped, then aborts as MPI would.
// In a world of one process (cg without mpirun) it ends the process as LAMMPS's exit() would,
// without Open MPI's banner about aborting a parallel job.
extern "C" int MPI_Abort(MPI_Comm comm, int errorcode) {
    cg::io::report_lammps_error();
    int size = 0;
    if (PMPI_Comm_size(MPI_COMM_WORLD, &size) == MPI_SUCCESS && size == 1) {
        std::fflush(nullptr);
        std::_Exit(errorcode);
    }
    return PMPI_Abort(comm, errorcode);
}
#endif
