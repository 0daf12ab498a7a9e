#include "sim/simulator.hpp"

#include "sim/pair_kernels.hpp"

#include "core/error.hpp"

#include <fmt/format.h>
#include <omp.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <numbers>

namespace cg::sim {

using namespace kernels;

namespace {

double lucy_norm(double h, int dim) {
    return dim == 3 ? 105.0 / (16.0 * std::numbers::pi * h * h * h)
                    : 5.0 / (std::numbers::pi * h * h);
}

} // namespace

double LucyKernel::w(double r) const {
    if (r >= h) return 0;
    const double q = r / h;
    return lucy_norm(h, dim) * (1 + 3 * q) * std::pow(1 - q, 3);
}

double LucyKernel::dw(double r) const {
    if (r >= h) return 0;
    const double q = r / h;
    return -12.0 * lucy_norm(h, dim) * q * (1 - q) * (1 - q) / h;
}

void remove_mean_velocity(std::vector<double>& v, int dim) {
    const auto ud = static_cast<std::size_t>(dim);
    const std::size_t N = v.size() / ud;
    for (std::size_t a = 0; a < ud; ++a) {
        double m = 0;
        for (std::size_t i = 0; i < N; ++i)
            m += v[i * ud + a];
        for (std::size_t i = 0; i < N; ++i)
            v[i * ud + a] -= m / static_cast<double>(N);
    }
}

std::string model_name(Model m) {
    switch (m) {
    case Model::Sdpd:
        return "sdpd";
    case Model::IsothermalSdpd:
        return "sdpd-isothermal";
    case Model::Dpd:
        return "dpd";
    }
    return "?";
}

Model parse_model(const std::string& name) {
    for (Model m : {Model::Sdpd, Model::IsothermalSdpd, Model::Dpd})
        if (model_name(m) == name) return m;
    throw InputError("model '" + name + "': sdpd, sdpd-isothermal or dpd");
}

namespace {

// A row's partners in columns (column c holds cap values at data[c * cap]): gathered from the
// particle arrays so that the pair arithmetic runs in SIMD lanes over contiguous values, and the
// pair results written back the same way before they are scattered to the partners.
struct Columns {
    std::size_t cap = 0; // the longest row, rounded up to 8
    std::vector<double> data;
    std::vector<std::uint32_t> js, ids; // the partners' indices and ids
    std::vector<std::uint32_t> bits;    // random words: 4 columns
    void reserve(std::size_t ncols, std::size_t rows) {
        cap = (rows + 8) / 8 * 8;
        data.assign(ncols * cap, 0.0);
        js.assign(cap, 0);
        ids.assign(cap, 0);
        bits.assign(4 * cap, 0);
    }
    double* operator[](std::size_t c) { return data.data() + c * cap; }
};

// A row's pair virial into w: dx in columns x .. x + Dim - 1, the pair force (or momentum
// increment) in columns f .. f + Dim - 1.
template <int Dim>
void add_row_virial(double* w, Columns& C, std::size_t x, std::size_t f, std::size_t cnt) {
    for (std::size_t k = 0; k < cnt; ++k) {
        double dx[Dim], fk[Dim];
        for (std::size_t a = 0; a < Dim; ++a)
            dx[a] = C[x + a][k], fk[a] = C[f + a][k];
        add_virial<Dim>(w, dx, fk);
    }
}

// A thread's share of a pair pass.
struct PassThread {
    double* b = nullptr;                  // its buffer: width values per particle
    double* local = nullptr;              // the sums of the particle at hand
    double* w = nullptr;                  // the pair virial (9 values)
    std::uint32_t* rec = nullptr;         // List: where the next pair within h is recorded
    const std::uint32_t* pairs = nullptr; // Within: the thread's recorded pairs
    Columns cols;
};

} // namespace

// Per-particle arrays in sorted (cell) order; id[k] is the particle's index in the caller's order.
struct Simulator::Impl {
    Parameters p;
    std::shared_ptr<const EquationOfState> eos;
    std::size_t n = 0;
    int D = 3;
    bool energy = true; // SDPD with the energy equation
    double skin = 0, rlist = 0;
    int nthreads = 1;

    std::vector<std::uint32_t> id;
    std::vector<double> r, rref, v, u, F; // D per particle
    std::vector<double> E, Edot, d;       // one per particle
    // What the force pass reads of particle j: P/d^2, T, 1/C, 1/d
    // (and for the noise amplitudes sqrt(1/d) and sqrt(T)).
    struct Aux {
        double pd2 = 0, T = 0, invC = 0, invd = 0, sd = 0, sT = 0;
    };
    std::vector<Aux> aux;
    std::vector<double> packed; // a pass's copy of what its rows gather (see force_loop)

    std::vector<std::uint32_t> start, nbr; // half Verlet list, CSR
    std::size_t max_row = 0;               // the longest row of the list
    // The pairs within h at the current positions, per thread, recorded by the density pass.
    std::vector<std::vector<std::uint32_t>> within_pairs;
    std::vector<std::pair<std::uint32_t, std::uint32_t>> within_range;
    bool within_valid = false;
    std::vector<std::size_t> tbegin; // thread t takes particles [tbegin[t], tbegin[t+1])
    // nthreads buffers of the pair passes: densities and noise (momentum, energy) in pre, the
    // forces (F, dE/dt) in acc.
    std::vector<double> pre, acc;
    // With the stress: the pair virials sum dx (x) f of the last force pass and of the last
    // noise (momentum increments), and the Helfand moments G = int P dt (times the volume).
    std::array<double, 9> virial_force{}, virial_noise{}, helfand{};
    // Values per particle in acc: F and dE/dt, in rows of four in 3-D (for the SIMD scatter).
    std::size_t force_width() const {
        return D == 3 ? 4 : static_cast<std::size_t>(D) + (energy ? 1 : 0);
    }
    std::size_t pre_width() const {
        return 1 + (p.fluctuations ? static_cast<std::size_t>(D) + (energy ? 1 : 0) : 0);
    }
    std::size_t step = 0, rebuilds = 0, npairs = 0;

    void setup();
    void rebuild(bool sort);
    void density_pass(bool draw);
    void state_pass(double predict);
    void force_pass();
    void kick(double tau, bool with_noise);
    void drift();
    void check_finite() const;
    // Runs f(t) on each thread t of the run, or directly when there is one: an OpenMP region
    // costs about a microsecond and a futex call even on one thread, and a step has a dozen.
    template <typename F> void on_threads(F&& f) const {
        if (nthreads == 1) return f(std::size_t{0});
#pragma omp parallel num_threads(nthreads)
        f(static_cast<std::size_t>(omp_get_thread_num()));
    }
    // Thread t's contiguous share [first, second) of count items.
    std::pair<std::size_t, std::size_t> share(std::size_t t, std::size_t count) const {
        const auto T = static_cast<std::size_t>(nthreads);
        return {count * t / T, count * (t + 1) / T};
    }
    // f(i) for i < count, in equal contiguous shares over the threads.
    template <typename F> void each(std::size_t count, F&& f) const {
        on_threads([&](std::size_t t) {
            const auto [i0, i1] = share(t, count);
            for (std::size_t i = i0; i < i1; ++i)
                f(i);
        });
    }
    // Calls f.template operator()<D>() for this run's dimension.
    template <typename F> void with_dim(F&& f) {
        if (D == 3)
            f.template operator()<3>();
        else
            f.template operator()<2>();
    }
    std::array<double, 9> kinetic_tensor() const; ///< sum_i m v v
    double body_force(std::size_t i, std::size_t a) const {
        const double g = p.body_force[a];
        return p.reversed_body_force && r[i * static_cast<std::size_t>(D) + 1] >= 0.5 * p.box[1]
                   ? -g
                   : g;
    }
    [[noreturn]] void broken(std::size_t k, const std::string& why) const;

