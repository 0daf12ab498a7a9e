#include "parallel.hpp"

#include <algorithm>
#include <cstdlib>
#include <optional>
#include <string>
#include <vector>

#ifdef CG_WITH_MPI
#include <mpi.h>
#endif

namespace cg::parallel {

#ifdef CG_WITH_MPI
namespace {

std::optional<estimators::Ranks> the_ranks;
bool owned = false; // MPI started here (not by mpi4py before the Python module)
int hidden = 0;     // Alone scopes open

bool launched_by_mpirun() {
    for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"})
        if (std::getenv(v)) return true;
    return false;
}

int count(std::size_t n) {
    return static_cast<int>(n);
}

// Every rank's values concatenated in rank order at rank 0 (empty elsewhere): a vector or a
// string of any length per rank.
template <class C> C gather_all(const C& mine, MPI_Datatype type) {
    int rank = 0, size = 1;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    int n = count(mine.size());
    std::vector<int> counts(rank == 0 ? static_cast<std::size_t>(size) : 0),
        offsets(counts.size(), 0);
    MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
    C out;
    if (rank == 0) {
        std::size_t total = 0;
        for (std::size_t k = 0; k < counts.size(); ++k)
            offsets[k] = count(total), total += static_cast<std::size_t>(counts[k]);
        out.resize(total);
    }
    MPI_Gatherv(mine.data(), n, type, out.data(), counts.data(), offsets.data(), type, 0,
                MPI_COMM_WORLD);
    return out;
}

void take_ranks() {
    int rank = 0, size = 1;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    estimators::Ranks r;
    r.rank = static_cast<std::size_t>(rank), r.size = static_cast<std::size_t>(size);
    r.broadcast = [](std::vector<double>& v) {
        MPI_Bcast(v.data(), count(v.size()), MPI_DOUBLE, 0, MPI_COMM_WORLD);
    };
    r.sum = [rank](std::vector<double>& v) {
        if (rank == 0)
            MPI_Reduce(MPI_IN_PLACE, v.data(), count(v.size()), MPI_DOUBLE, MPI_SUM, 0,
                       MPI_COMM_WORLD);
        else
            MPI_Reduce(v.data(), nullptr, count(v.size()), MPI_DOUBLE, MPI_SUM, 0, MPI_COMM_WORLD);
    };
    r.gather = [](const std::vector<double>& v) { return gather_all(v, MPI_DOUBLE); };
    r.pass_on = [rank, size](const std::vector<double>& v) {
        const int next = rank + 1 < size ? rank + 1 : MPI_PROC_NULL,
                  previous = rank > 0 ? rank - 1 : MPI_PROC_NULL;
        // The length first; from MPI_PROC_NULL nothing comes (n stays 0).
        long long mine = static_cast<long long>(v.size()), n = 0;
        MPI_Sendrecv(&mine, 1, MPI_LONG_LONG, next, 0, &n, 1, MPI_LONG_LONG, previous, 0,
                     MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        std::vector<double> in(static_cast<std::size_t>(n));
        MPI_Sendrecv(v.data(), count(v.size()), MPI_DOUBLE, next, 1, in.data(), count(in.size()),
                     MPI_DOUBLE, previous, 1, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        return in;
    };
    r.gather_text = [](const std::vector<std::string>& lines) {
        std::string joined;
        for (const auto& l : lines)
            joined += l, joined += '\0';
        const std::string all = gather_all(joined, MPI_CHAR);
        std::vector<std::string> out;
        for (std::size_t a = 0, e; a < all.size(); a = e + 1) {
            e = all.find('\0', a);
            out.push_back(all.substr(a, e - a));
        }
        return out;
    };
    the_ranks = std::move(r);
}

// Every rank on this machine (Open MPI says how many share it): shared memory is the only
// transport needed, and Open MPI's default choice of its point-to-point layer opens the network
// ones too (cm with its psm, psm2 and ofi transports on Debian), 0.2 s of MPI_Init: 0.38 s
// against 0.17 s for 2 ranks here. Its ob1 layer over shared memory is taken unless the user
// chose a layer (--mca pml, OMPI_MCA_pml).
void prefer_shared_memory() {
    const char* world = std::getenv("OMPI_COMM_WORLD_SIZE");
    const char* local = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE");
    if (!world || !local || std::string(world) != local || std::getenv("OMPI_MCA_pml")) return;
    setenv("OMPI_MCA_pml", "ob1", 0);
}

} // namespace

void start(int& argc, char**& argv) {
    if (!launched_by_mpirun()) return;
    prefer_shared_memory();
    MPI_Init(&argc, &argv);
    owned = true;
    take_ranks();
}

void start_embedded() {
    if (!launched_by_mpirun() || the_ranks) return;
    int started = 0;
    MPI_Initialized(&started);
    if (!started) MPI_Init(nullptr, nullptr), owned = true;
    take_ranks();
}

void stop() {
    int ended = 0;
    MPI_Finalized(&ended);
    if (the_ranks && owned && !ended) MPI_Finalize();
    the_ranks.reset();
}

const estimators::Ranks* ranks() {
    return the_ranks && hidden == 0 ? &*the_ranks : nullptr;
}

Alone::Alone() {
    ++hidden;
}
Alone::~Alone() {
    --hidden;
}

void abort_all(int code) {
    if (the_ranks && the_ranks->parallel()) MPI_Abort(MPI_COMM_WORLD, code);
    std::exit(code);
}

void await_abort(int code) {
    if (the_ranks && the_ranks->parallel()) MPI_Barrier(MPI_COMM_WORLD); // rank 0 never comes
    std::exit(code);
}

bool available() {
    return true;
}

#else

void start(int&, char**&) {}
void start_embedded() {}
Alone::Alone() = default;
Alone::~Alone() = default;
void stop() {}
const estimators::Ranks* ranks() {
    return nullptr;
}
void abort_all(int code) {
    std::exit(code);
}
void await_abort(int code) {
    std::exit(code);
}
bool available() {
    return false;
}

#endif

bool shares_frames(const std::string& command) {
    static const std::vector<std::string> shared{"gk", "omega", "drift",    "average",
                                                 "km", "modes", "kinetics", "analyze"};
    return std::find(shared.begin(), shared.end(), command) != shared.end();
}

} // namespace cg::parallel
