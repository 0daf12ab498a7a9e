// cg gk: Green-Kubo running integrals with automatic plateau detection, for a CG variable's Ẋ or
// a flux column, and the transport-coefficient presets of docs/physics.md §4.
#include "command.hpp"
#include "options.hpp"

#include "transport.hpp"

#include <fmt/format.h>

namespace cg::cli {

Command gk_command() {
    struct Options {
        std::string file, output;
        InputOptions in;
        VariableOptions var;
        GreenKuboRequest gk;
        BinOptions bins;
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
            app.add_option(
                   "--max-lag", o->gk.max_lag,
                   "Frames of the correlation and running integral (default: frames/10 when "
                   "independent replicas give the errors, frames/50 with time blocks)")
                ->check(non_negative_count());
            app.add_option("--blocks", o->gk.blocks,
                           "Time blocks for the errors, when blocks give them (default: up to "
                           "50, each at least 5 times --max-lag)")
                ->check(non_negative_count());
            app.add_option("--window", o->gk.window,
                           "START:END: take the mean running integral over this window of tau "
                           "(time units) instead of the plateau cg finds (flag user-window)");
            app.add_option("--prefactor", o->gk.prefactor, "Multiply the integrals by this");
            app.add_flag(
                "--flux", o->gk.flux_columns,
                "Table input: the columns are the flux (else their finite-difference rate)");
            app.add_option("--preset", o->gk.preset,
                           "self-diffusion (velocities of the selected atoms, D = (1/3) sum), "
                           "viscosity (columns Pxy Pxz Pyz, or all six Pxx Pyy Pzz Pxy Pxz Pyz "
                           "for the traceless stress; --volume, --kT), thermal-conductivity "
                           "(heat-flux columns, --volume, --kT)")
                ->check(
                    CLI::IsMember({"none", "self-diffusion", "viscosity", "thermal-conductivity"}));
            app.add_option("--volume", o->gk.volume, "Volume (viscosity, thermal conductivity)");
            app.add_option("--kT", o->gk.kT, "k_B T (viscosity, thermal conductivity)");
            app.add_option("--heat-flux", o->gk.heat_flux,
                           "thermal-conductivity: the columns hold J*V (as LAMMPS compute "
                           "heat/flux writes) or J")
                ->check(CLI::IsMember({"JV", "J"}));
            app.add_option(
                "--yeh-hummer", o->gk.yeh_hummer_eta,
                "self-diffusion: add D_inf = D + kT xi / (6 pi eta L) for this shear viscosity eta "
                "(cubic box, xi = 2.837298; needs --kT and --box-length)");
            app.add_option("--box-length", o->gk.box_length,
                           "Edge L of the cubic box, for --yeh-hummer");
            app.add_option("--route", o->gk.route,
                           "green-kubo (integral of the flux correlation) or einstein (positions "
                           "only: half the slope of the mean squared displacement)")
                ->check(CLI::IsMember({"green-kubo", "einstein"}));
            app.add_flag("--conditional", o->gk.conditional,
                         "Also D(x; tau) conditioned on X(0) in bins of x (--bins, --range)");
            o->bins.add_to(app, 20);
            app.add_option("--invariant", o->invariants,
                           "Gradient of an invariant, comma-separated (one number per "
                           "component): checks the degeneracy D g = 0; repeatable")
                ->delimiter(';');
            return [o, &common, &app]() -> int {
                results::Provenance prov;
                prov.command = "gk";
                prov.options = given_options(app);
                GreenKuboRequest gk = o->gk;
                for (const auto& g : o->invariants)
                    gk.invariants.push_back(parse_vector(g, "--invariant"));
                gk.bins = o->bins.bins;
                VariableOptions var = o->var;
                if (!app.count("--components")) var.spec.components.clear(); // the preset's
                gk.prepare(var);
                auto s = var.series(o->file, o->in, app, common, prov);
                gk.axes = o->bins.axes(s.dim);
                mapping::Series units;
                units.x_unit = s.x_unit, units.time_unit = s.time_unit;
                units.unwrapping = s.unwrapping;
                report(gk.run(std::move(s), !var.columns.empty()), prov, common, o->output, &units);
                return 0;
            };
        }};
}

} // namespace cg::cli
