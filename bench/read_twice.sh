#!/usr/bin/env bash
# Peak memory and time of cg omega (or drift, km, kinetics) on every atom's z (issue 17): the series
# held whole against streamed (--stream-above 0: read twice in chunks, the range and tau_int
# first, the counts and sums then), at 2 000 and 20 000 frames of the 2048-atom LJ dumps of
# bench/memory.sh (240 MB and 2.4 GB). Medians of 3, warm page cache; "same to" is the largest
# difference of the density (the drift, D2, rho) and its error between the two, relative to the
# largest.
# "scene": cg analyze of a scene of Omega, the drift and Kramers-Moyal on every atom's z (X
# unwrapped by continuity for km, folded into the box for the other two; every section's
# stream_above = 0 for the streamed run), compared on the three results' columns.
# "propagator": cg km --propagator 10,20,40 (Kramers-Moyal and the propagator, 50 bins, on the
# same readings), compared on the propagator's D.
# "canonical": cg omega --canonical (the histogram and the canonical route, read three times),
# compared on the density and ln Omega with their errors.
# usage: bench/read_twice.sh [DATA_DIR] [omega|drift|km|kinetics|scene|propagator|canonical]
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
  propagator) columns="1:D 1:D_error" ;;
  canonical) columns="0:density 0:density_error 1:ln_omega 1:ln_omega_error" ;;
  scene) columns="0:density 0:density_error 1:drift_z 1:drift_z_error 2:D2_zz 2:D2_zz_error" ;;
  *) echo "usage: bench/read_twice.sh [DATA_DIR] [omega|drift|km|kinetics|scene|propagator|canonical]" >&2
     exit 2 ;;
esac
source bench/common.sh
printf '%-8s %8s %12s %10s %12s %10s %10s %16s\n' frames MB "held (s)" "held MB" "stream (s)" \
  "stream MB" "same to" "tau_int (frames)"
for n in 2000 20000; do
  dump=$dir/lj-mem-$n.dump
  [[ -s $dump ]] || { echo "make the dumps first: bench/memory.sh $dir" >&2; exit 1; }
  cat "$dump" >/dev/null
  if [[ $command == scene ]]; then
    for above in "" 0; do
      {
        printf '[input]\nfile = "%s"\n[variable]\ncomponents = "z"\n' "$dump"
        for section in histogram drift kramers_moyal; do
          printf '[%s]\nbins = 50\n' $section
          [[ -z $above ]] || printf 'stream_above = 0\n'
        done
        printf 'lags = [1, 2, 4]\n'
      } >"$dir/scene$above.toml"
    done
    held=(analyze "$dir/scene.toml" -q --json)
    streamed=(analyze "$dir/scene0.toml" -q --json)
  else
    held=("${command/propagator/km}" "$dump" --var position --components z -q --json)
    held[0]=${held[0]/canonical/omega}
    if [[ $command == kinetics ]]; then held+=(--states 2,4); else held+=(--bins 50); fi
    [[ $command != propagator ]] || held+=(--propagator 10,20,40)
    [[ $command != canonical ]] || held+=(--canonical)
    streamed=("${held[@]}" --stream-above 0)
  fi
  /usr/bin/time -f "%M" -o "$dir/t.w" "$cg" "${held[@]}" >"$dir/w.json"
  /usr/bin/time -f "%M" -o "$dir/t.s" "$cg" "${streamed[@]}" >"$dir/s.json"
  tw=$(time3 "$cg" "${held[@]}")
  ts=$(time3 "$cg" "${streamed[@]}")
  same=$(/usr/bin/python3 -c '
import json, sys
a, b = (json.load(open(f))["results"] for f in sys.argv[1:3])
w = 0.0
for k in sys.argv[3].split():
    r, k = k.split(":") if ":" in k else ("0", k)
    x, y = a[int(r)]["columns"][k], b[int(r)]["columns"][k]
    big = max(abs(u) for u in x if u is not None)
    w = max([w] + [abs(u - v) / big if None not in (u, v) else (0 if u == v else 1e300)
                   for u, v in zip(x, y)])
print("%.1e %s" % (w, b[0]["scalars"].get("tau_int_frames", "-")))' "$dir/w.json" "$dir/s.json" "$columns")
  read -r mw <"$dir/t.w"
  read -r ms <"$dir/t.s"
  printf '%-8s %8s %12.2f %10s %12.2f %10s %10s %16s\n' "$n" \
    "$(($(stat -L -c %s "$dump") / 1000000))" "$tw" "$((mw / 1024))" "$ts" "$((ms / 1024))" \
    ${same}
done
echo "$(date -u +%F), $(lscpu | sed -n 's/Model name: *//p'), $(nproc) threads"
