"""The table of a round trip (bench/roundtrip_well.sh, bench/roundtrip_dimer.sh): cg kinetics of
the MD and of the model of each D(x); for the double well (CASE well) the exact values of the
overdamped equation with U = 2 (x^2 - 1)^2, kT = 1, D = 0.05, by quadrature; where the work
folder has histograms of both (md-omega.json, sde-NAME-omega.json), their chi^2 per bin. A
model's errors add the spread of the models drawn from the fit's errors (sde-NAME-drawK.kin.json)
beyond their own sampling noise: the uncertainty of F and D from the MD.

usage: roundtrip_table.py CASE WORK PARTICLES TIME WALKERS MD_SECONDS ESTIMATOR_SECONDS NAME:SECONDS...
"""
import glob
import json
import math
import os
import sys

import numpy as np

case, work, n, T, walkers, t_md, t_est = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), \
    int(sys.argv[5]), float(sys.argv[6]), float(sys.argv[7])
models = [a.split(":") for a in sys.argv[8:]]


def exact(D=0.05, a=-0.5, b=0.5):
    x = np.linspace(-3.5, 3.5, 140001)
    h = x[1] - x[0]
    U = 2 * (x * x - 1) ** 2
    p = np.exp(-U)
    p /= p.sum() * h
    var = (x * x * p).sum() * h
    # tau = int_0^inf rho = int Phi^2 / (D p) dx / var, Phi(x) = int_-inf^x y p(y) dy
    # (from the nearer end: Phi vanishes at both, and p is below the rounding in the tails)
    phi = np.where(x < 0, np.cumsum(x * p) * h, -np.cumsum((x * p)[::-1])[::-1] * h)
    tau = (phi * phi / p).sum() * h / (D * var)
    # mean first-passage time from a to b, reflecting at -inf
    inner = np.cumsum(np.exp(-U)) * h
    m = (x >= a) & (x <= b)
    mfpt = (np.exp(U[m]) * inner[m]).sum() * h / D
    return {"tau": tau, "rate_AB": 1 / mfpt, "rate_BA": 1 / mfpt, "hop_rate": 1 / mfpt,
            "variance": var, "fraction_A": 0.5}


def load(path):
    r = json.load(open(path))["results"][0]
    return r["scalars"], r["info"]


keys = ["tau", "rate_AB", "rate_BA", "hop_rate", "variance", "fraction_A"]
ex = exact() if case == "well" else None
md, md_info = load(f"{work}/md.kin.json")
print(f"MD: {n} replicas x {T:g} time units (LAMMPS {t_md:.1f} s; cg analyze {t_est:.1f} s); "
      f"models: {walkers} walkers x {2 * T:g} each; window of tau {md['window']:g} "
      f"(MD tau flag {md_info['tau_flag']}); states A: X < {md['state_A_below']:g}, B: X > "
      f"{md['state_B_above']:g}; frames every "
      f"{md['frame_spacing']:g}")
print(f"{'':14s}" + "".join(f"{k:>22s}" for k in keys) + f"{'cost s/(walker tau)':>21s}")
if ex:
    print(f"{'exact':14s}" + "".join(f"{ex[k]:22.4g}" for k in keys))


def row(name, s, cost):
    cells = []
    for k in keys:
        v, e = s[k], s[k + "_error"]
        cells.append(f"{v:.4g} ± {e:.2g}" if v is not None else "-")
    print(f"{name:14s}" + "".join(f"{c:>22s}" for c in cells) + f"{cost:21.3g}")


row("MD", md, t_md / (n * T))
for name, secs in models:
    if secs == "none":
        print(f"{name:14s}  no model: " + open(f"{work}/model-{name}.err").read().strip())
        continue
    s, info = load(f"{work}/sde-{name}.kin.json")
    # The models drawn from the fit's errors: their spread beyond their own sampling noise is
    # the error F and D carry into the prediction; it joins the best model's sampling error.
    draws = [load(p)[0] for p in sorted(glob.glob(f"{work}/sde-{name}-draw*.kin.json"))]
    spread = {}
    if len(draws) >= 2:
        for k in keys:
            vals = [d[k] for d in draws if d[k] is not None]
            own = [d[k + "_error"] ** 2 for d in draws if d[k + "_error"] is not None]
            if len(vals) >= 2 and own:
                var = float(np.var(vals, ddof=1)) - float(np.mean(own))
                spread[k] = math.sqrt(max(var, 0.0))
    total = dict(s)
    for k, e in spread.items():
        if total[k + "_error"] is not None:
            total[k + "_error"] = math.hypot(total[k + "_error"], e)
    row(name, total, float(secs) / (walkers * (2 * T if case == "well" else T)))
    if spread:
        print(f"{'  from F, D':14s}" + "".join(
            f"{'± %.2g' % spread[k] if k in spread else '-':>22s}" for k in keys) +
            f"   ({len(draws)} drawn models)")
    s = total
    # model against MD: relative difference and z with the combined error
    cells = []
    for k in keys:
        v, e, mv, me = s[k], s[k + "_error"], md[k], md[k + "_error"]
        if None in (v, e, mv, me):
            cells.append("-")
            continue
        z = (v - mv) / math.hypot(e, me)
        cells.append(f"{100 * (v / mv - 1):+.1f}% z {z:+.1f}")
    print(f"{'  vs MD':14s}" + "".join(f"{c:>22s}" for c in cells))


# The distributions: chi^2 of the model's histogram against the MD's, bin by bin.
if os.path.exists(f"{work}/md-omega.json"):
    h = json.load(open(f"{work}/md-omega.json"))["results"][0]["columns"]
    for name, secs in models:
        path = f"{work}/sde-{name}-omega.json"
        if secs == "none" or not os.path.exists(path):
            continue
        g = json.load(open(path))["results"][0]["columns"]
        z = [(a - b) / math.hypot(ea, eb) for a, ea, b, eb in
             zip(g["density"], g["density_error"], h["density"], h["density_error"])
             if ea and eb and a > 0 and b > 0]
        chi2 = sum(v * v for v in z)
        print(f"{name}: the distribution against the MD's: chi2 {chi2:.1f} over {len(z)} bins "
              f"(chi2/bin {chi2 / len(z):.2f}), largest |z| {max(abs(v) for v in z):.1f}")
