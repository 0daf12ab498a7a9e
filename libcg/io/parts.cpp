#include "io/parts.hpp"

#include <fmt/format.h>

#include <cmath>
#include <filesystem>

namespace cg::io {

namespace {

class PartsReader final : public Reader {
  public:
    PartsReader(std::vector<std::unique_ptr<Reader>> parts, ReadOptions options)
        : Reader(parts.front()->path(), std::move(options)), parts_(std::move(parts)),
          drop_first_(parts_.size(), false) {
        for (const auto& p : parts_)
            sizes_.push_back(std::filesystem::file_size(p->path()));
        check_joins();
    }

    std::string format() const override { return parts_.front()->format(); }

    bool next(Frame& frame) override {
        for (;;) {
            if (parts_[cur_]->next(frame)) {
                ++position_;
                if (!have_info_) info_ = parts_[cur_]->info(), have_info_ = true;
                return true;
            }
            if (!advance()) return false;
        }
    }

    bool skip() override {
        for (;;) {
            if (parts_[cur_]->skip()) {
                ++position_;
                return true;
            }
            if (!advance()) return false;
        }
    }

    // Fills the batch across joins: a short batch means the end of the run to the caller.
    std::size_t next_batch(std::vector<Frame>& frames, std::size_t max) override {
        std::size_t n = 0;
        std::vector<Frame> more;
        while (n < max) {
            std::size_t got = 0;
            if (n == 0) {
                got = parts_[cur_]->next_batch(frames, max);
            } else {
                got = parts_[cur_]->next_batch(more, max - n);
                if (frames.size() < n + got) frames.resize(n + got);
                for (std::size_t k = 0; k < got; ++k)
                    std::swap(frames[n + k], more[k]);
            }
            n += got;
            position_ += got;
            if (got == 0 && !advance()) break;
        }
        if (n && !have_info_) info_ = parts_[cur_]->info(), have_info_ = true;
        return n;
    }

    std::size_t frame_count() override {
        std::size_t n = 0;
        for (std::size_t k = 0; k < parts_.size(); ++k)
            n += visible(k);
        return n;
    }

    std::optional<double> indexed_time(std::size_t index) override {
        std::size_t first = 0;
        for (std::size_t k = 0; k < parts_.size(); ++k) {
            const std::size_t n = visible(k);
            if (index < first + n)
                return parts_[k]->indexed_time(index - first + (drop_first_[k] ? 1 : 0));
            first += n;
        }
        return std::nullopt;
    }

    std::pair<std::string, std::size_t> locate(std::size_t index) override {
        std::size_t first = 0;
        for (std::size_t k = 0; k < parts_.size(); ++k) {
            const std::size_t n = visible(k);
            if (index < first + n)
                return {parts_[k]->path(), index - first + (drop_first_[k] ? 1 : 0)};
            first += n;
        }
        return {path(), index};
    }

    void seek(std::size_t index) override {
        std::size_t first = 0;
        for (std::size_t k = 0; k < parts_.size(); ++k) {
            const std::size_t n = visible(k);
            if (index < first + n) {
                cur_ = k;
                parts_[k]->seek(index - first + (drop_first_[k] ? 1 : 0));
                position_ = index;
                return;
            }
            first += n;
        }
        throw InputError(
            fmt::format("frame {} of a run of {} frames in {} parts", index, first, parts_.size()));
    }

    Progress progress() const override {
        Progress p;
        for (std::size_t k = 0; k < parts_.size(); ++k) {
            p.total += sizes_[k];
            if (k < cur_) p.done += sizes_[k];
        }
        const Progress c = parts_[cur_]->progress();
        p.done += c.total ? c.done : 0;
        return p;
    }

  private:
    // Frames of part k that the run shows (its first left out when it repeats the last before).
    std::size_t visible(std::size_t k) {
        const std::size_t n = parts_[k]->frame_count();
        return drop_first_[k] && n > 0 ? n - 1 : n;
    }

    // On to the next part, at its first frame (after the repeated one); false after the last.
    bool advance() {
        if (cur_ + 1 >= parts_.size()) return false;
        ++cur_;
        parts_[cur_]->seek(0);
        if (drop_first_[cur_]) parts_[cur_]->skip();
        return true;
    }

    void check_joins() {
        for (std::size_t k = 0; k + 1 < parts_.size(); ++k) {
            Reader& a = *parts_[k];
            Reader& b = *parts_[k + 1];
            const std::size_t na = a.frame_count();
            if (na == 0)
                throw InputError(
                    fmt::format("{}: no complete frame in this part of the run", a.path()));
            // The last two frames in one seek (a gzip part seeks by reading from its start).
            Frame last, before, first;
            const bool spacing = na >= 2;
            a.seek(spacing ? na - 2 : na - 1);
            if (spacing) a.next(before);
            a.next(last);
            a.seek(0);
            if (!b.next(first))
                throw InputError(
                    fmt::format("{}: no complete frame in this part of the run", b.path()));
            b.seek(0);
            if (first.natoms != last.natoms)
                throw InputError(fmt::format("{} ends with {} atoms, {} starts with {}: not parts "
                                             "of one run",
                                             a.path(), last.natoms, b.path(), first.natoms));
            // Steps where both parts have them, else times.
            const bool steps = first.step >= 0 && last.step >= 0;
            const bool times = first.time && last.time;
            if (!steps && !times) continue;
            const double t_last = steps ? static_cast<double>(last.step) : *last.time;
            const double t_first = steps ? static_cast<double>(first.step) : *first.time;
            const double dt =
                spacing ? t_last - (steps ? static_cast<double>(before.step) : *before.time) : 0.0;
            // Times are compared to their stored precision (float32 keeps 7 digits of t), and never
            // to more than half a frame.
            double tol = steps ? 0.0 : std::max(1e-6 * std::abs(dt), 1e-6 * std::abs(t_last));
            if (!steps && dt > 0) tol = std::min(tol, 0.5 * dt);
            const char* what = steps ? "step" : "time";
            if (std::abs(t_first - t_last) <= tol) {
                drop_first_[k + 1] = true;
                warn(fmt::format("{}: its first frame ({} {:g}) repeats the last of {} (a "
                                 "restart): read once",
                                 b.path(), what, t_first, a.path()));
            } else if (t_first < t_last) {
                throw InputError(fmt::format("{} starts at {} {:g}, before {} ends ({} {:g}): the "
                                             "parts overlap or are out of order; give them in "
                                             "order, each starting where the last ended",
                                             b.path(), what, t_first, a.path(), what, t_last));
            } else if (spacing && dt > 0 && t_first - t_last > dt + tol) {
                warn(fmt::format("{} starts at {} {:g}, {:g} after the end of {} (frames every "
                                 "{:g}): a gap, so the frames are unevenly spaced across the join",
                                 b.path(), what, t_first, t_first - t_last, a.path(), dt));
            }
        }
    }

    std::vector<std::unique_ptr<Reader>> parts_;
    std::vector<bool> drop_first_;
    std::vector<std::uint64_t> sizes_;
    std::size_t cur_ = 0;
    bool have_info_ = false;
};

} // namespace

std::unique_ptr<Reader> open_parts(const std::vector<std::string>& paths, const std::string& format,
                                   ReadOptions options) {
    if (paths.empty()) throw InputError("no input file");
    if (paths.size() == 1) return open(paths.front(), format, std::move(options));
    std::vector<std::unique_ptr<Reader>> parts;
    for (const auto& p : paths)
        parts.push_back(open(p, format, options));
    return std::make_unique<PartsReader>(std::move(parts), std::move(options));
}

} // namespace cg::io
