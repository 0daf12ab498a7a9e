"""In-situ analysis (--format lammps-run): cg runs a LAMMPS input inside its own process and takes
the state every N steps, no dump written. The same numbers as the dump route: lmp runs the input
once writing a full-precision dump and a fix ave/time file of the stress; cg reads those, and
runs the same input in-situ; self-diffusion, the shear viscosity and a scene's estimators must
agree to 1e-10. Then the input's own mistakes and cg's refusals, each naming the file and line.

usage: insitu_test.py CG_BINARY INPUTS_DIR SCRATCH_DIR
"""
import json
import math
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402

cg, inputs, scratch = sys.argv[1:4]
os.makedirs(scratch, exist_ok=True)
os.chdir(scratch)  # LAMMPS writes log.lammps where it runs
lmp_in = os.path.join(inputs, "insitu.lmp")
subprocess.run(["lmp", "-var", "write", "1", "-var", "dir", scratch, "-in", lmp_in, "-log", "none", "-screen", "none"],
               check=True)
insitu = ["--format", "lammps-run", "--every", "5", "--lammps-args", "-var write 0 -var dir ."]
volume = str(6.7183847655300291 ** 3)  # 4^3 fcc cells at rho* = 0.8442
stress = [a for c in (4, 5, 6) for a in ("--column", f"c_press[{c}]")]


def run(*args):
    return subprocess.run([cg, *args], capture_output=True, text=True)


def results(*args):
    p = run(*args, "--json", "-q")
    check(p.returncode == 0, f"cg {' '.join(args)}: {p.stderr.strip()}")
    return json.loads(p.stdout)["results"] if p.returncode == 0 else []


def worst_difference(a, b, what):
    """The largest relative difference between two results' scalars and columns."""
    worst = 0.0
    for key in ("scalars", "columns"):
        for name, x in a[key].items():
            y = b[key].get(name)
            xs, ys = (x, y) if key == "columns" else ([x], [y])
            check(ys is not None and len(xs) == len(ys), f"{what}: {key} {name} in both")
            for u, v in zip(xs, ys or []):
                if isinstance(u, str) or isinstance(v, str):
                    check(u == v, f"{what}: {name} {u} and {v}")
                    continue
                if u is None or v is None or (isinstance(u, float) and math.isnan(u)):
                    check(u == v or (u is not None and v is not None and math.isnan(v)),
                          f"{what}: {name} {u} and {v}")
                    continue
                worst = max(worst, abs(u - v) / max(abs(u), 1e-300))
    return worst


# Self-diffusion (velocities of every atom) and the shear viscosity (the stress, as fix ave/time
# would write it), the dump route against in-situ.
for what, ref_args, own_args in (
        ("self-diffusion", ["insitu.dump", "--preset", "self-diffusion", "--timestep", "0.005", "--max-lag", "40"],
         [lmp_in, *insitu, "--preset", "self-diffusion", "--max-lag", "40"]),
        ("viscosity", ["insitu.ave", *stress, "--preset", "viscosity", "--volume", volume, "--kT", "1",
                       "--timestep", "0.005"],
         [lmp_in, *insitu, *stress, "--preset", "viscosity", "--volume", volume, "--kT", "1"]),
        # Thermo keywords as global values: LAMMPS's thermo_press is the input's compute press.
        ("viscosity from thermo keywords", ["insitu.ave", *stress, "--preset", "viscosity", "--volume", volume,
                                            "--kT", "1", "--timestep", "0.005"],
         [lmp_in, *insitu, "--column", "pxy", "--column", "pxz", "--column", "pyz", "--preset", "viscosity",
          "--volume", volume, "--kT", "1"]),
        # Frames selected as from a file: the equilibration left out by time, every 2nd row.
        ("self-diffusion from t = 5", ["insitu.dump", "--preset", "self-diffusion", "--timestep", "0.005",
                                       "--max-lag", "40", "--time-begin", "5"],
         [lmp_in, *insitu, "--preset", "self-diffusion", "--max-lag", "40", "--time-begin", "5"]),
        ("self-diffusion from frame 100", ["insitu.dump", "--preset", "self-diffusion", "--timestep", "0.005",
                                           "--max-lag", "40", "--begin", "100", "--end", "900"],
         [lmp_in, *insitu, "--preset", "self-diffusion", "--max-lag", "40", "--begin", "100", "--end", "900"]),
        ("self-diffusion of the second run", ["insitu.dump", "--preset", "self-diffusion", "--timestep", "0.005",
                                              "--max-lag", "40", "--begin", "200"],
         [lmp_in, *insitu, "--preset", "self-diffusion", "--max-lag", "40", "--from-run", "2"]),
        ("viscosity from t = 5, times step x --timestep",
         ["insitu.ave", *stress, "--preset", "viscosity", "--volume", volume, "--kT", "1", "--timestep", "0.005",
          "--time-begin", "5"],
         [lmp_in, *insitu, *stress, "--preset", "viscosity", "--volume", volume, "--kT", "1", "--timestep", "0.005",
          "--time-begin", "5"]),
        ("viscosity, every 2nd row", ["insitu.ave", *stress, "--preset", "viscosity", "--volume", volume,
                                      "--kT", "1", "--timestep", "0.005", "--stride", "2"],
         [lmp_in, *insitu, *stress, "--preset", "viscosity", "--volume", volume, "--kT", "1", "--stride", "2"])):
    ref, own = results("gk", *ref_args), results("gk", *own_args)
    if ref and own:
        w = worst_difference(ref[0], own[0], what)
        print(f"{what}: D_value {own[0]['scalars'].get('D_value')} ({own[0]['info']['D_flag']}), "
              f"largest relative difference from the dump route {w:.1e}")
        check(w < 1e-10, f"{what}: in-situ differs from the dump route by {w:.2e}")
        check(own[0]["scalars"]["D_value"] is not None, f"{what}: a value")

