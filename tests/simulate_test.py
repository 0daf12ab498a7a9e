"""cg simulate end to end on the bundled scene (2-D Taylor-Green vortices in SDPD): the H5MD
trajectory reads back with cg and h5py, the thermo table shows total energy and momentum
conserved to rounding and entropy growing, and the vortex amplitude decays as exp(-2 nu k^2 t)
with nu = eta / rho within 5 %.

usage: simulate_test.py CG_BINARY DATA_DIR SCRATCH_DIR
"""
import csv
import json
import math
import os
import subprocess
import sys

import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402

cg, data, scratch = sys.argv[1:4]
os.makedirs(scratch, exist_ok=True)
prefix = os.path.join(scratch, "tg")
p = subprocess.run([cg, "simulate", os.path.join(data, "taylor-green.toml"), "-o", prefix, "--json"],
                   capture_output=True, text=True)
check(p.returncode == 0, f"cg simulate: {p.stderr.strip()}")
if p.returncode == 0:
    out = json.loads(p.stdout)
    check(out["particles"] == 576 and out["steps"] == 500, f"summary {out}")
    rows = list(csv.DictReader(open(prefix + ".thermo.csv")))
    E = [float(r["total"]) for r in rows]
    check(max(E) - min(E) < 1e-12 * E[0], f"total energy conserved: {min(E)} .. {max(E)}")
    check(all(abs(float(r[c])) < 1e-12 for r in rows for c in ("px", "py")), "momentum conserved")
    S = [float(r["entropy"]) for r in rows]
    check(all(b >= a - 1e-9 for a, b in zip(S, S[1:])) and S[-1] > S[0], "entropy grows")
    check(all(float(r["entropy_production"]) >= 0 for r in rows), "entropy production >= 0")
    info = subprocess.run([cg, "info", "--json", prefix + ".h5md"], capture_output=True, text=True)
    check(info.returncode == 0, f"cg info on the trajectory: {info.stderr.strip()}")
    if info.returncode == 0:
        j = json.loads(info.stdout)
        check(j["frames"] == 21 and j["atoms"] == 576, f"cg reads the trajectory: {j['frames']} frames")
    with h5py.File(prefix + ".h5md", "r") as f:
        g = f["particles/trajectory"]
        v, r, t = g["velocity/value"][:], g["position/value"][:], g["velocity/time"][:]
        check("internal_energy" in g and "temperature" in g, "energies and temperatures in the H5MD file")
    k = 2 * math.pi / 24
    amp = [4 * np.mean(v[n, :, 0] * np.sin(k * r[n, :, 0]) * np.cos(k * r[n, :, 1])) for n in range(len(t))]
    nu = math.log(amp[4] / amp[-1]) / (2 * k * k * (t[-1] - t[4]))
    print(f"Taylor-Green: nu = {nu:.4f} (input 1)")
    check(abs(nu - 1) < 0.05, f"nu = {nu}, input 1")
finish()
