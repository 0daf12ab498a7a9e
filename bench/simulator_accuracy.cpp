// Speed against error of the stochastic models (docs/physics.md §9): for each time step, the drift
// of the total energy, the equipartition error m<v^2>/((1 - 1/N) T) - 1 with 1/T = <1/T_i> (SDPD)
// or the input T (the isothermal models), for SDPD also the error of <T_i> = T (1 + k_B/C), each
// with its standard error from 20 blocks, and the wall time, over the same simulated time. 100
// particles in 2-D (10 x 10 at density 1, h = 2.5), n_p = 10 (k_B/C = 0.1), 400 time units after 20
// to settle. Usage: cg_bench_simulator_accuracy [time (400)]
#include "core/error.hpp"
#include "sim/simulator.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>
#include <vector>

namespace {

struct Stat { // mean and its standard error over equal blocks
    std::vector<double> blocks;
    double mean() const {
        double s = 0;
        for (double b : blocks)
            s += b;
        return s / static_cast<double>(blocks.size());
    }
    double error() const {
        const double m = mean();
        double v = 0;
        for (double b : blocks)
            v += (b - m) * (b - m);
        const double n = static_cast<double>(blocks.size());
        return std::sqrt(v / (n - 1) / n);
    }
};

void run(cg::sim::Model model, double dt, double span) {
    using namespace cg::sim;
    const int n = 10;
    const double np = 10, C = np;
    Parameters p;
    p.model = model;
    p.dim = 2;
    p.box = {double(n), double(n), 1};
    p.h = 2.5;
    p.dt = dt;
    p.eta = 1;
    p.kappa = 1;
    p.gamma = 4.5;
    p.repulsion = 10;
    p.temperature = 1;
    p.fluctuations = true;
    p.threads = 1;
    auto eos = std::make_shared<IdealGas>(np, 2);
    std::mt19937_64 rng(1);
    std::normal_distribution<double> g(0, 1);
    std::vector<double> r, v, E;
    for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) {
            r.insert(r.end(), {x + 0.5 + 0.05 * g(rng), y + 0.5 + 0.05 * g(rng)});
            v.insert(v.end(), {g(rng), g(rng)});
            if (model == Model::Sdpd) E.push_back(eos->energy(1.0, 1.0));
        }
    const std::size_t N = v.size() / 2;
    remove_mean_velocity(v, 2);
    Simulator s(p, eos, r, v, E);
    s.run(static_cast<std::size_t>(20 / dt));
    const double E0 = s.thermo().total();
    const auto steps = static_cast<std::size_t>(span / dt);
    const std::size_t nblocks = 20, per = steps / nblocks;
    const std::size_t every = std::max<std::size_t>(1, static_cast<std::size_t>(0.05 / dt));
    Stat equi, tmean;
    const auto t0 = std::chrono::steady_clock::now();
    for (std::size_t b = 0; b < nblocks; ++b) {
        double v2 = 0, inv_t = 0, t1 = 0, count = 0;
        for (std::size_t k = 0; k < per; ++k) {
            s.step();
            if (k % every) continue;
            const auto vel = s.velocities();
            for (double x : vel)
                v2 += 0.5 * x * x; // per component
            if (model == Model::Sdpd)
                for (double T : s.temperatures()) {
                    inv_t += 1 / T;
                    t1 += T;
                }
            count += static_cast<double>(N);
        }
        const double T = model == Model::Sdpd ? count / inv_t : 1.0;
        equi.blocks.push_back(v2 / count / ((1 - 1.0 / static_cast<double>(N)) * T) - 1);
        if (model == Model::Sdpd) tmean.blocks.push_back(t1 / count / (T * (1 + 1 / C)) - 1);
    }
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double drift = model == Model::Sdpd ? std::abs(s.thermo().total() - E0) / E0 : NAN;
    std::printf("%-16s %7.4f %9.2e %+9.4f +- %6.4f", model_name(model).c_str(), dt, drift,
                equi.mean(), equi.error());
    if (model == Model::Sdpd)
        std::printf("   %+9.4f +- %6.4f", tmean.mean(), tmean.error());
    else
        std::printf("   %20s", "");
    std::printf(" %8.2f\n", wall);
}

} // namespace

int main(int argc, char** argv) {
    const double span = argc > 1 ? std::atof(argv[1]) : 400;
    std::printf("%-16s %7s %9s %20s   %20s %8s\n", "model", "dt", "|dE|/E", "equipartition err",
                "<T_i> err", "wall (s)");
    using cg::sim::Model;
    for (Model m : {Model::Sdpd, Model::IsothermalSdpd, Model::Dpd})
        for (double dt : {0.02, 0.01, 0.005, 0.0025})
            try {
                run(m, dt, span);
            } catch (const cg::NumericalError& e) { // a noise kick drove an energy negative
                std::printf("%-16s %7.4f broke: %s\n", cg::sim::model_name(m).c_str(), dt,
                            e.what());
            }
}
