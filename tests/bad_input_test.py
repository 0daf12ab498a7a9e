"""Bad input and unsafe outputs (issue 13): every error is one 'cg: error:' line naming the file
and place, exit 1, no crash; outputs appear whole or not at all, also on a full disk.

usage: bad_input_test.py CG_BINARY DATA_DIR SCRATCH_DIR
"""
import json
import os
import shutil
import subprocess
import sys
import time

cg, data, scratch = sys.argv[1:4]
kill_lib = sys.argv[4] if len(sys.argv) > 4 else None  # tests/kill_at.c, for the kill checks
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402


def run(*args, expect=1, timeout=60):
    try:
        p = subprocess.run([cg, *args], capture_output=True, text=True, cwd=scratch, timeout=timeout)
    except subprocess.TimeoutExpired:
        check(False, f"cg {' '.join(args)} hung")
        return None
    check(p.returncode == expect, f"cg {' '.join(args)} exited {p.returncode}, expected {expect}: {p.stderr.strip()[:300]}")
    return p


def error(args, *words):
    p = run(*args)
    if p:
        line = p.stderr.strip().splitlines()[-1] if p.stderr.strip() else ""
        check(line.startswith("cg: error: ") and all(w in line for w in words),
              f"cg {' '.join(args)}: expected an error naming {words}: {p.stderr.strip()[:300]}")


def s(name):
    return os.path.join(scratch, name)


d = lambda name: os.path.join(data, name)  # noqa: E731
dump = open(d("lj.dump")).read().splitlines(keepends=True)

# Empty files of every kind, a file of another kind, a FIFO (never hangs), a folder.
for ext in ("xtc", "trr", "dump", "gro", "ndx", "h5md", "xvg", "data"):
    open(s(f"empty.{ext}"), "w").close()
    error(["info", s(f"empty.{ext}")], f"empty.{ext}", "empty")
with open(s("hello.xtc"), "w") as f:
    f.write("hello\n")
error(["info", s("hello.xtc")], "hello.xtc", "no complete xtc frame")
os.mkfifo(s("fifo.dump"))
for cmd in (["info"], ["omega"], ["gk", "--preset", "self-diffusion"]):
    error([cmd[0], s("fifo.dump"), *cmd[1:]], "fifo.dump", "not a regular file")

# Atom ids: changed in one frame, repeated, not positive; box lengths not positive.
def edited(name, frame, old_id, new_id):
    out, f = [], -1
    done = False
    for line in dump:
        if line.startswith("ITEM: TIMESTEP"):
            f += 1
        parts = line.split()
        if f == frame and not done and len(parts) > 5 and parts[0] == str(old_id):
            line = " ".join([str(new_id)] + parts[1:]) + "\n"
            done = True
        out.append(line)
    open(s(name), "w").writelines(out)


edited("idchanged.dump", 2, 17, 9999)
error(["km", s("idchanged.dump"), "--lags", "1"], "idchanged.dump", "frame 2", "ids differ")
edited("iddup.dump", 2, 17, 18)
error(["info", "--check", s("iddup.dump")], "iddup.dump", "frame 2", "appears twice")
edited("idzero.dump", 0, 17, 0)
error(["info", s("idzero.dump")], "idzero.dump", "frame 0", "positive")
lines = list(dump)
lines[5] = "3.0 3.0\n"
open(s("flatbox.dump"), "w").writelines(lines)
error(["info", s("flatbox.dump")], "flatbox.dump", "frame 0", "no positive length along x")

# Outputs: -o naming a folder; an output that is an input; nothing half-written.
error(["omega", d("lj.dump"), "-o", s("results/")], "a folder")
error(["omega", d("lj.dump"), "-o", "."], "a folder")
check(not os.path.exists(s(".h5")), "no hidden .h5 written")
shutil.copy(d("lj.xtc"), s("a.xtc"))
error(["convert", s("a.xtc"), s("a.xtc")], "a.xtc", "input")

# Cut-off files: plain info warns as --check does; a file cut within its first frame is an error.
for name, size in (("lj.dump", 300000), ("lj.xtc", 40000), ("lj.trr", 150000)):
    with open(d(name), "rb") as f:
        open(s("cut-" + name), "wb").write(f.read(size))
    p = run("info", s("cut-" + name), expect=0)
    check("is cut off" in p.stderr, f"info on a cut-off {name} warns: {p.stderr[:200]}")
# Cut within a frame's header before its step is whole: the warning names no step (it gave the
# step of an earlier frame whose header the reader had read into the same place).
text = open(d("lj.dump")).read()
second = text.index("ITEM: TIMESTEP", 10)
open(s("cut-step.dump"), "w").write(text[:second] + "ITEM: TIMESTEP\n2")
p = run("info", s("cut-step.dump"), expect=0)
check("frame 1 is cut off" in p.stderr and "(step" not in p.stderr,
      f"cut within the step line: no step named: {p.stderr[:300]}")
