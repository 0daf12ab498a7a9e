#include "cli.hpp"
#include "parallel.hpp"

#include <gsl/gsl_errno.h>

#include <iostream>
#include <string>
#include <vector>

int main(int argc, char** argv) {
    // GSL's default handler aborts; cg checks the status of every GSL call it makes instead.
    gsl_set_error_handler_off();
    cg::parallel::start(argc, argv); // under mpirun only
    const std::vector<std::string> args(argv + 1, argv + argc);
    // The commands that read a trajectory share out its frames under mpirun; the others would
    // run once per rank (and write the same files): refused.
    // cg --version, cg --help: rank 0 answers, once.
    const bool asks = args.size() == 1 && (args[0] == "--version" || args[0] == "--help" ||
                                           args[0] == "-h" || args[0] == "--help-all");
    if (const auto* ranks = cg::parallel::ranks(); ranks && ranks->parallel() && asks) {
        if (ranks->rank != 0) {
            cg::parallel::stop();
            return 0;
        }
    } else if (ranks && ranks->parallel() &&
               (args.empty() || !cg::parallel::shares_frames(args.front()))) {
        if (ranks->rank != 0) cg::parallel::await_abort(1);
        std::cerr << ("cg: error: under mpirun only cg gk, omega, drift, average, km, modes, "
                      "kinetics and analyze share out their frames; run cg " +
                      (args.empty() ? std::string("COMMAND") : args.front()) + " without mpirun\n")
                  << std::flush;
        cg::parallel::abort_all(1);
    }
    // An error met by every rank (a bad option, a damaged first frame) is said by rank 0 alone.
    if (const auto* ranks = cg::parallel::ranks(); ranks && ranks->rank != 0)
        cg::cli::set_error_delay(3);
    const int code = cg::cli::run(args, true);
    // An error on one rank leaves the others waiting in a collective: end them all.
    if (code != 0) cg::parallel::abort_all(code);
    cg::parallel::stop();
    return code;
}
