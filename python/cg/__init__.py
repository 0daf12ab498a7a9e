"""cg from Python: trajectories as numpy arrays, and every cg subcommand as a function.

    import cg
    traj = cg.open("data-small/lj.dump", timestep=0.005)
    len(traj), traj[0].positions.shape            # (51, (256, 3)): numpy views, no copy
    for frame in traj[10:20:2]: ...

    res = cg.omega("data-small/lj.dump", var="position", components="z", bins=8)
    res[0]["density"], res[0].scalars["tau_int_frames"], res[0].flags

A keyword argument is the command line's option of the same name (`max_lag=200` is
`--max-lag=200`; `True` gives a flag; a list repeats the option: `bins=[24, 20]`), with the same
default, check and error message, raised as cg.InputError. `cg.help("omega")` prints the options.
Warnings come as Python warnings of category cg.Warning; a malformed file raises cg.FormatError
with its place (`.file`, `.frame`, `.line`, `.byte`).
"""
import inspect
import json
import math
import os
import operator
import warnings

from . import _cg

__version__ = _cg.__version__
Error = _cg.Error
InputError = _cg.InputError
FileError = _cg.FileError
FormatError = _cg.FormatError
Warning = _cg.Warning  # noqa: A001
formats = _cg.formats

# Where a format error happened: its file, frame (0-based), line and byte, None where unknown.
for _i, _name in enumerate(("file", "frame", "line", "byte"), start=1):
    setattr(FormatError, _name, property(lambda self, i=_i: self.args[i] if len(self.args) > i else None))
del _i, _name
# The message alone (args also carry the place).
for _cls in (Error, InputError, FileError, FormatError):
    _cls.__str__ = lambda self: str(self.args[0]) if self.args else ""
del _cls


class Trajectory:
    """A trajectory file, read by cg's reader for its format (guessed from the content and the
    name unless `format` is given). `len()` counts the complete frames (a scan of the file the
    first time); `traj[i]` and `traj[a:b:c]` seek; iteration reads in order. Each frame's arrays
    are numpy views of that frame's storage: a new frame does not overwrite an earlier one."""

    def __init__(self, path, format=None, timestep=None, particles=None, warn=None):
        if timestep is not None and not (isinstance(timestep, (int, float)) and not isinstance(timestep, bool)
                                         and math.isfinite(timestep) and timestep > 0):
            raise InputError(f"timestep {timestep!r}: a finite number above 0 (the MD step)")
        if warn is None:
            warn = lambda message: warnings.warn(message, Warning, 3)  # noqa: E731
        self._reader = _cg.open_reader(str(path), format or "", timestep, particles or "", warn)
        self.path = str(path)

    @property
    def format(self):
        return self._reader.format

    def __len__(self):
        return self._reader.frame_count()

    def _frame(self, index):
        n = len(self)
        i = index + n if index < 0 else index
        if not 0 <= i < n:
            raise IndexError(f"frame {index} of a trajectory of {n} frames")
        index = i
        self._reader.seek(index)
        return self._reader.read()

    def __getitem__(self, index):
        if isinstance(index, slice):
            return FrameRange(self, range(len(self))[index])
        if isinstance(index, bool):
            raise TypeError("a frame index is an integer, not a bool")
        return self._frame(operator.index(index))

    def __iter__(self):
        # In batches, which the readers decode on several threads where the format allows. (No
        # seek at the start: a file cut within its first frame has no frame 0 to seek to, and
        # reading says so with a warning.)
        if self._reader.position() != 0:
            self._reader.seek(0)
        while True:
            batch = self._reader.read_batch(32)
            if not batch:
                return
            yield from batch

    def __repr__(self):
        return f"cg.Trajectory({self.path!r}, format={self.format!r})"


class FrameRange:
    """Frames of a trajectory at a range of indices, read when visited."""

    def __init__(self, trajectory, indices):
        self._t, self._i = trajectory, indices

    def __len__(self):
        return len(self._i)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return FrameRange(self._t, self._i[k])
        return self._t._frame(self._i[k])

    def __iter__(self):
        for i in self._i:
            yield self._t._frame(i)


