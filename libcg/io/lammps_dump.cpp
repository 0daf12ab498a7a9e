// Frame layout (LAMMPS dump_custom.cpp writes it; "ITEM: UNITS" only in the first frame):
//   [ITEM: UNITS / unit style] [ITEM: TIME / t] ITEM: TIMESTEP / step / ITEM: NUMBER OF ATOMS / n
//   ITEM: BOX BOUNDS [xy xz yz] f f f / 3 lines "lo hi [tilt]" / ITEM: ATOMS col... / n lines
#include "io/lammps_dump.hpp"

#include "io/text_parse.hpp"
#include "io/text_source.hpp"

#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <exception>
#include <limits>
#include <map>
#include <numeric>

namespace cg::io {

namespace {

enum class Col : std::uint8_t { skip, id, type, mol, mass, element, pos, image, vel, force, extra };
enum class PosKind : std::uint8_t { none, wrapped, unwrapped, scaled, scaled_unwrapped };

struct Column {
    Col kind = Col::skip;
    std::uint8_t axis = 0;
    std::uint32_t extra = 0; // index into extra_names
};

struct Layout {
    std::vector<Column> columns;
    std::vector<std::string> names; // of the columns, as in the ITEM: ATOMS line
    std::array<PosKind, 3> pos{PosKind::none, PosKind::none, PosKind::none};
    std::vector<std::string> extra_names;
    bool has_id = false, has_type = false, has_mol = false, has_mass = false, has_element = false;
    bool has_image = false, has_vel = false, has_force = false;
};

int axis_of(char c) {
    return c == 'x' ? 0 : c == 'y' ? 1 : c == 'z' ? 2 : -1;
}

Layout make_layout(const std::vector<std::string_view>& names) {
    Layout L;
    std::array<bool, 3> img{}, vel{}, frc{};
    for (auto name : names) {
        Column c;
        int ax = name.empty() ? -1 : axis_of(name[0]);
        auto suffix = ax >= 0 ? name.substr(1) : std::string_view{};
        PosKind pk = PosKind::none;
        if (ax >= 0) {
            if (suffix.empty())
                pk = PosKind::wrapped;
            else if (suffix == "u")
                pk = PosKind::unwrapped;
            else if (suffix == "s")
                pk = PosKind::scaled;
            else if (suffix == "su")
                pk = PosKind::scaled_unwrapped;
        }
        if (name == "id" && !L.has_id) {
            c.kind = Col::id;
            L.has_id = true;
        } else if (name == "type" && !L.has_type) {
            c.kind = Col::type;
            L.has_type = true;
        } else if (name == "mol" && !L.has_mol) {
            c.kind = Col::mol;
            L.has_mol = true;
        } else if (name == "mass" && !L.has_mass) {
            c.kind = Col::mass;
            L.has_mass = true;
        } else if (name == "element" && !L.has_element) {
            c.kind = Col::element;
            L.has_element = true;
        } else if (pk != PosKind::none && L.pos[ax] == PosKind::none) {
            c.kind = Col::pos;
            c.axis = static_cast<std::uint8_t>(ax);
            L.pos[ax] = pk;
        } else if (name.size() == 2 && name[0] == 'i' && axis_of(name[1]) >= 0 &&
                   !img[axis_of(name[1])]) {
            c.kind = Col::image;
            c.axis = static_cast<std::uint8_t>(axis_of(name[1]));
            img[c.axis] = true;
        } else if (name.size() == 2 && name[0] == 'v' && axis_of(name[1]) >= 0 &&
                   !vel[axis_of(name[1])]) {
            c.kind = Col::vel;
            c.axis = static_cast<std::uint8_t>(axis_of(name[1]));
            vel[c.axis] = true;
        } else if (name.size() == 2 && name[0] == 'f' && axis_of(name[1]) >= 0 &&
                   !frc[axis_of(name[1])]) {
            c.kind = Col::force;
            c.axis = static_cast<std::uint8_t>(axis_of(name[1]));
            frc[c.axis] = true;
        } else {
            c.kind = Col::extra;
            c.extra = static_cast<std::uint32_t>(L.extra_names.size());
            L.extra_names.emplace_back(name);
        }
        L.columns.push_back(c);
        L.names.emplace_back(name);
    }
    // A 2-D dump (x y and no z: LAMMPS 'dimension 2' runs dumped without z) has z = 0, and its
    // vectors are complete with x and y.
    const bool two_d =
        L.pos[0] != PosKind::none && L.pos[1] != PosKind::none && L.pos[2] == PosKind::none;
    if (two_d) L.pos[2] = PosKind::wrapped; // z = 0 as stored, never scaled
    // A vector quantity needs all its components; a partial one is kept as extra columns.
    auto demote = [&](Col kind, const std::array<bool, 3>& have, bool& flag, const char* prefix) {
        flag = have[0] && have[1] && (have[2] || two_d);
        if (flag || !(have[0] || have[1] || have[2])) return;
        for (auto& c : L.columns)
            if (c.kind == kind) {
                c.kind = Col::extra;
                c.extra = static_cast<std::uint32_t>(L.extra_names.size());
                L.extra_names.push_back(std::string(prefix) + "xyz"[c.axis]);
            }
    };
    demote(Col::image, img, L.has_image, "i");
    demote(Col::vel, vel, L.has_vel, "v");
    demote(Col::force, frc, L.has_force, "f");
    return L;
}

class LammpsDumpReader final : public Reader {
  public:
    LammpsDumpReader(const std::string& path, ReadOptions options)
        : Reader(path, std::move(options)), src_(path) {}

