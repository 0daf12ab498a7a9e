#!/bin/bash
# Round trip (b), issue 15: a distance in a liquid. Eight dimers in an LJ liquid (real LAMMPS,
# bench/in.roundtrip-dimer: 500 atoms, the dimer's atoms bound by an LJ well of 2.5 kT) -> F(r)
# (its histogram holds the 4 pi r^2 of the volume element) and D(r) (Green-Kubo per bin, the
# propagator) with cg analyze on the distance within each dimer -> cg model -> cg sde in r ->
# the same measurements on both: the distribution of r (chi^2 per bin), the correlation time of
# r, and the rates between contact (r < 1.3) and the separated state (r > 1.7; the barrier between is at 1.45).
# The plots go to out/roundtrip-dimer.compare-{F,D,rho}.png.
# DRAWS=K models drawn from the fit's errors per D(x) (default 8) give the model's own error.
# Usage: bench/roundtrip_dimer.sh [TIME] [WALKERS]   (defaults 2000 256: about 6 minutes)
# Needs lmp (scripts/setup.sh --test).
set -euo pipefail
cd "$(dirname "$0")/.."
source bench/common.sh
source bench/roundtrip_models.sh
T=${1:-2000} walkers=${2:-256}
work=$(mktemp -d /tmp/cg-roundtrip.XXXXXX)
# KEEP=1 keeps the work folder (the MD, the models and their runs) for a look.
if [[ -n ${KEEP:-} ]]; then echo "work folder: $work" >&2; else trap 'rm -rf "$work"' EXIT; fi
now() { date +%s.%N; }
/usr/bin/python3 bench/dimer_table.py "$work/dimer.table" "$work/dimer.data"
t0=$(now)
lmp -var steps $((T * 200)) -var seed 4242 -var out "$work/md.dump" -var table "$work/dimer.table" \
    -var data "$work/dimer.data" -in bench/in.roundtrip-dimer -log none -screen none
t_md=$(awk "BEGIN{print $(now) - $t0}")
var=(--var distance --select "type 2" --select-b "type 3" --per-molecule)
cat >"$work/md.toml" <<TOML
[input]
file = "$work/md.dump"
timestep = 0.005
[variable]
kind = "distance"
select = "type 2"
select_b = "type 3"
per_molecule = true
[histogram]
bins = 40
range = [0.8, 3.4]
kT = 1.0
[propagator]
bins = 20
range = [0.8, 3.4]
lags = [20, 40, 80]
[green_kubo]
max_lag = 200
conditional = true
bins = 10
range = [0.9, 3.3]
[output]
prefix = "$work/md"
TOML
t0=$(now)
$cg analyze "$work/md.toml" -q >/dev/null
t_est=$(awk "BEGIN{print $(now) - $t0}")
states=(--states 1.3,1.7)
$cg kinetics "$work/md.dump" --timestep 0.005 "${var[@]}" "${states[@]}" --json -q \
    -o "$work/md-kin" >"$work/md.kin.json"
$cg omega "$work/md.dump" --timestep 0.005 "${var[@]}" --bins 26 --range 0.8:3.4 --json -q \
    >"$work/md-omega.json"
# The MD cost is per dimer: all 500 atoms are simulated for the 8 dimers.
omega_bins=(--bins 26 --range 0.8:3.4)
roundtrip_models dimer 8 "$T" "$T" "$t_md" "$t_est" green-kubo propagator
