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
r = subprocess.run(["mpirun", "-n", "2", binary, "omega", p("lj.dump"), "--var", "position"],
                   capture_output=True, text=True, env=env, timeout=120)
check(r.returncode != 0 and "run cg omega without mpirun" in r.stderr,
      f"another command under mpirun: {r.stderr[:200]}")
finish()