    std::string format() const override { return "lammps-dump"; }

    bool next(Frame& frame) override {
        Header h;
        if (!begin_frame(h)) return false;
        if (!read_atoms(h, frame)) return end_truncated(h);
        last_step_ = h.step;
        ++position_;
        src_.release_before(h.start);
        return true;
    }

    bool skip() override {
        Header h;
        if (!begin_frame(h)) return false;
        if (h.natoms > 0) {
            if (src_.skip_lines(h.natoms - 1) != h.natoms - 1) return end_truncated(h);
            std::string_view line;
            if (!src_.next_line(line) || !src_.last_line_complete()) return end_truncated(h);
        }
        last_step_ = h.step;
        ++position_;
        src_.release_before(h.start); // a scan of a whole file (frame_count) holds no more
        return true;
    }

    std::size_t next_batch(std::vector<Frame>& frames, std::size_t max) override {
        if (frames.size() < max) frames.resize(max);
        if (batch_headers_.size() < max) {
            batch_headers_.resize(max);
            batch_blocks_.resize(max);
            batch_scratch_.resize(max);
        }
        // One thread finds the headers and line boundaries in order (cheap) and hands each
        // frame's atom lines to the team as a task, so scanning and parsing overlap.
        const std::size_t first = position_;
        std::size_t n = 0;
        std::vector<std::exception_ptr> errors(max);
        std::exception_ptr scan_error;
#pragma omp parallel
#pragma omp single
        {
            try {
                while (n < max) {
                    Header& h = batch_headers_[n];
                    if (!begin_frame(h)) break;
                    if (!collect(h.natoms, batch_blocks_[n], batch_scratch_[n])) {
                        end_truncated(h);
                        break;
                    }
                    last_step_ = h.step;
                    ++position_;
                    const std::size_t k = n++;
#pragma omp task firstprivate(k) shared(frames, errors)
                    {
                        try {
                            parse_checked(batch_headers_[k], batch_blocks_[k], frames[k],
                                          first + k);
                        } catch (...) {
                            errors[k] = std::current_exception();
                        }
                    }
                }
            } catch (...) {
                scan_error = std::current_exception();
            }
        }
        if (scan_error) std::rethrow_exception(scan_error);
        if (n) src_.release_before(batch_headers_[n - 1].start);
        for (auto& e : errors)
            if (e) std::rethrow_exception(e);
        return n;
    }

    Progress progress() const override {
        if (src_.compressed()) return {};
        return {src_.offset(), src_.max_text_size()};
    }

    std::size_t frame_count() override {
        // A large file is counted by the threads at once, each scanning its part of the bytes.
        if (!index_complete_ && src_.mapped_data() && src_.max_text_size() >= (32u << 20) &&
            !omp_in_parallel() && omp_get_max_threads() > 1 &&
            count_in_parts(*this, static_cast<std::size_t>(omp_get_max_threads())))
            return n_complete_;
        if (!index_complete_) {
            auto saved_offset = src_.offset();
            auto saved_line = src_.line_number() + 1;
            auto saved_pos = position_;
            auto saved_step = last_step_;
            if (!index_.empty()) {
                position_ = index_.size() - 1;
                src_.seek(index_.back().offset, index_.back().line);
            }
            auto saved_warn = std::move(options_.warn);
            options_.warn = nullptr; // the scan is not the read: warn when the frame is read
            last_step_ = std::numeric_limits<std::int64_t>::min();
            try {
                while (skip()) {
                }
            } catch (...) {
                options_.warn = std::move(saved_warn);
                throw;
            }
            options_.warn = std::move(saved_warn);
            index_complete_ = true;
            src_.seek(saved_offset, saved_line);
            position_ = saved_pos;
            last_step_ = saved_step;
            truncated_ = false; // reported when reached by next()
        }
        return n_complete_;
    }

