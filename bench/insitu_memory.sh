#!/usr/bin/env bash
# Peak resident memory of in-situ self-diffusion (cg gk IN --format lammps-run, bench/in.insitu-lj:
# 2048 LJ atoms, 5000 steps of equilibration, then STEPS steps sampled every 10 from the second
# run), streamed (the default where the frames can be counted before the run) against the same
# analysis with the velocities held whole (--in-memory), at STEPS and at 10 x STEPS. One run each (wall seconds include LAMMPS's own run); the last
# column is the largest difference of D(tau) between the two, relative to its largest value.
# usage: bench/insitu_memory.sh [STEPS [DATA_DIR]]     (default 20000, /tmp/cg-bench: ~12 min)
set -euo pipefail
cd "$(dirname "$0")/.."
source bench/common.sh
steps=${1:-20000} dir=${2:-/tmp/cg-bench} in=$PWD/bench/in.insitu-lj cg=$(readlink -f "$cg")
mkdir -p "$dir" && cd "$dir"
printf '%-8s %-8s %12s %12s %12s %12s %10s\n' steps frames "stream (s)" "stream MB" "whole (s)" \
  "whole MB" "D(tau) same to"
for n in "$steps" $((10 * steps)); do
  args=(gk "$in" --format lammps-run --every 10 --from-run 2 --preset self-diffusion --max-lag 100
    --lammps-args "-var dump 0 -var every 10 -var steps $n -var out none -log none" -q --json)
  /usr/bin/time -f "%e %M" -o t.s "$cg" "${args[@]}" >s.json
  /usr/bin/time -f "%e %M" -o t.w "$cg" "${args[@]}" --in-memory >w.json
  same=$(/usr/bin/python3 -c '
import json, sys
a, b = (json.load(open(f))["results"][0] for f in sys.argv[1:3])
assert a["info"]["memory"].startswith("streamed") and b["info"]["memory"].startswith("held")
a, b = a["columns"]["D"], b["columns"]["D"]
print("%.1e" % max(abs(x - y) / max(map(abs, b)) for x, y in zip(a, b)))' s.json w.json)
  read -r ts ms <t.s
  read -r tw mw <t.w
  printf '%-8s %-8s %12.1f %12s %12.1f %12s %10s\n' "$n" "$((n / 10 + 1))" "$ts" "$((ms / 1024))" \
    "$tw" "$((mw / 1024))" "$same"
done
echo "$(date -u +%F), $(lscpu | sed -n 's/Model name: *//p'), $(nproc) threads"
