"""How the errors of D* and eta* shrink with the length of the run, and whether they are honest:
one LAMMPS run at the state of the published reference values (LJ, rho* = 0.8442, T* = 0.722, cut 2.5,
N = 1372; tests/inputs/lj_transport.lmp), 3000 tau, analysed by cg gk over its first 300, 750,
1500 and 3000 tau; then cut into ten runs of 300 tau, each analysed alone, to compare the spread
of the ten estimates with the error bar each of them reports.

usage: /usr/bin/python3 lj_validation.py CG DIR     (DIR has pressure.ave and velocities.dump)
"""
import json
import os
import statistics
import subprocess
import sys
import time

cg, d = sys.argv[1:3]
V, kT, dt = 1372 / 0.8442, 0.722, 0.005
press, vel = os.path.join(d, "pressure.ave"), os.path.join(d, "velocities.dump")
columns = [a for c in range(1, 7) for a in ("--column", f"c_press[{c}]")]


def gk(*args):
    t0 = time.perf_counter()
    p = subprocess.run([cg, "gk", *args, "--json", "-q"], capture_output=True, text=True, check=True)
    r = json.loads(p.stdout)["results"][0]
    return r["scalars"], r["info"]["D_flag"], time.perf_counter() - t0


def eta(begin, end):  # rows of the pressure table: one per step
    return gk(press, *columns, "--preset", "viscosity", "--volume", str(V), "--kT", str(kT), "--timestep", str(dt),
              "--max-lag", "1000", "--begin", str(begin), "--end", str(end))


def diff(begin, end, route="green-kubo"):  # frames of the dump: one per 5 steps
    return gk(vel, "--preset", "self-diffusion", "--route", route, "--timestep", str(dt), "--max-lag", "400",
              "--begin", str(begin), "--end", str(end))


def row(name, s, flag, sec):
    return (f"| {name} | {s['D_plateau']:.5g} ± {s['D_plateau_error']:.2g} | {s['D_spectral']:.5g} ± "
            f"{s['D_spectral_error']:.2g} | {flag} | {sec:.2f} |")


print("| run | statistical plateau | spectral | flag | cg gk (s) |")
print("|---|---|---|---|---|")
for tau in (300, 750, 1500, 3000):
    steps = int(tau / dt)
    print(row(f"D*, Green-Kubo, {tau} τ", *diff(0, steps // 5)))
    print(row(f"D*, Einstein, {tau} τ", *diff(0, steps // 5, "einstein")))
    print(row(f"η*, {tau} τ", *eta(0, steps)))
print()
print("Ten separate runs of 300 τ (consecutive pieces of the 3000 τ run):")
print()
print("| quantity | mean of the 10 | spread (sd) of the 10 | mean reported σ | within 1σ of reference | within 2σ |")
print("|---|---|---|---|---|---|")
for name, ref, fn, unit in (("D*", 0.0325, diff, 12000), ("η*", 3.26, eta, 60000)):
    vals, errs = [], []
    for k in range(10):
        s, _, _ = fn(k * unit, (k + 1) * unit)
        vals.append(s["D_plateau"])
        errs.append(s["D_plateau_error"])
    in1 = sum(abs(v - ref) < e for v, e in zip(vals, errs))
    in2 = sum(abs(v - ref) < 2 * e for v, e in zip(vals, errs))
    print(f"| {name} | {statistics.mean(vals):.5g} | {statistics.stdev(vals):.2g} | {statistics.mean(errs):.2g} | "
          f"{in1}/10 | {in2}/10 |")
print()
print("Runs of 100 τ, the length a user would make (consecutive pieces of the long run; eta only):")
print()
rows = sum(1 for line in open(press) if not line.startswith("#"))
pieces = rows // 20000
vals, errs, flags, heads = [], [], {}, {}
for k in range(pieces):
    s, flag, _ = eta(k * 20000, (k + 1) * 20000)
    v, e = s.get("D_value", s["D_plateau"]), s.get("D_value_error", s["D_plateau_error"])
    if v is None or e is None:
        flags[flag] = flags.get(flag, 0) + 1
        continue
    vals.append(v)
    errs.append(e)
    flags[flag] = flags.get(flag, 0) + 1
ref = 3.26
in1 = sum(abs(v - ref) < e for v, e in zip(vals, errs))
in2 = sum(abs(v - ref) < 2 * e for v, e in zip(vals, errs))
print("| pieces | flags | mean of the values | spread (sd) | median reported σ | within 1σ of 3.26 | within 2σ |")
print("|---|---|---|---|---|---|---|")
print(f"| {pieces} | {', '.join(f'{k} {n}' for k, n in sorted(flags.items()))} | {statistics.mean(vals):.4g} | "
      f"{statistics.stdev(vals):.2g} | {statistics.median(errs):.2g} | {in1}/{len(vals)} | {in2}/{len(vals)} |")
