#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, ASan + UBSan) and runs each, seeded with the bundled files.
#   scripts/fuzz.sh [SECONDS_PER_TARGET]   time-bounded (default 30 s each), then the damaged-file
#                                          harness with 200 cases per format
#   scripts/fuzz.sh --smoke                a fixed number of runs with a fixed seed (CI)
set -euo pipefail
cd "$(dirname "$0")/.."
limit=(-max_total_time="${1:-30}")
[[ ${1:-} == --smoke ]] && limit=(-runs=20000 -seed=1)
# clang and its sanitizer runtimes (Debian 12 names)
for p in clang libclang-rt-14-dev; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
    [[ $(id -u) -eq 0 ]] || { echo "fuzz: install $p" >&2; exit 1; }
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$p" >/dev/null
  fi
done
cmake --preset fuzz >/dev/null
cmake --build --preset fuzz -j"$(nproc)"
work=build/fuzz/corpus
seed() { # kind files...
  local kind=$1; shift
  mkdir -p "$work/$kind"
  for f in "$@"; do head -c 20000 "$f" >"$work/$kind/$(basename "$f")"; done
}
seed lammps-dump data-small/lj.dump data-small/lj-atom.dump data-small/triclinic.dump
seed gro data-small/lj.gro
seed xtc data-small/lj.xtc
seed trr data-small/lj.trr
seed table data-small/lj-coords.xvg data-small/lj-pressure.ave data-small/lj-rdf.ave
seed lammps-data data-small/lj.data
seed ndx data-small/lj.ndx
status=0
for kind in lammps-dump gro xtc trr table lammps-data ndx; do
  echo "== fuzz-$kind ${limit[*]}"
  if ! build/fuzz/fuzz-"$kind" "${limit[@]}" -max_len=65536 -rss_limit_mb=4096 \
       -artifact_prefix="build/fuzz/crash-$kind-" "$work/$kind" 2>&1 | tail -3; then status=1; fi
done
# Long mode: the damaged-file harness of the suite (tests/damage_test.py) with many more cases
# per format, on the cg binary (truncations at every frame boundary, byte and bit flips).
if [[ ${1:-} != --smoke && -x build/release/tools/cg ]]; then
  echo "== damaged files (200 cases per format)"
  /usr/bin/python3 tests/damage_test.py build/release/tools/cg data-small build/fuzz/damage 200 | tail -3 \
    || status=1
fi
exit $status
