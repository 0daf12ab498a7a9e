"""The table of round trip (c) (bench/roundtrip_fluid.sh): the LJ fluid's MD against its SDPD models,
each quantity measured the same way on each run (cg modes, cg kinetics of cell fields, the
pressure tensor), beside what the model's inputs predict (cg fluid, cg gk).

usage: /usr/bin/python3 roundtrip_fluid_table.py DIR T_MD_SECONDS MD_STEPS
"""
import json
import math
import os
import sys
import warnings

import numpy as np

warnings.simplefilter("ignore")
import h5py  # noqa: E402

work, t_md, md_steps = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
runs = [("fluid", "SDPD 10³"), ("fluid-big", "SDPD 20³"), ("fluid-gauss", "SDPD 10³, Gaussian noise")]


def result(name):
    with open(os.path.join(work, name + ".json")) as f:
        return json.load(f)["results"][0]


def sc(r, key):
    v = r["scalars"].get(key)
    return math.nan if v is None else v


def block_mean(x, blocks=20):
    """The mean and its error from the spread of `blocks` block means."""
    x = np.asarray(x, float)
    n = len(x) // blocks
    means = x[: n * blocks].reshape(blocks, n).mean(axis=1)
    return x.mean(), means.std(ddof=1) / math.sqrt(blocks)


def fmt(v, e=None, digits=4):
    if v is None or not math.isfinite(v):
        return "—"
    s = f"{v:.{digits}g}"
    if e is not None and math.isfinite(e) and e > 0:
        s += f" ± {e:.2g}"
    return s


md_modes, eta, kappa = result("md-modes"), result("md-eta"), result("md-kappa")
fluid = result("fluid")
rho, T = sc(fluid, "density"), sc(fluid, "temperature")
L_md = (4000 / rho) ** (1 / 3)
# Cells, 3 per edge in every box: the variance per cell volume against the open-cell value of
# the equation of state times the cells' shape, int psi^2 = 0.55^3 V_cell per quadratic B-spline
# cell less the k = 0 part V_cell^2 / V_box, which a box of fixed mass (and energy) lacks.
shape = 0.55 ** 3 - 1 / 27


def cells(prefix, field, L):
    r = result(f"{prefix}-cells-{field}")
    v = (L / 3) ** 3
    return sc(r, "variance") / v, sc(r, "variance_error") / v


def modes_at(r, k, what):
    """(value, error) of `what` at the wavenumber of r whose k is k (within 0.5 %), else None."""
    for key, kk in r["scalars"].items():
        if key.startswith("k_") and abs(kk - k) < 5e-3 * k:
            n = key[2:]
            flags = [r["info"].get("nu_flag_" + n if what == "nu" else "sound_flag_" + n if what == "sound_speed"
                                   else "", "ok"), r["info"].get("errors_flag_" + n, "ok")]
            return sc(r, f"{what}_{n}"), sc(r, f"{what}_{n}_error"), ", ".join(f for f in flags if f != "ok")
    return None


cols = {"MD": {"modes": md_modes, "L": L_md}}
for name, label in runs:
    if not os.path.exists(os.path.join(work, name + "-modes.json")):
        continue
    f = result(name)
    th = np.genfromtxt(os.path.join(work, name + "-run.thermo.csv"), delimiter=",", names=True)
    with h5py.File(os.path.join(work, name + "-run.h5md"), "r") as h:
        Ti = h["particles/trajectory/temperature/value"][()]
        # The background pressure's share of the virial is P_b sum_i V_i / V, V_i = 1/d_i.
        vol_share = (1 / h["particles/trajectory/density/value"][()]).sum(axis=1).mean() / sc(f, "box") ** 3
    C = sc(f, "particle_mass") * (sc(f, "cv") - 1.5 / sc(f, "particle_mass"))
    cols[label] = {"modes": result(name + "-modes"), "L": sc(f, "box"), "fluid": f, "th": th,
                   "seconds": float(open(os.path.join(work, name + ".seconds")).read()),
                   # the Einstein distribution of one particle: var T_i = (T^2 / C)(1 + 1/C)
                   "Tvar": (Ti.var() / (Ti.mean() ** 2 / C * (1 + 1 / C)), None),
                   "P": block_mean((th["Pxx"] + th["Pyy"] + th["Pzz"]) / 3
                                   + sc(f, "background_pressure") * vol_share),
                   "vol_share": vol_share,
                   "T": block_mean(th["kinetic_temperature"])}
labels = list(cols)

