// The equation of state of a fluid for SDPD from a set of MD state points (cg fluid): the specific
// entropy s(e, rho) fitted in the entropy representation, where an NVE run's data are its
// derivatives: 1/T = ds/de and P/T = -rho^2 ds/drho (per unit mass, k_B = 1). Both are linear
// in the coefficients of s, so one weighted least-squares fit of the two gives an s whose T and P
// are thermodynamically consistent by construction. s is a polynomial in the scaled e and rho,
// of the lowest degree whose chi^2 per degree of freedom is below 2 (else the best).
//
// An SDPD particle of mass M carries its own kinetic energy (d/2) k_B T and, through its
// position, its own ideal-gas pressure rho k_B T / M, both of which the simulator adds to what
// the equation of state gives. So the particles' equation of state is the MD's minus that ideal
// gas: e_int = e - (d/2) T / M and P_int = P - rho T / M, fitted as s_int(e_int, rho).
#pragma once

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

namespace cg::model {

struct StatePoint {
    double rho = 0, T = 0, T_error = 0, P = 0, P_error = 0, e = 0;
};

/// The state points of a CSV table with columns rho, T, P, e and optionally T_error, P_error (any
/// order, a header line; # comments). Throws InputError naming the file and line.
std::vector<StatePoint> read_state_points(const std::string& path);

struct FluidFitOptions {
    double particle_mass = 0; ///< M of an SDPD particle (0: no ideal gas taken out)
    int dim = 3;
    std::size_t max_degree = 5; ///< per variable
};

struct FluidModel {
    std::size_t degree_e = 0, degree_rho = 0;
    double e0 = 0, se = 1, r0 = 0, sr = 1; ///< the scaling u = (e - e0)/se, w = (rho - r0)/sr
    std::vector<double> c;                 ///< c_ij, i = 0..degree_e, j = 0..degree_rho (c_00 = 0)
    double chi2_dof = 0;
    std::string weights; ///< empty: weighted by the state points' errors; else why not
    std::size_t points = 0;
    double particle_mass = 0;
    int dim = 3;
    /// The range of the data (e of the particles): the table's, and the one energy() searches.
    double rho_lo = 0, rho_hi = 0, e_lo = 0, e_hi = 0;
    /// Per density of the data, its range of e.
    struct Row {
        double rho, e_lo, e_hi;
    };
    std::vector<Row> rows;
    /// Whether (e, rho) lies within the data (between the ranges of the densities around it).
    bool in_data(double e, double rho) const;

    /// The fit's residuals per state point, in units of their errors (T then P).
    std::vector<double> residual_T, residual_P;

    /// s_int and its first and second derivatives at (e_int, rho).
    struct Derivatives {
        double s, se, sr, see, ser, srr;
    };
    Derivatives at(double e, double rho) const;
    double temperature(double e, double rho) const { return 1 / at(e, rho).se; }
    /// The particles' pressure P_int (without their ideal gas).
    double pressure(double e, double rho) const;
    /// e_int at temperature T and density rho (Newton from the middle of the range).
    double energy(double T, double rho) const;
};

FluidModel fit_fluid(const std::vector<StatePoint>& points, const FluidFitOptions& options);

/// The fluid's (MD's) thermodynamics at (rho, T) from the model, the particles' ideal gas added
/// back: P, e, c_v per mass, (dP/drho)_T, the adiabatic sound speed, kappa_T, and the
/// fluctuations per volume of a large open cell, <dM^2>/V = T rho^2 kappa_T and
/// <dE^2>/V = T^2 rho c_v + (du/drho)_T^2 <dM^2>/V (u = rho e), <dE dM>/V = (du/drho)_T <dM^2>/V.
struct FluidState {
    double rho, T, P, e, e_int, cv, dP_drho_T, sound_speed, kappa_T, mass_fluctuation,
        energy_fluctuation, energy_mass_covariance;
};
FluidState fluid_state(const FluidModel& m, double rho, double T);

/// Over the table's ne x nr points: why the fit is not a stable fluid somewhere (empty if it is
/// everywhere: T > 0, s_ee < 0), and the fraction of the points outside the data.
std::pair<std::string, double> table_check(const FluidModel& m, std::size_t ne, std::size_t nr);

/// The table of s_int(e_int, rho) for the simulator (columns e rho s) on ne x nr points over the
/// data's range.
std::string entropy_table(const FluidModel& m, std::size_t ne, std::size_t nr,
                          const std::string& header);

} // namespace cg::model