    std::optional<std::uint64_t> part_start(std::uint64_t byte) override {
        const char* base = src_.mapped_data();
        if (!base) return std::nullopt; // gzip: counted by one scan from the start
        const std::string_view text(base, src_.max_text_size());
        if (byte == 0) return 0;
        // The first line at or after `byte` that reads ITEM: TIMESTEP, back over the pairs of
        // lines LAMMPS may write before it (ITEM: TIME, ITEM: UNITS). A frame the search misses
        // (its item spelt another way) makes the parts not meet, and the file is counted whole.
        const std::size_t p = text.find("\nITEM: TIMESTEP", byte - 1);
        if (p == std::string_view::npos) return text.size();
        std::size_t start = p + 1;
        auto line_before = [&text](std::size_t at) {
            if (at < 2) return std::string_view::npos;
            const std::size_t nl = text.rfind('\n', at - 2);
            return nl == std::string_view::npos ? 0 : nl + 1;
        };
        for (int pair = 0; pair < 2; ++pair) {
            const std::size_t value = line_before(start);
            const std::size_t item = value == std::string_view::npos ? value : line_before(value);
            if (item == std::string_view::npos) break;
            const auto line = text.substr(item, value - 1 - item); // without its '\n'
            if (!starts_with(line, "ITEM:")) break;
            const std::string name = item_name(line.substr(5));
            if (name != "TIME" && name != "UNITS") break;
            start = item;
        }
        return start;
    }

    IndexPart index_part(std::uint64_t from, std::uint64_t to) override {
        IndexPart part;
        if (!src_.mapped_data()) return part;
        ReadOptions o = options_;
        o.warn = nullptr;
        try {
            // A reader of its own (a thread's): the frames from `from` up to the first that
            // starts at or after `to`, which is read and left to the next part.
            LammpsDumpReader scan(path_, std::move(o));
            scan.src_.seek(from, 1);
            std::vector<std::int64_t> steps;
            while (scan.skip()) {
                if (scan.index_[scan.position_ - 1].offset >= to) break;
                steps.push_back(scan.last_step_);
            }
            std::size_t n = 0;
            while (n < scan.index_.size() && scan.index_[n].offset < to)
                ++n;
            part.from = from;
            if (n < scan.index_.size()) { // another frame follows
                part.end = scan.index_[n].offset;
                part.lines = scan.index_[n].line - 1;
                part.complete = n;
            } else {
                part.end = src_.max_text_size();
                part.complete = std::min(n, scan.n_complete_);
            }
            // No complete frame: a run cut off in the part's one frame (the part before checked
            // its header against its own frames when it read it past its end).
            if (steps.size() < part.complete || (part.complete == 0 && n != 1)) return IndexPart{};
            part.natoms = part.complete ? scan.natoms0_ : 0;
            part.first_step = part.complete ? steps.front() : 0;
            part.last_step = part.complete ? steps[part.complete - 1] : 0;
            for (std::size_t k = 0; k < n; ++k) {
                part.offsets.push_back(scan.index_[k].offset);
                part.line_numbers.push_back(scan.index_[k].line);
                part.times.push_back(
                    scan.index_[k].time.value_or(std::numeric_limits<double>::quiet_NaN()));
            }
            part.ok = true;
        } catch (const std::exception&) {
            return IndexPart{}; // the scan from the start says what is wrong
        }
        return part;
    }

    bool join_index(const std::vector<IndexPart>& parts) override {
        std::vector<Mark> index;
        std::uint64_t at = 0;
        std::int64_t lines_before = 0;
        std::int64_t step = std::numeric_limits<std::int64_t>::min();
        std::size_t complete = 0;
        for (std::size_t k = 0; k < parts.size(); ++k) {
            const IndexPart& p = parts[k];
            const bool last = k + 1 == parts.size();
            // Each part starts where the one before stopped, with its atom count and a step not
            // below; only the last ends in a frame cut off, or is that frame alone.
            const bool cut_alone = last && p.complete == 0;
            if (!p.ok || p.from != at || (p.complete == 0 && !cut_alone) ||
                (!cut_alone && (p.natoms != parts[0].natoms || p.first_step < step)) ||
                p.offsets.size() != p.line_numbers.size() || p.offsets.size() != p.times.size() ||
                p.offsets.size() < p.complete || (!last && p.offsets.size() != p.complete))
                return false;
            for (std::size_t i = 0; i < p.offsets.size(); ++i)
                index.push_back(
                    {p.offsets[i], p.line_numbers[i] + lines_before,
                     std::isnan(p.times[i]) ? std::nullopt : std::optional<double>(p.times[i])});
            step = p.last_step;
            complete += p.complete;
            lines_before += p.lines;
            at = p.end;
        }
        if (parts.empty() || at != src_.max_text_size()) return false;
        index_ = std::move(index);
        n_complete_ = complete;
        index_complete_ = true;
        truncated_ = false; // reported when reached by next()
        return true;
    }