def open(path, format=None, timestep=None, particles=None, warn=None):  # noqa: A001
    """Opens a trajectory (LAMMPS dump, xtc, trr, gro, H5MD, ...): a cg.Trajectory.
    `timestep`: the MD step, for times from steps; `particles`: the H5MD particles group;
    `warn`: a function that receives the reader's warnings (a cut-off last frame, ...); by
    default they are Python warnings of category cg.Warning."""
    return Trajectory(path, format, timestep, particles, warn)


class Result:
    """One result of a subcommand: `kind`, `variable`, `columns` (name -> numpy array; also
    `result[name]`), `labels` (per-row text, such as `flags`), `scalars`, `info` and
    `warnings`."""

    def __init__(self, d):
        self.kind = d["kind"]
        self.variable = d["variable"]
        self.columns = d["columns"]
        self.labels = d["labels"]
        self.scalars = d["scalars"]
        self.info = d["info"]
        self.warnings = list(d["warnings"])

    @property
    def flags(self):
        return self.labels.get("flag")

    def __getitem__(self, name):
        if name in self.columns:
            return self.columns[name]
        if name in self.labels:
            return self.labels[name]
        if name in self.scalars:
            return self.scalars[name]
        raise KeyError(f"{self.kind} result has no column, label or scalar {name!r}")

    def to_dict(self):
        """The result as plain Python: columns as lists, as `cg ... --json` prints it."""
        return {"kind": self.kind, "variable": self.variable,
                "columns": {k: v.tolist() for k, v in self.columns.items()},
                "labels": dict(self.labels), "scalars": dict(self.scalars), "info": dict(self.info),
                "warnings": list(self.warnings)}

    def __contains__(self, name):
        return name in self.columns or name in self.labels or name in self.scalars

    def __repr__(self):
        return f"<cg.Result {self.kind} of {self.variable}: {len(self.columns)} columns>"


_tables = {}


def _option_table(subcommand):
    """keyword -> (flag, is a flag, estimator option type) of a subcommand's options."""
    if subcommand not in _tables:
        try:
            rows = _cg.options(subcommand)
        except Error:
            rows = []  # an unknown subcommand: cg.run says so
        _tables[subcommand] = {kw: (flag, is_flag, typ) for kw, flag, _, _, is_flag, _, typ in rows}
        _tables[subcommand]["o"] = ("-o", False, "")
    return _tables[subcommand]


def _interval_texts(key, value, typ):
    # range=(0, 1), range=[(0, 1), (-2, 2)], window=(0.1, 0.5): numbers as LO:HI texts.
    nums = lambda v: all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)  # noqa: E731
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, (list, tuple)) for v in value):
        pairs = list(value)
    elif isinstance(value, (list, tuple)) and nums(value):
        if len(value) % 2 or (typ == "interval" and len(value) != 2):
            raise InputError(f"{key}={value!r}: LO, HI pairs (e.g. {key}=(0, 1) or '0:1')")
        pairs = [value[i:i + 2] for i in range(0, len(value), 2)]
    else:
        return value
    if not all(len(p) == 2 and nums(p) for p in pairs):
        raise InputError(f"{key}={value!r}: LO, HI pairs (e.g. {key}=(0, 1) or '0:1')")
    return [f"{float(lo)!r}:{float(hi)!r}" for lo, hi in pairs]


def _arguments(options, table=None):
    table = table or {}
    args = []
    for key, value in options.items():
        flag, is_flag, typ = table.get(key, ("-o" if key == "o" else "--" + key.replace("_", "-"), None, ""))
        if value is None:
            continue
        if is_flag is False and isinstance(value, bool):
            raise InputError(f"{key}={value!r}: {flag} takes a value, not True or False")
        if is_flag and not isinstance(value, bool):
            raise InputError(f"{key}={value!r}: {flag} is a flag: True or False")
        if value is False:
            continue
        if typ in ("interval", "intervals"):
            value = _interval_texts(key, value, typ)
        if isinstance(value, (list, tuple)) and not value:
            raise InputError(f"{key}={value!r}: give at least one value, or leave it out for the default")
        values = value if isinstance(value, (list, tuple)) else [value]
        if value is True:
            args.append(flag)
        elif flag == "-o":
            for v in values:
                args += [flag, str(v)]
        else:
            # --key=value, so that a value that starts with "-" (a range -2:2) stays a value
            args += [f"{flag}={v}" for v in values]
    return args


