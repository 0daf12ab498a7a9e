"""The main job end to end: the data-small scene with --plot in the suite, and every plot type
rendered from real results and checked: a valid PNG of the expected size, a well-formed SVG
with the expected number of plotted series, the gnuplot script kept; cg plot redraws them from
the HDF5 file; the report names every value, flag and warning.

usage: plot_test.py CG_BINARY DATA_DIR SCRATCH_DIR
"""
import os
import re
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402

cg, data, scratch = sys.argv[1:4]
os.makedirs(scratch, exist_ok=True)


def run(*args, expect=0):
    p = subprocess.run([cg, *args], capture_output=True, text=True, cwd=scratch)
    check(p.returncode == expect, f"cg {' '.join(args)} exited {p.returncode}: {p.stderr.strip()[:400]}")
    return p


def png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    check(head[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: PNG signature")
    return struct.unpack(">II", head[16:24])


def svg_series(path):
    ET.parse(path)  # well-formed
    return len(set(re.findall(r'<g id="(gnuplot_plot_[^"]+)"', open(path).read())))


def check_plot(prefix, name, series, size):
    png, svg, gp = (f"{prefix}.{name}.{ext}" for ext in ("png", "svg", "gp"))
    for path in (png, svg, gp):
        check(os.path.exists(path), f"{path} written")
    if not all(os.path.exists(p) for p in (png, svg)):
        return
    check(png_size(png) == size, f"{png}: size {png_size(png)}, expected {size}")
    check(os.path.getsize(png) > 10000, f"{png} has content")
    n = svg_series(svg)
    check(n == series, f"{svg}: {n} plotted series, expected {series}")


# The README's first command, as a user runs it (output relative to the working directory).
p = run("analyze", os.path.join(data, "well.toml"), "--plot")
prefix = os.path.join(scratch, "out", "well")
report = open(prefix + ".report.txt").read() if os.path.exists(prefix + ".report.txt") else ""
check(report != "" and report in p.stdout, "the report is written and printed")
for text in ("zero_drift_check: passed", "D_flag: plateau-problem", "D_plateau = ", "WARNING: ",
             "canonical", "files:", "well.0_omega.png"):
    check(text in report, f"report mentions {text!r}")
# Plateau diagnosis: band, running integral, statistical, spectral, two-rate model and
# short-time lines; C linear (+ zero line); |C| on a log axis with the start the short-time
# estimate read.
check_plot(prefix, "5_green-kubo", 10, (1000, 800))
# Omega: histogram band + line, canonical band + line; F(x) band + line.
check_plot(prefix, "0_omega", 6, (1000, 800))
check_plot(prefix, "2_drift", 2, (1000, 700))
check_plot(prefix, "3_kramers-moyal", 4, (1000, 700))
# D2 against the lag for six bins: error bars and the dashed extrapolation each.
check_plot(prefix, "3_kramers-moyal-lags", 12, (1000, 700))
check_plot(prefix, "4_propagator", 2, (1000, 700))  # D on the boundaries with its band
check_plot(prefix, "6_green-kubo-conditional", 4, (1000, 700))  # plateau and headline
check_plot(prefix, "7_green-kubo-conditional-running", 8, (1000, 700))

# cg plot redraws the same plots from the HDF5 file alone.
p = run("plot", prefix + ".h5", "-o", os.path.join(scratch, "again"))
again = os.path.join(scratch, "again")
check_plot(again, "5_green-kubo", 10, (1000, 800))
check_plot(again, "0_omega", 6, (1000, 800))
run("plot", prefix + ".h5", "-o", os.path.join(scratch, "svgonly"), "--format", "svg")
check(os.path.exists(os.path.join(scratch, "svgonly.0_omega.svg")) and
      not os.path.exists(os.path.join(scratch, "svgonly.0_omega.png")), "--format svg draws only SVG")

# A 2-D variable: maps of the density and its error.
p = run("omega", os.path.join(data, "lj.dump"), "--var", "position", "--components", "xy", "--bins", "6",
        "-o", os.path.join(scratch, "map"), "--plot", "-q")
check_plot(os.path.join(scratch, "map"), "0_histogram-map", 2, (1000, 450))
# A tensor: one diagnosis per diagonal element.
p = run("gk", os.path.join(data, "lj-pressure.ave"), "--column", "c_press[4]", "--column", "c_press[5]",
        "--flux", "--timestep", "0.005", "--max-lag", "20", "-o", os.path.join(scratch, "tensor"), "--plot", "-q")
names = sorted(f for f in os.listdir(scratch) if f.startswith("tensor.0_green-kubo") and f.endswith(".svg"))
check(len(names) == 2, f"one diagnosis per diagonal element: {names}")

# --plot without -o, and cg plot on a file that is not a results file, are clear errors.
p = run("omega", os.path.join(data, "lj-pressure.ave"), "--column", "c_press[4]", "--plot", expect=1)
check("--plot needs -o" in p.stderr, f"--plot without -o: {p.stderr.strip()}")
p = run("plot", os.path.join(data, "lj.h5md"), expect=1)
check("not a cg results file" in p.stderr, f"cg plot on H5MD: {p.stderr.strip()}")
finish()
