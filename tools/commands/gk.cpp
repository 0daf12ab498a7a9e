// cg gk: Green-Kubo running integrals with automatic plateau detection, for a CG variable's Ẋ or
// a flux column, and the transport-coefficient presets of SPEC §4.
#include "command.hpp"
#include "options.hpp"

#include "estimators/green_kubo.hpp"

#include <fmt/format.h>

#include <cmath>
#include <numbers>
#include <sstream>

namespace cg::cli {

namespace {

// Components of one replica become replicas of a 1-D flux (isotropic systems: each Cartesian
// component of each atom, or each off-diagonal stress component, is an equivalent copy).
mapping::Series pool_components(mapping::Series s, bool flux_is_x) {
    auto& src = flux_is_x ? s.x : s.xdot;
    mapping::Series out = s;
    out.replicas = s.replicas * s.dim;
    out.dim = 1;
    out.components = {"pooled"};
    out.name = s.name + " (components pooled)";
    (flux_is_x ? out.x : out.xdot) = src; // frames x replicas x dim is frames x (replicas*dim) x 1
    return out;
}

// The shear-viscosity copies of the stress: from Pxy Pxz Pyz alone, or from all six components
// through the traceless symmetric tensor P° (SPEC §4): eta = V / (10 kT) int <P°(0):P°(t)> dt =
// V/kT int (1/10) [2 sum_{a<b} C_ab + sum_a C°_aa]. As a mean over six copies that is the
// off-diagonal components scaled by sqrt(6 * 2/10) and the diagonal of P° by sqrt(6/10); for an
// isotropic fluid each copy then has the correlation of P_xy, and five independent components
// instead of three shrink the error.
mapping::Series stress_copies(const mapping::Series& s) {
    if (s.dim == 3) return pool_components(s, true);
    if (s.dim != 6)
        throw InputError("viscosity takes 3 columns (Pxy Pxz Pyz) or 6 (Pxx Pyy Pzz Pxy Pxz Pyz)");
    mapping::Series out = s;
    const double off = std::sqrt(1.2), diag = std::sqrt(0.6);
    for (std::size_t k = 0; k < s.frames * s.replicas; ++k) {
        const double* p = &s.x[k * 6];
        double mean = (p[0] + p[1] + p[2]) / 3;
        double* q = &out.x[k * 6];
        for (int c = 0; c < 3; ++c)
            q[c] = diag * (p[c] - mean), q[3 + c] = off * p[3 + c];
    }
    out = pool_components(std::move(out), true);
    out.name = s.name + " (traceless symmetric stress, 5 independent components)";
    return out;
}

} // namespace

Command gk_command() {
    struct Options {
        std::string file, output, preset = "none";
        InputOptions in;
        VariableOptions var;
        std::size_t max_lag = 0;
        double prefactor = 1, volume = 0, kT = 0;
        bool flux_columns = false;
        std::string heat_flux = "JV";
        double box_length = 0, viscosity = 0;
        std::string route = "green-kubo";
        BinOptions bins;
        bool conditional = false;
        std::vector<std::string> invariants;
    };
    return {
        "gk",
        "Green-Kubo diffusion tensors and transport coefficients with automatic plateau detection",
        [](CLI::App& app, const Common& common) {
            auto o = std::make_shared<Options>();
            app.add_option("file", o->file, "Trajectory or table")
                ->required()
                ->check(CLI::ExistingFile);
            app.add_option("-o,--output", o->output, "Write PREFIX.green-kubo.csv and PREFIX.h5");
            o->in.add_to(app);
            o->var.add_to(app);
            app.add_option("--max-lag", o->max_lag,
                           "Frames of the correlation and running integral (default: frames/10 when "
                           "independent replicas give the errors, frames/50 with time blocks)");
            app.add_option("--prefactor", o->prefactor, "Multiply the integrals by this");
            app.add_flag(
                "--flux", o->flux_columns,
                "Table input: the columns are the flux (else their finite-difference rate)");
            app.add_option("--preset", o->preset,
                           "self-diffusion (velocities of the selected atoms, D = (1/3) sum), "
                           "viscosity (columns Pxy Pxz Pyz, or all six Pxx Pyy Pzz Pxy Pxz Pyz "
                           "for the traceless stress; --volume, --kT), thermal-conductivity "
                           "(heat-flux columns, --volume, --kT)")
                ->check(
                    CLI::IsMember({"none", "self-diffusion", "viscosity", "thermal-conductivity"}));
            app.add_option("--volume", o->volume, "Volume (viscosity, thermal conductivity)");
            app.add_option("--kT", o->kT, "k_B T (viscosity, thermal conductivity)");
            app.add_option("--heat-flux", o->heat_flux,
                           "thermal-conductivity: the columns hold J*V (as LAMMPS compute "
                           "heat/flux writes) or J")
                ->check(CLI::IsMember({"JV", "J"}));
            app.add_option(
                "--yeh-hummer", o->viscosity,
                "self-diffusion: add D_inf = D + kT xi / (6 pi eta L) for this shear viscosity eta "
                "(cubic box, xi = 2.837298; needs --kT and --box-length)");
            app.add_option("--box-length", o->box_length,
                           "Edge L of the cubic box, for --yeh-hummer");
            app.add_option("--route", o->route,
                           "green-kubo (integral of the flux correlation) or einstein (positions "
                           "only: half the slope of the mean squared displacement)")
                ->check(CLI::IsMember({"green-kubo", "einstein"}));
            app.add_flag("--conditional", o->conditional,
                         "Also D(x; tau) conditioned on X(0) in bins of x (--bins, --range)");
            o->bins.add_to(app, 20);
            app.add_option("--invariant", o->invariants,
                           "Gradient of an invariant, comma-separated (one number per "
                           "component): checks the degeneracy D g = 0; repeatable")
                ->delimiter(';');
            return [o, &common, &app]() -> int {
                results::Provenance prov;
                prov.command = "gk";
                VariableOptions var = o->var;
                estimators::GreenKuboOptions go;
                go.max_lag = o->max_lag;
                go.prefactor = o->prefactor;
                if (o->route == "einstein") {
                    if (o->preset != "none" && o->preset != "self-diffusion")
                        throw InputError("the Einstein route takes positions: --preset "
                                         "self-diffusion or none");
                    go.route = estimators::GreenKuboOptions::Route::einstein;
                }
                for (const auto& g : o->invariants) {
                    std::vector<double> v;
                    std::stringstream in(g);
                    for (std::string tok; std::getline(in, tok, ',');) {
                        try {
                            v.push_back(std::stod(tok));
                        } catch (const std::exception&) {
                            throw InputError("--invariant " + g + ": not a list of numbers");
                        }
                    }
                    go.invariants.push_back(v);
                }
                const bool table = !var.columns.empty();
                go.use_x_as_flux = table && (o->flux_columns || o->preset == "viscosity" ||
                                             o->preset == "thermal-conductivity");
                if (o->preset == "self-diffusion") {
                    if (table)
                        throw InputError(
                            "self-diffusion takes velocities from a trajectory, not table columns");
                    var.spec.kind = "position";
                    var.spec.components = "xyz";
                }
                if (o->preset == "viscosity" || o->preset == "thermal-conductivity") {
                    if (!table)
                        throw InputError(
                            fmt::format("{} needs flux columns: --column ...", o->preset));
                    if (!(o->volume > 0) || !(o->kT > 0))
                        throw InputError(fmt::format("{} needs --volume and --kT", o->preset));
                }
                auto s = var.series(o->file, o->in, app, common, prov);
                std::string what = "diffusion tensor";
                if (o->preset == "self-diffusion") {
                    s = pool_components(std::move(s),
                                        false); // D = (1/3) sum_a int <v_a v_a>: the pooled mean
                    go.independent_replicas =
                        false; // atoms of one fluid move together (hydrodynamics)
                    what = go.route == estimators::GreenKuboOptions::Route::einstein
                               ? "self-diffusion coefficient D = (1/6) dMSD/dtau (Einstein)"
                               : "self-diffusion coefficient D = (1/3) int <v(0).v(t)> dt";
                } else if (o->preset == "viscosity") {
                    // eta = V / kT int <P_ab(0) P_ab(t)> dt, averaged over the off-diagonal
                    // components.
                    const bool six = s.dim == 6;
                    s = stress_copies(s);
                    go.independent_replicas = false; // the components come from one system
                    go.prefactor *= o->volume / o->kT;
                    what = six ? "shear viscosity eta = V/(10 kT) int <P°(0):P°(t)> dt (P° the "
                                 "traceless symmetric stress)"
                               : "shear viscosity eta = V/kT int <P_ab(0) P_ab(t)> dt, "
                                 "off-diagonal components pooled";
                } else if (o->preset == "thermal-conductivity") {
                    // kappa = V / (kT^2) (1/d) int <J(0).J(t)> dt with k_B T given as kT in energy
                    // units: the columns are J V (LAMMPS) or J.
                    s = pool_components(std::move(s), true);
                    go.independent_replicas = false;
                    double v2 = o->heat_flux == "JV" ? 1.0 / (o->volume * o->volume) : 1.0;
                    go.prefactor *= o->volume / (o->kT * o->kT) * v2;
                    what = fmt::format("thermal conductivity kappa = V/(k_B T^2) (1/3) int "
                                       "<J(0).J(t)> dt (columns hold {}; "
                                       "k_B = 1 in the units of kT)",
                                       o->heat_flux == "JV" ? "J*V" : "J");
                }
                auto r = estimators::green_kubo(s, go);
                r.info.emplace_back("quantity", what);
                if (o->viscosity > 0) {
                    if (o->preset != "self-diffusion")
                        throw InputError("--yeh-hummer goes with --preset self-diffusion");
                    if (!(o->kT > 0) || !(o->box_length > 0))
                        throw InputError("--yeh-hummer needs --kT and --box-length");
                    // Yeh & Hummer (2004): the periodic images slow diffusion by kT xi / (6 pi eta
                    // L).
                    const double xi = 2.837298;
                    const double shift =
                        o->kT * xi / (6 * std::numbers::pi * o->viscosity * o->box_length);
                    for (const char* m : {"D_plateau", "D_spectral"}) {
                        double v = r.scalar(m);
                        r.scalars.emplace_back(std::string(m) + "_infinite_box", v + shift);
                    }
                    r.scalars.emplace_back("yeh_hummer_correction", shift);
                    r.info.emplace_back(
                        "finite_size",
                        "D_*_infinite_box = D + kT xi / (6 pi eta L), xi = 2.837298 (cubic box)");
                }
                std::vector<results::Result> out{r};
                if (o->conditional) {
                    if (o->preset != "none")
                        throw InputError("--conditional goes with a CG variable, not a preset");
                    estimators::ConditionalGreenKuboOptions co;
                    co.bins = o->bins.bins;
                    co.axes = o->bins.axes(s.dim);
                    for (auto& c : estimators::green_kubo_conditional(s, go, co))
                        out.push_back(std::move(c));
                }
                report(out, prov, common, o->output);
                return 0;
            };
        }};
}

} // namespace cg::cli
