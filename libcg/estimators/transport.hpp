// The transport coefficients by Green-Kubo (docs/physics.md §4): self-diffusion, shear viscosity
// and thermal conductivity with their normalisations, the Yeh-Hummer finite-size term, and
// D(x) on bins, for `cg gk` and a scene's [green_kubo] alike.
#pragma once

#include "estimators/descriptor.hpp"
#include "estimators/green_kubo.hpp"
#include "mapping/variables.hpp"

namespace cg::estimators {

struct TransportOptions {
    std::string preset = "none";      ///< none, self-diffusion, viscosity, thermal-conductivity
    std::string route = "green-kubo"; ///< or einstein
    std::size_t max_lag = 0;          ///< frames; 0: automatic
    std::size_t blocks = 0;           ///< time blocks for the errors (0: automatic)
    std::vector<double> window;       ///< START, END in units of tau, or empty
    double prefactor = 1;
    bool flux = false; ///< table input: the columns are the flux
    double volume = 0, kT = 0;
    std::string heat_flux = "JV";              ///< thermal conductivity: the columns hold J*V or J
    double yeh_hummer_eta = 0, box_length = 0; ///< self-diffusion: the finite-size term
    bool conditional = false;                  ///< also D(x; tau) on bins
    std::vector<std::size_t> bins{20};
    std::vector<double> range;
    std::vector<std::vector<double>> invariants;
    std::string window_source = "window"; ///< how errors name the window ("--window", a key)

    /// Checks the request and adjusts the variable a preset needs (self-diffusion: the
    /// positions xyz of the selected atoms); `table`: X comes from table columns. Call before
    /// mapping.
    void prepare(mapping::VariableSpec& variable, bool table) const;
};
const Schema<TransportOptions>& transport_schema();

/// The analysis of the mapped series: the global tensor or coefficient, then D(x).
std::vector<results::Result> transport(mapping::Series series, const TransportOptions& options,
                                       bool table);

} // namespace cg::estimators
