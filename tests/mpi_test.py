"""cg gk under mpirun (issue 17, part 2): the ranks share out the time blocks of the streamed
self-diffusion, each reading its own frames (and the longest lag before them), and rank 0
reduces their sums. On a LAMMPS run, at 1, 2 and 3 ranks (3 on 2 cores: oversubscribed), with
a frame selection, block counts that the ranks do not divide, and a run split across files, the
result is the one process's to 1e-12; what does not run across ranks stops with a message, not
a hang.

usage: mpi_test.py CG_BINARY INPUTS_DIR SCRATCH_DIR
"""
import json
import os
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, difference, finish  # noqa: E402

binary, inputs, scratch = sys.argv[1:4]
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)
p = lambda name: os.path.join(scratch, name)  # noqa: E731
subprocess.run(["lmp", "-var", "dim", "3", "-var", "out", p("lj.dump"), "-in",
                os.path.join(inputs, "streaming.lmp"), "-log", "none", "-screen", "none"],
               check=True)
subprocess.run(["lmp", "-var", "dir", scratch, "-in", os.path.join(inputs, "split_run.lmp"),
                "-log", "none", "-screen", "none"], check=True)
# OpenMPI refuses root unless told; CI runs as root.
env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1")


def gk(ranks, *args, expect=0):
    cmd = [binary, "gk", *args, "--preset", "self-diffusion", "--json"]
    if ranks:
        cmd = ["mpirun", "-n", str(ranks), *cmd]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    if r.returncode != expect:
        raise SystemExit(f"{' '.join(cmd)} exited {r.returncode}: {r.stderr}")
    return (json.loads(r.stdout)["results"][0] if expect == 0 else None), r.stderr


cases = {
    "LAMMPS run": [p("lj.dump"), "--timestep", "0.005", "--max-lag", "20"],
    "--begin 11 --stride 2 --blocks 7": [p("lj.dump"), "--timestep", "0.005", "--max-lag", "10",
                                         "--begin", "11", "--stride", "2", "--blocks", "7"],
    "--end 577 --blocks 5": [p("lj.dump"), "--timestep", "0.005", "--max-lag", "20", "--end",
                             "577", "--blocks", "5"],
    "three parts": [p("part1.dump"), p("part2.dump"), p("part3.dump"), "--timestep", "0.005",
                    "--max-lag", "15", "--blocks", "5"],
    "--time-begin 0.5 --time-end 12 --stride 2": [p("lj.dump"), "--timestep", "0.005", "--max-lag",
                                                  "10", "--time-begin", "0.5", "--time-end", "12",
                                                  "--stride", "2"],
}
for label, args in cases.items():
    one, _ = gk(0, *args)
    for n in (1, 2, 3):
        r, _ = gk(n, *args)
        worst = difference(one, r)
        ranks = r["info"].get("ranks", "")
        check(worst < 1e-12 and r["info"]["D_flag"] == one["info"]["D_flag"] and
              r["warnings"] == one["warnings"] and (ranks.startswith(f"{n} (MPI)") or n == 1),
              f"{label}, {n} rank(s): as one process to {worst:.1e} "
              f"(D = {r['scalars']['D_value']}, {ranks or 'one rank'})")

# The warnings of every rank, said once: the joins of the parts (each rank opens them all), and
# a last frame cut off (only the last rank reads it).
_, err = gk(2, *cases["three parts"])
check(err.count("repeats the last of") == 2, f"each join's warning once under 2 ranks: {err}")
with open(p("lj.dump")) as f:
    text = f.read()
with open(p("cut.dump"), "w") as f:
    f.write(text[: len(text) - 3000])
one, _ = gk(0, p("cut.dump"), "--timestep", "0.005", "--max-lag", "20")
r, err = gk(2, p("cut.dump"), "--timestep", "0.005", "--max-lag", "20")
check(err.count("is cut off") == 1 and difference(one, r) < 1e-12,
      f"a file cut off mid-frame under 2 ranks: warned once, as one process: {err.strip()}")

