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
/// Ends MPI normally (at the end of main).
void stop();
/// The ranks of this run, or nullptr without MPI (one process).
const estimators::Ranks* ranks();
/// After an error on any rank: ends every rank (the others may wait in a collective).
[[noreturn]] void abort_all(int code);
/// The ranks but 0 when rank 0 reports an error and ends them all: they wait for its abort
/// (ending first, they could end rank 0 before its message is out).
[[noreturn]] void await_abort(int code);
/// Whether this build can run under mpirun.
bool available();

} // namespace cg::parallel
