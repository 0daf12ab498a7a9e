// Green-Kubo running integrals and the plateau problem (docs/physics.md §4, eqs. 45, 56-58):
//   D_ij(tau) = int_0^tau <dJ_j(0) dJ_i(t)> dt,   dJ = J - <J>,
// for a flux J (Ẋ of a CG variable, or a table column that is a flux), averaged over replicas,
// with sigma(tau) from the spread of replicas (or of time blocks for one series). The plateau is
// found by two independent methods, and named when it is not there:
//  (a) statistical: the first window of the running integral that is flat within its errors,
//      as long as it stays flat; the value is the mean over the window (the 1/sigma^2 weighting
//      under-covered on OU: see green_kubo.cpp);
//  (b) spectral: the zero-frequency limit of the averaged periodogram, S(0) = 2 D, from a Pade
//      model 1 / (c0 + c1 w^2) fitted to its lowest frequencies, as many as still fit (a
//      model-spectrum fit in the spirit of STACIE; exact in form for exponential memory).
// Flags: ok, no-plateau, plateau-problem (the integral turns over toward zero after the plateau:
// the plateau before the turn is reported, with a warning), too-short (sigma comparable to the
// value), methods-disagree.
// The Einstein/Helfand route takes the flux as the finite-difference rate of X itself (positions
// only): its running integral is half the slope of the mean squared displacement,
// (MSD(tau + dt) - MSD(tau - dt)) / (4 dt), exact for any sampling interval.
// Tensors (d > 1) get their symmetric and antisymmetric parts, the eigenvalues of the symmetric
// part with the smallest one's error (positive semidefinite within errors?), and the degeneracy
// M g = 0 for invariants with gradient g that the user names (docs/physics.md §6).
#pragma once

#include "estimators/binning.hpp"
#include "estimators/descriptor.hpp"
#include "estimators/ranks.hpp"
#include "mapping/series.hpp"
#include "results/result.hpp"

#include <limits>
#include <memory>
#include <stdexcept>

