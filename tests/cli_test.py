"""The cg command line end to end: every estimator subcommand on data from every reader, the
scene runner, its outputs (JSON, CSV, HDF5), and its errors.

usage: cli_test.py CG_BINARY DATA_DIR SCRATCH_DIR
"""
import json
import math
import os
import subprocess
import sys
import warnings

warnings.simplefilter("ignore")
import h5py  # noqa: E402
import numpy as np  # noqa: E402

cg, data, scratch = sys.argv[1:4]
os.makedirs(scratch, exist_ok=True)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402


def run(*args, expect=0):
    p = subprocess.run([cg, *args], capture_output=True, text=True)
    check(p.returncode == expect, f"cg {' '.join(args)} exited {p.returncode}, expected {expect}: {p.stderr.strip()[:300]}")
    return p


def d(name):
    return os.path.join(data, name)


def density_integral(result):
    dens = [v for v in result["columns"]["density"] if v is not None]
    return sum(dens) * result["scalars"]["bin_volume"]


# Omega(x) of x positions from every trajectory reader; drift where there are velocities; KM
# from positions only (xtc has no velocities).
readers = {"lj.dump": True, "lj-unwrapped.dump.gz": True, "lj-atom.dump": False, "triclinic.dump": True,
           "lj.xtc": False, "lj.trr": True, "lj.gro": True, "lj.h5md": True}
for name, has_v in readers.items():
    p = run("omega", d(name), "--var", "position", "--components", "x", "--unwrap", "none", "--bins", "10", "--json")
    if p.returncode == 0:
        r = json.loads(p.stdout)["results"][0]
        check(abs(density_integral(r) - 1) < 1e-9, f"{name}: the histogram integrates to {density_integral(r)}")
    p = run("drift", d(name), "--var", "position", "--components", "x", "--bins", "4", "--json", expect=0 if has_v else 1)
    if not has_v:
        check("velocities" in p.stderr, f"{name}: drift without velocities should say so: {p.stderr}")
    if name not in ("lj.gro", "lj-atom.dump"):  # one frame / six frames: too short for lags
        run("km", d(name), "--var", "position", "--components", "x", "--lags", "1,2", "--bins", "4", "--json")

# Centres of mass and cells need masses: from the data file; tables by column name.
run("omega", d("lj.dump"), "--var", "com", "--select", "type 1", "--topology", d("lj.data"), "--components", "z", "--json")
p = run("omega", d("lj.dump"), "--var", "com", "--per-molecule", "--topology", d("lj.data"), "--json", expect=1)
check("molecule ids" in p.stderr, "com per molecule without molecule ids says what is missing")
run("omega", d("lj.dump"), "--var", "cells", "--cells", "3,3,3", "--topology", d("lj.data"), "--json")
run("omega", d("lj.trr"), "--var", "distance", "--select", "group pair", "--select-b", "group first-three",
    "--index", d("lj.ndx"), "--mass", "1=1", "--json", expect=1)  # gro-converted trr has no types: masses by type fail
run("omega", d("lj.trr"), "--var", "distance", "--select", "group pair", "--select-b", "group first-three",
    "--index", d("lj.ndx"), "--topology", d("lj.tpr"), "--json")
run("omega", d("lj-coords.xvg"), "--column", "atom 2 Y", "--canonical", "--json")
run("average", d("lj.dump"), "--var", "position", "--components", "z", "--of", "c_pe", "--canonical", "--json")

# Green-Kubo: the viscosity preset on the bundled pressure tensor (10 tau only: a wide error).
p = run("gk", d("lj-pressure.ave"), "--column", "c_press[4]", "--column", "c_press[5]", "--column", "c_press[6]",
        "--preset", "viscosity", "--volume", str(256 / 0.8442), "--kT", "0.722", "--timestep", "0.005",
        "--max-lag", "200", "--json")
if p.returncode == 0:
    r = json.loads(p.stdout)["results"][0]
    eta, err = r["scalars"]["D_plateau"], r["scalars"]["D_plateau_error"]
    flag = r["info"]["D_flag"]
    check(flag in ("ok", "methods-disagree", "too-short", "no-plateau", "few-error-blocks"), f"gk flag {flag}")
    if flag == "no-plateau":
        # 10 tau of stress is too short to find one: no number, and a warning that says so.
        check(eta is None and any("no plateau" in w for w in r["warnings"]), "no plateau is reported as such")
    else:
        # Published eta* = 3.24-3.28 at this state (Meier et al. 2004; docs/physics.md, Published values): within 3 of our (large) error bars.
        check(abs(eta - 3.26) < 3 * err, f"eta* = {eta} +- {err}")
run("gk", d("lj-pressure.ave"), "--preset", "viscosity", "--column", "c_press[4]", expect=1)  # no volume, kT
# --window: the user's own window is the headline, reported as such; a bad one is refused.
visc = ["gk", d("lj-pressure.ave"), "--column", "c_press[4]", "--column", "c_press[5]", "--column", "c_press[6]",
        "--preset", "viscosity", "--volume", str(256 / 0.8442), "--kT", "0.722", "--timestep", "0.005",
        "--max-lag", "200"]
