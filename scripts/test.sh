#!/usr/bin/env bash
# Installs what is missing, builds, and runs the whole test suite (CTest).
#   scripts/test.sh [ctest args...]      e.g. scripts/test.sh -R lammps
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
ctest --preset release -j"$(nproc)" "$@"
