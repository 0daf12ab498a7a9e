#!/usr/bin/env bash
# Regenerates every file in data-small/ from inputs/ (LAMMPS runs with fixed seeds, then
# conversions with MDAnalysis and GROMACS tools). Needs lammps, gromacs, python3-mdanalysis and
# python3-h5py (scripts/setup.sh installs them). README.md says what each file is.
set -euo pipefail
cd "$(dirname "$0")"
lmp -in inputs/in.lj -log none -screen none
lmp -in inputs/in.triclinic -log none -screen none
lmp -in inputs/in.well -log none -screen none
/usr/bin/python3 inputs/convert.py
export GMX_MAXBACKUP=-1
gmx -quiet trjconv -f lj.trr -o lj.xtc 2>/dev/null <<<"0"
printf '[ first-three ]\n1 2 3\n[ pair ]\n10 200\n' > lj.ndx
gmx -quiet traj -f lj.trr -s lj.gro -n lj.ndx -ox lj-coords.xvg 2>/dev/null <<<"0"
gmx -quiet grompp -f inputs/lj.mdp -c lj.gro -p inputs/lj.top -o lj.tpr -po /tmp/cg-mdout.mdp >/dev/null 2>&1
rm -f \#*