_, err = gk(3, p("part1.dump"), "--timestep", "0.005", "--max-lag", "15", expect=1)
check("3 ranks share out 2 time blocks: give at most 2 ranks" in err,
      f"more ranks than time blocks: {err[:300]}")
_, err = gk(2, p("lj.dump"), "--timestep", "0.005", "--max-lag", "20", "--route", "einstein",
            expect=1)
check("not --route einstein: run it without mpirun" in err,
      f"the Einstein route under mpirun: {err[:200]}")


# The other analyses (issue 17, part 2): each rank maps its share of the frames, rank 0 joins the
# coarse-grained series in rank order and runs the estimator, so the result is the one
# process's (to rounding, in general: a centre of several atoms folded into the box after
# unwrapping by continuity carries the rounding of the unwrapping since the reader's first frame).
def same(a, b):
    """The largest relative difference of two results (numbers), or inf where their texts,
    flags or shapes differ (but the ranks that shared b, and how b's series was read: under
    mpirun omega, drift and average of a trajectory read it twice)."""
    info = {k: v for k, v in b["info"].items() if k not in ("ranks", "memory")}
    info_a = {k: v for k, v in a["info"].items() if k != "memory"}
    if a.keys() != b.keys() or info_a != info or a["warnings"] != b["warnings"]:
        return float("inf")
    numeric = {"columns": {}, "scalars": a["scalars"]}
    worst = 0.0
    for name, x in a["columns"].items():
        if any(isinstance(v, str) for v in x):
            if x != b["columns"][name]:
                return float("inf")
            continue
        # Kramers-Moyal's D corrected to lag 0 is a parabola's intercept through its values at
        # the lags: where it nearly vanishes (a D2 of -0.001 from lag values of 0.02 to 0.04)
        # it carries their rounding (a few 1e-16 apart when the ranks sum a time block in two
        # parts) amplified some 200 times. It is judged on the scale of the lag values it is
        # made from.
        # Its error likewise, on the scale of the lag values' errors.
        base, tail = (name[:-6], "_error") if name.endswith("_error") else (name, "")
        lagged = [c for c in a["columns"] if c.startswith(base + "_lag") and
                  c.endswith("_error") == bool(tail)]
        if lagged and base.startswith(("D1_", "D2_")) and "_lag" not in base:
            y = b["columns"][name]
            if len(x) != len(y) or [u is None for u in x] != [v is None for v in y]:
                return float("inf")
            scale = max([abs(v) for c in lagged + [name] for v in a["columns"][c]
                         if v is not None] + [0]) or 1
            worst = max([worst] + [abs(u - v) / scale for u, v in zip(x, y) if u is not None])
            continue
        numeric["columns"][name] = x
    return max(worst, difference(numeric, {"columns": b["columns"], "scalars": b["scalars"]}))


def run(ranks, command, *args, expect=0):
    cmd = [binary, command, *args, "--json"]
    if ranks:
        cmd = ["mpirun", "-n", str(ranks), *cmd]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    if r.returncode != expect:
        raise SystemExit(f"{' '.join(cmd)} exited {r.returncode}: {r.stderr}")
    return (json.loads(r.stdout)["results"] if expect == 0 else None), r.stderr


