#include "mapping/variables.hpp"

#include "io/text_parse.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <set>

#include <sys/mman.h>

namespace cg::mapping {

namespace {

// dt from the frame times when they are evenly spaced to their stored precision; otherwise the
// reason, which time_step() turns into an error for the estimators that need a dt.
// The frame's time: step x --timestep when the user gave one and the frame has a step (it then
// replaces a stored time, with one warning if the two disagree), else the stored time, else NaN.
double frame_time(const Frame& f, const io::Reader& reader, std::size_t index, bool& warned) {
    const auto& dt = reader.options().timestep;
    if (dt && f.step >= 0) {
        const double t = static_cast<double>(f.step) * *dt;
        if (f.time && !warned &&
            std::abs(*f.time - t) > 1e-6 * std::max(std::abs(t), *dt) + 1e-7 * std::abs(t)) {
            warned = true;
            if (reader.options().warn)
                reader.options().warn(fmt::format(
                    "{}: --timestep {:g}: times are step x {:g}, in place of the stored times "
                    "(frame {} step {}: stored t = {:.7g}, step x dt = {:.7g})",
                    reader.path(), *dt, *dt, index, f.step, *f.time, t));
        }
        return t;
    }
    return f.time ? *f.time : std::numeric_limits<double>::quiet_NaN();
}

void set_spacing(Series& s, const WarningHandler& warn, const std::string& row = "frame") {
    if (s.time.size() != s.frames ||
        std::any_of(s.time.begin(), s.time.end(), [](double t) { return std::isnan(t); }))
        s.time.clear();
    auto sp = time_spacing(s.time, row);
    s.dt = sp.dt;
    s.time_problem = sp.problem;
    if (!sp.problem.empty() && warn)
        warn(sp.problem + ": the time correlations (gk, km, kinetics) refuse this series");
}

// Frames without times are spaced by their steps: where those are uneven (frames left out, parts
// of a run with a gap), the series has a time problem as uneven times would give it, and the
// time-correlation estimators refuse it rather than take frames for equal times. The steps stay
// in the series (a rank's part under mpirun is judged again when the parts are joined).
// `index`: each frame's in the trajectory (for the message: the file that holds it, and its
// frame there).
void check_steps(Series& s, std::vector<std::int64_t> steps, const std::vector<std::size_t>& index,
                 io::Reader& reader, const WarningHandler& warn) {
    if (!s.time.empty() || steps.size() != s.frames) return;
    s.steps = std::move(steps);
    s.step_index = index;
    if (!s.time_problem.empty()) return;
    if (const auto k = uneven_step(s.steps)) {
        const auto [file, local] = reader.locate(s.step_index[*k]);
        s.time_problem = fmt::format(
            "the frames have no times and their steps are unevenly spaced: {} frame {} (step {}) "
            "comes {} steps after the frame before, the frames before it {} apart",
            file, local, s.steps[*k], s.steps[*k] - s.steps[*k - 1], s.steps[1] - s.steps[0]);
        if (warn)
            warn(s.time_problem + ": the time correlations (gk, km, kinetics) refuse this series");
    }
}

using Vec3 = std::array<double, 3>;

// d in the cell whose rows are a, b, c (lower triangular) with each periodic fractional
// coordinate s reduced by `reduce` (round: the minimum image; floor: into [0, 1)).
template <class Reduce> Vec3 reduced_in_cell(Vec3 d, const Box& box, Reduce reduce) {
    const auto& m = box.matrix;
    // Fractional coordinates by back substitution: d = s_a a + s_b b + s_c c.
    double sc = m[8] != 0 ? d[2] / m[8] : 0;
    double sb = m[4] != 0 ? (d[1] - sc * m[7]) / m[4] : 0;
    double sa = m[0] != 0 ? (d[0] - sb * m[3] - sc * m[6]) / m[0] : 0;
    double s[3] = {sa, sb, sc};
    for (int k = 0; k < 3; ++k)
        if (box.periodic[static_cast<std::size_t>(k)]) s[k] -= reduce(s[k]);
    return {s[0] * m[0] + s[1] * m[3] + s[2] * m[6], s[1] * m[4] + s[2] * m[7], s[2] * m[8]};
}

// Minimum image of a displacement.
Vec3 minimum_image(Vec3 d, const Box& box) {
    return reduced_in_cell(d, box, [](double x) { return std::round(x); });
}

// r folded into the cell [origin, origin + a + b + c) along its periodic directions.
Vec3 into_box(Vec3 r, const Box& box) {
    const Vec3 o = box.origin;
    const Vec3 d = reduced_in_cell({r[0] - o[0], r[1] - o[1], r[2] - o[2]}, box,
                                   [](double x) { return std::floor(x); });
    return {o[0] + d[0], o[1] + d[1], o[2] + d[2]};
}

std::vector<int> parse_components(const std::string& c) {
    std::vector<int> out;
    for (char ch : c) {
        int a = ch == 'x' ? 0 : ch == 'y' ? 1 : ch == 'z' ? 2 : -1;
        if (a < 0 || std::find(out.begin(), out.end(), a) != out.end())
            throw InputError(
                fmt::format("components '{}': use x, y and z, each at most once (e.g. xyz)", c));
        out.push_back(a);
    }
    if (out.empty()) throw InputError("no components given (x, y, z)");
    return out;
}

// Integers and ranges "1-10 42" -> set.
std::set<std::int64_t> parse_ids(std::string_view text, const std::string& selection) {
    std::set<std::int64_t> ids;
    const char* p = text.data();
    const char* e = p + text.size();
    for (auto tok = io::next_token(p, e); !tok.empty(); tok = io::next_token(p, e)) {
        auto dash = tok.find('-', 1);
        std::int64_t a = 0, b = 0;
        bool ok = dash == std::string_view::npos ? io::parse_number(tok, a) && (b = a, true)
                                                 : io::parse_number(tok.substr(0, dash), a) &&
                                                       io::parse_number(tok.substr(dash + 1), b);
        if (!ok || b < a)
            throw InputError(fmt::format("selection '{}': '{}' is not a number or range", selection,
                                         std::string(tok)));
        if (b - a > 100000000)
            throw InputError(fmt::format("selection '{}': range too large", selection));
        for (std::int64_t v = a; v <= b; ++v)
            ids.insert(v);
    }
    return ids;
}

// Unwraps positions frame to frame (image flags, stored-unwrapped, continuity) and returns the
// Cartesian position of atom i.
class Unwrapper {
  public:
    Unwrapper(std::string mode, std::vector<std::size_t> atoms)
        : mode_(std::move(mode)), atoms_(std::move(atoms)) {}