# A quantity to average given twice: refused before reading (it made two columns of one name).
error(["average", d("lj.dump"), "--of", "c_pe", "--of", "c_pe"], "--of c_pe", "twice")
# Frames without times whose steps are uneven (a frame left out): not taken for equal times.
frames = ["ITEM: TIMESTEP" + x for x in text.split("ITEM: TIMESTEP")[1:]]
open(s("gap.dump"), "w").write("".join(frames[:7] + frames[8:]))
error(["km", s("gap.dump"), "--lags", "1,2"], "gap.dump", "unevenly spaced", "frame 7 (step 320)")
p = run("omega", s("gap.dump"), expect=0)
check("unevenly spaced" in p.stderr, f"omega of uneven steps warns: {p.stderr[:300]}")
with open(d("lj.gro"), "rb") as f:
    open(s("cut.gro"), "wb").write(f.read(9000))
error(["info", s("cut.gro")], "cut.gro", "frame 0", "no complete frame")
# The analyses say the same of a file cut within its first frame (they said "no frame
# selected"), held or streamed; a selection past the end says how many frames there are.
open(s("cut-first.dump"), "w").write(text[:3000])
for extra in ([], ["--stream-above", "0"], ["--begin", "3"]):
    error(["omega", s("cut-first.dump"), "--components", "z", *extra], "cut-first.dump",
          "frame 0", "no complete frame")
error(["km", s("cut-first.dump"), "--lags", "1"], "cut-first.dump", "no complete frame")
for extra in ([], ["--stream-above", "0"]):
    error(["omega", d("lj.dump"), "--begin", "5000", *extra], "lj.dump", "no frame selected",
          "51 frames")

# An option the command has not, with a value: named, with the nearest one (CLI11 took the value
# for a file: "File does not exist: 5").
error(["omega", d("lj.dump"), "--bin", "5"], "cg omega has no option --bin", "--bins")
error(["gk", d("lj.dump"), "--max-lags=5"], "cg gk has no option --max-lags", "--max-lag")

# The propagator's bins (at least 3) checked before the input is read, on the command line and
# in a scene (it failed after reading, naming no option).
error(["km", d("lj.dump"), "--components", "z", "--propagator", "5,10", "--bins", "2"],
      "--bins 2", "at least 3 bins")
with open(s("prop.toml"), "w") as f:
    f.write(f"[input]\nfile = '{d('lj.dump')}'\n[variable]\ncomponents = 'z'\n"
            "[propagator]\nbins = 2\nlags = [1]\n")
error(["analyze", s("prop.toml")], "prop.toml", "[propagator] bins = 2", "at least 3 bins")

# Values that are no numbers: a range to infinity, a scene's time step.
error(["omega", d("lj.dump"), "--range", "0:inf"], "--range 0:inf", "finite")
for bad in ("-0.005", "0", "nan", "inf"):
    with open(s("ts.toml"), "w") as f:
        f.write(f"[input]\nfile = '{d('lj.dump')}'\ntimestep = {bad}\n[histogram]\n")
    error(["analyze", s("ts.toml")], "ts.toml", "timestep")
# Two xvg legends alike: the name is ambiguous, not silently the first.
with open(s("twins.xvg"), "w") as f:
    f.write('@    xaxis  label "Time (ps)"\n@ s0 legend "atom 1 X"\n@ s1 legend "atom 1 X"\n0 1 2\n1 2 3\n2 3 4\n')
error(["omega", s("twins.xvg"), "--column", "atom 1 X"], "twins.xvg", "ambiguous")

# Simulator inputs: checked before the run, and a dt beyond the stability estimate stops it.
scene = open(d("dpd.toml")).read()
for old, new, words in (("temperature = 1.0", "temperature = -1.0", ("temperature", "above 0")),
                        ("gamma = 4.5", "gamma = -4.5", ("gamma", "at least 0")),
                        ("lattice = [10, 10, 10]", "lattice = [100000, 100000, 100000]", ("lattice", "GB")),
                        ("dt = 0.005", "dt = 0.5", ("stability estimate", "--force"))):
    with open(s("sim.toml"), "w") as f:
        f.write(scene.replace(old, new).replace('prefix = "out/dpd"', f'prefix = "{s("simout/dpd")}"'))
    error(["simulate", s("sim.toml"), "--steps", "5"], "sim.toml", *words)
p = run("simulate", s("sim.toml"), "--steps", "5", "--force", expect=0)