with open(p("scene.toml"), "w") as f:
    f.write(f"""[input]
file = ["{p('part1.dump')}", "{p('part2.dump')}", "{p('part3.dump')}"]
timestep = 0.005
[variable]
kind = "position"
components = "x"
select = "id 1-40"
[histogram]
bins = 12
[kramers_moyal]
bins = 6
lags = [1, 2, 3]
""")
# A scene with Green-Kubo of a coarse-grained Ẋ: the ranks share one reading (the scenes whose
# estimators all stream, without green_kubo, read twice: below).
with open(p("scene-gk.toml"), "w") as f:
    f.write(f"""[input]
file = "{p('whole.dump')}"
timestep = 0.005
[variable]
kind = "com"
select = "id 1-64"
masses = ["*=1"]
components = "xyz"
[histogram]
bins = 4
[green_kubo]
max_lag = 20
""")
shared = {
    "omega of folded positions": ["omega", p("lj.dump"), "--var", "position", "--components", "z",
                                  "--bins", "16"],
    "km and the propagator of a distance (the propagator on one reading shared)": [
        "km", p("lj.dump"), "--var", "distance", "--select", "id 1", "--select-b", "id 2",
        "--timestep", "0.005", "--bins", "8", "--propagator", "1,2"],
    "km of a distance (continuity)": ["km", p("lj.dump"), "--var", "distance", "--select", "id 1",
                                      "--select-b", "id 2", "--timestep", "0.005", "--bins", "8"],
    "km of a distance of groups (image flags)": [
        "km", p("whole.dump"), "--var", "distance", "--select", "id 1-128", "--select-b",
        "id 129-256", "--mass", "*=1", "--timestep", "0.005", "--bins", "8"],
    "km of positions by image flags, --begin 3 --stride 2": [
        "km", p("whole.dump"), "--var", "position", "--components", "x", "--timestep", "0.005",
        "--begin", "3", "--stride", "2", "--bins", "8"],
    "gk of a centre of mass (image flags)": ["gk", p("whole.dump"), "--var", "com", "--select",
                                            "id 1-64", "--mass", "*=1", "--components", "xyz", "--timestep",
                                            "0.005", "--max-lag", "20"],
    "analyze, a run in three parts (read twice)": ["analyze", p("scene.toml")],
    "analyze, Omega and Green-Kubo of a centre of mass": ["analyze", p("scene-gk.toml")],
    "omega by time, --time-begin 1 --time-end 12 --stride 3": [
        "omega", p("lj.dump"), "--var", "position", "--timestep", "0.005", "--time-begin", "1",
        "--time-end", "12", "--stride", "3"],
    "km by time across three parts": [
        "km", p("part1.dump"), p("part2.dump"), p("part3.dump"), "--var", "distance", "--select",
        "id 1", "--select-b", "id 2", "--timestep", "0.005", "--time-begin", "2", "--bins", "6"],
}
for label, (command, *args) in shared.items():
    one, _ = run(0, command, *args)
    for n in (2, 3):
        rs, err = run(n, command, *args)
        worst = max(same(a, b) for a, b in zip(one, rs))
        check(len(rs) == len(one) and worst < 1e-12 and
              all(r["info"].get("ranks", "").startswith(f"{n} (MPI)") for r in rs),
              f"{label}, {n} ranks: every result as one process's to {worst:.1e}, and says so")
# Read twice under mpirun (omega, drift and average of a trajectory): each rank surveys and then
# counts its own frames, tau_int summed over the ranks (each given the previous rank's last
# frames), rank 0 reduces the counts. Particles on springs: many error blocks across the ranks.
subprocess.run(["lmp", "-var", "out", p("tethered.dump"), "-in", os.path.join(inputs, "tethered.lmp"),
                "-log", "none", "-screen", "none"], check=True)
twice = {
    "omega, tethered x": ["omega", p("tethered.dump"), "--components", "x"],
    "omega, tethered xyz, 5 bins an axis, --begin 5 --stride 2": [
        "omega", p("tethered.dump"), "--components", "xyz", "--bins", "5", "--begin", "5",
        "--stride", "2"],
    "drift, tethered x": ["drift", p("tethered.dump"), "--components", "x", "--bins", "12"],
    "average of c_ke, tethered y": ["average", p("tethered.dump"), "--components", "y", "--of",
                                    "c_ke"],
    "omega, every atom's z in three parts": ["omega", p("part1.dump"), p("part2.dump"),
                                             p("part3.dump"), "--components", "z"],
    # km: each rank's second reading runs a lag past its share (at 3 ranks the longest lag,
    # 1200 frames, past the next rank's 1000: the displacements from rank 0's last origins end
    # in rank 2's frames).
    "km, tethered x, lags 1 2 5": ["km", p("tethered.dump"), "--components", "x", "--unwrap",
                                   "none", "--lags", "1,2,5", "--bins", "8"],
    "km, tethered x, lags 1 600 1200": ["km", p("tethered.dump"), "--components", "x",
                                        "--unwrap", "none", "--lags", "1,600,1200", "--bins", "8"],
    "km, tethered xy, --begin 7 --stride 3": ["km", p("tethered.dump"), "--components", "xy",
                                              "--unwrap", "none", "--begin", "7", "--stride", "3",
                                              "--bins", "4"],
}
for label, (command, *args) in twice.items():
    one, _ = run(0, command, *args, "--stream-above", "0")
    held, _ = run(0, command, *args)
    for n in (2, 3):
        rs, err = run(n, command, *args)
        worst = max(same(a, b) for a, b in zip(one, rs))
        check(len(rs) == len(one) == 1 and worst < 1e-12 and same(held[0], rs[0]) < 1e-12 and
              rs[0]["info"]["ranks"].startswith(f"{n} (MPI): each read its share of the frames "
                                                "twice") and
              rs[0]["scalars"]["blocks"] == one[0]["scalars"]["blocks"] and
              rs[0]["info"]["memory"] == one[0]["info"]["memory"],
              f"{label}, {n} ranks: read twice, as one process to {worst:.1e} "
              f"({rs[0]['scalars']['blocks']} blocks)")
