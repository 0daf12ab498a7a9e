// The coarse-grained model run: the Ito SDE of the Fokker-Planck equation of a 1-D variable
// (the review's eq. 78),
//   dX = [v(X) - D(X) F'(X) + D'(X)] dt + sqrt(2 D(X)) dW      (F in units of kT),
// whose stationary density is exp(-F) when v = 0. The D' term is the Ito term: without it a
// position-dependent D drives the walkers toward low D. Many independent walkers, on a
// tabulated model (F, D and v on a uniform grid, interpolated linearly: drift and noise are
// precomputed per node) or any functions the caller gives.
//
// Schemes: Euler-Maruyama (weak order 1) and, for a constant D, the Leimkuhler-Matthews
// method x' = x + a(x) dt + sqrt(2 D dt) (xi_n + xi_{n+1}) / 2, whose stationary averages are
// second order in dt (Leimkuhler & Matthews, Appl. Math. Res. Express 2013, 34).
// Boundaries: reflecting (mirrored into the domain), periodic, or absorbing (a walker that
// leaves stops, and its exit time is kept: mean first-passage times).
//
// The n-D model (FokkerPlanckGridModel, n = 2 or 3) is the same equation for a vector X,
//   dX = [v(X) - D(X) grad F(X) + div D(X)] dt + B(X) dW,   B B^T = 2 D   (Ito),
// with (div D)_a = sum_b dD_ab/dx_b, on a regular grid of nodes (drift and the Cholesky factor B
// interpolated multilinearly), each axis with its own ends. A domain mask marks the grid cells
// the model holds; a step that would land outside them is refused (the walker stays), a
// reflecting wall to first order in the step.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace cg::sim {

struct FokkerPlanckModel {
    double lo = 0, hi = 1;       ///< the grid spans [lo, hi]
    std::vector<double> F, D, v; ///< at the nodes lo + i (hi - lo) / (n - 1); v may be empty
    std::vector<double> dF, dD;  ///< derivatives at the nodes; empty: central differences
    /// Throws InputError unless the tables are finite, D > 0 and the sizes agree.
    void validate() const;
    /// The drift a = v - D F' + D' and the noise b = sqrt(2 D) at each node (`ito` false leaves
    /// out D': the test that the Ito term matters).
    void coefficients(std::vector<double>& a, std::vector<double>& b, bool ito = true) const;
};

/// An n-D model (n = 2 or 3) on a regular grid: node (i_0, .., i_{n-1}) is at lo_a + i_a (hi_a -
/// lo_a) / (nodes_a - 1), stored row-major (the last axis fastest). Per-node vectors and
/// tensors follow in that order: gradF[node * n + a], D[(node * n + a) * n + b].
struct FokkerPlanckGridModel {
    std::vector<double> lo, hi;     ///< per axis
    std::vector<std::size_t> nodes; ///< per axis, at least 2
    std::vector<double> F;          ///< per node, in kT
    std::vector<double> D;          ///< per node: n x n, symmetric positive definite
    std::vector<double> gradF;      ///< per node: n; empty: central differences
    std::vector<double> divD;       ///< per node: n; empty: central differences
    std::vector<double> v;          ///< per node: n; empty: no drift
    /// Per cell ((nodes_a - 1) per axis, row-major): 1 where the model holds; empty: all.
    std::vector<unsigned char> domain;
    std::size_t dim() const { return nodes.size(); }
    std::size_t size() const; ///< the number of nodes
    /// Throws InputError unless the sizes agree, the tables are finite and D is positive
    /// definite at every node.
    void validate() const;
    /// Per node the drift a = v - D grad F + div D (n values; `ito` false leaves out div D) and
    /// the lower Cholesky factor b of 2 D (n x n).
    void coefficients(std::vector<double>& a, std::vector<double>& b, bool ito = true) const;
    /// Whether the cell holding x is in the domain (x inside the grid).
    bool inside(const double* x) const;
};

struct FokkerPlanckOptions {
    enum class Scheme { euler_maruyama, leimkuhler_matthews };
    enum class Boundary { reflecting, periodic, absorbing };
    Scheme scheme = Scheme::euler_maruyama;
    Boundary lower = Boundary::reflecting, upper = Boundary::reflecting;
    /// The n-D model's ends per axis; empty: `lower` and `upper` on every axis.
    std::vector<Boundary> lower_by_axis, upper_by_axis;
    double dt = 1e-3;
    std::size_t steps = 1000; ///< per walker
    std::size_t every = 10;   ///< record positions every this many steps (0: never)
    std::uint64_t seed = 1;
    bool ito = true; ///< false: leave out D' (for tests)
    unsigned threads = 1;
};

struct FokkerPlanckRun {
    std::size_t walkers = 0, frames = 0;
    double frame_time = 0;
    std::vector<double> x;         ///< frames x walkers, frame-major (cg's Series layout)
    std::vector<double> exit_time; ///< per walker: when it was absorbed, NaN if never
    std::vector<double> final_x;
    double seconds = 0; ///< wall time of the integration
};

struct FokkerPlanckGridRun {
    std::size_t walkers = 0, frames = 0, dim = 0;
    double frame_time = 0;
    std::vector<double> x;         ///< frames x walkers x dim
    std::vector<double> exit_time; ///< per walker: when it was absorbed, NaN if never
    std::vector<double> final_x;   ///< walkers x dim
    std::size_t refused = 0;       ///< steps refused at the domain's edge
    double seconds = 0;
};

/// Runs walkers from `start` (one position per walker) under the tabulated model.
FokkerPlanckRun run_fokker_planck(const FokkerPlanckModel& model, const std::vector<double>& start,
                                  const FokkerPlanckOptions& options);

/// Runs walkers from `start` (walkers x dim positions) under the n-D model.
FokkerPlanckGridRun run_fokker_planck(const FokkerPlanckGridModel& model,
                                      const std::vector<double>& start,
                                      const FokkerPlanckOptions& options);

/// The exact mean first-passage time from x0 to an absorbing b > x0 with a reflecting wall at
/// a < x0, for the stationary density exp(-F) and diffusion D (functions of x):
///   T = int_{x0}^{b} dy exp(F(y)) / D(y) int_a^y exp(-F(z)) dz     (Simpson, n intervals).
double mean_first_passage_time(const std::function<double(double)>& F,
                               const std::function<double(double)>& D, double a, double x0,
                               double b, std::size_t n = 4000);

} // namespace cg::sim
