// The seam of the mapping stage: from frames (or table rows) to the series of a coarse-grained
// variable X and its exact time derivative Ẋ.
#pragma once

#include "io/reader.hpp"
#include "io/table.hpp"
#include "io/topology.hpp"
#include "mapping/series.hpp"

#include <array>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace cg::mapping {

/// What a trajectory variable is: the position of each selected atom, the centre of mass of
/// the selection (or of each molecule in it), the distance between the centres of mass of two
/// groups, the fields of a grid of smooth cells, or the hydrodynamic modes.
enum class VariableKind { Position, Com, Distance, Cells, Modes };
/// How positions are made whole: image flags if present, else the file's unwrapped coordinates,
/// else continuity (Auto); each of those alone; as stored (None); or each centre folded into the
/// box (Wrap).
enum class Unwrap { Auto, Images, Continuity, None, Wrap };
/// The field of a grid of cells.
enum class CellField { Mass, Momentum, Energy };
/// Their names ("position", "com", "distance", "cells", "modes"; "auto", "images", ...; "mass",
/// "momentum", "energy"), and back: the parse functions throw InputError naming the choices.
std::string to_string(VariableKind k);
std::string to_string(Unwrap u);
std::string to_string(CellField f);
VariableKind parse_variable_kind(const std::string& name);
Unwrap parse_unwrap(const std::string& name);
CellField parse_cell_field(const std::string& name);

/// An atom selection, parsed: "all", "type 1 2", "id 1-10 42", "mol 3", "group NAME".
struct Selection {
    enum class By { All, Type, Id, Mol, Group };
    By by = By::All;
    std::set<std::int64_t> values; ///< the types, ids or molecules
    std::string group;             ///< the index group's name
    std::string text = "all";      ///< as given, for messages
};
/// Throws InputError for text that is none of the forms above.
Selection parse_selection(const std::string& text);

/// Which variable to map, as a user states it.
struct VariableSpec {
    VariableKind kind = VariableKind::Position;
    /// Atom selection: "all", "type 1 2", "id 1-10 42", "mol 3", "group NAME" (from `index_file`).
    std::string select = "all";
    std::string select_b;         ///< the second group of a distance
    std::string components = "x"; ///< any of x, y, z in order ("xyz"); ignored for distance
    /// com: one replica per molecule of the selection; distance: one per molecule, between its
    /// atoms in select and in select_b (dimers, the ends of chains).
    bool per_molecule = false;
    std::string index_file; ///< GROMACS .ndx for "group NAME"
    /// The index group a trajectory of part of the topology's atoms was written from (needed
    /// only without atom ids, when several groups have the trajectory's atom count).
    std::string trajectory_group;
    Unwrap unwrap = Unwrap::Auto;
    /// Also keep X with each centre folded into the box (Series::x_wrapped), beside the unwrapped
    /// X: a scene that bins positions (Omega, drift) and takes displacements (KM, GK).
    bool also_wrapped = false;
    std::map<std::int32_t, double> type_masses; ///< masses by type when the files have none
    std::optional<double> all_mass;             ///< one mass for every atom (--mass '*=M')
    /// Per-atom columns (LAMMPS c_*, v_*, ...) to carry along as A for <A>^x: position only.
    std::vector<std::string> averaged;
    /// False when only Ẋ is wanted (a Green-Kubo integral of velocities): X is then neither
    /// unwrapped nor stored (Series::x stays empty). Position and com variables only.
    bool positions = true;
    /// False when Ẋ is not wanted (the Einstein route: positions only): velocities in the file
    /// are then not stored (Series::xdot stays empty).
    bool velocities = true;

    // Cells: fields of a grid of smooth cells (eq. 93), one replica per cell.
    std::array<std::size_t, 3> cells{4, 4, 4}; ///< cells per box edge
    /// Mass (exact Ẋ from velocities), momentum (components; exact Ẋ needs forces), energy
    /// (kinetic + energy_column per atom; no exact Ẋ: use the Helfand route).
    CellField field = CellField::Mass;
    std::string energy_column; ///< per-atom potential energy, e.g. c_pe
    // Modes: the hydrodynamic modes of all atoms at k = 2 pi n / L along each axis of a
    // cubic box, n in `wavenumbers` (see map_trajectory).
    std::vector<std::size_t> wavenumbers{1};
};

/// What can be checked of a spec without its trajectory: the selections' syntax, the components,
/// that a distance has its second group, that the cells' momentum has components. Throws
/// InputError naming the option; map_trajectory calls it before it reads a frame.
void check(const VariableSpec& spec);

/// The series handed over in pieces as it is mapped, for estimators that stream (a run too large
/// to hold): `take` gets every `frames` frames (the last piece may be shorter) a Series with every
/// field of the whole but only those frames' x, xdot and a (frames: their number; time: theirs).
/// map_trajectory then returns the series without x, xdot and a, its times kept. Position,
/// centre-of-mass and distance variables only (not cells or modes, nor x_wrapped).
struct SeriesChunks {
    std::size_t frames = 256;
    std::function<void(const Series&)> take;
};
/// Maps the selected frames of a trajectory to the series of the variable (modes: per axis
/// a of the box and wavenumber n, k = 2 pi n / L, the Fourier components sum_i m_i e^{i k r_ia},
/// sum_i m_i v_ia e^{i k r_ia} and the two transverse sum_i m_i v_ib e^{i k r_ia}; replicas are
/// the axes times the real and imaginary parts, components "rho_n", "jl_n", "jt1_n", "jt2_n" per
/// n); masses and molecule
/// ids come from the frames, else from `topology`, else from spec.type_masses. Throws InputError
/// for an impossible request (naming what is missing), FormatError from the reader.
Series map_trajectory(io::Reader& reader, const io::FrameSelection& selection,
                      const VariableSpec& spec, const io::Topology* topology = nullptr,
                      const WarningHandler& warn = {}, const ProgressHandler& progress = {},
                      const SeriesChunks* chunks = nullptr);

/// The spacing of a series' frames judged again, as map_trajectory judges it: its times (dt, or
/// why not), else its steps (step_index naming the frame in `reader`); for a series joined from
/// parts mapped apart (mpirun's ranks). Warns of a problem as map_trajectory does.
void judge_spacing(Series& s, io::Reader& reader, const WarningHandler& warn = {});

/// The series of one or more table columns (X of dimension columns.size()); Ẋ by central finite
/// differences of the rows when `finite_difference` (labelled so), else none. The time comes from
/// the table's time column, or its step column times `timestep` when given.
Series map_columns(const io::Table& table, const std::vector<std::string>& columns,
                   bool finite_difference, std::optional<double> timestep = std::nullopt,
                   const std::vector<std::string>& averaged = {});

/// Atom indices (frame order, 0-based) that `selection` names in `frame`. Throws InputError.
std::vector<std::size_t> select_atoms(const Frame& frame, const std::string& selection,
                                      const std::vector<io::IndexGroup>& groups = {},
                                      const io::Topology* topology = nullptr);
std::vector<std::size_t> select_atoms(const Frame& frame, const Selection& selection,
                                      const std::vector<io::IndexGroup>& groups = {},
                                      const io::Topology* topology = nullptr);

} // namespace cg::mapping
