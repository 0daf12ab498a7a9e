#include "results/plot.hpp"

#include "core/error.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <sys/wait.h>

namespace cg::results {

namespace {

bool finite(double v) {
    return std::isfinite(v);
}

std::string quote(const std::string& s) {
    std::string out = "\"";
    for (char c : s) {
        if (c == '\n') {
            out += "\\n";
            continue;
        }
        // A backquote would run a shell command (gnuplot's substitution); escaped, it is text.
        if (c == '"' || c == '\\' || c == '`') out += '\\';
        out += c;
    }
    return out + "\"";
}

double scalar_or_nan(const Result& r, const std::string& name) {
    for (const auto& [k, v] : r.scalars)
        if (k == name) return v;
    return std::nan("");
}

bool has_error(const Result& r, const std::string& name) {
    return r.has_column(name + "_error");
}

// An inline data block of the given columns (NaN where a value is missing).
std::string datablock(const std::string& name,
                      const std::vector<const std::vector<double>*>& cols) {
    std::string s = "$" + name + " << EOD\n";
    const std::size_t n = cols.empty() ? 0 : cols.front()->size();
    for (std::size_t k = 0; k < n; ++k) {
        for (std::size_t c = 0; c < cols.size(); ++c) {
            double v = (*cols[c])[k];
            if (c) s += ' ';
            if (finite(v))
                s += fmt::format("{:.10g}", v);
            else
                s += "NaN";
        }
        s += "\n";
    }
    return s + "EOD\n";
}

// Units of a result, from the info the command added ("x_unit", "time_unit").
struct Units {
    std::string x, time;
    std::string bracket(const std::string& u) const { return u.empty() ? "" : " [" + u + "]"; }
    std::string rate() const { // of X per time
        if (x.empty() && time.empty()) return "";
        return fmt::format("{}/{}", x.empty() ? "X" : x, time.empty() ? "time" : time);
    }
    std::string diffusion() const {
        if (x.empty() && time.empty()) return "";
        return fmt::format("{}²/{}", x.empty() ? "X" : x, time.empty() ? "time" : time);
    }
};

Units units_of(const Result& r) {
    return {r.note("x_unit"), r.note("time_unit")};
}

const char* colours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd",
                         "#ff7f0e", "#8c564b", "#e377c2", "#17becf"};

// The plateau diagnosis of one diagonal element: running integral and band, window, values;
// the correlation on linear and log axes.
std::string green_kubo_body(const Result& r, const std::string& name, const Units& u,
                            std::string& data) {
    const std::string cname = name == "D" ? "C" : "C_" + name.substr(2);
    const std::string block = "gk_" + std::to_string(data.size());
    data += datablock(
        block, {&r.column("tau"), &r.column(cname), &r.column(name), &r.column(name + "_error")});
    const double v = scalar_or_nan(r, name + "_plateau"),
                 e = scalar_or_nan(r, name + "_plateau_error");
    const double a = scalar_or_nan(r, name + "_window_start"),
                 b = scalar_or_nan(r, name + "_window_end");
    const double sv = scalar_or_nan(r, name + "_spectral"),
                 se = scalar_or_nan(r, name + "_spectral_error");
    std::string flag = r.note(name + "_flag");
    std::string quantity = r.note("quantity");
    // The headline (the plateau, or under the plateau problem the short-time estimate or the
    // two-rate model) in the title.
    const double hv = finite(scalar_or_nan(r, name + "_value")) ? scalar_or_nan(r, name + "_value")
                                                                : v,
                 he = finite(scalar_or_nan(r, name + "_value"))
                          ? scalar_or_nan(r, name + "_value_error")
                          : e;
    const double mv = scalar_or_nan(r, name + "_model"),
                 me = scalar_or_nan(r, name + "_model_error");
    const double stv = scalar_or_nan(r, name + "_short_time"),
                 ste = scalar_or_nan(r, name + "_short_time_error"),
                 str = scalar_or_nan(r, name + "_short_time_rate");
    const std::string headline = r.note(name + "_headline");
    auto tag = [&](const char* kind) {
        return headline.rfind(kind, 0) == 0 ? " (the headline)" : "";
    };
    std::string title =
        finite(hv) ? fmt::format("{}: {:.5g} ± {:.2g}   flag: {}", name, hv, he, flag)
                   : fmt::format("{}: no plateau   flag: {}", name, flag.empty() ? "-" : flag);
    std::string s;
    s += fmt::format("set multiplot title {} noenhanced\n",
                     quote(title + (quantity.empty() ? "" : "\n" + quantity)));
    s += "set origin 0,0.42\nset size 1,0.52\n";
    s += fmt::format("set xlabel {}\nset ylabel {}\n", quote("τ" + u.bracket(u.time)),
                     quote("running integral" + u.bracket(u.diffusion())));
    s += "set key bottom right box opaque\n";
    if (finite(a) && finite(b))
        s += fmt::format("set object 1 rect from {},graph 0 to {},graph 1 behind "
                         "fc rgb '#dbe9f6' fs solid 1.0 noborder\n",
                         a, b);
    s += fmt::format("plot ${0} using 1:($3-$4):($3+$4) with filledcurves fc rgb '#9ecae1' "
                     "fs transparent solid 0.6 title '± σ(τ)', \\\n"
                     "     ${0} using 1:3 with lines lw 2 lc rgb '#08519c' title 'running "
                     "integral'",
                     block);
    if (finite(v))
        s += fmt::format(
            ", \\\n     {:.10g} with lines lw 2 lc rgb '#d62728' title {}", v,
            quote(fmt::format("statistical plateau {:.4g} ± {:.2g} (window shaded)", v, e)));
    if (finite(mv))
        s += fmt::format(
            ", \\\n     {:.10g} with lines lw 2 lc rgb '#9467bd' title {}", mv,
            quote(fmt::format("two-rate model {:.4g} ± {:.2g}{}", mv, me, tag("model"))));
    if (finite(stv))
        s += fmt::format(", \\\n     {:.10g} with lines lw 2 lc rgb '#ff7f0e' title {}", stv,
                         quote(fmt::format("short-time C(0+)/g {:.4g} ± {:.2g}{}", stv, ste,
                                           tag("short-time"))));
    if (finite(sv))
        s += fmt::format(", \\\n     {:.10g} with lines lw 2 dt 2 lc rgb '#2ca02c' title {}", sv,
                         quote(fmt::format("spectral {:.4g} ± {:.2g}", sv, se)));
    s += "\nunset object 1\n";
    s += "set origin 0,0\nset size 0.5,0.42\nset key top right\n";
    s += fmt::format("set ylabel {}\n", quote("C(τ)"));
    s += fmt::format("plot ${} using 1:2 with lines lw 2 lc rgb '#08519c' title 'correlation "
                     "C(τ)', 0 with lines lc rgb '#888888' notitle\n",
                     block);
    s += "set origin 0.5,0\nset size 0.5,0.42\nset logscale y\n";
    s += fmt::format("set ylabel {}\n", quote("|C(τ)|"));
    s += fmt::format("plot ${} using 1:(abs($2) > 0 ? abs($2) : NaN) with lines lw 2 lc rgb "
                     "'#08519c' title '|C(τ)| (log scale)'",
                     block);
    // The start the short-time estimate read: C(0+) e^{-g τ} over its first frames.
    if (finite(stv) && finite(str) && str > 0)
        s += fmt::format(", \\\n     (x <= {0:.10g} ? {1:.10g} * exp(-{2:.10g} * x) : NaN) with "
                         "lines lw 2 dt 2 lc rgb '#ff7f0e' title 'C(0+) exp(-gτ) (short-time)'",
                         4 / str, stv * str, str);
    s += "\n";
    s += "unset logscale y\nunset multiplot\n";
    return s;
}

// Values with error bands against a 1-D coordinate, one panel per group of columns.
std::string curves_1d(const Result& r, const std::vector<std::string>& values,
                      const std::string& ylabel, const std::string& title, const Units& u,
                      std::string& data, const std::string& block) {
    std::vector<const std::vector<double>*> cols{&r.columns.front().second};
    for (const auto& v : values) {
        cols.push_back(&r.column(v));
        cols.push_back(has_error(r, v) ? &r.column(v + "_error") : &r.column(v));
    }
    data += datablock(block, cols);
    std::string s =
        fmt::format("set title {} noenhanced\nset xlabel {}\nset ylabel {}\n", quote(title),
                    quote(r.columns.front().first + u.bracket(u.x)), quote(ylabel));
    s += "set key top right box opaque\nplot ";
    for (std::size_t k = 0; k < values.size(); ++k) {
        const int c = static_cast<int>(2 + 2 * k);
        const char* col = colours[k % 8];
        if (k) s += ", \\\n     ";
        if (has_error(r, values[k]))
            s += fmt::format("${0} using 1:(${1}-${2}):(${1}+${2}) with filledcurves fc rgb '{3}' "
                             "fs transparent solid 0.25 notitle, \\\n     ",
                             block, c, c + 1, col);
        s += fmt::format("${} using 1:{} with linespoints pt 7 ps 0.6 lw 2 lc rgb '{}' title {}",
                         block, c, col,
                         quote(values[k] + (has_error(r, values[k]) ? " ± error" : "")));
    }
    return s + "\n";
}

// A 2-D map of one column over two coordinates (bins on a regular grid).
std::string map_2d(const Result& r, const std::string& value, const Units& u, std::string& data,
                   const std::string& block) {
    data += datablock(block, {&r.columns[0].second, &r.columns[1].second, &r.column(value)});
    std::string s = fmt::format("set title {} noenhanced\nset xlabel {}\nset ylabel {}\n",
                                quote(value), quote(r.columns[0].first + u.bracket(u.x)),
                                quote(r.columns[1].first + u.bracket(u.x)));
    s += "set view map\nset palette rgbformulae 33,13,10\nunset key\n";
    return s + fmt::format("plot ${} using 1:2:3 with image title {}\n", block, quote(value));
}

struct Plot {
    std::string name, data, body;
    int width = 1000, height = 700;
};

// Kramers-Moyal, what the extrapolation did: each D column against the lag for a few bins
// (at most six, spread over the filled ones), the naive values with their errors at the lags
// and the lag-0 value with its error at 0, joined by a dashed line.
template <class Name>
Plot km_lags(const Result& r, const std::vector<std::string>& values, const Units& u,
             const Name& name) {
    Plot p{name("kramers-moyal-lags"), "", ""};
    const double dt = scalar_or_nan(r, "dt");
    const auto& x = r.columns.front().second;
    std::string column; // the first D2 column
    for (const auto& v : values)
        if (v.rfind("D2_", 0) == 0) {
            column = v;
            break;
        }
    if (column.empty() || !finite(dt)) return p;
    std::vector<std::size_t> lags;
    const std::string prefix = column + "_lag";
    for (const auto& [n, c] : r.columns)
        if (n.rfind(prefix, 0) == 0 && n.find("_error") == std::string::npos)
            lags.push_back(std::stoul(n.substr(prefix.size())));
    if (lags.size() < 2) return p;
    std::vector<std::size_t> filled;
    for (std::size_t b = 0; b < x.size(); ++b)
        if (finite(r.column(column)[b])) filled.push_back(b);
    if (filled.empty()) return p;
    const std::size_t shown = std::min<std::size_t>(6, filled.size());
    const auto& flags = r.label("flag");
    std::string data = "$lags << EOD\n", plot;
    for (std::size_t k = 0; k < shown; ++k) {
        const std::size_t b =
            filled[(k * (filled.size() - 1)) / std::max<std::size_t>(shown - 1, 1)];
        data += fmt::format("# x = {:.6g}\n0 {:.10g} {:.10g}\n", x[b], r.column(column)[b],
                            r.column(column + "_error")[b]);
        for (std::size_t l : lags) {
            const std::string c = fmt::format("{}{}", prefix, l);
            data += fmt::format("{:.10g} {:.10g} {:.10g}\n", static_cast<double>(l) * dt,
                                r.column(c)[b], r.column(c + "_error")[b]);
        }
        data += "\n\n";
        const char* col = colours[k % 8];
        if (k) plot += ", \\\n     ";
        plot += fmt::format(
            "$lags index {0} using 1:2:3 with yerrorbars pt 7 ps 0.7 lc rgb '{1}' "
            "title {2}, \\\n     $lags index {0} using 1:2 with lines dt 2 lc rgb "
            "'{1}' notitle",
            k, col, quote(fmt::format("x = {:.3g} ({})", x[b], b < flags.size() ? flags[b] : "")));
    }
    p.data = data + "EOD\n";
    p.body =
        fmt::format("set title {} noenhanced\nset xlabel {}\nset ylabel {}\nset key "
                    "outside right box\nplot ",
                    quote(column + " against the lag: naive values at the lags, the "
                                   "extrapolation to lag 0 at 0"),
                    quote("lag" + u.bracket(u.time)), quote(column + u.bracket(u.diffusion())));
    p.body += plot + "\n";
    return p;
}

std::vector<Plot> plots_of(const std::vector<Result>& results, std::size_t index,
                           const std::string& prefix) {
    const Result& r = results[index];
    const Units u = units_of(r);
    const std::size_t ncoord = coordinate_columns(r);
    std::vector<Plot> out;
    auto name = [&](const std::string& what) {
        return fmt::format("{}.{}_{}", prefix, index, what);
    };
    if (r.kind == "green-kubo") {
        for (const auto& [col, v] : r.columns) {
            // The diagonal elements are the ones with a spectral estimate.
            bool diag = false;
            for (const auto& [k, x] : r.scalars)
                diag |= k == col + "_spectral";
            if (!diag || !r.has_column(col + "_error")) continue;
            std::string tag = col == "D" ? "" : "-" + col.substr(2);
            for (auto& ch : tag)
                if (ch == '[' || ch == ']' || ch == '/' || ch == ' ') ch = '_';
            Plot p{name("green-kubo" + tag), "", "", 1000, 800};
            p.body = green_kubo_body(r, col, u, p.data);
            out.push_back(std::move(p));
        }
        return out;
    }
    if (r.kind == "green-kubo-conditional-running") {
        Plot p{name(r.kind), "", ""};
        std::vector<std::string> curves;
        for (const auto& [col, v] : r.columns)
            if (col.find("@bin") != std::string::npos && col.find("_error") == std::string::npos)
                curves.push_back(col);
        if (curves.empty()) return out;
        std::vector<const std::vector<double>*> cols{&r.column("tau")};
        for (const auto& c : curves)
            cols.push_back(&r.column(c));
        p.data = datablock("run", cols);
        p.body = fmt::format("set title {} noenhanced\nset xlabel {}\nset ylabel {}\n"
                             "set key outside right\nplot ",
                             quote("running integrals D(x; τ), one per bin of x"),
                             quote("τ" + u.bracket(u.time)),
                             quote("D(x; τ)" + u.bracket(u.diffusion())));
        for (std::size_t k = 0; k < curves.size(); ++k)
            p.body += fmt::format("{}$run using 1:{} with lines lw 1.5 title {}",
                                  k ? ", \\\n     " : "", k + 2, quote(curves[k]));
        p.body += "\n";
        out.push_back(std::move(p));
        return out;
    }
    if (ncoord == 0 || r.rows() == 0) return out;
    if (ncoord == 2 &&
        (r.kind == "histogram" || r.kind == "drift" || r.kind == "conditional-average")) {
        Plot p{name(r.kind + "-map"), "", "", 1000, 450};
        // The first value and its error, side by side.
        std::vector<std::string> values;
        for (std::size_t c = ncoord; c < r.columns.size() && values.empty(); ++c) {
            const auto& n = r.columns[c].first;
            if (r.has_column(n + "_error")) values = {n, n + "_error"};
        }
        if (values.empty()) return out;
        p.body = fmt::format("set multiplot layout 1,{}\n", values.size());
        for (std::size_t k = 0; k < values.size(); ++k)
            p.body += map_2d(r, values[k], u, p.data, "map" + std::to_string(k));
        p.body += "unset multiplot\n";
        out.push_back(std::move(p));
        return out;
    }
    if (ncoord != 1) return out;
    if (r.kind == "histogram") {
        // Omega(x), with the canonical route of the same results drawn over it, and F(x).
        Plot p{name("omega"), "", "", 1000, 800};
        const Result* can = nullptr;
        for (const auto& o : results)
            if (o.kind == "canonical" && o.variable == r.variable && o.rows() > 0) can = &o;
        p.body = "set multiplot layout 2,1\n";
        p.body += curves_1d(r, {"density"}, "Ω(x)" + (u.x.empty() ? "" : " [1/" + u.x + "]"),
                            "Ω(x): histogram" + std::string(can ? " and canonical route" : ""), u,
                            p.data, "hist");
        if (can && finite(scalar_or_nan(*can, "offset_to_histogram"))) {
            const double off = scalar_or_nan(*can, "offset_to_histogram");
            p.data +=
                datablock("can", {&can->columns.front().second, &can->column("ln_omega_prefactor"),
                                  &can->column("ln_omega_prefactor_error")});
            p.body.pop_back(); // continue the plot command
            p.body +=
                fmt::format(", \\\n     $can using 1:(exp($2-{0:.10g}-$3)):(exp($2-{0:.10g}+$3)) "
                            "with filledcurves fc rgb '#d62728' fs transparent solid 0.2 "
                            "notitle, \\\n     $can using 1:(exp($2-{0:.10g})) with lines lw 2 "
                            "lc rgb '#d62728' title 'canonical route ± error'\n",
                            off);
        }
        if (r.has_column("free_energy")) {
            p.body += curves_1d(r, {"free_energy"}, "F(x) = -kT ln Ω(x)", "free energy", u, p.data,
                                "free");
        } else {
            // -ln Omega in units of kT, from the density.
            p.body +=
                fmt::format("set title 'F(x) / kT = -ln Ω(x) (+ const)'\nset ylabel 'F / kT'\n"
                            "plot $hist using 1:(-log($2)):(-log($2+$3)):($2>$3 ? -log($2-$3) "
                            ": NaN) with yerrorbars pt 7 ps 0.6 lc rgb '#1f77b4' title "
                            "'histogram'");
            if (can && finite(scalar_or_nan(*can, "offset_to_histogram")))
                p.body +=
                    fmt::format(", \\\n     $can using 1:(-$2+{:.10g}) with lines lw 2 lc rgb "
                                "'#d62728' title 'canonical route'",
                                scalar_or_nan(*can, "offset_to_histogram"));
            p.body += "\n";
        }
        p.body += "unset multiplot\n";
        out.push_back(std::move(p));
        return out;
    }
    if (r.kind == "canonical") {
        // Drawn with its histogram when there is one.
        for (const auto& o : results)
            if (o.kind == "histogram" && o.variable == r.variable) return out;
        Plot p{name("canonical"), "", ""};
        p.body = curves_1d(r, {"ln_omega", "ln_omega_prefactor"}, "ln Ω(x) (+ const)",
                           "canonical route", u, p.data, "can");
        out.push_back(std::move(p));
        return out;
    }
    // The model: F and D on their own axes.
    if (r.kind == "fokker-planck-model" && ncoord == 1) {
        Plot f{name("fokker-planck-model-F"), "", ""};
        f.body = curves_1d(r, {"F"}, "F / kT", "the model's F(x) = -ln Omega(x) (smoothed)", u,
                           f.data, "mf");
        out.push_back(std::move(f));
        Plot d{name("fokker-planck-model-D"), "", ""};
        d.body = curves_1d(r, {"D"}, "D(x)" + u.bracket(u.diffusion()),
                           "the model's D(x) (smoothed)", u, d.data, "md");
        out.push_back(std::move(d));
        return out;
    }
    // The propagator: the boundaries whose flag says there is no value are left out of the plot
    // (one undetermined boundary would set the scale).
    if (r.kind == "propagator" && r.has_column("D")) {
        Result shown = r;
        const auto& flags = r.label("flag");
        for (std::size_t b = 0; b < shown.rows() && b < flags.size(); ++b)
            if (flags[b] != "ok" && flags[b] != "lag-dependent" && flags[b] != "grid-edge")
                shown.column("D")[b] = shown.column("D_error")[b] =
                    std::numeric_limits<double>::quiet_NaN();
        Plot p{name(r.kind), "", ""};
        p.body =
            curves_1d(shown, {"D"}, "D(x)" + u.bracket(u.diffusion()),
                      fmt::format("D(x) on the bin boundaries: propagator (Hummer 2005), "
                                  "longest lag; D_uniform = {:.4g} +- {:.2g} ({})",
                                  scalar_or_nan(r, "D_uniform"),
                                  scalar_or_nan(r, "D_uniform_error"), r.note("D_uniform_flag")),
                      u, p.data, "prop");
        out.push_back(std::move(p));
        return out;
    }
    if (r.kind == "kinetics") {
        Plot p{name(r.kind), "", ""};
        const double tau = scalar_or_nan(r, "tau");
        p.body = curves_1d(
            r, {"rho"}, "ρ(t) = C(t) / C(0)",
            (finite(tau) ? fmt::format("autocorrelation of X: tau = {:.4g} ± {:.2g} over the "
                                       "window {:.4g} ({})",
                                       tau, scalar_or_nan(r, "tau_error"),
                                       scalar_or_nan(r, "window"), r.note("tau_flag"))
                         : "autocorrelation of X: no tau (" + r.note("tau_flag") + ")"),
            Units{u.time, u.time}, p.data, "kin"); // its coordinate is the lag, a time
        out.push_back(std::move(p));
        return out;
    }
    if (r.kind == "modes") {
        // One plot per wavenumber: the normalised autocorrelations of its three fields.
        for (const auto& [key, k] : r.scalars) {
            if (key.rfind("k_", 0) != 0) continue;
            const std::string n = key.substr(2);
            Plot p{name(r.kind) + "-k" + n, "", ""};
            p.body = curves_1d(
                r, {"transverse_" + n, "longitudinal_" + n, "density_" + n}, "C(t) / C(0)",
                fmt::format("modes at k = {:.4g}: nu = {:.4g} ± {:.2g} ({}), sound speed {:.4g} ± "
                            "{:.2g} ({})",
                            k, scalar_or_nan(r, "nu_" + n), scalar_or_nan(r, "nu_" + n + "_error"),
                            r.note("nu_flag_" + n), scalar_or_nan(r, "sound_speed_" + n),
                            scalar_or_nan(r, "sound_speed_" + n + "_error"),
                            r.note("sound_flag_" + n)),
                Units{u.time, u.time}, p.data, "modes" + n);
            out.push_back(std::move(p));
        }
        return out;
    }
    // Everything else: each value column with an _error partner, the lagged KM columns left out.
    std::vector<std::string> values;
    for (std::size_t c = ncoord; c < r.columns.size(); ++c) {
        const auto& n = r.columns[c].first;
        if (n.find("_lag") != std::string::npos) continue;
        // D(x): the plateau and the headline (the short-time estimate or the model, where used,
        // is the headline).
        auto ends = [&](const std::string& tail) {
            return n.size() > tail.size() &&
                   n.compare(n.size() - tail.size(), tail.size(), tail) == 0;
        };
        if (ends("_model") || ends("_short_time")) continue;
        if (r.has_column(n + "_error")) values.push_back(n);
    }
    if (values.empty()) return out;
    std::string ylabel = r.kind == "drift"                    ? "drift v(x)" + u.bracket(u.rate())
                         : r.kind == "green-kubo-conditional" ? "D(x)" + u.bracket(u.diffusion())
                         : r.kind == "propagator"             ? "D(x)" + u.bracket(u.diffusion())
                         : r.kind == "kramers-moyal"          ? "D1(x), D2(x)"
                                                              : "<A>(x)";
    std::string title = r.kind == "drift"                    ? "drift (the mean of Ẋ in each bin)"
                        : r.kind == "green-kubo-conditional" ? "D(x): Green-Kubo plateau per bin"
                        : r.kind == "propagator"
                            ? "D(x) on the bin boundaries: propagator (Hummer 2005), longest lag"
                        : r.kind == "kramers-moyal"
                            ? "Kramers-Moyal coefficients (lag-0 extrapolated)"
                            : r.kind;
    if (r.kind == "drift" && !r.note("zero_drift_check").empty())
        title += "\nzero-drift check: " + r.note("zero_drift_check");
    Plot p{name(r.kind), "", ""};
    std::vector<std::string> d1, d2;
    for (const auto& v : values)
        (v.rfind("D1_", 0) == 0 ? d1 : d2).push_back(v);
    if (r.kind == "kramers-moyal" && ncoord == 1 && !d1.empty() && !d2.empty()) {
        // D1 and D2 differ in scale and unit: one panel each.
        p.body = "set multiplot layout 2,1\n" +
                 curves_1d(r, d1, "D1(x)" + u.bracket(u.rate()),
                           "Kramers-Moyal drift D1 (lag-0 extrapolated)", u, p.data, "val1") +
                 curves_1d(r, d2, "D2(x)" + u.bracket(u.diffusion()),
                           "Kramers-Moyal diffusion D2 (lag-0 extrapolated)", u, p.data, "val2") +
                 "unset multiplot\n";
    } else {
        p.body = curves_1d(r, values, ylabel, title, u, p.data, "val");
    }
    out.push_back(std::move(p));
    if (r.kind == "kramers-moyal" && ncoord == 1) {
        if (auto lags = km_lags(r, values, u, name); !lags.body.empty())
            out.push_back(std::move(lags));
    }
    return out;
}

void run_gnuplot(const std::string& gnuplot, const std::string& script) {
    const std::string log = script + ".log";
    // The shell sees the paths in single quotes: nothing in them ($, backquotes) is expanded.
    auto shell_quote = [](const std::string& t) {
        std::string out = "'";
        for (char c : t)
            out += c == '\'' ? std::string("'\\''") : std::string(1, c);
        return out + "'";
    };
    const std::string cmd =
        fmt::format("{} {} > {} 2>&1", gnuplot, shell_quote(script), shell_quote(log));
    const int status = std::system(cmd.c_str());
    if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        std::ifstream in(log);
        std::string text((std::istreambuf_iterator<char>(in)), {});
        if (WIFEXITED(status) && WEXITSTATUS(status) == 127)
            throw Error(fmt::format("plots need gnuplot (Debian: apt install gnuplot-nox; "
                                    "scripts/setup.sh installs it); the script is {}",
                                    script));
        throw Error(fmt::format("gnuplot failed on {}: {}", script,
                                text.substr(0, std::min<std::size_t>(text.size(), 600))));
    }
    std::remove(log.c_str());
}

} // namespace

