#!/usr/bin/env bash
# Strong scaling of cg gk --preset self-diffusion, cg omega and cg km over MPI ranks (issue 17,
# part 2) on the 20 000-frame, 2.4 GB dump of bench/memory.sh (2048 LJ atoms): one process with
# 1 and with all threads, then mpirun -n 1 .. nproc with one thread per rank. Medians of 3, warm
# page cache; the last column is the largest difference from the one-process result, relative.
# usage: bench/mpi.sh [DATA_DIR [DUMP [ANALYSES]]]   (default /tmp/cg-bench, its lj-mem-20000.dump
# that bench/memory.sh makes, and "gk omega km"; a shorter DUMP fits the page cache)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-/tmp/cg-bench}
source bench/common.sh
dump=${2:-$dir/lj-mem-20000.dump}
analyses=${3:-gk omega km}
[[ -s $dump ]] || { echo "make the dump first: bench/memory.sh $dir" >&2; exit 1; }
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
cat "$dump" >/dev/null
# The largest relative difference of any numeric column from the one-process result.
diff_all() { /usr/bin/python3 -c '
import json, sys
a, b = (json.load(open(f))["results"][0]["columns"] for f in sys.argv[1:3])
w = 0.0
for k, x in a.items():
    if any(isinstance(v, str) for v in x): continue
    big = max((abs(v) for v in x if v is not None), default=0) or 1
    w = max([w] + [abs(u - v) / big for u, v in zip(x, b[k]) if u is not None and v is not None])
print("%.1e" % w)' "$dir/one.json" "$1"; }
# One table: cg ARGS... by one process on 1 and on all threads, then by 1 .. nproc ranks.
scaling() {
  "$cg" "$@" >"$dir/one.json"
  local t1 tn t n
  t1=$(OMP_NUM_THREADS=1 time3 "$cg" "$@")
  tn=$(time3 "$cg" "$@")
  echo
  printf '%-28s %10s %10s %12s\n' "cg $1" "wall (s)" speed-up "same to"
  printf '%-28s %10.2f %10s %12s\n' "1 process, 1 thread" "$t1" 1.00 ""
  printf '%-28s %10.2f %10.2f %12s\n' "1 process, $(nproc) threads" "$tn" "$(awk "BEGIN{print $t1 / $tn}")" ""
  for n in $(seq 1 "$(nproc)"); do
    t=$(OMP_NUM_THREADS=1 time3 mpirun -n "$n" "$cg" "$@")
    OMP_NUM_THREADS=1 mpirun -n "$n" "$cg" "$@" >"$dir/mpi.json"
    printf '%-28s %10.2f %10.2f %12s\n' "mpirun -n $n, 1 thread each" "$t" \
      "$(awk "BEGIN{print $t1 / $t}")" "$(diff_all "$dir/mpi.json")"
  done
}
# The self-diffusion shares its time blocks. The other analyses share the reading: each rank
# maps its share of the frames, rank 0 joins the coarse-grained series and runs the estimator:
# the z of every atom folded into the box (omega: the series is per atom, 330 MB gathered) and
# the distance between two atoms (km: one number a frame).
for a in $analyses; do
  case $a in
    gk) scaling gk "$dump" --preset self-diffusion --timestep 0.005 --max-lag 100 -q --json ;;
    omega) scaling omega "$dump" --var position --components z --bins 50 -q --json ;;
    km) scaling km "$dump" --var distance --select "id 1" --select-b "id 2" --timestep 0.005 \
      --bins 10 -q --json ;;
    *) echo "unknown analysis $a (gk, omega, km)" >&2; exit 1 ;;
  esac
done
echo "$(date -u +%F), $(lscpu | sed -n 's/Model name: *//p'), $(nproc) cores"
