"""Runs split across files (issue 17, part 4): LAMMPS writes one LJ run as a whole dump and as
three parts, each starting with the frame the last one ended on (as a dump after a restart does).
cg reads the parts as one trajectory: the same numbers as the whole dump, from the command line,
a scene (file = [...]) and Python; parts out of order, from different systems or with a gap
are refused or warned of.

usage: split_runs_test.py CG_BINARY DATA_DIR INPUTS_DIR SCRATCH_DIR
"""
import json
import os
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402

binary, data, inputs, scratch = sys.argv[1:5]
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)
subprocess.run(["lmp", "-var", "dir", scratch, "-in", os.path.join(inputs, "split_run.lmp"),
                "-log", "none", "-screen", "none"], check=True)
p = lambda name: os.path.join(scratch, name)  # noqa: E731
parts = [p("part1.dump"), p("part2.dump"), p("part3.dump")]


def run(*args, expect=0):
    r = subprocess.run([binary, *args], capture_output=True, text=True)
    if r.returncode != expect:
        raise SystemExit(f"cg {' '.join(args)} exited {r.returncode}, expected {expect}: {r.stderr}")
    return r


def results(*args):
    r = run(*args, "--json")
    return {x["kind"]: x for x in json.loads(r.stdout)["results"]}, r.stderr


def same(a, b):
    return a["columns"].keys() == b["columns"].keys() and all(a["columns"][k] == b["columns"][k] for k in a["columns"])


gk = ["--preset", "self-diffusion", "--timestep", "0.005", "--max-lag", "40"]
whole, _ = results("gk", p("whole.dump"), *gk)
joined, err = results("gk", *parts, *gk)
check(same(whole["green-kubo"], joined["green-kubo"]) and
      whole["green-kubo"]["scalars"]["D_value"] == joined["green-kubo"]["scalars"]["D_value"],
      f"gk of the three parts is gk of the whole dump: D = {joined['green-kubo']['scalars']['D_value']}")
check(err.count("repeats the last of") == 2 and "(step 600)" in err and "(step 1200)" in err,
      f"the repeated frames at the joins are read once, with a warning: {err.strip()}")

# Seeking across the joins (begin, stride) and by time.
sel = ["--var", "position", "--components", "x", "--timestep", "0.005", "--begin", "50", "--stride", "7", "--bins", "9"]
w, _ = results("omega", p("whole.dump"), *sel)
j, _ = results("omega", *parts, *sel)
check(same(w["histogram"], j["histogram"]) and w["histogram"]["scalars"]["samples"] == 256 * 19,
      f"--begin 50 --stride 7 across the joins: {j['histogram']['scalars']['samples'] / 256} frames")
sel = ["--var", "position", "--components", "x", "--timestep", "0.005", "--time-begin", "2.5", "--time-end", "6", "--bins", "9"]
w, _ = results("omega", p("whole.dump"), *sel)
j, _ = results("omega", *parts, *sel)
check(same(w["histogram"], j["histogram"]), "--time-begin/--time-end across the joins")

# A scene's file = [...] is the same run.
scene = p("parts.toml")
with open(scene, "w") as f:
    f.write('[input]\nfile = ["part1.dump", "part2.dump", "part3.dump"]\ntimestep = 0.005\n\n'
            '[green_kubo]\npreset = "self-diffusion"\nmax_lag = 40\n')
s, _ = results("analyze", scene)
check(same(whole["green-kubo"], s["green-kubo"]), "a scene with file = [the parts] equals the whole dump")

# Python: the parts as positional inputs.
try:
    import cg
except ImportError:
    cg = None
if cg is not None:
    r = cg.gk(*parts, preset="self-diffusion", timestep=0.005, max_lag=40, quiet=True)[0]
    check(r["D_value"] == whole["green-kubo"]["scalars"]["D_value"], "cg.gk(part1, part2, part3) too")

# Out of order, a gap, other systems, several tables.
r = run("gk", parts[1], parts[0], *gk, expect=1)
check("part1.dump starts at step 0, before" in r.stderr and "out of order" in r.stderr,
      f"parts out of order: {r.stderr.strip()}")
r = run("omega", parts[0], parts[2], "--var", "position", "--components", "x")
check("a gap" in r.stderr and "600 after the end of" in r.stderr, f"a gap: {r.stderr.strip()}")
r = run("gk", parts[0], p("whole.dump"), *gk, expect=1)
check("overlap" in r.stderr, f"a part that overlaps the one before: {r.stderr.strip()}")
r = run("omega", parts[0], os.path.join(data, "well.dump.gz"), "--var", "position", expect=1)
check("ends with 256 atoms" in r.stderr and "starts with 16" in r.stderr and "not parts of one run" in r.stderr,
      f"parts of different systems: {r.stderr.strip()}")
ave = os.path.join(data, "lj-pressure.ave")
r = run("omega", ave, ave, "--column", "c_press[4]", expect=1)
check("several tables" in r.stderr, f"two tables: {r.stderr.strip()}")

# A part without velocities: the warning names that part and its frame, not the first part.
with open(parts[1]) as f:
    plain = f.read().replace("ITEM: ATOMS id type x y z vx vy vz ix iy iz",
                             "ITEM: ATOMS id type x y z ix iy iz")
    plain = "\n".join(" ".join(w.split()[:5] + w.split()[8:]) if len(w.split()) == 11 else w
                       for w in plain.split("\n"))
with open(p("part2-plain.dump"), "w") as f:
    f.write(plain)
r = run("drift", parts[0], p("part2-plain.dump"), "--components", "z", expect=1)
check("part2-plain.dump: frame 1 has no velocities" in r.stderr,
      f"a part without velocities named: {r.stderr.strip()[:300]}")

finish()