    // Updates the unwrapped positions of the tracked atoms from frame f.
    void update(const Frame& f) {
        if (used_.empty()) {
            // With no periodic direction (no box, or an H5MD box of boundary none) there is
            // nothing to unwrap: the positions as stored.
            const bool periodic =
                f.box && (f.box->periodic[0] || f.box->periodic[1] || f.box->periodic[2]);
            if (mode_ == "auto")
                mode_ = f.has_images() ? "images"
                        : !periodic    ? "open"
                        : !f.wrapped   ? "stored"
                                       : "continuity";
            if (mode_ == "images" && !f.has_images()) {
                if (!f.wrapped)
                    mode_ = "stored";
                else
                    throw InputError(
                        "unwrap by image flags, but the trajectory has none (use continuity)");
            }
            used_ = mode_;
            how_ = mode_ == "images"       ? How::images
                   : mode_ == "continuity" ? How::continuity
                                           : How::as_stored;
        }
        current_.resize(atoms_.size());
        const bool images = how_ == How::images && f.box;
        const bool follow = how_ == How::continuity && f.box && have_previous_;
        if (how_ == How::continuity) previous_wrapped_.resize(atoms_.size());
        for (std::size_t k = 0; k < atoms_.size(); ++k) {
            std::size_t i = atoms_[k];
            Vec3 r{f.positions[3 * i], f.positions[3 * i + 1], f.positions[3 * i + 2]};
            if (images) {
                const auto& m = f.box->matrix;
                const auto* im = &f.images[3 * i];
                for (std::size_t a = 0; a < 3; ++a)
                    r[a] += im[0] * m[a] + im[1] * m[3 + a] + im[2] * m[6 + a];
            } else if (follow) {
                Vec3 d{r[0] - previous_wrapped_[k][0], r[1] - previous_wrapped_[k][1],
                       r[2] - previous_wrapped_[k][2]};
                d = minimum_image(d, *f.box);
                const Vec3& u = current_[k];
                previous_wrapped_[k] = r;
                current_[k] = {u[0] + d[0], u[1] + d[1], u[2] + d[2]};
                continue;
            }
            if (how_ == How::continuity) previous_wrapped_[k] = r;
            current_[k] = r;
        }
        have_previous_ = true;
    }
    const Vec3& position(std::size_t k) const { return current_[k]; }
    const std::string& used() const { return used_; }

