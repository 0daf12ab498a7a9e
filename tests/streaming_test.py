"""The streamed Green-Kubo (issue 17, part 1): cg gk --preset self-diffusion on a trajectory maps
it in chunks and holds one time block of the velocities, not the run. On LAMMPS runs (3-D and
2-D, whose vz is 0 in every frame), by both routes, and on the GROMACS and H5MD files of
data-small, the streamed
result equals the one from the whole series in memory (--in-memory) to 1e-12, with frames
selected by index or by time; a frame repeated within a file (the count before reading is then off) is read
again whole, with a warning; a file cut off mid-frame streams to its last complete frame.

usage: streaming_test.py CG_BINARY DATA_DIR INPUTS_DIR SCRATCH_DIR
"""
import json
import os
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, difference, finish  # noqa: E402

binary, data, inputs, scratch = sys.argv[1:5]
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)
p = lambda name: os.path.join(scratch, name)  # noqa: E731
for dim in (2, 3):
    subprocess.run(["lmp", "-var", "dim", str(dim), "-var", "out", p(f"lj{dim}.dump"), "-in",
                    os.path.join(inputs, "streaming.lmp"), "-log", "none", "-screen", "none"],
                   check=True)


def gk(*args, expect=0):
    r = subprocess.run([binary, "gk", *args, "--preset", "self-diffusion", "--json"],
                       capture_output=True, text=True)
    if r.returncode != expect:
        raise SystemExit(f"cg gk {' '.join(args)} exited {r.returncode}: {r.stderr}")
    return (json.loads(r.stdout)["results"][0] if expect == 0 else None), r.stderr


def differ(a, b):
    """checks.difference, and whether the flags and warnings are the same."""
    same = {k: v for k, v in a["info"].items() if k != "memory"} == \
        {k: v for k, v in b["info"].items() if k != "memory"} and a["warnings"] == b["warnings"]
    return difference(a, b), same


def compare(label, *args):
    s, _ = gk(*args)
    w, _ = gk(*args, "--in-memory")
    worst, same = differ(w, s)
    check("streamed" in s["info"].get("memory", "") and w["info"]["memory"].startswith("held whole"),
          f"{label}: the first streams, the second is read whole")
    check(worst < 1e-12 and same,
          f"{label}: streamed = whole to {worst:.1e} (D = {s['scalars']['D_value']}, flag "
          f"{s['info']['D_flag']}), flags and warnings the same: {same}")
    return s


lj3, lj2 = p("lj3.dump"), p("lj2.dump")
s = compare("LAMMPS 3-D", lj3, "--timestep", "0.005", "--max-lag", "30")
check(s["scalars"]["series_for_errors"] == 4, f"4 time blocks: {s['scalars']['series_for_errors']}")
compare("--begin 7 --stride 3 --blocks 5", lj3, "--timestep", "0.005", "--max-lag", "10",
        "--begin", "7", "--stride", "3", "--blocks", "5")
compare("--end 500 --max-lag 24 --blocks 9", lj3, "--timestep", "0.005", "--end", "500",
        "--max-lag", "24", "--blocks", "9")
s = compare("LAMMPS 2-D (vz = 0)", lj2, "--timestep", "0.005", "--max-lag", "30")
check("components xy" in s["info"]["quantity"] and any("z constant" in w for w in s["warnings"]),
      f"2-D: D of x and y, z said to be constant: {s['info']['quantity']}, {s['warnings']}")
s = compare("Einstein route", lj3, "--timestep", "0.005", "--max-lag", "30", "--route", "einstein")
check("displacements" in s["info"]["memory"] and "MSD" in s["columns"],
      f"the Einstein route streams the displacements: {s['info']['memory']}")
compare("Einstein route, 2-D", lj2, "--timestep", "0.005", "--max-lag", "30", "--route", "einstein")
compare("Einstein route, xtc (positions only)", os.path.join(data, "lj.xtc"), "--max-lag", "5",
        "--route", "einstein")
compare("GROMACS trr", os.path.join(data, "lj.trr"), "--max-lag", "5")
compare("H5MD", os.path.join(data, "lj.h5md"), "--max-lag", "5")
compare("gzip dump", os.path.join(data, "lj-unwrapped.dump.gz"), "--timestep", "0.005",
        "--max-lag", "5")

# A frame repeated within one file: the count before reading includes it, the mapping leaves
# it out; cg says so and reads the run again, whole.
with open(lj3) as f:
    text = f.read()
frames = text.split("ITEM: TIMESTEP\n")[1:]
with open(p("repeat.dump"), "w") as f:
    for k, fr in enumerate(frames):
        f.write("ITEM: TIMESTEP\n" + fr)
        if k == 300:
            f.write("ITEM: TIMESTEP\n" + fr)
s, err = gk(p("repeat.dump"), "--timestep", "0.005", "--max-lag", "30")
w, _ = gk(lj3, "--timestep", "0.005", "--max-lag", "30", "--in-memory")
worst, _ = differ(w, s)
check("read again, whole" in err and "repeats step" in err and worst < 1e-12,
      f"a repeated frame: read again whole, the same D ({worst:.1e}): {err.strip()}")

# A selection by time streams too: its frames are found from the times of the frame headers
# (step x --timestep for a dump without ITEM: TIME; the stored times of trr, xtc and H5MD).
compare("--time-begin 0.5 --time-end 9 --stride 2", lj3, "--timestep", "0.005", "--max-lag",
        "10", "--time-begin", "0.5", "--time-end", "9", "--stride", "2")
