"""cg on files other programs wrote, in the shapes users have (issue 12): GROMACS's float32 times
(gmx trjconv), a 2-D LAMMPS run, a dump of one group with the whole system's data file, an xtc of
one index group with the whole system's .tpr, a dump without atom ids whose atoms reorder, a
restarted run appended to its dump, H5MD from MDAnalysis and h5py (units, velocities saved at
their own steps, two particle groups), LAMMPS's official data files (tabs, no style comment).

usage: real_files_test.py CG_BINARY DATA_DIR INPUTS_DIR SCRATCH_DIR
"""
import json
import os
import shutil
import subprocess
import sys
import warnings

warnings.simplefilter("ignore")
import h5py  # noqa: E402
import numpy as np  # noqa: E402

cg, data, inputs, scratch = sys.argv[1:5]
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402

env = dict(os.environ, GMX_MAXBACKUP="-1")


def run(*args, expect=0):
    p = subprocess.run([cg, *args], capture_output=True, text=True, cwd=scratch)
    check(p.returncode == expect, f"cg {' '.join(args)} exited {p.returncode}, expected {expect}: {p.stderr.strip()[:400]}")
    return p


def result(*args, k=0):
    p = run(*args, "--json", "-q")
    return json.loads(p.stdout)["results"][k] if p.returncode == 0 else None


def s(name):
    return os.path.join(scratch, name)


def d(name):
    return os.path.join(data, name)


# --- float32 times: gmx trjconv rewrites the bundled run with frames 0.1 ps apart -------------
for ext in ("xtc", "trr"):
    subprocess.run(["gmx", "-quiet", "trjconv", "-f", d("lj.trr"), "-o", s(f"ps.{ext}"), "-t0", "0",
                    "-timestep", "0.1"], input="0\n", capture_output=True, text=True, env=env, check=True)
    r = result("km", s(f"ps.{ext}"), "--lags", "1,2")
    check(r and abs(r["scalars"]["dt"] - 0.1) < 1e-7, f"{ext} of float32 times 0.1 apart: km dt {r and r['scalars']['dt']}")
    p = run("gk", s(f"ps.{ext}"), "--preset", "self-diffusion", "--route", "einstein", "--json")
    check("not evenly spaced" not in p.stderr, f"{ext}: float32 times called uneven: {p.stderr[:300]}")
# The same run's D from the integer-time original and the 0.1-ps copy: D scales with 1/dt (x 10).
r1 = result("gk", d("lj.xtc"), "--preset", "self-diffusion", "--route", "einstein", "--max-lag", "5")
r2 = result("gk", s("ps.xtc"), "--preset", "self-diffusion", "--route", "einstein", "--max-lag", "5")
c1, c2 = r1["columns"]["D"][-1], r2["columns"]["D"][-1]
check(abs(c2 / c1 - 10) < 1e-4, f"running D at lag 5: {c1} per frame of 1, {c2} per 0.1 ps: ratio {c2 / c1}")
# A selection by time takes a frame whose float32 time is the bound as stored (2.3 is stored as
# 2.29999995, 4.3 as 4.30000019): --time-begin 2.3 --time-end 4.3 are frames 23 to 43, streamed
# (Einstein) as held whole, and the frames of --begin 23 --end 44.
for ext in ("xtc", "trr"):
    by_time = ["--time-begin", "2.3", "--time-end", "4.3"]
    a = result("omega", s(f"ps.{ext}"), "--var", "position", "--components", "z", *by_time)
    b = result("omega", s(f"ps.{ext}"), "--var", "position", "--components", "z", "--begin", "23", "--end", "44")
    check(a and b and a["scalars"]["samples"] == b["scalars"]["samples"] == 21 * 256,
          f"{ext}: --time-begin 2.3 --time-end 4.3 take frames 23-43: {a and a['scalars']['samples']} samples")
    g = [result("gk", s(f"ps.{ext}"), "--preset", "self-diffusion", "--route", "einstein", "--max-lag", "2", *x)
         for x in (by_time, by_time + ["--in-memory"], ["--begin", "23", "--end", "44"])]
    check(all(g) and g[0]["info"]["memory"].startswith("streamed") and
          g[0]["columns"]["D"] == g[2]["columns"]["D"] and
          max(abs(u - v) for u, v in zip(g[0]["columns"]["D"], g[1]["columns"]["D"])) < 1e-12 * max(g[1]["columns"]["D"]),
          f"{ext}: the streamed selection by time as held whole and by index")