p = run(*visc, "--window", "0.2:0.6", "--json")
if p.returncode == 0:
    r = json.loads(p.stdout)["results"][0]
    tau, I = r["columns"]["tau"], r["columns"]["D"]
    inside = [v for t, v in zip(tau, I) if 0.2 - 1e-9 <= t <= 0.6 + 1e-9]
    check(r["info"]["D_flag"] in ("user-window", "plateau-problem") and "given by the user" in r["info"]["window"],
          f"--window reported: {r['info']}")
    check(abs(r["scalars"]["eta"] - sum(inside) / len(inside)) < 1e-9 * abs(r["scalars"]["eta"]),
          "--window: eta is the mean running integral over the window")
for w, words in (("0.6:0.2", "--window 0.6:0.2: START:END, finite numbers with END > START"), ("0:50", "raise the maximum lag"), ("0.2", "START:END"),
                 ("0.2:0.201", "fewer than two lags")):
    p = run(*visc, "--window", w, expect=1)
    check(p.stderr.startswith("cg: error: --window") and words in p.stderr, f"--window {w}: {p.stderr.strip()}")
# Thermal conductivity: the columns as J*V (LAMMPS heat/flux) or as J differ by exactly 1/V^2.
kappa = {}
for hf in ("JV", "J"):
    p = run("gk", d("lj-pressure.ave"), "--column", "c_press[4]", "--column", "c_press[5]", "--column", "c_press[6]",
            "--preset", "thermal-conductivity", "--heat-flux", hf, "--volume", "2", "--kT", "0.5", "--timestep", "0.005",
            "--max-lag", "40", "--json")
    if p.returncode == 0:
        kappa[hf] = json.loads(p.stdout)["results"][0]["columns"]["D"][-1]
if len(kappa) == 2:
    check(abs(kappa["JV"] * 4 - kappa["J"]) < 1e-9 * abs(kappa["J"]), f"J*V against J: {kappa}")
# Self-diffusion from the dump's velocities (every 40 steps: coarse), with the Yeh-Hummer term.
p = run("gk", d("lj.dump"), "--preset", "self-diffusion", "--timestep", "0.005", "--max-lag", "10",
        "--yeh-hummer", "3.26", "--kT", "0.722", "--box-length", "6.7183847655300291", "--json")
if p.returncode == 0:
    r = json.loads(p.stdout)["results"][0]
    expect = 0.722 * 2.837298 / (6 * 3.141592653589793 * 3.26 * 6.7183847655300291)
    check(abs(r["scalars"]["yeh_hummer_correction"] - expect) < 1e-12, "Yeh-Hummer correction")
    check(r["info"]["quantity"].startswith("self-diffusion"), "self-diffusion preset")
    # Frames 0.2 tau apart do not resolve the LJ velocity correlation: said, not hidden.
    check(any("too coarse" in w for w in r["warnings"]), "coarse sampling of the VACF is reported")

# The Einstein route from positions alone (the xtc has no velocities), for the same atoms: it needs
# no resolved velocity correlation, so no coarse-sampling warning; the MSD is in the result.
p = run("gk", d("lj.xtc"), "--preset", "self-diffusion", "--route", "einstein", "--max-lag", "10", "--json")
if p.returncode == 0:
    r = json.loads(p.stdout)["results"][0]
    check(r["info"]["route"] == "einstein" and "MSD" in r["columns"], "Einstein route with its MSD")
    check(not any("too coarse" in w for w in r["warnings"]), "no coarse-sampling warning on the Einstein route")
# D(x) on bins of z of all atoms, and a tensor with an invariant: each named in the output.
p = run("gk", d("lj.dump"), "--var", "position", "--components", "xy", "--conditional", "--bins", "3",
        "--max-lag", "5", "--invariant", "1,1", "--timestep", "0.005", "--json")
if p.returncode == 0:
    kinds = [r["kind"] for r in json.loads(p.stdout)["results"]]
    check(kinds == ["green-kubo", "green-kubo-conditional", "green-kubo-conditional-running"], f"gk kinds {kinds}")
run("gk", d("lj.dump"), "--var", "position", "--components", "xy", "--invariant", "1,x", expect=1)
run("gk", d("lj-pressure.ave"), "--column", "c_press[4]", "--route", "einstein", "--preset", "viscosity",
    "--volume", "1", "--kT", "1", expect=1)

# The scene: outputs on disk.
prefix = os.path.join(scratch, "pressure")
p = run("analyze", d("pressure.toml"), "-o", prefix)
for kind in ("histogram", "canonical", "kramers-moyal"):
    path = f"{prefix}.{kind}.csv"
    check(os.path.exists(path) and open(path).readline().startswith("c_press[4],"), f"{path} header")
with h5py.File(prefix + ".h5", "r") as f:
    check("provenance" in f and len(f["results"]) == 3, "HDF5 layout")
    check(f["provenance"].attrs["cg_version"] != "", "provenance version")
    g = f["results/0_histogram"]
    check(g["density"].shape == (16,) and g.attrs["blocks"] >= 2, "HDF5 histogram datasets")

# A scene over a trajectory: positions of type-1 atoms with every estimator, frames selected.
traj_scene = os.path.join(scratch, "positions.toml")
with open(traj_scene, "w") as f:
    f.write(f"""[input]
file = "{os.path.abspath(d('lj.trr'))}"
begin = 1
stride = 2
[variable]
kind = "position"
select = "all"
components = "x"
[histogram]
bins = 8
[drift]
bins = 4
[kramers_moyal]
lags = [1, 2]
bins = 4
""")
p = run("analyze", traj_scene, "--json")
if p.returncode == 0:
    out = json.loads(p.stdout)
    kinds = [r["kind"] for r in out["results"]]
    check(kinds == ["histogram", "drift", "kramers-moyal"], f"scene estimators {kinds}")
    check(out["results"][0]["scalars"]["samples"] == 25 * 256, "begin = 1, stride = 2 select 25 of 51 frames")