    std::optional<double> indexed_time(std::size_t index) override {
        if (!index_complete_ || index >= n_complete_) return std::nullopt;
        return index_[index].time;
    }

    void seek(std::size_t index) override {
        if (index >= index_.size() || (index_complete_ && index >= n_complete_)) {
            if (index >= frame_count())
                throw InputError(fmt::format("{}: frame {} requested, the file has {} frames",
                                             path_, index, n_complete_));
        }
        src_.seek(index_[index].offset, index_[index].line);
        position_ = index;
        last_step_ = std::numeric_limits<std::int64_t>::min();
        truncated_ = false;
    }

  private:
    struct Header {
        std::int64_t step = -1;
        bool has_step = false; // this frame's step read (a header cut off may lack it)
        std::optional<double> time;
        std::size_t natoms = 0;
        Box box;
        const Layout* layout = nullptr;
        std::uint64_t start = 0;
    };
    struct Mark {
        std::uint64_t offset;
        std::int64_t line;
        std::optional<double> time; // as the frame gives it (from its header)
    };

    Place here() const {
        return Place{path_, static_cast<std::int64_t>(position_), src_.line_number(),
                     static_cast<std::int64_t>(src_.line_offset())};
    }
    [[noreturn]] void fail(const std::string& why) const {
        throw FormatError(here(), why);
    }

    bool end_truncated(const Header& h) {
        if (!truncated_)
            warn(fmt::format("{}: frame {}{} is cut off; it starts at byte {} — read {} complete "
                             "frames",
                             path_, position_,
                             h.has_step ? fmt::format(" (step {})", h.step) : std::string(),
                             h.start, position_));
        truncated_ = true;
        n_complete_ = position_;
        index_.resize(std::min(index_.size(), position_ + 1));
        index_complete_ = true;
        src_.seek(h.start, index_[position_].line);
        return false;
    }

    // Reads the header of the next frame. False at the clean end of the file or when the header
    // itself is cut off (a warning is given).
    bool begin_frame(Header& h) {
        if (truncated_) return false;
        src_.check_intact();
        h.time.reset(); // headers are reused from batch to batch
        h.has_step = false;
        h.start = src_.offset();
        if (position_ == index_.size()) index_.push_back({h.start, src_.line_number() + 1, {}});
        std::string_view line;
        // Blank lines between frames are tolerated.
        do {
            if (!src_.next_line(line)) {
                index_.resize(position_);
                index_complete_ = true;
                n_complete_ = position_;
                return false;
            }
        } while (trim(line).empty());
        h.start = src_.line_offset();
        index_[position_] = {h.start, src_.line_number(), {}};
        if (!src_.last_line_complete()) return end_truncated(h);
        if (h.start == 0 && starts_with(line, "\xEF\xBB\xBF")) line.remove_prefix(3); // BOM
        if (!starts_with(line, "ITEM:"))
            fail(fmt::format(
                "expected an 'ITEM:' line to start a frame, found '{}'{}", clip(line),
                position_ > 0 ? fmt::format(" — the atom lines of frame {} (from line {}) hold a "
                                            "blank or extra line, or fewer atoms than its header "
                                            "says",
                                            position_ - 1, index_[position_ - 1].line)
                              : std::string()));

        bool have_step = false, have_natoms = false, have_box = false;
        for (;;) {
            const std::string item_text = item_name(line.substr(5));
            std::string_view item = item_text;
            if (item == "UNITS") {
                if (!value_line(line)) return end_truncated(h);
                info_.set_lammps_units(std::string(trim(line)));
            } else if (item == "TIME") {
                if (!value_line(line)) return end_truncated(h);
                double t;
                if (!parse_number(trim(line), t) || !std::isfinite(t))
                    fail(fmt::format("bad time '{}'", clip(line)));
                h.time = t;
            } else if (item == "TIMESTEP") {
                if (!value_line(line)) return end_truncated(h);
                if (!parse_number(trim(line), h.step))
                    fail(fmt::format("bad timestep '{}'", clip(line)));
                have_step = h.has_step = true;
            } else if (item == "NUMBER OF ATOMS") {
                if (!value_line(line)) return end_truncated(h);
                long long n;
                if (!parse_number(trim(line), n) || n < 0)
                    fail(fmt::format("bad atom count '{}'", clip(line)));
                h.natoms = static_cast<std::size_t>(n);
                have_natoms = true;
            } else if (starts_with(item, "BOX BOUNDS")) {
                if (!read_box(item.substr(10), h.box)) return end_truncated(h);
                have_box = true;
            } else if (starts_with(item, "ATOMS")) {
                if (!have_step || !have_natoms || !have_box)
                    fail("ITEM: ATOMS before the timestep, atom count and box of the frame");
                h.layout = &layout_for(trim(item.substr(5)));
                break;
            } else {
                fail(fmt::format("unknown item '{}'", clip(item)));
            }
            if (!src_.next_line(line) || !src_.last_line_complete()) return end_truncated(h);
            line = trim(line);
            if (!starts_with(line, "ITEM:"))
                fail(fmt::format("expected an 'ITEM:' line, found '{}'", clip(line)));
        }
        if (!h.time && options_.timestep) h.time = static_cast<double>(h.step) * *options_.timestep;
        index_[position_].time = h.time;
        if (natoms0_ == std::numeric_limits<std::size_t>::max())
            natoms0_ = h.natoms;
        else if (h.natoms != natoms0_)
            fail(fmt::format(
                "the atom count changes from {} to {}: cg needs a fixed number of atoms", natoms0_,
                h.natoms));
        if (h.step < last_step_)
            fail(fmt::format("step {} comes after step {}: steps must not decrease", h.step,
                             last_step_));
        return true;
    }

