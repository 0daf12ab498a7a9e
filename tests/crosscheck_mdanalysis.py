"""Cross-checks cg's readers and its H5MD writer against MDAnalysis (Debian's, /usr/bin/python3).

For each bundled file: `cg convert FILE out.h5md` writes what cg read; h5py reads that back and
every frame's positions, velocities and box must match what MDAnalysis reads from FILE. Then
MDAnalysis itself must read cg's out.h5md. MDAnalysis's conventions are undone first: it shifts
LAMMPS coordinates by the box origin and converts nm to angstrom for GROMACS files.

usage: crosscheck_mdanalysis.py CG_BINARY DATA_DIR SCRATCH_DIR
"""
import json
import os
import subprocess
import sys
import warnings

warnings.simplefilter("ignore")
import h5py  # noqa: E402
import MDAnalysis as mda  # noqa: E402
from MDAnalysis.coordinates.H5MD import H5MDReader  # noqa: E402
import numpy as np  # noqa: E402

cg, data, scratch = sys.argv[1:4]
os.makedirs(scratch, exist_ok=True)


def d(name):
    return os.path.join(data, name)


def box_lengths_angles(m):
    a, b, c = (np.asarray(v, dtype=float) for v in m)
    la, lb, lc = (np.linalg.norm(v) for v in (a, b, c))

    def ang(u, v, lu, lv):
        return np.degrees(np.arccos(np.clip(np.dot(u, v) / (lu * lv), -1, 1)))

    return np.array([la, lb, lc, ang(b, c, lb, lc), ang(a, c, la, lc), ang(a, b, la, lb)])


# name, MDAnalysis universe, cg-to-MDAnalysis length factor, absolute position tolerance (in
# MDAnalysis units), whether velocities are compared, whether the file has units.
cases = [
    ("lj.dump", lambda: mda.Universe(d("lj.data"), d("lj.dump"), topology_format="DATA",
                                     format="LAMMPSDUMP", atom_style="id type x y z"), 1.0, 1e-5, True, False),
    ("lj-unwrapped.dump.gz", lambda: mda.Universe(d("lj.data"), d("lj-unwrapped.dump.gz"), topology_format="DATA",
                                                  format="LAMMPSDUMP", atom_style="id type x y z"),
     1.0, 1e-5, True, False),
    ("triclinic.dump", lambda: mda.Universe(d("triclinic.dump"), format="LAMMPSDUMP"), 1.0, 1e-5, True, False),
    ("lj.xtc", lambda: mda.Universe(d("lj.gro"), d("lj.xtc")), 10.0, 1e-5, False, True),
    ("lj.trr", lambda: mda.Universe(d("lj.gro"), d("lj.trr")), 10.0, 1e-5, True, True),
    ("lj.gro", lambda: mda.Universe(d("lj.gro")), 10.0, 1e-5, True, True),
    ("lj.h5md", lambda: mda.Universe(d("lj.gro"), d("lj.h5md"), convert_units=False), 1.0, 1e-5, True, False),
]

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402


for name, universe, factor, tol, with_v, has_units in cases:
    out = os.path.join(scratch, name.replace(".", "_") + ".h5md")
    subprocess.run([cg, "convert", d(name), out, "--timestep", "1", "-q"], check=True)
    info = json.loads(subprocess.run([cg, "info", "--json", d(name)], check=True, capture_output=True,
                                     text=True).stdout)
    origin = np.array(info["box"]["origin"]) if name.endswith((".dump", ".gz")) else np.zeros(3)
    u = universe()
    with h5py.File(out, "r") as f:
        g = f["particles/trajectory"]
        pos = g["position/value"][()]
        vel = g["velocity/value"][()] if "velocity" in g else None
        edges = g["box/edges/value"][()]
        check(pos.shape[0] == u.trajectory.n_frames, f"{name}: {pos.shape[0]} frames, MDAnalysis {u.trajectory.n_frames}")
        for k, ts in enumerate(u.trajectory):
            if k >= pos.shape[0]:
                break
            dp = np.abs((pos[k] - origin) * factor - ts.positions)
            check(dp.max() <= tol * factor * max(1.0, np.abs(ts.positions).max()),
                  f"{name} frame {k}: positions differ by up to {dp.max():.3g}")
            if with_v:
                dv = np.abs(vel[k] * factor - ts.velocities)
                check(dv.max() <= 1e-5 * factor * max(1.0, np.abs(ts.velocities).max()),
                      f"{name} frame {k}: velocities differ by up to {dv.max():.3g}")
            dims = box_lengths_angles(edges[k])
            dims[:3] *= factor
            check(np.allclose(dims, ts.dimensions, rtol=1e-5, atol=1e-4),
                  f"{name} frame {k}: box {dims} vs MDAnalysis {ts.dimensions}")
    # What cg writes, MDAnalysis reads.
    back = H5MDReader(out, convert_units=has_units)  # unitless files need convert_units=False
    check(back.n_frames == pos.shape[0], f"{name}: MDAnalysis reads {back.n_frames} frames of cg's H5MD")
    for k, ts in enumerate(back):
        unit = 10.0 if has_units else 1.0  # MDAnalysis converts cg's nm to angstrom
        check(np.allclose(ts.positions, pos[k] * unit, rtol=1e-6, atol=1e-5),
              f"{name} frame {k}: MDAnalysis reads other positions from cg's H5MD")
    print(f"{name}: {pos.shape[0]} frames compared")

# H5MD as other writers lay it out: fixed-interval step and time (scalars with an offset),
# float32 values, a fixed rectangular box, 2-D positions, another group name.
hand = os.path.join(scratch, "fixed-interval.h5md")
rng = np.random.default_rng(3)
xy = rng.uniform(0, 5, size=(7, 10, 2)).astype(np.float32)
with h5py.File(hand, "w") as f:
    f.create_group("h5md").attrs["version"] = [1, 1]
    g = f.create_group("particles/fluid")
    box = g.create_group("box")
    box.attrs["dimension"] = 2
    box.attrs["boundary"] = ["periodic", "periodic"]
    box.create_dataset("edges", data=np.array([5.0, 4.0]))
    pos = g.create_group("position")
    pos.create_dataset("value", data=xy)
    pos.create_dataset("step", data=100).attrs["offset"] = 1000
    pos.create_dataset("time", data=0.5).attrs["offset"] = 2.0
info = json.loads(subprocess.run([cg, "info", "--json", "--check", hand], check=True, capture_output=True,
                                 text=True).stdout)
check(info["frames"] == 7 and info["atoms"] == 10, f"fixed-interval H5MD: {info['frames']} frames, {info['atoms']} atoms")
check(info["step_first"] == 1000 and info["step_last"] == 1600, f"fixed-interval H5MD steps {info['step_first']}..{info['step_last']}")
check(info["time_first"] == 2.0 and info["time_last"] == 5.0, f"fixed-interval H5MD times {info['time_first']}..{info['time_last']}")
check(info["box"]["matrix"][0][0] == 5.0 and info["box"]["matrix"][1][1] == 4.0, "fixed-interval H5MD box")
out = os.path.join(scratch, "fixed-interval-copy.h5md")
subprocess.run([cg, "convert", hand, out, "--dimension", "2", "-q"], check=True, capture_output=True)
with h5py.File(out, "r") as f:
    back = f["particles/trajectory/position/value"][()]
    check(back.shape == (7, 10, 2) and np.array_equal(back, xy.astype(np.float64)),
          "2-D positions survive cg convert --dimension 2")

finish()