# Scene errors name the key and the line.
bad = os.path.join(scratch, "bad.toml")
for text, expect in [("[input]\nfile = 'lj.dump'\n[histogram]\nbinz = 3\n", "line 4: unknown key 'binz' in [histogram] (did you mean 'bins'?)"),
                     ("[input]\nfile = 'lj.dump'\n[histogram]\nbins = 'many'\n", 'line 4: [histogram] bins "many" (a text): whole numbers of at least 1'),
                     ("[input]\nfile = 'missing.dump'\n[histogram]\n", "missing.dump"),
                     ("[input]\nfile = 'lj.dump'\n", "names no estimator"),
                     ("[input]\nfile = 'lj.dump'\n[propagator]\nbins = -5\n", "line 4: [propagator] bins -5: whole numbers of at least 1"),
                     ("[input]\nfile = 'lj.dump'\n[propagator]\nlags = []\n", "[propagator] lags = []: give at least one value"),
                     ("[input\n", "bad.toml, line 1"),
                     ("[input]\nfile = 'lj-pressure.ave'\n[variable]\ncolumn = ['c_press[4]']\n[green_kubo]\n"
                      "preset = 'viscocity'\n", "[green_kubo] preset viscocity: one of none, self-diffusion"),
                     ("[input]\nfile = 'lj-pressure.ave'\n[variable]\ncolumn = ['c_press[4]']\n[green_kubo]\n"
                      "invariants = [1, 1]\n", "line 6: [green_kubo] invariants [1,1]: lists of finite numbers")]:
    with open(bad, "w") as f:
        f.write(text)
    p = run("analyze", bad, expect=1)
    check(expect in p.stderr, f"scene error should contain {expect!r}: {p.stderr.strip()}")

# Option errors (issue 13): one line 'cg: error: ...' and exit 1, the parser's as well; lags and
# blocks the series cannot hold are refused instead of read past the data.
ave = d("lj-pressure.ave")
for args, expect in [(["gk", ave, "--column", "c_press[4]", "--flux", "--max-lag", "1500"], "lags reach at most half"),
                     (["gk", ave, "--column", "c_press[4]", "--flux", "--max-lag", "600"], "give a shorter --max-lag"),
                     (["gk", ave, "--column", "c_press[4]", "--flux", "--max-lag", "-1"], "--max-lag -1: a whole number of at least 0"),
                     (["gk", ave, "--column", "c_press[4]", "--flux", "--blocks", "5000"], "--blocks 5000"),
                     (["gk", ave, "--column", "c_press[4]", "--flux", "--blocks", "1"], "at least 2 time blocks"),
                     (["omega", d("lj.dump"), "--bins", "0"], "--bins 0: whole numbers of at least 1"),
                     (["omega", "missing.dump"], "missing.dump"),
                     (["omega", d("lj.dump"), "--timestep", "nan"], "--timestep nan: a finite number above 0"),
                     (["km", d("lj.dump"), "--lags", "0,1"], "at least 1")]:
    p = run(*args, expect=1)
    check(p.stderr.startswith("cg: error: ") and expect in p.stderr and p.stderr.count("\n") == 1,
          f"cg {' '.join(args)}: one error line containing {expect!r}: {p.stderr.strip()[:300]}")
r = json.loads(run("km", "--lags", "1,2", d("lj.dump"), "--json").stdout)["results"][0]
check(r["columns"].get("D1_x_lag2") is not None, "--lags 1,2 FILE: the file is the input, not a lag")

# The propagator route (issue 14) on the bundled LAMMPS double well, where D = 0.05 exactly:
# the one-D fit within 3 sigma, every boundary flagged, the CSV and HDF5 written; its errors.
well = ["km", d("well.dump.gz"), "--timestep", "0.005", "--var", "position", "--components", "x",
        "--range", "-1.8:1.8", "--bins", "24", "--lags", "76,100"]
prefix = os.path.join(scratch, "prop")
res = json.loads(run(*well, "--propagator", "40,80,160", "--json", "-o", prefix).stdout)["results"]
prop = [r for r in res if r["kind"] == "propagator"]
check(len(prop) == 1, f"km --propagator adds one propagator result: {[r['kind'] for r in res]}")
if prop:
    sc = prop[0]["scalars"]
    check(abs(sc["D_uniform"] - 0.05) < 3 * sc["D_uniform_error"] and sc["D_uniform_error"] < 0.005,
          f"propagator D_uniform {sc['D_uniform']} +- {sc['D_uniform_error']}, exact 0.05")
    flags = prop[0]["columns"]["flag"]
    check(len(flags) == 22 and set(flags) <= {"ok", "unresolved", "few-crossings", "lag-dependent"},
          f"a flag per inner boundary: {flags}")
    check(os.path.exists(prefix + ".propagator.csv"), "the propagator's CSV is written")
    with h5py.File(prefix + ".h5") as f:
        check(any("propagator" in k for k in f["results"].keys()), f"the propagator in the HDF5: {list(f['results'].keys())}")