# A scene of Omega, the drift, <A>^x and Kramers-Moyal, read twice under mpirun: the binned
# estimators count each rank's share of X folded into the box, Kramers-Moyal reads past it
# (lags 1 and 600) on X unwrapped; every result as one process's, streamed and held.
with open(p("tethered-scene.toml"), "w") as f:
    f.write(f"""[input]
file = "{p('tethered.dump')}"
[variable]
components = "xy"
select = "id 1-16"
unwrap = "none"
[histogram]
bins = [6, 6]
[drift]
bins = [4, 4]
[average]
of = ["c_ke"]
bins = [3, 3]
[kramers_moyal]
bins = [3, 3]
lags = [1, 600]
""")
with open(p("tethered-scene.toml")) as f:
    text = f.read()
with open(p("tethered-scene-streamed.toml"), "w") as f:
    f.write(text.replace("[histogram]\n", "[histogram]\nstream_above = 0\n"))
one, _ = run(0, "analyze", p("tethered-scene-streamed.toml"))
held, _ = run(0, "analyze", p("tethered-scene.toml"))
check("read twice" in one[0]["info"]["memory"] and "memory" not in held[0]["info"],
      "scene on one process: streamed, and held")
for n in (2, 3):
    rs, err = run(n, "analyze", p("tethered-scene.toml"))
    worst = max(max(same(a, b), same(h, b)) for a, b, h in zip(one, rs, held))
    check([r["kind"] for r in rs] == ["histogram", "drift", "conditional-average",
                                      "kramers-moyal"] and worst < 1e-12 and
          all(r["info"]["ranks"].startswith(f"{n} (MPI): each read its share of the frames "
                                            "twice") and
              r["info"]["memory"] == o["info"]["memory"] for r, o in zip(rs, one)),
          f"scene of Omega, drift, <A>^x and km, {n} ranks: read twice, as one process to "
          f"{worst:.1e}")
# Sparse bins (200^3 cells, only those met kept): each rank numbers the cells it meets, and
# rank 0 merges them in rank order, the order one process meets them in.
for command, *args in (["omega", "--bins", "200"], ["drift", "--bins", "200"],
                       ["average", "--bins", "200", "--of", "c_ke"],
                       ["km", "--bins", "200", "--unwrap", "none", "--lags", "1,2"]):
    sel = ["--select", "id 1-8", "--components", "xyz"]
    one, _ = run(0, command, p("tethered.dump"), *sel, *args, "--stream-above", "0")
    for n in (2, 3):
        rs, err = run(n, command, p("tethered.dump"), *sel, *args)
        check(one[0]["info"].get("binning", "sparse").startswith("sparse") and
              same(one[0], rs[0]) < 1e-12,
              f"{command}, sparse bins, {n} ranks: as one process to {same(one[0], rs[0]):.1e}")
_, err = run(2, "drift", p("tethered.dump"), "--components", "x", expect=0)
check(err == "", f"drift under mpirun: no warning: {err[:300]}")

