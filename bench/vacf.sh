#!/usr/bin/env bash
# End to end self-diffusion from a ~300 MB LAMMPS dump (2048 LJ atoms x 2500 frames, x and v,
# a frame every 10 steps, 125 tau): read, VACF of all atoms over all origins, running integral, plateau and
# error. cg gk --preset self-diffusion against an MDAnalysis + numpy FFT script doing the same
# (bench/mdanalysis_vacf.py), median of 3 runs each, warm page cache. Also the correlation kernel
# alone against a bare FFTW forward + inverse (bench/kernels.cpp).
# usage: bench/vacf.sh [DATA_DIR]     (default /tmp/cg-bench; the dump is made once, ~1 min)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-/tmp/cg-bench}
mkdir -p "$dir"
source bench/common.sh
dump=$dir/lj-vacf.dump
if [[ ! -s $dump ]]; then
  lmp -var every 10 -var steps 24990 -var out "$dump" -in bench/in.vacf-lj -log none -screen none
fi
cat "$dump" >/dev/null
args=(gk "$dump" --preset self-diffusion --timestep 0.005 --max-lag 100 --blocks 10 -q)
"$cg" "${args[@]}" --json | /usr/bin/python3 -c '
import json, sys
r = json.load(sys.stdin)["results"][0]
s = r["scalars"]
f = lambda v: "none" if v is None else "%.5f" % v
print("cg D = %s +- %s (%s), spectral %s +- %s" % (f(s["D_plateau"]), f(s["D_plateau_error"]), r["info"]["D_flag"], f(s["D_spectral"]), f(s["D_spectral_error"])))'
/usr/bin/python3 bench/mdanalysis_vacf.py "$dump" 0.05 100
tc=$(time3 "$cg" "${args[@]}")
t1=$(OMP_NUM_THREADS=1 time3 "$cg" "${args[@]}")
tp=$(time3 /usr/bin/python3 bench/mdanalysis_vacf.py "$dump" 0.05 100)
printf '%-28s %8s %10s %12s %14s %8s\n' task MB "cg (s)" "cg 1 thread" "MDA+numpy (s)" ratio
printf '%-28s %8s %10.3f %12.3f %14.3f %7.1fx\n' "self-diffusion, VACF" "$(( $(stat -c %s "$dump") / 1000000 ))" "$tc" "$t1" "$tp" "$(awk "BEGIN{print $tp / $tc}")"
echo "ratio = MDAnalysis+numpy / cg with $(nproc) threads; $(date -u +%F), $(lscpu | sed -n 's/Model name: *//p')"
OMP_NUM_THREADS=1 build/release/bench/cg_bench_kernels "$dir/samples.bin" | grep correlation