std::size_t coordinate_columns(const Result& r) {
    if (r.kind == "green-kubo" || r.kind == "green-kubo-conditional-running") return 1;
    std::size_t k = 0;
    for (; k < r.columns.size(); ++k) {
        const auto& n = r.columns[k].first;
        if (n == "count" || n == "origins" || n.rfind("lambda", 0) == 0) break;
        if (k + 1 < r.columns.size() && r.columns[k + 1].first == n + "_error") break;
    }
    return k;
}

namespace {

// Writes one plot: its script (kept, data inline) and the images gnuplot draws from it.
void write_plot(const Plot& p, const std::string& what, const PlotOptions& options,
                std::vector<std::string>& files) {
    auto where = [&](const std::string& f) { return options.stage ? options.stage(f) : f; };
    const std::string script = p.name + ".gp";
    // The script kept names the final images; the one gnuplot runs names where they are
    // written (the temporary names when staged), and is removed after.
    std::string kept = fmt::format("# cg plot: {}\n# run again with: gnuplot {}\nset encoding "
                                   "utf8\nset termoption noenhanced\nset grid lc rgb "
                                   "'#dddddd'\n{}",
                                   what, script, p.data);
    std::string run = kept;
    for (const auto& f : options.formats) {
        const std::string out = p.name + "." + f;
        std::string terminal;
        if (f == "png")
            terminal = fmt::format("set terminal pngcairo size {},{} font ',11' noenhanced\n",
                                   p.width, p.height);
        else if (f == "svg")
            terminal = fmt::format("set terminal svg size {},{} dynamic font ',11' noenhanced\n",
                                   p.width, p.height);
        else
            throw InputError("plot format " + f + ": use png or svg");
        kept += terminal + "set output " + quote(out) + "\n" + p.body + "unset output\n";
        run += terminal + "set output " + quote(where(out)) + "\n" + p.body + "unset output\n";
        files.push_back(out);
    }
    const std::string kept_path = where(script);
    const std::string run_path = options.stage ? kept_path + ".run" : kept_path;
    auto write = [](const std::string& path, const std::string& text) {
        std::ofstream gp(path);
        gp << text;
        gp.close();
        if (!gp) throw FileError(path, "cannot write the plot script (is the disk full?)");
    };
    write(kept_path, kept);
    if (run_path != kept_path) write(run_path, run);
    try {
        run_gnuplot(options.gnuplot, run_path);
    } catch (...) {
        if (run_path != kept_path) {
            std::remove(run_path.c_str());
            std::remove((run_path + ".log").c_str());
        }
        throw;
    }
    if (run_path != kept_path) std::remove(run_path.c_str());
    files.push_back(script);
}

// One curve of a comparison: a quantity of one result over its coordinate, with errors.
struct Curve {
    std::string label;
    std::vector<double> x, y, e;
};

// The quantities of a 1-D result that runs are compared by: F / kT (minimum 0), D(x), rho(t),
// the drift. Rows without a value are left out.
std::vector<std::pair<std::string, Curve>> quantities(const Result& r) {
    std::vector<std::pair<std::string, Curve>> out;
    if (r.rows() == 0 || r.kind == "green-kubo" || coordinate_columns(r) != 1) return out;
    const auto& x = r.columns.front().second;
    // flag_column: judge each row as cg model does (results::row_use); empty: take them all.
    auto take = [&](const std::string& quantity, const std::string& col, bool log_density,
                    const std::string& flag_column = {}) {
        if (!r.has_column(col)) return;
        Curve c;
        const auto& v = r.column(col);
        const auto* err = has_error(r, col) ? &r.column(col + "_error") : nullptr;
        for (std::size_t k = 0; k < v.size(); ++k) {
            double y = v[k], e = err ? (*err)[k] : 0.0;
            if (!flag_column.empty() && row_use(r, col, flag_column, k) != RowUse::usable) continue;
            if (log_density) {
                if (!(y > 0)) continue;
                e = e / y, y = -std::log(y);
            }
            if (!finite(y)) continue;
            c.x.push_back(x[k]), c.y.push_back(y), c.e.push_back(finite(e) ? e : 0.0);
        }
        if (c.x.empty()) return;
        if (quantity == "F") {
            const double m = *std::min_element(c.y.begin(), c.y.end());
            for (auto& y : c.y)
                y -= m;
        }
        out.emplace_back(quantity, std::move(c));
    };
    if (r.kind == "histogram") take("F", "density", true);
    if (r.kind == "fokker-planck-model") take("F", "F", false), take("D", "D", false);
    if (r.kind == "green-kubo-conditional")
        take("D", r.has_column("D_value") ? "D_value" : "D", false, "D_flag");
    if (r.kind == "propagator") take("D", "D", false, "flag");
    if (r.kind == "kramers-moyal") take("D", r.has_column("D2_xx") ? "D2_xx" : "D2", false, "flag");
    if (r.kind == "kinetics") take("rho", "rho", false);
    if (r.kind == "drift" && r.columns.size() > 1) take("drift", r.columns[1].first, false);
    if (r.kind == "modes")
        // Keyed by k itself, so that runs in other boxes meet at the same k.
        for (const auto& [key, k] : r.scalars)
            if (key.rfind("k_", 0) == 0) {
                const std::string n = key.substr(2);
                take(fmt::format("transverse-k{:.3g}", k), "transverse_" + n, false);
                take(fmt::format("longitudinal-k{:.3g}", k), "longitudinal_" + n, false);
            }
    for (auto& [q, c] : out) {
        c.label = r.kind;
        if (r.kind == "modes" && q.rfind("transverse", 0) == 0)
            for (const auto& [key, k] : r.scalars)
                if (key.rfind("k_", 0) == 0 && fmt::format("transverse-k{:.3g}", k) == q)
                    c.label += fmt::format(" (nu = {:.4g} ± {:.2g})",
                                           scalar_or_nan(r, "nu_" + key.substr(2)),
                                           scalar_or_nan(r, "nu_" + key.substr(2) + "_error"));
        if (r.kind == "kinetics" && finite(scalar_or_nan(r, "tau")))
            c.label += fmt::format(" (tau = {:.4g} ± {:.2g})", scalar_or_nan(r, "tau"),
                                   scalar_or_nan(r, "tau_error"));
    }
    return out;
}

} // namespace