    bool value_line(std::string_view& line) {
        if (!src_.next_line(line)) return false;
        return src_.last_line_complete();
    }

    bool read_box(std::string_view flags, Box& box) {
        const char* p = flags.data();
        const char* e = p + flags.size();
        std::vector<std::string_view> toks;
        for (auto t = next_token(p, e); !t.empty(); t = next_token(p, e))
            toks.push_back(t);
        bool triclinic = toks.size() >= 3 && toks[0] == "xy" && toks[1] == "xz" && toks[2] == "yz";
        std::size_t f0 = triclinic ? 3 : 0;
        for (int a = 0; a < 3; ++a)
            box.periodic[a] = toks.size() < f0 + 3 ? true : toks[f0 + a] == "pp";
        double v[3][3] = {};
        for (int a = 0; a < 3; ++a) {
            std::string_view line;
            if (!value_line(line)) return false;
            const char* q = line.data();
            const char* qe = q + line.size();
            int n = 0;
            for (auto t = next_token(q, qe); !t.empty(); t = next_token(q, qe)) {
                if (n == 3 || !parse_number(t, v[a][n]) || !std::isfinite(v[a][n]))
                    fail(fmt::format("bad box bounds line '{}'", clip(line)));
                ++n;
            }
            if (n == 3)
                triclinic = true;
            else if (n != 2 || triclinic)
                fail(fmt::format("bad box bounds line '{}'", clip(line)));
        }
        double xy = v[0][2], xz = v[1][2], yz = v[2][2];
        // Bounding-box bounds to the cell's own bounds (LAMMPS Howto triclinic).
        double xlo = v[0][0] - std::min({0.0, xy, xz, xy + xz});
        double xhi = v[0][1] - std::max({0.0, xy, xz, xy + xz});
        double ylo = v[1][0] - std::min(0.0, yz);
        double yhi = v[1][1] - std::max(0.0, yz);
        double zlo = v[2][0], zhi = v[2][1];
        box.matrix = {xhi - xlo, 0, 0, xy, yhi - ylo, 0, xz, yz, zhi - zlo};
        box.origin = {xlo, ylo, zlo};
        for (int a = 0; a < 3; ++a)
            if (!(box.matrix[static_cast<std::size_t>(4 * a)] > 0))
                fail(fmt::format("the box has no positive length along {} ({} .. {})", "xyz"[a],
                                 v[a][0], v[a][1]));
        return true;
    }

    // Layouts are kept per distinct ITEM: ATOMS line (a node map: pointers stay valid while a
    // batch of frames waits to be parsed).
    const Layout& layout_for(std::string_view columns) {
        if (last_layout_ && columns == last_columns_) return *last_layout_;
        if (auto it = layouts_.find(std::string(columns)); it != layouts_.end()) {
            last_columns_ = it->first;
            return *(last_layout_ = &it->second);
        }
        std::vector<std::string_view> names;
        const char* p = columns.data();
        const char* e = p + columns.size();
        for (auto t = next_token(p, e); !t.empty(); t = next_token(p, e))
            names.push_back(t);
        if (names.empty()) // very old dumps: "ITEM: ATOMS" alone means id type xs ys zs
            names = {"id", "type", "xs", "ys", "zs"};
        Layout layout = make_layout(names);
        if (layout.pos[0] == PosKind::none || layout.pos[1] == PosKind::none ||
            layout.pos[2] == PosKind::none)
            fail("the dump has no complete set of coordinates (x y z, xu yu zu, xs ys zs or xsu "
                 "ysu zsu; x y alone in 2-D)");
        auto [it, inserted] = layouts_.emplace(std::string(columns), std::move(layout));
        last_columns_ = it->first;
        return *(last_layout_ = &it->second);
    }

