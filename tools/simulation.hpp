// A scene of cg simulate, read and checked: what the command line runs and writes, and what the
// Python module's cg.Simulation steps in memory.
#pragma once

#include "command.hpp"

#include "sim/simulator.hpp"

#include <functional>
#include <memory>
#include <string>

namespace cg::cli {

struct SimulationScene {
    std::string path;
    sim::Parameters p;
    std::shared_ptr<sim::EquationOfState> eos; ///< null for DPD
    double background = 0;                     ///< [model] background_pressure
    std::size_t steps = 0, every = 1, thermo_every = 1, checkpoint_every = 0, equilibrate = 0;
    std::string prefix;     ///< of the output files
    int writer_threads = 0; ///< of the checkpoint restarted from (0: none)
    /// The start the scene describes (lattice, velocities, energies).
    std::function<sim::Simulator()> initial;
};

/// Reads the scene at `path` (sections [system], [model], [run], [output]); `threads`,
/// `steps_override`, `output` and `restart` are the command line's overrides (0 or empty: the
/// scene's). Throws InputError naming the scene, section and key.
SimulationScene read_simulation_scene(const std::string& path, const Common& common,
                                      int threads = 0, std::size_t steps_override = 0,
                                      const std::string& output = "",
                                      const std::string& restart = "");

} // namespace cg::cli
