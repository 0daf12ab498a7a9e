#include "sim/eos.hpp"

#include "core/error.hpp"

#include <fmt/format.h>
#include <gsl/gsl_interp2d.h>
#include <gsl/gsl_spline2d.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

namespace cg::sim {

std::string EquationOfState::invalid(double E, double V) const {
    const auto s = state(E, V);
    if (!(s.T > 0) || !std::isfinite(s.T)) return fmt::format("temperature {:g}", s.T);
    if (!std::isfinite(s.P)) return fmt::format("pressure {:g}", s.P);
    return {};
}

IdealGas::IdealGas(double molecules, int dim) : np_(molecules), dim_(dim) {
    if (!(molecules > 0)) throw InputError("ideal gas: the number of molecules must be positive");
}
ThermoState IdealGas::state(double E, double V) const {
    const double T = 2 * E / (dim_ * np_);
    return {T, np_ * T / V, 0.5 * dim_ * np_};
}
double IdealGas::entropy(double E, double V) const {
    return np_ * (std::log(V) + 0.5 * dim_ * std::log(E));
}
double IdealGas::energy(double T, double) const {
    return 0.5 * dim_ * np_ * T;
}
double IdealGas::isothermal_pressure(double T, double V) const {
    return np_ * T / V;
}

VanDerWaals::VanDerWaals(double molecules, int dim, double a, double b)
    : np_(molecules), a_(a), b_(b), dim_(dim) {
    if (!(molecules > 0) || !(a >= 0) || !(b >= 0))
        throw InputError("van der Waals: molecules > 0, a >= 0 and b >= 0");
}
ThermoState VanDerWaals::state(double E, double V) const {
    const double T = 2 * (E + a_ / V) / (dim_ * np_);
    return {T, np_ * T / (V - b_) - a_ / (V * V), 0.5 * dim_ * np_};
}
double VanDerWaals::entropy(double E, double V) const {
    return np_ * (std::log(V - b_) + 0.5 * dim_ * std::log(E + a_ / V));
}
double VanDerWaals::energy(double T, double V) const {
    return 0.5 * dim_ * np_ * T - a_ / V;
}
double VanDerWaals::isothermal_pressure(double T, double V) const {
    return np_ * T / (V - b_) - a_ / (V * V);
}
std::string VanDerWaals::invalid(double E, double V) const {
    if (!(V > b_)) return fmt::format("volume {:g} within the excluded volume b = {:g}", V, b_);
    return EquationOfState::invalid(E, V);
}

struct TabulatedEntropy::Spline {
    gsl_spline2d* s = nullptr;
    ~Spline() {
        if (s) gsl_spline2d_free(s);
    }
};

TabulatedEntropy::TabulatedEntropy(const std::string& path, double mass)
    : path_(path), mass_(mass), spline_(std::make_unique<Spline>()) {
    if (!(mass > 0)) throw InputError("tabulated entropy: the particle mass must be positive");
    std::ifstream in(path);
    if (!in) throw FileError(path, "cannot open the entropy table");
    std::map<std::pair<double, double>, double> points;
    std::string line;
    std::size_t lineno = 0;
    while (std::getline(in, line)) {
        ++lineno;
        if (const auto c = line.find('#'); c != std::string::npos) line.resize(c);
        std::istringstream ls(line);
        double e, rho, s;
        if (!(ls >> e)) continue; // blank or comment
        std::string rest;
        if (!(ls >> rho >> s) || (ls >> rest))
            throw FormatError(Place{path, -1, std::int64_t(lineno), -1},
                              "expected three numbers: e rho s");
        if (!std::isfinite(e) || !std::isfinite(rho) || !std::isfinite(s) || !(rho > 0))
            throw FormatError(Place{path, -1, std::int64_t(lineno), -1},
                              "e, rho, s must be finite, rho > 0");
        if (!points.emplace(std::pair{e, rho}, s).second)
            throw FormatError(Place{path, -1, std::int64_t(lineno), -1},
                              fmt::format("the point e = {:g}, rho = {:g} appears twice", e, rho));
    }
    for (const auto& [k, s] : points) {
        e_.push_back(k.first);
        rho_.push_back(k.second);
    }
    std::sort(e_.begin(), e_.end());
    e_.erase(std::unique(e_.begin(), e_.end()), e_.end());
    std::sort(rho_.begin(), rho_.end());
    rho_.erase(std::unique(rho_.begin(), rho_.end()), rho_.end());
    if (e_.size() < 4 || rho_.size() < 4)
        throw FormatError(Place{path, -1, -1, -1},
                          "the table needs at least 4 values of e and of rho");
    if (points.size() != e_.size() * rho_.size())
        throw FormatError(Place{path, -1, -1, -1},
                          fmt::format("{} points do not fill the {} x {} grid of the e and rho "
                                      "values present",
                                      points.size(), e_.size(), rho_.size()));
    std::vector<double> z(points.size());
    spline_->s = gsl_spline2d_alloc(gsl_interp2d_bicubic, e_.size(), rho_.size());
    for (const auto& [k, s] : points) {
        const auto i = static_cast<std::size_t>(std::lower_bound(e_.begin(), e_.end(), k.first) -
                                                e_.begin()),
                   j = static_cast<std::size_t>(
                       std::lower_bound(rho_.begin(), rho_.end(), k.second) - rho_.begin());
        gsl_spline2d_set(spline_->s, z.data(), i, j, s);
    }
    gsl_spline2d_init(spline_->s, e_.data(), rho_.data(), z.data(), e_.size(), rho_.size());
}

TabulatedEntropy::~TabulatedEntropy() = default;

std::string TabulatedEntropy::invalid(double E, double V) const {
    const double e = E / mass_, rho = mass_ / V;
    if (!inside(e, rho))
        return fmt::format("e = {:g}, rho = {:g} outside the table {} (e in [{:g}, {:g}], rho in "
                           "[{:g}, {:g}])",
                           e, rho, path_, e_.front(), e_.back(), rho_.front(), rho_.back());
    return EquationOfState::invalid(E, V);
}

// Outside the grid the state is NaN (invalid() says why); GSL is never asked out of range.
ThermoState TabulatedEntropy::state(double E, double V) const {
    const double e = E / mass_, rho = mass_ / V;
    constexpr double nan = std::numeric_limits<double>::quiet_NaN();
    if (!inside(e, rho)) return {nan, nan, nan};
    const auto* s = spline_->s;
    const double se = gsl_spline2d_eval_deriv_x(s, e, rho, nullptr, nullptr),
                 sr = gsl_spline2d_eval_deriv_y(s, e, rho, nullptr, nullptr),
                 see = gsl_spline2d_eval_deriv_xx(s, e, rho, nullptr, nullptr);
    const double T = 1 / se;
    return {T, -T * rho * rho * sr, -mass_ * se * se / see};
}

double TabulatedEntropy::entropy(double E, double V) const {
    const double e = E / mass_, rho = mass_ / V;
    if (!inside(e, rho)) return std::numeric_limits<double>::quiet_NaN();
    return mass_ * gsl_spline2d_eval(spline_->s, e, rho, nullptr, nullptr);
}

// T(e) at fixed rho rises with e for a stable fluid (s_ee < 0): bisection on the grid's range.
double TabulatedEntropy::energy(double T, double V) const {
    const double rho = mass_ / V;
    if (!(rho >= rho_.front() && rho <= rho_.back()))
        throw InputError(fmt::format("{}: density {:g} outside the table", path_, rho));
    auto temp = [&](double e) {
        return 1 / gsl_spline2d_eval_deriv_x(spline_->s, e, rho, nullptr, nullptr);
    };
    double lo = e_.front(), hi = e_.back();
    if (!(temp(lo) <= T && T <= temp(hi)))
        throw InputError(fmt::format("{}: temperature {:g} at density {:g} is outside the table "
                                     "(T from {:g} to {:g})",
                                     path_, T, rho, temp(lo), temp(hi)));
    for (int k = 0; k < 200 && hi - lo > 1e-14 * std::abs(hi); ++k) {
        const double mid = 0.5 * (lo + hi);
        (temp(mid) < T ? lo : hi) = mid;
    }
    return mass_ * 0.5 * (lo + hi);
}

double TabulatedEntropy::isothermal_pressure(double T, double V) const {
    return state(energy(T, V), V).P;
}

BackgroundPressure::BackgroundPressure(std::shared_ptr<const EquationOfState> base, double pressure)
    : base_(std::move(base)), pb_(pressure) {
    if (!std::isfinite(pressure)) throw InputError("background pressure: a finite number");
}
ThermoState BackgroundPressure::state(double E, double V) const {
    auto s = base_->state(E - pb_ * V, V);
    s.P -= pb_;
    return s;
}
double BackgroundPressure::entropy(double E, double V) const {
    return base_->entropy(E - pb_ * V, V);
}
double BackgroundPressure::energy(double T, double V) const {
    return base_->energy(T, V) + pb_ * V;
}
double BackgroundPressure::isothermal_pressure(double T, double V) const {
    return base_->isothermal_pressure(T, V) - pb_;
}
std::string BackgroundPressure::invalid(double E, double V) const {
    return base_->invalid(E - pb_ * V, V);
}

} // namespace cg::sim