flat = ["km", d("well.dump.gz"), "--timestep", "0.005", "--var", "position", "--components", "xy"]
for args, expect in [(flat + ["--propagator", "10,20"], "1-D variable"),
                     (well + ["--propagator", "0,10"], "--propagator 0,10: whole numbers of at least 1")]:
    p = run(*args, expect=1)
    check(expect in p.stderr, f"cg {' '.join(args)}: says {expect!r}: {p.stderr.strip()[:300]}")
p = run("gk", ave, "--column", "c_press[4]", "--flux", "--max-lag", "400")
check("only 2 time blocks" in p.stdout or "errors are rough" in p.stdout, f"few blocks are reported: {p.stdout[:200]}")
rows = json.loads(run("gk", ave, "--column", "c_press[4]", "--flux", "--max-lag", "400", "--json").stdout)["results"][0]["columns"]["D"]
check(all(v is not None and abs(v) < 10 for v in rows), "the running integral's last rows are finite numbers, not garbage")

# What a first review found: no crash for self-diffusion without velocities; no Green-Kubo of
# velocities (or viscosity) without a time step; a scene with KM and GK still bins positions in
# the box; --version is no error.
p = run("gk", d("lj.xtc"), "--preset", "self-diffusion", expect=1)
check("no flux" in p.stderr, f"self-diffusion without velocities: an error, not a crash: {p.stderr[:200]}")
p = run("gk", d("lj.dump"), "--preset", "self-diffusion", expect=1)
check("no time" in p.stderr and "--timestep" in p.stderr, f"velocity GK without a time step: {p.stderr[:200]}")
p = run("gk", d("lj-pressure.ave"), "--column", "c_press[4]", "--preset", "viscosity", "--volume", "303", "--kT", "0.722", expect=1)
check("needs the time between rows" in p.stderr, f"viscosity without a time step: {p.stderr[:200]}")
sc = os.path.join(scratch, "both.toml")
with open(sc, "w") as f:
    f.write(f"[input]\nfile = '{d('lj.dump')}'\ntimestep = 0.005\n[histogram]\nbins = [5]\n[drift]\nbins = [5]\n"
            "[kramers_moyal]\nlags = [1, 2]\n[green_kubo]\nmax_lag = 10\n")
out = json.loads(run("analyze", sc, "--json").stdout)["results"]
hx = out[0]["columns"]["x"]
check(0 < hx[0] and hx[-1] < 6.72, f"a scene with KM and GK bins positions in the box: {hx}")
check(out[1]["info"]["zero_drift_check"].startswith("passed"), f"its zero-drift check: {out[1]['info']['zero_drift_check']}")
# The model, run (issue 15): well.toml's results -> cg model -> cg sde -> the SDE's trajectory
# read back; its F(x) is the histogram's, and the walkers sample it.
wp = os.path.join(scratch, "well")
run("analyze", d("well.toml"), "-o", wp, "-q")
mp = os.path.join(scratch, "model")
m = json.loads(run("model", wp + ".h5", "-o", mp, "--json").stdout)["results"][0]
check(m["kind"] == "fokker-planck-model" and len(m["columns"]["x"]) == 201, f"cg model: {m['kind']}")
check(all(0.03 < v < 0.08 for v in m["columns"]["D"]), f"the model's D near 0.05: {m['columns']['D'][::50]}")
dm = json.loads(run("model", wp + ".h5", "--draw", "3", "--json").stdout)["results"][0]
dz = [(a - b) / e for a, b, e in zip(dm["columns"]["D"], m["columns"]["D"], m["columns"]["D_error"])]
check("seed 3" in dm["info"]["drawn"] and 0 < max(map(abs, dz)) < 5 and "drawn" not in m["info"],
      f"a model drawn from the fit's errors: D off the best fit by up to {max(map(abs, dz)):.2f} sigma")
sp = os.path.join(scratch, "sde")
summary = json.loads(run("sde", mp + ".h5", "--walkers", "64", "--time", "100", "--seed", "3", "-o", sp, "--json").stdout)
check(summary["walker_steps_per_second"] > 0 and os.path.exists(sp + ".h5md"), f"cg sde: {summary}")
back = json.loads(run("omega", sp + ".h5md", "--var", "position", "--components", "x", "--bins", "12",
                      "--range", "-1.8:1.8", "--kT", "1", "--json").stdout)["results"][0]
hist = json.loads(run("omega", d("well.dump.gz"), "--timestep", "0.005", "--var", "position", "--components", "x",
                      "--bins", "12", "--range", "-1.8:1.8", "--json").stdout)["results"][0]
for k in (4, 7):  # the two wells: the model's walkers spend the MD's time there
    a, ea = back["columns"]["density"][k], back["columns"]["density_error"][k]
    b, eb = hist["columns"]["density"][k], hist["columns"]["density_error"][k]
    check(abs(a - b) < 3 * (ea ** 2 + eb ** 2) ** 0.5 + 0.05 * b, f"bin {k}: SDE density {a} +- {ea}, MD {b} +- {eb}")
# Its kinetics (cg kinetics, round trip (a) in short; bench/roundtrip_well.sh in full): the model's
# hop rate between the wells and its correlation time over one window against the MD's.
run("sde", mp + ".h5", "--walkers", "128", "--time", "200", "--dt", "0.0025", "--every", "10", "--seed", "5",
    "-o", sp + "-k", "-q")


def kinetics(*args):
    return json.loads(run("kinetics", *args, "--components", "x", "--states", "-0.5,0.5", "--window", "20",
                          "--json", "-q").stdout)["results"][0]


