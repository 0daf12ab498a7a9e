// cg-tpr-dump FILE.tpr: prints the atoms of a GROMACS run input file for cg (one line each).
// It runs as its own process because libgromacs ends the process on a file it cannot read: cg
// starts this helper, so a bad .tpr gives cg an error message instead of ending it.
#include <gromacs/fileio/confio.h>
#include <gromacs/pbcutil/pbc.h>
#include <gromacs/topology/atoms.h>
#include <gromacs/topology/topology.h>

#include <algorithm>
#include <cstdio>
#include <vector>

#include <sys/resource.h>
#include <sys/stat.h>

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: cg-tpr-dump FILE.tpr\n");
        return 2;
    }
    // A damaged count in the file can make libgromacs allocate and zero tens of GB (a flipped
    // byte of data-small/lj.tpr took 97 s): the address space is capped at 4 GB or 2000 times
    // the file, whichever is more, so that such a file fails fast instead.
    struct stat st;
    if (stat(argv[1], &st) == 0) {
        const rlim_t size = static_cast<rlim_t>(st.st_size);
        const rlim_t cap = std::max<rlim_t>(rlim_t{4} << 30, size * 2000);
        const struct rlimit limit { cap, cap };
        setrlimit(RLIMIT_AS, &limit);
    }
    t_topology top;
    PbcType pbc;
    matrix box;
    rvec* x = nullptr;
    rvec* v = nullptr;
    read_tps_conf(argv[1], &top, &pbc, &x, &v, box, FALSE);
    const t_atoms& a = top.atoms;
    std::vector<int> molecule(static_cast<std::size_t>(a.nr), 0);
    for (int m = 0; m < top.mols.nr; ++m)
        for (int i = top.mols.index[m]; i < top.mols.index[m + 1]; ++i)
            molecule[static_cast<std::size_t>(i)] = m + 1;
    std::printf("cg-tpr 1\nnatoms %d\n", a.nr);
    std::printf("box");
    for (auto& row : box)
        for (real c : row)
            std::printf(" %.9g", static_cast<double>(c));
    std::printf("\n");
    for (int i = 0; i < a.nr; ++i) {
        const t_atom& at = a.atom[i];
        std::printf("atom %.9g %.9g %d %d %d %s %s\n", static_cast<double>(at.m),
                    static_cast<double>(at.q), static_cast<int>(at.type), a.resinfo[at.resind].nr,
                    molecule[static_cast<std::size_t>(i)], *a.atomname[i],
                    *a.resinfo[at.resind].name);
    }
    std::printf("end\n");
    done_top(&top);
    return 0;
}
