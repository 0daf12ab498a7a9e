"""Round trip (c) in short (docs/roundtrips.md; bench/roundtrip_fluid.sh in full): the LJ fluid's
equation of state from 48 LAMMPS state points (data-small/lj-states.csv, made by the bench),
one of them run again here in real LAMMPS and compared, the SDPD model at rho = 0.8, T = 1.55
(cg fluid), run by cg simulate for 600 tau, and measured by cg modes. Checks: the rerun state
point within 4 sigma of the table's; the fit's chi^2; the model's temperature within 2 % and
its pressure within 8 % of the equation of state's; its smallest mode a fluid's (the transverse
current decays, no shear waves) with a sound speed within 12 % (k h = 1.6 there: the kernel's
discretisation lowers it by about 9 %).

usage: roundtrip_fluid_test.py CG_BINARY REPO_DIR SCRATCH_DIR
"""
import json
import os
import shutil
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402

cg, repo, scratch = sys.argv[1:4]
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)


def run(*args):
    p = subprocess.run([cg, *args], capture_output=True, text=True)
    if p.returncode != 0:
        print(f"FAIL: cg {' '.join(args)} exited {p.returncode}: {p.stderr[-400:]}")
        sys.exit(1)
    return p


states = os.path.join(repo, "data-small", "lj-states.csv")
lines = [ln for ln in open(states) if not ln.startswith("#")]
table = np.genfromtxt(lines, delimiter=",", names=True)
# One state point again, in LAMMPS: rho 0.8 near T 1.6, 8000 steps.
ave = os.path.join(scratch, "state.ave")
lp = subprocess.run(["lmp", "-var", "rho", "0.80", "-var", "T", "1.6", "-var", "steps", "8000", "-var", "seed", "777",
                     "-var", "out", ave, "-in", os.path.join(repo, "bench", "in.roundtrip-fluid-state"), "-log", "none",
                     "-screen", "none"], capture_output=True, text=True)
check(lp.returncode == 0, f"lmp state point: {lp.stderr[-300:]}")
got = {c: json.loads(run("kinetics", ave, "--column", c, "--json", "-q").stdout)["results"][0]["scalars"]
       for c in ("v_t", "v_p")}
# Against the table's pressure at that temperature (linear between its two nearest rows at 0.8).
rows = table[np.isclose(table["rho"], 0.8)]
P_ref = np.interp(got["v_t"]["mean"], rows["T"], rows["P"])
dP = abs(got["v_p"]["mean"] - P_ref)
err = np.hypot(got["v_p"]["mean_error"], 0.01)
check(dP < 4 * err, f"LAMMPS at rho 0.8, T {got['v_t']['mean']:.4f}: P {got['v_p']['mean']:.4f} against the table's "
      f"{P_ref:.4f} (error {err:.3g})")

prefix = os.path.join(scratch, "fluid")
fl = json.loads(run("fluid", states, "--density", "0.8", "--temperature", "1.55", "--eta", "1.85", "--kappa",
                    "6.8", "--box", "51.3", "--particles", "10", "--frame-time", "0.4", "--time", "600", "--json",
                    "-q", "-o", prefix).stdout)["results"][0]["scalars"]
check(fl["chi2_dof"] < 2, f"the fit of s(e, rho): chi^2/dof {fl['chi2_dof']}")
run("simulate", prefix + ".toml", "--threads", "1", "-o", prefix + "-run", "-q")
th = np.genfromtxt(prefix + "-run.thermo.csv", delimiter=",", names=True)
T = th["kinetic_temperature"].mean()
# The background pressure's share of the virial: P_b sum_i V_i / V (V_i = 1/d_i, the trajectory's density).
import h5py  # noqa: E402

with h5py.File(prefix + "-run.h5md", "r") as h:
    share = (1 / h["particles/trajectory/density/value"][()]).sum(axis=1).mean() / 51.3 ** 3
P = ((th["Pxx"] + th["Pyy"] + th["Pzz"]) / 3).mean() + fl["background_pressure"] * share
check(abs(T / 1.55 - 1) < 0.02, f"the model's temperature {T:.4f} for 1.55")
check(abs(P / fl["pressure"] - 1) < 0.08, f"the model's pressure {P:.4f} against the equation of state's "
      f"{fl['pressure']:.4f}")
m = json.loads(run("modes", prefix + "-run.h5md", "--k", "1", "--json", "-q").stdout)["results"][0]
check(m["info"]["nu_flag_1"] != "shear-waves", f"the model is a fluid at k = {m['scalars']['k_1']:.3f}: "
      f"{m['info']['nu_flag_1']}")
c = m["scalars"]["sound_speed_1"]
check(c is not None and abs(c / fl["sound_speed"] - 1) < 0.12,
      f"sound speed {c} against the equation of state's {fl['sound_speed']:.4f}")
print(f"T {T:.4f}, P {P:.4f} (EOS {fl['pressure']:.4f}), c {c} (EOS {fl['sound_speed']:.4f}), "
      f"nu {m['scalars']['nu_1']} ({m['info']['nu_flag_1']})")
finish()