  private:
    enum class How { as_stored, images, continuity };
    std::string mode_, used_;
    How how_ = How::as_stored;
    std::vector<std::size_t> atoms_;
    std::vector<Vec3> current_, previous_wrapped_;
    bool have_previous_ = false;
};

// Asks for transparent huge pages on a large reserved vector: filling a few hundred MB of 4 kB
// pages costs more in page faults than the mapping that fills them.
void advise_huge_pages(std::vector<double>& v) {
#ifdef MADV_HUGEPAGE
    const std::size_t huge = std::size_t{2} << 20;
    auto begin = reinterpret_cast<std::uintptr_t>(v.data());
    auto end = begin + v.capacity() * sizeof(double);
    begin = (begin + huge - 1) / huge * huge;
    if (end > begin + huge)
        madvise(reinterpret_cast<void*>(begin), (end - begin) / huge * huge, MADV_HUGEPAGE);
#else
    (void)v;
#endif
}

std::string describe_unwrap(const std::string& used) {
    if (used == "images") return "image flags";
    if (used == "stored") return "none (the file stores unwrapped coordinates)";
    if (used == "open") return "none (no periodic direction)";
    if (used == "continuity") return "continuity (minimum image between consecutive frames)";
    return "none (positions as stored)";
}

} // namespace

void judge_spacing(Series& s, io::Reader& reader, const WarningHandler& warn) {
    set_spacing(s, warn);
    if (!s.time.empty() || s.steps.size() != s.frames || s.step_index.size() != s.frames) return;
    check_steps(s, s.steps, s.step_index, reader, warn);
}

Selection parse_selection(const std::string& text) {
    std::string_view s = io::trim(text);
    Selection out;
    out.text = text;
    auto word = [&](std::string_view w) {
        return s.substr(0, w.size()) == w && (s.size() == w.size() || s[w.size()] == ' ');
    };
    if (s == "all") {
        out.by = Selection::By::All;
    } else if (word("type")) {
        out.by = Selection::By::Type;
        out.values = parse_ids(s.substr(4), text);
    } else if (word("id")) {
        out.by = Selection::By::Id;
        out.values = parse_ids(s.substr(2), text);
    } else if (word("mol")) {
        out.by = Selection::By::Mol;
        out.values = parse_ids(s.substr(3), text);
    } else if (word("group")) {
        out.by = Selection::By::Group;
        out.group = std::string(io::trim(s.substr(5)));
        if (out.group.empty()) throw InputError(fmt::format("selection '{}': group NAME", text));
    } else {
        throw InputError(fmt::format(
            "selection '{}': use all, type T..., id I..., mol M..., or group NAME", text));
    }
    if (out.by != Selection::By::All && out.by != Selection::By::Group && out.values.empty())
        throw InputError(fmt::format("selection '{}' names no number", text));
    return out;
}

std::vector<std::size_t> select_atoms(const Frame& frame, const std::string& selection,
                                      const std::vector<io::IndexGroup>& groups,
                                      const io::Topology* topology) {
    return select_atoms(frame, parse_selection(selection), groups, topology);
}

std::vector<std::size_t> select_atoms(const Frame& frame, const Selection& sel,
                                      const std::vector<io::IndexGroup>& groups,
                                      const io::Topology* topology) {
    const std::string& selection = sel.text;
    std::vector<std::size_t> out;
    const std::size_t n = frame.natoms;
    switch (sel.by) {
    case Selection::By::All:
        out.resize(n);
        std::iota(out.begin(), out.end(), std::size_t{0});
        break;
    case Selection::By::Type: {
        const auto& types =
            !frame.types.empty() ? frame.types : (topology ? topology->types : frame.types);
        if (types.size() != n)
            throw InputError(
                fmt::format("selection '{}': the trajectory has no atom types", selection));
        for (std::size_t i = 0; i < n; ++i)
            if (sel.values.count(types[i])) out.push_back(i);
        break;
    }
    case Selection::By::Id:
        for (std::size_t i = 0; i < n; ++i) {
            std::int64_t id = frame.ids.empty() ? static_cast<std::int64_t>(i + 1) : frame.ids[i];
            if (sel.values.count(id)) out.push_back(i);
        }
        break;
    case Selection::By::Mol: {
        const auto& mols = !frame.molecules.empty()
                               ? frame.molecules
                               : (topology ? topology->molecules : frame.molecules);
        if (mols.size() != n)
            throw InputError(
                fmt::format("selection '{}': no molecule ids (give a topology)", selection));
        for (std::size_t i = 0; i < n; ++i)
            if (sel.values.count(mols[i])) out.push_back(i);
        break;
    }
    case Selection::By::Group: {
        if (groups.empty())
            throw InputError(fmt::format("selection '{}' needs an index file (.ndx)", selection));
        const auto& g = io::find_group(groups, sel.group, "index file");
        for (auto a : g.atoms) {
            if (a < 1 || static_cast<std::size_t>(a) > n)
                throw InputError(fmt::format(
                    "index group '{}' names atom {}, the trajectory has {}", sel.group, a, n));
            out.push_back(static_cast<std::size_t>(a - 1));
        }
        break;
    }
    }
    if (out.empty()) throw InputError(fmt::format("selection '{}' matches no atom", selection));
    return out;
}

namespace {
template <typename E, std::size_t N>
E parse_choice(const std::string& name, const char* what,
               const std::array<std::pair<E, const char*>, N>& names) {
    std::string list;
    for (const auto& [e, n] : names) {
        if (name == n) return e;
        list += (list.empty() ? "" : ", ") + std::string(n);
    }
    throw InputError(fmt::format("{} '{}': use {}", what, name, list));
}
template <typename E, std::size_t N>
std::string name_of(E e, const std::array<std::pair<E, const char*>, N>& names) {
    for (const auto& [k, n] : names)
        if (k == e) return n;
    return "?";
}
constexpr std::array<std::pair<VariableKind, const char*>, 5> kind_names{
    {{VariableKind::Position, "position"},
     {VariableKind::Com, "com"},
     {VariableKind::Distance, "distance"},
     {VariableKind::Cells, "cells"},
     {VariableKind::Modes, "modes"}}};
constexpr std::array<std::pair<Unwrap, const char*>, 5> unwrap_names{
    {{Unwrap::Auto, "auto"},
     {Unwrap::Images, "images"},
     {Unwrap::Continuity, "continuity"},
     {Unwrap::None, "none"},
     {Unwrap::Wrap, "wrap"}}};
constexpr std::array<std::pair<CellField, const char*>, 3> field_names{
    {{CellField::Mass, "mass"}, {CellField::Momentum, "momentum"}, {CellField::Energy, "energy"}}};
} // namespace

std::string to_string(VariableKind k) {
    return name_of(k, kind_names);
}
std::string to_string(Unwrap u) {
    return name_of(u, unwrap_names);
}
std::string to_string(CellField f) {
    return name_of(f, field_names);
}
VariableKind parse_variable_kind(const std::string& name) {
    return parse_choice(name, "variable", kind_names);
}
Unwrap parse_unwrap(const std::string& name) {
    return parse_choice(name, "unwrap", unwrap_names);
}
CellField parse_cell_field(const std::string& name) {
    return parse_choice(name, "cell field", field_names);
}

void check(const VariableSpec& spec) {
    const bool atoms = spec.kind == VariableKind::Position || spec.kind == VariableKind::Com ||
                       spec.kind == VariableKind::Distance;
    auto named = [](const std::string& key, auto&& f) {
        try {
            f();
        } catch (const InputError& e) {
            std::string flag = key;
            std::replace(flag.begin(), flag.end(), '_', '-');
            throw InputError(fmt::format("{} (--{}, [variable] {})", e.what(), flag, key));
        }
    };
    if (atoms) named("select", [&] { parse_selection(spec.select); });
    if (spec.kind == VariableKind::Distance) {
        if (io::trim(spec.select_b).empty())
            throw InputError("a distance needs two groups: --select and --select-b ([variable] "
                             "select and select_b)");
        named("select_b", [&] { parse_selection(spec.select_b); });
    }
    if (spec.kind == VariableKind::Position || spec.kind == VariableKind::Com ||
        (spec.kind == VariableKind::Cells && spec.field == CellField::Momentum))
        named("components", [&] { parse_components(spec.components); });
}

namespace {

// The quadratic B-spline (TSC) weight of a point at u (in cell units, relative to a cell centre)
// and its derivative: support |u| < 3/2, C1, and the weights of all cells sum to 1 (a partition
// of unity: the cell masses add up to the total mass at every instant).
inline void tsc(double u, double& w, double& dw) {
    double a = std::abs(u);
    if (a < 0.5) {
        w = 0.75 - u * u;
        dw = -2 * u;
    } else if (a < 1.5) {
        double b = 1.5 - a;
        w = 0.5 * b * b;
        dw = (u > 0 ? -1.0 : 1.0) * b;
    } else {
        w = dw = 0;
    }
}

Series map_cells(io::SelectedFrames& frames, Frame& f, io::Reader& reader, const VariableSpec& spec,
                 const std::vector<double>& mass) {
    Series out;
    if (!f.box || !f.box->is_orthogonal())
        throw InputError(
            "cell fields need an orthogonal periodic box (triclinic cells are not implemented)");
    const auto& n = spec.cells;
    for (auto c : n)
        if (c < 3)
            throw InputError(
                "cell fields need at least 3 cells per edge (the smooth weight spans 3)");
    const bool mass_field = spec.field == CellField::Mass,
               momentum = spec.field == CellField::Momentum,
               energy = spec.field == CellField::Energy;
    std::vector<int> comps = momentum ? parse_components(spec.components) : std::vector<int>{};
    const std::size_t ncell = n[0] * n[1] * n[2];
    out.replicas = ncell;
    out.dim = momentum ? comps.size() : 1;
    if (momentum)
        for (int c : comps)
            out.components.push_back(std::string("p") + "xyz"[c]);
    else
        out.components = {mass_field ? "mass" : "energy"};
    out.name = fmt::format("cell {} on a {}x{}x{} grid (quadratic B-spline cells)",
                           to_string(spec.field), n[0], n[1], n[2]);
    out.even = mass_field || energy; // momentum is odd under time reversal
    out.unwrapping = "none (cells are periodic)";
    const bool velocities = f.has_velocities();
    bool exact_rate = mass_field ? velocities : momentum ? velocities && f.has_forces() : false;
    out.xdot_route =
        exact_rate ? (mass_field ? "exact (velocities)" : "exact (velocities and forces)") : "";
    if (!exact_rate)
        out.notes.push_back(
            energy ? "cell energy has no exact Ẋ here (it needs pair forces): use the Helfand route"
                   : "no exact Ẋ: the trajectory lacks velocities (or forces, for momentum)");
    if (energy && !velocities) throw InputError("cell energy needs velocities (the kinetic part)");
    std::vector<double> x(ncell * out.dim), xd(ncell * out.dim);
    std::size_t frames_read = 0;
    bool overridden = false;
    do {
        if (f.has_velocities() != velocities)
            throw InputError("velocities appear or disappear between frames");
        const auto& m = f.box->matrix;
        const auto& o = f.box->origin;
        const std::array<double, 3> L{m[0], m[4], m[8]};
        const double* pe = nullptr;
        if (energy && !spec.energy_column.empty()) {
            const auto* col = f.extra(spec.energy_column);
            if (!col)
                throw InputError(
                    fmt::format("{}: no per-atom column '{}'", reader.path(), spec.energy_column));
            pe = col->data();
        }
        std::fill(x.begin(), x.end(), 0.0);
        std::fill(xd.begin(), xd.end(), 0.0);
        for (std::size_t i = 0; i < f.natoms; ++i) {
            // Per axis: the 3 nearest cells, their weights and derivatives (per unit length).
            std::size_t idx[3][3];
            double w[3][3], dw[3][3];
            for (int a = 0; a < 3; ++a) {
                const auto na = static_cast<double>(n[static_cast<std::size_t>(a)]);
                double u = (f.positions[3 * i + static_cast<std::size_t>(a)] -
                            o[static_cast<std::size_t>(a)]) /
                           L[static_cast<std::size_t>(a)] * na;
                u -= na * std::floor(u / na); // wrap into [0, n)
                double c = std::floor(u);     // the cell holding the atom
                for (int k = -1; k <= 1; ++k) {
                    double centre = c + k + 0.5;
                    tsc(u - centre, w[a][k + 1], dw[a][k + 1]);
                    dw[a][k + 1] *= na / L[static_cast<std::size_t>(a)];
                    long cell = static_cast<long>(c) + k;
                    long nn = static_cast<long>(n[static_cast<std::size_t>(a)]);
                    idx[a][k + 1] = static_cast<std::size_t>(((cell % nn) + nn) % nn);
                }
            }
            const double mi = mass[i];
            const double* v = velocities ? &f.velocities[3 * i] : nullptr;
            double e = 0;
            if (energy)
                e = 0.5 * mi * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) + (pe ? pe[i] : 0.0);
            for (int p = 0; p < 3; ++p)
                for (int q = 0; q < 3; ++q)
                    for (int r = 0; r < 3; ++r) {
                        const double psi = w[0][p] * w[1][q] * w[2][r];
                        const std::size_t cell = (idx[0][p] * n[1] + idx[1][q]) * n[2] + idx[2][r];
                        // d psi / dt = grad psi . v
                        double dpsi = 0;
                        if (v)
                            dpsi = dw[0][p] * w[1][q] * w[2][r] * v[0] +
                                   w[0][p] * dw[1][q] * w[2][r] * v[1] +
                                   w[0][p] * w[1][q] * dw[2][r] * v[2];
                        if (mass_field) {
                            x[cell] += mi * psi;
                            xd[cell] += mi * dpsi;
                        } else if (momentum) {
                            for (std::size_t c = 0; c < comps.size(); ++c) {
                                const auto a = static_cast<std::size_t>(comps[c]);
                                x[cell * out.dim + c] += mi * v[a] * psi;
                                if (exact_rate)
                                    xd[cell * out.dim + c] +=
                                        f.forces[3 * i + a] * psi + mi * v[a] * dpsi;
                            }
                        } else {
                            x[cell] += e * psi;
                        }
                    }
        }
        out.x.insert(out.x.end(), x.begin(), x.end());
        if (exact_rate) out.xdot.insert(out.xdot.end(), xd.begin(), xd.end());
        out.time.push_back(frame_time(f, reader, frames.index(), overridden));
        ++frames_read;
    } while (frames.next(f));
    out.frames = frames_read;
    return out;
}

// The hydrodynamic modes of all atoms (see map_trajectory): per frame, per axis a and wavenumber
// n, the real and imaginary parts of rho_k, j_L and the two j_T at k = 2 pi n / L_a.
Series map_modes(io::SelectedFrames& frames, Frame& f, io::Reader& reader, const VariableSpec& spec,
                 const std::vector<double>& mass, const std::vector<std::size_t>& atoms,
                 const WarningHandler& warn) {
    if (!f.box || !f.box->is_orthogonal())
        throw InputError(fmt::format("{}: modes need an orthogonal periodic box", reader.path()));
    if (!f.has_velocities())
        throw InputError(
            fmt::format("{}: modes need velocities (the momentum currents)", reader.path()));
    const auto& ns = spec.wavenumbers;
    if (ns.empty()) throw InputError("modes: give at least one wavenumber n (k = 2 pi n / L)");
    for (std::size_t a = 0; a < ns.size(); ++a) {
        if (ns[a] < 1 || ns[a] > 1000000)
            throw InputError(fmt::format("modes: wavenumber {}: 1 to 1e6 (k = 2 pi n / L)", ns[a]));
        for (std::size_t b = 0; b < a; ++b)
            if (ns[a] == ns[b])
                throw InputError(fmt::format("modes: wavenumber {} is given twice", ns[a]));
    }
    // A 2-D run (every z the same) has no modes along z: they would be pooled in as constants.
    bool flat = f.natoms > 1;
    for (std::size_t i = 1; i < f.natoms && flat; ++i)
        flat = f.positions[3 * i + 2] == f.positions[2];
    if (flat)
        throw InputError(
            fmt::format("{}: every atom has the same z: modes are for 3-D runs", reader.path()));
    auto edges = [&](const Frame& g) {
        const auto& m = g.box->matrix;
        return std::array<double, 3>{m[0], m[4], m[8]};
    };
    const auto L0 = edges(f);
    for (int a = 1; a < 3; ++a)
        if (std::abs(L0[static_cast<std::size_t>(a)] - L0[0]) > 1e-6 * L0[0])
            throw InputError(fmt::format("{}: modes need a cubic box (the edges are {:g}, {:g}, "
                                         "{:g}): the modes along each axis are pooled",
                                         reader.path(), L0[0], L0[1], L0[2]));
    Series out;
    out.replicas = 6; // 3 axes x (real, imaginary)
    out.dim = 4 * ns.size();
    for (auto n : ns)
        for (const char* c : {"rho", "jl", "jt1", "jt2"})
            out.components.push_back(fmt::format("{}_{}", c, n));
    out.name = fmt::format("{} atoms at k = 2 pi n / L, n = {}", atoms.size(), fmt::join(ns, ","));
    out.even = false; // the currents are odd; the estimator of modes treats each field alone
    out.unwrapping = "none (modes are periodic)";
    for (auto i : atoms)
        out.total_mass += mass[i];
    const std::size_t K = ns.size();
    std::vector<double> row(out.replicas * out.dim);
    double volume = 0;
    std::size_t frames_read = 0;
    bool overridden = false, box_warned = false;
    do {
        if (!f.has_velocities()) throw InputError("velocities disappear between frames");
        const auto L = edges(f);
        if (!box_warned && std::abs(L[0] - L0[0]) > 1e-4 * L0[0] && warn) {
            warn(fmt::format("{}: the box changes (an edge of {:g}, then {:g} at frame {}): the "
                             "modes take k = 2 pi n / L of each frame's L, and the result k "
                             "from the mean volume",
                             reader.path(), L0[0], L[0], frames_read));
            box_warned = true;
        }
        volume += L[0] * L[1] * L[2];
        std::fill(row.begin(), row.end(), 0.0);
        double twice_kinetic = 0;
        for (auto i : atoms) {
            const double* r = &f.positions[3 * i];
            const double* v = &f.velocities[3 * i];
            const double m = mass[i];
            twice_kinetic += m * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
            for (std::size_t a = 0; a < 3; ++a) {
                const std::size_t b1 = (a + 1) % 3, b2 = (a + 2) % 3;
                const double phase = 2 * M_PI * (r[a] - f.box->origin[a]) / L[a];
                for (std::size_t k = 0; k < K; ++k) {
                    const double arg = phase * static_cast<double>(ns[k]);
                    const double part[2] = {std::cos(arg), std::sin(arg)};
                    for (std::size_t p = 0; p < 2; ++p) {
                        double* o = &row[(2 * a + p) * out.dim + 4 * k];
                        const double w = m * part[p];
                        o[0] += w;
                        o[1] += w * v[a];
                        o[2] += w * v[b1];
                        o[3] += w * v[b2];
                    }
                }
            }
        }
        out.x.insert(out.x.end(), row.begin(), row.end());
        out.kinetic.push_back(twice_kinetic);
        out.time.push_back(frame_time(f, reader, frames.index(), overridden));
        ++frames_read;
    } while (frames.next(f));
    out.frames = frames_read;
    out.atoms = atoms.size();
    out.volume = volume / static_cast<double>(frames_read);
    const double Lmean = std::cbrt(out.volume);
    for (auto n : ns)
        out.wavevectors.push_back(2 * M_PI * static_cast<double>(n) / Lmean);
    return out;
}

// What makes consecutive frames one time series. A frame that repeats the step of the one before
// (a run continued into the same dump writes its first step again) is left out, with a warning.
// Atoms without ids are taken in file order: LAMMPS keeps it only with dump_modify sort id, so a
// dump without ids whose atom types change order between frames is refused, and any dump without
// ids is warned of.
class FrameSequence {
  public:
    /// `order_matters`: false where the variable is the same whatever the atoms' order (the
    /// centre of mass of all atoms).
    FrameSequence(const Frame& first, const io::Reader& reader, const WarningHandler& warn,
                  bool order_matters)
        : reader_(reader), warn_(warn), step_(first.step),
          check_order_(order_matters && first.ids.empty() && reader.format() == "lammps-dump"),
          types_(check_order_ ? first.types : std::vector<std::int32_t>{}), ids_(first.ids) {
        if (check_order_ && warn_)
            warn_(fmt::format("{}: the dump has no atom ids: cg takes the atoms in file order in "
                              "every frame, which LAMMPS keeps only with 'dump_modify sort id' "
                              "(add the id column to be sure)",
                              reader.path()));
    }
    /// False when frame `index` repeats the previous step and is to be left out.
    bool keep(const Frame& f, std::size_t index) {
        if (f.step >= 0 && f.step == step_) {
            if (warn_ && repeats_++ == 0)
                warn_(fmt::format("{}: frame {} repeats step {} of the frame before (a run "
                                  "continued into the same file?): the repeat is left out",
                                  reader_.path(), index, f.step));
            return false;
        }
        step_ = f.step;
        if (f.ids != ids_) {
            // Atoms are matched across frames by id: a new or missing id breaks every series.
            std::size_t k = 0;
            while (k < f.ids.size() && k < ids_.size() && f.ids[k] == ids_[k])
                ++k;
            throw InputError(fmt::format(
                "{}: frame {}: the atom ids differ from the first frame's ({}): a time series "
                "needs the same atoms in every frame",
                reader_.path(), index,
                k < f.ids.size() && k < ids_.size()
                    ? fmt::format("atom {} in id order has id {}, not {}", k + 1, f.ids[k], ids_[k])
                    : fmt::format("{} atoms with ids, not {}", f.ids.size(), ids_.size())));
        }
        if (check_order_ && f.box && !previous_.empty()) check_jumps(f, index);
        if (check_order_) previous_ = f.positions;
        if (check_order_ && !types_.empty() && f.types != types_)
            throw InputError(fmt::format(
                "{}: frame {}: the atom types are in another order than in the first frame: the "
                "dump has no atom ids and its atoms change order (LAMMPS on several ranks, or "
                "without 'dump_modify sort id'); per-atom time series cannot follow them: write "
                "the id column",
                reader_.path(), index));
        return true;
    }

