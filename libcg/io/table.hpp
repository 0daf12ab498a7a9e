// Time-series tables: GROMACS .xvg (with @ legends), LAMMPS fix ave/time files (scalar and
// vector mode) and .csv files with a header row (cg simulate's thermo table), columns
// addressable by name. These carry collective variables and fluxes.
#pragma once

#include "core/error.hpp"
#include "io/reader.hpp"

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace cg::io {

struct Table {
    std::string path;
    std::string format;                       ///< "xvg", "lammps-ave-time" or "csv"
    std::string title;                        ///< xvg title or the ave/time fix line
    std::vector<std::string> names;           ///< one per column
    std::vector<std::string> units;           ///< per column where the file says (xvg axis labels)
    std::vector<std::vector<double>> columns; ///< columns[c][row]
    std::optional<std::size_t> time_column;   ///< xvg x-axis when labelled as time
    std::optional<std::size_t> step_column;   ///< ave/time TimeStep

    std::size_t rows() const { return columns.empty() ? 0 : columns.front().size(); }
    /// Index of the column called `name`: exact, then ignoring case, then a 1-based number
    /// ("3"). Throws InputError naming the nearest column.
    std::size_t index(std::string_view name) const;
    const std::vector<double>& column(std::string_view name) const { return columns[index(name)]; }
};

/// Reads a table; `format` empty means guess from the content. Throws FileError, FormatError
/// (naming the line); a last line cut off is dropped with a warning.
Table read_table(const std::string& path, const std::string& format = {},
                 const WarningHandler& warn = {});

/// True when the file looks like a table cg reads (for `cg info`).
bool is_table(const std::string& path);

/// Keeps the rows a frame selection names: begin/end/stride by row index; a time range by the
/// time column, or the step column times `timestep`. Throws InputError when a time range is
/// asked of a table without times.
void select_rows(Table& table, const FrameSelection& selection,
                 std::optional<double> timestep = std::nullopt);

} // namespace cg::io
