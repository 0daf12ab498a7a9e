"""Writes the benchmark's trr from the benchmark dump with MDAnalysis (positions + velocities).

usage: /usr/bin/python3 make_io_data.py IN.dump OUT.trr
"""
import sys
import warnings

warnings.simplefilter("ignore")
import MDAnalysis as mda  # noqa: E402

u = mda.Universe(sys.argv[1], format="LAMMPSDUMP", topology_format="LAMMPSDUMP")
with mda.Writer(sys.argv[2], u.atoms.n_atoms) as w:
    for ts in u.trajectory:
        w.write(u.atoms)