# --timestep puts step x dt in place of the stored times (trjconv keeps the steps: every 40).
r = result("km", s("ps.xtc"), "--lags", "1", "--timestep", "0.002")
check(r and abs(r["scalars"]["dt"] - 0.08) < 1e-12, f"--timestep 0.002 with steps every 40: dt {r and r['scalars']['dt']}")

# --- LAMMPS: a 2-D run, its dump of one group, a dump without ids, a restart appended ---------
subprocess.run(["lmp", "-in", os.path.join(inputs, "real_files.lmp"), "-log", "none", "-screen", "none"],
               cwd=scratch, check=True)
r = result("gk", s("real2d.dump"), "--preset", "self-diffusion", "--route", "einstein")
check(r and "components xy" in r["info"]["quantity"], f"2-D self-diffusion uses x and y: {r and r['info']}")
check(r and any("z constant" in w for w in r["warnings"]), "2-D: the frozen z is reported")
# D from x and y alone equals the mean of the per-component D's (not 2/3 of it).
rx = result("gk", s("real2d.dump"), "--preset", "self-diffusion", "--route", "einstein", "--components", "x", "--max-lag", "20")
ry = result("gk", s("real2d.dump"), "--preset", "self-diffusion", "--route", "einstein", "--components", "y", "--max-lag", "20")
rxy = result("gk", s("real2d.dump"), "--preset", "self-diffusion", "--route", "einstein", "--max-lag", "20")
mean = (rx["columns"]["D"][-1] + ry["columns"]["D"][-1]) / 2
check(abs(rxy["columns"]["D"][-1] / mean - 1) < 1e-9, f"2-D D(tau) {rxy['columns']['D'][-1]} against the mean of x and y {mean}")
info = json.loads(run("info", "--json", s("real2d-group.dump")).stdout)
check(info["has_velocities"], "a 2-D dump's vx vy are velocities")
check(json.loads(run("info", "--json", s("real2d.dump")).stdout)["has_forces"], "a 2-D dump's fx fy (with fz) are forces")
# The dump of one group with the data file of the whole system: matched by atom id.
p = run("omega", s("real2d-group.dump"), "--var", "com", "--topology", s("real2d.data"))
check("matched by atom id" in p.stderr, f"group dump with the full data file: {p.stderr[:300]}")
p = run("km", s("real2d-noid.dump"), "--lags", "1", expect=1)
check("change order" in p.stderr and "write the id column" in p.stderr, f"dump without ids that reorders: {p.stderr[:300]}")
p = run("gk", s("real2d-bare.dump"), "--preset", "self-diffusion", "--route", "einstein", expect=1)
check("change order" in p.stderr and "% of" in p.stderr, f"no ids and no types: a reorder shows as leaps across the box: {p.stderr[:300]}")
p = run("omega", s("real2d-noid.dump"), "--var", "com", "--mass", "1=1", "--mass", "2=1")  # the centre of mass of all: any order
check(p.returncode == 0, "the centre of mass of all atoms needs no ids")
p = run("km", s("real2d-continued.dump"), "--lags", "1", expect=1)
check("repeats step 2000" in p.stderr, f"restart appended: the repeated step is named: {p.stderr[:300]}")
check("not evenly spaced" in p.stderr and "frame 20" in p.stderr, f"restart appended: TIME restarting is refused, naming the frame: {p.stderr[:400]}")
r = result("km", s("real2d-continued.dump"), "--lags", "1", "--timestep", "0.005")
check(r and abs(r["scalars"]["dt"] - 0.5) < 1e-12 and r["scalars"].get("samples", 31 * 144) in (31 * 144, 30 * 144),
      f"restart appended, --timestep: 31 distinct steps, dt 0.5: {r and r['scalars']}")

# --- an xtc of one index group, with the whole system's .tpr ---------------------------------
with open(s("full.ndx"), "w") as f:
    f.write("[ System ]\n" + " ".join(map(str, range(1, 257))) + "\n[ middle ]\n" + " ".join(map(str, range(11, 95))) + "\n")