# Frames without times whose steps are uneven (one left out): judged on the joined steps, and
# refused by km as one process refuses them.
with open(p("lj.dump")) as f:
    kept = ["ITEM: TIMESTEP" + x for x in f.read().split("ITEM: TIMESTEP")[1:]]
with open(p("gap.dump"), "w") as f:
    f.write("".join(kept[:400] + kept[401:]))
gap = ["km", p("gap.dump"), "--var", "distance", "--select", "id 1", "--select-b", "id 2"]
_, one_err = run(0, *gap, expect=1)
for n in (2, 3):
    _, err = run(n, *gap, expect=1)
    check("steps are unevenly spaced" in err and "(step 2005)" in err and
          err.count("cg: error") == 1,
          f"uneven steps under {n} ranks: refused once, naming the frame: {err[-400:]}")

# The uneven step at the first frame of rank 1 (frames 200-599 of gap.dump, rank 1's from
# frame 400): no rank's own frames show it, their joins do.
_, err = run(2, *gap, "--begin", "200", expect=1)
check("steps are unevenly spaced" in err and "(step 2005)" in err and
      err.count("cg: error") == 1,
      f"uneven steps at the join of 2 ranks: refused once, naming the frame: {err[-400:]}")
# A frame that repeats the step before it (a run continued into the same dump) at the first
# frame of rank 1 (frame 301 of 602): left out as one process leaves it out, said once; read
# twice (omega, km, whose rank 0 reads on past it) or shared once (kinetics).
with open(p("repeat.dump"), "w") as f:
    f.write("".join(kept[:301] + [kept[300]] + kept[301:]))
for command, *args in (["omega", "--components", "x"],
                       ["km", "--var", "distance", "--select", "id 1", "--select-b", "id 2",
                        "--lags", "1,2,4"],
                       ["kinetics", "--var", "distance", "--select", "id 1", "--select-b",
                        "id 2"]):
    one, one_err = run(0, command, p("repeat.dump"), *args)
    rs, err = run(2, command, p("repeat.dump"), *args)
    check(same(one[0], rs[0]) < 1e-12 and err.count("repeats step") == 1 and
          one_err.count("repeats step") == 1,
          f"{command}, a repeated frame at rank 1's first: left out as by one process "
          f"({same(one[0], rs[0]):.1e}), said once: {err[:300]}")

# Positions with no periodic direction (an H5MD box of boundary none, written with h5py) need
# no unwrapping, so the ranks share them (they were taken as unwrapped by continuity, and
# refused).
import h5py  # noqa: E402
import numpy as np  # noqa: E402
rng = np.random.default_rng(3)
walk = np.cumsum(rng.standard_normal((400, 12, 3)), axis=0).astype(np.float32)
with h5py.File(p("open.h5md"), "w") as f:
    f.create_group("h5md").attrs["version"] = np.array([1, 1])
    f["h5md"].create_group("author").attrs["name"] = "mpi_test"
    f["h5md"].create_group("creator").attrs["name"] = "h5py"
    box = f.create_group("particles/all/box")
    box.attrs["dimension"] = 3
    box.attrs["boundary"] = np.array([b"none"] * 3, dtype="S4")
    pos = f.create_group("particles/all/position")
    pos["value"], pos["step"], pos["time"] = walk, np.arange(400), 0.5 * np.arange(400)
# --timestep in place of the stored times (0.5 a step): the note once, naming the run's first
# frame that differs, as one process says it (each rank said it of its own first frame).
_, e1 = run(0, "omega", p("open.h5md"), "--components", "x", "--timestep", "0.25")
_, e2 = run(3, "omega", p("open.h5md"), "--components", "x", "--timestep", "0.25")
check(e1.count("in place of the stored times") == 1 and e1 == e2,
      f"the --timestep note once under 3 ranks, as one process: {e2.strip()[:400]}")
