"""The streamed Omega(x) (issue 17, part 1): cg omega of a trajectory whose series would take more
than --stream-above megabytes held whole reads it twice in chunks (the range and tau_int first,
the counts then), in memory flat in the number of frames. On LAMMPS runs (3-D and 2-D; dense and
sparse bins; every atom, a group's centre of mass, a distance), on the GROMACS and H5MD files of
data-small, with frames selected by index or by time, on a run split in two files and on a file
cut off mid-frame, the streamed result (--stream-above 0) equals the one held whole to 1e-12,
with the same flags and warnings, each warning said once.

usage: omega_stream_test.py CG_BINARY DATA_DIR INPUTS_DIR SCRATCH_DIR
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
p = lambda name: os.path.join(scratch, name)  # noqa: E731
for dim in (2, 3):
    subprocess.run(["lmp", "-var", "dim", str(dim), "-var", "out", p(f"lj{dim}.dump"), "-in",
                    os.path.join(inputs, "streaming.lmp"), "-log", "none", "-screen", "none"],
                   check=True)


def omega(*args, expect=0):
    r = subprocess.run([binary, "omega", *args, "--json"], capture_output=True, text=True)
    if r.returncode != expect:
        raise SystemExit(f"cg omega {' '.join(args)} exited {r.returncode}: {r.stderr}")
    return (json.loads(r.stdout)["results"][0] if expect == 0 else None), r.stderr


def difference(a, b):
    """The largest relative difference of two results: each numeric column of its largest value,
    each scalar of itself; inf where a label column or a scalar's presence differs."""
    worst = 0.0
    for name, x in a["columns"].items():
        y = b["columns"].get(name)
        if y is None or len(x) != len(y):
            return float("inf")
        if any(isinstance(v, str) for v in x):
            if x != y:
                return float("inf")
            continue
        big = max((abs(v) for v in x if v is not None), default=0) or 1
        for u, v in zip(x, y):
            if (u is None) != (v is None):
                return float("inf")
            if u is not None:
                worst = max(worst, abs(u - v) / big)
    if a["scalars"].keys() != b["scalars"].keys():
        return float("inf")
    for name, u in a["scalars"].items():
        worst = max(worst, abs(u - b["scalars"][name]) / (abs(u) or 1))
    return worst


def compare(label, *args):
    s, s_err = omega(*args, "--stream-above", "0")
    w, w_err = omega(*args)
    worst = difference(w, s)
    info = lambda r: {k: v for k, v in r["info"].items() if k not in ("memory", "tau_int")}  # noqa
    same = info(s) == info(w) and s["warnings"] == w["warnings"] and s_err == w_err
    check("streamed: read twice" in s["info"].get("memory", "") and "memory" not in w["info"],
          f"{label}: the first streams, the second is held whole")
    check(worst < 1e-12 and same,
          f"{label}: streamed = held to {worst:.1e} (tau_int {s['scalars']['tau_int_frames']} "
          f"and {w['scalars']['tau_int_frames']}), flags, warnings and messages the same: {same}")
    return s, s_err


lj, lj3, lj2 = os.path.join(data, "lj.dump"), p("lj3.dump"), p("lj2.dump")
compare("every atom's z", lj, "--var", "position", "--components", "z")
s, _ = compare("every atom, xyz, 6 bins an axis", lj3, "--components", "xyz", "--bins", "6")
check(s["info"]["binning"] == "dense", f"dense bins: {s['info']['binning']}")
s, _ = compare("every atom, xyz, 200 bins an axis", lj3, "--components", "xyz", "--bins", "200")
check(s["info"]["binning"].startswith("sparse"), f"sparse bins: {s['info']['binning']}")
compare("2-D, x y, 8 by 9 bins, kT", lj2, "--components", "xy", "--bins", "8,9", "--kT",
        "0.72")
compare("--range and samples outside it", lj3, "--components", "x", "--range", "1:4")
compare("--begin 7 --end 400 --stride 3", lj3, "--components", "z", "--begin", "7", "--end",
        "400", "--stride", "3")
compare("--time-begin 0.5 --time-end 9", lj3, "--components", "z", "--timestep", "0.005",
        "--time-begin", "0.5", "--time-end", "9")
compare("a group's centre of mass", lj3, "--var", "com", "--select", "id 1-40", "--mass", "*=1")
compare("a distance", lj3, "--var", "distance", "--select", "id 1", "--select-b", "id 2")
compare("trr", os.path.join(data, "lj.trr"), "--components", "y")
compare("xtc, --time-begin 10.5", os.path.join(data, "lj.xtc"), "--time-begin", "10.5")
compare("H5MD", os.path.join(data, "lj.h5md"), "--components", "xz")

# A run split in two files at a frame: the same as the file whole, streamed or held.
with open(lj) as f:
    text = f.read()
frames = ["ITEM: TIMESTEP" + x for x in text.split("ITEM: TIMESTEP")[1:]]
with open(p("part1.dump"), "w") as f:
    f.write("".join(frames[:20]))
with open(p("part2.dump"), "w") as f:
    f.write("".join(frames[20:]))
s, _ = compare("a run in two parts", p("part1.dump"), p("part2.dump"), "--components", "z")
whole, _ = omega(lj, "--components", "z")
check(difference(whole, s) < 1e-12, f"two parts = the file whole: {difference(whole, s):.1e}")

# Cut off in the middle of the last frame: both readings stop at the last complete frame, and
# the warning is said once.
with open(p("cut.dump"), "w") as f:
    f.write(text[: len(text) - len(frames[-1]) // 2])
s, err = compare("a file cut mid-frame", p("cut.dump"), "--components", "z")
check(err.count("cut off") == 1 and s["scalars"]["samples"] == 50 * 256,
      f"cut mid-frame: 50 frames, said once: {err.strip()}")

# Under the threshold the series is held (0.1 MB under --stream-above 1).
s, _ = omega(lj, "--components", "z", "--stream-above", "1")
check("memory" not in s["info"], f"0.1 MB under --stream-above 1: held: {s['info']}")
finish()
