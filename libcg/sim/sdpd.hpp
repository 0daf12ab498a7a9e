// Smoothed dissipative particle dynamics (SPEC §7, eqs. 99-121), deterministic part: particles
// {r_i, v_i, E_i} of equal mass in a periodic 2-D or 3-D box, the Lucy kernel, densities
// d_i = sum_j W(r_ij) (j = i included), an entropy-based equation of state, the reversible forces
// and energy exchange of eq. 107 (with the 1/d_i^2 the printed eqs. 115 and 120 drop), friction,
// viscous heating and heat conduction of eq. 115 with a_ij = [2(d+2)/(d+3)] eta w_ij and
// c_ij = 2 kappa w_ij, w_ij = -W'(r_ij) / (r_ij d_i d_j).
//
// Integrator: velocity-Verlet splitting (kick dt/2, drift dt, kick dt/2). Each kick moves
// momentum between the two particles of a pair (equal and opposite: momentum is conserved to
// rounding) and moves into internal energy exactly the kinetic energy the kick removed, computed
// with the mid-kick velocities (v + v')/2: total energy is conserved to rounding in every step,
// not only to the order of the scheme. Positions are second order in dt.
//
// Thermal fluctuations (when asked): per pair a random symmetric matrix dW = (G + G^T)/2 and a
// scalar dV, the same for i and j (Philox keyed on step and pair), momentum A_ij dW.e_ij with
// A^2 = 8 a_ij T_i T_j / (T_i + T_j), heat C_ij dV with C^2 = 2 c_ij T_i T_j, the Ito drifts of
// SPEC §7 (friction a_ij (1 + d_ij), conduction c_ij (T_j/C_i - T_i/C_j)); the fluctuation kick
// follows the deterministic step (weak order 1, uniform increments of unit variance) and, like
// the deterministic kicks, puts into internal energy exactly the kinetic energy it changes.
//
// Not here yet (issue 6): DPD, the isothermal variant, other equations of state, checkpoints.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace cg::sim {

/// Lucy kernel with support h, normalised in `dim` = 2 or 3 dimensions.
struct LucyKernel {
    double h = 1;
    int dim = 3;
    double w(double r) const;  ///< W(r)
    double dw(double r) const; ///< W'(r) <= 0
};

/// An equation of state from an entropy S(E, V) per particle: 1/T = dS/dE, P/T = dS/dV.
class EquationOfState {
  public:
    virtual ~EquationOfState() = default;
    virtual double temperature(double E, double V) const = 0;
    virtual double pressure(double E, double V) const = 0;
    virtual double entropy(double E, double V) const = 0;
    virtual double heat_capacity(double E, double V) const = 0; ///< C = dE/dT at fixed V
};

/// Ideal gas of n_p molecules per particle (k_B = 1): S = n_p (ln V + (d/2) ln E),
/// T = 2E/(d n_p), P = n_p T / V, C = (d/2) n_p.
class IdealGas final : public EquationOfState {
  public:
    IdealGas(double molecules, int dim) : np_(molecules), dim_(dim) {}
    double temperature(double E, double V) const override;
    double pressure(double E, double V) const override;
    double entropy(double E, double V) const override;
    double heat_capacity(double E, double V) const override;

  private:
    double np_;
    int dim_;
};

struct SdpdParameters {
    int dim = 3;
    std::array<double, 3> box{10, 10, 10}; ///< periodic box edges (the third ignored in 2-D)
    double h = 1;                          ///< kernel support
    double mass = 1;
    double eta = 1;   ///< shear viscosity
    double kappa = 1; ///< thermal conductivity
    double dt = 1e-3;
    std::array<double, 3> body_force{0, 0, 0}; ///< per unit mass (acceleration)
    /// Thermal fluctuations (eqs. 110-113 with SPEC §7's corrections), k_B = 1; off: the
    /// deterministic model, which draws no random numbers.
    bool fluctuations = false;
    std::uint64_t seed = 1; ///< of the counter-based pair noise (Philox, keyed on step and pair)
};

struct Thermo {
    double kinetic = 0, internal = 0, entropy = 0;
    std::array<double, 3> momentum{0, 0, 0};
    double mean_temperature = 0; ///< 1 / <1/T_i>
    double total() const { return kinetic + internal; }
};

/// The particles and their dynamics. Positions and velocities are dim values per particle.
class Sdpd {
  public:
    Sdpd(SdpdParameters p, std::shared_ptr<const EquationOfState> eos, std::vector<double> r,
         std::vector<double> v, std::vector<double> E);

    /// One step of dt. Throws NumericalError naming the step and particle when the state breaks
    /// (a NaN, a non-positive internal energy).
    void step();
    void run(std::size_t steps) {
        for (std::size_t k = 0; k < steps; ++k)
            step();
    }

    Thermo thermo() const;
    /// The deterministic entropy production rate sum over pairs of
    /// [a_ij (v_ij^2 + (e.v_ij)^2) / T_i + c_ij (T_i - T_j)^2 / (T_i T_j)] / 2, >= 0.
    double entropy_production() const;

    std::size_t size() const { return n_; }
    std::size_t steps_done() const { return step_; }
    const std::vector<double>& positions() const { return r_; }
    const std::vector<double>& velocities() const { return v_; }
    const std::vector<double>& energies() const { return E_; }
    const std::vector<double>& densities() const { return d_; }
    const SdpdParameters& parameters() const { return p_; }

  private:
    struct Pair {
        std::size_t i, j;
        double r;                // distance
        std::array<double, 3> e; // unit vector from j to i
    };
    void build_pairs();         // cell list, each pair once
    void update_state();        // densities, then T and P of every particle
    void kick(double tau);      // pair forces, velocities, energies
    void drift(double tau);     // positions, wrapped into the box
    void fluctuate(double tau); // the random pair increments
    /// 1 + d_ij of the Ito drift (1 without fluctuations).
    double ito_factor(std::size_t i, std::size_t j) const;
    void check_state() const;

    SdpdParameters p_;
    std::shared_ptr<const EquationOfState> eos_;
    LucyKernel kernel_;
    std::size_t n_;
    std::vector<double> r_, v_, E_;
    std::vector<double> d_, T_, P_; // per particle, at the current positions and energies
    std::vector<Pair> pairs_;
    std::size_t step_ = 0;
};

} // namespace cg::sim