mdk, sdk = kinetics(d("well.dump.gz"), "--timestep", "0.005"), kinetics(sp + "-k.h5md")
check(mdk["info"]["rate_flag"] == "ok" and mdk["scalars"]["transitions_AB"] == 21, f"MD transitions: {mdk['scalars']}")
for key in ("hop_rate", "tau", "variance"):
    a, ea, b, eb = (k["scalars"][s] for k in (sdk, mdk) for s in (key, key + "_error"))
    check(abs(a - b) < 3 * math.hypot(ea, eb), f"round trip {key}: model {a} +- {ea}, MD {b} +- {eb}")
# The runs drawn together: F and D of the MD and of its model, and rho(t) of both.
run("kinetics", sp + "-k.h5md", "--states", "-0.5,0.5", "--window", "20", "-o", sp + "-kin", "-q")
pp = os.path.join(scratch, "cmp")
out = json.loads(run("plot", wp + ".h5", mp + ".h5", sp + "-kin.h5", "--labels", "MD,model,model", "-o", pp,
                     "--format", "svg", "--json").stdout)
svgs = sorted(os.path.basename(f) for f in out["files"] if f.endswith(".svg"))
check(svgs == ["cmp.compare-D.svg", "cmp.compare-F.svg"], f"compare plots: {svgs}")
gp = open(pp + ".compare-D.gp").read()
check("MD: green-kubo-conditional" in gp and "model: fokker-planck-model" in gp and "kramers-moyal" not in gp,
      "the D(x) compared: GK and the model, not KM's bins flagged inertial")
pwn = os.path.join(scratch, "pwned")
run("plot", wp + ".h5", mp + ".h5", "--labels", f"MD`touch {pwn}`,model$(touch {pwn})", "-o",
    os.path.join(scratch, "cmp$(touch " + pwn + ")"), "--format", "svg")
check(not os.path.exists(pwn), "labels and paths with backquotes and $() reach gnuplot and the shell as text")
p = run("plot", sp + "-kin.h5", mp + ".h5", expect=1)
check("nothing to draw together" in p.stderr, f"results with nothing in common: {p.stderr.strip()[:200]}")
p = run("plot", wp + ".h5", mp + ".h5", "--labels", "MD", expect=1)
check("1 names for 2 results files" in p.stderr, f"--labels of the wrong length: {p.stderr.strip()[:200]}")
notime = os.path.join(scratch, "notime.csv")
with open(notime, "w") as f:
    f.write("X\n" + "".join(f"{math.sin(0.05 * i) + 0.3 * math.sin(1.7 * i * i)}\n" for i in range(3000)))
p = run("kinetics", notime, "--column", "X")
check("are in frames" in p.stdout + p.stderr and "time_unit: frames" in p.stdout,
      f"a table without times: {p.stdout.strip()[-300:]}")
few = json.loads(run("kinetics", notime, "--column", "X", "--end", "12", "--window", "5", "--json",
                     "-q").stdout)["results"][0]
check(few["info"]["tau_flag"] == "no-error" and few["scalars"]["tau_error"] is None,
      f"12 frames, one replica, a window of 5: no errors, flagged: {few['info']['tau_flag']}")
for args, words in ((["--states", "nan,1"], "--states nan,1: 2 finite numbers"), (["--states", "1"], "--states 1: 2 finite numbers"), (["--states", "1,-1"], "must not exceed"),
                    (["--window", "150"], "longer than half"), (["--components", "xy"], "the kinetics take one")):
    p = run("kinetics", d("well.dump.gz"), "--timestep", "0.005", *args, expect=1)
    check(words in p.stderr and p.stderr.count("\n") == 1, f"cg kinetics {' '.join(args)}: {p.stderr.strip()[:300]}")
# An absorbing upper end: the mean exit time from x0 against the exact double integral over the
# model's own F and D, T = int_x0^b dy e^F(y) / D(y) int_a^y e^-F(z) dz (trapezoids on its nodes).
x, F, D = m["columns"]["x"], m["columns"]["F"], m["columns"]["D"]
x0 = 1.0
inner, acc = [0.0], 0.0
for i in range(1, len(x)):
    acc += 0.5 * (x[i] - x[i - 1]) * (math.exp(-F[i]) + math.exp(-F[i - 1]))
    inner.append(acc)
g = [math.exp(F[i]) / D[i] * inner[i] for i in range(len(x))]
exact = sum(0.5 * (x[i] - x[i - 1]) * (g[i] + g[i - 1]) for i in range(1, len(x)) if x[i - 1] >= x0 - 1e-12)
ex = json.loads(run("sde", mp + ".h5", "--walkers", "40", "--time", str(8 * exact), "--start", str(x0), "--upper",
                    "absorbing", "--dt", "0.01", "--json", "-q").stdout)
check(ex.get("absorbed", 0) >= 39 and abs(ex["mean_exit_time"] - exact) < 3 * ex["mean_exit_time_error"] + 0.05 * exact,
      f"absorbing end: {ex.get('mean_exit_time')} +- {ex.get('mean_exit_time_error')} ({ex.get('absorbed')} absorbed), exact {exact}")
