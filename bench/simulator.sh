#!/usr/bin/env bash
# Speed of the particle simulator per model variant (27 000 particles, ~60 neighbours within h,
# 1 and 2 threads) beside LAMMPS lj/cut on 27 436 atoms with ~55 neighbours within its cutoff
# (Debian's lmp, one thread) run in the same job as the yardstick: the ratio to lj/cut carries
# the figures to another machine. Usage: bench/simulator.sh [steps per timed stretch (30)]
set -euo pipefail
cd "$(dirname "$0")/.."
source bench/common.sh
steps=${1:-30}
bin=build/release/bench/cg_bench_simulator
[[ -x $bin ]] || { echo "build first: scripts/setup.sh" >&2; exit 1; }
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

echo "== cg simulator, one thread"
OMP_NUM_THREADS=1 "$bin" 30 "$steps" 1 | tee "$tmp/one"
echo "== cg simulator, two threads"
"$bin" 30 "$steps" 2 | tee "$tmp/two"

echo "== LAMMPS lj/cut (the yardstick), one thread, median of 3"
for _ in 1 2 3; do
  OMP_NUM_THREADS=1 lmp -in bench/in.yardstick-lj -log none -screen "$tmp/lmp.out" >/dev/null
  steps_s=$(grep Performance "$tmp/lmp.out" | tail -1 | sed -E 's/.* ([0-9.]+) timesteps\/s.*/\1/')
  atoms=$(grep -m1 -oE 'with [0-9]+ atoms' "$tmp/lmp.out" | grep -oE '[0-9]+')
  awk -v s="$steps_s" -v n="$atoms" 'BEGIN{printf "%.4g\n", s * n}'
done | median > "$tmp/lj"
lj=$(cat "$tmp/lj")
echo "lj/cut: $lj atom-steps/s"

echo
echo "== ratios (particle-steps/s over lj/cut's atom-steps/s; LAMMPS figures quoted in issue 6"
echo "   for a machine like this one: sdpd/taitwater/isothermal 2.3e5, sph/taitwater/morris 2.7e6)"
awk -v lj="$lj" 'FNR > 1 {printf "%-30s %2s threads  %10.3g  %6.3f x lj/cut\n", $1, $2, $5, $5 / lj}' \
  "$tmp/one" "$tmp/two"
awk -v lj="$lj" 'BEGIN {printf "%-30s %2s threads  %10.3g  %6.3f x lj/cut\n%-30s %2s threads  %10.3g  %6.3f x lj/cut\n",
  "LAMMPS sdpd isothermal (quoted)", 1, 2.3e5, 2.3e5 / lj, "LAMMPS sph morris (quoted)", 1, 2.7e6, 2.7e6 / lj}'
