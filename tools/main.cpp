#include "cli.hpp"

#include <gsl/gsl_errno.h>

#include <string>
#include <vector>

int main(int argc, char** argv) {
    // GSL's default handler aborts; cg checks the status of every GSL call it makes instead.
    gsl_set_error_handler_off();
    return cg::cli::run(std::vector<std::string>(argv + 1, argv + argc), true);
}
