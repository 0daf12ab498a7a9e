"""One default everywhere (issue 16): every estimator run from the command line with no options of
its own and from a scene whose section has no keys gives the same result on the same input, and
the Python functions' signatures carry the defaults of the descriptors that `cg options --json`
prints. A default written twice, and drifted, fails here.

usage: defaults_test.py CG_BINARY DATA_DIR SCRATCH_DIR   (the module on PYTHONPATH, if built)
"""
import json
import os
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import check, finish  # noqa: E402

binary, data, scratch = sys.argv[1:4]
data = os.path.abspath(data)
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)
well = os.path.join(data, "well.dump.gz")
variable = ["--timestep", "0.005", "--var", "position", "--components", "x"]


def cli(*args):
    p = subprocess.run([binary, *args, "--json", "-q"], capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"cg {' '.join(args)}: {p.stderr}")
    return json.loads(p.stdout)


def results(doc):
    return {r["kind"]: r for r in doc["results"]}


def scene(name, sections, file=well, components="x"):
    path = os.path.join(scratch, name + ".toml")
    with open(path, "w") as f:
        f.write(f'[input]\nfile = "{file}"\ntimestep = 0.005\n\n[variable]\nkind = "position"\n'
                f'components = "{components}"\n\n')
        f.write(sections)
    return results(cli("analyze", path))


def same(kind, a, b, what):
    ra, rb = a[kind], b[kind]
    check(ra["columns"].keys() == rb["columns"].keys() and
          all(ra["columns"][c] == rb["columns"][c] for c in ra["columns"]),
          f"{what}: the {kind} columns are the same ({len(next(iter(ra['columns'].values())))} rows)")


options = cli("options")
d = {name: {o["key"]: o["default"] for o in e["options"]} for name, e in options.items()}
unset = {(name, o["key"]) for name, e in options.items() for o in e["options"] if o["unset"]}
check(set(d) == {"input", "variable", "histogram", "canonical", "drift", "average", "kramers_moyal",
                 "propagator", "green_kubo", "kinetics", "modes"},
      f"cg options lists the input, the variable and every estimator: {sorted(d)}")
check(d["drift"]["bins"] == d["average"]["bins"] and d["kramers_moyal"]["lags"] == [1, 2, 3, 4],
      f"drift and average bin alike; km lags {d['kramers_moyal']['lags']}")

# The command line against a scene section with no keys, estimator by estimator.
omega = results(cli("omega", well, *variable, "--canonical"))
s = scene("histogram", "[histogram]\n[canonical]\n")
same("histogram", omega, s, "cg omega and [histogram]")
same("canonical", omega, s, "cg omega --canonical and [canonical]")
check(len(omega["histogram"]["columns"]["x"]) == d["histogram"]["bins"][0],
      f"histogram: {len(omega['histogram']['columns']['x'])} bins, the default {d['histogram']['bins']}")
drift = results(cli("drift", well, *variable))
same("drift", drift, scene("drift", "[drift]\n"), "cg drift and [drift]")
check(len(drift["drift"]["columns"]["x"]) == d["drift"]["bins"][0],
      f"drift: {len(drift['drift']['columns']['x'])} bins, the default {d['drift']['bins']}")
lj = os.path.join(data, "lj.dump")
average = results(cli("average", lj, "--var", "position", "--components", "z", "--of", "c_pe"))
same("conditional-average", average,
     scene("average", '[average]\nof = ["c_pe"]\n', file=lj, components="z"),
     "cg average and [average]")
km = results(cli("km", well, *variable, "--propagator", ",".join(map(str, d["propagator"]["lags"]))))
s = scene("km", "[kramers_moyal]\n[propagator]\n")
same("kramers-moyal", km, s, "cg km and [kramers_moyal]")
same("propagator", km, s, "cg km --propagator (the default lags) and [propagator]")
check(len(km["propagator"]["columns"]["x"]) + 1 == d["propagator"]["bins"][0],
      f"propagator: its own default bins ({d['propagator']['bins']}) when --bins is not given")
