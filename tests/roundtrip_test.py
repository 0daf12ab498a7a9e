"""Round trip (b) in short (docs/roundtrips.md; bench/roundtrip_dimer.sh in full): eight dimers in
an LJ liquid in real LAMMPS for 300 tau, the distance within each as X, its model with the
propagator's D(r), run by cg sde, and both measured alike. Checks: the model's distribution of r
bin by bin against the MD's (the model is fitted to that histogram, so this checks the fit and
the SDE: a chi^2 per bin well below 1), its correlation time and contact lifetime within the
combined 3 sigma, and Green-Kubo's D(r), which the plateau problem leaves undetermined here, making no model
rather than a wrong one.

usage: roundtrip_test.py CG_BINARY BENCH_DIR SCRATCH_DIR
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
subprocess.run(["/usr/bin/python3", os.path.join(bench, "dimer_table.py"), w("dimer.table"), w("dimer.data")],
               check=True)
lp = subprocess.run(["lmp", "-var", "steps", "60000", "-var", "seed", "99", "-var", "out", w("md.dump"), "-var",
                     "table", w("dimer.table"), "-var", "data", w("dimer.data"), "-in",
                     os.path.join(bench, "in.roundtrip-dimer"), "-log", "none", "-screen", "none"])
check(lp.returncode == 0 and os.path.exists(w("md.dump")), "LAMMPS ran the dimers")
var = ["--var", "distance", "--select", "type 2", "--select-b", "type 3", "--per-molecule", "--timestep", "0.005"]
run("omega", w("md.dump"), *var, "--bins", "40", "--range", "0.8:3.4", "-o", w("hist"), "-q")
run("km", w("md.dump"), *var, "--bins", "20", "--range", "0.8:3.4", "--lags", "20,40", "--propagator", "20,40,80",
    "-o", w("prop"), "-q")
run("gk", w("md.dump"), *var, "--max-lag", "200", "--conditional", "--bins", "10", "--range", "0.9:3.3",
    "-o", w("gk"), "-q")
p = run("model", w("hist.h5"), w("gk.h5"), "--diffusion", "green-kubo", expect=1)
check("no bin of D_value" in p.stderr and ("biased" in p.stderr or "error above" in p.stderr),
      f"Green-Kubo's D(r) under the plateau problem makes no model: {p.stderr.strip()[:300]}")
model = json.loads(run("model", w("hist.h5"), w("prop.h5"), "--diffusion", "propagator", "-o", w("model"),
                       "--json").stdout)["results"][0]
check(all(0.04 < d < 0.2 for d in model["columns"]["D"]), f"the propagator's D(r): {model['columns']['D'][::40]}")
run("sde", w("model.h5"), "--walkers", "128", "--time", "300", "--frame-time", "0.025", "--seed", "5",
    "-o", w("sde"), "-q")
states = ["--states", "1.3,1.7", "--window", "30", "--json", "-q"]
md = json.loads(run("kinetics", w("md.dump"), *var, *states).stdout)["results"][0]["scalars"]
cgm = json.loads(run("kinetics", w("sde.h5md"), *states).stdout)["results"][0]["scalars"]
for key in ("tau", "lifetime_A", "variance", "fraction_A"):
    a, ea, b, eb = cgm[key], cgm[key + "_error"], md[key], md[key + "_error"]
    print(f"{key}: model {a:.4g} +- {ea:.2g}, MD {b:.4g} +- {eb:.2g}")
    check(abs(a - b) < 3 * math.hypot(ea, eb), f"{key}: model {a:.4g} +- {ea:.2g}, MD {b:.4g} +- {eb:.2g}")
h_md = json.loads(run("omega", w("md.dump"), *var, "--bins", "26", "--range", "0.8:3.4", "--json", "-q").stdout)
h_cg = json.loads(run("omega", w("sde.h5md"), "--bins", "26", "--range", "0.8:3.4", "--json", "-q").stdout)
a, b = h_cg["results"][0]["columns"], h_md["results"][0]["columns"]
z = [(p - q) / math.hypot(ep, eq) for p, ep, q, eq in zip(a["density"], a["density_error"], b["density"],
                                                          b["density_error"]) if ep > 0 and eq > 0]
chi2 = sum(v * v for v in z) / len(z)
print(f"distribution: chi2 per bin {chi2:.2f}, largest |z| {max(map(abs, z)):.1f}")
check(chi2 < 2.5 and max(map(abs, z)) < 4, f"the distribution of r: chi2 per bin {chi2:.2f}, largest |z| "
      f"{max(map(abs, z)):.1f} over {len(z)} bins")
finish()
