// .gro frame: a title line (GROMACS puts "t= <time> step= <step>" in it), the atom count, one
// fixed-column line per atom (residue number 5, residue name 5, atom name 5, atom number 5, then
// x y z and optionally vx vy vz, each as wide as the distance between two decimal points), and the
// box line: v1(x) v2(y) v3(z) [v1(y) v1(z) v2(x) v2(z) v3(x) v3(y)] in nm.
#include "io/gro.hpp"

#include "io/text_parse.hpp"
#include "io/text_source.hpp"

#include <fmt/format.h>

#include <cmath>

namespace cg::io {

namespace {

class GroReader final : public Reader {
  public:
    GroReader(const std::string& path, ReadOptions options)
        : Reader(path, std::move(options)), src_(path) {
        info_.set_gromacs_units();
    }
    std::string format() const override { return "gro"; }

    bool next(Frame& f) override { return read(&f); }
    bool skip() override { return read(nullptr); }

    Progress progress() const override {
        if (src_.compressed()) return {};
        return {src_.offset(), src_.max_text_size()};
    }

    std::size_t frame_count() override {
        if (!complete_) {
            auto off = src_.offset();
            auto line = src_.line_number() + 1;
            auto pos = position_;
            if (!index_.empty()) {
                position_ = index_.size() - 1;
                src_.seek(index_.back().first, index_.back().second);
            }
            auto saved = std::move(options_.warn);
            options_.warn = nullptr;
            while (read(nullptr)) {
            }
            options_.warn = std::move(saved);
            truncated_ = false;
            src_.seek(off, line);
            position_ = pos;
        }
        return index_.size();
    }

    void seek(std::size_t index) override {
        if (index >= index_.size() && index >= frame_count())
            throw InputError(fmt::format("{}: frame {} requested, the file has {} frames", path_,
                                         index, index_.size()));
        src_.seek(index_[index].first, index_[index].second);
        position_ = index;
        truncated_ = false;
    }

  private:
    [[noreturn]] void fail(const std::string& why) const {
        throw FormatError(Place{path_, static_cast<std::int64_t>(position_), src_.line_number(),
                                static_cast<std::int64_t>(src_.line_offset())},
                          why);
    }

    bool cut(std::uint64_t start) {
        warn(fmt::format("{}: frame {} is cut off; it starts at byte {} — read {} complete frames",
                         path_, position_, start, position_));
        truncated_ = true;
        complete_ = true;
        index_.resize(position_);
        return false;
    }