for args, words in ((["sde", wp + ".h5"], "holds no fokker-planck-model"),
                    (["model", sp + ".h5md"], "not a cg results file"),
                    (["model", os.path.join(scratch, "prop.h5")], "needs a 1-D histogram"),
                    (["sde", mp + ".h5", "--start", "5"], "outside the model"),
                    (["sde", mp + ".h5", "--walkers", "2", "--start", "0,0,0"], "one per walker"),
                    (["sde", mp + ".h5", "--frame-time", "0.025", "--every", "3"], "give one"),
                    (["sde", mp + ".h5", "--frame-time", "0.025", "--dt", "0.01"], "not a whole number")):
    p = run(*args, expect=1)
    check(words in p.stderr and p.stderr.count("\n") == 1, f"cg {' '.join(args)}: {p.stderr.strip()[:300]}")
import random as random_ou  # noqa: E402
rng_ou = random_ou.Random(8)
# The n-D model (a 2-D X): a 2-D Ornstein-Uhlenbeck table (F = (x^2 + y^2) / 2, D = 1), its
# model with one D tensor, cg sde on it with periodic ends (a smoke test; the 2-D round trip on
# LAMMPS is tests/roundtrip_well2d_test.py), the walkers written as x, y, and the errors.
ou2 = os.path.join(scratch, "ou2.csv")
with open(ou2, "w") as f:
    f.write("time,x,y\n")
    ox = oy = 0.0
    for i in range(20000):
        f.write(f"{0.01 * i:.2f},{ox:.6f},{oy:.6f}\n")
        ox += -ox * 0.01 + math.sqrt(0.02) * rng_ou.gauss(0, 1)
        oy += -oy * 0.01 + math.sqrt(0.02) * rng_ou.gauss(0, 1)
xy = ["--column", "x", "--column", "y", "--bins", "8", "--range=-2.5:2.5", "--range=-2.5:2.5"]
h2, k2 = os.path.join(scratch, "h2"), os.path.join(scratch, "k2")
run("omega", ou2, *xy, "-o", h2, "-q")
run("km", ou2, *xy, "--lags", "1,2", "-o", k2, "-q")
p = run("model", h2 + ".h5", k2 + ".h5", "-o", h2 + "-m", "--constant-diffusion", "--json")
m2 = json.loads(p.stdout)["results"][0]
check(m2["kind"] == "fokker-planck-model-nd" and len(m2["columns"]["x"]) == 121 * 121 and
      "constant" in m2["info"]["D_fit"] and 0.8 < m2["columns"]["D_xx"][0] < 1.2,
      f"a 2-D model: {m2['kind']}, {m2['info'].get('D_fit')}, D_xx {m2['columns']['D_xx'][0]}")
s2 = json.loads(run("sde", h2 + "-m.h5", "--walkers", "20", "--time", "5", "--lower", "periodic", "--upper",
                    "periodic", "-o", h2 + "-s", "--json").stdout)
back2 = json.loads(run("info", h2 + "-s.h5md", "--json").stdout)
check(s2["frames"] > 1 and s2["refused_steps"] == 0 and back2["atoms"] == 20,
      f"cg sde of the 2-D model: {s2}, {back2.get('atoms')}")
# The histogram's range is wider than the data: an absorbing end there is out of reach, a warning.
hw = os.path.join(scratch, "h2w")
run("omega", ou2, "--column", "x", "--column", "y", "--bins", "12", "--range=-6:6", "--range=-6:6", "-o", hw, "-q")
run("model", hw + ".h5", k2 + ".h5", "--constant-diffusion", "-o", hw + "-m", "-q")
p = run("sde", hw + "-m.h5", "--walkers", "8", "--time", "2", "--lower", "absorbing,reflecting")
check("no filled bin next to it" in p.stderr and "no walker was absorbed" in p.stderr and "refused" in p.stdout,
      f"an absorbing end out of the domain's reach: {p.stderr.strip()[:300]} / {p.stdout.strip()[:200]}")
for args, words in ((["model", h2 + ".h5"], "no Kramers-Moyal result of a 2-D variable"),
                    (["model", h2 + ".h5", k2 + ".h5", "--lammps-table", os.path.join(scratch, "t.table"), "--kT",
                      "1"], "this model is n-D"),
                    (["model", wp + ".h5", "--constant-diffusion"], "for an n-D model"),
                    (["model", h2 + ".h5", k2 + ".h5", "--diffusion", "propagator"], "is for 1-D"),
                    (["sde", h2 + "-m.h5", "--start", "1"], "give 2, or 2 per walker"),
                    (["sde", h2 + "-m.h5", "--lower", "periodic,periodic,reflecting"], "one per axis"),
                    (["model", h2 + ".h5", k2 + ".h5", "--nodes", "50"], "--nodes is for a 1-D model"),
                    (["model", h2 + ".h5", h2 + ".h5", k2 + ".h5"], "2 histograms"),
                    (["model", h2 + ".h5", k2 + ".h5", k2 + ".h5"], "2 Kramers-Moyal results")):
    p = run(*args, expect=1)
    check(words in p.stderr and p.stderr.count("\n") == 1, f"cg {' '.join(args)}: {p.stderr.strip()[:300]}")

# The exports load in LAMMPS: a distance-like X (an OU series around 1.2, written as an .xvg
# table), its model, the table as bond_style table, and LAMMPS's bond energy at r = 1.25 equal to
# the table's own value there (LAMMPS interpolates it; lj units normalise thermo energies by the
# atoms unless told not to).
import random  # noqa: E402
rng = random.Random(5)
xvg = os.path.join(scratch, "r.xvg")
with open(xvg, "w") as f:
    f.write('@ s0 legend "r"\n')
    v = 0.0
    for t in range(40000):
        v = 0.95 * v + math.sqrt(1 - 0.95 ** 2) * rng.gauss(0, 1)
        f.write(f"{t * 0.01:.4f} {1.2 + 0.08 * v:.6f}\n")
