"""Times MDAnalysis iterating every frame of a trajectory (positions, and velocities when the
file has them), the way a user's analysis script reads it. Prints seconds and MB/s.

usage: /usr/bin/python3 mdanalysis_read.py FILE [TOPOLOGY]
"""
import os
import sys
import time
import warnings

warnings.simplefilter("ignore")
import MDAnalysis as mda  # noqa: E402
import numpy as np  # noqa: E402

path = sys.argv[1]
top = sys.argv[2] if len(sys.argv) > 2 else None
t0 = time.perf_counter()
if path.endswith(".dump"):
    u = mda.Universe(path, format="LAMMPSDUMP", topology_format="LAMMPSDUMP")
else:
    u = mda.Universe(top, path)
checksum = 0.0
frames = 0
for ts in u.trajectory:
    checksum += float(np.sum(ts.positions[:, 0]))
    if ts.has_velocities:
        checksum += float(np.sum(ts.velocities[:, 0]))
    frames += 1
dt = time.perf_counter() - t0
mb = os.path.getsize(path) / 1e6
print(f"mdanalysis {frames} frames {dt:.3f} s {mb / dt:.1f} MB/s checksum {checksum:.6g}")
