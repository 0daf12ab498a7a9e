"""Damaged files of every format the suite bundles (issue 13): each file cut at every frame
boundary and one or two bytes either side of it, at random offsets, and with random bytes and
bits flipped. Every run of `cg info --check` must end in exit 0 (read, a cut-off file with a
warning) or 1 (one 'cg: error:' line naming the file), never a signal, a hang or another code.

usage: damage_test.py CG_BINARY DATA_DIR SCRATCH_DIR [CASES_PER_FILE]
The suite runs the fast mode; scripts/fuzz.sh runs it with more cases.
"""
import gzip
import os
import random
import re
import shutil
import subprocess
import sys

cg, data, scratch = sys.argv[1:4]
per_file = int(sys.argv[4]) if len(sys.argv) > 4 else 16
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402

rng = random.Random(20261216)
files = ["lj.dump", "lj-atom.dump", "triclinic.dump", "lj-unwrapped.dump.gz", "lj.xtc", "lj.trr", "lj.gro",
         "lj.h5md", "lj.data", "lj.ndx", "lj-coords.xvg", "lj-pressure.ave", "lj-rdf.ave", "lj.tpr"]
# Frame starts, where the format shows them in its bytes.
markers = {".dump": b"ITEM: TIMESTEP", ".xtc": b"\x00\x00\x07\xcb", ".trr": b"\x00\x00\x07\xc9"}


def boundaries(name, raw):
    for ext, m in markers.items():
        if name.endswith(ext):
            return [i.start() for i in re.finditer(re.escape(m), raw)]
    return [raw.find(b"\n", k * len(raw) // 8) + 1 for k in range(1, 8)]


runs = 0
for name in files:
    raw = open(os.path.join(data, name), "rb").read()
    plain = gzip.decompress(raw) if name.endswith(".gz") else raw
    cases = []
    cuts = []
    for b in boundaries(name.removesuffix(".gz"), plain)[1:]:
        cuts += [b - 2, b - 1, b, b + 1, b + 2]
    rng.shuffle(cuts)
    cuts = cuts[:per_file] + [rng.randrange(1, len(plain)) for _ in range(per_file // 3)]
    for c in cuts:
        cases.append(("cut at %d" % c, plain[:max(c, 1)]))
    for k in range(per_file):
        b = bytearray(plain)
        for _ in range(rng.choice((1, 1, 3))):
            i = rng.randrange(len(b))
            if rng.random() < 0.5:
                b[i] ^= 1 << rng.randrange(8)
            else:
                b[i] = rng.randrange(256)
        cases.append(("flip %d" % k, bytes(b)))
    base = os.path.basename(name)
    for what, content in cases:
        path = os.path.join(scratch, base)
        with open(path, "wb") as f:
            f.write(gzip.compress(content) if name.endswith(".gz") else content)
        try:
            p = subprocess.run([cg, "info", "--check", path], capture_output=True, text=True, errors="replace",
                               timeout=60)
        except subprocess.TimeoutExpired:
            check(False, f"{name}, {what}: hung")
            continue
        runs += 1
        ok = p.returncode in (0, 1)
        if p.returncode == 1:
            lines = [l for l in p.stderr.splitlines() if l.startswith("cg: error: ")]
            ok = len(lines) == 1 and base in lines[0]
        check(ok, f"{name}, {what}: exit {p.returncode}: {p.stderr.strip()[-300:]}")
print(f"{runs} damaged files read")
finish()