# Dump headers a script or editor touched: tabs, doubled blanks, a UTF-8 byte-order mark; a blank
# line among a frame's atoms named at that frame; bytes that are not text escaped in messages.
text = "".join(dump)
open(s("tabs.dump"), "w").write(text.replace("ITEM: NUMBER OF ATOMS", "ITEM:  NUMBER\tOF  ATOMS"))
run("info", "--check", s("tabs.dump"), expect=0)
open(s("bom.dump"), "wb").write(b"\xef\xbb\xbf" + text.encode())
p = run("info", "--json", s("bom.dump"), expect=0)
check('"lammps-dump"' in p.stdout, "a dump with a byte-order mark is read as a dump")
out, f = [], -1
for line in dump:
    out.append(line)
    if line.startswith("ITEM: TIMESTEP"):
        f += 1
    if f == 3 and line.split()[:1] == ["100"] and len(line.split()) > 5:
        out.append("\n")
open(s("blank.dump"), "w").writelines(out)
error(["info", "--check", s("blank.dump")], "blank.dump", "frame 3", "blank or extra line")
raw = text.encode()
i = raw.index(b"\n", raw.index(b"ITEM: ATOMS")) + 1
open(s("nul.dump"), "wb").write(raw[:i + 5] + b"\x00\x01\xfe" + raw[i + 8:])
p = run("info", "--check", s("nul.dump"))
check(p and "\\x00\\x01\\xfe" in p.stderr and "\x00" not in p.stderr, f"NUL and binary bytes escaped: {p and p.stderr!r}")
# Kramers-Moyal: a bin whose samples sit in one error block has no error bar, not an error of 0.
r = json.loads(run("km", d("lj.dump"), "--lags", "1,2", "--bins", "200", "--json", expect=0).stdout)["results"][0]["columns"]
check(not [e for n, e in zip(r["count"], r["D2_xx_error"]) if 0 < n and e == 0], "no KM error of exactly 0")

# Files cut where their format gave no sign of it: a gro box line, a .tpr, a data file's
# Velocities.
gro = open(d("lj.gro"), "rb").read()
open(s("boxcut.gro"), "wb").write(gro[:-5])
error(["info", s("boxcut.gro")], "boxcut.gro", "no complete frame")
open(s("cut.tpr"), "wb").write(open(d("lj.tpr"), "rb").read()[:274])
error(["info", s("cut.tpr")], "cut.tpr", "no atoms")
data_lines = open(d("lj.data")).read().splitlines(keepends=True)
v = next(i for i, l in enumerate(data_lines) if l.startswith("Velocities"))
open(s("vcut.data"), "w").writelines(data_lines[:v + 100])
error(["info", s("vcut.data")], "vcut.data", "Velocities section has", "256 atoms")

# A simulation killed after a checkpoint keeps its trajectory and table up to it.
with open(s("long.toml"), "w") as f:
    f.write(open(d("dpd.toml")).read().replace("steps = 1000", "steps = 10000000")
            .replace("checkpoint_every = 500", "checkpoint_every = 100")
            .replace('prefix = "out/dpd"', f'prefix = "{s("killed/dpd")}"'))
proc = subprocess.Popen([cg, "simulate", s("long.toml"), "-q", "--threads", "1"], cwd=scratch)
deadline = time.time() + 60
while time.time() < deadline and not os.path.exists(s("killed/dpd.ckpt")):
    time.sleep(0.1)
time.sleep(1.0)
proc.kill()
proc.wait()
p = run("info", "--json", s("killed/dpd.h5md"), expect=0)
frames = json.loads(p.stdout)["frames"] if p and p.returncode == 0 else 0
check(frames >= 2, f"killed run: the trajectory up to the last checkpoint is readable ({frames} frames)")
rows = open(s("killed/dpd.thermo.csv")).read().count("\n")
check(rows >= 10, f"killed run: the thermo table up to the last checkpoint is there ({rows} lines)")

# Killed at each write and at each rename of an -o run (kill_at.c, by LD_PRELOAD): the report
# is the seal. Whenever PREFIX.report.txt exists, every file it lists is there and from its run
# (here: 20 bins before, 30 bins in the killed run); a kill before the renames leaves the previous
# run whole; the next run removes the temporary files the killed one left.
def run_set(bins, kill=None):
    env = dict(os.environ)
    if kill:
        env.update(LD_PRELOAD=kill_lib, CG_KILL_AT=kill, ASAN_OPTIONS="verify_asan_link_order=0")
    return subprocess.run([cg, "omega", d("lj.dump"), "--bins", str(bins), "--plot", "-o",
                           s("kill/o")], capture_output=True, text=True, cwd=scratch, env=env,
                          timeout=120)