std::vector<std::string> plot(const std::vector<Result>& results, const std::string& prefix,
                              const PlotOptions& options) {
    std::vector<std::string> files;
    for (std::size_t i = 0; i < results.size(); ++i)
        for (auto& p : plots_of(results, i, prefix))
            write_plot(p, results[i].kind + " of " + results[i].variable, options, files);
    return files;
}

std::vector<std::string> plot_compare(const std::vector<Run>& runs, const std::string& prefix,
                                      const PlotOptions& options) {
    // Every quantity with curves from at least two runs gets a plot.
    std::vector<std::string> order;
    std::vector<std::vector<Curve>> curves;
    std::vector<std::set<std::size_t>> from;
    std::string xname, x_unit, time_unit;
    for (std::size_t k = 0; k < runs.size(); ++k)
        for (const auto& r : runs[k].results)
            for (auto& [q, c] : quantities(r)) {
                auto it = std::find(order.begin(), order.end(), q);
                if (it == order.end()) {
                    order.push_back(q);
                    curves.emplace_back();
                    from.emplace_back();
                    it = order.end() - 1;
                }
                const std::size_t i = static_cast<std::size_t>(it - order.begin());
                c.label = runs[k].label + ": " + c.label;
                curves[i].push_back(std::move(c));
                from[i].insert(k);
                if (q != "rho" && r.kind != "modes" && xname.empty())
                    xname = r.columns.front().first;
                if (x_unit.empty()) x_unit = r.note("x_unit");
                if (time_unit.empty()) time_unit = r.note("time_unit");
            }
    const Units u{x_unit, time_unit};
    std::vector<std::string> files;
    for (std::size_t i = 0; i < order.size(); ++i) {
        if (from[i].size() < 2) continue;
        const std::string& q = order[i];
        Plot p{fmt::format("{}.compare-{}", prefix, q), "", ""};
        const bool mode = q.rfind("transverse-", 0) == 0 || q.rfind("longitudinal-", 0) == 0;
        const std::string xlabel = q == "rho" || mode
                                       ? "lag t" + u.bracket(u.time)
                                       : (xname.empty() ? "x" : xname) + u.bracket(u.x);
        const std::string ylabel = q == "F"             ? "F / kT (minimum 0)"
                                   : q == "D"           ? "D(x)" + u.bracket(u.diffusion())
                                   : q == "rho" || mode ? "ρ(t) = C(t) / C(0)"
                                                        : "drift v(x)" + u.bracket(u.rate());
        const std::string title = q == "F"   ? "F(x) = -ln Ω(x): the runs compared"
                                  : q == "D" ? "D(x): the runs compared"
                                  : mode     ? "the " + q.substr(0, q.find('-')) +
                                               " current at k = " + q.substr(q.find('-') + 2) +
                                               ": the runs compared"
                                  : q == "rho" ? "the autocorrelation of X: the runs compared"
                                               : "the drift: the runs compared";
        p.body = fmt::format("set title {} noenhanced\nset xlabel {}\nset ylabel {}\nset key "
                             "top right box opaque\nplot ",
                             quote(title), quote(xlabel), quote(ylabel));
        for (std::size_t k = 0; k < curves[i].size(); ++k) {
            const auto& c = curves[i][k];
            const std::string block = fmt::format("c{}", k);
            p.data += datablock(block, {&c.x, &c.y, &c.e});
            const char* col = colours[k % 8];
            if (k) p.body += ", \\\n     ";
            p.body += fmt::format("${0} using 1:($2-$3):($2+$3) with filledcurves fc rgb '{1}' fs "
                                  "transparent solid 0.2 notitle, \\\n     ${0} using 1:2 with "
                                  "{2} lw 2 lc rgb '{1}' title {3}",
                                  block, col, c.x.size() > 60 ? "lines" : "linespoints pt 7 ps 0.6",
                                  quote(c.label + " ± error"));
        }
        p.body += "\n";
        write_plot(p, q + " compared across " + std::to_string(runs.size()) + " runs", options,
                   files);
    }
    return files;
}

} // namespace cg::results