    // The atom lines of one frame: pointers into the mapped file, or into `scratch` for gzip.
    struct Block {
        const char* begin = nullptr;
        const char* end = nullptr;
        std::int64_t first_line = 0;
        std::uint64_t offset = 0;
    };
    struct BlockError {
        std::size_t line; // 0-based within the block
        std::size_t byte; // within the block
        std::string message;
    };

    // Finds (plain file) or copies (gzip) the n atom lines that follow the header. False when the
    // file ends first or the last line lacks its newline (it may have lost digits).
    bool collect(std::size_t n, Block& b, std::string& scratch) {
        b.first_line = src_.line_number() + 1;
        b.offset = src_.offset();
        if (const char* base = src_.mapped_data()) {
            b.begin = base + b.offset;
            if (src_.skip_lines(n) != n || (n > 0 && !src_.last_line_complete())) return false;
            b.end = base + src_.offset();
            return true;
        }
        scratch.clear();
        std::string_view line;
        for (std::size_t i = 0; i < n; ++i) {
            if (!src_.next_line(line) || !src_.last_line_complete()) return false;
            scratch.append(line).push_back('\n');
        }
        b.begin = scratch.data();
        b.end = scratch.data() + scratch.size();
        return true;
    }

    static void prepare(const Layout& L, const Header& h, Frame& f) {
        const std::size_t n = h.natoms;
        f.clear();
        f.step = h.step;
        f.time = h.time;
        f.box = h.box;
        f.natoms = n;
        f.positions.resize(3 * n);
        if (L.has_id) f.ids.resize(n);
        if (L.has_type) f.types.resize(n);
        if (L.has_mol) f.molecules.resize(n);
        if (L.has_mass) f.masses.resize(n);
        if (L.has_element) f.names.resize(n);
        if (L.has_image) f.images.resize(3 * n);
        if (L.has_vel) f.velocities.resize(3 * n);
        if (L.has_force) f.forces.resize(3 * n);
        f.extra_names = L.extra_names;
        f.extras.resize(L.extra_names.size());
        for (auto& x : f.extras)
            x.resize(n);
        f.wrapped = !(L.pos[0] == PosKind::unwrapped || L.pos[0] == PosKind::scaled_unwrapped);
    }

    // One number starting at p (blanks already skipped), ending at a blank or the line's end.
    static bool field(const char*& p, const char* e, double& value) {
        const char* q = parse_double(p, e, value);
        if (!q || (q < e && !is_blank(*q) && *q != '\n')) return false;
        p = q;
        return true;
    }
    // Integers: plain decimal digits inline, anything else through std::from_chars.
    template <class T> static bool field(const char*& p, const char* e, T& value) {
        const char* q = p;
        bool negative = false;
        if (q < e && (*q == '-' || *q == '+')) negative = *q++ == '-';
        const char* d0 = q;
        std::uint64_t v = 0;
        while (q < e && static_cast<unsigned>(*q - '0') < 10)
            v = 10 * v + static_cast<unsigned>(*q++ - '0');
        const auto limit = static_cast<std::uint64_t>(std::numeric_limits<T>::max());
        if (q > d0 && q - d0 <= 18 && v <= limit && (q == e || is_blank(*q) || *q == '\n')) {
            value = static_cast<T>(negative ? -static_cast<std::int64_t>(v)
                                            : static_cast<std::int64_t>(v));
            p = q;
            return true;
        }
        const char* b = p;
        if (b < e && *b == '+') ++b;
        auto [end, ec] = std::from_chars(b, e, value);
        if (ec != std::errc() || end == b || (end < e && !is_blank(*end) && *end != '\n'))
            return false;
        p = end;
        return true;
    }

    // Parses a block of atom lines; pure, so frames can be parsed in parallel. Throws BlockError.
    // When ids come first and are 1..n (as LAMMPS writes them) each atom goes straight to its
    // slot; otherwise the frame is parsed in file order and sorted by id.
    static void parse_block(const Layout& L, const Header& h, const Block& b, Frame& f) {
        prepare(L, h, f);
        const bool id_first = !L.columns.empty() && L.columns.front().kind == Col::id;
        if (id_first && parse_lines<true>(L, h, b, f)) return finish(L, f, false);
        if (id_first) prepare(L, h, f);
        parse_lines<false>(L, h, b, f);
        finish(L, f, L.has_id);
    }