  private:
    // Without ids a reordering shows as atoms that leap across the box between frames: their
    // typical (median) displacement then reaches a sizeable part of the box, where motion
    // between two dumps of one run stays far below it (a run dumped so rarely that it does not
    // could not be unwrapped by continuity either).
    void check_jumps(const Frame& f, std::size_t index) const {
        const std::size_t n = f.natoms, step = std::max<std::size_t>(1, n / 2000);
        std::vector<double> d2;
        std::array<bool, 3> moves{};
        for (std::size_t i = 0; i < n; i += step) {
            Vec3 d{f.positions[3 * i] - previous_[3 * i],
                   f.positions[3 * i + 1] - previous_[3 * i + 1],
                   f.positions[3 * i + 2] - previous_[3 * i + 2]};
            if (f.wrapped) d = minimum_image(d, *f.box);
            for (std::size_t a = 0; a < 3; ++a)
                moves[a] = moves[a] || d[a] != 0;
            d2.push_back(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        }
        std::nth_element(d2.begin(), d2.begin() + static_cast<std::ptrdiff_t>(d2.size() / 2),
                         d2.end());
        const auto& m = f.box->matrix;
        double edge = std::numeric_limits<double>::infinity();
        for (std::size_t a = 0; a < 3; ++a) // the edges along which atoms move (not a 2-D z)
            if (moves[a] && m[4 * a] > 0) edge = std::min(edge, m[4 * a]);
        const double typical = std::sqrt(d2[d2.size() / 2]);
        if (std::isfinite(edge) && typical > 0.2 * edge)
            throw InputError(fmt::format(
                "{}: frame {}: the atoms moved {:.3g} (median) since the frame before, {:.0f} % of "
                "the box: the dump has no atom ids and its atoms change order (LAMMPS without "
                "'dump_modify sort id', or on several ranks); per-atom time series cannot follow "
                "them: write the id column",
                reader_.path(), index, typical, 100 * typical / edge));
    }

    const io::Reader& reader_;
    const WarningHandler& warn_;
    std::vector<double> previous_;
    std::int64_t step_;
    bool check_order_;
    std::vector<std::int32_t> types_;
    std::vector<std::int64_t> ids_;
    std::size_t repeats_ = 0;
};

// A trajectory of some of the topology's atoms (a dump of one group, an xtc of one index group
// written with the whole system's .tpr): the topology's rows for the trajectory's atoms, found by
// atom id when the trajectory has ids, else by the index group the trajectory was written from.
// The subset's `ids` keep the topology's 1-based atom numbers (for index groups).
io::Topology topology_of_subset(const io::Topology& top, const Frame& f, const std::string& path,
                                const std::vector<io::IndexGroup>& groups,
                                const std::string& group_name, const WarningHandler& warn) {
    std::vector<std::size_t> rows;
    std::string how;
    if (!f.ids.empty() && !top.ids.empty()) {
        for (auto id : f.ids) {
            auto it = std::lower_bound(top.ids.begin(), top.ids.end(), id);
            if (it == top.ids.end() || *it != id)
                throw InputError(
                    fmt::format("{}: atom id {} is not in the topology {}", path, id, top.path));
            rows.push_back(static_cast<std::size_t>(it - top.ids.begin()));
        }
        how = "by atom id";
    } else {
        const io::IndexGroup* g = nullptr;
        if (!group_name.empty()) {
            g = &io::find_group(groups, group_name, "index file");
        } else {
            std::vector<const io::IndexGroup*> fit;
            for (const auto& c : groups)
                if (c.atoms.size() == f.natoms) fit.push_back(&c);
            if (fit.size() == 1) g = fit.front();
            if (fit.size() > 1) {
                std::vector<std::string> names;
                for (auto* c : fit)
                    names.push_back(c->name);
                throw InputError(fmt::format(
                    "{} has {} atoms and the topology {} has {}: several index groups have {} "
                    "atoms ({}); name the one the trajectory holds with --trajectory-group",
                    path, f.natoms, top.path, top.natoms, f.natoms, fmt::join(names, ", ")));
            }
        }
        if (!g)
            throw InputError(fmt::format(
                "{} has {} atoms and the topology {} has {}, and the trajectory has no atom ids: "
                "give the index file (--index) of the group it was written from{}",
                path, f.natoms, top.path, top.natoms,
                groups.empty() ? "" : " (no group there has that many atoms)"));
        if (g->atoms.size() != f.natoms)
            throw InputError(fmt::format("index group '{}' has {} atoms, the trajectory {} {}",
                                         g->name, g->atoms.size(), path, f.natoms));
        for (auto a : g->atoms) {
            if (a < 1 || static_cast<std::size_t>(a) > top.natoms)
                throw InputError(
                    fmt::format("index group '{}' names atom {}, the topology {} has {}", g->name,
                                a, top.path, top.natoms));
            rows.push_back(static_cast<std::size_t>(a - 1));
        }
        how = fmt::format("as index group '{}'", g->name);
    }
    io::Topology sub;
    sub.path = top.path, sub.format = top.format, sub.box = top.box;
    sub.type_masses = top.type_masses;
    sub.natoms = rows.size();
    auto pick = [&](const auto& from, auto& to) {
        if (from.size() != top.natoms) return;
        for (auto r : rows)
            to.push_back(from[r]);
    };
    pick(top.types, sub.types);
    pick(top.molecules, sub.molecules);
    pick(top.masses, sub.masses);
    pick(top.charges, sub.charges);
    pick(top.names, sub.names);
    pick(top.residues, sub.residues);
    for (auto r : rows)
        sub.ids.push_back(top.ids.size() == top.natoms ? top.ids[r]
                                                       : static_cast<std::int64_t>(r + 1));
    if (warn)
        warn(fmt::format("{} holds {} of the {} atoms of the topology {}: matched {}", path,
                         f.natoms, top.natoms, top.path, how));
    return sub;
}

// Index groups (1-based atom numbers of the whole system) renumbered to the subset's atoms;
// atoms outside the subset are dropped.
std::vector<io::IndexGroup> groups_in_subset(const std::vector<io::IndexGroup>& groups,
                                             const std::vector<std::int64_t>& ids) {
    std::map<std::int64_t, std::int64_t> at;
    for (std::size_t k = 0; k < ids.size(); ++k)
        at[ids[k]] = static_cast<std::int64_t>(k + 1);
    std::vector<io::IndexGroup> out;
    for (const auto& g : groups) {
        io::IndexGroup h{g.name, {}};
        for (auto a : g.atoms)
            if (auto it = at.find(a); it != at.end()) h.atoms.push_back(it->second);
        out.push_back(std::move(h));
    }
    return out;
}

} // namespace

Series map_trajectory(io::Reader& reader, const io::FrameSelection& selection,
                      const VariableSpec& spec, const io::Topology* topology,
                      const WarningHandler& warn, const ProgressHandler& progress,
                      const SeriesChunks* chunks) {
    check(spec);
    Series out;
    std::vector<io::IndexGroup> groups;
    if (!spec.index_file.empty()) groups = io::read_index(spec.index_file);
    io::SelectedFrames frames(reader, selection);
    Frame f;
    if (!frames.next(f)) {
        // Nothing from the first frame on: the file has no complete frame (a run cut off in its
        // first, which the reader warned of), not a selection that missed them.
        if (selection.begin.value_or(0) == 0 && selection.end.value_or(1) > 0 &&
            !selection.time_begin && !selection.time_end)
            throw FormatError(Place{reader.path(), 0, -1, 0},
                              "no complete frame: the file is cut off within its first frame");
        throw InputError(reader.path() + ": no frame selected");
    }
    std::optional<io::Topology> subset;
    if (topology && topology->natoms != f.natoms) {
        subset =
            topology_of_subset(*topology, f, reader.path(), groups, spec.trajectory_group, warn);
        topology = &*subset;
        if (!spec.index_file.empty()) groups = groups_in_subset(groups, subset->ids);
    }

    const bool is_position = spec.kind == VariableKind::Position,
               is_com = spec.kind == VariableKind::Com,
               is_distance = spec.kind == VariableKind::Distance;
    const bool is_cells = spec.kind == VariableKind::Cells,
               is_modes = spec.kind == VariableKind::Modes;
    std::vector<int> comps = is_distance || is_cells || is_modes
                                 ? std::vector<int>{}
                                 : parse_components(spec.components);

    // Replicas: lists of atoms whose (mass-weighted) centre is one sample.
    std::vector<std::vector<std::size_t>> members, members_b;
    auto atoms = select_atoms(f, spec.select, groups, topology);
    if (is_position) {
        for (auto i : atoms)
            members.push_back({i});
    } else if ((is_com || is_distance) && spec.per_molecule) {
        const auto& mols =
            !f.molecules.empty() ? f.molecules : (topology ? topology->molecules : f.molecules);
        if (mols.size() != f.natoms)
            throw InputError(fmt::format(
                "{} per molecule needs molecule ids (dump column mol, a data file or .tpr)",
                to_string(spec.kind)));
        std::map<std::int64_t, std::vector<std::size_t>> by_mol, by_mol_b;
        for (auto i : atoms)
            by_mol[mols[i]].push_back(i);
        if (is_distance) {
            // One distance per molecule: between its atoms in select and its atoms in select_b.
            if (spec.select_b.empty())
                throw InputError("a distance needs two groups (select and select_b)");
            for (auto i : select_atoms(f, spec.select_b, groups, topology))
                by_mol_b[mols[i]].push_back(i);
            for (const auto* side : {&by_mol, &by_mol_b})
                for (const auto& [m, v] : *side)
                    if (!(side == &by_mol ? by_mol_b : by_mol).count(m))
                        throw InputError(fmt::format(
                            "distance per molecule: molecule {} has atoms in '{}' but none in "
                            "'{}'",
                            m, side == &by_mol ? spec.select : spec.select_b,
                            side == &by_mol ? spec.select_b : spec.select));
            for (auto& [m, v] : by_mol_b)
                members_b.push_back(std::move(v));
        }
        for (auto& [m, v] : by_mol)
            members.push_back(std::move(v));
    } else {
        members.push_back(atoms);
    }
    if (is_distance && members_b.empty()) {
        if (spec.select_b.empty())
            throw InputError("a distance needs two groups (select and select_b)");
        members_b.push_back(select_atoms(f, spec.select_b, groups, topology));
    }
    // Masses: frame, topology, or per type.
    std::vector<double> mass(f.natoms, 1.0);
    // A centre of mass of one atom is that atom: no mass needed.
    bool need_mass = false;
    if (!is_position)
        for (const auto* gs : {&members, &members_b})
            for (const auto& g : *gs)
                need_mass |= g.size() > 1;
    if (need_mass) {
        if (!f.masses.empty())
            mass = f.masses;
        else if (topology && !topology->masses.empty())
            mass = topology->masses;
        else if (spec.all_mass)
            mass.assign(f.natoms, *spec.all_mass);
        else if (!spec.type_masses.empty()) {
            const auto& types = !f.types.empty() ? f.types : (topology ? topology->types : f.types);
            if (types.size() != f.natoms)
                throw InputError(fmt::format("{}: masses by type (--mass TYPE=M), but the "
                                             "trajectory has no types: give --mass '*=M' for "
                                             "every atom, or a topology",
                                             reader.path()));
            for (std::size_t i = 0; i < f.natoms; ++i) {
                auto it = spec.type_masses.find(types[i]);
                if (it == spec.type_masses.end())
                    throw InputError(fmt::format("no mass given for atom type {}", types[i]));
                mass[i] = it->second;
            }
        } else {
            throw InputError(fmt::format(
                "{}: {} needs atom masses and {} has none: give a topology (--topology: data "
                "file, .tpr), masses by type (--mass TYPE=M) or one mass for all (--mass '*=M')",
                reader.path(),
                is_cells   ? "a cell field"
                : is_modes ? "a mode"
                           : "a centre of mass",
                reader.path()));
        }
    }
    if (chunks && (is_modes || is_cells))
        throw std::logic_error("map_trajectory: cells and modes are not handed over in chunks");
    if (is_modes) {
        Series modes = map_modes(frames, f, reader, spec, mass, members[0], warn);
        modes.source = reader.path();
        if (modes.time.size() != modes.frames) modes.time.clear();
        set_spacing(modes, warn);
        return modes;
    }
    if (is_cells) {
        Series cells = map_cells(frames, f, reader, spec, mass);
        cells.source = reader.path();
        if (cells.time.size() != cells.frames) cells.time.clear();
        set_spacing(cells, warn);
        return cells;
    }
    std::vector<std::size_t> tracked;
    for (const auto& g : members)
        tracked.insert(tracked.end(), g.begin(), g.end());
    for (const auto& g : members_b)
        tracked.insert(tracked.end(), g.begin(), g.end());
    std::sort(tracked.begin(), tracked.end());
    tracked.erase(std::unique(tracked.begin(), tracked.end()), tracked.end());
    std::vector<std::size_t> slot(f.natoms, 0);
    for (std::size_t k = 0; k < tracked.size(); ++k)
        slot[tracked[k]] = k;
    const bool positions = spec.positions || is_distance || !spec.averaged.empty();
    // "wrap": each centre (of a whole, unwrapped group) folded into the box, as gmx density and
    // MDAnalysis's densities bin positions.
    const bool fold = spec.unwrap == Unwrap::Wrap && !is_distance;
    const bool keep_wrapped = spec.also_wrapped && !fold && !is_distance;
    Unwrapper unwrap(spec.unwrap == Unwrap::Wrap ? "auto" : to_string(spec.unwrap),
                     positions ? tracked : std::vector<std::size_t>{});

    out.dim = is_distance ? 1 : comps.size();
    out.replicas = members.size();
    for (int c : comps)
        out.components.push_back(std::string(1, "xyz"[c]));
    if (is_distance) out.components = {"r"};
    out.name = is_distance
                   ? fmt::format("distance between centres of mass of '{}' and '{}'{}", spec.select,
                                 spec.select_b, spec.per_molecule ? " (each molecule)" : "")
               : is_com ? fmt::format("centre of mass {} of '{}'{}", spec.components, spec.select,
                                      spec.per_molecule ? " (each molecule)" : "")
                        : fmt::format("position {} of '{}'", spec.components, spec.select);
    bool velocities = f.has_velocities() && spec.velocities;
    const std::size_t first_frame = frames.index();
    out.xdot_route = velocities ? "exact (velocities)" : "";
    if (!spec.averaged.empty() && !is_position)
        throw InputError(
            "per-atom columns to average go with a position variable (one atom per replica)");
    out.a_names = spec.averaged;
    // A quantity A of atom i: a velocity or force component (vx ... fz, where the frame has
    // them), else a per-atom column of the dump.
    auto averaged_value = [&](const Frame& fr, const std::string& name, std::size_t i) -> double {
        if (name.size() == 2 && (name[0] == 'v' || name[0] == 'f') && name[1] >= 'x' &&
            name[1] <= 'z') {
            const auto& from = name[0] == 'v' ? fr.velocities : fr.forces;
            if (from.size() == 3 * fr.natoms)
                return from[3 * i + static_cast<std::size_t>(name[1] - 'x')];
        }
        if (const auto* e = fr.extra(name)) return (*e)[i];
        const auto [file, local] = reader.locate(frames.index());
        std::vector<std::string> can = fr.extra_names;
        for (const char* c : {"vx", "vy", "vz"})
            if (fr.has_velocities()) can.emplace_back(c);
        for (const char* c : {"fx", "fy", "fz"})
            if (fr.has_forces()) can.emplace_back(c);
        throw InputError(fmt::format(
            "{}: frame {} has no per-atom column '{}' ({})", file, local, name,
            can.empty() ? "it has no per-atom quantity but its positions: --of takes a dump's "
                          "other columns (c_ID, v_name, q, ...), and velocities and forces "
                          "(vx ... fz) where the file has them"
                        : fmt::format("--of takes {}", fmt::join(can, ", "))));
    };
    out.even = true;

    // Makes each group whole at the first frame (relative to its first atom) when unwrapping by
    // continuity: later frames follow each atom.
    auto centre = [&](const std::vector<std::size_t>& g, const Frame& fr, Vec3& r, Vec3& v) {
        if (g.size() == 1) { // one atom: its own position and velocity
            const std::size_t i = g.front();
            // Folded into the box, or in a distance (its minimum image), an atom's stored
            // position gives the same as its unwrapped one without the rounding that unwrapping
            // by continuity accumulates: the value does not depend on the frames read before.
            if (positions && (fold || is_distance))
                r = {fr.positions[3 * i], fr.positions[3 * i + 1], fr.positions[3 * i + 2]};
            else if (positions)
                r = unwrap.position(slot[i]);
            if (velocities)
                v = {fr.velocities[3 * i], fr.velocities[3 * i + 1], fr.velocities[3 * i + 2]};
            return;
        }
        double mt = 0;
        r = {0, 0, 0};
        v = {0, 0, 0};
        for (auto i : g) {
            double m = mass[i];
            mt += m;
            if (positions)
                for (std::size_t a = 0; a < 3; ++a)
                    r[a] += m * unwrap.position(slot[i])[a];
            if (velocities)
                for (std::size_t a = 0; a < 3; ++a)
                    v[a] += m * fr.velocities[3 * i + a];
        }
        for (std::size_t a = 0; a < 3; ++a) {
            r[a] /= mt;
            v[a] /= mt;
        }
    };
    // Room for every frame at once (growing vectors of this size cost more in page faults and
    // copies than the mapping itself): the file's size over the first frame's, with a margin
    // (frames differ in size by a few digits; one frame too many would double the memory).
    if (chunks) {
        const std::size_t per_frame = members.size() * out.dim;
        if (positions) out.x.reserve(chunks->frames * per_frame);
        if (velocities) out.xdot.reserve(chunks->frames * per_frame);
        if (keep_wrapped) out.x_wrapped.reserve(chunks->frames * per_frame);
    } else if (const auto p = reader.progress(); p.done > 0 && p.total > 0) {
        // The first selected frame is frame `first` of the file: the bytes read so far cover
        // first + 1 frames.
        const std::size_t first = frames.index();
        std::size_t expected =
            static_cast<std::size_t>(1.02 * static_cast<double>(p.total) *
                                     static_cast<double>(first + 1) / static_cast<double>(p.done)) +
            2;
        if (selection.end) expected = std::min(expected, *selection.end);
        expected =
            (expected > first ? expected - first : 1) / std::max<std::size_t>(selection.stride, 1) +
            1;
        const std::size_t per_frame = members.size() * out.dim;
        if (positions) out.x.reserve(expected * per_frame), advise_huge_pages(out.x);
        if (velocities) out.xdot.reserve(expected * per_frame), advise_huge_pages(out.xdot);
    }
    std::size_t nframes = 0;
    bool overridden = false;
    std::vector<std::int64_t> steps;      // each frame's, for frames without times
    std::vector<std::size_t> step_frames; // and its index in the trajectory
    // The frames mapped since the last piece, handed over with the header, then let go (their
    // times stay: the spacing is judged on all of them at the end).
    std::size_t handed = 0;
    Series piece;
    auto hand_over = [&] {
        const std::size_t n = nframes - handed;
        piece.name = out.name, piece.source = reader.path(), piece.components = out.components;
        piece.dim = out.dim, piece.replicas = out.replicas, piece.frames = n;
        piece.xdot_route = out.xdot_route, piece.even = out.even, piece.a_names = out.a_names;
        piece.time.assign(out.time.end() - static_cast<std::ptrdiff_t>(n), out.time.end());
        piece.x.swap(out.x), piece.xdot.swap(out.xdot), piece.a.swap(out.a);
        piece.x_wrapped.swap(out.x_wrapped);
        chunks->take(piece);
        piece.x.swap(out.x), piece.xdot.swap(out.xdot), piece.a.swap(out.a);
        piece.x_wrapped.swap(out.x_wrapped);
        out.x.clear(), out.xdot.clear(), out.a.clear(), out.x_wrapped.clear();
        handed = nframes;
    };
    FrameSequence sequence(f, reader, warn,
                           !(is_com && !spec.per_molecule && io::trim(spec.select) == "all"));
    do {
        if (nframes > 0 && !sequence.keep(f, frames.index())) continue;
        if (f.natoms != mass.size()) throw InputError("the atom count changed");
        if (velocities && !f.has_velocities()) {
            // Velocities saved at other steps than positions (H5MD allows it): X is still a
            // series, Ẋ is not.
            velocities = false;
            out.xdot.clear();
            out.xdot_route.clear();
            if (warn) {
                const auto [file, local] = reader.locate(frames.index());
                warn(fmt::format("{}: frame {} has no velocities and frame {} of the run has: no "
                                 "exact Ẋ (velocities saved at other steps than positions, or "
                                 "a part of the run without them? select the frames that have "
                                 "them with --begin and --stride)",
                                 file, local, first_frame));
            }
        }
        unwrap.update(f);
        out.time.push_back(frame_time(f, reader, frames.index(), overridden));
        steps.push_back(f.step);
        step_frames.push_back(frames.index());
        for (std::size_t g = 0; g < members.size(); ++g) {
            Vec3 r{}, v{};
            centre(members[g], f, r, v);
            if (fold && f.box) r = into_box(r, *f.box);
            if (keep_wrapped) {
                const Vec3 w = f.box ? into_box(r, *f.box) : r;
                for (int c : comps)
                    out.x_wrapped.push_back(w[static_cast<std::size_t>(c)]);
            }
            if (is_distance) {
                Vec3 rb{}, vb{};
                centre(members_b[g], f, rb, vb);
                Vec3 d{rb[0] - r[0], rb[1] - r[1], rb[2] - r[2]};
                if (f.box) d = minimum_image(d, *f.box);
                double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
                out.x.push_back(len);
                if (velocities) {
                    double rate = 0;
                    for (std::size_t a = 0; a < 3; ++a)
                        rate += (len > 0 ? d[a] / len : 0) * (vb[a] - v[a]);
                    out.xdot.push_back(rate);
                }
            } else {
                for (int c : comps) {
                    if (positions) out.x.push_back(r[static_cast<std::size_t>(c)]);
                    if (velocities) out.xdot.push_back(v[static_cast<std::size_t>(c)]);
                }
                for (const auto& name : spec.averaged)
                    out.a.push_back(averaged_value(f, name, members[g][0]));
            }
        }
        ++nframes;
        if (chunks && nframes % chunks->frames == 0) hand_over();
        if (progress && nframes % 64 == 0) {
            const auto p = reader.progress();
            progress(nframes, p.done, p.total);
        }
    } while (frames.next(f));
    if (chunks && nframes > handed) hand_over();
    out.frames = nframes;
    out.source = reader.path();
    out.unwrapping = !positions ? "not needed (no positions kept)"
                     : fold ? "wrapped into the box (each centre folded after its group is made "
                              "whole)"
                            : describe_unwrap(unwrap.used());
    // Unwrapped by continuity, the positions follow the frames before; a single atom's folded
    // position or minimum image does not (it is taken as stored).
    const auto single = [](const std::vector<std::vector<std::size_t>>& of) {
        return std::all_of(of.begin(), of.end(), [](const auto& g) { return g.size() == 1; });
    };
    out.follows_frames = positions && unwrap.used() == "continuity" &&
                         !((fold || is_distance) && single(members) && single(members_b));
    set_spacing(out, warn);
    check_steps(out, std::move(steps), step_frames, reader, warn);
    if (!velocities && spec.velocities)
        out.notes.push_back(
            "no velocities in the trajectory: no exact Ẋ (use the position-only routes)");
    return out;
}

Series map_columns(const io::Table& table, const std::vector<std::string>& columns,
                   bool finite_difference, std::optional<double> timestep,
                   const std::vector<std::string>& averaged) {
    Series out;
    if (columns.empty()) throw InputError("no column given");
    std::vector<const std::vector<double>*> cols;
    for (const auto& c : columns) {
        cols.push_back(&table.column(c));
        out.components.push_back(table.names[table.index(c)]);
    }
    out.source = table.path;
    out.name = fmt::format("column{} {} of {}", columns.size() > 1 ? "s" : "",
                           fmt::join(out.components, ", "), table.path);
    out.dim = cols.size();
    out.replicas = 1;
    out.frames = table.rows();
    out.x.resize(out.frames * out.dim);
    for (std::size_t t = 0; t < out.frames; ++t)
        for (std::size_t c = 0; c < out.dim; ++c) {
            double v = (*cols[c])[t];
            if (!std::isfinite(v))
                throw InputError(fmt::format(
                    "{}: column '{}', row {} (data row, 1-based): the value is not finite",
                    table.path, out.components[c], t + 1));
            out.x[t * out.dim + c] = v;
        }
    for (const auto& name : averaged)
        out.a_names.push_back(table.names[table.index(name)]);
    out.a.resize(out.frames * averaged.size());
    for (std::size_t j = 0; j < averaged.size(); ++j) {
        const auto& col = table.column(averaged[j]);
        for (std::size_t t = 0; t < out.frames; ++t)
            out.a[t * averaged.size() + j] = col[t];
    }
    if (table.time_column)
        out.time = table.columns[*table.time_column];
    else if (table.step_column && timestep)
        for (double s : table.columns[*table.step_column])
            out.time.push_back(s * *timestep);
    else if (timestep) {
        // No time and no step column: --timestep is the time between rows.
        for (std::size_t t = 0; t < out.frames; ++t)
            out.time.push_back(static_cast<double>(t) * *timestep);
        out.notes.push_back(fmt::format("times are row x --timestep {:g} (the table has no time "
                                        "or step column)",
                                        *timestep));
    }
    set_spacing(out, {}, "data row");
    out.even = false; // a column's parity is unknown: no vanishing-drift check
    out.unwrapping = "none";
    if (finite_difference) {
        if (!out.time_problem.empty())
            throw InputError(
                fmt::format("{}: {}: no finite-difference Ẋ", table.path, out.time_problem));
        if (!out.dt || *out.dt <= 0)
            throw InputError(fmt::format("{}: a finite-difference Ẋ needs the time between rows (a "
                                         "time column, or a step column and a time step)",
                                         table.path));
        out.xdot.resize(out.x.size());
        const double h = *out.dt;
        for (std::size_t t = 0; t < out.frames; ++t)
            for (std::size_t c = 0; c < out.dim; ++c) {
                std::size_t a = t == 0 ? 0 : t - 1, b = t + 1 == out.frames ? t : t + 1;
                out.xdot[t * out.dim + c] = (out.x[b * out.dim + c] - out.x[a * out.dim + c]) /
                                            (static_cast<double>(b - a) * h);
            }
        out.xdot_route = "finite difference (central; one-sided at the ends)";
    }
    return out;
}

} // namespace cg::mapping
