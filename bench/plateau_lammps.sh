#!/bin/bash
# The plateau-problem matrix on trajectories LAMMPS wrote (issue 14): Langevin particles in a
# double well (bench/in.plateau-well: fix langevin + fix addforce), across the barrier dU (kT)
# and the friction gamma = 1/damp, SEEDS runs each. For each regime: the flags, the headline
# D_value's bias against the exact D = 1/gamma and the fraction of runs within 1 and 2 of its own
# sigma, and the same for the plateau alone. gamma x in-well relaxation time = gamma^2 / (8 dU).
# Usage: bench/plateau_lammps.sh [SEEDS] (default 10). Needs lmp (scripts/setup.sh --test).
set -euo pipefail
cd "$(dirname "$0")/.."
source bench/common.sh
seeds=${1:-10}
work=$(mktemp -d /tmp/cg-plateau.XXXXXX)
trap 'rm -rf "$work"' EXIT
for dU in 1 2 4; do
  for gamma in 5 10 20 40; do
    damp=$(awk "BEGIN{print 1/$gamma}")
    # lags over about twice the in-well relaxation time gamma / (8 dU), frames of 0.025
    lag=$(awk "BEGIN{l=int(2*$gamma/(8*$dU)/0.025+0.999); if(l<40)l=40; if(l>800)l=800; print l}")
    for ((s = 1; s <= seeds; s++)); do
      dump=$work/w.dump
      lmp -var dU "$dU" -var damp "$damp" -var seed $((1000 + s)) -var out "$dump" \
          -in bench/in.plateau-well -log none -screen none
      $cg gk "$dump" --timestep 0.005 --components x --max-lag "$lag" --json -q >"$work/r.$s.json"
    done
    /usr/bin/python3 - "$dU" "$gamma" "$lag" "$work" "$seeds" <<'PY'
import collections, json, sys
dU, gamma, lag, work, seeds = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3], sys.argv[4], int(sys.argv[5])
D = 1 / gamma
flags, rows = collections.Counter(), {"value": [], "plateau": []}
model = short = 0
for s in range(1, seeds + 1):
    r = json.load(open(f"{work}/r.{s}.json"))["results"][0]
    flags[r["info"]["D_flag"]] += 1
    model += r["info"]["D_headline"].startswith("model")
    short += r["info"]["D_headline"].startswith("short-time")
    for k in rows:
        v, e = r["scalars"][f"D_{k}"], r["scalars"][f"D_{k}_error"]
        if v is not None and e:
            rows[k].append((v, e))
def stats(xs):
    if not xs:
        return "     -      -      -"
    bias = sum(v / D - 1 for v, _ in xs) / len(xs)
    c1 = sum(abs(v - D) <= e for v, e in xs) / len(xs)
    c2 = sum(abs(v - D) <= 2 * e for v, e in xs) / len(xs)
    return f"{100 * bias:+6.1f}% {100 * c1:5.0f}% {100 * c2:5.0f}%"
f = " ".join(f"{k} {n}" for k, n in sorted(flags.items()))
print(f"{dU:4g} {gamma:6g} {gamma * gamma / (8 * dU):8.1f} {lag:>6} | {f:34s} | {stats(rows['value'])} | "
      f"{stats(rows['plateau'])} | headline: short-time {short}, model {model}, of {seeds}", flush=True)
PY
  done
done
