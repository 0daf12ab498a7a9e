// How the processes of a parallel run meet, for estimators that split the frames among them
// (cg gk under mpirun: tools/parallel.cpp implements it on MPI). The estimators stay free of
// MPI: they call these three collectives, in the same order on every rank.
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

namespace cg::estimators {

struct Ranks {
    std::size_t rank = 0, size = 1;
    /// Rank 0's values replace every rank's (the same length on all).
    std::function<void(std::vector<double>&)> broadcast;
    /// At rank 0: the element-wise sum over the ranks (the same length on all).
    std::function<void(std::vector<double>&)> sum;
    /// At rank 0: every rank's values, concatenated in rank order (any lengths); elsewhere empty.
    std::function<std::vector<double>(const std::vector<double>&)> gather;
    /// Each rank's values go to the next rank (any lengths): returns the previous rank's, empty
    /// on rank 0.
    std::function<std::vector<double>(const std::vector<double>&)> pass_on;
    /// The same for lines of text (warnings), on every rank called.
    std::function<std::vector<std::string>(const std::vector<std::string>&)> gather_text;
    bool parallel() const { return size > 1; }
};

} // namespace cg::estimators
