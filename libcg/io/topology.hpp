// Topology where a trajectory format lacks it: LAMMPS data files, GROMACS .gro and .tpr, and
// GROMACS .ndx index groups.
#pragma once

#include "core/error.hpp"
#include "core/frame.hpp"

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace cg::io {

struct Topology {
    std::string path, format; ///< format: "lammps-data", "gro", "tpr"
    std::size_t natoms = 0;
    std::vector<std::int64_t> ids;   ///< LAMMPS atom ids, sorted (atoms are in id order)
    std::vector<std::int32_t> types; ///< LAMMPS types / GROMACS type indices
    std::vector<std::int64_t>
        molecules;                     ///< LAMMPS molecule ids / GROMACS molecule numbers (1-based)
    std::vector<double> masses;        ///< per atom, empty when the file has none
    std::vector<double> charges;       ///< per atom, empty when the file has none
    std::vector<std::string> names;    ///< GROMACS atom names
    std::vector<std::string> residues; ///< GROMACS residue names
    std::map<std::int32_t, double> type_masses; ///< LAMMPS Masses section
    std::optional<Box> box;
};

struct TopologyOptions {
    /// LAMMPS atom style of a data file's Atoms section; empty: from the section's "# style"
    /// comment, else guessed from the column count.
    std::string atom_style;
};

/// Reads a topology; `format` empty means guess (.data/.lmp, .gro, .tpr, or the content).
/// Throws FileError or FormatError (naming the line, or for .tpr what libgromacs said).
Topology read_topology(const std::string& path, const std::string& format = {},
                       const TopologyOptions& options = {});

/// True when the file looks like a LAMMPS data file or a .tpr (for `cg info`).
bool is_topology(const std::string& path);

struct IndexGroup {
    std::string name;
    std::vector<std::int64_t> atoms; ///< 1-based GROMACS atom numbers, in file order
};

/// Reads a GROMACS .ndx file. Throws FormatError naming the line.
std::vector<IndexGroup> read_index(const std::string& path);
/// The group of that name; throws InputError naming the nearest one.
const IndexGroup& find_group(const std::vector<IndexGroup>& groups, const std::string& name,
                             const std::string& path);

} // namespace cg::io