    bool read(Frame* f) {
        if (truncated_) return false;
        src_.check_intact();
        std::uint64_t start = src_.offset();
        std::int64_t start_line = src_.line_number() + 1;
        std::string_view line;
        if (!src_.next_line(line)) {
            complete_ = true;
            index_.resize(position_);
            return false;
        }
        if (trim(line).empty() && !src_.last_line_complete()) {
            complete_ = true;
            index_.resize(position_);
            return false;
        }
        if (f) {
            f->clear();
            parse_title(line, *f);
        }
        if (!src_.next_line(line) || !src_.last_line_complete()) return cut(start);
        long long n = 0;
        if (!parse_number(trim(line), n) || n < 0)
            fail(
                fmt::format("expected the atom count on the second line of a gro frame, found '{}'",
                            std::string(line.substr(0, 40))));
        if (static_cast<std::uint64_t>(n) > src_.max_text_size() / 21) // an atom line has 21+ bytes
            fail(fmt::format("atom count {} cannot fit in the file", n));
        if (natoms0_ >= 0 && n != natoms0_)
            fail(fmt::format("the atom count changes from {} to {}", natoms0_, n));
        natoms0_ = n;
        const auto natoms = static_cast<std::size_t>(n);
        if (f) {
            f->natoms = natoms;
            f->positions.resize(3 * natoms);
            f->names.resize(natoms);
            f->residues.resize(natoms);
            f->molecules.resize(natoms);
        }
        std::size_t width = 0;
        bool velocities = false;
        for (std::size_t i = 0; i < natoms; ++i) {
            if (!src_.next_line(line) || !src_.last_line_complete()) return cut(start);
            if (i == 0) {
                auto p1 = line.find('.', 20);
                auto p2 = p1 == std::string_view::npos ? p1 : line.find('.', p1 + 1);
                if (p2 == std::string_view::npos)
                    fail("atom line has no coordinates after column 20");
                width = p2 - p1;
                velocities = line.size() >= 20 + 6 * width;
                if (f && velocities) f->velocities.resize(3 * natoms);
            }
            // Every line must reach into its last field (velocities if the first line had them).
            const std::size_t needed = 20 + ((velocities ? 6 : 3) - 1) * width + 1;
            if (line.size() < needed)
                fail(fmt::format("atom line is {} characters, expected at least {}{}", line.size(),
                                 needed,
                                 velocities ? " (the first atom line has velocities)" : ""));
            if (!f) continue;
            long long resnr = 0;
            if (!parse_number(trim(line.substr(0, 5)), resnr))
                fail("bad residue number in columns 1-5");
            f->molecules[i] = resnr;
            f->residues[i] = std::string(trim(line.substr(5, 5)));
            f->names[i] = std::string(trim(line.substr(10, 5)));
            for (std::size_t k = 0; k < (velocities ? 6u : 3u); ++k) {
                auto field = trim(line.substr(20 + k * width, width));
                double v;
                if (!parse_number(field, v) || !std::isfinite(v))
                    fail(fmt::format("'{}' in columns {}-{} is not a finite number",
                                     std::string(field), 21 + k * width, 20 + (k + 1) * width));
                (k < 3 ? f->positions[3 * i + k] : f->velocities[3 * i + k - 3]) = v;
            }
        }
        if (!src_.next_line(line)) return cut(start);
        double b[9] = {};
        const char* p = line.data();
        const char* e = p + line.size();
        int nb = 0;
        for (auto t = next_token(p, e); !t.empty(); t = next_token(p, e)) {
            if (nb == 9 || !parse_number(t, b[nb]) || !std::isfinite(b[nb]))
                fail(fmt::format("bad box line '{}'", std::string(line.substr(0, 80))));
            ++nb;
        }
        // A box line without its newline may have lost digits ("6.71" of "6.71838"): the frame
        // is cut off, as a dump's last line is.
        if (!src_.last_line_complete()) return cut(start);
        if (nb != 3 && nb != 9) fail(fmt::format("box line has {} numbers, expected 3 or 9", nb));
        if (b[0] < 0 || b[1] < 0 || b[2] < 0)
            fail(fmt::format("box lengths {} {} {}: negative", b[0], b[1], b[2]));
        // GROMACS writes a zero box for a system without periodic boundaries: no box.
        if (f && b[0] > 0 && b[1] > 0 && b[2] > 0) {
            Box box;
            box.matrix = {b[0], b[3], b[4], b[5], b[1], b[6], b[7], b[8], b[2]};
            f->box = box;
        }
        if (position_ == index_.size()) index_.emplace_back(start, start_line);
        ++position_;
        return true;
    }

    void parse_title(std::string_view title, Frame& f) const {
        auto value_after = [&](std::string_view key) -> std::optional<std::string_view> {
            auto k = title.find(key);
            if (k == std::string_view::npos) return std::nullopt;
            const char* p = title.data() + k + key.size();
            return next_token(p, title.data() + title.size());
        };
        if (auto t = value_after("t="); t) {
            double v;
            if (parse_number(*t, v)) f.time = v;
        }
        if (auto s = value_after("step="); s) {
            std::int64_t v;
            if (parse_number(*s, v)) f.step = v;
        }
        if (!f.time && f.step >= 0 && options_.timestep)
            f.time = static_cast<double>(f.step) * *options_.timestep;
    }

    TextSource src_;
    std::vector<std::pair<std::uint64_t, std::int64_t>> index_;
    bool complete_ = false, truncated_ = false;
    long long natoms0_ = -1;
};

} // namespace

bool sniff_gro(std::string_view head) {
    // Title, then a line that is only an integer, then a line with decimals from column 21 on.
    auto nl1 = head.find('\n');
    if (nl1 == std::string_view::npos) return false;
    auto nl2 = head.find('\n', nl1 + 1);
    if (nl2 == std::string_view::npos) return false;
    auto count = trim(head.substr(nl1 + 1, nl2 - nl1 - 1));
    long long n;
    if (!parse_number(count, n) || n < 0) return false;
    auto nl3 = head.find('\n', nl2 + 1);
    auto atom = head.substr(nl2 + 1,
                            nl3 == std::string_view::npos ? std::string_view::npos : nl3 - nl2 - 1);
    return n == 0 || (atom.size() > 28 && atom.find('.', 20) != std::string_view::npos);
}

std::unique_ptr<Reader> open_gro(const std::string& path, ReadOptions options) {
    return std::make_unique<GroReader>(path, std::move(options));
}

} // namespace cg::io
