// One microstate of a trajectory, as read from any format. Conventions (docs/conventions.md):
// - lengths, velocities, forces and times are in the file's own units (the reader records them
//   in `units` where the format says);
// - per-atom arrays are ordered by atom id when the format has ids, else in file order;
// - positions are Cartesian, as stored: wrapped into the box unless `wrapped` is false; scaled
//   coordinates are converted with the box; image flags, when present, are in `images`;
// - the box is the matrix whose rows are the cell vectors a, b, c (lower-triangular for LAMMPS and
//   GROMACS), plus the origin of the cell (LAMMPS xlo, ylo, zlo; zero elsewhere).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cg {

struct Box {
    std::array<double, 9> matrix{}; ///< row-major: rows are a, b, c
    std::array<double, 3> origin{};
    std::array<bool, 3> periodic{true, true, true};

    static Box orthogonal(double lx, double ly, double lz);
    bool is_orthogonal() const;
    double volume() const;
    /// a, b, c lengths and alpha, beta, gamma angles in degrees.
    std::array<double, 6> lengths_angles() const;
};

struct Frame {
    std::int64_t step = -1;     ///< MD step, -1 when the format has none
    std::optional<double> time; ///< simulation time, absent unless the file (or the user) says
    std::optional<Box> box;

    std::size_t natoms = 0;
    std::vector<std::int64_t> ids;   ///< LAMMPS ids / GROMACS residue-independent atom numbers
    std::vector<std::int32_t> types; ///< LAMMPS types
    std::vector<std::int64_t> molecules;
    std::vector<double> masses;
    std::vector<std::string> names;    ///< atom names (gro) or elements (dump 'element')
    std::vector<std::string> residues; ///< residue names (gro)

    std::vector<double> positions;    ///< 3 * natoms, x y z interleaved
    std::vector<double> velocities;   ///< 3 * natoms or empty
    std::vector<double> forces;       ///< 3 * natoms or empty
    std::vector<std::int32_t> images; ///< 3 * natoms or empty
    bool wrapped = true;              ///< false when the file stores unwrapped coordinates

    /// Extra per-atom columns (LAMMPS c_*, v_*, f_*, charges, ...), each natoms long.
    std::vector<std::string> extra_names;
    std::vector<std::vector<double>> extras;

    std::optional<double> precision; ///< xtc compression precision (1/nm) when known

    bool has_positions() const { return !positions.empty(); }
    bool has_velocities() const { return !velocities.empty(); }
    bool has_forces() const { return !forces.empty(); }
    bool has_images() const { return !images.empty(); }
    /// The extra column of that name, or nullptr.
    const std::vector<double>* extra(const std::string& name) const;
    /// Empties every field but keeps the arrays' capacity for the next frame.
    void clear();
};

} // namespace cg
