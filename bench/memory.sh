#!/usr/bin/env bash
# Peak resident memory and wall time of cg gk --preset self-diffusion, streamed (the default for
# a trajectory) against the same analysis with the series held whole (--in-memory), on the
# 2048-atom LJ dump of
# bench/vacf.sh at 2 000 and 20 000 frames (x and v every 10 steps; 240 MB and 2.4 GB), by both
# routes: the largest difference of the running integrals D(tau) of the two, relative to its
# largest value, is the last column. Warm page cache; times are medians of 3 runs.
# usage: bench/memory.sh [DATA_DIR]     (default /tmp/cg-bench; the dumps take ~7 min once)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-/tmp/cg-bench}
mkdir -p "$dir"
source bench/common.sh
for n in 2000 20000; do
  dump=$dir/lj-mem-$n.dump
  [[ -s $dump ]] || lmp -var every 10 -var steps $((n * 10 - 10)) -var out "$dump" \
    -in bench/in.vacf-lj -log none -screen none
done
printf '%-10s %-12s %8s %14s %12s %14s %12s %10s\n' frames route MB "stream (s)" "stream MB" \
  "whole (s)" "whole MB" "D(tau) same to"
for n in 2000 20000; do
  dump=$dir/lj-mem-$n.dump
  cat "$dump" >/dev/null
  for route in green-kubo einstein; do
    args=(gk "$dump" --preset self-diffusion --timestep 0.005 --max-lag 100 --route "$route" -q --json)
    /usr/bin/time -f "%M" -o "$dir/t.s" "$cg" "${args[@]}" >"$dir/s.json"
    /usr/bin/time -f "%M" -o "$dir/t.w" "$cg" "${args[@]}" --in-memory >"$dir/w.json"
    ts=$(time3 "$cg" "${args[@]}")
    tw=$(time3 "$cg" "${args[@]}" --in-memory)
    same=$(/usr/bin/python3 -c '
import json, sys
a, b = (json.load(open(f))["results"][0]["columns"]["D"] for f in sys.argv[1:3])
print("%.1e" % max(abs(x - y) / max(map(abs, b)) for x, y in zip(a, b)))' "$dir/s.json" "$dir/w.json")
    read -r ms <"$dir/t.s"
    read -r mw <"$dir/t.w"
    printf '%-10s %-12s %8s %14s %12s %14s %12s %10s\n' "$n" "$route" \
      "$(($(stat -L -c %s "$dump") / 1000000))" "$(printf %.2f "$ts")" "$((ms / 1024))" \
    "$(printf %.2f "$tw")" "$((mw / 1024))" "$same"
  done
done
echo "$(date -u +%F), $(lscpu | sed -n 's/Model name: *//p'), $(nproc) threads"