def run(subcommand, *inputs, _stacklevel=3, progress=None, **options):
    """Runs `cg SUBCOMMAND INPUTS... --OPTION=VALUE...` in this process and returns the list of
    results it reported (empty for subcommands that report none, whose output goes to the
    terminal; with json=True those return the JSON document they print, as a dict: cg.sde's
    summary with refused_steps and exit times, cg.info's description). Errors raise cg.InputError with the command line's message; warnings, the
    command's and its results', are Python warnings of category cg.Warning (quiet=True: none).
    `progress(what, done, total)`, if given, is called up to four times a second while the input
    is read ("reading FILE": bytes done of the file's, or frames and 0 when its size is not
    known) or a simulation runs ("simulate": steps); an exception it raises stops the run."""
    args = _arguments(options, _option_table(subcommand))
    code, results, text = _cg.run([subcommand, *map(str, inputs), *args], progress)
    if code != 0:
        raise Error(f"cg {subcommand} exited with status {code}")
    if not results and options.get("json") and text.strip():
        return json.loads(text)  # the document of a subcommand that prints (sde, simulate, info)
    if text:
        print(text, end="")
    out = [Result(r) for r in results]
    # A result's warnings (the lines the command line prints with its table) as Python warnings.
    if not options.get("quiet"):
        for r in out:
            for w in r.warnings:
                warnings.warn(f"{r.kind}: {w}", Warning, _stacklevel)
    return out


def help(subcommand):  # noqa: A001
    """The options of a subcommand, as `cg SUBCOMMAND --help` prints them."""
    return _cg.help(subcommand)


def _subcommand(name, summary):
    """The function of `cg NAME`: its signature and docstring from the subcommand's options (an
    estimator's with the default of its descriptor, the one the command line and scenes use)."""
    params, lines = [inspect.Parameter("inputs", inspect.Parameter.VAR_POSITIONAL)], []
    for keyword, flag, text, default_json, is_flag, required, _ in _cg.options(name):
        if keyword == "output":
            keyword = "o"
        if keyword in ("json", "quiet", "plot", "all_rows", "o"):
            default = False if is_flag else None
        elif is_flag:
            default = False
        elif default_json:
            default = json.loads(default_json)  # null where the default means "not given"
        else:
            default = None
        if keyword.isidentifier() and all(p.name != keyword for p in params):
            params.append(inspect.Parameter(keyword, inspect.Parameter.KEYWORD_ONLY,
                                            default=inspect.Parameter.empty if required else default))
        shown = "" if default in (None, False) else f" (default {default!r})"
        lines.append(f"    {keyword}{shown}: {text} [{flag}]")

    params.append(inspect.Parameter("progress", inspect.Parameter.KEYWORD_ONLY, default=None))
    lines.append("    progress: a function progress(what, done, total) called as the run goes (cg.run)")

    def call(*inputs, **options):
        return run(name, *inputs, _stacklevel=4, **options)

    call.__name__ = name
    call.__qualname__ = name
    call.__signature__ = inspect.Signature(params)
    call.__doc__ = (f"{summary}.\n\nRuns `cg {name}`: the positional arguments are its inputs, "
                    f"each keyword its option of the same name (cg.help({name!r}) prints them).\n\n"
                    "Keyword arguments:\n" + "\n".join(lines) + "\n")
    return call


# One function per subcommand, from the command line's own list.
for _name, _summary, _reports in _cg.commands():
    globals()[_name] = _subcommand(_name, _summary)
del _name, _summary, _reports

_plot_files = plot  # noqa: F821  (cg plot FILES...: the subcommand)