one, _ = run(0, "km", p("open.h5md"), "--components", "x", "--lags", "1,2")
rs, err = run(2, "km", p("open.h5md"), "--components", "x", "--lags", "1,2")
check(one[0]["info"]["unwrapping"] == "none (no periodic direction)" and
      same(one[0], rs[0]) < 1e-12,
      f"km of an H5MD with no periodic direction, 2 ranks: {one[0]['info'].get('unwrapping')}, "
      f"{same(one[0], rs[0]):.1e}: {err[:200]}")

# Positions unwrapped by continuity, read twice: refused as when the ranks share one reading
# (each rank would unwrap from its own first frame: omega's density came out other than one
# process's before).
_, err = run(2, "omega", p("lj.dump"), "--components", "x", "--unwrap", "continuity", expect=1)
check("unwrapping by continuity needs every frame before" in err and
      err.count("cg: error") == 1,
      f"omega of positions unwrapped by continuity under mpirun: refused once: {err[:300]}")

_, err = run(2, "analyze", p("scene.toml"))
check(err.count("repeats the last of") == 2, f"the joins' warnings once under 2 ranks: {err}")

# A table is read by rank 0 alone, with a warning; so is a selection by time whose times go
# back (a made-up ITEM: TIME that jumps ahead at frame 100, then back): its frames are found
# only by reading them.
with open(p("flux.csv"), "w") as f:
    f.write("t,J\n" + "".join(f"{0.01 * k:.2f},{((k * 7919) % 101) / 50 - 1:.3f}\n"
                               for k in range(4000)))
one, _ = run(0, "gk", p("flux.csv"), "--column", "J", "--flux", "--max-lag", "20")
rs, err = run(2, "gk", p("flux.csv"), "--column", "J", "--flux", "--max-lag", "20")
check(one == rs and "rank 0 reads it alone" in err and "is a table" in err,
      f"a table under mpirun: rank 0 alone, said: {err.strip()[:300]}")
with open(p("lj.dump")) as f:
    frames = f.read().split("ITEM: TIMESTEP\n")[1:]
with open(p("back.dump"), "w") as f:
    for k, fr in enumerate(frames):
        f.write(f"ITEM: TIME\n{(0.025 * k if k != 100 else 1000.0)!r}\nITEM: TIMESTEP\n" + fr)
one, _ = run(0, "omega", p("back.dump"), "--var", "position", "--time-end", "5")
rs, err = run(2, "omega", p("back.dump"), "--var", "position", "--time-end", "5")
check(one == rs and "or they decrease" in err and "rank 0 reads it alone" in err,
      f"a selection by time of times that go back, under mpirun: rank 0 alone: {err.strip()[:300]}")

# What the ranks cannot share stops with a message, not a hang.
_, err = run(2, "km", p("lj.dump"), "--var", "position", "--components", "x", "--timestep",
             "0.005", expect=1)
check("unwrapping by continuity needs every frame before" in err,
      f"positions unwrapped by continuity under mpirun: {err[:300]}")
# Groups of atoms are made whole at the first frame and followed from there: a rank's first frame
# would make them whole elsewhere (the centres of mass of two halves of the liquid: their
# distance came out 1e6 times off before this was refused).
_, err = run(2, "km", p("lj.dump"), "--var", "distance", "--select", "id 1-128", "--select-b",
             "id 129-256", "--mass", "*=1", "--timestep", "0.005", expect=1)
check("unwrapping by continuity needs every frame before" in err,
      f"a distance of groups unwrapped by continuity under mpirun: {err[:300]}")
_, err = run(3, "omega", p("lj.dump"), "--var", "position", "--end", "5", expect=1)
check("5 frames selected for 3 ranks" in err and err.count("cg: error") == 1,
      f"too few frames for the ranks, said once (every rank meets it): {err[:300]}")
r = subprocess.run(["mpirun", "-n", "2", binary, "convert", p("lj.dump"), p("out.h5md")],
                   capture_output=True, text=True, env=env, timeout=120)
check(r.returncode != 0 and "run cg convert without mpirun" in r.stderr,
      f"a command that does not share its frames under mpirun: {r.stderr[:200]}")
r = subprocess.run(["mpirun", "-n", "2", binary, "--version"], capture_output=True, text=True,
                   env=env, timeout=120)