compare("--begin 20 --time-begin 0.2", lj3, "--timestep", "0.005", "--max-lag", "10", "--begin",
        "20", "--time-begin", "0.2")
compare("trr, --time-begin 10.5", os.path.join(data, "lj.trr"), "--max-lag", "4",
        "--time-begin", "10.5")
compare("H5MD, --time-end 40", os.path.join(data, "lj.h5md"), "--max-lag", "4", "--time-end", "40")
compare("xtc by the Einstein route, --time-begin 5 --time-end 45", os.path.join(data, "lj.xtc"),
        "--max-lag", "4", "--route", "einstein", "--time-begin", "5", "--time-end", "45")
s, _ = gk(lj3, "--timestep", "0.005", "--max-lag", "10", "--time-begin", "0.5", "--time-end", "9",
          "--stride", "2")
first = round(0.5 / 0.025)  # frames every 5 steps of 0.005
i, _ = gk(lj3, "--timestep", "0.005", "--max-lag", "10", "--begin", str(first), "--end",
          str(first + 2 * ((round(9 / 0.025) - first) // 2) + 1), "--stride", "2")
check(difference(s, i) == 0, f"--time-begin/--time-end: the frames of --begin/--end: "
      f"{difference(s, i):.1e}")
# Times computed as step x --timestep are at a bound within their rounding: step 115 x 0.005 is
# 0.5750000000000001, which --time-end 0.575 takes (frames every 5 steps: 7 to 23).
r = [subprocess.run([binary, "omega", lj3, "--var", "position", "--timestep", "0.005", *x, "--json"],
                    capture_output=True, text=True) for x in
     (["--time-begin", "0.175", "--time-end", "0.575"], ["--begin", "7", "--end", "24"])]
samples = [json.loads(x.stdout)["results"][0]["scalars"]["samples"] if x.returncode == 0 else None
           for x in r]
check(samples[0] is not None and samples[0] == samples[1],
      f"--time-begin 0.175 --time-end 0.575 with --timestep 0.005: frames 7 to 23: {samples}")

# Times that go back (a made-up ITEM: TIME that jumps ahead at frame 400, then back): the
# frames are then taken as they are read (to frame 400, past --time-end), the series held
# whole, with a warning.
with open(p("back.dump"), "w") as f:
    for k, fr in enumerate(frames):
        f.write(f"ITEM: TIME\n{(0.025 * k if k != 400 else 1000.0)!r}\nITEM: TIMESTEP\n" + fr)
s, err = gk(p("back.dump"), "--max-lag", "10", "--time-end", "20")
w, _ = gk(p("back.dump"), "--max-lag", "10", "--time-end", "20", "--in-memory")
check(s["info"]["memory"].startswith("held whole") and "or they decrease" in err and "back.dump" in err and
      difference(s, w) == 0, f"times that go back: held whole, said: {err.strip()}")

# Cut off in the middle of the last frame: streamed to the last complete one, with a warning.
with open(p("cut.dump"), "w") as f:
    f.write(text[: len(text) - len(frames[-1]) // 2])
s, err = gk(p("cut.dump"), "--timestep", "0.005", "--max-lag", "30")
w, _ = gk(p("cut.dump"), "--timestep", "0.005", "--max-lag", "30", "--in-memory")
worst, same = differ(w, s)
check("cut off" in err and err.count("cut off") == 1 and worst < 1e-12 and
      "streamed" in s["info"]["memory"],
      f"a file cut mid-frame streams to its last complete frame ({worst:.1e}): {err.strip()}")

# vz = 0 in the first 300 frames only (a review's case): the components are judged on the first
# 256, so z changes later; cg says so and reads the run again, whole. By the Einstein route the
# positions decide, and z moves from the start: nothing to say.
with open(p("vz.dump"), "w") as f:
    for k, fr in enumerate(frames):
        lines = fr.split("\n")
        if k < 300:
            at = lines.index("ITEM: ATOMS id type x y z vx vy vz") + 1
            for i in range(at, len(lines)):
                if lines[i]:
                    cols = lines[i].split()
                    cols[7] = "0"
                    lines[i] = " ".join(cols)
        f.write("ITEM: TIMESTEP\n" + "\n".join(lines))
s1, err = gk(p("vz.dump"), "--timestep", "0.005", "--max-lag", "30")
w, _ = gk(p("vz.dump"), "--timestep", "0.005", "--max-lag", "30", "--in-memory")
check("velocity z was the same in each of the first 256 frames and changes at frame 300" in err
      and "read again, whole" in err and difference(w, s1) < 1e-12 and
      "components xyz" in s1["info"]["quantity"],
      f"a component constant at first, moving later: read again whole: {err.strip()}")
for args in ([], ["--in-memory"]):
    e, err = gk(p("vz.dump"), "--timestep", "0.005", "--max-lag", "30", "--route", "einstein",
                *args)
    check("components xyz" in e["info"]["quantity"] and "read again" not in err,
          f"Einstein judges the positions {args}: {e['info']['quantity']}")

# What cannot stream still says what is wrong.
_, err = gk(os.path.join(data, "lj.xtc"), "--max-lag", "5", expect=1)
check("no flux" in err and "velocities" in err and "lj.xtc" in err,
      f"an xtc without velocities: {err.strip()}")
_, err = gk(lj3, "--timestep", "0.005", "--max-lag", "400", expect=1)
check("--max-lag 400" in err, f"too long a lag: {err.strip()}")
finish()
