"""The numpy peer of bench/kernels.cpp on the same samples: numpy.histogram, and the vectorised
log(mean(exp(-lambda x))) loop over a lambda grid (ln Z only: less work than cg's four sums).
usage: /usr/bin/python3 numpy_kernels.py SAMPLES.bin
"""
import sys
import time

import numpy as np

x = np.fromfile(sys.argv[1], dtype="<f8")


def median(f, repeats=5):
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        t.append(time.perf_counter() - t0)
    return sorted(t)[len(t) // 2]


th = median(lambda: np.histogram(x, bins=100, range=(-5, 5)))
print(f"numpy histogram 1-D: {x.size} samples, 100 bins: {th:.4f} s, {x.size / th:.3g} samples/s")
m = x[:1_000_000]
lambdas = np.linspace(-3, 3, 100)
tc = median(lambda: [np.log(np.mean(np.exp(-lam * m))) for lam in lambdas])
print(f"numpy canonical ln Z: {m.size} samples x 100 lambdas: {tc:.4f} s, {m.size * 100 / tc:.3g} terms/s")
