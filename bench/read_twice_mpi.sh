#!/usr/bin/env bash
# cg omega (or km) of every atom's z of the 20 000-frame LJ dump of bench/memory.sh (2.4 GB),
# three ways, twice each, alternated: one process holding the series (the default), one process
# reading it twice (--stream-above 0), and mpirun -n 2 (which reads twice, each rank its half of
# the frames both times; km's second reading a lag further). Wall seconds, peak memory (of one
# rank under mpirun), and the largest difference of any column from the series held whole,
# relative to the column's largest value. The dump has no image flags, and under mpirun
# positions are not unwrapped by continuity: km takes z as stored (--unwrap none, folded into
# the box by LAMMPS), a load for the timing and the comparison, not a diffusion coefficient.
# usage: bench/read_twice_mpi.sh [DATA_DIR [omega|km]]     (default /tmp/cg-bench omega)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-/tmp/cg-bench}
source bench/common.sh
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
dump=$dir/lj-mem-20000.dump
[[ -s $dump ]] || { echo "make the dump first: bench/memory.sh $dir" >&2; exit 1; }
cat "$dump" >/dev/null
case ${2:-omega} in
  omega) args=(omega "$dump" --components z --bins 50 -q --json) ;;
  km) args=(km "$dump" --components z --unwrap none --bins 20 --lags 1,2,4 -q --json) ;;
  *) echo "unknown analysis $2 (omega, km)" >&2; exit 1 ;;
esac
for round in 1 2; do
  for mode in held twice mpi2; do
    case $mode in
      held) cmd=("$cg" "${args[@]}") ;;
      twice) cmd=("$cg" "${args[@]}" --stream-above 0) ;;
      mpi2) cmd=(mpirun -n 2 "$cg" "${args[@]}") ;;
    esac
    start=$(date +%s.%N)
    /usr/bin/time -f "%M" -o "$dir/mem.$mode" "${cmd[@]}" >"$dir/out.$mode.json"
    end=$(date +%s.%N)
    printf '%-6s %8.2f s  %6d MB\n' "$mode" "$(echo "$end - $start" | bc)" \
      "$(($(cat "$dir/mem.$mode") / 1024))"
  done
done
/usr/bin/python3 - "$dir" <<'PY'
import json, sys
d = sys.argv[1]
a = json.load(open(f"{d}/out.held.json"))["results"][0]
for m in ("twice", "mpi2"):
    b = json.load(open(f"{d}/out.{m}.json"))["results"][0]
    w = 0.0
    for k, x in a["columns"].items():
        y = b["columns"][k]
        if any(isinstance(u, str) for u in x):
            w = w if x == y else float("inf")
            continue
        big = max((abs(u) for u in x if u is not None), default=0) or 1
        w = max([w] + [abs(u - v) / big for u, v in zip(x, y) if u is not None and v is not None])
    print(f"{m}: the same as held to {w:.1e}")
PY
echo "$(date -u +%F), $(lscpu | sed -n 's/Model name: *//p'), $(nproc) threads"
