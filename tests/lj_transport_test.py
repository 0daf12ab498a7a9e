"""Green-Kubo on a real LAMMPS run at the state of the published reference values (LJ, rho* = 0.8442,
T* = 0.722, cut 2.5, N = 1372, 300 tau: about a minute of lmp): the self-diffusion coefficient
must match D* = 0.0325 (N = 1372), the shear viscosity (from all six stress components, the
traceless symmetric route) eta* = 3.24-3.28 and the thermal conductivity (from LAMMPS's heat/flux,
which writes J V) lambda* = 6.94 within 2 sigma, with the flags ok.
The same state run ten times longer is bench/lj_validation.sh.

usage: lj_transport_test.py CG_BINARY INPUTS_DIR SCRATCH_DIR
"""
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402

cg, inputs, scratch = sys.argv[1:4]
os.makedirs(scratch, exist_ok=True)
subprocess.run(["lmp", "-var", "steps", "60000", "-var", "dir", scratch, "-in", os.path.join(inputs, "lj_transport.lmp"),
                "-log", os.path.join(scratch, "log.lammps"), "-screen", "none"], check=True)


def gk(*args):
    p = subprocess.run([cg, "gk", *args, "--json", "-q"], capture_output=True, text=True)
    check(p.returncode == 0, f"cg gk {' '.join(args)}: {p.stderr.strip()}")
    return json.loads(p.stdout)["results"][0] if p.returncode == 0 else None


r = gk(os.path.join(scratch, "velocities.dump"), "--preset", "self-diffusion", "--timestep", "0.005", "--max-lag", "400")
if r:
    D, e = r["scalars"]["D_plateau"], r["scalars"]["D_plateau_error"]
    print(f"D* = {D:.5f} +- {e:.5f} (reference 0.0325), spectral {r['scalars']['D_spectral']:.5f}, flag {r['info']['D_flag']}")
    check(abs(D - 0.0325) < 2 * e + 0.0005, f"D* = {D} +- {e}, reference 0.0325 (+- 0.0005 for the reference itself)")
    # 6 time blocks of the liquid's average: the value is right, and its error bar is flagged as
    # resting on fewer than 8 pieces.
    check(r["info"]["D_flag"] in ("ok", "few-error-blocks"), f"self-diffusion flag {r['info']['D_flag']}")
r = gk(os.path.join(scratch, "velocities.dump"), "--preset", "self-diffusion", "--route", "einstein", "--timestep",
       "0.005", "--max-lag", "400")
if r:
    D, e = r["scalars"]["D_plateau"], r["scalars"]["D_plateau_error"]
    print(f"D* (Einstein, positions unwrapped by continuity) = {D:.5f} +- {e:.5f}, flag {r['info']['D_flag']}")
    check(abs(D - 0.0325) < 2 * e + 0.0005, f"Einstein D* = {D} +- {e}, reference 0.0325")
columns = [a for c in range(1, 7) for a in ("--column", f"c_press[{c}]")]
r = gk(os.path.join(scratch, "pressure.ave"), *columns, "--preset", "viscosity", "--volume", str(1372 / 0.8442),
       "--kT", "0.722", "--timestep", "0.005", "--max-lag", "1000")
if r:
    eta, e = r["scalars"]["D_plateau"], r["scalars"]["D_plateau_error"]
    print(f"eta* = {eta:.3f} +- {e:.3f} (reference 3.24-3.28), spectral {r['scalars']['D_spectral']:.3f} "
          f"+- {r['scalars']['D_spectral_error']:.3f}, flag {r['info']['D_flag']}")
    check(e is not None and e > 0, "the viscosity has an error bar")
    check(eta is not None and (3.24 - 2 * e <= eta <= 3.28 + 2 * e), f"eta* = {eta} +- {e}, reference 3.24-3.28")
    check(r["info"]["D_flag"] == "ok", f"viscosity flag {r['info']['D_flag']}")
r = gk(os.path.join(scratch, "heat.ave"), "--column", "c_flux[1]", "--column", "c_flux[2]", "--column", "c_flux[3]",
       "--preset", "thermal-conductivity", "--heat-flux", "JV", "--volume", str(1372 / 0.8442), "--kT", "0.722",
       "--timestep", "0.005", "--max-lag", "400")
if r:
    lam, e = r["scalars"]["D_plateau"], r["scalars"]["D_plateau_error"]
    print(f"lambda* = {lam:.3f} +- {e:.3f} (reference 6.94), spectral {r['scalars']['D_spectral']:.3f}, "
          f"flag {r['info']['D_flag']}")
    check(e is not None and e > 0 and abs(lam - 6.94) < 2 * e, f"lambda* = {lam} +- {e}, reference 6.94")
    check(r["info"]["D_flag"] == "ok", f"thermal conductivity flag {r['info']['D_flag']}")

# Issue 14: an LJ liquid under a strong Langevin thermostat (gamma = 10, 256 atoms). Its velocity
# correlation starts as a cusp at gamma, but its atoms are caged by their neighbours: C(0+) / g
# would give the bare kT / (m gamma) = 0.10 for a D of about 0.016 (the level the Einstein route's
# running D reaches after the cage; its early peak is 0.042). The short-time estimate must not be
# made, by the preset or from an atom's position, and the value must cover that D.
subprocess.run(["lmp", "-var", "dir", scratch, "-in", os.path.join(inputs, "lj_langevin.lmp"), "-log", "none",
                "-screen", "none"], check=True)
dump = os.path.join(scratch, "langevin.dump")
einstein = gk(dump, "--preset", "self-diffusion", "--route", "einstein", "--timestep", "0.005", "--max-lag", "300")
for args in (["--preset", "self-diffusion"], ["--var", "position", "--components", "x"]):
    r = gk(dump, *args, "--timestep", "0.005", "--max-lag", "400")
    if r and einstein:
        De = einstein["columns"]["D"][-1]
        v, e = r["scalars"]["D_value"], r["scalars"]["D_value_error"]
        head = r["info"]["D_headline"]
        print(f"LJ under Langevin, {' '.join(args)}: D_value {v} +- {e} ({r['info']['D_flag']}; {head}), Einstein {De}")
        check(not head.startswith("short-time") and r["scalars"].get("D_short_time") is None,
              f"{' '.join(args)}: no short-time estimate for a caged atom: {head}")
        check(v is not None and abs(v - De) <= 3 * e, f"{' '.join(args)}: D_value {v} +- {e} covers Einstein's {De}")
    if r and einstein and args[0] == "--preset":
        # Self-diffusion is the integral's long-time limit: the level after the cage (60 % below
        # the early peak) is D, with an error that claims a value.
        check(r["info"]["D_flag"] in ("ok", "few-error-blocks") and e < 0.1 * v,
              f"the caged level is the self-diffusion coefficient: {r['info']['D_flag']}, {v} +- {e}")
        check(any("levels off" in w for w in r["warnings"]), f"the early peak is said: {r['warnings']}")
    if r and args[0] == "--var":
        check("curves more than X's own potential explains" in r["info"]["D_headline"],
              f"the reason is given: {r['info']['D_headline']}")
finish()
