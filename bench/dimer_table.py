"""Inputs of round trip (b) (bench/in.roundtrip-dimer): the dimer's bond as a LAMMPS bond table
(keyword DIMER: LJ with epsilon 2.5, sigma 1, cut at 2.5 and shifted to 0 there, flat to
r = 3, then 50 (r - 3)^2), and the start, a LAMMPS data file: an fcc lattice of 5^3 cells at
rho* = 0.8442 (500 atoms) in which eight nearest-neighbour pairs, spread over the box, are the
dimers (types 2 and 3, molecules 1-8, one bond each); every other atom is solvent (type 1,
molecule 0). usage: dimer_table.py TABLE DATA"""
import sys

eps, rc, wall, k = 2.5, 2.5, 3.0, 50.0


def u(r):
    lj = lambda x: 4 * eps * (x ** -12 - x ** -6)
    e = lj(r) - lj(rc) if r < rc else 0.0
    return e + (k * (r - wall) ** 2 if r > wall else 0.0)


def f(r):
    e = 4 * eps * (12 * r ** -13 - 6 * r ** -7) if r < rc else 0.0
    return e - (2 * k * (r - wall) if r > wall else 0.0)


n, lo, hi = 2000, 0.6, 4.0
with open(sys.argv[1], "w") as out:
    out.write("# round trip (b): the dimer's bond\n\nDIMER\nN %d\n\n" % n)
    for i in range(n):
        r = lo + (hi - lo) * i / (n - 1)
        out.write("%d %.8g %.10g %.10g\n" % (i + 1, r, u(r), f(r)))

cells, a = 5, (4 / 0.8442) ** (1 / 3)
basis = [(0, 0, 0), (0.5, 0.5, 0), (0.5, 0, 0.5), (0, 0.5, 0.5)]
atoms = [[(i + bx) * a, (j + by) * a, (kk + bz) * a] for i in range(cells) for j in range(cells)
         for kk in range(cells) for bx, by, bz in basis]
types, mols, bonds = [1] * len(atoms), [0] * len(atoms), []
for m, cell in enumerate((0, 15, 31, 46, 62, 78, 93, 109)):
    i, j = 4 * cell, 4 * cell + 1  # basis atoms 0 and 1 of the cell: a / sqrt(2) apart
    types[i], types[j], mols[i], mols[j] = 2, 3, m + 1, m + 1
    bonds.append((i + 1, j + 1))
L = cells * a
with open(sys.argv[2], "w") as out:
    out.write(f"round trip (b): 8 dimers in an LJ liquid\n\n{len(atoms)} atoms\n{len(bonds)} bonds\n"
              f"3 atom types\n1 bond types\n\n0 {L:.10g} xlo xhi\n0 {L:.10g} ylo yhi\n0 {L:.10g} zlo zhi\n\n"
              "Masses\n\n1 1\n2 1\n3 1\n\nAtoms # bond\n\n")
    for n_, (x, y, z) in enumerate(atoms):
        out.write(f"{n_ + 1} {mols[n_]} {types[n_]} {x:.10g} {y:.10g} {z:.10g}\n")
    out.write("\nBonds\n\n")
    for b, (i, j) in enumerate(bonds):
        out.write(f"{b + 1} 1 {i} {j}\n")
