// What `cg info` reports about a trajectory: counts, times, box, fields.
#pragma once

#include "io/reader.hpp"

#include <optional>
#include <string>
#include <vector>

namespace cg::io {

struct TrajectorySummary {
    std::string path, format;
    FileInfo units; ///< unit style and units of the quantities
    std::size_t frames = 0, atoms = 0;
    std::int64_t step_first = -1, step_last = -1;
    std::optional<std::int64_t> step_interval; ///< between frames 0 and 1
    std::optional<double> time_first, time_last, time_interval;
    std::optional<Box> box_first;
    bool box_changes = false;         ///< only known with check
    bool box_turns_triclinic = false; ///< an orthogonal first box, a triclinic one later (check)
    /// What makes the frames no single even series, found with check: a repeated step (a run
    /// continued into the same file), a time that goes back.
    std::vector<std::string> problems;
    bool has_positions = false, has_velocities = false, has_forces = false, has_images = false;
    bool has_ids = false, has_types = false, has_masses = false, has_molecules = false,
         has_names = false;
    bool wrapped = true;
    std::optional<double> precision;
    std::vector<std::string> extra_columns;
    bool checked = false; ///< every frame was decoded
};

/// Reads the first two frames and the last one (all frames when `check`) to describe the file.
TrajectorySummary summarize(Reader& reader, bool check = false,
                            const ProgressHandler& progress = {});

} // namespace cg::io
