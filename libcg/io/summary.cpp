#include "io/summary.hpp"

#include <fmt/format.h>

#include <algorithm>

namespace cg::io {

TrajectorySummary summarize(Reader& reader, bool check, const ProgressHandler& progress) {
    TrajectorySummary s;
    s.path = reader.path();
    s.format = reader.format();
    Frame f0, f;
    if (!reader.next(f0))
        throw FormatError(Place{s.path, 0, -1, 0},
                          "no complete frame: the file is cut off within its first frame");
    s.atoms = f0.natoms;
    s.step_first = s.step_last = f0.step;
    s.time_first = s.time_last = f0.time;
    s.box_first = f0.box;
    s.has_positions = f0.has_positions();
    s.has_velocities = f0.has_velocities();
    s.has_forces = f0.has_forces();
    s.has_images = f0.has_images();
    s.has_ids = !f0.ids.empty();
    s.has_types = !f0.types.empty();
    s.has_masses = !f0.masses.empty();
    s.has_molecules = !f0.molecules.empty();
    s.has_names = !f0.names.empty();
    s.wrapped = f0.wrapped;
    s.precision = f0.precision;
    s.extra_columns = f0.extra_names;
    auto note_last = [&](const Frame& g) {
        s.step_last = g.step;
        s.time_last = g.time;
    };
    if (reader.next(f)) {
        if (f0.step >= 0 && f.step >= 0) s.step_interval = f.step - f0.step;
        if (f0.time && f.time) s.time_interval = *f.time - *f0.time;
        note_last(f);
        if (check) {
            std::vector<Frame> batch;
            // About 64 MiB of decoded frames at a time.
            const std::size_t per_batch =
                std::clamp<std::size_t>((std::size_t{64} << 20) / (100 * s.atoms + 1), 2, 64);
            std::int64_t prev_step = f.step;
            std::optional<double> prev_time = f.time;
            std::size_t index = 2, repeats = 0, backwards = 0;
            while (std::size_t n = reader.next_batch(batch, per_batch)) {
                for (std::size_t k = 0; k < n; ++k, ++index) {
                    const Frame& g = batch[k];
                    if (g.box && s.box_first && g.box->matrix != s.box_first->matrix) {
                        s.box_changes = true;
                        if (s.box_first->is_orthogonal() && !g.box->is_orthogonal())
                            s.box_turns_triclinic = true;
                    }
                    if (g.step >= 0 && g.step == prev_step && repeats++ == 0)
                        s.problems.push_back(fmt::format(
                            "frame {} repeats step {} (a run continued into the same file?)", index,
                            g.step));
                    if (g.time && prev_time && *g.time < *prev_time && backwards++ == 0)
                        s.problems.push_back(
                            fmt::format("frame {} (step {}) goes back in time: t = {:.9g} after "
                                        "{:.9g}",
                                        index, g.step, *g.time, *prev_time));
                    prev_step = g.step;
                    prev_time = g.time;
                }
                note_last(batch[n - 1]);
                if (progress) {
                    const auto p = reader.progress();
                    progress(reader.position(), p.done, p.total);
                }
            }
            s.checked = true;
        }
    } else {
        s.checked = check;
    }
    s.frames = reader.frame_count();
    if (!check && s.frames > 2) {
        reader.seek(s.frames - 1);
        if (reader.next(f)) note_last(f);
    }
    // One read past the last complete frame: a file cut off mid-frame is warned of here too, as
    // with --check.
    if (!check && s.frames >= 1 && reader.position() == s.frames) {
        Frame tail;
        reader.next(tail);
    }
    // The spacing as the estimators take it: the slope through the first and last frame (float32
    // times far from zero differ frame to frame by their rounding).
    if (s.frames > 2 && s.time_first && s.time_last && s.time_interval)
        s.time_interval = (*s.time_last - *s.time_first) / static_cast<double>(s.frames - 1);
    s.units = reader.info();
    return s;
}

} // namespace cg::io
