"""The Python module (issue 16): frames as numpy views from each reader, checked against
MDAnalysis's reading of the same files; every subcommand as a function whose keyword arguments
are the command line's options, checked against `cg ... --json`; errors as cg.InputError.

usage: python_test.py CG_BINARY DATA_DIR SCRATCH_DIR   (the module on PYTHONPATH)
"""
import gc
import json
import os
import shutil
import subprocess
import sys
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402

import cg  # noqa: E402

warnings.simplefilter("ignore")
import MDAnalysis as mda  # noqa: E402

binary, data, scratch = sys.argv[1:4]
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)
d = lambda name: os.path.join(data, name)  # noqa: E731

# Readers: lengths, frames, slices, iteration, views; positions against MDAnalysis.
t = cg.open(d("lj.dump"), timestep=0.005)
check(t.format == "lammps-dump" and len(t) == 51, f"lj.dump: {t.format}, {len(t)} frames")
f3 = t[3]
check(f3.positions.shape == (256, 3) and not f3.positions.flags.owndata and f3.positions.base is not None,
      "positions are a (256, 3) view of the frame, not a copy")
check(f3.velocities is not None and f3.forces is None and f3.ids[0] == 1 and f3.step == 120,
      f"frame 3: step {f3.step}, velocities {f3.velocities is not None}, forces {f3.forces}")
check(abs(f3.time - 0.6) < 1e-12 and np.allclose(f3.box, np.diag([6.718384765530029] * 3)),
      f"time {f3.time}, box {f3.box.tolist()}")
u = mda.Universe(d("lj.dump"), format="LAMMPSDUMP", lammps_coordinate_convention="unscaled")
u.trajectory[3]
ref = u.atoms.positions[np.argsort(u.atoms.ids)]
check(np.max(np.abs(f3.positions - ref)) < 1e-4, f"lj.dump frame 3 against MDAnalysis: {np.max(np.abs(f3.positions - ref))}")
last = t[-1]
check(last.step == 2000, f"t[-1] is the last frame: step {last.step}")
sl = t[10:20:3]
check(len(sl) == 4 and [f.step for f in sl] == [400, 520, 640, 760], f"t[10:20:3]: {[f.step for f in sl]}")
check(sum(1 for _ in t) == 51, "iteration reads every frame")
keep = t[5].positions
del t
gc.collect()
check(keep.shape == (256, 3) and np.isfinite(keep).all(), "a frame's array outlives its trajectory")
try:
    cg.open(d("lj.dump"))[51]
    check(False, "an index past the end raises IndexError")
except IndexError:
    pass
for name, fmt in (("lj.xtc", "xtc"), ("lj.trr", "trr"), ("lj.h5md", "h5md"), ("lj.gro", "gro")):
    tr = cg.open(d(name))
    fr = tr[min(2, len(tr) - 1)]
    if name == "lj.gro":
        uu = mda.Universe(d(name))
    elif name == "lj.h5md":  # lj.h5md names no units: MDAnalysis reads it as it is
        uu = mda.Universe(d("lj.gro"), d(name), convert_units=False)
    else:
        uu = mda.Universe(d("lj.gro"), d(name))
    uu.trajectory[min(2, len(tr) - 1)]
    # MDAnalysis reads GROMACS files in Angstrom; cg keeps the file's nm.
    scale = 0.1 if name != "lj.h5md" else 1.0
    diff = np.max(np.abs(fr.positions - uu.atoms.positions * scale))
    check(tr.format == fmt and diff < 2e-3, f"{name} ({tr.format}) frame against MDAnalysis: largest difference {diff}")
seen = []
cut = os.path.join(scratch, "cut.dump")
with open(d("lj.dump"), "rb") as src, open(cut, "wb") as dst:
    dst.write(src.read(200000))
n = sum(1 for _ in cg.open(cut, warn=seen.append))
check(n >= 1 and any("cut off" in w or "incomplete" in w or "last complete" in w for w in seen),
      f"a file cut mid-frame: {n} frames and the warning {seen[:1]}")

# Subcommands: keyword arguments are the options; the numbers are the command line's.
res = cg.omega(d("lj.dump"), var="position", components="z", bins=8)
cli = json.loads(subprocess.run([binary, "omega", d("lj.dump"), "--var", "position", "--components", "z", "--bins", "8",
                                 "--json", "-q"], capture_output=True, text=True, check=True).stdout)["results"][0]
check(len(res) == 1 and res[0].kind == "histogram", f"cg.omega: {res}")
check(np.array_equal(res[0]["density"], np.array(cli["columns"]["density"])) and
      res[0].scalars["tau_int_frames"] == cli["scalars"]["tau_int_frames"] and res[0].flags == cli["columns"]["flag"]
      if "flag" in cli["columns"] else res[0].flags is not None,
      "cg.omega gives the command line's numbers")
