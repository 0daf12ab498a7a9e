"""Hops between the wells of a 1-D X (x < -0.5 and x > 0.5, a dead zone between them): the rate
per walker and unit time in an MD dump and in the trajectory of `cg sde`, the round trip's
kinetic check (docs/guide.md, cg model and cg sde).

usage: /usr/bin/python3 bench/hop_rate.py MD.dump[.gz] TIMESTEP SDE.h5md
"""
import gzip
import math
import sys

import h5py
import numpy as np


def read_dump(path, timestep):
    opener = gzip.open if path.endswith(".gz") else open
    frames, steps = [], []
    with opener(path, "rt") as f:
        lines = f.read().split("\n")
    i = 0
    while i < len(lines):
        if lines[i].startswith("ITEM: TIMESTEP"):
            steps.append(int(lines[i + 1]))
            n = int(lines[i + 3])
            cols = lines[i + 8].split()[2:]
            xi = cols.index("x") if "x" in cols else cols.index("xu")
            rows = sorted((r.split() for r in lines[i + 9:i + 9 + n]), key=lambda r: int(r[cols.index("id")]))
            frames.append([float(r[xi]) for r in rows])
            i += 9 + n
        else:
            i += 1
    return np.array(frames), (steps[1] - steps[0]) * timestep


def read_h5md(path):
    with h5py.File(path) as f:
        pos = f["particles/trajectory/position"]
        t = pos["time"][:]
        return pos["value"][:, :, 0], t[1] - t[0]


def rate(x, dt):
    hops = 0
    for w in range(x.shape[1]):
        state = 0
        for v in x[:, w]:
            c = -1 if v < -0.5 else (1 if v > 0.5 else 0)
            if c and state and c != state:
                hops += 1
            if c:
                state = c
    total = x.shape[0] * dt * x.shape[1]
    return hops / total, math.sqrt(hops) / total, hops


md, timestep, sde = sys.argv[1], float(sys.argv[2]), sys.argv[3]
for name, (x, dt) in (("MD", read_dump(md, timestep)), ("SDE", read_h5md(sde))):
    k, e, h = rate(x, dt)
    print(f"{name}: {x.shape[1]} walkers x {x.shape[0]} frames every {dt:.4g}: {k:.4g} +- {e:.2g} hops per walker "
          f"and unit time ({h} hops)")
