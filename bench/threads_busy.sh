#!/usr/bin/env bash
# cg simulate at its default thread count beside another busy process, against one thread, in
# one run (issue 12: spin-waiting threads collapsed 10-30x on a shared host). Median of 3 each.
#   bench/threads_busy.sh [STEPS]
set -euo pipefail
cd "$(dirname "$0")/.."
source bench/common.sh
steps=${1:-3000}
out=$(mktemp -d)
trap 'rm -rf "$out"; kill $busy 2>/dev/null || true' EXIT
run() { $cg simulate data-small/dpd.toml -o "$out/dpd" -q --steps "$steps" "$@"; }
idle_default=$(time3 run)
idle_one=$(time3 run --threads 1)
sh -c 'while :; do :; done' & busy=$!
sleep 0.2
busy_default=$(time3 run)
busy_one=$(time3 run --threads 1)
busy_two=$(time3 run --threads 2)
echo "idle: default $idle_default s, 1 thread $idle_one s"
echo "busy: default $busy_default s, 1 thread $busy_one s, 2 threads $busy_two s"
awk "BEGIN{printf \"busy default / 1 thread = %.2f (target <= 1, within noise); 2 threads / 1 = %.2f\n\", $busy_default / $busy_one, $busy_two / $busy_one}"