    static void finish(const Layout& L, Frame& f, bool sort) {
        if (!finish_positions(L, f))
            throw BlockError{0, 0, "mixed scaled and unscaled coordinates in a triclinic box"};
        if (sort) sort_by_id(f);
        // LAMMPS ids are positive and unique; a repeated one would put two atoms in one slot of
        // every time series.
        if (!f.ids.empty()) {
            if (f.ids.front() < 1)
                throw BlockError{0, 0,
                                 fmt::format("atom id {}: LAMMPS ids are positive", f.ids.front())};
            for (std::size_t i = 1; i < f.ids.size(); ++i)
                if (f.ids[i] == f.ids[i - 1])
                    throw BlockError{0, 0, fmt::format("atom id {} appears twice", f.ids[i])};
        }
    }

    // Returns false (direct placement only) when an id is not in 1..n or repeats.
    template <bool direct>
    static bool parse_lines(const Layout& L, const Header& h, const Block& b, Frame& f) {
        const char* p = b.begin;
        const char* const e = b.end;
        const char* line_start = p;
        const std::size_t n = h.natoms;
        std::size_t i = 0;
        thread_local std::vector<unsigned char> seen;
        if constexpr (direct) seen.assign(n, 0);
        auto error = [&](std::string message) {
            return BlockError{i, static_cast<std::size_t>(line_start - b.begin),
                              std::move(message)};
        };
        auto skip_blanks = [&] {
            while (p < e && is_blank(*p))
                ++p;
        };
        auto finite = [](double v) { return std::isfinite(v); };
        for (; i < n; ++i) {
            line_start = p;
            std::size_t k = 0;
            std::size_t j = i; // the atom's slot
            for (const Column& c : L.columns) {
                skip_blanks();
                if (p == e || *p == '\n')
                    throw error(
                        fmt::format("atom line has {} values, the ITEM: ATOMS line names {}", k,
                                    L.columns.size()));
                const char* tok = p;
                bool ok = true;
                switch (c.kind) {
                case Col::skip:
                    break;
                case Col::id: {
                    std::int64_t id = 0;
                    ok = field(p, e, id);
                    if constexpr (direct) {
                        if (ok && k == 0) {
                            if (id < 1 || static_cast<std::uint64_t>(id) > n ||
                                seen[static_cast<std::size_t>(id - 1)])
                                return false;
                            j = static_cast<std::size_t>(id - 1);
                            seen[j] = 1;
                        }
                    }
                    f.ids[j] = id;
                    break;
                }
                case Col::type:
                    ok = field(p, e, f.types[j]);
                    break;
                case Col::mol:
                    ok = field(p, e, f.molecules[j]);
                    break;
                case Col::mass:
                    ok = field(p, e, f.masses[j]) && finite(f.masses[j]);
                    break;
                case Col::element:
                    while (p < e && !is_blank(*p) && *p != '\n')
                        ++p;
                    f.names[j].assign(tok, p);
                    break;
                case Col::pos:
                    ok = field(p, e, f.positions[3 * j + c.axis]) &&
                         finite(f.positions[3 * j + c.axis]);
                    break;
                case Col::image:
                    ok = field(p, e, f.images[3 * j + c.axis]);
                    break;
                case Col::vel:
                    ok = field(p, e, f.velocities[3 * j + c.axis]) &&
                         finite(f.velocities[3 * j + c.axis]);
                    break;
                case Col::force:
                    ok = field(p, e, f.forces[3 * j + c.axis]) && finite(f.forces[3 * j + c.axis]);
                    break;
                case Col::extra:
                    ok = field(p, e, f.extras[c.extra][j]);
                    break;
                }
                if (!ok) {
                    const char* te = tok;
                    while (te < e && !is_blank(*te) && *te != '\n')
                        ++te;
                    throw error(
                        fmt::format("column {} ('{}'): '{}' is not a {}number", k + 1, L.names[k],
                                    clip(std::string_view(tok, static_cast<std::size_t>(te - tok))),
                                    c.kind == Col::extra ? "" : "finite "));
                }
                ++k;
            }
            skip_blanks();
            if (p < e && *p != '\n')
                throw error(
                    fmt::format("atom line has more values than the {} the ITEM: ATOMS line names",
                                L.columns.size()));
            if (p < e) ++p;
        }
        return true;
    }

    bool read_atoms(const Header& h, Frame& f) {
        Block b;
        if (!collect(h.natoms, b, scratch_)) return false;
        parse_checked(h, b, f, position_);
        return true;
    }

    void parse_checked(const Header& h, const Block& b, Frame& f, std::size_t frame) const {
        try {
            parse_block(*h.layout, h, b, f);
        } catch (const BlockError& err) {
            throw FormatError(Place{path_, static_cast<std::int64_t>(frame),
                                    b.first_line + static_cast<std::int64_t>(err.line),
                                    static_cast<std::int64_t>(b.offset + err.byte)},
                              err.message);
        }
    }

