// Green-Kubo requests shared by `cg gk` and the [green_kubo] section of a scene: the transport
// presets of docs/physics.md §4 (self-diffusion, shear viscosity, thermal conductivity), their
// normalisations, the Yeh-Hummer term, and D(x) on bins.
#pragma once

#include "options.hpp"

#include "estimators/green_kubo.hpp"

namespace cg::cli {

struct GreenKuboRequest {
    std::string preset = "none";      ///< none, self-diffusion, viscosity, thermal-conductivity
    std::string route = "green-kubo"; ///< or einstein
    std::string heat_flux = "JV";     ///< thermal conductivity: the columns hold J*V or J
    double volume = 0, kT = 0, prefactor = 1;
    double yeh_hummer_eta = 0, box_length = 0; ///< self-diffusion: the finite-size term
    std::size_t max_lag = 0;
    std::size_t blocks = 0;                 ///< time blocks for the errors (0: automatic)
    std::string window;                     ///< "START:END" in units of tau, or empty
    std::string window_source = "--window"; ///< how errors name it
    bool flux_columns = false;              ///< table input: the columns are the flux
    bool conditional = false;               ///< also D(x; tau) on bins
    std::vector<std::size_t> bins{20};
    std::vector<estimators::Axis> axes;
    std::vector<std::vector<double>> invariants;

    /// Checks the request and adjusts the variable a preset needs (self-diffusion: the
    /// positions xyz of the selected atoms). Call before mapping.
    void prepare(VariableOptions& variable) const;
    /// The analysis of the mapped series: the global tensor or coefficient, then D(x).
    std::vector<results::Result> run(mapping::Series series, bool table) const;
};

/// "1,1,0" -> {1, 1, 0}; throws InputError naming the text.
std::vector<double> parse_vector(const std::string& text, const std::string& what);

} // namespace cg::cli
