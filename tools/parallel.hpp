// The processes of a run under mpirun (OpenMPI): cg gk splits its frames among them
// (estimators/ranks.hpp). Without mpirun, or in a build without MPI, there is one process and
// nothing here starts MPI (its start-up costs half a second).
#pragma once

#include "estimators/ranks.hpp"

#include <string>

namespace cg::parallel {

/// Thrown on a rank whose share of a command is done (its frames read and sent to rank 0, which
/// reports): the command ends there with exit status 0.
struct RankDone {};

/// Starts MPI when the process was launched by mpirun (its environment says so); call first.
void start(int& argc, char**& argv);
/// The same inside a host program (the Python module, at import): MPI is started unless the
/// host started it (mpi4py), and then stop() leaves it to the host.
void start_embedded();
/// Ends MPI normally (at the end of main).
void stop();
/// While one lives, ranks() says there is one process: a command that shares no frames, run
/// from Python on one rank (or on each, for itself).
struct Alone {
    Alone();
    ~Alone();
    Alone(const Alone&) = delete;
    Alone& operator=(const Alone&) = delete;
};
/// The ranks of this run, or nullptr without MPI (one process).
const estimators::Ranks* ranks();
/// After an error on any rank: ends every rank (the others may wait in a collective).
[[noreturn]] void abort_all(int code);
/// The ranks but 0 when rank 0 reports an error and ends them all: they wait for its abort
/// (ending first, they could end rank 0 before its message is out).
[[noreturn]] void await_abort(int code);
/// Whether a subcommand shares out the frames it reads among the ranks (gk, omega, drift,
/// average, km, modes, kinetics, analyze); the others would run once per rank.
bool shares_frames(const std::string& command);
/// Whether this build can run under mpirun.
bool available();

} // namespace cg::parallel
