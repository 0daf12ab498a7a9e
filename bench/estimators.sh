#!/usr/bin/env bash
# Estimator kernels of cg against numpy on the same 10^7 Gaussian samples, in one run, one core.
# usage: bench/estimators.sh [SAMPLES.bin]   (default /tmp/cg-bench/samples.bin, made once)
set -euo pipefail
cd "$(dirname "$0")/.."
samples=${1:-/tmp/cg-bench/samples.bin}
mkdir -p "$(dirname "$samples")"
OMP_NUM_THREADS=1 build/release/bench/cg_bench_kernels "$samples" | tee /tmp/cg-bench-kernels.txt
# numpy on one core as well, with the OPENBLAS_* settings of this machine unset (they slow numpy)
env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE OMP_NUM_THREADS=1 /usr/bin/python3 bench/numpy_kernels.py "$samples" | tee /tmp/numpy-bench-kernels.txt
awk '/cg histogram/{c=$(NF-1)} /numpy histogram/{n=$(NF-1)} /cg canonical/{cc=$(NF-1)} /numpy canonical/{nc=$(NF-1)}
     END{printf "ratio histogram: %.1fx   ratio canonical: %.1fx (cg computes 4 sums per term, numpy 1)\n", c/n, cc/nc}' \
    /tmp/cg-bench-kernels.txt /tmp/numpy-bench-kernels.txt