# The velocities of every atom stream in-situ (memory flat in the run's length) where the
# frames can be counted before the run: here every run's steps are a number. A later run whose
# steps come from a variable is known only when it comes: the series is then held whole, said
# in a warning, and the numbers are the same.
lines = open(lmp_in).read().splitlines()
last_run = max(i for i, l in enumerate(lines) if l.startswith("run"))
variants = {
    "steps-variable.lmp": lines[:last_run] + ["variable nsteps equal 5003", "run ${nsteps}"],
    "first-steps-variable.lmp": [("variable nsteps equal 1000\nrun ${nsteps}" if l.startswith("run             1000")
                                  else l) for l in lines],
    "reset.lmp": lines[:last_run] + ["unfix avp", "reset_timestep 0", lines[last_run]],
    "quoted.lmp": lines[:last_run] + ['run "5003"'],
}
for name, text in variants.items():
    with open(name, "w") as f:
        f.write("\n".join(text) + "\n")
plain = [lmp_in, *insitu, "--preset", "self-diffusion", "--max-lag", "40"]
streamed = results("gk", *plain)
if streamed:
    check(streamed[0]["info"].get("memory", "").startswith("streamed"),
          f"in-situ self-diffusion streams: {streamed[0]['info'].get('memory')}")
for name, args, streams, says in (
        ("steps-variable.lmp", [], False, "steps-variable.lmp:%d" % (last_run + 2)),
        ("first-steps-variable.lmp", [], True, None),
        ("quoted.lmp", [], True, None),
        ("steps-variable.lmp", ["--from-run", "2"], True, None),
        ("reset.lmp", ["--from-run", "2"], True, None),
        ("reset.lmp", [], False, "reset.lmp:%d (`reset_timestep`)" % (last_run + 2))):
    p = run("gk", name, *insitu, "--preset", "self-diffusion", "--max-lag", "40", *args, "--json")
    if says:
        check(says in p.stderr and "held in memory, not streamed" in p.stderr,
              f"{name}: the warning names {says}: {p.stderr.strip()}")
    if name == "reset.lmp" and not args:
        continue  # the steps repeat, which gk refuses; what is checked is the warning
    check(p.returncode == 0, f"{name} {args}: {p.stderr.strip()}")
    if p.returncode != 0:
        continue
    r = json.loads(p.stdout)["results"][0]
    memory = r["info"].get("memory", "")
    print(f"{name} {' '.join(args)}: memory '{memory}'; {p.stderr.strip().splitlines()[:1]}")
    check(memory.startswith("streamed") == streams, f"{name} {args}: streamed {streams}: '{memory}'")
    if streamed and not args and name != "reset.lmp":
        w = worst_difference(streamed[0], r, name)
        check(w < 1e-12, f"{name}: differs from the plain input's by {w:.2e}")

# A halt cg cannot see in the input (a command from a variable) stops LAMMPS's runs: cg says at
# which step, and the frames end there (LAMMPS skips the pieces after it; cg must not wait). A
# timer timeout that is off is not refused.
first_run = min(i for i, l in enumerate(lines) if l.startswith("run"))
with open("hidden-halt.lmp", "w") as f:
    f.write("\n".join(lines[:first_run] + [
        "timer timeout unlimited", "variable s equal step",
        'variable h string "fix h all halt 10 v_s >= 50 error soft"', "${h}",
        "thermo_style custom step temp press", "run 300", "run 100"]) + "\n")
try:
    p = subprocess.run([cg, "omega", "hidden-halt.lmp", *insitu, "--var", "position", "--select", "id 1",
                        "--json"], capture_output=True, text=True, timeout=120)
    r = json.loads(p.stdout)["results"][0] if p.returncode == 0 else None
    check(r is not None and r["scalars"]["samples"] == 11 and "stopped the run at step 50" in p.stderr,
          f"a halt from a variable: frames to step 50 (11), said: "
          f"{r and r['scalars']['samples']} {p.stderr.strip()[:300]}")