subprocess.run(["gmx", "-quiet", "trjconv", "-s", d("lj.tpr"), "-f", d("lj.trr"), "-n", s("full.ndx"), "-o", s("sub.xtc")],
               input="1\n", capture_output=True, text=True, env=env, check=True)
p = run("omega", s("sub.xtc"), "--var", "com", "--topology", d("lj.tpr"), expect=1)
check("--index" in p.stderr, f"subset xtc without an index file: {p.stderr[:300]}")
p = run("omega", s("sub.xtc"), "--var", "com", "--topology", d("lj.tpr"), "--index", s("full.ndx"))
check("index group 'middle'" in p.stderr, f"subset xtc matched to its index group: {p.stderr[:300]}")

# --- H5MD: MDAnalysis's units (UTF-8 strings), h5py with per-element steps and two groups -----
subprocess.run(["/usr/bin/python3", "-c", f"""
import warnings; warnings.filterwarnings('ignore')
import MDAnalysis as mda
u = mda.Universe({d('lj.gro')!r}, {d('lj.trr')!r})
with mda.Writer({s('mda.h5md')!r}, n_atoms=u.atoms.n_atoms, velocities=True) as w:
    for ts in u.trajectory: w.write(u.atoms)
"""], check=True)
units = json.loads(run("info", "--json", s("mda.h5md")).stdout)["units"]
check(units and units["length"] == "nm" and units["time"] == "ps" and units["velocity"] == "nm ps-1", f"MDAnalysis H5MD units: {units}")
T, N = 10, 4
pos = np.arange(T * N * 3, dtype=float).reshape(T, N, 3)
with h5py.File(s("steps.h5md"), "w") as f:
    f.create_group("h5md").attrs["version"] = [1, 1]
    for name, every in (("fluid", 1), ("wall", 1)):
        g = f.create_group(f"particles/{name}")
        g["position/value"] = pos + (0 if name == "fluid" else 1000)
        g["position/value"].attrs["unit"] = "nm"
        g["position/step"] = np.arange(T) * 10
        g["position/time"] = np.arange(T) * 0.02
        g["velocity/value"] = pos[::2] * 0 + np.arange(0, T, 2)[:, None, None] * 10  # v = its step
        g["velocity/step"] = np.arange(0, T, 2) * 10
        g["velocity/time"] = np.arange(0, T, 2) * 0.02
p = run("info", s("steps.h5md"))
check("particle groups fluid, wall" in p.stderr, f"two particle groups are named: {p.stderr[:300]}")
p = run("info", "--json", "--particles", "wall", s("steps.h5md"))
p = run("convert", s("steps.h5md"), s("wall.h5md"), "--particles", "wall", "--stride", "2")
with h5py.File(s("wall.h5md")) as f:
    v = f["particles/trajectory/velocity/value"][:, 0, 0]
    x = f["particles/trajectory/position/value"][:, 0, 0]
    st = f["particles/trajectory/position/step"][:]
check(list(v) == list(st), f"velocities paired by step, not by row: v {list(v)} at steps {list(st)}")
check(x[0] >= 1000, "--particles wall reads the second group")
p = run("km", s("steps.h5md"), "--lags", "1", "--var", "position")  # positions only: fine
p = run("drift", s("steps.h5md"), expect=1)
check("no velocities" in p.stderr and "--stride" in p.stderr, f"velocities at other steps: the error says so: {p.stderr[:300]}")

# --- LAMMPS's official data files ------------------------------------------------------------
ex = "/usr/share/lammps/examples"
if os.path.isdir(ex):
    t = json.loads(run("info", "--json", f"{ex}/rigid/data.rigid").stdout)
    check(t.get("atoms") == 81, f"data.rigid (tabs) read: {t.get('atoms')}")
    p = run("info", f"{ex}/micelle/data.micelle", expect=1)
    check("--atom-style" in p.stderr, f"data.micelle hint names an option: {p.stderr[:200]}")
    t = json.loads(run("info", "--json", "--atom-style", "bond", f"{ex}/micelle/data.micelle").stdout)
    check(t.get("atoms") == 1200, "data.micelle with --atom-style bond")
else:
    check(False, "lammps-examples is not installed (scripts/setup.sh installs it)")