    template <int Dim> void build_list_cells(const std::array<int, 3>& nc);
    template <int Dim, Model M, bool Noise> void density_loop();
    // Where a pass takes its pairs: from the Verlet list (recording those within h) or from the
    // pairs the last list pass recorded.
    enum class Source { List, Within };
    template <int Dim> std::size_t near_columns(std::size_t i, Columns& C) const;
    template <Source Src, typename Row>
    std::size_t pair_pass(std::vector<double>& buf, std::size_t width, std::size_t ncols, Row&& row,
                          std::array<double, 9>* virial = nullptr);
    template <int Dim, Model M, bool Ito> void force_loop();
    template <int Dim> double entropy_production_loop() const;

    // Sums the threads' buffers (n * width values each, width per particle) into the first.
    void reduce(std::vector<double>& buf, std::size_t width);
};

Simulator::Simulator(Parameters p, std::shared_ptr<const EquationOfState> eos,
                     std::vector<double> r, std::vector<double> v, std::vector<double> E)
    : impl_(std::make_unique<Impl>()) {
    auto& m = *impl_;
    m.p = p;
    m.eos = std::move(eos);
    if (p.dim != 2 && p.dim != 3) throw InputError("the simulator runs in 2 or 3 dimensions");
    m.D = p.dim;
    m.energy = p.model == Model::Sdpd;
    const auto ud = static_cast<std::size_t>(p.dim);
    m.n = r.size() / ud;
    if (r.size() != m.n * ud || v.size() != m.n * ud)
        throw InputError(fmt::format("simulator: {} position and {} velocity values ({} per "
                                     "particle)",
                                     r.size(), v.size(), ud));
    if (m.energy && E.size() != m.n)
        throw InputError(fmt::format("SDPD: {} internal energies for {} particles", E.size(), m.n));
    if (!m.energy && !E.empty())
        throw InputError(model_name(p.model) + " carries no internal energies");
    if (p.model != Model::Dpd && !m.eos)
        throw InputError(model_name(p.model) + " needs an equation of state");
    if (m.n < 2) throw InputError("simulator: at least two particles");
    if (m.n > UINT32_MAX) throw InputError("simulator: at most 2^32 - 1 particles");
    if (!(p.dt > 0) || !(p.mass > 0) || !(p.h > 0))
        throw InputError(fmt::format("simulator: dt = {}, mass = {} and h = {} must be positive "
                                     "([run] dt, [system] mass, [model] h)",
                                     p.dt, p.mass, p.h));
    for (std::size_t a = 0; a < ud; ++a)
        if (!(p.box[a] >= 2 * p.h))
            throw InputError(fmt::format("simulator: box edge {:g} is shorter than twice the "
                                         "kernel support {:g} (the minimum image)",
                                         p.box[a], p.h));
    m.r = std::move(r);
    m.v = std::move(v);
    m.E = std::move(E);
    m.id.resize(m.n);
    for (std::size_t i = 0; i < m.n; ++i)
        m.id[i] = static_cast<std::uint32_t>(i);
    for (std::size_t k = 0; k < m.r.size(); ++k) {
        const double L = p.box[k % ud];
        m.r[k] -= L * std::floor(m.r[k] / L);
        if (m.r[k] >= L) m.r[k] = 0; // -tiny wraps to L
    }
    m.u = m.v;
    m.F.assign(m.n * ud, 0.0);
    m.Edot.assign(m.energy ? m.n : 0, 0.0);
    m.setup();
    m.rebuild(true);
    m.density_pass(false);
    m.state_pass(0);
    m.force_pass();
}

// Explicit stability of the initial state: friction relaxes v_ij at up to 4 sum_j a_ij / m
// (2 along e_ij, twice for the pair), conduction T_i at 2 sum_j c_ij / C_i, and sound crosses
// h/4 at c = sqrt(dP/drho) (from the pressures of a 1 % compression); DPD: friction 4 gamma
// sum_j W_ij / m. The step should stay below 1/rate and h/(4c).
std::pair<double, std::string> Simulator::stability_limit() const {
    const auto& m = *impl_;
    const auto ud = static_cast<std::size_t>(m.D);
    const LucyKernel K{m.p.h, m.D};
    const double visc = 2.0 * (m.D + 2) / (m.D + 3) * m.p.eta;
    double fric = 0, cond = 0, sound = 0;
    for (std::size_t i = 0; i < m.n; ++i) {
        double sw = 0, so = 0;
        for (std::uint32_t k = m.start[i]; k < m.start[i + 1]; ++k) {
            const std::size_t j = m.nbr[k];
            double s2 = 0;
            for (std::size_t a = 0; a < ud; ++a) {
                const double x =
                    box_image(m.r[i * ud + a] - m.r[j * ud + a], m.p.box[a], 1 / m.p.box[a]);
                s2 += x * x;
            }
            const double rr = std::sqrt(s2);
            if (rr >= m.p.h || rr == 0) continue;
            sw += K.w(rr);
            so += m.p.model == Model::Dpd ? 0.0 : -K.dw(rr) / (rr * m.d[i] * m.d[j]);
        }
        if (m.p.model == Model::Dpd) {
            fric = std::max(fric, 4 * m.p.gamma * sw / m.p.mass);
            continue;
        }
        fric = std::max(fric, 4 * visc * so / m.p.mass);
        const double V = 1 / m.d[i];
        if (m.energy) {
            const auto st = m.eos->state(m.E[i], V);
            cond = std::max(cond, 2 * 2 * m.p.kappa * so / st.C);
            const double P1 = m.eos->state(m.E[i], V / 1.01).P;
            sound = std::max(sound, std::sqrt(std::max(0.0, (P1 - st.P) / (0.01 * m.p.mass / V))));
        } else {
            const double P0 = m.eos->isothermal_pressure(m.p.temperature, V),
                         P1 = m.eos->isothermal_pressure(m.p.temperature, V / 1.01);
            sound = std::max(sound, std::sqrt(std::max(0.0, (P1 - P0) / (0.01 * m.p.mass / V))));
        }
    }
    std::pair<double, std::string> limit{HUGE_VAL, ""};
    auto consider = [&](double dt, const char* why) {
        if (dt < limit.first) limit = {dt, why};
    };
    if (fric > 0) consider(1 / fric, "friction");
    if (cond > 0) consider(1 / cond, "heat conduction");
    if (sound > 0) consider(0.25 * m.p.h / sound, "sound (h/4c)");
    return limit;
}

Simulator::Simulator(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Simulator::~Simulator() = default;
Simulator::Simulator(Simulator&&) noexcept = default;
Simulator& Simulator::operator=(Simulator&&) noexcept = default;

void Simulator::Impl::setup() {
    skin = p.skin < 0 ? 0.15 * p.h : p.skin;
    for (int a = 0; a < D; ++a) // the list radius must stay within the minimum image
        skin = std::min(skin, 0.5 * p.box[static_cast<std::size_t>(a)] - p.h);
    rlist = p.h + skin;
    nthreads = p.threads > 0 ? p.threads : omp_get_max_threads();
    nthreads = std::max(1, std::min<int>(nthreads, static_cast<int>(n / 64) + 1));
    if (p.model != Model::Dpd) d.assign(n, 0.0);
    aux.assign(n, Aux{});
}

[[noreturn]] void Simulator::Impl::broken(std::size_t k, const std::string& why) const {
    throw NumericalError(fmt::format("simulation step {}: particle {} {}", step, id[k], why));
}

// Sort by cell (stable, so an already sorted state keeps its order), remember the positions,
// and list the pairs within h + skin, each once.
void Simulator::Impl::rebuild(bool sort) {
    const auto ud = static_cast<std::size_t>(D);
    std::array<int, 3> nc{1, 1, 1};
    bool cells = true;
    for (std::size_t a = 0; a < ud; ++a) {
        nc[a] = static_cast<int>(std::floor(p.box[a] / rlist));
        cells &= nc[a] >= 3;
    }
    if (cells && sort) {
        std::vector<std::uint32_t> cell(n);
        const std::size_t ncell = static_cast<std::size_t>(nc[0]) *
                                  static_cast<std::size_t>(nc[1]) * static_cast<std::size_t>(nc[2]);
        std::vector<std::size_t> count(ncell + 1, 0);
        for (std::size_t i = 0; i < n; ++i) {
            std::size_t c = 0;
            for (std::size_t a = ud; a-- > 0;) {
                const int x =
                    std::clamp(static_cast<int>(r[i * ud + a] / p.box[a] * nc[a]), 0, nc[a] - 1);
                c = c * static_cast<std::size_t>(nc[a]) + static_cast<std::size_t>(x);
            }
            cell[i] = static_cast<std::uint32_t>(c);
            ++count[c + 1];
        }
        for (std::size_t c = 0; c < ncell; ++c)
            count[c + 1] += count[c];
        std::vector<std::size_t> order(n);
        for (std::size_t i = 0; i < n; ++i)
            order[count[cell[i]]++] = i;
        auto permute = [&](auto& a, std::size_t w) {
            if (a.empty()) return;
            std::remove_reference_t<decltype(a)> b(a.size());
            for (std::size_t k = 0; k < n; ++k)
                std::copy_n(a.begin() + static_cast<std::ptrdiff_t>(order[k] * w), w,
                            b.begin() + static_cast<std::ptrdiff_t>(k * w));
            a.swap(b);
        };
        permute(id, 1);
        permute(r, ud);
        permute(v, ud);
        permute(u, ud);
        permute(F, ud);
        permute(E, 1);
        permute(Edot, 1);
    }
    rref = r;
    start.assign(n + 1, 0);
    nbr.clear();
    if (cells) {
        if (D == 3)
            build_list_cells<3>(nc);
        else
            build_list_cells<2>(nc);
    } else { // a box of fewer than three cells a side: every pair
        const double r2max = rlist * rlist;
        for (std::size_t i = 0; i < n; ++i) {
            start[i] = static_cast<std::uint32_t>(nbr.size());
            for (std::size_t j = i + 1; j < n; ++j) {
                double s = 0;
                for (std::size_t a = 0; a < ud; ++a) {
                    const double x =
                        box_image(r[i * ud + a] - r[j * ud + a], p.box[a], 1 / p.box[a]);
                    s += x * x;
                }
                if (s < r2max) nbr.push_back(static_cast<std::uint32_t>(j));
            }
        }
        start[n] = static_cast<std::uint32_t>(nbr.size());
    }
    if (nbr.size() > UINT32_MAX) throw InputError("simulator: more than 2^32 neighbour pairs");
    max_row = 0;
    for (std::size_t i = 0; i < n; ++i)
        max_row = std::max<std::size_t>(max_row, start[i + 1] - start[i]);
    // Threads take contiguous particle ranges of about equal pair counts.
    tbegin.assign(static_cast<std::size_t>(nthreads) + 1, n);
    tbegin[0] = 0;
    std::size_t t = 1;
    for (std::size_t i = 0; i < n && t < static_cast<std::size_t>(nthreads); ++i)
        if (static_cast<double>(start[i]) >=
            static_cast<double>(nbr.size()) * static_cast<double>(t) / nthreads)
            tbegin[t++] = i;
    ++rebuilds;
}

template <int Dim> void Simulator::Impl::build_list_cells(const std::array<int, 3>& nc) {
    constexpr auto ud = static_cast<std::size_t>(Dim);
    const std::size_t ncell = static_cast<std::size_t>(nc[0]) * static_cast<std::size_t>(nc[1]) *
                              static_cast<std::size_t>(nc[2]);
    // Particles are sorted by cell: cell c holds [first[c], first[c + 1]).
    std::vector<std::size_t> first(ncell + 1, 0);
    auto cell_of = [&](std::size_t i, std::array<int, 3>& c) {
        for (std::size_t a = 0; a < 3; ++a)
            c[a] = a < ud ? std::clamp(static_cast<int>(r[i * ud + a] / p.box[a] * nc[a]), 0,
                                       nc[a] - 1)
                          : 0;
    };
    auto index = [&](int x, int y, int z) {
        return (static_cast<std::size_t>(z) * static_cast<std::size_t>(nc[1]) +
                static_cast<std::size_t>(y)) *
                   static_cast<std::size_t>(nc[0]) +
               static_cast<std::size_t>(x);
    };
    for (std::size_t i = 0; i < n; ++i) {
        std::array<int, 3> c;
        cell_of(i, c);
        ++first[index(c[0], c[1], c[2]) + 1];
    }
    for (std::size_t k = 0; k < ncell; ++k)
        first[k + 1] += first[k];
    // The forward half of the neighbouring cells (the other half sees this one).
    std::vector<std::array<int, 3>> half;
    for (int z = Dim == 3 ? -1 : 0; z <= (Dim == 3 ? 1 : 0); ++z)
        for (int y = -1; y <= 1; ++y)
            for (int x = -1; x <= 1; ++x)
                if (z > 0 || (z == 0 && (y > 0 || (y == 0 && x > 0)))) half.push_back({x, y, z});
    const double r2max = rlist * rlist;
    std::array<double, ud> L, invL;
    for (std::size_t a = 0; a < ud; ++a)
        L[a] = p.box[a], invL[a] = 1 / p.box[a];
    // In parallel over equal particle ranges, each thread listing its rows in its own vector
    // (candidates written always, kept by advancing the end: no branch), joined in order.
    // The positions by coordinate, for the SIMD distances.
    std::vector<double> soa(n * ud);
    for (std::size_t i = 0; i < n; ++i)
        for (std::size_t a = 0; a < ud; ++a)
            soa[a * n + i] = r[i * ud + a];
    std::size_t fullest = 0; // the most particles in one cell
    for (std::size_t k = 0; k < ncell; ++k)
        fullest = std::max(fullest, first[k + 1] - first[k]);
    CellBlock proto;
    for (std::size_t a = 0; a < ud; ++a) {
        proto.x[a] = soa.data() + a * n;
        proto.L[a] = L[a];
        proto.invL[a] = invL[a];
    }
    const auto kernel = pick(&cell_block_avx2<Dim>, &cell_block_base<Dim>);
    const auto T = static_cast<std::size_t>(nthreads);
    std::vector<std::vector<std::uint32_t>> part(T);
    on_threads([&](std::size_t t) {
        const auto [i0, i1] = share(t, n);
        auto& out = part[t];
        out.resize((i1 - i0) * 48 + 1024);
        std::vector<double> sv(fullest + 8);
        std::size_t len = 0;
        std::array<int, 3> ci;
        for (std::size_t i = i0; i < i1; ++i) {
            start[i] = static_cast<std::uint32_t>(len); // within the part; offset below
            cell_of(i, ci);
            const std::size_t own = index(ci[0], ci[1], ci[2]);
            std::size_t cand = first[own + 1] - i;
            std::array<std::size_t, 13> cells;
            for (std::size_t k = 0; k < half.size(); ++k) {
                const auto& o = half[k];
                cells[k] = index((ci[0] + o[0] + nc[0]) % nc[0], (ci[1] + o[1] + nc[1]) % nc[1],
                                 (ci[2] + o[2] + nc[2]) % nc[2]);
                cand += first[cells[k] + 1] - first[cells[k]];
            }
            if (out.size() < len + cand) out.resize(2 * (len + cand));
            std::uint32_t* o = out.data();
            CellBlock B = proto;
            B.s = sv.data();
            for (std::size_t a = 0; a < ud; ++a)
                B.ri[a] = r[i * ud + a];
            // The squared distances to a cell's particles (contiguous: sorted by cell) in SIMD
            // lanes, then the candidates within the list radius kept.
            auto consider = [&](std::size_t j0, std::size_t j1) {
                B.j0 = j0;
                B.n = j1 - j0;
                kernel(B);
                for (std::size_t k = 0; k < B.n; ++k) {
                    o[len] = static_cast<std::uint32_t>(j0 + k);
                    len += sv[k] < r2max ? 1 : 0;
                }
            };
            consider(i + 1, first[own + 1]);
            for (std::size_t k = 0; k < half.size(); ++k)
                consider(first[cells[k]], first[cells[k] + 1]);
        }
        out.resize(len);
    });
    std::size_t total = 0;
    for (const auto& q : part)
        total += q.size();
    if (total > UINT32_MAX) throw InputError("simulator: more than 2^32 neighbour pairs");
    nbr.resize(total);
    std::size_t at = 0;
    for (std::size_t t = 0; t < T; ++t) {
        for (std::size_t i = n * t / T; i < n * (t + 1) / T; ++i)
            start[i] += static_cast<std::uint32_t>(at);
        std::copy(part[t].begin(), part[t].end(), nbr.begin() + static_cast<std::ptrdiff_t>(at));
        at += part[t].size();
    }
    start[n] = static_cast<std::uint32_t>(total);
}

void Simulator::Impl::reduce(std::vector<double>& buf, std::size_t width) {
    const std::size_t len = n * width;
    const auto T = static_cast<std::size_t>(nthreads);
    if (T == 1) return;
    each(len, [&](std::size_t k) {
        double s = buf[k];
        for (std::size_t t = 1; t < T; ++t)
            s += buf[t * len + k];
        buf[k] = s;
    });
}

// The thermodynamic state each particle shows the force pass: at the energies predicted for the
// end of the step, E + predict dE/dt (predict = 0 at the start).
void Simulator::Impl::state_pass(double predict) {
    if (p.model == Model::Dpd) return;
    // In parallel; the first particle out of the equation of state is reported after the loop.
    std::vector<std::size_t> first_bad(static_cast<std::size_t>(nthreads), n);
    on_threads([&](std::size_t t) {
        const auto [i0, i1] = share(t, n);
        std::size_t bad = n;
        for (std::size_t i = i0; i < i1; ++i) {
            const double V = 1 / d[i];
            Aux& a = aux[i];
            a.invd = V;
            a.sd = std::sqrt(V);
            if (energy) {
                const auto s = eos->state(E[i] + predict * Edot[i], V);
                if (!(s.T > 0) || !std::isfinite(s.P) || !(s.C > 0)) bad = std::min(bad, i);
                a.pd2 = s.P * V * V;
                a.T = s.T;
                a.sT = std::sqrt(std::max(s.T, 0.0));
                a.invC = 1 / s.C;
            } else {
                const double P = eos->isothermal_pressure(p.temperature, V);
                if (!std::isfinite(P)) bad = std::min(bad, i);
                a.pd2 = P * V * V;
                a.T = p.temperature;
            }
        }
        first_bad[t] = bad;
    });
    const std::size_t bad = *std::min_element(first_bad.begin(), first_bad.end());
    if (bad == n) return;
    const double V = 1 / d[bad];
    if (!energy)
        broken(bad, fmt::format("has pressure {:g} at V = {:g} (reduce dt)",
                                eos->isothermal_pressure(p.temperature, V), V));
    const double Ei = E[bad] + predict * Edot[bad];
    const auto why = eos->invalid(Ei, V);
    broken(bad, fmt::format("leaves the equation of state at E = {:g}, V = {:g}: {} (a table "
                            "too narrow for the particles' fluctuations, or a step beyond the "
                            "stability limit: widen the table, heavier particles, or reduce dt)",
                            Ei, V, why.empty() ? "heat capacity <= 0" : why));
}

// The listed neighbours of i within h, compacted into columns without a branch (a third of the
// list lies beyond h, at random, and a branch there is mispredicted often): dx = r_i - r_j in
// columns 0 .. Dim - 1, s = |dx|^2 in column 3, j in js. Returns how many.
template <int Dim> std::size_t Simulator::Impl::near_columns(std::size_t i, Columns& C) const {
    constexpr auto ud = static_cast<std::size_t>(Dim);
    const double h2 = p.h * p.h;
    const double* ri = &r[i * ud];
    double* sc = C[3];
    double invL[ud];
    for (std::size_t a = 0; a < ud; ++a)
        invL[a] = 1 / p.box[a];
    std::size_t nin = 0;
    for (std::uint32_t k = start[i]; k < start[i + 1]; ++k) {
        const std::uint32_t j = nbr[k];
        const double* rj = &r[j * ud];
        double s = 0;
        for (std::size_t a = 0; a < ud; ++a) {
            const double x = box_image(ri[a] - rj[a], p.box[a], invL[a]);
            C[a][nin] = x;
            s += x * x;
        }
        sc[nin] = s;
        C.js[nin] = j;
        nin += s < h2 ? 1 : 0;
    }
    return nin;
}

// One pass over the pairs, in parallel over the threads' particle ranges: each thread sums
// `width` values per particle into its own buffer of `buf`, the buffers added in thread order.
// row(i, t) takes the pairs of particle i: it adds i's sums to t.local, the partners' to t.b and
// the virial to t.w, and returns how many pairs lie within h. Over the list (Src = List) it
// also records those pairs at t.rec for the passes after it; Within reads them at t.pairs.
template <Simulator::Impl::Source Src, typename Row>
std::size_t Simulator::Impl::pair_pass(std::vector<double>& buf, std::size_t width,
                                       std::size_t ncols, Row&& row,
                                       std::array<double, 9>* virial) {
    buf.resize(static_cast<std::size_t>(nthreads) * n * width);
    constexpr bool record = Src == Source::List;
    if (record) {
        within_pairs.resize(static_cast<std::size_t>(nthreads));
        within_range.resize(n);
    }
    std::vector<std::size_t> found(static_cast<std::size_t>(nthreads), 0);
    std::vector<std::array<double, 9>> vir(static_cast<std::size_t>(nthreads));
    on_threads([&](std::size_t t) {
        std::array<double, 9> w{};
        std::array<double, 8> local;
        PassThread th;
        th.cols.reserve(ncols, max_row);
        auto& mine = within_pairs[t];
        if (record) mine.resize(start[tbegin[t + 1]] - start[tbegin[t]] + 1);
        th.rec = mine.data();
        th.pairs = mine.data();
        th.b = buf.data() + t * n * width;
        th.local = local.data();
        th.w = w.data();
        std::size_t mine_found = 0; // summed here: found[t] shares a cache line
        std::fill(th.b, th.b + n * width, 0.0);
        for (std::size_t i = tbegin[t]; i < tbegin[t + 1]; ++i) {
            std::fill(local.begin(), local.end(), 0.0);
            const auto first = static_cast<std::uint32_t>(th.rec - mine.data());
            mine_found += row(i, th);
            if (record) within_range[i] = {first, static_cast<std::uint32_t>(th.rec - mine.data())};
            double* bi = th.b + i * width;
            for (std::size_t c = 0; c < width; ++c)
                bi[c] += local[c];
        }
        vir[t] = w;
        found[t] = mine_found;
    });
    reduce(buf, width);
    if (virial) {
        *virial = {};
        for (const auto& w : vir) // in thread order: reproducible
            for (std::size_t c = 0; c < 9; ++c)
                (*virial)[c] += w[c];
    }
    if (record) within_valid = true;
    std::size_t pairs = 0;
    for (std::size_t f : found)
        pairs += f;
    return pairs;
}

// The deterministic pair forces at positions r and the predicted velocities u (with the noise
// of this step): per particle F and, with energies, dE/dt (see force_block). Each row gathers
// its partners into columns, runs the SIMD kernel and scatters the partners' shares.
template <int Dim, Model M, bool Ito> void Simulator::Impl::force_loop() {
    constexpr auto ud = static_cast<std::size_t>(Dim);
    constexpr bool En = M == Model::Sdpd, Sph = M != Model::Dpd;
    RowBlock proto;
    proto.invh = 1 / p.h;
    proto.c = lucy_norm(p.h, Dim);
    proto.k12 = 12 * proto.c / (p.h * p.h); // -W'(r)/r = k12 (1 - q)^2
    proto.visc = 2.0 * (Dim + 2) / (Dim + 3) * p.eta;
    proto.cond = 2 * p.kappa;
    proto.gamma = p.gamma;
    proto.rep = p.repulsion;
    for (std::size_t a = 0; a < ud; ++a)
        proto.L[a] = p.box[a], proto.invL[a] = 1 / p.box[a];
    const bool stress = p.stress, within = within_valid;
    const std::size_t S = force_width();
    static_assert(cEJ == cF + 3);
    const auto kernel = pick(&force_block_avx2<Dim, M, Ito>, &force_block_base<Dim, M, Ito>);
    const auto gather = pick(&gather_avx2, &gather_base);
    const auto scatter = pick(&scatter4_avx2, &scatter4_base);
    // What a row gathers of its partners, packed per particle in the order of the columns
    // (position, predicted velocity, P/d^2, 1/d, T, 1/C): one or two cache lines a partner
    // instead of one in each of three arrays.
    constexpr std::size_t NF = !Sph ? 6 : !En ? 8 : Ito ? 10 : 9, PW = NF <= 8 ? 8 : 12;
    static_assert(cX == 0 && cU == 3 && cPD2 == 6 && cINVD == 7 && cT == 8 && cINVC == 9);
    packed.resize(n * PW + 8);
    double* pk = packed.data();
    pk += (8 - reinterpret_cast<std::uintptr_t>(pk) / sizeof(double) % 8) % 8; // 64-byte aligned
    each(n, [&](std::size_t i) {
        double* pi = pk + i * PW;
        for (std::size_t a = 0; a < 3; ++a) {
            pi[cX + a] = a < ud ? r[i * ud + a] : 0.0;
            pi[cU + a] = a < ud ? u[i * ud + a] : 0.0;
        }
        if constexpr (Sph) {
            pi[cPD2] = aux[i].pd2;
            pi[cINVD] = aux[i].invd;
            if constexpr (En) pi[cT] = aux[i].T;
            if constexpr (En && Ito) pi[cINVC] = aux[i].invC;
        }
    });
    auto row = [&](std::size_t i, PassThread& t) {
        Columns& C = t.cols;
        const std::uint32_t* js;
        std::size_t cnt;
        if (within) {
            js = t.pairs + within_range[i].first;
            cnt = within_range[i].second - within_range[i].first;
        } else { // no pass recorded the pairs at these positions yet
            cnt = near_columns<Dim>(i, C);
            js = C.js.data();
            std::copy_n(js, cnt, t.rec);
            t.rec += cnt;
        }
        gather(pk, PW, (NF + 3) / 4, js, cnt, C[0], C.cap);
        RowBlock B = proto;
        B.cols = C[0];
        B.cap = C.cap;
        B.n = cnt;
        for (std::size_t a = 0; a < ud; ++a)
            B.ri[a] = r[i * ud + a], B.ui[a] = u[i * ud + a];
        if constexpr (Sph) {
            const Aux& ai = aux[i];
            B.pd2 = ai.pd2, B.invd = ai.invd, B.T = ai.T, B.invC = ai.invC;
        }
        kernel(B);
        if (S == 4) { // the four columns F, -dE_j/dt (0 when isothermal) from the rows
            scatter(t.b, js, cnt, C[cF], C.cap);
        } else {
            for (std::size_t k = 0; k < cnt; ++k) {
                double* bj = t.b + js[k] * S;
                for (std::size_t a = 0; a < ud; ++a)
                    bj[a] -= C[cF + a][k];
                if constexpr (En) bj[ud] -= C[cEJ][k];
            }
        }
        for (std::size_t a = 0; a < ud; ++a)
            t.local[a] += B.fi[a];
        if constexpr (En) t.local[ud] += B.ei;
        if (stress) add_row_virial<Dim>(t.w, C, cX, cF, cnt);
        return cnt;
    };
    npairs = within ? pair_pass<Source::Within>(acc, S, force_columns, row, &virial_force)
                    : pair_pass<Source::List>(acc, S, force_columns, row, &virial_force);
}

// The densities at the new positions and, with Noise, the noise of this step, in one pass. The
// noise comes before the forces so that the friction sees it (without that the kinetic
// temperature is biased by 2 gamma dt, with it by O(dt^2)); its amplitudes take the particles'
// state of the previous force pass (d_i and T_i at the start of the step: Ito). Per particle in
// `pre`: the density sum, the momentum increment and, with energies, the heat noise plus the
// pair's share of the kinetic energy its kick changes, -dp.(u_i - u_j)/2 each.
template <int Dim, Model M, bool Noise> void Simulator::Impl::density_loop() {
    constexpr auto ud = static_cast<std::size_t>(Dim);
    constexpr bool En = M == Model::Sdpd, Dens = M != Model::Dpd;
    const double invh = 1 / p.h, c = lucy_norm(p.h, Dim);
    const std::size_t S = pre_width();
    if constexpr (!Noise) { // the densities alone: every listed pair in SIMD lanes
        RowBlock proto;
        proto.invh = invh;
        proto.c = c;
        for (std::size_t a = 0; a < ud; ++a)
            proto.L[a] = p.box[a], proto.invL[a] = 1 / p.box[a];
        const double h2 = p.h * p.h;
        const auto kernel = pick(&density_block_avx2<Dim>, &density_block_base<Dim>);
        const auto gather = pick(&gather_avx2, &gather_base);
        // The positions packed four doubles a particle (x, y, z, 0), 32-byte aligned.
        packed.resize(4 * n + 4);
        double* pr = packed.data();
        pr += (4 - reinterpret_cast<std::uintptr_t>(pr) / sizeof(double) % 4) % 4;
        each(n, [&](std::size_t i) {
            for (std::size_t a = 0; a < 4; ++a)
                pr[4 * i + a] = a < ud ? r[i * ud + a] : 0.0;
        });
        auto row = [&](std::size_t i, PassThread& t) {
            Columns& C = t.cols;
            const std::uint32_t* js = &nbr[start[i]];
            const std::size_t cnt = start[i + 1] - start[i];
            gather(pr, 4, 1, js, cnt, C[0], C.cap); // x, y, z; column 3 is overwritten
            RowBlock B = proto;
            B.cols = C[0];
            B.cap = C.cap;
            B.n = cnt;
            for (std::size_t a = 0; a < ud; ++a)
                B.ri[a] = r[i * ud + a];
            kernel(B);
            const double *s = C[3], *W = C[4];
            std::uint32_t* out = t.rec;
            for (std::size_t k = 0; k < cnt; ++k) {
                t.b[js[k] * S] += W[k];
                *out = js[k]; // recorded when within h, without a branch
                out += s[k] < h2 ? 1 : 0;
            }
            const auto nin = static_cast<std::size_t>(out - t.rec);
            t.rec = out;
            t.local[0] += B.ei;
            return nin;
        };
        pair_pass<Source::List>(pre, S, 5, row);
    } else {
        NoiseBlock proto;
        proto.invh = invh;
        proto.c = c;
        const double k12 = 12 * c / (p.h * p.h);
        const double visc = 2.0 * (Dim + 2) / (Dim + 3) * p.eta, cond = 2 * p.kappa;
        proto.gamma = p.gamma;
        proto.T0 = p.temperature;
        proto.sdt = std::sqrt(p.dt);
        proto.sqrt_vk = std::sqrt(visc * k12);
        proto.sqrt_2ck = std::sqrt(2 * cond * k12);
        proto.sqrt4T = std::sqrt(4 * p.temperature);
        proto.gaussian = p.gaussian_noise;
        proto.ctr0 = static_cast<std::uint32_t>(step);
        proto.ctr3 = static_cast<std::uint32_t>(step >> 32);
        proto.key0 = static_cast<std::uint32_t>(p.seed);
        proto.key1 = static_cast<std::uint32_t>(p.seed >> 32);
        const bool stress = p.stress;
        const auto kernel = pick(&noise_block_avx2<Dim, M>, &noise_block_base<Dim, M>);
        auto row = [&](std::size_t i, PassThread& t) {
            Columns& C = t.cols;
            const std::size_t cnt = near_columns<Dim>(i, C);
            const std::uint32_t* js = C.js.data();
            std::copy_n(js, cnt, t.rec);
            t.rec += cnt;
            for (std::size_t k = 0; k < cnt; ++k) {
                const std::size_t j = js[k];
                C.ids[k] = id[j];
                if constexpr (M != Model::Dpd) {
                    C[nSD][k] = aux[j].sd;
                    C[nST][k] = aux[j].sT;
                }
                if constexpr (En) {
                    C[nT][k] = aux[j].T;
                    for (std::size_t a = 0; a < ud; ++a)
                        C[nU + a][k] = u[j * ud + a];
                }
            }
            NoiseBlock B = proto;
            B.cols = C[0];
            B.cap = C.cap;
            B.n = cnt;
            B.ids = C.ids.data();
            B.bits = C.bits.data();
            B.idi = id[i];
            for (std::size_t a = 0; a < ud; ++a)
                B.ui[a] = u[i * ud + a];
            if constexpr (M != Model::Dpd) B.sd = aux[i].sd, B.sT = aux[i].sT, B.T = aux[i].T;
            kernel(B);
            for (std::size_t k = 0; k < cnt; ++k) {
                double* bj = t.b + js[k] * S;
                if constexpr (Dens) bj[0] += C[nW][k];
                for (std::size_t a = 0; a < ud; ++a)
                    bj[1 + a] -= C[nDP + a][k];
                if constexpr (En) bj[1 + ud] += C[nEJ][k];
            }
            if constexpr (Dens) t.local[0] += B.wi;
            for (std::size_t a = 0; a < ud; ++a)
                t.local[1 + a] += B.dpi[a];
            if constexpr (En) t.local[1 + ud] += B.ei;
            if (stress) add_row_virial<Dim>(t.w, C, nX, nDP, cnt);
            return cnt;
        };
        pair_pass<Source::List>(pre, S, noise_columns, row, &virial_noise);
    }
    if constexpr (Dens) {
        each(n, [&](std::size_t i) { d[i] = c + pre[i * S]; }); // W(0) = c
    }
}

void Simulator::Impl::density_pass(bool draw) {
    const bool noise = draw && p.fluctuations;
    if (!noise && p.model == Model::Dpd) return;
    auto go = [&]<int Dim>() {
        switch (p.model) {
        case Model::Sdpd:
            noise ? density_loop<Dim, Model::Sdpd, true>()
                  : density_loop<Dim, Model::Sdpd, false>();
            break;
        case Model::IsothermalSdpd:
            noise ? density_loop<Dim, Model::IsothermalSdpd, true>()
                  : density_loop<Dim, Model::IsothermalSdpd, false>();
            break;
        case Model::Dpd:
            density_loop<Dim, Model::Dpd, true>();
            break;
        }
    };
    with_dim(go);
}

void Simulator::Impl::force_pass() {
    const auto ud = static_cast<std::size_t>(D);
    const bool fl = p.fluctuations;
    auto go = [&]<int Dim>() {
        switch (p.model) {
        case Model::Sdpd:
            fl ? force_loop<Dim, Model::Sdpd, true>() : force_loop<Dim, Model::Sdpd, false>();
            break;
        case Model::IsothermalSdpd:
            force_loop<Dim, Model::IsothermalSdpd, false>();
            break;
        case Model::Dpd:
            force_loop<Dim, Model::Dpd, false>();
            break;
        }
    };
    with_dim(go);
    const std::size_t S = force_width();
    each(n, [&](std::size_t i) {
        for (std::size_t a = 0; a < ud; ++a)
            F[i * ud + a] = acc[i * S + a];
        if (energy) Edot[i] = acc[i * S + ud];
    });
}

// A half kick of tau with the stored forces (reference velocities u); with_noise adds the noise
// of the step (whose pair shares used u - dP_noise/m). Internal energies take exactly the
// kinetic energy the pair forces change (see the header).
void Simulator::Impl::kick(double tau, bool with_noise) {
    const auto ud = static_cast<std::size_t>(D);
    const double invm = 1 / p.mass, half_invm = 0.5 * invm;
    with_noise = with_noise && p.fluctuations;
    const std::size_t S = pre_width();
    each(n, [&](std::size_t i) {
        double* vi = &v[i * ud];
        const double* ui = &u[i * ud];
        const double* ni = with_noise ? &pre[i * S + 1] : nullptr;
        double dP[3], dE = 0;
        for (std::size_t a = 0; a < ud; ++a) {
            vi[a] += tau * body_force(i, a); // external work: not taken from internal energy
            dP[a] = tau * F[i * ud + a] + (ni ? ni[a] : 0.0);
        }
        if (energy) {
            dE = tau * Edot[i];
            for (std::size_t a = 0; a < ud; ++a)
                dE -= tau * F[i * ud + a] * (vi[a] - ui[a]) + half_invm * dP[a] * dP[a];
            if (ni) {
                dE += ni[ud];
                for (std::size_t a = 0; a < ud; ++a)
                    dE -= ni[a] * (vi[a] - ui[a] + ni[a] * invm);
            }
            E[i] += dE;
        }
        for (std::size_t a = 0; a < ud; ++a)
            vi[a] += dP[a] * invm;
    });
}

void Simulator::Impl::drift() {
    const auto ud = static_cast<std::size_t>(D);
    const double dt = p.dt;
    std::vector<double> worst_t(static_cast<std::size_t>(nthreads), 0.0);
    on_threads([&](std::size_t t) {
        const auto [i0, i1] = share(t, n);
        double worst = 0;
        for (std::size_t i = i0; i < i1; ++i) {
            double s = 0;
            for (std::size_t a = 0; a < ud; ++a) {
                const std::size_t k = i * ud + a;
                const double L = p.box[a];
                double x = r[k] + dt * v[k];
                if (x >= L) x -= L;
                if (x < 0) x += L;
                if (!(x >= 0 && x < L)) x -= L * std::floor(x / L); // moved more than a box
                if (x >= L) x = 0;
                r[k] = x;
                const double dx = box_image(x - rref[k], L, 1 / L);
                s += dx * dx;
            }
            worst = std::max(worst, s);
        }
        worst_t[t] = worst;
    });
    const double worst = *std::max_element(worst_t.begin(), worst_t.end());
    within_valid = false; // the particles moved
    if (!(worst < 0.25 * skin * skin)) {
        check_finite();
        rebuild(true);
    }
}

void Simulator::Impl::check_finite() const {
    const auto ud = static_cast<std::size_t>(D);
    // A NaN or infinity anywhere makes the sum non-finite; only then look for the particle.
    std::vector<double> sum_t(static_cast<std::size_t>(nthreads), 0.0);
    on_threads([&](std::size_t t) {
        const auto [i0, i1] = share(t, n);
        double sum = 0;
        for (std::size_t i = i0; i < i1; ++i) {
            double x = energy ? E[i] * 0 : 0;
            for (std::size_t a = 0; a < ud; ++a)
                x += r[i * ud + a] * 0 + v[i * ud + a] * 0;
            sum += x;
        }
        sum_t[t] = sum;
    });
    double sum = 0;
    for (double x : sum_t)
        sum += x;
    if (std::isfinite(sum)) return;
    for (std::size_t i = 0; i < n; ++i) {
        bool ok = !energy || std::isfinite(E[i]);
        for (std::size_t a = 0; a < ud; ++a)
            ok = ok && std::isfinite(r[i * ud + a]) && std::isfinite(v[i * ud + a]);
        if (!ok)
            broken(i, "has a NaN or infinite state (time step beyond the stability limit? "
                      "reduce dt)");
    }
}

void Simulator::step() {
    auto& m = *impl_;
    const double half = 0.5 * m.p.dt;
    const auto ud = static_cast<std::size_t>(m.D);
    m.kick(half, false);
    m.drift();
    // The velocities predicted for the end of the step, then the densities and the noise.
    const double invm = 1 / m.p.mass;
    m.each(m.n * ud, [&](std::size_t k) {
        m.u[k] = m.v[k] + half * (m.F[k] * invm + m.body_force(k / ud, k % ud));
    });
    m.density_pass(true);
    m.state_pass(half); // at the energies predicted for the end of the step
    if (m.p.fluctuations) {
        const std::size_t S = m.pre_width();
        m.each(m.n, [&](std::size_t i) {
            for (std::size_t a = 0; a < ud; ++a)
                m.u[i * ud + a] += m.pre[i * S + 1 + a] * invm;
        });
    }
    m.force_pass();
    m.kick(half, true);
    if (m.p.stress) {
        const auto K = m.kinetic_tensor();
        for (std::size_t c = 0; c < 9; ++c)
            m.helfand[c] +=
                m.p.dt * (K[c] + m.virial_force[c]) + (m.p.fluctuations ? m.virial_noise[c] : 0.0);
    }
    ++m.step;
    m.check_finite();
}

std::array<double, 9> Simulator::Impl::kinetic_tensor() const {
    std::array<double, 9> K{};
    const auto ud = static_cast<std::size_t>(D);
    for (std::size_t i = 0; i < n; ++i) {
        const double* vi = &v[i * ud];
        for (std::size_t a = 0; a < ud; ++a)
            for (std::size_t b = 0; b < ud; ++b)
                K[3 * a + b] += p.mass * vi[a] * vi[b];
    }
    return K;
}

std::array<double, 9> Simulator::pressure_tensor() const {
    const auto& m = *impl_;
    if (!m.p.stress) throw InputError("the pressure tensor needs Parameters::stress");
    auto P = m.kinetic_tensor();
    double V = m.p.box[0] * m.p.box[1] * (m.D == 3 ? m.p.box[2] : 1.0);
    for (std::size_t c = 0; c < 9; ++c)
        P[c] = (P[c] + m.virial_force[c]) / V;
    return P;
}

std::array<double, 9> Simulator::helfand_moments() const {
    if (!impl_->p.stress) throw InputError("the Helfand moments need Parameters::stress");
    return impl_->helfand;
}

Thermo Simulator::thermo() const {
    const auto& m = *impl_;
    Thermo t;
    const auto ud = static_cast<std::size_t>(m.D);
    double inv_t = 0;
    for (std::size_t i = 0; i < m.n; ++i) {
        for (std::size_t a = 0; a < ud; ++a) {
            const double v = m.v[i * ud + a];
            t.kinetic += 0.5 * m.p.mass * v * v;
            t.momentum[a] += m.p.mass * v;
        }
        if (m.energy) {
            t.internal += m.E[i];
            const double V = 1 / m.d[i];
            t.entropy += m.eos->entropy(m.E[i], V);
            inv_t += 1 / m.eos->state(m.E[i], V).T;
        }
    }
    const double N = static_cast<double>(m.n);
    t.mean_temperature = m.energy ? N / inv_t : m.p.temperature;
    t.kinetic_temperature = 2 * t.kinetic / (m.D * (N - 1));
    return t;
}

template <int Dim> double Simulator::Impl::entropy_production_loop() const {
    constexpr auto ud = static_cast<std::size_t>(Dim);
    const LucyKernel K{p.h, Dim};
    const double visc = 2.0 * (Dim + 2) / (Dim + 3) * p.eta;
    std::vector<double> T(n);
    for (std::size_t i = 0; i < n; ++i)
        T[i] = eos->state(E[i], 1 / d[i]).T;
    double s = 0;
    for (std::size_t i = 0; i < n; ++i)
        for (std::uint32_t k = start[i]; k < start[i + 1]; ++k) {
            const std::size_t j = nbr[k];
            double dx[ud], r2 = 0, v2 = 0, ev = 0;
            for (std::size_t a = 0; a < ud; ++a) {
                dx[a] = box_image(r[i * ud + a] - r[j * ud + a], p.box[a], 1 / p.box[a]);
                r2 += dx[a] * dx[a];
            }
            if (r2 >= p.h * p.h) continue;
            const double rr = std::sqrt(r2);
            for (std::size_t a = 0; a < ud; ++a) {
                const double vij = v[i * ud + a] - v[j * ud + a];
                v2 += vij * vij;
                ev += dx[a] / rr * vij;
            }
            const double omega = -K.dw(rr) / (rr * d[i] * d[j]);
            s += 0.5 * visc * omega * (v2 + ev * ev) * (1 / T[i] + 1 / T[j]) +
                 2 * p.kappa * omega * (T[i] - T[j]) * (T[i] - T[j]) / (T[i] * T[j]);
        }
    return s;
}

double Simulator::entropy_production() const {
    const auto& m = *impl_;
    if (!m.energy) return 0;
    return m.D == 3 ? m.entropy_production_loop<3>() : m.entropy_production_loop<2>();
}

std::size_t Simulator::size() const {
    return impl_->n;
}
std::size_t Simulator::steps_done() const {
    return impl_->step;
}
const Parameters& Simulator::parameters() const {
    return impl_->p;
}
std::size_t Simulator::pairs() const {
    return impl_->npairs;
}
std::size_t Simulator::rebuilds() const {
    return impl_->rebuilds;
}
int Simulator::threads() const {
    return impl_->nthreads;
}

namespace {
// Per-particle values in the caller's order.
std::vector<double> unsort(const std::vector<double>& a, const std::vector<std::uint32_t>& id,
                           std::size_t w) {
    std::vector<double> out(a.size());
    for (std::size_t k = 0; k < id.size() && !a.empty(); ++k)
        std::copy_n(a.begin() + static_cast<std::ptrdiff_t>(k * w), w,
                    out.begin() + static_cast<std::ptrdiff_t>(id[k] * w));
    return out;
}
} // namespace

std::vector<double> Simulator::positions() const {
    return unsort(impl_->r, impl_->id, static_cast<std::size_t>(impl_->D));
}
std::vector<double> Simulator::velocities() const {
    return unsort(impl_->v, impl_->id, static_cast<std::size_t>(impl_->D));
}
std::vector<double> Simulator::energies() const {
    return unsort(impl_->E, impl_->id, 1);
}
std::vector<double> Simulator::densities() const {
    return unsort(impl_->d, impl_->id, 1);
}
std::vector<double> Simulator::temperatures() const {
    const auto& m = *impl_;
    if (!m.energy) return {};
    std::vector<double> T(m.n);
    for (std::size_t i = 0; i < m.n; ++i)
        T[i] = m.eos->state(m.E[i], 1 / m.d[i]).T;
    return unsort(T, m.id, 1);
}

std::size_t Simulator::memory_bytes() const {
    const auto& m = *impl_;
    auto b = [](const auto& a) { return a.capacity() * sizeof(a[0]); };
    std::size_t bytes = sizeof(Impl) + b(m.id) + b(m.r) + b(m.rref) + b(m.v) + b(m.u) + b(m.F) +
                        b(m.E) + b(m.Edot) + b(m.d) + b(m.aux) + b(m.start) + b(m.nbr) +
                        b(m.tbegin) + b(m.acc) + b(m.pre) + b(m.within_range) + b(m.packed);
    for (const auto& w : m.within_pairs)
        bytes += b(w);
    return bytes;
}

// Checkpoint: "CGSIMCK1", the parameters that fix the dynamics, the step, the rebuild count and
// the per-particle arrays in the internal order (with the positions of the last neighbour-list
// rebuild, so that the restarted run lists the same pairs in the same order), then a CRC-32.
namespace {

constexpr char kMagic[8] = {'C', 'G', 'S', 'I', 'M', 'C', 'K', '1'};

// The parameters that fix the dynamics, named for the error when a scene differs.
std::vector<std::pair<const char*, double>> fingerprint(const Parameters& p) {
    return {{"model", static_cast<double>(p.model)},
            {"dim", p.dim},
            {"box x", p.box[0]},
            {"box y", p.box[1]},
            {"box z", p.box[2]},
            {"h", p.h},
            {"mass", p.mass},
            {"eta", p.eta},
            {"kappa", p.kappa},
            {"temperature", p.temperature},
            {"gamma", p.gamma},
            {"repulsion", p.repulsion},
            {"dt", p.dt},
            {"body force x", p.body_force[0]},
            {"body force y", p.body_force[1]},
            {"body force z", p.body_force[2]},
            {"reversed body force", p.reversed_body_force ? 1.0 : 0.0},
            {"fluctuations", p.fluctuations ? 1.0 : 0.0},
            {"gaussian noise", p.gaussian_noise ? 1.0 : 0.0},
            {"seed", static_cast<double>(p.seed)},
            {"stress", p.stress ? 1.0 : 0.0},
            {"skin", p.skin}};
}

} // namespace

void Simulator::write_checkpoint(const std::string& path) const {
    const auto& m = *impl_;
    std::string out(kMagic, 8);
    auto put = [&](const void* data, std::size_t bytes) {
        if (bytes > 0) out.append(static_cast<const char*>(data), bytes);
    };
    auto put_u64 = [&](std::uint64_t x) { put(&x, 8); };
    const auto fp = fingerprint(m.p);
    put_u64(fp.size());
    for (const auto& [name, value] : fp)
        put(&value, 8);
    put_u64(m.n);
    put_u64(m.step);
    put_u64(m.rebuilds);
    put_u64(static_cast<std::uint64_t>(m.nthreads));
    put(m.id.data(), m.n * 4);
    for (const auto* a : {&m.r, &m.rref, &m.v, &m.u, &m.F, &m.E, &m.Edot}) {
        put_u64(a->size());
        put(a->data(), a->size() * 8);
    }
    put(m.aux.data(), m.n * sizeof(Impl::Aux)); // the state the next step's noise takes
    put(m.helfand.data(), 9 * 8);
    put(m.virial_force.data(), 9 * 8);
    const auto crc = static_cast<std::uint32_t>(
        crc32(0, reinterpret_cast<const Bytef*>(out.data()), static_cast<uInt>(out.size())));
    put(&crc, 4);
    const std::string tmp = path + ".part";
    {
        std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
        if (!f) throw FileError(tmp, "cannot write the checkpoint");
        f.write(out.data(), static_cast<std::streamsize>(out.size()));
        if (!f) throw FileError(tmp, "write failed");
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0)
        throw FileError(path, "cannot move the checkpoint into place");
}

int Simulator::checkpoint_threads(const std::string& path) {
    // magic, the fingerprint's length and values, then n, step, rebuilds and the threads.
    std::ifstream f(path, std::ios::binary);
    char magic[8];
    std::uint64_t nfp = 0, threads = 0;
    if (!f.read(magic, 8) || std::memcmp(magic, kMagic, 8) != 0) return 0;
    if (!f.read(reinterpret_cast<char*>(&nfp), 8) || nfp > 1000) return 0;
    f.seekg(static_cast<std::streamoff>(8 * nfp + 24), std::ios::cur);
    if (!f.read(reinterpret_cast<char*>(&threads), 8) || threads > 1u << 20) return 0;
    return static_cast<int>(threads);
}

Simulator Simulator::read_checkpoint(const std::string& path, Parameters p,
                                     std::shared_ptr<const EquationOfState> eos) {
    std::ifstream f(path, std::ios::binary);
    if (!f) throw FileError(path, "cannot open the checkpoint");
    const std::string in((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    auto fail = [&](std::size_t at, const std::string& why) {
        throw FormatError(Place{path, -1, -1, static_cast<std::int64_t>(at)}, why);
    };
    if (in.size() < 12 || std::memcmp(in.data(), kMagic, 8) != 0)
        fail(0, "not a cg simulate checkpoint");
    std::uint32_t crc;
    std::memcpy(&crc, in.data() + in.size() - 4, 4);
    if (crc != static_cast<std::uint32_t>(crc32(0, reinterpret_cast<const Bytef*>(in.data()),
                                                static_cast<uInt>(in.size() - 4))))
        fail(in.size() - 4, "checksum mismatch (a damaged or cut-off checkpoint)");
    std::size_t at = 8;
    auto get = [&](void* data, std::size_t bytes) {
        if (at + bytes > in.size() - 4) fail(at, "ends early");
        if (bytes == 0) return; // an empty array (DPD has no energies): data may be null
        std::memcpy(data, in.data() + at, bytes);
        at += bytes;
    };
    auto get_u64 = [&] {
        std::uint64_t x;
        get(&x, 8);
        return x;
    };
    const auto want = fingerprint(p);
    const std::size_t nfp = get_u64();
    if (nfp != want.size()) fail(8, "written by another version of cg");
    std::vector<double> fp(nfp);
    get(fp.data(), nfp * 8);
    if (fp[0] != want[0].second)
        throw InputError(fmt::format("{}: the checkpoint is of a {} run, the scene asks for {}",
                                     path, model_name(static_cast<Model>(static_cast<int>(fp[0]))),
                                     model_name(p.model)));
    for (std::size_t k = 1; k < nfp; ++k)
        if (fp[k] != want[k].second)
            throw InputError(fmt::format("{}: the checkpoint was written with {} = {:g}, the "
                                         "scene says {:g}",
                                         path, want[k].first, fp[k], want[k].second));
    auto m = std::make_unique<Impl>();
    m->p = p;
    m->eos = std::move(eos);
    m->D = p.dim;
    m->energy = p.model == Model::Sdpd;
    m->n = get_u64();
    m->step = get_u64();
    const auto rebuilds = get_u64();
    get_u64(); // the thread count of the writer (the bits match at the same count)
    m->id.resize(m->n);
    get(m->id.data(), m->n * 4);
    for (auto* a : {&m->r, &m->rref, &m->v, &m->u, &m->F, &m->E, &m->Edot}) {
        const auto len = get_u64();
        if (len > in.size()) fail(at - 8, "a damaged array length");
        a->resize(len);
        get(a->data(), len * 8);
    }
    if (p.model != Model::Dpd && !m->eos)
        throw InputError(model_name(p.model) + " needs an equation of state");
    m->setup();
    get(m->aux.data(), m->n * sizeof(Impl::Aux));
    get(m->helfand.data(), 9 * 8);
    get(m->virial_force.data(), 9 * 8);
    if (at != in.size() - 4) fail(at, "has bytes after the state");
    // The same pair list in the same order: the stable sort leaves the stored (sorted) order.
    const auto r_now = m->r;
    m->r = m->rref;
    m->rebuild(true);
    m->r = r_now;
    m->rebuilds = rebuilds;
    m->density_pass(false);
    return Simulator(std::move(m));
}

} // namespace cg::sim