except subprocess.TimeoutExpired:
    check(False, "a halt from a variable: cg did not end")

# A selection by time in-situ is not counted before the run: held whole, said, LAMMPS run once.
p = run("gk", *plain, "--time-begin", "5", "--json")
check(p.returncode == 0 and "not counted before the run" in p.stderr and "again" not in p.stderr,
      f"in-situ --time-begin: held whole, LAMMPS run once: {p.stderr.strip()[:300]}")

# Many runs, one of 0 steps, one `upto`, ends off the multiples of --every 7: the count before
# the run must be the frames that come (else cg would run LAMMPS again, and say so).
with open("runs.lmp", "w") as f:
    first_run = min(i for i, l in enumerate(lines) if l.startswith("run"))
    f.write("\n".join(lines[:first_run] + ["thermo_style custom step temp press", "run 103",
                                             "run 0", "run 997", "run 1300 upto", "run 2",
                                             "run 600"]) + "\n")
for args in ([], ["--from-run", "3"], ["--from-run", "5", "--begin", "3", "--stride", "2"]):
    every = ["--format", "lammps-run", "--every", "7", "--lammps-args", "-var write 0 -var dir ."]
    p = run("gk", "runs.lmp", *every, "--preset", "self-diffusion", "--max-lag", "5", *args,
            "--json")
    q = run("gk", "runs.lmp", *every, "--preset", "self-diffusion", "--max-lag", "5", *args,
            "--json", "--in-memory")
    check(p.returncode == 0 and q.returncode == 0, f"runs.lmp {args}: {p.stderr.strip()}")
    if p.returncode == 0 and q.returncode == 0:
        a, b = json.loads(p.stdout)["results"][0], json.loads(q.stdout)["results"][0]
        w = worst_difference(a, b, f"runs.lmp {args}")
        check(a["info"].get("memory", "").startswith("streamed") and "again" not in p.stderr and
              w < 1e-12, f"runs.lmp {args}: streamed, counted right, as held whole ({w:.1e}): "
              f"{p.stderr.strip()[:300]}")

# From Python, the same options by the same names (the module built with this binary: CMake
# says so; an installed one may be another build's).
cg_module = None
if os.environ.get("CG_TEST_PYTHON") == "1":
    import cg as cg_module
if cg_module:
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = cg_module.gk(lmp_in, format="lammps-run", every=5, lammps_args="-var write 0 -var dir .",
                         preset="self-diffusion", max_lag=40)[0]
    own = results("gk", lmp_in, *insitu, "--preset", "self-diffusion", "--max-lag", "40")
    if own:
        print(f"Python: D_value {r.scalars['D_value']}")
        check(r.scalars["D_value"] == own[0]["scalars"]["D_value"], "Python gives the command line's D")
else:
    print("the Python module is not built: its in-situ check is skipped")

# A scene: the same estimators on one atom's x, from the dump and in-situ.
for name, inp in (("dump", 'file = "insitu.dump"\ntimestep = 0.005'),
                  ("lammps-run", f'file = "{lmp_in}"\nformat = "lammps-run"\nevery = 5\n'
                                 'lammps_args = "-var write 0 -var dir ."')):
    with open(f"scene-{name}.toml", "w") as f:
        f.write(f'[input]\n{inp}\n[variable]\nkind = "position"\ncomponents = "x"\nselect = "id 7"\n'
                '[histogram]\nbins = 10\n[kramers_moyal]\nbins = 4\nlags = [1, 2, 3]\n'
                f'[output]\nprefix = "out-{name}"\n')
scene = [results("analyze", f"scene-{n}.toml") for n in ("dump", "lammps-run")]
if all(scene):
    check(len(scene[0]) == len(scene[1]) == 2, "the scene gives a histogram and Kramers-Moyal")
    for a, b in zip(*scene):
        w = worst_difference(a, b, f"scene {a['kind']}")
        print(f"scene, {a['kind']}: largest relative difference {w:.1e}")
        check(w < 1e-10, f"scene {a['kind']}: in-situ differs by {w:.2e}")

# The input through an include, with LAMMPS's own arguments: the same frames.
with open("wrapper.lmp", "w") as f:
    f.write(f"# the real input\ninclude {lmp_in}\n")
a = results("gk", "wrapper.lmp", *insitu, "--preset", "self-diffusion")
b = results("gk", lmp_in, *insitu, "--preset", "self-diffusion")
if a and b:
    check(worst_difference(a[0], b[0], "include") == 0, "an included input runs as the input itself")

# Mistakes: each a clear error naming the file (and the line), exit code not 0, nothing written.
with open("loop.lmp", "w") as f:
    f.write("units lj\nlabel again\nrun 10\njump SELF again\n")