check(r.returncode == 0 and len(r.stdout.strip().splitlines()) == 1,
      f"cg --version under mpirun: answered once: {r.stdout!r} {r.stderr[:200]}")
# Every rank on one machine: Open MPI's shared-memory layer (ob1), the network layer (cm) not
# opened; a layer the user names is the one tried.
def selected(*mca):
    r = subprocess.run(["mpirun", "-n", "2", "--mca", "pml_base_verbose", "10", *mca, binary,
                        "--version"], capture_output=True, text=True, env=env, timeout=120)
    return r.stdout + r.stderr
out = selected()
check(out.count("component ob1 selected") == 2 and "component cm" not in out,
      f"2 ranks on one machine: ob1 selected, cm not opened: {out[-400:]}")
out = selected("--mca", "pml", "cm")
check("pml cm" in out.lower() and "component ob1 selected" not in out,
      f"--mca pml cm: the user's layer is the one tried: {out[-400:]}")

# From Python under mpirun (python3 script.py as N processes): the same sharing, rank 0 given
# the results, the other ranks an empty list; a command that shares no frames runs on the rank
# that calls it; an error ends every rank, said once.
if os.environ.get("CG_TEST_PYTHON") == "1":
    with open(p("script.py"), "w") as f:
        f.write(f"""import json, os, sys, warnings
import cg
warnings.simplefilter("ignore")
rank = int(os.environ.get("OMPI_COMM_WORLD_RANK", "0"))
out = {{"rank": rank}}
if sys.argv[1] == "run":
    out["gk"] = [r.to_dict() for r in cg.gk({p("lj.dump")!r}, preset="self-diffusion",
                                             timestep=0.005, max_lag=20)]
    out["omega"] = [r.to_dict() for r in cg.omega({p("lj.dump")!r}, var="position",
                                                  components="z", bins=16, timestep=0.005,
                                                  time_begin=1)]
    if rank == 0:
        cg.convert({p("lj.dump")!r}, {p("py.h5md")!r}, timestep=0.005)
    out["info"] = cg.info({p("lj.dump")!r}, json=True) if rank == 1 else None
else:
    cg.omega({p("lj.dump")!r}, var="position", bins=0)
print(json.dumps(out))
""")
    py_env = dict(env, PYTHONPATH=os.environ.get("PYTHONPATH", ""))

    def python(ranks, *args, expect=0):
        cmd = ["/usr/bin/python3", p("script.py"), *args]
        if ranks:
            cmd = ["mpirun", "-n", str(ranks), *cmd]
        r = subprocess.run(cmd, capture_output=True, text=True, env=py_env, timeout=120)
        check(r.returncode == expect if expect == 0 else r.returncode != 0,
              f"{' '.join(cmd)} exited {r.returncode}: {r.stderr[-500:]}")
        return [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")], r.stderr

    one, _ = python(0, "run")
    outs, _ = python(2, "run")
    by_rank = {o["rank"]: o for o in outs}
    if one and sorted(by_rank) == [0, 1]:
        for what in ("gk", "omega"):
            a, b = one[0][what], by_rank[0][what]
            worst = max((same(x, y) for x, y in zip(a, b)), default=1)
            check(len(a) == len(b) > 0 and worst < 1e-12 and
                  all(r["info"].get("ranks", "").startswith("2 (MPI)") for r in b) and
                  by_rank[1][what] == [],
                  f"Python under mpirun, {what}: rank 0 has one process's results to {worst:.1e}, "
                  f"rank 1 none")
        check(os.path.exists(p("py.h5md")) and by_rank[1]["info"],
              "Python under mpirun: cg.convert on rank 0 alone and cg.info on rank 1 alone run")
    else:
        check(False, f"Python under mpirun: a line from each rank: {outs}")
    outs, err = python(2, "error", expect=1)
    check(err.count("cg: error") == 1 and "--bins 0" in err,
          f"Python under mpirun: an error every rank meets, said once: {err[-400:]}")
else:
    print("the Python module is not built: its mpirun check is skipped")
finish()
