// The fluid round trip's two new parts on exact cases: the modes estimator on series whose
// correlations are known (an AR(1) transverse current, exp(-Gamma t) exactly, and an AR(2)
// longitudinal one, whose zeros are pi / theta frames apart exactly), and the fit of s(e, rho) to
// state points of a van der Waals fluid (P, c_v, the sound speed and the fluctuations known in
// closed form), through to the simulator's table.
#include "core/error.hpp"
#include "estimators/modes.hpp"
#include "model/fluid_model.hpp"
#include "sim/eos.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

namespace cg {
namespace {

constexpr double k_mode = 0.5, dt = 0.1, Gamma = 0.5, omega = 1.5, kT = 1.5, mass = 1000,
                 volume = 1250, S = 0.05;

// Six replicas (3 axes x real, imaginary) of one wavenumber: rho and j_L as AR(2) and AR(1)
// processes of the right variances, the two j_T as AR(1) with rho(t) = exp(-Gamma t).
mapping::Series modes_series(std::size_t frames, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> g;
    mapping::Series s;
    s.name = "modes";
    s.source = "test";
    s.components = {"rho_1", "jl_1", "jt1_1", "jt2_1"};
    s.replicas = 6, s.dim = 4, s.frames = frames, s.dt = dt;
    s.wavevectors = {k_mode};
    s.volume = volume, s.total_mass = mass;
    s.x.assign(frames * 24, 0.0);
    const double phi = std::exp(-Gamma * dt), sj = std::sqrt(kT * mass / 2);
    const double r = std::exp(-0.05), th = omega * dt, a1 = 2 * r * std::cos(th), a2 = -r * r;
    // The AR(2)'s stationary variance for unit noise, to scale it to kT M / 2.
    const double var2 = (1 - a2) / ((1 + a2) * ((1 - a2) * (1 - a2) - a1 * a1));
    const double sr = std::sqrt(S * volume / 2);
    for (std::size_t rep = 0; rep < 6; ++rep) {
        double t1 = g(rng), t2 = g(rng), d = g(rng), l1 = 0, l0 = 0;
        for (std::size_t t = 0; t < frames + 200; ++t) {
            const double l = a1 * l1 + a2 * l0 + g(rng);
            l0 = l1, l1 = l;
            if (t >= 200) {
                double* x = &s.x[((t - 200) * 6 + rep) * 4];
                x[0] = sr * d, x[1] = sj * l / std::sqrt(var2), x[2] = sj * t1, x[3] = sj * t2;
            }
            const double b = std::sqrt(1 - phi * phi);
            t1 = phi * t1 + b * g(rng), t2 = phi * t2 + b * g(rng), d = phi * d + b * g(rng);
        }
    }
    return s;
}

TEST(Modes, ViscositySoundAndEquipartitionOfExactSeries) {
    const auto r = estimators::modes(modes_series(40000, 1), {});
    const double nu = Gamma / (k_mode * k_mode), c = omega / k_mode;
    EXPECT_NEAR(r.scalar("nu_1"), nu, 3 * r.scalar("nu_1_error"));
    EXPECT_LT(r.scalar("nu_1_error"), 0.05 * nu);
    // The integral over Sokal's window (5 tau) misses exp(-5) of it.
    EXPECT_NEAR(r.scalar("nu_integral_1"), nu, 3 * r.scalar("nu_integral_1_error") + 0.01 * nu);
    EXPECT_NEAR(r.scalar("sound_speed_1"), c, 3 * r.scalar("sound_speed_1_error"));
    EXPECT_LT(r.scalar("sound_speed_1_error"), 0.02 * c);
    EXPECT_NEAR(r.scalar("kT_1"), kT, 3 * r.scalar("kT_1_error"));
    EXPECT_NEAR(r.scalar("density_fluctuation_1"), S, 3 * r.scalar("density_fluctuation_1_error"));
    EXPECT_EQ(r.note("nu_flag_1"), "ok");
    EXPECT_EQ(r.note("sound_flag_1"), "ok");
}

// The errors are honest: over 20 runs, the truth is within 2 errors for most of them (a halved
// error fails this).
TEST(Modes, ErrorsCoverOverSeeds) {
    int nu_in = 0, c_in = 0;
    const double nu = Gamma / (k_mode * k_mode), c = omega / k_mode;
    for (std::uint64_t seed = 10; seed < 30; ++seed) {
        const auto r = estimators::modes(modes_series(20000, seed), {});
        nu_in += std::abs(r.scalar("nu_1") - nu) < 2 * r.scalar("nu_1_error");
        c_in += std::abs(r.scalar("sound_speed_1") - c) < 2 * r.scalar("sound_speed_1_error");
    }
    EXPECT_GE(nu_in, 15);
    EXPECT_GE(c_in, 15);
}

TEST(Modes, OverdampedSoundIsFlaggedNotANumber) {
    auto s = modes_series(20000, 3);
    for (std::size_t t = 0; t < s.frames; ++t)
        for (std::size_t rep = 0; rep < 6; ++rep)
            s.x[(t * 6 + rep) * 4 + 1] = s.x[(t * 6 + rep) * 4 + 2]; // j_L := j_T, no zeros
    const auto r = estimators::modes(s, {});
    EXPECT_EQ(r.note("sound_flag_1"), "no-oscillation");
    EXPECT_TRUE(std::isnan(r.scalar("sound_speed_1")));
}

// An elastic medium: the transverse current as a damped cosine (an AR(2)), shear waves. No nu.
TEST(Modes, ShearWavesAreFlaggedNotAViscosity) {
    auto s = modes_series(20000, 5);
    for (std::size_t t = 0; t < s.frames; ++t)
        for (std::size_t rep = 0; rep < 6; ++rep) {
            double* x = &s.x[(t * 6 + rep) * 4];
            x[2] = x[1], x[3] = x[1]; // j_T := j_L, which oscillates
        }
    const auto r = estimators::modes(s, {});
    EXPECT_EQ(r.note("nu_flag_1"), "shear-waves");
    EXPECT_TRUE(std::isnan(r.scalar("nu_1")));
}

TEST(Modes, RefusesOtherSeries) {
    auto s = modes_series(100, 4);
    s.wavevectors.clear();
    EXPECT_THROW(estimators::modes(s, {}), InputError);
}

// A van der Waals fluid per unit mass: s = ln(1/rho - b) + 1.5 ln(e + a rho), so
// T = (e + a rho) / 1.5 and P = rho T / (1 - b rho) - a rho^2.
constexpr double va = 1, vb = 0.3;
std::vector<model::StatePoint> vdw_points() {
    std::vector<model::StatePoint> p;
    for (double rho : {0.3, 0.35, 0.4, 0.45, 0.5})
        for (double T : {1.0, 1.25, 1.5, 1.75, 2.0}) {
            const double P = rho * T / (1 - vb * rho) - va * rho * rho;
            p.push_back({rho, T, 1e-4 * T, P, 1e-4 * std::abs(P) + 1e-5, 1.5 * T - va * rho});
        }
    return p;
}

TEST(FluidModel, VanDerWaalsThermodynamicsFromItsStatePoints) {
    const auto m = model::fit_fluid(vdw_points(), {});
    EXPECT_LT(m.chi2_dof, 2);
    const auto f = model::fluid_state(m, 0.4, 1.5);
    const double P = 0.4 * 1.5 / 0.88 - 0.16, dP = 1.5 / (0.88 * 0.88) - 0.8;
    const double c2 = 5.0 / 3 * 1.5 / (0.88 * 0.88) - 0.8;
    EXPECT_NEAR(f.P, P, 1e-4);
    EXPECT_NEAR(f.e, 1.5 * 1.5 - 0.4, 1e-4);
    EXPECT_NEAR(f.cv, 1.5, 0.015); // a second derivative: known to 1 %
    EXPECT_NEAR(f.dP_drho_T, dP, 2e-3);
    EXPECT_NEAR(f.sound_speed, std::sqrt(c2), 2e-3);
    EXPECT_NEAR(f.mass_fluctuation, 1.5 * 0.4 / dP, 2e-3);
}

// The particles' own ideal gas comes out of the table and back in fluid_state; the simulator's
// table reproduces the fit.
TEST(FluidModel, ParticleIdealGasOutOfTheTableAndTheSimulatorReadsIt) {
    model::FluidFitOptions o;
    o.particle_mass = 10;
    const auto m = model::fit_fluid(vdw_points(), o);
    const auto f = model::fluid_state(m, 0.4, 1.5);
    const double P = 0.4 * 1.5 / 0.88 - 0.16;
    EXPECT_NEAR(f.P, P, 1e-4);
    EXPECT_NEAR(m.pressure(f.e_int, 0.4), P - 0.4 * 1.5 / 10, 1e-4);
    EXPECT_NEAR(f.e_int, 1.5 * 1.5 - 0.4 - 1.5 * 1.5 / 10, 1e-4);
    const auto dir = std::filesystem::path(CG_TEST_TMP);
    std::filesystem::create_directories(dir);
    const auto path = (dir / "vdw.eos.txt").string();
    std::ofstream(path) << model::entropy_table(m, 81, 81, "# test\n");
    sim::TabulatedEntropy eos(path, 10);
    const auto st = eos.state(10 * f.e_int, 10 / 0.4);
    EXPECT_NEAR(st.T, 1.5, 1e-4);
    EXPECT_NEAR(st.P, P - 0.4 * 1.5 / 10, 1e-4);
    EXPECT_NEAR(st.C, 10 * 1.5 - 1.5, 0.135);
}

TEST(FluidModel, RefusesStatesThatAreNotAGrid) {
    auto p = vdw_points();
    p.resize(4);
    EXPECT_THROW(model::fit_fluid(p, {}), InputError);
}

} // namespace
} // namespace cg