with open("norun.lmp", "w") as f:
    f.write("units lj\n")
with open("bad.lmp", "w") as f:
    f.write(open(lmp_in).read().replace("pair_coeff      1 1 1.0 1.0 2.5", "pair_coeff      1 1 1.0 oops"))
with open("every.lmp", "w") as f:
    f.write("units lj\nrun 10 every 5 \"print hello\"\n")
# What would end a run early ends only one of cg's pieces: refused before LAMMPS starts.
with open("halt.lmp", "w") as f:
    f.write("units lj\nvariable s equal step\nfix h all halt 10 v_s >= 1200 error continue\nrun 10\n")
with open("timeout.lmp", "w") as f:
    f.write("units lj\ntimer timeout 0:00:01 every 10\nrun 10\n")
with open("partition.lmp", "w") as f:
    f.write("units lj\nrun 10\npartition yes 1 run 1500\n")
with open("halt-if.lmp", "w") as f:
    f.write("units lj\nvariable s equal step\nvariable e string soft\n"
            "if \"1 > 0\" then \"fix h all halt 10 v_s >= 50 error soft\"\nrun 10\n")
with open("halt-var.lmp", "w") as f:
    f.write("units lj\nvariable s equal step\nvariable e string soft\n"
            "fix h all halt 10 v_s >= 50 error ${e}\nrun 10\n")
with open("include-if.lmp", "w") as f:
    f.write("units lj\nif \"1 > 0\" then \"include more.lmp\"\nrun 10\n")
lines = open(lmp_in).read().splitlines()
pair_line = 1 + next(i for i, l in enumerate(lines) if l.startswith("pair_coeff"))
if_line = 1 + next(i for i, l in enumerate(lines) if l.startswith('if "${write}'))
cases = [
    ([lmp_in, "--format", "lammps-run", "--preset", "self-diffusion"], "needs --every"),
    (["loop.lmp", "--format", "lammps-run", "--every", "5", "--preset", "self-diffusion"], "loop.lmp:4"),
    (["norun.lmp", "--format", "lammps-run", "--every", "5", "--preset", "self-diffusion"], "no `run`"),
    (["every.lmp", "--format", "lammps-run", "--every", "5", "--preset", "self-diffusion"], "every.lmp:2"),
    (["halt.lmp", "--format", "lammps-run", "--every", "5", "--preset", "self-diffusion"], "halt.lmp:3"),
    (["timeout.lmp", "--format", "lammps-run", "--every", "5", "--preset", "self-diffusion"], "timeout.lmp:2"),
    (["partition.lmp", "--format", "lammps-run", "--every", "5", "--preset", "self-diffusion"],
     "partition.lmp:3"),
    (["halt-if.lmp", "--format", "lammps-run", "--every", "5", "--preset", "self-diffusion"], "halt-if.lmp:4"),
    (["halt-var.lmp", "--format", "lammps-run", "--every", "5", "--preset", "self-diffusion"], "halt-var.lmp:4"),
    (["include-if.lmp", "--format", "lammps-run", "--every", "5", "--preset", "self-diffusion"],
     "include-if.lmp:2"),
    (["bad.lmp", *insitu, "--preset", "self-diffusion"], f"bad.lmp:{pair_line}"),
    # LAMMPS's Error::one (MPI_Abort): a variable the input needs and was not given
    ([lmp_in, "--format", "lammps-run", "--every", "5", "--lammps-args", "-var dir .", "--preset", "self-diffusion"],
     f"insitu.lmp:{if_line}"),
    (["insitu.dump", "--every", "5", "--preset", "self-diffusion"], "--every is for"),
    (["insitu.ave", "--lammps-args", "-var x 1", "--column", "c_press[4]", "--preset", "viscosity", "--volume", "1",
      "--kT", "1", "--timestep", "0.005"], "--lammps-args is for"),
    ([lmp_in, *insitu, "--from-run", "3", "--preset", "self-diffusion"], "has 2 run commands"),
    (["insitu.dump", "--from-run", "2", "--preset", "self-diffusion"], "--from-run is for"),
    (["missing.lmp", "--format", "lammps-run", "--every", "5", "--preset", "self-diffusion"], "missing.lmp"),
]
for args, says in cases:
    out = f"refused-{len(os.listdir('.'))}"
    p = run("gk", *args, "-o", out, "-q")
    print(f"cg gk {' '.join(args[:1] + args[1:4])} ...: exit {p.returncode}: {p.stderr.strip().splitlines()[:1]}")
    check(p.returncode != 0, f"{args}: refused")
    check(says in p.stderr, f"{args}: the message says '{says}': {p.stderr.strip()}")
    check(not any(n.startswith(out) for n in os.listdir(".")), f"{args}: nothing written")

finish()