def plot(*results, prefix=None, **options):  # noqa: F811
    """Draws results as `cg ... --plot` does (gnuplot: PNG and SVG with their scripts) and returns
    the files written. `results`: cg.Result objects, or lists of them as the subcommands return
    them, drawn to PREFIX.N_KIND.png (`prefix` required); or, as `cg plot`, results files
    (PREFIX.h5 of several runs, compared), with that subcommand's keywords."""
    flat = []
    for r in results:
        flat.extend(r if isinstance(r, (list, tuple)) else [r])
    if flat and all(isinstance(r, Result) for r in flat):
        if not prefix:
            raise InputError("cg.plot of results needs prefix='out/name' (where the files go)")
        if options:
            raise InputError(f"cg.plot of results takes only prefix=, not {sorted(options)}")
        return list(_cg.plot_results([r.to_dict() for r in flat], str(prefix)))
    if any(isinstance(r, Result) for r in flat):
        raise InputError("cg.plot takes results or results files, not both")
    if prefix is not None:
        options["o"] = prefix
    return _plot_files(*flat, **options)


def _toml_value(v, section="", key=""):
    where = f"the scene dict: [{section}] {key}" if key else "the scene dict"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            raise InputError(f"{where} = {v!r}: a finite number")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x, section, key) for x in v) + "]"
    raise InputError(f"{where} = {v!r}: a number, text, true/false or a list of them")


def _dict_message(message, path):
    # "PATH, line N: ..." of the file a dict scene was written to, as "the scene dict: ...".
    import re
    return re.sub(re.escape(path) + r"(, line \d+)?", "the scene dict", message)


class Simulation:
    """A scene of `cg simulate` (a TOML file, or a dict {section: {key: value}} of the same
    sections) held in memory: `step(n)` advances it, and its state reads as numpy arrays. Nothing
    is written (cg.simulate(path) runs a scene to its files). As on the command line, a dt above
    the stability estimate is refused unless force=True; `threads` overrides [run] threads."""

    def __init__(self, scene, force=False, threads=None):
        import tempfile
        if isinstance(scene, dict):
            for section, keys in scene.items():
                if not isinstance(keys, dict):
                    raise InputError(f"the scene dict: [{section}] is {keys!r}; each section is a "
                                     f"dict of keys, e.g. {{'run': {{'dt': 0.005}}}}")
            # Written next to where Python runs, so that relative paths (a table) mean the same.
            text = "".join(f"[{section}]\n" + "".join(f"{k} = {_toml_value(v, section, k)}\n"
                                                      for k, v in keys.items())
                           for section, keys in scene.items())
            fd, path = tempfile.mkstemp(suffix=".toml", prefix=".cg-scene-", dir=os.getcwd())
            try:
                with os.fdopen(fd, "w") as f:
                    f.write(text)
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    self._sim, self.run = _cg.load_simulation(path, force, threads or 0)
            except Error as e:  # name the dict, not the file it was written to (nor its lines)
                raise type(e)(_dict_message(str(e.args[0]), path)) from None
            finally:
                os.unlink(path)
            for w in caught:
                warnings.warn(_dict_message(str(w.message), path), w.category, 2)
            self.scene = dict(scene)
        elif isinstance(scene, (str, os.PathLike)):
            if not os.path.isfile(scene):
                raise FileError(f"{scene}: cannot open: no such file")
            self._sim, self.run = _cg.load_simulation(str(scene), force, threads or 0)
            self.scene = str(scene)
        else:
            raise InputError(f"cg.Simulation({scene!r}): a scene file's path, or a dict of its sections")

    def step(self, steps=1):
        """Advances `steps` time steps (the GIL released meanwhile); returns self."""
        if isinstance(steps, bool) or operator.index(steps) < 0:
            raise InputError(f"steps {steps!r}: a whole number of at least 0")
        self._sim.step(operator.index(steps))
        return self

    @property
    def steps_done(self):
        return self._sim.steps_done

    @property
    def time(self):
        return self._sim.steps_done * self._sim.dt

    def __len__(self):
        return self._sim.size

    def __getattr__(self, name):
        # dim, dt, model, box, threads; positions(), velocities(), energies(), densities(),
        # temperatures(), pressure_tensor(), thermo()
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._sim, name)

    def __repr__(self):
        return (f"<cg.Simulation {self._sim.model} {self._sim.dim}-D, {self._sim.size} particles, "
                f"step {self._sim.steps_done}>")
