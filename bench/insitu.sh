#!/usr/bin/env bash
# In-situ analysis against the dump route, on one LAMMPS input (bench/in.insitu-lj: 2048 LJ
# atoms, 5000 steps of equilibration, then STEPS steps sampled every 10):
#   lmp alone                  LAMMPS's own run time, nothing written
#   lmp, run ... every 10 NULL LAMMPS's own way of running in pieces (the yardstick of cg's)
#   lmp writing the dump       the dump route's first half (x, v every 10 steps; its size)
#   cg gk on that dump         its second half (self-diffusion, the equilibration left out)
#   cg gk in-situ              the same analysis, LAMMPS run inside cg, no dump
#   cg in-situ, one atom's x   LAMMPS run in pieces, one atom taken each piece: the cost of
#                              running in pieces and taking the state, nearly without analysis
# Times are wall seconds, medians of 3 runs; the last column compares D of the two routes.
# usage: bench/insitu.sh [STEPS [DATA_DIR]]     (default 20000 steps, /tmp/cg-bench)
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-20000}
dir=${2:-/tmp/cg-bench}
mkdir -p "$dir"
source bench/common.sh
cg=$(readlink -f "$cg")
in=$PWD/bench/in.insitu-lj
dump=$dir/insitu-$steps.dump
cd "$dir"
vars=(-var every 10 -var steps "$steps" -var out "$dump")
lmp_alone=$(time3 lmp -var dump 0 "${vars[@]}" -in "$in" -log none -screen none)
sed 's/^run \( *\)\([^ ]*\)$/run \1\2 every 10 NULL/' "$in" >in.pieces
lmp_pieces=$(time3 lmp -var dump 0 "${vars[@]}" -in in.pieces -log none -screen none)
lmp_dump=$(time3 lmp -var dump 1 "${vars[@]}" -in "$in" -log none -screen none)
gk=(--preset self-diffusion --max-lag 100)
cg_dump=$(time3 "$cg" gk "$dump" --timestep 0.005 "${gk[@]}")
# In-situ from the second run: the frames the dump holds (steps 5000 to the end, every 10),
# counted before the run, so both routes stream the velocities.
own=(--format lammps-run --every 10 --from-run 2 --lammps-args "-var dump 0 -var every 10 -var steps $steps -var out none -log none")
cg_insitu=$(time3 "$cg" gk "$in" "${own[@]}" "${gk[@]}")
cg_pieces=$(time3 "$cg" omega "$in" "${own[@]}" --var position --select "id 1" --components x)
"$cg" gk "$dump" --timestep 0.005 "${gk[@]}" --json -q >dump.json
"$cg" gk "$in" "${own[@]}" "${gk[@]}" --json -q >insitu.json
same=$(/usr/bin/python3 -c '
import json, sys
a, b = (json.load(open(f))["results"][0]["scalars"]["D_value"] for f in sys.argv[1:3])
print("%.6f %.6f" % (a, b))' dump.json insitu.json)
mb=$(($(stat -c %s "$dump") / 1000000))
printf '%-34s %10s\n' "2048 LJ atoms, $steps steps (+5000)" "seconds"
printf '%-34s %10.2f\n' "lmp alone" "$lmp_alone"
printf '%-34s %10.2f   (+%.0f %%)\n' "lmp, run ... every 10 NULL" "$lmp_pieces" \
  "$(awk "BEGIN{print 100 * ($lmp_pieces / $lmp_alone - 1)}")"
printf '%-34s %10.2f   (dump: %s MB)\n' "lmp writing the dump" "$lmp_dump" "$mb"
printf '%-34s %10.2f\n' "cg gk on the dump" "$cg_dump"
printf '%-34s %10.2f\n' "dump route, total" "$(awk "BEGIN{print $lmp_dump + $cg_dump}")"
printf '%-34s %10.2f\n' "cg gk in-situ" "$cg_insitu"
printf '%-34s %10.2f   (pieces: +%.0f %% on lmp alone)\n' "cg in-situ, one atom's x" "$cg_pieces" \
  "$(awk "BEGIN{print 100 * ($cg_pieces / $lmp_alone - 1)}")"
printf 'D (dump route, in-situ): %s\n' "$same"
