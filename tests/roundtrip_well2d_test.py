"""Round trip (a) in 2-D, in short (docs/roundtrips.md; bench/roundtrip_well2d.sh in full): 32
Langevin particles in real LAMMPS in the plane, in U(x, y) = (x^2 - 1)^2 + 2 (y - x/2)^2 with
D = kT / (m gamma) = 0.01 on both axes (bench/in.roundtrip-well2d), for 600 tau. X = (x, y): the
2-D histogram and the Kramers-Moyal tensor -> cg model (the n-D model) -> cg sde -> both measured
alike. Checks: the model's F against U and its D against 0.01 where the particles are, the zero
drift of an even variable left out of the model, the model's 2-D histogram bin by bin against the
MD's, and the correlation time of x, the rates between the wells and the fraction in the left one
within the combined 3 sigma.

usage: roundtrip_well2d_test.py CG_BINARY BENCH_DIR SCRATCH_DIR
"""
import json
import math
import os
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402

cg, bench, scratch = sys.argv[1:4]
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)


def run(*args, expect=0):
    p = subprocess.run([cg, *args], capture_output=True, text=True)
    if p.returncode != expect:
        print(f"FAIL: cg {' '.join(args)} exited {p.returncode}: {p.stderr[-400:]}")
        sys.exit(1)
    return p


w = lambda name: os.path.join(scratch, name)  # noqa: E731
lp = subprocess.run(["lmp", "-var", "n", "32", "-var", "steps", "300000", "-var", "seed", "11", "-var", "out",
                     w("md.dump"), "-in", os.path.join(bench, "in.roundtrip-well2d"), "-log", "none", "-screen",
                     "none"])
check(lp.returncode == 0 and os.path.exists(w("md.dump")), "LAMMPS ran the particles in the plane")
var = ["--var", "position", "--components", "xy", "--timestep", "0.002"]
grid = ["--range=-2:2", "--range=-2:2"]
run("omega", w("md.dump"), *var, "--bins", "20", "--bins", "16", *grid, "-o", w("hist"), "-q")
run("km", w("md.dump"), *var, "--bins", "10", "--bins", "8", *grid, "--lags", "20,30,40", "-o", w("km"), "-q")
run("drift", w("md.dump"), *var, "--bins", "10", "--bins", "8", *grid, "-o", w("drift"), "-q")
model = json.loads(run("model", w("hist.h5"), w("km.h5"), w("drift.h5"), "-o", w("model"), "--json").stdout)
m = model["results"][0]
check(m["kind"] == "fokker-planck-model-nd", f"a 2-D histogram makes the n-D model: {m['kind']}")
info = dict(m["info"]) if isinstance(m["info"], list) else m["info"]
check("left out" in info.get("v_from", ""), f"the zero drift of positions is left out: {info.get('v_from')}")
c = m["columns"]
x, y, F, dom = c["x"], c["y"], c["F"], c["domain"]
U = [(a * a - 1) ** 2 + 2 * (b - a / 2) ** 2 for a, b in zip(x, y)]
inner = [i for i in range(len(x)) if dom[i] and U[i] < 3]
shift = sum(F[i] - U[i] for i in inner) / len(inner)
rms = math.sqrt(sum((F[i] - U[i] - shift) ** 2 for i in inner) / len(inner))
print(f"F - U over {len(inner)} nodes with U < 3 kT: rms {rms:.3f} kT")
check(rms < 0.3, f"the model's F is U within 0.3 kT where the particles are: rms {rms:.3f}")
weight = [math.exp(-U[i]) for i in inner]
for comp, exact in (("D_xx", 0.01), ("D_yy", 0.01), ("D_xy", 0.0)):
    worst = max(abs(c[comp][i] - exact) / c[comp + "_error"][i] for i in inner)
    mean = sum(wi * c[comp][i] for wi, i in zip(weight, inner)) / sum(weight)
    print(f"{comp}: mean over exp(-U) {mean:.5f} (exact {exact}), largest deviation {worst:.2f} sigma")
    check(worst < 4, f"the model's {comp} is {exact} within 4 of its errors where the particles are: {worst:.2f}")
    check(abs(mean - exact) < 0.05 * 0.01, f"the model's mean {comp} is {exact} within 5 % of D: {mean:.5f}")
run("sde", w("model.h5"), "--walkers", "128", "--time", "600", "--frame-time", "0.1", "--seed", "3", "-o", w("sde"),
    "-q")
run("omega", w("sde.h5md"), "--var", "position", "--components", "xy", "--bins", "20", "--bins", "16", *grid,
    "-o", w("sde-hist"), "-q")


def table(path):
    with open(path) as f:
        head = f.readline().strip().split(",")
        return [dict(zip(head, line.strip().split(","))) for line in f]


a, b = table(w("hist.histogram.csv")), table(w("sde-hist.histogram.csv"))
z2 = [((float(p["density"]) - float(q["density"])) ** 2 /
       (float(p["density_error"]) ** 2 + float(q["density_error"]) ** 2))
      for p, q in zip(a, b) if int(p["count"]) > 20 and int(q["count"]) > 20]
print(f"2-D histogram, model against MD: chi2 per bin {sum(z2) / len(z2):.3f} over {len(z2)} bins")
check(len(z2) > 100 and sum(z2) / len(z2) < 1.5, "the model's 2-D histogram is the MD's within errors")
states = ["--components", "x", "--states", "-0.5,0.5", "--window", "50", "--json", "-q"]
md = json.loads(run("kinetics", w("md.dump"), "--timestep", "0.002", *states).stdout)["results"][0]["scalars"]
cgm = json.loads(run("kinetics", w("sde.h5md"), *states).stdout)["results"][0]["scalars"]
for key in ("tau", "rate_AB", "rate_BA", "fraction_A"):
    p, ep, q, eq = cgm[key], cgm[key + "_error"], md[key], md[key + "_error"]
    print(f"{key}: model {p:.4g} +- {ep:.2g}, MD {q:.4g} +- {eq:.2g}")
    check(abs(p - q) < 3 * math.hypot(ep, eq), f"{key} of the 2-D model within 3 sigma of the MD's")
finish()