    static bool finish_positions(const Layout& L, Frame& f) {
        bool any_scaled = false, all_scaled = true;
        for (auto k : L.pos) {
            bool s = k == PosKind::scaled || k == PosKind::scaled_unwrapped;
            any_scaled |= s;
            all_scaled &= s;
        }
        if (!any_scaled) return true;
        const auto& m = f.box->matrix;
        const auto& o = f.box->origin;
        if (!all_scaled && !f.box->is_orthogonal()) return false;
        for (std::size_t i = 0; i < f.natoms; ++i) {
            double* r = &f.positions[3 * i];
            std::array<bool, 3> s;
            for (int a = 0; a < 3; ++a)
                s[a] = L.pos[a] == PosKind::scaled || L.pos[a] == PosKind::scaled_unwrapped;
            double sx = r[0], sy = r[1], sz = r[2];
            if (s[0]) r[0] = o[0] + sx * m[0] + sy * m[3] + sz * m[6];
            if (s[1]) r[1] = o[1] + sy * m[4] + sz * m[7];
            if (s[2]) r[2] = o[2] + sz * m[8];
        }
        return true;
    }

    static void sort_by_id(Frame& f) {
        const std::size_t n = f.natoms;
        if (std::is_sorted(f.ids.begin(), f.ids.end())) return;
        std::vector<std::size_t> perm(n);
        std::iota(perm.begin(), perm.end(), std::size_t{0});
        std::sort(perm.begin(), perm.end(),
                  [&](std::size_t a, std::size_t b) { return f.ids[a] < f.ids[b]; });
        auto apply = [&](auto& v, std::size_t width) {
            if (v.empty()) return;
            auto copy = v;
            for (std::size_t i = 0; i < n; ++i)
                for (std::size_t c = 0; c < width; ++c)
                    v[width * i + c] = copy[width * perm[i] + c];
        };
        apply(f.ids, 1);
        apply(f.types, 1);
        apply(f.molecules, 1);
        apply(f.masses, 1);
        apply(f.names, 1);
        apply(f.positions, 3);
        apply(f.velocities, 3);
        apply(f.forces, 3);
        apply(f.images, 3);
        for (auto& x : f.extras)
            apply(x, 1);
    }

    // At most 60 characters of the file for a message, bytes that are not printable ASCII as
    // \xNN (a NUL would cut the message short, binary bytes garble the terminal).
    static std::string clip(std::string_view s) {
        std::string out;
        for (char c : s.substr(0, 60)) {
            const auto u = static_cast<unsigned char>(c);
            if (u >= 0x20 && u < 0x7f)
                out += c;
            else if (c == '\t')
                out += "\\t";
            else
                out += fmt::format("\\x{:02x}", u);
        }
        return out + (s.size() > 60 ? "..." : "");
    }

    // An ITEM: line's name with its blanks as single spaces ("NUMBER  OF\tATOMS" is "NUMBER OF
    // ATOMS"), for files a script or an editor has touched.
  public:
    static std::string item_name(std::string_view line) {
        std::string out;
        const char* p = line.data();
        const char* e = p + line.size();
        for (auto t = next_token(p, e); !t.empty(); t = next_token(p, e)) {
            if (!out.empty()) out += ' ';
            out += t;
        }
        return out;
    }

  private:
    TextSource src_;
    std::vector<Mark> index_; // start of frame k, for the frames seen so far
    bool index_complete_ = false;
    std::size_t n_complete_ = 0; // valid once index_complete_
    bool truncated_ = false;
    std::int64_t last_step_ = std::numeric_limits<std::int64_t>::min();
    std::size_t natoms0_ = std::numeric_limits<std::size_t>::max();
    std::map<std::string, Layout> layouts_;
    std::string last_columns_;
    const Layout* last_layout_ = nullptr;
    std::string scratch_; // atom lines of a gzip frame
    std::vector<Header> batch_headers_;
    std::vector<Block> batch_blocks_;
    std::vector<std::string> batch_scratch_;
};

} // namespace

bool sniff_lammps_dump(std::string_view head) {
    if (starts_with(head, "\xEF\xBB\xBF")) head.remove_prefix(3); // a UTF-8 byte-order mark
    while (!head.empty() && (head.front() == '\n' || is_blank(head.front())))
        head.remove_prefix(1);
    if (!starts_with(head, "ITEM:")) return false;
    const std::string item = LammpsDumpReader::item_name(head.substr(5, head.find('\n') - 5));
    return item == "TIMESTEP" || item == "UNITS" || item == "TIME";
}

std::unique_ptr<Reader> open_lammps_dump(const std::string& path, ReadOptions options) {
    return std::make_unique<LammpsDumpReader>(path, std::move(options));
}

} // namespace cg::io
