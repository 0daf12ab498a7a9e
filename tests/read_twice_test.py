"""Read twice (issue 17, part 1): cg omega, drift, average, km and kinetics of a trajectory whose series
would take more than --stream-above megabytes held whole read it twice in chunks (the range and
tau_int first, the counts and sums then), in memory flat in the number of frames. On LAMMPS runs (3-D and
2-D; dense and sparse bins; every atom, a group's centre of mass, a distance), on the GROMACS and
H5MD files of data-small, with frames selected by index or by time, on a run split in two files
and on a file cut off mid-frame, the streamed result (--stream-above 0) equals the one held whole
to 1e-12, with the same flags and warnings, each warning said once; and a drift without
velocities fails the same way.

usage: read_twice_test.py CG_BINARY DATA_DIR INPUTS_DIR SCRATCH_DIR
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
subprocess.run(["lmp", "-var", "out", p("tethered.dump"), "-in", os.path.join(inputs, "tethered.lmp"),
                "-log", "none", "-screen", "none"], check=True)
for dim in (2, 3):
    subprocess.run(["lmp", "-var", "dim", str(dim), "-var", "out", p(f"lj{dim}.dump"), "-in",
                    os.path.join(inputs, "streaming.lmp"), "-log", "none", "-screen", "none"],
                   check=True)


def run(command, *args, expect=0):
    r = subprocess.run([binary, command, *args, "--json"], capture_output=True, text=True)
    if r.returncode != expect:
        raise SystemExit(f"cg {command} {' '.join(args)} exited {r.returncode}: {r.stderr}")
    return (json.loads(r.stdout)["results"][0] if expect == 0 else None), r.stderr


def omega(*args, expect=0):
    return run("omega", *args, expect=expect)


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
        v = b["scalars"][name]
        if u is None or v is None:  # NaN
            if (u is None) != (v is None):
                return float("inf")
            continue
        worst = max(worst, abs(u - v) / (abs(u) or 1))
    return worst


def compare(label, *args, command="omega"):
    s, s_err = run(command, *args, "--stream-above", "0")
    w, w_err = run(command, *args)
    worst = difference(w, s)
    info = lambda r: {k: v for k, v in r["info"].items() if k not in ("memory", "tau_int")}  # noqa
    same = info(s) == info(w) and s["warnings"] == w["warnings"] and s_err == w_err
    check("streamed: read twice" in s["info"].get("memory", "") and "memory" not in w["info"],
          f"{command}, {label}: the first streams, the second is held whole")
    check(worst < 1e-12 and same,
          f"{command}, {label}: streamed = held to {worst:.1e} (tau_int "
          f"{s['scalars'].get('tau_int_frames')} and {w['scalars'].get('tau_int_frames')}), "
          f"flags, warnings and messages the same: {same}")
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

# The drift <Ẋ>^x (exact Ẋ from the velocities) and <A>^x of a per-atom column: the same cases.
for command, extra in (("drift", []), ("average", ["--of", "c_pe"])):
    compare("every atom's z", lj, "--components", "z", *extra, command=command)
    compare("--begin 7 --end 40 --stride 3", lj, "--components", "x", "--begin", "7", "--end",
            "40", "--stride", "3", *extra, command=command)
    compare("a run in two parts", p("part1.dump"), p("part2.dump"), "--components", "y", *extra,
            command=command)
    s, err = compare("a file cut mid-frame", p("cut.dump"), "--components", "z", *extra,
                     command=command)
    check(err.count("cut off") == 1 and sum(s["columns"]["count"]) == 50 * 256,
          f"{command}, cut mid-frame: 50 frames, said once: {err.strip()}")
for name, args in (("every atom, xyz, 6 bins an axis", [lj3, "--components", "xyz", "--bins",
                                                         "6"]),
                   ("every atom, xy, 60 bins an axis (sparse)", [lj3, "--components", "xy",
                                                                 "--bins", "60"]),
                   ("2-D, x y, 8 by 9 bins", [lj2, "--components", "xy", "--bins", "8,9"]),
                   ("--range and samples outside it", [lj3, "--components", "x", "--range",
                                                       "1:4"]),
                   ("--time-begin 0.5 --time-end 9", [lj3, "--components", "z", "--timestep",
                                                      "0.005", "--time-begin", "0.5",
                                                      "--time-end", "9"]),
                   ("a group's centre of mass", [lj3, "--var", "com", "--select", "id 1-40",
                                                 "--mass", "*=1"]),
                   ("a distance", [lj3, "--var", "distance", "--select", "id 1", "--select-b",
                                   "id 2"]),
                   ("trr", [os.path.join(data, "lj.trr"), "--components", "y"]),
                   ("H5MD", [os.path.join(data, "lj.h5md"), "--components", "xz"])):
    s, _ = compare(name, *args, command="drift")
check("zero_drift_check" in s["info"] and s["info"]["xdot_route"] == "exact (velocities)",
      f"drift of H5MD streamed: the zero-drift check and the route: {s['info']}")
# Particles on springs under Langevin: tau_int of x is 4 frames, so the blocks of the errors are
# many time blocks (78 of 38 frames), which the chunks of 256 frames cross.
tethered = p("tethered.dump")
for command, extra in (("omega", []), ("drift", []), ("average", ["--of", "c_ke"])):
    s, _ = compare("tethered, x", tethered, "--components", "x", *extra, command=command)
    check(s["scalars"]["blocks"] > 50 and s["scalars"]["replica_groups"] == 1,
          f"{command}, tethered: time blocks, {s['scalars']['blocks']}")
    compare("tethered, xyz, 5 bins an axis, --stride 2", tethered, "--components", "xyz",
            "--bins", "5", "--stride", "2", *extra, command=command)

# Kramers-Moyal moments: the displacements over each lag from the frames kept of the second
# reading; the velocities' correlation time (the inertia flag) from the first.
for name, args in (("tethered, x, lags 1 2 5 40", [tethered, "--components", "x", "--lags",
                                                   "1,2,5,40"]),
                   ("tethered, xyz, 4 bins an axis", [tethered, "--components", "xyz", "--bins",
                                                      "4"]),
                   ("tethered, x, lags 300 600 (past a chunk)", [tethered, "--components", "x",
                                                                 "--lags", "300,600"]),
                   ("every atom's z, unwrapped", [lj, "--components", "z"]),
                   ("--begin 7 --end 40 --stride 3", [lj, "--components", "x", "--begin", "7",
                                                      "--end", "40", "--stride", "3",
                                                      "--lags", "1,2"]),
                   ("a run in two parts", [p("part1.dump"), p("part2.dump"), "--components",
                                           "y"]),
                   ("a group's centre of mass", [lj3, "--var", "com", "--select", "id 1-40",
                                                 "--mass", "*=1"]),
                   ("a distance", [lj3, "--var", "distance", "--select", "id 1", "--select-b",
                                   "id 2"]),
                   ("2-D, x y", [lj2, "--components", "xy", "--bins", "8,9"]),
                   ("trr", [os.path.join(data, "lj.trr"), "--components", "y"]),
                   ("xtc (no velocities)", [os.path.join(data, "lj.xtc"), "--components", "z"]),
                   ("H5MD", [os.path.join(data, "lj.h5md"), "--components", "xz"])):
    s, _ = compare(name, *args, command="km")
    if name == "H5MD" or name.startswith("tethered, x,"):
        check(s["scalars"].get("velocity_correlation_frames", 0) > 0,
              f"km, {name}: the velocities' correlation time, {s['scalars']}")
s, err = compare("a file cut mid-frame", p("cut.dump"), "--components", "z", command="km")
check(err.count("cut off") == 1, f"km, cut mid-frame: said once: {err.strip()}")
_, e1 = run("km", lj, "--lags", "60", "--stream-above", "0", expect=1)
_, e2 = run("km", lj, "--lags", "60", expect=1)
check(e1 == e2 and "lag 60 frames" in e1, f"km, a lag past the run: one error: {e1.strip()}")
# Two results from one command read twice (or three times), each as held whole.
def compare_both(label, command, kinds, readings, *args):
    s = subprocess.run([binary, command, *args, "--stream-above", "0", "--json"],
                       capture_output=True, text=True)
    w = subprocess.run([binary, command, *args, "--json"], capture_output=True, text=True)
    if s.returncode or w.returncode:
        raise SystemExit(f"cg {command} {' '.join(args)}: {s.stderr} {w.stderr}")
    s_r, w_r = json.loads(s.stdout)["results"], json.loads(w.stdout)["results"]
    info = lambda r: {k: v for k, v in r["info"].items() if k not in ("memory", "tau_int")}  # noqa
    worst = max(difference(a, b) for a, b in zip(w_r, s_r))
    check([r["kind"] for r in s_r] == kinds and worst < 1e-12 and
          all(info(a) == info(b) and a["warnings"] == b["warnings"] for a, b in zip(s_r, w_r)) and
          s.stderr == w.stderr and all(f"read {readings}" in r["info"]["memory"] for r in s_r) and
          all("memory" not in r["info"] for r in w_r),
          f"{command}, {label}: streamed (read {readings}) = held to {worst:.1e}, flags and "
          f"warnings the same")
    return s_r


# The propagator beside Kramers-Moyal (--propagator): its transition counts from the frames kept
# of the second reading, in the order held whole counts them.
km_prop = ["kramers-moyal", "propagator"]
compare_both("tethered x, lags 5 10 20", "km", km_prop, "twice", tethered, "--components", "x",
             "--unwrap", "none", "--propagator", "5,10,20")
compare_both("every atom's z, 12 bins, lags 1 2", "km", km_prop, "twice", lj, "--components", "z",
             "--bins", "12", "--propagator", "1,2")
r = compare_both("tethered x, lags 300 600 (past a chunk), a range cutting the data", "km",
                 km_prop, "twice", tethered, "--components", "x", "--unwrap", "none", "--range",
                 "-0.3:0.3", "--propagator", "300,600")
check(any("beyond the grid" in w for w in r[1]["warnings"]),
      f"km --propagator, a cut range: the grid-edge warning streamed: {r[1]['warnings']}")

# The canonical route (--canonical, 1-D): the mean and spread of X in the first reading, the
# ends of the lambda grid probed in the second, the grid summed per error block in the third,
# each step as the series held whole takes it in chunks of 256 frames.
for label, args in (("tethered x (many error blocks)", [tethered, "--components", "x",
                                                         "--unwrap", "none"]),
                    ("every atom's z, 30 bins", [lj, "--components", "z", "--bins", "30"]),
                    ("a distance", [lj3, "--var", "distance", "--select", "id 1", "--select-b",
                                    "id 2"]),
                    ("a run in two parts", [p("part1.dump"), p("part2.dump"), "--components",
                                            "y"]),
                    ("a file cut mid-frame", [p("cut.dump"), "--components", "z"]),
                    ("H5MD, --begin 3 --stride 2", [os.path.join(data, "lj.h5md"),
                                                    "--components", "x", "--begin", "3",
                                                    "--stride", "2"])):
    compare_both(label, "omega", ["histogram", "canonical"], "three times", *args, "--canonical")
compare_both("<c_pe>^z and by reweighting", "average", ["conditional-average", "canonical"],
             "three times", lj, "--components", "z", "--of", "c_pe", "--canonical")
compare_both("<c_ke>^x of the tethered run and by reweighting", "average",
             ["conditional-average", "canonical"], "three times", tethered, "--components", "x",
             "--unwrap", "none", "--of", "c_ke", "--canonical", "--bins", "9")
# n-D: Newton's method over every sample at each point, held whole.
s, _ = run("omega", lj, "--components", "xy", "--bins", "4", "--canonical", "--stream-above", "0")
check("memory" not in s["info"], "omega --canonical of x y (n-D): held whole")

# Kinetics: rho(t) and the window from the first reading (with 8 replicas or more also the
# groups of the errors), the transitions and the time blocks of fewer replicas from the second.
for name, args in (("walkers in a double well, states", [os.path.join(data, "well.dump.gz"),
                                                         "--components", "x", "--states",
                                                         "-0.5,0.5"]),
                   ("tethered, every atom's x, states", [tethered, "--components", "x",
                                                         "--unwrap", "none", "--states",
                                                         "-0.2,0.2"]),
                   ("tethered, one atom (time blocks)", [tethered, "--select", "id 1",
                                                         "--components", "y", "--unwrap",
                                                         "none", "--states", "-0.2,0.2"]),
                   ("tethered, 4 atoms, --max-lag 30", [tethered, "--select", "id 1-4",
                                                        "--components", "z", "--unwrap", "none",
                                                        "--max-lag", "30"]),
                   ("tethered, 7 atoms, --window 20", [tethered, "--select", "id 1-7",
                                                       "--components", "x", "--unwrap", "none",
                                                       "--window", "20"]),
                   ("every atom's z, --begin 3 --stride 2", [lj, "--components", "z", "--begin",
                                                             "3", "--stride", "2"]),
                   ("a run in two parts", [p("part1.dump"), p("part2.dump"), "--components",
                                           "x"]),
                   ("a distance", [lj3, "--var", "distance", "--select", "id 1", "--select-b",
                                   "id 2", "--states", "1,1.5"]),
                   ("trr", [os.path.join(data, "lj.trr"), "--components", "y"]),
                   ("xtc, --time-begin 10.5", [os.path.join(data, "lj.xtc"), "--components", "z",
                                               "--time-begin", "10.5"]),
                   ("H5MD", [os.path.join(data, "lj.h5md"), "--components", "x"]),
                   ("a file cut mid-frame", [p("cut.dump"), "--components", "z"])):
    compare(name, *args, command="kinetics")
for args, what in (([lj, "--components", "xy"], "2 components"),
                   ([lj, "--components", "x", "--window", "1e9"], "longer than half the run"),
                   ([lj, "--components", "x", "--end", "5"], "at least 8")):
    _, e1 = run("kinetics", *args, "--stream-above", "0", expect=1)
    _, e2 = run("kinetics", *args, expect=1)
    check(e1 == e2 and what in e1, f"kinetics, {what}: one error either way: {e1.strip()}")

# <vz>^z, velocities averaged as a column (--of vz), is the drift of z, streamed or held.
s, _ = compare("<vz>^z", lj, "--components", "z", "--of", "vz", command="average")
dr, _ = run("drift", lj, "--components", "z")
check(s["columns"]["vz"] == dr["columns"]["drift_z"] and
      s["columns"]["vz_error"] == dr["columns"]["drift_z_error"],
      "average --of vz = the drift of z, value and error")

# No velocities in an xtc: the same error, streamed or not.
xtc = os.path.join(data, "lj.xtc")
_, e1 = run("drift", xtc, "--stream-above", "0", expect=1)
_, e2 = run("drift", xtc, expect=1)
check(e1 == e2 and "no Ẋ" in e1, f"drift of an xtc, streamed and held: one error: {e1.strip()}")
# A column the dump has not: the same error, naming it.
_, e1 = run("average", lj, "--of", "c_ke", "--stream-above", "0", expect=1)
_, e2 = run("average", lj, "--of", "c_ke", expect=1)
check(e1 == e2 and "c_ke" in e1, f"average of a missing column: one error: {e1.strip()}")

# Scenes (cg analyze): every estimator named streams, so the scene is read twice where its
# series is larger than the smallest stream_above of its sections; Omega, the drift and <A>^x bin
# X folded into the box while Kramers-Moyal takes it unwrapped; the self-diffusion preset's
# Green-Kubo takes the first reading (alone: one reading). Results, flags and warnings as the
# scene held whole.
def scene(label, files, variable, sections, stream_above):
    names = ", ".join(f'"{os.path.abspath(f)}"' for f in files)
    text = "[input]\nfile = [" + names + "]\ntimestep = 0.005\n"
    text += "[variable]\n" + variable + "\n"
    for name, body in sections.items():
        text += f"[{name}]\n{body}\n"
        if stream_above is not None and name in ("histogram", "drift", "average",
                                                 "kramers_moyal", "propagator",
                                                 "canonical"):
            text += f"stream_above = {stream_above}\n"
    path = p("".join(c if c.isalnum() else "_" for c in label) + f"-{stream_above}.toml")
    with open(path, "w") as f:
        f.write(text)
    r = subprocess.run([binary, "analyze", path, "--json"], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"cg analyze {path} exited {r.returncode}: {r.stderr}")
    return json.loads(r.stdout)["results"], r.stderr


def compare_scene(label, files, variable, sections, streamed=True):
    s, s_err = scene(label, files, variable, sections, 0)
    w, w_err = scene(label, files, variable, sections, None)
    check([r["kind"] for r in s] == [r["kind"] for r in w] and len(s) >= len(sections),
          f"scene, {label}: the same results: {[r['kind'] for r in s]}")
    worst = max(difference(a, b) for a, b in zip(w, s))
    info = lambda r: {k: v for k, v in r["info"].items() if k not in ("memory", "tau_int")}  # noqa
    same = all(info(a) == info(b) and a["warnings"] == b["warnings"] for a, b in zip(s, w))
    check(worst < 1e-12 and same and s_err == w_err,
          f"scene, {label}: streamed = held to {worst:.1e}, flags, warnings and messages the "
          f"same: {same and s_err == w_err}")
    memory = [r["info"].get("memory", "") for r in s]
    if streamed:
        check(all("streamed" in m for m in memory) and
              all(r["kind"] == "green-kubo" or "memory" not in r["info"] for r in w),
              f"scene, {label}: streamed, then held: {memory}")
    else:
        check(not any("read twice" in m for m in memory), f"scene, {label}: held: {memory}")
    return s, s_err


equilibrium = {"histogram": "bins = [5, 5, 5]", "drift": "bins = [4, 4, 4]",
               "average": 'of = ["vx"]\nbins = [3, 3, 3]',
               "kramers_moyal": "bins = [2, 2, 2]\nlags = [1, 2, 4]"}
s, _ = compare_scene("every atom xyz, Omega drift average km", [lj3], 'components = "xyz"',
                     equilibrium)
check(all(r["info"].get("unwrapping", "").startswith("wrapped into the box") for r in s[:3]) and
      not s[3]["info"].get("unwrapping", "").startswith("wrapped"),
      f"scene: Omega, drift, <A>^x folded into the box, km unwrapped: "
      f"{[r['info'].get('unwrapping') for r in s]}")
check("read twice" in s[0]["info"]["memory"], f"scene read twice: {s[0]['info']['memory']}")
compare_scene("tethered x, Omega km, lags past a chunk", [tethered], 'components = "x"',
              {"histogram": "bins = 20", "kramers_moyal": "lags = [1, 300, 600]"})
compare_scene("a run in two parts, Omega drift", [p("part1.dump"), p("part2.dump")],
              'components = "z"', {"histogram": "bins = 6", "drift": "bins = 6"})
compare_scene("a group's centre of mass, km drift", [lj3],
              'kind = "com"\nselect = "id 1-40"\nmasses = ["*=1"]',
              {"kramers_moyal": "lags = [1, 2]", "drift": "bins = 4"})
s, _ = compare_scene("self-diffusion with Omega and km", [lj3], "",
                     {"histogram": "bins = [3, 3, 3]", "kramers_moyal": "bins = [1, 1, 1]",
                      "green_kubo": 'preset = "self-diffusion"\nmax_lag = 20'})
check(s[2]["kind"] == "green-kubo" and "velocities held" in s[2]["info"]["memory"],
      f"scene: self-diffusion streamed in time blocks: {s[2]['info'].get('memory')}")
gk, _ = run("gk", lj3, "--preset", "self-diffusion", "--max-lag", "20", "--timestep", "0.005")
check(difference(gk, s[2]) == 0, f"scene's self-diffusion = cg gk's: {difference(gk, s[2]):.1e}")
s, _ = scene("self-diffusion alone", [lj3], "",
             {"green_kubo": 'preset = "self-diffusion"\nmax_lag = 20'}, None)
check(len(s) == 1 and difference(gk, s[0]) == 0 and "velocities held" in s[0]["info"]["memory"],
      f"scene of self-diffusion alone: streamed, one reading, cg gk's D: {s[0]['info']}")
compare_scene("Omega, its canonical route, <A>^x and its canonical route", [lj],
              'components = "z"', {"histogram": "bins = 8", "canonical": "",
                                   "average": 'of = ["c_pe"]\ncanonical = true'})
compare_scene("the canonical route alone (its histogram beside it)", [tethered],
              'components = "x"\nunwrap = "none"', {"canonical": ""})
# What streams not: the canonical route of an n-D X holds the scene whole.
compare_scene("the canonical route of x y", [lj], 'components = "xy"',
              {"histogram": "bins = [4, 4]", "canonical": ""}, streamed=False)
compare_scene("Omega, km and the propagator", [lj], 'components = "z"',
              {"histogram": "bins = 10", "kramers_moyal": "lags = [1, 2]",
               "propagator": "lags = [1, 2]"})

# A lag past the run: Kramers-Moyal's error first, held or streamed (streamed, the propagator's
# lags were checked first).
with open(p("two.dump"), "w") as f:
    f.write("".join(frames[:2]))
_, e1 = run("km", p("two.dump"), "--lags", "1,2", "--propagator", "5", "--stream-above", "0",
            expect=1)
_, e2 = run("km", p("two.dump"), "--lags", "1,2", "--propagator", "5", expect=1)
check(e1 == e2 and "lag 2 frames" in e1, f"km --propagator, a lag past the run: one error: {e1}")
# cg analyze --stream-above overrides the sections'.
r, _ = scene("stream-above on the command line", [lj], 'components = "z"',
             {"histogram": "bins = 5"}, None)
check("memory" not in r[0]["info"], "a scene under its threshold: held")
path = p("stream_above_on_the_command_line-None.toml")
out = subprocess.run([binary, "analyze", path, "--stream-above", "0", "--json"],
                     capture_output=True, text=True)
check(out.returncode == 0 and "read twice" in json.loads(out.stdout)["results"][0]["info"].get(
    "memory", ""), f"cg analyze --stream-above 0: streamed: {out.stderr[:200]}")

# Frozen atoms, each at its own z (a wall): no copy moves, so X never decorrelates in time and
# tau_int does not converge, the errors coming from groups of atoms, streamed as held (streamed,
# each copy's own autocovariance was exactly 0 and tau_int 0.5: 100 time blocks, errors of 0).
lines, atom = [], None
for line in text.splitlines():
    if line.startswith("ITEM: ATOMS"):
        cols = line.split()[2:]
        atom = (cols.index("id"), cols.index("z"))
        lines.append(line)
    elif line.startswith("ITEM:"):
        atom = None
        lines.append(line)
    elif atom:
        f = line.split()
        f[atom[1]] = f"{0.02 * int(f[atom[0]]):.4f}"
        lines.append(" ".join(f))
    else:
        lines.append(line)
with open(p("frozen.dump"), "w") as f:
    f.write("\n".join(lines) + "\n")
for command, extra in (("omega", ["--canonical"]), ("drift", []),
                       ("km", ["--unwrap", "none", "--propagator", "2,4", "--lags", "1,2"])):
    r = compare_both("frozen atoms", command, {"omega": ["histogram", "canonical"],
                                               "drift": ["drift"],
                                               "km": ["kramers-moyal", "propagator"]}[command],
                     "three times" if command == "omega" else "twice", p("frozen.dump"),
                     "--components", "z", *extra)
    check(r[0]["scalars"]["tau_int_frames"] == 25.5 and
          r[0]["info"]["error_blocks"].startswith("1 time blocks x "),
          f"{command}, frozen atoms: tau_int not converged (25.5 frames, half the run), the "
          f"errors from groups of atoms: {r[0]['scalars'].get('tau_int_frames')}, "
          f"{r[0]['info'].get('error_blocks')}")

# Under the threshold the series is held (0.1 MB under --stream-above 1).
s, _ = omega(lj, "--components", "z", "--stream-above", "1")
check("memory" not in s["info"], f"0.1 MB under --stream-above 1: held: {s['info']}")
finish()
