#!/usr/bin/env bash
# The long validation run of issue 4: LJ at rho* = 0.8442, T* = 0.722 (N = 1372), 3000 tau with
# the pressure tensor every step and 150 atoms' x, v every 5 steps (~7 min of lmp, ~1 GB in
# DIR), then bench/lj_validation.py. usage: bench/lj_validation.sh [DIR]   (default /tmp/cg-lj)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-/tmp/cg-lj}
mkdir -p "$dir"
source bench/common.sh
if [[ ! -s $dir/pressure.ave ]] || ! grep -q "Total wall time" "$dir/log.lammps" 2>/dev/null; then
  lmp -var steps 600000 -var dir "$dir" -in tests/inputs/lj_transport.lmp -log "$dir/log.lammps" -screen none
fi
/usr/bin/python3 bench/lj_validation.py "$cg" "$dir"
