#!/usr/bin/env bash
# Peak memory and time of cg omega (or drift, km, kinetics) on every atom's z (issue 17): the series
# held whole against streamed (--stream-above 0: read twice in chunks, the range and tau_int
# first, the counts and sums then), at 2 000 and 20 000 frames of the 2048-atom LJ dumps of
# bench/memory.sh (240 MB and 2.4 GB). Medians of 3, warm page cache; "same to" is the largest
# difference of the density (the drift, D2, rho) and its error between the two, relative to the
# largest.
# usage: bench/read_twice.sh [DATA_DIR] [omega|drift|km|kinetics]
#        (default /tmp/cg-bench and omega; bench/memory.sh makes the dumps)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-/tmp/cg-bench}
command=${2:-omega}
case $command in
  omega) columns="density density_error" ;;
  drift) columns="drift_z drift_z_error" ;;
  km) columns="D2_zz D2_zz_error" ;;
  kinetics) columns="rho rho_error" ;;
  *) echo "usage: bench/read_twice.sh [DATA_DIR] [omega|drift|km|kinetics]" >&2; exit 2 ;;
esac
source bench/common.sh
printf '%-8s %8s %12s %10s %12s %10s %10s %16s\n' frames MB "held (s)" "held MB" "stream (s)" \
  "stream MB" "same to" "tau_int (frames)"
for n in 2000 20000; do
  dump=$dir/lj-mem-$n.dump
  [[ -s $dump ]] || { echo "make the dumps first: bench/memory.sh $dir" >&2; exit 1; }
  cat "$dump" >/dev/null
  args=("$command" "$dump" --var position --components z -q --json)
  if [[ $command == kinetics ]]; then args+=(--states 2,4); else args+=(--bins 50); fi
  /usr/bin/time -f "%M" -o "$dir/t.w" "$cg" "${args[@]}" >"$dir/w.json"
  /usr/bin/time -f "%M" -o "$dir/t.s" "$cg" "${args[@]}" --stream-above 0 >"$dir/s.json"
  tw=$(time3 "$cg" "${args[@]}")
  ts=$(time3 "$cg" "${args[@]}" --stream-above 0)
  same=$(/usr/bin/python3 -c '
import json, sys
a, b = (json.load(open(f))["results"][0] for f in sys.argv[1:3])
w = 0.0
for k in sys.argv[3].split():
    x, y = a["columns"][k], b["columns"][k]
    big = max(abs(u) for u in x if u is not None)
    w = max([w] + [abs(u - v) / big if None not in (u, v) else (0 if u == v else 1e300)
                   for u, v in zip(x, y)])
print("%.1e %s" % (w, b["scalars"].get("tau_int_frames", "-")))' "$dir/w.json" "$dir/s.json" "$columns")
  read -r mw <"$dir/t.w"
  read -r ms <"$dir/t.s"
  printf '%-8s %8s %12.2f %10s %12.2f %10s %10s %16s\n' "$n" \
    "$(($(stat -L -c %s "$dump") / 1000000))" "$tw" "$((mw / 1024))" "$ts" "$((ms / 1024))" \
    ${same}
done
echo "$(date -u +%F), $(lscpu | sed -n 's/Model name: *//p'), $(nproc) threads"
