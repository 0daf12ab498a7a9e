// The output of the mapping stage: the time series of a coarse-grained variable X (and Ẋ).
// A coarse-grained series is small next to its trajectory (that is the point of coarse-graining),
// so it is held in memory and every estimator reads it as often as it needs.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cg::mapping {

struct Series {
    std::string name;                    ///< e.g. "position x of type 1", "column c_press[4]"
    std::string source;                  ///< the file it was mapped from (for messages)
    std::vector<std::string> components; ///< one name per dimension of X
    std::size_t dim = 1;                 ///< components of X per replica
    std::size_t replicas = 1;            ///< independent copies (atoms, molecules) pooled
    std::size_t frames = 0;
    std::vector<double> x;    ///< frames x replicas x dim
    std::vector<double> xdot; ///< the same layout, or empty
    /// X with each centre folded into the box, when asked for beside the unwrapped X (else empty).
    std::vector<double> x_wrapped;
    /// How Ẋ was obtained: "exact (velocities)", "finite difference (central)", or empty.
    std::string xdot_route;
    std::vector<double> time; ///< per frame, empty when the input has no time
    /// Per frame its MD step where the frames have no times (to judge their spacing), else empty.
    std::vector<std::int64_t> steps;
    /// With steps: each frame's index in the trajectory (to name a frame's file and place).
    std::vector<std::size_t> step_index;
    std::optional<double> dt; ///< time between frames, when uniform and known
    /// Why there is no dt although there are times (uneven, or unresolved), else empty.
    std::string time_problem;
    /// True for variables even under time reversal (positions, distances): their drift must vanish.
    bool even = true;
    std::string unwrapping; ///< "image flags", "continuity", "none" (what was used)
    std::size_t ranks = 1;  ///< the processes that shared the reading of the frames (mpirun)
    /// X at a frame depends on the frames read before it: a group's positions unwrapped by
    /// continuity (a reading that starts mid-run would give other values).
    bool follows_frames = false;
    std::string x_unit, time_unit; ///< where the input says (for labels); empty if unknown
    /// A quantity mapped on the same samples, for constrained averages <A>^x: frames x replicas
    /// x a_names.size() values, or empty.
    std::vector<double> a;
    std::vector<std::string> a_names;
    std::vector<std::string> notes; ///< provenance for reports
    /// Modes only: |k| of each wavenumber's four components, the mean box volume, the total mass.
    std::vector<double> wavevectors;
    double volume = 0, total_mass = 0;
    /// Modes only: per frame sum m v^2 over the atoms, and their number.
    std::vector<double> kinetic;
    std::size_t atoms = 0;

    std::size_t samples() const { return frames * replicas; }
    double at(std::size_t frame, std::size_t replica, std::size_t c) const {
        return x[(frame * replicas + replica) * dim + c];
    }
    double rate_at(std::size_t frame, std::size_t replica, std::size_t c) const {
        return xdot[(frame * replicas + replica) * dim + c];
    }
};

/// Whether frame times are evenly spaced. A spacing is accepted when every time lies on the line
/// t0 + k dt within the rounding the times were stored with: float32 (xtc, trr, most H5MD
/// writers), p significant decimal digits (text tables), or double.
struct TimeSpacing {
    std::optional<double> dt; ///< the spacing, when even
    std::string problem;      ///< why not (names the first frame off the line), else empty
    double resolution = 0;    ///< absolute rounding of the largest time (0: exact)
};
/// `row` names a sample in messages ("frame", or "row" for tables; 0-based).
TimeSpacing time_spacing(const std::vector<double>& time, const std::string& row = "frame");

/// The first frame k whose step breaks the spacing of the steps before it (frames without times
/// judged by their steps), or none where they are even (or fewer than 3, or any negative).
std::optional<std::size_t> uneven_step(const std::vector<std::int64_t>& steps);

/// The series' time step, for the estimators of time correlations: dt when the times are even,
/// 1 (frames) when the input has no times. Throws InputError (naming the first uneven frame) when
/// the times are uneven.
double time_step(const Series& s);

} // namespace cg::mapping
