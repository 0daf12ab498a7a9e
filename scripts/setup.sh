#!/usr/bin/env bash
# Installs the Debian 12 packages cg needs (idempotent: does nothing when all are present),
# then configures and builds the release preset. Run as root on a fresh machine, or as a user
# who already has the packages.
#   scripts/setup.sh            build dependencies + the tools the tests use
set -euo pipefail
cd "$(dirname "$0")/.."

build_pkgs=(cmake g++ make pkg-config zlib1g-dev libhdf5-dev libfftw3-dev libgsl-dev libeigen3-dev
            librandom123-dev libcli11-dev libtomlplusplus-dev libfmt-dev nlohmann-json3-dev
            libgtest-dev libgmock-dev libbenchmark-dev libgromacs-dev python3-dev python3-pybind11
            libopenmpi-dev liblammps-dev)
# cg draws its plots with gnuplot (the cairo PNG and SVG terminals); the Python module needs numpy.
run_pkgs=(gnuplot-nox python3-numpy)
# The tests make data with LAMMPS, check files with gmx, cross-check readers with MDAnalysis and
# run the Python module's suite with pytest; mpirun runs cg gk across ranks.
test_pkgs=(lammps lammps-examples gromacs python3-mdanalysis python3-h5py python3-numpy python3-pytest
           openmpi-bin)

missing=()
for p in "${build_pkgs[@]}" "${run_pkgs[@]}" "${test_pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if ((${#missing[@]})); then
  if [[ $(id -u) -ne 0 ]]; then
    echo "setup: missing Debian packages: ${missing[*]} (run as root, or install them)" >&2; exit 1
  fi
  echo "setup: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

cmake --preset release >/dev/null
cmake --build --preset release -j"$(nproc)"
# The Python module, where Debian's /usr/bin/python3 looks (/usr/local/lib/python3.11/dist-packages):
# `import cg` then works without PYTHONPATH.
if [[ -d build/release/python/cg ]]; then
  site=$(/usr/bin/python3 -c 'import sysconfig; print(sysconfig.get_path("platlib"))')
  if [[ $(id -u) -eq 0 || -w $site ]]; then
    mkdir -p "$site" && rm -rf "$site/cg" && cp -r build/release/python/cg "$site/cg"
    echo "setup: the Python module cg is installed in $site/cg"
  else
    echo "setup: to import cg from /usr/bin/python3, run this as root, or set" \
         "PYTHONPATH=$PWD/build/release/python"
  fi
fi