two = cg.omega(d("lj.dump"), var="position", components="xy", bins=[4, 3], range=["0:6.72", "0:6.72"])
check(len(two[0]["x"]) == 12, f"a list repeats the option: bins=[4, 3] gives {len(two[0]['x'])} bins")
gk = cg.gk(d("lj.dump"), timestep=0.005, preset="self-diffusion", max_lag=10, o=os.path.join(scratch, "gk"))
check(gk[0].kind == "green-kubo" and "D_value" in gk[0].scalars and len(gk[0]["D"]) == 11, f"cg.gk: {gk[0].kind}, {list(gk[0].scalars)[:4]}")
check(os.path.exists(os.path.join(scratch, "gk.h5")), "o= writes the files, as -o does")
for call, words in ((lambda: cg.omega(d("lj.dump"), var="position", components="z", bins=0), "--bins"),
                    (lambda: cg.omega(os.path.join(scratch, "missing.dump"), var="position"), "missing.dump"),
                    (lambda: cg.omega(d("lj.dump"), no_such_option=1), "no-such-option"),
                    (lambda: cg.open(os.path.join(scratch, "missing.xtc")), "missing.xtc")):
    try:
        call()
        check(False, f"an error for {words}")
    except cg.InputError as e:
        check(words in str(e), f"cg.InputError names {words}: {e}")
    except cg.Error as e:
        check(words in str(e), f"cg.Error names {words}: {e}")
check("--bins" in cg.help("omega") and "omega" in cg.omega.__doc__, "cg.help and the docstrings")
# Warnings as Python warnings; a malformed file's place on the exception.
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    cg.km(d("lj.dump"), var="position", components="x", lags="1,2", bins=4)
check(any(w.category is cg.Warning and "inertia" in str(w.message) for w in caught),
      f"cg.km's inertia warning as a cg.Warning: {[str(w.message)[:60] for w in caught]}")
bad = os.path.join(scratch, "bad.dump")
with open(d("lj.dump")) as src:
    lines = src.read().splitlines(True)
lines[12] = "66 1 zero 0.672799 1.65301 -0.300193 0.734238 -1.14366 0 0 0 -5.13773\n"
with open(bad, "w") as dst:
    dst.writelines(lines)
try:
    next(iter(cg.open(bad)))
    check(False, "a malformed dump raises cg.FormatError")
except cg.FormatError as e:
    check(e.file == bad and e.line == 13 and e.frame == 0 and isinstance(e, cg.Error),
          f"cg.FormatError carries the place: file {e.file}, frame {e.frame}, line {e.line}, byte {e.byte}: {e}")
check(res[0].to_dict()["columns"]["density"] == list(res[0]["density"]), "Result.to_dict")
# A subcommand that prints: its JSON document with json=True; a file that shrinks while open is an
# error, not a crash; a bad timestep and a float index are refused.
info = cg.info(d("lj.dump"), json=True)
check(isinstance(info, dict) and info.get("atoms") == 256, f"cg.info(json=True): {str(info)[:100]}")
shrink = os.path.join(scratch, "shrink.dump")
shutil.copy(d("lj.dump"), shrink)
ts = cg.open(shrink)
len(ts)
os.truncate(shrink, os.path.getsize(shrink) // 3)
try:
    ts[-1]
    check(False, "reading a file that shrank raises")
except cg.FileError as e:
    check("shrank" in str(e), f"a file that shrank: {e}")
for bad, kind in ((lambda: cg.open(d("lj.dump"), timestep=-1), cg.InputError), (lambda: cg.open(d("lj.dump"))[1.5], TypeError)):
    try:
        bad()
        check(False, f"refused: {kind.__name__}")
    except kind:
        pass

# The documented examples (the python blocks of README.md and docs/guide.md), run as written from
# a copy of the bundled data.
import re  # noqa: E402
repo = os.path.dirname(os.path.abspath(data))
docs = os.path.join(scratch, "docs")
shutil.copytree(data, os.path.join(docs, "data-small"))
os.makedirs(os.path.join(docs, "out"), exist_ok=True)
here = os.getcwd()
os.chdir(docs)
for doc in ("README.md", "docs/guide.md"):
    for block in re.findall(r"```python\n(.*?)```", open(os.path.join(repo, doc)).read(), re.S):
        try:
            exec(compile(block, doc, "exec"), {})
            check(True, doc)
        except Exception as e:  # noqa: BLE001
            check(False, f"{doc}: the python example fails: {type(e).__name__}: {e}")
os.chdir(here)
finish()