# --- convert: never over its input, nothing written for no frames, LAMMPS units kept ---------
shutil.copy(d("lj.xtc"), s("a.xtc"))
size = os.path.getsize(s("a.xtc"))
p = run("convert", s("a.xtc"), s("a.xtc"), expect=1)
check(os.path.getsize(s("a.xtc")) == size, "convert a.xtc a.xtc leaves the input as it was")
p = run("convert", d("lj.dump"), s("none.h5md"), "--timestep", "0.005", "--begin", "100", expect=1)
check(not os.path.exists(s("none.h5md")) and "no frame selected" in p.stderr, "convert of no frames writes nothing")
check(not [n for n in os.listdir(scratch) if n.startswith(".")], f"no staged files left: {os.listdir(scratch)}")

# --- defaults and documented behaviour (issue 12, items 8-12) ---------------------------------
# Omega of positions bins them in the box (as gmx density does), edges at the data's extremes:
# a uniform liquid reads uniform in every bin, the edge bins too.
r = result("omega", d("lj-unwrapped.dump.gz"), "--bins", "5")
xs, dens, err = r["columns"]["x"], r["columns"]["density"], r["columns"]["density_error"]
L = 6.71838
check(0 < xs[0] < L / 5 and L - L / 5 < xs[-1] < L, f"positions binned in the box: centres {xs}")
mean = sum(dens) / len(dens)
check(all(abs(v - mean) < 4 * e for v, e in zip(dens, err)), f"uniform density in every bin: {dens} +- {err}")
check("wrapped into the box" in r["info"].get("unwrapping", ""), f"omega says how it unwrapped: {r['info']}")
r = result("omega", d("lj-unwrapped.dump.gz"), "--bins", "5", "--unwrap", "auto")
check(xs[0] - 0.5 > r["columns"]["x"][0], "--unwrap auto keeps the unwrapped positions")
r = result("omega", d("lj.dump"), "--bins", "1")
check(r and r["columns"]["count"][0] == 51 * 256, f"--bins 1 holds every sample: {r and r['columns']['count']}")
# Cell fields: masses for all atoms with --mass '*=M'; an invariant needs a tensor, not replicas.
p = run("gk", d("lj.h5md"), "--var", "cells", "--cells", "3,3,3", expect=1)
check("a cell field needs atom masses" in p.stderr and "*=M" in p.stderr, f"cells without masses: {p.stderr[:300]}")
p = run("gk", d("lj.h5md"), "--var", "cells", "--cells", "3,3,3", "--mass", "*=1", "--max-lag", "5")
r = result("gk", d("lj.dump"), "--var", "cells", "--cells", "3,3,3", "--mass", "*=1", "--timestep", "0.005",
           "--max-lag", "5", "--invariant", ",".join(["1"] * 27))
check(r and "D_c1c2_plateau" in r["scalars"] and ("invariant_1" in r["info"] or "tensor" in r["info"]),
      f"an invariant of cell fields makes the cells one tensor's components: {r and r['info']}")
p = run("gk", d("lj.dump"), "--var", "cells", "--cells", "3,3,3", "--mass", "*=1", "--timestep", "0.005",
        "--invariant", "1,1,1,1,1", expect=1)
check("cells of a field are replicas" in p.stderr, f"an invariant of the wrong length is refused, not ignored: {p.stderr[:300]}")
# The options of a result are kept with it.
p = run("gk", d("lj-pressure.ave"), "--column", "c_press[4]", "--flux", "--max-lag", "50", "-o", s("prov/pxy"))
with h5py.File(s("prov/pxy.h5")) as f:
    opts = json.loads(f["provenance"].attrs["options"])
check(opts.get("--max-lag") == "50", f"gk records --max-lag in its provenance: {opts}")
p = run("plot", s("prov/pxy.h5"), "-o", s("new/dir/pxy"))
check(os.path.exists(s("new/dir")), "cg plot -o into a folder that does not exist yet")
# 2-D H5MD: written as the specification allows, with a warning that MDAnalysis reads only 3-D.
p = run("convert", d("lj.trr"), s("d2.h5md"), "--dimension", "2")
check("MDAnalysis" in p.stderr, f"convert --dimension 2 warns: {p.stderr[:200]}")
with h5py.File(s("d2.h5md")) as f:
    dim = f["particles/trajectory/box"].attrs["dimension"]
