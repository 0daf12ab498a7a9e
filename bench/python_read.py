"""The Python module's speed (issue 16), side by side in one run on the same file:
- reading every frame of a LAMMPS dump into numpy through cg.open, against MDAnalysis's
  DumpReader, both summing x (and vx) of every frame as a user's script would touch them;
- cg.gk --preset self-diffusion from Python (cg.gk) against the command line on the same input.
Each figure is the median of 3 runs, the file in the page cache.

usage: /usr/bin/python3 bench/python_read.py DUMP CG_BINARY   (the module on PYTHONPATH, or installed)
"""
import os
import statistics
import subprocess
import sys
import time
import warnings

warnings.simplefilter("ignore")
import MDAnalysis as mda  # noqa: E402
import numpy as np  # noqa: E402

import cg  # noqa: E402

path, binary = sys.argv[1], sys.argv[2]


def median_time(fn):
    out, times = None, []
    for _ in range(3):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def with_cg():
    s, n = 0.0, 0
    for f in cg.open(path):
        s += float(np.sum(f.positions[:, 0])) + float(np.sum(f.velocities[:, 0]))
        n += 1
    return n, s


def with_mdanalysis():
    u = mda.Universe(path, format="LAMMPSDUMP", topology_format="LAMMPSDUMP")
    s, n = 0.0, 0
    for ts in u.trajectory:
        s += float(np.sum(ts.positions[:, 0])) + float(np.sum(ts.velocities[:, 0]))
        n += 1
    return n, s


open(path, "rb").read()
t_cg, (n, s_cg) = median_time(with_cg)
t_md, (n_md, s_md) = median_time(with_mdanalysis)
mb = os.path.getsize(path) / 1e6
print(f"read {n} frames ({mb:.0f} MB): cg.open {t_cg:.2f} s, MDAnalysis {t_md:.2f} s: {t_md / t_cg:.1f}x "
      f"(checksums {s_cg:.6g} and {s_md:.6g}; MDAnalysis wraps and sorts as it reads, cg by id)")
gk = ["--preset", "self-diffusion", "--timestep", "0.005", "--max-lag", "400"]
t_cli, _ = median_time(lambda: subprocess.run([binary, "gk", path, *gk, "-q", "--json"], check=True,
                                              capture_output=True))
t_py, res = median_time(lambda: cg.gk(path, preset="self-diffusion", timestep=0.005, max_lag=400, quiet=True))
print(f"cg gk --preset self-diffusion: command line {t_cli:.2f} s, cg.gk {t_py:.2f} s "
      f"({100 * (t_py / t_cli - 1):+.1f} %); D = {res[0].scalars.get('D_value', float('nan')):.5g}")
