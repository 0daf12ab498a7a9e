// The seam of the mapping stage: from frames (or table rows) to the series of a coarse-grained
// variable X and its exact time derivative Ẋ.
#pragma once

#include "io/reader.hpp"
#include "io/table.hpp"
#include "io/topology.hpp"
#include "mapping/series.hpp"

#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace cg::mapping {

/// Which variable to map, as a user states it.
struct VariableSpec {
    /// "position" (of each selected atom), "com" (centre of mass of the selection, or of each
    /// molecule in it), "distance" (between the centres of mass of `select` and `select_b`).
    std::string kind = "position";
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
    /// "auto" (image flags if present, else continuity between frames), "images", "continuity",
    /// "none" (positions as stored, wrapped).
    std::string unwrap = "auto";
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

    // kind = "cells": fields of a grid of smooth cells (eq. 93), one replica per cell.
    std::array<std::size_t, 3> cells{4, 4, 4}; ///< cells per box edge
    /// "mass" (exact Ẋ from velocities), "momentum" (components; exact Ẋ needs forces),
    /// "energy" (kinetic + energy_column per atom; no exact Ẋ: use the Helfand route).
    std::string field = "mass";
    std::string energy_column; ///< per-atom potential energy, e.g. c_pe
    // kind = "modes": the hydrodynamic modes of all atoms at k = 2 pi n / L along each axis of a
    // cubic box, n in `wavenumbers` (see map_trajectory).
    std::vector<std::size_t> wavenumbers{1};
};

/// Maps the selected frames of a trajectory to the series of the variable (kind "modes": per axis
/// a of the box and wavenumber n, k = 2 pi n / L, the Fourier components sum_i m_i e^{i k r_ia},
/// sum_i m_i v_ia e^{i k r_ia} and the two transverse sum_i m_i v_ib e^{i k r_ia}; replicas are
/// the axes times the real and imaginary parts, components "rho_n", "jl_n", "jt1_n", "jt2_n" per
/// n); masses and molecule
/// ids come from the frames, else from `topology`, else from spec.type_masses. Throws InputError
/// for an impossible request (naming what is missing), FormatError from the reader.
Series map_trajectory(io::Reader& reader, const io::FrameSelection& selection,
                      const VariableSpec& spec, const io::Topology* topology = nullptr,
                      const WarningHandler& warn = {}, const ProgressHandler& progress = {});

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

} // namespace cg::mapping
