"""The self-diffusion coefficient the way a user would script it without cg: MDAnalysis reads the
velocities of every frame, numpy computes the VACF of all atoms by zero-padded FFT over all time
origins, its running integral, and an error from 10 time blocks; the value is the mean of the
running integral over the second half of the lags (a fixed window: no plateau search).

usage: /usr/bin/python3 mdanalysis_vacf.py DUMP TIMESTEP MAX_LAG
"""
import sys
import time
import warnings

warnings.simplefilter("ignore")
import MDAnalysis as mda  # noqa: E402
import numpy as np  # noqa: E402

path, dt, max_lag = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
t0 = time.perf_counter()
u = mda.Universe(path, format="LAMMPSDUMP", topology_format="LAMMPSDUMP")
v = np.empty((len(u.trajectory), len(u.atoms), 3))
for k, ts in enumerate(u.trajectory):
    v[k] = ts.velocities
t_read = time.perf_counter() - t0


def vacf(block):
    n = block.shape[0]
    m = 1 << int(np.ceil(np.log2(2 * n)))
    x = block.reshape(n, -1) - v.reshape(v.shape[0], -1).mean()
    f = np.fft.rfft(x, n=m, axis=0)
    c = np.fft.irfft((f * f.conj()).real.sum(axis=1), n=m)[: max_lag + 1]
    return c / (n - np.arange(max_lag + 1)) / x.shape[1] * 3  # <v(0).v(t)>


blocks = np.array_split(v, 10)
integrals = []
for b in blocks:
    c = vacf(b) / 3  # D = (1/3) int <v.v>
    integrals.append(np.concatenate([[0], np.cumsum(0.5 * dt * (c[1:] + c[:-1]))]))
integrals = np.array(integrals)
mean, err = integrals.mean(axis=0), integrals.std(axis=0, ddof=1) / np.sqrt(len(blocks))
D, E = mean[max_lag // 2:].mean(), err[max_lag // 2:].mean()
print(f"mdanalysis+numpy D = {D:.5f} +- {E:.5f}  read {t_read:.2f} s  total {time.perf_counter() - t0:.2f} s")
