// Plots of results, drawn by gnuplot (its cairo PNG and SVG terminals): the plateau diagnosis of
// a Green-Kubo integral (running integral with sigma(tau), the chosen window, each method's
// value, the flag; the correlation on linear and log axes), Omega(x) and F(x) with error bands
// (histogram and canonical route together), drift, Kramers-Moyal coefficients, D(x) and
// conditional averages with errors, and 2-D maps for 2-D variables. Each plot's gnuplot script
// is kept next to it (PREFIX.N_KIND.gp, data inline) so that it can be edited and run again.
#pragma once

#include "results/result.hpp"

#include <functional>
#include <string>
#include <vector>

namespace cg::results {

struct PlotOptions {
    std::vector<std::string> formats{"png", "svg"};
    std::string gnuplot = "gnuplot"; ///< the program
    /// Where to write a file that is to appear at the given path (a temporary name, renamed
    /// when the whole set is done); empty: write it there directly.
    std::function<std::string(const std::string&)> stage;
};

/// Writes the plots of every result that has one; returns the files written (scripts included).
/// Throws Error when gnuplot is missing or fails (naming the script).
std::vector<std::string> plot(const std::vector<Result>& results, const std::string& prefix,
                              const PlotOptions& options = {});

/// One run's results, under the label its curves get (e.g. "MD", "model").
struct Run {
    std::string label;
    std::vector<Result> results;
};

/// The runs drawn together (the MD against its model): for each quantity that two runs or more
/// hold, one plot of every curve with its error band: F / kT (minimum 0, from a histogram or a
/// model), D(x) (Green-Kubo per bin, propagator, Kramers-Moyal, model), the autocorrelation
/// rho(t) of cg kinetics, the drift. Files PREFIX.compare-QUANTITY.*; returns them.
std::vector<std::string> plot_compare(const std::vector<Run>& runs, const std::string& prefix,
                                      const PlotOptions& options = {});

/// The leading columns of a result that are coordinates (bin centres, or tau).
std::size_t coordinate_columns(const Result& r);

} // namespace cg::results
