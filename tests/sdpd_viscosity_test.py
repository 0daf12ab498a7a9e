"""Green-Kubo on the simulator's own stress: cg simulate runs tests/inputs/sdpd-viscosity.toml
(3-D SDPD with noise, eta = 1, k_B T = 0.05 so that the kinetic part of the viscosity is ~1 %),
and cg gk's Einstein (Helfand) route on the six off-diagonal Helfand moments of its thermo table
gives eta = trace / 6 within 3 sigma of the input (sigma the reported error, itself below 5 %).

usage: sdpd_viscosity_test.py CG_BINARY INPUTS_DIR SCRATCH_DIR
"""
import csv
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402

cg, inputs, scratch = sys.argv[1:4]
os.makedirs(scratch, exist_ok=True)
prefix = os.path.join(scratch, "visc")
p = subprocess.run([cg, "simulate", os.path.join(inputs, "sdpd-viscosity.toml"), "-o", prefix],
                   capture_output=True, text=True)
check(p.returncode == 0, f"cg simulate: {p.stderr.strip()}")
if p.returncode == 0:
    rows = list(csv.DictReader(open(prefix + ".thermo.csv")))
    T = [float(r["kinetic_temperature"]) for r in rows if int(r["step"]) >= 4000]
    kT = sum(T) / len(T)
    volume = 8.0 ** 3
    cols = [a for c in ("Gxy", "Gyx", "Gxz", "Gzx", "Gyz", "Gzy") for a in ("--column", c)]
    g = subprocess.run([cg, "gk", prefix + ".thermo.csv", "--route", "einstein", "--prefactor",
                        repr(volume / kT), "--json", *cols], capture_output=True, text=True)
    check(g.returncode == 0, f"cg gk: {g.stderr.strip()}")
    if g.returncode == 0:
        s = json.loads(g.stdout)["results"][0]["scalars"]
        eta, err = s["trace_plateau"] / 6, s["trace_plateau_error"] / 6
        print(f"Green-Kubo on the own stress: eta = {eta:.4f} +- {err:.4f} (input 1, k_B T = {kT:.4f})")
        check(0 < err < 0.05, f"error bar {err}")
        check(abs(eta - 1) < 3 * err, f"eta = {eta} +- {err}, input 1")
finish()
