// The transport coefficients by Green-Kubo (docs/physics.md §4): self-diffusion, shear viscosity
// and thermal conductivity with their normalisations, the Yeh-Hummer finite-size term, and
// D(x) on bins, for `cg gk` and a scene's [green_kubo] alike.
#pragma once

#include "estimators/descriptor.hpp"
#include "estimators/green_kubo.hpp"
#include "mapping/variables.hpp"

namespace cg::estimators {

struct TransportOptions {
    std::string preset = "none";      ///< none, self-diffusion, viscosity, thermal-conductivity
    std::string route = "green-kubo"; ///< or einstein
    std::size_t max_lag = 0;          ///< frames; 0: automatic
    std::size_t blocks = 0;           ///< time blocks for the errors (0: automatic)
    std::vector<double> window;       ///< START, END in units of tau, or empty
    double prefactor = 1;
    bool flux = false; ///< table input: the columns are the flux
    double volume = 0, kT = 0;
    std::string heat_flux = "JV";              ///< thermal conductivity: the columns hold J*V or J
    double yeh_hummer_eta = 0, box_length = 0; ///< self-diffusion: the finite-size term
    bool conditional = false;                  ///< also D(x; tau) on bins
    bool in_memory = false; ///< self-diffusion: the series held whole, not streamed
    std::vector<std::size_t> bins{20};
    std::vector<double> range;
    std::vector<std::vector<double>> invariants;
    std::string window_source = "window"; ///< how errors name the window ("--window", a key)

