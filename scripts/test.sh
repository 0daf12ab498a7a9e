#!/usr/bin/env bash
# Installs what is missing, builds, and runs the whole test suite (CTest).
#   scripts/test.sh [ctest args...]             release build, e.g. scripts/test.sh -R lammps
#   scripts/test.sh --sanitize [ctest args...]  the same suite under AddressSanitizer + UBSan
set -euo pipefail
cd "$(dirname "$0")/.."
preset=release
if [[ ${1:-} == --sanitize ]]; then preset=asan; shift; fi
scripts/setup.sh
if [[ $preset != release ]]; then
  cmake --preset "$preset" >/dev/null
  cmake --build --preset "$preset" -j"$(nproc)"
fi
ctest --preset "$preset" -j"$(nproc)" "$@"
