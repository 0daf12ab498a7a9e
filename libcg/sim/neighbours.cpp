// The Verlet list within h + skin from a cell list, rebuilt when a particle has moved skin/2;
// the particles sorted by cell at each rebuild.
#include "sim/pair_kernels.hpp"
#include "sim/simulator_impl.hpp"

#include "core/error.hpp"

#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>

namespace cg::sim {

using namespace kernels;
using namespace detail;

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

} // namespace cg::sim