    /// Checks the request and adjusts the variable a preset needs (self-diffusion: the
    /// positions xyz of the selected atoms); `table`: X comes from table columns. Call before
    /// mapping.
    void prepare(mapping::VariableSpec& variable, bool table) const;
};
/// The options of the estimator as the command line, scenes and Python take them.
inline const Schema<TransportOptions>& transport_schema() {
    using T = TransportOptions;
    static const auto schema = [] {
        Schema<T> s("green_kubo", "Green-Kubo diffusion tensors and transport coefficients with "
                                  "automatic plateau detection");
        s.add(&T::preset,
              opt("preset", OptionType::choice,
                  "self-diffusion (velocities of the selected atoms, D = (1/3) sum), "
                  "viscosity (columns Pxy Pxz Pyz, or all six Pxx Pyy Pzz Pxy Pxz Pyz for "
                  "the traceless stress; volume, kT), thermal-conductivity (heat-flux "
                  "columns, volume, kT)")
                  .one_of({"none", "self-diffusion", "viscosity", "thermal-conductivity"}));
        s.add(&T::route, opt("route", OptionType::choice,
                             "green-kubo (integral of the flux correlation) or einstein "
                             "(positions only: half the slope of the mean squared "
                             "displacement)")
                             .one_of({"green-kubo", "einstein"}));
        s.add(&T::max_lag,
              opt("max_lag", OptionType::count, "Frames of the correlation and running integral")
                  .in_unit("frames")
                  .otherwise("frames / 10 when independent replicas give the errors, "
                             "frames / 50 with time blocks"));
        s.add(&T::blocks,
              opt("blocks", OptionType::count, "Time blocks for the errors, when blocks give them")
                  .otherwise("up to 50, each at least 5 times max_lag"));
        s.add(&T::window, opt("window", OptionType::interval,
                              "Take the mean running integral over this window of tau "
                              "instead of the plateau cg finds (flag user-window)")
                              .in_unit("time")
                              .otherwise("the plateau cg finds"));
        s.add(&T::prefactor,
              opt("prefactor", OptionType::number, "Multiply the integrals by this"));
        s.add(&T::flux, opt("flux", OptionType::flag,
                            "Table input: the columns are the flux (else their "
                            "finite-difference rate)"));
        s.add(&T::volume,
              opt("volume", OptionType::number, "Volume (viscosity, thermal conductivity)")
                  .above_zero()
                  .otherwise("none (viscosity and thermal conductivity need it)"));
        s.add(&T::kT,
              opt("kT", OptionType::number, "k_B T (viscosity, thermal conductivity, Yeh-Hummer)")
                  .in_unit("energy")
                  .above_zero()
                  .otherwise("none (viscosity, thermal conductivity and the Yeh-Hummer "
                             "term need it)"));
        s.add(&T::heat_flux, opt("heat_flux", OptionType::choice,
                                 "thermal-conductivity: the columns hold J*V (as LAMMPS "
                                 "compute heat/flux writes) or J")
                                 .one_of({"JV", "J"}));
        s.add(&T::yeh_hummer_eta,
              opt("yeh_hummer_eta", OptionType::number,
                  "self-diffusion: add D_inf = D + kT xi / (6 pi eta L) for this shear "
                  "viscosity eta (cubic box, xi = 2.837298; needs kT and box_length)")
                  .flag_is("--yeh-hummer")
                  .above_zero()
                  .otherwise("no finite-size term"));
        s.add(&T::box_length, opt("box_length", OptionType::number,
                                  "Edge L of the cubic box, for the Yeh-Hummer term")
                                  .in_unit("length")
                                  .above_zero()
                                  .otherwise("none"));
        s.add(&T::conditional, opt("conditional", OptionType::flag,
                                   "Also D(x; tau) conditioned on X(0) in bins of x"));
        s.add(&T::in_memory,
              opt("in_memory", OptionType::flag,
                  "self-diffusion: hold the series of every atom in memory instead of streaming "
                  "it in time blocks (the same numbers, to rounding: for comparisons)"));
        add_bin_options(s, " of D(x)");
        s.add(&T::invariants, opt("invariants", OptionType::vectors,
                                  "Gradients of invariants, one number per component "
                                  "each: checks the degeneracy D g = 0")
                                  .flag_is("--invariant"));
        return s;
    }();
    return schema;
}

/// The analysis of the mapped series: the global tensor or coefficient, then D(x).
std::vector<results::Result> transport(mapping::Series series, const TransportOptions& options,
                                       bool table);

/// The self-diffusion preset (either route) over a trajectory that comes in chunks (SeriesChunks),
/// for runs too large to hold: memory is one time block of the velocities whatever the number of
/// frames, and the result is transport()'s on the whole series, to rounding. The components
/// that move are judged on the first chunk: one that moves later throws StreamPlanChanged
/// (the series is then to be mapped whole), naming the frame.
class TransportStream {
  public:
    /// Whether a request streams: the self-diffusion preset, without D(x), from a
    /// trajectory.
    static bool applies(const TransportOptions& options, bool table);
    /// `ranks`: a parallel run, this rank mapping the frames that frames_to_read() names (the
    /// Green-Kubo route only); finish() gives the result at rank 0, nothing elsewhere.
    explicit TransportStream(const TransportOptions& options, const Ranks* ranks = nullptr);
    /// The selected frames [first, last) this rank maps, of `frames`.
    std::pair<std::size_t, std::size_t> frames_to_read(std::size_t frames);
    ~TransportStream();
    TransportStream(const TransportStream&) = delete;
    TransportStream& operator=(const TransportStream&) = delete;
    /// Before the first chunk: the number of frames that will come.
    void start(std::size_t frames) { frames_ = frames; }
    void add(const mapping::Series& chunk);
    /// `header`: the series as mapped, without its frames' values (its times kept). Throws
    /// StreamPlanChanged when fewer frames came than start() said.
    std::vector<results::Result> finish(mapping::Series header);

  private:
    TransportOptions o_;
    GreenKuboOptions go_;
    std::size_t frames_ = 0, first_frames_ = 0;
    std::size_t offset_ = 0, seen_ = 0; // this rank's first frame in the run; frames so far
    std::vector<std::size_t> keep_, frozen_;
    std::vector<double> first_; // the first frame's velocities, R x d
    std::unique_ptr<GreenKuboStream> gk_;
    const Ranks* ranks_ = nullptr;
};

} // namespace cg::estimators
