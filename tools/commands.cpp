#include "command.hpp"

namespace cg::cli {

Command info_command();
Command convert_command();
Command omega_command();
Command drift_command();
Command km_command();
Command kinetics_command();
Command modes_command();
Command fluid_command();
Command average_command();
Command gk_command();
Command analyze_command();
Command plot_command();
Command simulate_command();
Command model_command();
Command sde_command();
Command options_command();

const std::vector<Command>& commands() {
    static const std::vector<Command> all = {
        info_command(),     convert_command(),  omega_command(), drift_command(),
        km_command(),       average_command(),  gk_command(),    analyze_command(),
        plot_command(),     simulate_command(), model_command(), sde_command(),
        kinetics_command(), modes_command(),    fluid_command(), options_command(),
    };
    return all;
}

} // namespace cg::cli