# Pressure of the MD: the mean trace / 3 of its pressure tensor.
p = np.loadtxt(os.path.join(work, "pressure.ave"), comments="#")
cols["MD"]["P"] = block_mean(p[:, 1:4].mean(axis=1))
cols["MD"]["T"] = (sc(md_modes, "kinetic_temperature"), sc(md_modes, "kinetic_temperature_error"))

h = sc(fluid, "h")
ks = sorted({round(kk, 4) for c in cols.values() for key, kk in c["modes"]["scalars"].items() if key.startswith("k_")})
out = [f"| quantity | input (cg gk, cg fluid) | {' | '.join(labels)} |", "|---|---|" + "---|" * len(labels)]


def line(name, model, values):
    out.append(f"| {name} | {model} | " + " | ".join(values) + " |")


line("k_B T", fmt(T), [fmt(*cols[c]["T"]) for c in labels])
line("pressure", fmt(sc(fluid, "pressure")), [fmt(*cols[c]["P"]) for c in labels])
nu_in = sc(eta, "eta") / rho, sc(eta, "eta_error") / rho
for what, model, title in (("nu", fmt(*nu_in), "ν"), ("sound_speed", fmt(sc(fluid, "sound_speed")), "sound speed"),
                           ("density_fluctuation", fmt(sc(fluid, "mass_fluctuation")), "⟨|ρ_k|²⟩/V")):
    for k in ks:
        vals, any_ = [], False
        for c in labels:
            m = modes_at(cols[c]["modes"], k, what)
            if m is None:
                vals.append("")
                continue
            any_ = True
            flag = m[2] if m[2] and m[2] != "ok" else ""
            hk = sc(cols[c].get("fluid", fluid), "h") * k if c != "MD" else None
            vals.append(fmt(m[0], m[1]) + (f" ({flag})" if flag else "") + (f", kh {hk:.2f}" if hk else ""))
        if any_:
            line(f"{title} at k = {k:.4g}", model, vals)
line("cell mass variance / V_cell, 3³ cells", fmt(shape * sc(fluid, "mass_fluctuation")),
     [fmt(*cells("md" if c == "MD" else dict((l, n) for n, l in runs)[c], "mass", cols[c]["L"])) for c in labels])
line("cell energy variance / V_cell, 3³ cells", fmt(shape * sc(fluid, "energy_fluctuation")),
     [fmt(*cells("md" if c == "MD" else dict((l, n) for n, l in runs)[c], "energy", cols[c]["L"])) for c in labels])
line("var T_i / ((T²/C)(1 + 1/C)), one particle", "1", ["" if c == "MD" else fmt(*cols[c]["Tvar"]) for c in labels])

md_tau = md_steps * 0.005
cost = {"MD": t_md / md_tau / L_md ** 3}
notes = [f"- MD: 4000 atoms, L = {L_md:.4g}, {md_tau:g} τ in {t_md:.0f} core-seconds of lmp: "
         f"{cost['MD'] * 1e6:.3g} µs per σ³·τ."]
for c in labels[1:]:
    th = cols[c]["th"]
    tau = th["time"][-1] - th["time"][0]
    cost[c] = cols[c]["seconds"] / tau / cols[c]["L"] ** 3
    f = cols[c]["fluid"]
    notes.append(f"- {c}: particles of {sc(f, 'particle_mass'):.4g} atoms, L = {cols[c]['L']:.4g}, h = "
                 f"{sc(f, 'h'):.4g}, dt = {sc(f, 'dt'):.4g}, {tau:g} τ in {cols[c]['seconds']:.0f} s of cg "
                 f"simulate (one core, with equilibration and output): {cost[c] * 1e6:.3g} µs per σ³·τ, "
                 f"{cost['MD'] / cost[c]:.0f}× cheaper than the MD per volume and time.")
notes.append(f"- Inputs: η = {fmt(sc(eta, 'eta'), sc(eta, 'eta_error'))} ({eta['info'].get('eta_flag')}), "
             f"κ = {fmt(sc(kappa, 'kappa'), sc(kappa, 'kappa_error'))} ({kappa['info'].get('kappa_flag')}); the "
             f"fit of s(e, ρ): degree {sc(fluid, 'degree'):g}, χ²/dof {sc(fluid, 'chi2_dof'):.3g}, c_v "
             f"{sc(fluid, 'cv'):.4g}, (∂P/∂ρ)_T {sc(fluid, 'dP_drho_T'):.4g}, background pressure "
             f"{sc(fluid, 'background_pressure'):.4g}.")
text = "\n".join(out + [""] + notes)
print(text)
with open(os.path.join(work, "table.md"), "w") as f:
    f.write(text + "\n")