gk = results(cli("gk", well, *variable))
same("green-kubo", gk, scene("gk", "[green_kubo]\n"), "cg gk and [green_kubo]")

# The input and the variable: a scene's [input] and [variable] take the command line's options.
sel = results(cli("omega", well, *variable, "--time-begin", "2.5", "--stride", "3", "--bins", "7"))
path = os.path.join(scratch, "select.toml")
with open(path, "w") as f:
    f.write(f'[input]\nfile = "{well}"\ntimestep = 0.005\ntime_begin = 2.5\nstride = 3\n\n'
            '[variable]\nkind = "position"\ncomponents = "x"\n\n[histogram]\nbins = 7\n')
same("histogram", sel, results(cli("analyze", path)), "--time-begin/--stride and [input] time_begin/stride")
check(sel["histogram"]["scalars"]["samples"] < omega["histogram"]["scalars"]["samples"] / 3,
      f"time_begin and stride select frames: {sel['histogram']['scalars']['samples']} samples")

# A scene's wrong value is refused with the descriptor's words, naming the file and line.
bad = os.path.join(scratch, "bad.toml")
with open(bad, "w") as f:
    f.write(f'[input]\nfile = "{well}"\n\n[drift]\nbins = 0\n')
p = subprocess.run([binary, "analyze", bad], capture_output=True, text=True)
check(p.returncode == 1 and f"{bad}, line 5: [drift] bins 0: whole numbers of at least 1" in p.stderr,
      f"[drift] bins = 0: {p.stderr.strip()}")
p = subprocess.run([binary, "drift", well, "--bins", "0"], capture_output=True, text=True)
check(p.returncode == 1 and "--bins 0: whole numbers of at least 1" in p.stderr,
      f"--bins 0: {p.stderr.strip()}")

# Python: each function's signature shows the descriptor's defaults, under the command line's
# names (a prefixed or renamed flag keeps the descriptor's default).
try:
    import inspect
    import cg
except ImportError as e:
    print(f"note: the Python module is not importable here ({e}); its checks are skipped")
    cg = None
if cg is not None:
    flags = {  # command: [(descriptor, key, flag)], as the command line declares them
        "omega": [("histogram", k, None) for k in d["histogram"]] +
                 [("canonical", k, "lambda_" + k) for k in d["canonical"]
                  if k != "stream_above"],  # --stream-above is the histogram's
        "drift": [("drift", k, None) for k in d["drift"]],
        "average": [("average", k, None) for k in d["average"]],
        "km": [("kramers_moyal", k, None) for k in d["kramers_moyal"]] +
              [("propagator", "min_count", "propagator_min_count")],
        "gk": [("green_kubo", k, {"yeh_hummer_eta": "yeh_hummer", "invariants": "invariant"}.get(k))
               for k in d["green_kubo"]],
        "kinetics": [("kinetics", k, None) for k in d["kinetics"]],
        "modes": [("modes", k, None) for k in d["modes"]],
    }
    wrong = []
    for command, keys in flags.items():
        params = inspect.signature(getattr(cg, command)).parameters
        for est, key, keyword in keys:
            keyword = keyword or key
            want = None if (est, key) in unset else d[est][key]
            if keyword not in params:
                wrong.append(f"cg.{command} has no keyword {keyword}")
            elif params[keyword].default is not inspect.Parameter.empty and \
                    params[keyword].default != (False if want is False else want):
                wrong.append(f"cg.{command}({keyword}={params[keyword].default!r}), "
                             f"descriptor {est}.{key} = {want!r}")
    check(not wrong, "Python signatures carry the descriptors' defaults" +
          (": " + "; ".join(wrong) if wrong else ""))
    check("bins (default [20])" in cg.drift.__doc__ and "[--bins]" in cg.drift.__doc__,
          "cg.drift's docstring lists its options with their defaults")
    r = cg.drift(well, var="position", components="x", quiet=True)[0]
    check(r["drift_x"].tolist() == drift["drift"]["columns"]["drift_x"],
          "cg.drift with its defaults equals cg drift's")

finish()