rp, rk = os.path.join(scratch, "rhist"), os.path.join(scratch, "rkm")
run("omega", xvg, "--column", "r", "--bins", "16", "-o", rp, "-q")
run("km", xvg, "--column", "r", "--bins", "10", "--lags", "1,2,3", "-o", rk, "-q")
table = os.path.join(scratch, "pmf.table")
run("model", rp + ".h5", rk + ".h5", "--lammps-table", table, "--gromacs-table", os.path.join(scratch, "pmf.xvg"),
    "--kT", "1", "--diffusion", "kramers-moyal", "-q")
rows = [tuple(map(float, l.split())) for l in open(table) if l.strip() and l.split()[0].isdigit()]
check(len(rows) == 201 and all(rows[i][1] < rows[i + 1][1] for i in range(200)), "the table: 201 rising r values")
r0 = 1.25
k = max(i for i in range(len(rows)) if rows[i][1] <= r0)
w = (r0 - rows[k][1]) / (rows[k + 1][1] - rows[k][1])
e_table = (1 - w) * rows[k][2] + w * rows[k + 1][2]
lmp_in = os.path.join(scratch, "in.table")
with open(lmp_in, "w") as f:
    f.write(f"""units lj
atom_style bond
region box block -5 5 -5 5 -5 5
create_box 1 box bond/types 1 extra/bond/per/atom 1
create_atoms 1 single 0 0 0
create_atoms 1 single {r0} 0 0
mass 1 1
bond_style table linear 2000
bond_coeff 1 {table} CG_PMF
create_bonds single/bond 1 1 2
thermo_style custom step ebond
thermo_modify format float %.10g norm no
run 0
""")
lp = subprocess.run(["lmp", "-in", lmp_in, "-log", "none"], capture_output=True, text=True, cwd=scratch)
e_lmp = None
lines = lp.stdout.splitlines()
for i, line in enumerate(lines):
    if line.split()[:2] == ["Step", "E_bond"] and i + 1 < len(lines):
        e_lmp = float(lines[i + 1].split()[1])
check(lp.returncode == 0 and e_lmp is not None and abs(e_lmp - e_table) < 1e-3 * max(1, abs(e_table)),
      f"LAMMPS reads the exported table: E_bond {e_lmp} at r = {r0}, the table's {e_table}: {lp.stdout[-400:]}")

# cg modes (round trip (c)): the same numbers from the dump, the trr and the H5MD of one run, and
# its kT and <|rho_k|^2>/V recomputed here from the H5MD's positions and velocities (h5py).
mres = {}
for name in ("lj.dump", "lj.h5md"):
    mres[name] = json.loads(run("modes", d(name), "--mass", "*=1", "--json", "-q").stdout)["results"][0]["scalars"]
with h5py.File(d("lj.h5md"), "r") as f:
    g = f["particles"][list(f["particles"])[0]]
    pos, vel = g["position/value"][()], g["velocity/value"][()]
    edges = g["box/edges"]
    box = edges["value"][()] if isinstance(edges, h5py.Group) else edges[()]
Lh = float(np.asarray(box).reshape(-1, 3)[0][0]) if box is not None else mres["lj.h5md"]["volume"] ** (1 / 3)
kk = 2 * math.pi / Lh
jt2 = rho2 = count = 0.0
for fr in range(pos.shape[0]):
    for a in range(3):
        ph = [kk * x[a] for x in pos[fr]]
        for part in (math.cos, math.sin):
            w = [part(v) for v in ph]
            rho2 += sum(w) ** 2
            for b in ((a + 1) % 3, (a + 2) % 3):
                jt2 += sum(wi * vel[fr][i][b] for i, wi in enumerate(w)) ** 2
            count += 1
n_at = pos.shape[1]
kT_ref, S_ref = jt2 / (2 * count) * 2 / n_at, rho2 / count * 2 / Lh ** 3
mh = mres["lj.h5md"]
check(abs(mh["kT_1"] - kT_ref) < 1e-9 * kT_ref and abs(mh["density_fluctuation_1"] - S_ref) < 1e-9 * S_ref,
      f"cg modes kT {mh['kT_1']} and S {mh['density_fluctuation_1']} vs numpy {kT_ref}, {S_ref}")
check(all(abs(mres["lj.dump"][q] - mh[q]) < 1e-6 * abs(mh[q]) for q in ("kT_1", "density_fluctuation_1")),
      "cg modes: the dump and the H5MD of one run agree")
# The run's kinetic temperature from every atom, sum m v^2 / (3N - 3) over all frames.
kin_ref = float((vel.astype(float) ** 2).sum(axis=(1, 2)).mean()) / (3 * n_at - 3)
check(abs(mh["kinetic_temperature"] - kin_ref) < 1e-9 * kin_ref and 0 < mh["kinetic_temperature_error"] < 0.05 * kin_ref,
      f"cg modes kinetic_temperature {mh['kinetic_temperature']} +- {mh['kinetic_temperature_error']} vs numpy {kin_ref}")