namespace cg::estimators {

struct GreenKuboOptions {
    std::size_t max_lag = 0; ///< frames of the correlation and running integral; 0: frames / 10
                             ///< with replicas for errors, frames / 50 with time blocks
    double prefactor = 1.0;  ///< multiplies the integrals (V / kT for a viscosity, 1/d for D, ...)
    bool use_x_as_flux = false; ///< the series' X is the flux (a table column), else its Ẋ
    /// Under the plateau problem, the short-time estimate C(0+) / g where its premise holds (off
    /// for the self-diffusion preset: atoms of a liquid, caged by their neighbours).
    bool short_time = true;
    /// The coefficient is the integral's long-time limit (self-diffusion: an atom's position is
    /// unbounded and the level after its cage is D): a fall from an early peak that levels off
    /// is the cage's backscattering, not the plateau problem, and the plateau is the later level.
    bool long_time = false;
    std::size_t blocks = 0; ///< time blocks for sigma when they are used; 0: automatic
    /// Replicas are independent copies (separate runs, non-interacting particles): with 8 or more
    /// their spread gives sigma. False for coupled ones (atoms of one liquid): time blocks of
    /// their average then give it.
    bool independent_replicas = true;
    enum class Route { green_kubo, einstein };
    Route route = Route::green_kubo;
    /// Gradients dI/dx of invariants (d values each): the tensor must annihilate them.
    std::vector<std::vector<double>> invariants;
    /// A window [start, end] of tau (time units) chosen by the user: its mean running integral
    /// is the headline (flag user-window); both NaN: the plateau is found.
    double window_start = std::numeric_limits<double>::quiet_NaN();
    double window_end = std::numeric_limits<double>::quiet_NaN();
    std::string window_source = "window"; ///< how errors name it ("--window", a scene key)
};

results::Result green_kubo(const mapping::Series& s, const GreenKuboOptions& options);

namespace detail {
struct Prepared;
class TimeBlockSums;
class ConfinementSums;
} // namespace detail

/// Thrown by GreenKuboStream when the frames that came are not the number planned (the mapping
/// left out a repeated frame): the caller maps the series whole instead.
struct StreamPlanChanged : std::runtime_error {
    using std::runtime_error::runtime_error;
};

/// Green-Kubo over a series that comes in chunks of frames, in order: a run too large to hold.
/// It holds one time block of the flux (and the chunk given), whatever the number of frames, and
/// gives green_kubo's result on the whole series, to rounding. It applies where time blocks give
/// the errors (replicas coupled to one another, such as the atoms of one liquid, or fewer than 8),
/// by either route: the chunks carry the flux (Ẋ, or X as the flux) and X where there is one (for
/// the test of confinement), or X alone (Einstein).
class GreenKuboStream {
  public:
    /// `header`: the series' name, components, dim and replicas; `frames`: how many will come.
    /// Throws InputError for the requests green_kubo refuses (too few frames for the lags).
    /// `ranks`: a parallel run (Green-Kubo route, a flux without X), this rank taking the frames
    /// frames_to_read() names; finish() then reduces the sums to rank 0.
    GreenKuboStream(const mapping::Series& header, std::size_t frames,
                    const GreenKuboOptions& options, const Ranks* ranks = nullptr);
    /// The frames [first, last) of the series a rank reads: its time blocks, and the longest lag
    /// before them (for the pairs across the join).
    static std::pair<std::size_t, std::size_t>
    frames_to_read(std::size_t frames, const GreenKuboOptions& options, const Ranks& ranks);
    ~GreenKuboStream();
    GreenKuboStream(const GreenKuboStream&) = delete;
    GreenKuboStream& operator=(const GreenKuboStream&) = delete;
    /// Whether a series of this shape streams with these options.
    static bool applies(const mapping::Series& header, const GreenKuboOptions& options);
    /// The next chunk.frames frames of the flux.
    void add(const mapping::Series& chunk);
    /// The same from the flux itself: `frames` frames of replicas x dim values.
    void add(const double* flux, std::size_t frames);
    /// The Einstein route: the next frames of X (replicas x dim values each), whose
    /// displacements are the flux.
    void add_positions(const double* x, std::size_t frames);
    std::size_t frames() const;
    /// The length of a time block: the frames held at a time.
    std::size_t block_frames() const;
    /// The result for the whole series; `header`: the series as mapped (its times, dt, route of
    /// Ẋ), without its frames' values. In a parallel run, at rank 0 (the header's times are this
    /// rank's; they are gathered): the other ranks get an empty result.
    results::Result finish(const mapping::Series& header);

  private:
    std::unique_ptr<detail::Prepared> plan_;
    std::unique_ptr<detail::TimeBlockSums> sums_;
    std::unique_ptr<detail::ConfinementSums> confinement_; // of X, where the chunks carry it
    GreenKuboOptions options_;
    const Ranks* ranks_ = nullptr;
    std::size_t pre_ = 0; // frames before this rank's part
    bool started_ = false;
    bool einstein_ = false;
    std::vector<double> last_x_; // Einstein: the last frame of X so far
};

struct ConditionalGreenKuboOptions {
    std::vector<std::size_t> bins{20};
    std::vector<double> range;     ///< lo, hi per component; empty: the data's range
    std::vector<Axis> axes;        ///< explicit axes (before `range`)
    std::size_t min_origins = 100; ///< fewer origins in a bin: flagged under-sampled, no value
};

/// D_ij(x; tau) = int_0^tau <dẊ_j(0) dẊ_i(t)>^x, dẊ = Ẋ - v(X(0)), conditioned on X(0) in the
/// bin of x (docs/physics.md §4), with jackknife errors over the same parts as the global integral
/// and the statistical plateau per bin. Returns the per-bin values ("green-kubo-conditional") and
/// the running integrals of the diagonal per bin ("green-kubo-conditional-running").
std::vector<results::Result> green_kubo_conditional(const mapping::Series& s,
                                                    const GreenKuboOptions& options,
                                                    const ConditionalGreenKuboOptions& bins);

} // namespace cg::estimators