check(np.ndim(dim) == 0 and int(dim) == 2, f"box dimension is an integer scalar (H5MD 1.1): {dim!r}")
p = run("info", s("ps.xtc"))
check("(every 0.1)" in p.stdout, f"float32 times printed as stored: {p.stdout}")

# --- item 12: names, tables and messages -----------------------------------------------------
subprocess.run(["gmx", "-quiet", "rdf", "-f", d("lj.trr"), "-s", d("lj.tpr"), "-o", s("rdf.xvg"), "-ref", "all",
                "-sel", "all"], capture_output=True, text=True, env=env, check=True)
subprocess.run(["gmx", "-quiet", "gyrate", "-f", d("lj.trr"), "-s", d("lj.tpr"), "-o", s("gyrate.xvg")],
               input="0\n", capture_output=True, text=True, env=env, check=True)
cols = {c["name"]: c["unit"] for c in json.loads(run("info", "--json", s("gyrate.xvg")).stdout)["columns"]}
check("RgX" in cols and cols["RgX"] == "nm", f"xmgrace codes out of gmx gyrate's names: {cols}")
cols = {c["name"]: c["unit"] for c in json.loads(run("info", "--json", s("rdf.xvg")).stdout)["columns"]}
check(not any(u == "r" for u in cols.values()), f"g(r) is not a unit: {cols}")
subprocess.run(["lmp", "-in", os.path.join(inputs, "ave_files.lmp"), "-log", "none", "-screen", "none"],
               cwd=scratch, check=True)
t = json.loads(run("info", "--json", s("pxy.correlate")).stdout)
check(t.get("rows") == 4 and any(c["name"] == "c_p[4]*c_p[4]@2" for c in t["columns"]), f"ave/correlate read: {t.get('rows')}")
t = json.loads(run("info", "--json", s("layers.chunk")).stdout)
check(t.get("rows") == 3 and any(c["name"] == "density/number@5" for c in t["columns"]), f"ave/chunk read: {t.get('rows')}")
p = run("convert", s("argon-real.dump"), s("argon.h5md"))
with h5py.File(s("argon.h5md")) as f:
    lu = f["particles/trajectory/position/value"].attrs.get("unit")
    tu = f["particles/trajectory/position/time"].attrs.get("unit")
check(lu is not None and tu is not None, f"convert keeps a LAMMPS dump's real units: length {lu}, time {tu}")
p = run("info", d("lj.dump"), "--format", "nonsense", expect=1)
check("lammps-dump, xtc, trr, h5md, gro" in p.stderr, f"--format nonsense lists the formats: {p.stderr}")
p = run("info", "--check", s("real2d-tilt.dump"))
check("becomes triclinic" in p.stdout, f"a box that turns triclinic is described so: {p.stdout}")
p = run("info", "--check", s("real2d-continued.dump"))
check("repeats step 2000" in p.stderr and "goes back in time" in p.stderr, f"--check reports a restart appended: {p.stderr[:300]}")
r = result("gk", d("lj-pressure.ave"), "--column", "c_press[4]", "--column", "c_press[5]", "--column", "c_press[6]",
           "--preset", "viscosity", "--volume", "303.2", "--kT", "0.722", "--timestep", "0.005", "--max-lag", "100")
check(r and "eta" in r["scalars"] and "eta_unit" in r["info"], f"viscosity reported as eta with its unit: {r and list(r['scalars'])}")
p = run("gk", d("lj-pressure.ave"), "--column", "c_press[4]", "--flux", "--max-lag", "200")
check("rows more" in p.stdout and p.stdout.count("\n") < 80, "a long running integral is shortened on the terminal")
p = run("gk", d("lj-pressure.ave"), "--column", "c_press[4]", "--flux", "--max-lag", "200", "--all-rows")
check(p.stdout.count("\n") > 200, "--all-rows prints every row")
r = result("omega", d("lj-pressure.ave"), "--column", "c_press[4]", "--range", "-0.75:0.75", "--bins", "3")
first = list(r["columns"].values())[0] if r else []
check(first and first[1] == 0.0, f"a bin centre at zero is zero: {first}")

finish()
