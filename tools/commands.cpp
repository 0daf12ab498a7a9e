#include "command.hpp"

namespace cg::cli {

Command info_command();
Command convert_command();

const std::vector<Command>& commands() {
    static const std::vector<Command> all = {
        info_command(),
        convert_command(),
    };
    return all;
}

} // namespace cg::cli
