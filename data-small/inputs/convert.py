"""Converts the LAMMPS run in this folder to GROMACS and H5MD files with MDAnalysis.

MDAnalysis takes LAMMPS lengths as angstrom and velocities as angstrom/ps, and its GROMACS
writers convert to nm and nm/ps: here 1 sigma = 0.1 nm and 1 sigma/tau = 0.1 nm/ps in lj.trr,
lj.xtc and lj.gro, whose times are frame numbers (MDAnalysis gives dumps no time). lj.h5md keeps
the LJ values, without unit attributes. Run from data-small/: /usr/bin/python3 inputs/convert.py
"""
import warnings

warnings.simplefilter("ignore")
import MDAnalysis as mda  # noqa: E402

u = mda.Universe("lj.data", "lj.dump", topology_format="DATA", format="LAMMPSDUMP",
                 atom_style="id type x y z")
u.add_TopologyAttr("name", ["LJ"] * u.atoms.n_atoms)
u.add_TopologyAttr("resname", ["LJ"] * len(u.residues))

with mda.Writer("lj.trr", u.atoms.n_atoms) as w:
    for ts in u.trajectory:
        w.write(u.atoms)
# H5MD keeps the LJ values as they are (no unit attributes): convert_units=False.
with mda.Writer("lj.h5md", u.atoms.n_atoms, velocities=True, positions=True, convert_units=False) as w:
    for ts in u.trajectory:
        w.write(u.atoms)
u.trajectory[0]
u.atoms.write("lj.gro")