def sealed_set():
    """The bins of the run the report seals (None: no report), after checking its files."""
    import re
    try:
        report = open(s("kill/o.report.txt")).read()
    except FileNotFoundError:
        return None
    bins = int(re.search(r"flag per bin: (\d+) ok", report).group(1))
    listed = [l.strip() for l in report.split("files:\n", 1)[1].splitlines() if l.startswith("  ")]
    for f in listed:
        if not os.path.exists(os.path.join(scratch, f)):
            return f"{f} missing"
    rows = open(s("kill/o.histogram.csv")).read().count("\n") - 1
    import h5py
    with h5py.File(s("kill/o.h5"), "r") as h:
        h5rows = len(h["results/0_histogram/x"])
    return bins if rows == bins == h5rows else f"mixed: report {bins}, csv {rows}, h5 {h5rows}"


if kill_lib and shutil.which("gnuplot"):
    kills = {"write": 0, "rename": 0}
    for kind in kills:
        for n in range(1, 200):
            p = run_set(20)
            check(p.returncode == 0 and sealed_set() == 20, f"the run before a kill: {p.stderr[:200]}")
            p = run_set(30, f"{kind}:{n}")
            if p.returncode == 0:
                check(sealed_set() == 30, "a run that was not killed")
                break
            kills[kind] += 1
            state = sealed_set()
            check(p.returncode == -9, f"{kind} {n}: killed by SIGKILL, not {p.returncode}: {p.stderr[:200]}")
            if kind == "write":  # every write comes before the renames
                check(state == 20, f"killed at write {n}: the previous results whole ({state})")
            else:
                check(state in (None, 20, 30), f"killed at rename {n}: the report seals one whole run ({state})")
    check(kills["write"] >= 5 and kills["rename"] >= 5, f"kill points exercised: {kills}")
    run_set(20)
    left = [f for f in os.listdir(s("kill")) if ".cg-" in f]
    check(left == [], f"temporary files of killed runs removed by the next run: {left}")
    print(f"kill points: {kills}")
else:
    print("skipped: the kill checks (no kill_at library or no gnuplot)")

# cg convert: an output folder that does not exist yet is made; a name that is not .h5md is
# warned of; a dump named like a table is read as a dump when --format says so.
p = run("convert", d("lj.xtc"), s("new/dir/out.xtc"), expect=0)
check(os.path.exists(s("new/dir/out.xtc")) and "writes H5MD" in p.stderr, f"convert into a new folder, .xtc name warned: {p.stderr[:200]}")
shutil.copy(d("lj.dump"), s("dump.csv"))
run("omega", s("dump.csv"), "--format", "lammps-dump", expect=0)
# Errors of the estimators name the file.
error(["km", d("lj.dump"), "--lags", "5000"], "lj.dump", "lag 5000")

# A full disk: a 64 kB tmpfs where the machine lets this user mount one.
tiny = s("tiny")
os.makedirs(tiny)
try:  # a minimal root may have no mount command at all
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", tiny],
                             capture_output=True).returncode == 0
except OSError:
    mounted = False
if mounted:
    try:
        for args in (["convert", d("lj.dump"), os.path.join(tiny, "x.h5md"), "--timestep", "0.005"],
                     ["omega", d("lj.dump"), "--bins", "3000", "-o", os.path.join(tiny, "o")],
                     ["analyze", d("well.toml"), "-o", os.path.join(tiny, "w")]):
            p = run(*args)  # exit 1, not a crash
            check(p is not None and "cg: error: " in p.stderr and ".cg-" not in p.stderr,
                  f"full disk: an error naming the output, not a crash: {p and p.stderr[:200]}")
            left = os.listdir(tiny)
            check(left == [], f"full disk: nothing half-written is left: {left}")
            for n in left:
                os.remove(os.path.join(tiny, n))
        # The simulator keeps what it flushed at its checkpoints (by design: a long run's
        # trajectory up to the disk filling is worth keeping), and stops with an error.
        with open(s("tiny.toml"), "w") as f:
            f.write(open(d("dpd.toml")).read().replace('prefix = "out/dpd"',
                                                       f'prefix = "{os.path.join(tiny, "dpd")}"'))
        p = run("simulate", s("tiny.toml"), "-q", "--threads", "1")
        check(p is not None and "cg: error: " in p.stderr and "dpd." in p.stderr,
              f"full disk: the simulator stops with an error naming its output: {p and p.stderr[:200]}")
    finally:
        subprocess.run(["umount", tiny], capture_output=True)
else:
    print("skipped: the full-disk checks (this user cannot mount a tmpfs)")

finish()
