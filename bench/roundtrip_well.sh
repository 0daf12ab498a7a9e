#!/bin/bash
# Round trip (a), issue 15: Langevin particles in a double well (real LAMMPS,
# bench/in.roundtrip-well) -> F(x) and D(x) from the MD by each estimator (Green-Kubo per bin,
# its propagator, Kramers-Moyal) -> cg model -> cg sde -> the same kinetics (cg kinetics) on the
# MD and on each model: the correlation time of X, the rates between the wells (x < -0.5 and
# x > 0.5), the variance and the fraction of time in the left well. The exact values (quadrature
# of the 1-D Smoluchowski equation) are the first row.
# The plots of the MD against the models go to out/roundtrip-well.compare-{F,D,rho}.png.
# DRAWS=K models drawn from the fit's errors per D(x) (default 8) give the model's own error.
# Usage: bench/roundtrip_well.sh [PARTICLES] [TIME] [WALKERS]   (defaults 64 1000 128: ~2 min)
# Needs lmp (scripts/setup.sh --test).
set -euo pipefail
cd "$(dirname "$0")/.."
source bench/common.sh
source bench/roundtrip_models.sh
n=${1:-64} T=${2:-1000} walkers=${3:-128}
work=$(mktemp -d /tmp/cg-roundtrip.XXXXXX)
# KEEP=1 keeps the work folder (the MD, the models and their runs) for a look.
if [[ -n ${KEEP:-} ]]; then echo "work folder: $work" >&2; else trap 'rm -rf "$work"' EXIT; fi
now() { date +%s.%N; }
t0=$(now)
lmp -var n "$n" -var steps $((T * 200)) -var seed 4242 -var out "$work/md.dump" \
    -in bench/in.roundtrip-well -log none -screen none
t_md=$(awk "BEGIN{print $(now) - $t0}")
# The scene of data-small/well.toml on this trajectory.
sed -e "s|^file = .*|file = \"$work/md.dump\"|" -e "s|^prefix = .*|prefix = \"$work/md\"|" \
    data-small/well.toml >"$work/md.toml"
t0=$(now)
$cg analyze "$work/md.toml" -q >/dev/null
t_est=$(awk "BEGIN{print $(now) - $t0}")
states=(--states -0.5,0.5)
$cg kinetics "$work/md.dump" --timestep 0.005 --components x "${states[@]}" --json -q \
    -o "$work/md-kin" >"$work/md.kin.json"
roundtrip_models well "$n" "$T" $((2 * T)) "$t_md" "$t_est" green-kubo propagator kramers-moyal
