// Equations of state of a fluid particle from its entropy S(E, V) (docs/physics.md §7, k_B = 1):
// 1/T = dS/dE, P/T = +dS/dV, C = dE/dT at fixed V. Evaluated once per particle and step, never
// inside the pair loops, so a virtual call costs nothing there.
#pragma once

#include <memory>
#include <string>
#include <vector>

namespace cg::sim {

struct ThermoState {
    double T = 0, P = 0, C = 0;
};

class EquationOfState {
  public:
    virtual ~EquationOfState() = default;
    virtual ThermoState state(double E, double V) const = 0;
    virtual double entropy(double E, double V) const = 0;
    /// The internal energy at temperature T and volume V (for initial states).
    virtual double energy(double T, double V) const = 0;
    /// P(T, V), for the isothermal model.
    virtual double isothermal_pressure(double T, double V) const = 0;
    /// Empty when (E, V) is a state of this fluid, else why not (a negative temperature, ...).
    virtual std::string invalid(double E, double V) const;
};

/// Ideal gas of n_p molecules per particle in d dimensions: S = n_p (ln V + (d/2) ln E),
/// T = 2E/(d n_p), P = n_p T / V, C = (d/2) n_p (k_B/C = 2/(d n_p) sets the fluctuations).
class IdealGas final : public EquationOfState {
  public:
    IdealGas(double molecules, int dim);
    ThermoState state(double E, double V) const override;
    double entropy(double E, double V) const override;
    double energy(double T, double V) const override;
    double isothermal_pressure(double T, double V) const override;

  private:
    double np_;
    int dim_;
};

/// Van der Waals fluid of n_p molecules per particle, the non-ideal analytic form:
/// S = n_p [ln(V - b) + (d/2) ln(E + a/V)], so T = 2(E + a/V)/(d n_p), P = n_p T/(V - b) - a/V^2,
/// C = (d/2) n_p; a (energy x volume) and b (excluded volume) are per particle.
class VanDerWaals final : public EquationOfState {
  public:
    VanDerWaals(double molecules, int dim, double a, double b);
    ThermoState state(double E, double V) const override;
    double entropy(double E, double V) const override;
    double energy(double T, double V) const override;
    double isothermal_pressure(double T, double V) const override;
    std::string invalid(double E, double V) const override;

  private:
    double np_, a_, b_;
    int dim_;
};

/// A tabulated specific entropy s(e, rho) (per unit mass, of the specific internal energy e and
/// the mass density rho), interpolated by bicubic splines (GSL): for a particle of mass m,
/// S = m s(E/m, m/V), 1/T = s_e, P = -T rho^2 s_rho, C = -m s_e^2 / s_ee.
///
/// The file: text, '#' comments, three columns "e rho s" covering a full rectangular grid
/// (any order; at least 4 values of each). Outside the grid a state is invalid.
class TabulatedEntropy final : public EquationOfState {
  public:
    TabulatedEntropy(const std::string& path, double mass);
    ~TabulatedEntropy() override;
    TabulatedEntropy(const TabulatedEntropy&) = delete;
    TabulatedEntropy& operator=(const TabulatedEntropy&) = delete;

    ThermoState state(double E, double V) const override;
    double entropy(double E, double V) const override;
    double energy(double T, double V) const override;
    double isothermal_pressure(double T, double V) const override;
    std::string invalid(double E, double V) const override;
    const std::string& path() const { return path_; }

  private:
    bool inside(double e, double rho) const {
        return e >= e_.front() && e <= e_.back() && rho >= rho_.front() && rho <= rho_.back();
    }
    struct Spline;
    std::string path_;
    double mass_;
    std::vector<double> e_, rho_;
    std::unique_ptr<Spline> spline_;
};

/// A background pressure P_b taken out of another equation of state exactly: the particle's
/// entropy is S'(E', V) = S(E' - P_b V, V), so T is the same, P' = P - P_b and C the same, and
/// the stored energy E' is the physical E plus P_b V. It is an SDPD fluid in its own right
/// (conserving sum K + E', with exp(sum S') its Einstein distribution), whose forces lack the
/// uniform P_b: a particle lattice at a liquid's pressure is rigid under shear (G ~ P), and with
/// P_b near P the particles flow as a fluid (round trip (c) of docs/roundtrips.md).
class BackgroundPressure final : public EquationOfState {
  public:
    BackgroundPressure(std::shared_ptr<const EquationOfState> base, double pressure);
    ThermoState state(double E, double V) const override;
    double entropy(double E, double V) const override;
    double energy(double T, double V) const override;
    double isothermal_pressure(double T, double V) const override;
    std::string invalid(double E, double V) const override;
    double background() const { return pb_; }

  private:
    std::shared_ptr<const EquationOfState> base_;
    double pb_;
};

} // namespace cg::sim