p = run("modes", d("lj.gro"), "--mass", "*=1", expect=1)
check("at least 32" in p.stderr and p.stderr.count("\n") == 1, f"cg modes of one frame: {p.stderr.strip()[:200]}")
p = run("modes", d("lj.xtc"), "--mass", "*=1", expect=1)
check("velocities" in p.stderr, f"cg modes without velocities: {p.stderr.strip()[:200]}")
p = run("modes", d("triclinic.dump"), "--mass", "*=1", expect=1)
check("orthogonal" in p.stderr or "cubic" in p.stderr, f"cg modes of a triclinic box: {p.stderr.strip()[:200]}")

# cg fluid: a van der Waals fluid's state points -> the scene -> cg simulate runs it; and bad
# state tables.
states = os.path.join(scratch, "vdw-states.csv")
with open(states, "w") as f:
    f.write("rho,T,T_error,P,P_error,e\n")
    for r_ in (0.3, 0.35, 0.4, 0.45, 0.5):
        for T_ in (1.0, 1.25, 1.5, 1.75, 2.0):
            P_ = r_ * T_ / (1 - 0.3 * r_) - r_ * r_
            f.write(f"{r_},{T_},{1e-4 * T_},{P_},{1e-4 * abs(P_) + 1e-5},{1.5 * T_ - r_}\n")
fp = os.path.join(scratch, "vdw")
fl = json.loads(run("fluid", states, "--density", "0.4", "--temperature", "1.5", "--eta", "1", "--kappa", "1",
                    "--particle-mass", "200", "--particles", "5", "--json", "-q", "-o", fp).stdout)["results"][0]
check(abs(fl["scalars"]["pressure"] - (0.4 * 1.5 / 0.88 - 0.16)) < 1e-4 and fl["scalars"]["chi2_dof"] < 2,
      f"cg fluid: the van der Waals pressure {fl['scalars']['pressure']}")
scene = open(fp + ".toml").read()
check('table = "vdw.eos.txt"' in scene and "kind = \"sdpd\"" in scene, f"cg fluid's scene: {scene[:300]}")
run("simulate", fp + ".toml", "--steps", "600", "--threads", "1", "-q")
th = open(fp + "-sdpd.thermo.csv").read().splitlines()
check(len(th) > 2, "the scene of cg fluid runs in cg simulate")
bad = os.path.join(scratch, "bad-states.csv")
for text, words in (("rho,T,P\n0.4,1,1\n", "the columns rho, T, P and e"),
                    ("rho,T,P,e\n0.4,1,1,x\n", "line 2: e = 'x'"),
                    ("rho,T,P,e\n0.4,1,1,1\n0.5,1,1,1\n", "at least 3 densities")):
    with open(bad, "w") as f:
        f.write(text)
    p = run("fluid", bad, "--density", "0.4", "--temperature", "1", "--eta", "1", "--kappa", "1",
            "--particle-mass", "10", "-o", fp + "-bad", expect=1)
    check(words in p.stderr and p.stderr.count("\n") == 1, f"cg fluid of {text!r}: {p.stderr.strip()[:200]}")
p = run("fluid", states, "--density", "0.4", "--temperature", "5", "--eta", "1", "--kappa", "1",
        "--particle-mass", "10", "-o", fp + "-bad", expect=1)
check("outside the state points" in p.stderr, f"cg fluid at a state beyond the points: {p.stderr.strip()[:200]}")
fifo = os.path.join(scratch, "states.fifo")
if not os.path.exists(fifo):
    os.mkfifo(fifo)
try:
    p = subprocess.run([cg, "fluid", fifo, "--density", "0.4", "--temperature", "1.5", "--eta", "1", "--kappa", "1",
                        "--particle-mass", "10", "-o", fp + "-bad"], capture_output=True, text=True, timeout=20)
    check(p.returncode == 1 and "not a regular file" in p.stderr, f"cg fluid of a FIFO: {p.stderr.strip()[:200]}")
except subprocess.TimeoutExpired:
    check(False, "cg fluid of a FIFO hangs")
p = run("fluid", states, "--density", "0.4", "--temperature", "1.5", "--eta", "1", "--kappa", "1",
        "--particle-mass", "10", "--h-ratio", "nan", "-o", fp + "-bad", expect=1)
check("--h-ratio" in p.stderr, f"cg fluid --h-ratio nan: {p.stderr.strip()[:200]}")
p = run("fluid", states, "--density", "0.4", "--temperature", "1.5", "--eta", d("lj.dump"), "--kappa", "1",
        "--particle-mass", "10", "-o", fp + "-bad", expect=1)
check(p.stderr.count("\n") == 1, f"cg fluid --eta of a file that is not results: {p.stderr.strip()[:200]}")

# A scene's window: an empty or a bad one is an error that names the scene's key, not --window.
for w, words in (("[]", "[green_kubo] window []: START:END"), ("[0.6, 0.2]", "[green_kubo] window [0.6,0.2]: START:END"),
                 ("[0, 50]", "[green_kubo] window 0:50")):
    with open(sc, "w") as f:
        f.write(f"[input]\nfile = '{d('lj.dump')}'\ntimestep = 0.005\n[green_kubo]\nmax_lag = 10\n"
                f"window = {w}\n")
    p = run("analyze", sc, expect=1)
    check(words in p.stderr and "--window" not in p.stderr, f"scene window = {w}: {p.stderr.strip()[:300]}")
p = run("--version")
check(p.stdout.strip() != "" and p.stderr == "", "cg --version prints the version")

finish()
