"""Results from Python: cg.plot of results, the progress callback, and the signatures and
docstrings made from the estimators' descriptors."""
import inspect
import json
import os
import subprocess

import pytest

import cg


def test_plot_of_results_writes_the_files(data, scratch):
    res = cg.omega(data("lj.dump"), var="position", components="z", bins=8, kT=0.722, quiet=True)
    files = cg.plot(res, prefix="out/lj")
    assert any(f.endswith("_omega.png") for f in files) and all(os.path.getsize(f) > 0 for f in files)
    with pytest.raises(cg.InputError, match="prefix"):
        cg.plot(res)


def test_plot_of_results_files_is_the_subcommand(data, scratch):
    cg.omega(data("lj.dump"), var="position", components="z", bins=8, o="md", quiet=True)
    cg.plot("md.h5", o="cmp", quiet=True)
    assert any(name.startswith("cmp") and name.endswith(".png") for name in os.listdir("."))


def test_progress_callback_sees_the_run_and_can_stop_it(data, scratch):
    calls = []
    cg.simulate(data("dpd.toml"), o="dpd", quiet=True, progress=lambda *a: calls.append(a))
    assert calls and calls[-1] == ("simulate", 1000, 1000)
    reads = []
    cg.omega(data("lj.dump"), var="position", quiet=True, progress=lambda *a: reads.append(a))
    size = os.path.getsize(data("lj.dump"))
    assert reads and reads[-1] == ("reading " + data("lj.dump"), size, size)
    assert all(d <= t for _, d, t in calls)

    def stop(what, done, total):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        cg.simulate(data("dpd.toml"), o="dpd2", quiet=True, progress=stop)


def test_signatures_carry_the_descriptor_defaults():
    options = {k: {o["key"]: o["default"] for o in v["options"]}
               for k, v in json.loads(subprocess.run([os.environ.get("CG", "cg"), "options", "--json"],
                                                     capture_output=True, text=True).stdout or "{}").items()} \
        if os.environ.get("CG") else None
    p = inspect.signature(cg.km).parameters
    assert p["lags"].default == [1, 2, 3, 4] and p["propagator"].default is None
    assert p["propagator_min_count"].default == 20 and p["progress"].default is None
    assert inspect.signature(cg.gk).parameters["yeh_hummer"].default is None
    if options:
        assert p["bins"].default == options["kramers_moyal"]["bins"]
    assert "lags (default [1, 2, 3, 4])" in cg.km.__doc__


def test_option_errors_have_the_command_line_words(data):
    with pytest.raises(cg.InputError, match=r"--bins 0: whole numbers of at least 1"):
        cg.drift(data("lj.dump"), bins=0)
    with pytest.raises(cg.InputError, match=r"--range 1:0: LO:HI per component"):
        cg.drift(data("lj.dump"), range="1:0")


def test_keyword_values_are_checked_before_the_command_line(data, scratch):
    """A value-taking option given True (o=True once wrote ./--quiet.drift.csv), a flag given a
    value, and an empty list are refused; numbers as intervals are written LO:HI."""
    with pytest.raises(cg.InputError, match=r"o=True: -o takes a value"):
        cg.drift(data("lj.dump"), o=True, quiet=True)
    with pytest.raises(cg.InputError, match=r"select=True: --select takes a value"):
        cg.drift(data("lj.dump"), select=True, min_count=5)
    with pytest.raises(cg.InputError, match=r"canonical=1: --canonical is a flag"):
        cg.omega(data("lj.dump"), canonical=1)
    with pytest.raises(cg.InputError, match=r"lags=\[\]: give at least one value"):
        cg.km(data("lj.dump"), lags=[])
    assert not any(name.startswith("--") for name in os.listdir("."))
    a = cg.drift(data("lj.dump"), var="position", components="z", range=(0, 6), bins=6, quiet=True)[0]
    b = cg.drift(data("lj.dump"), var="position", components="z", range="0:6", bins=6, quiet=True)[0]
    assert a["drift_z"].tolist() == b["drift_z"].tolist()
    with pytest.raises(cg.InputError, match="LO, HI pairs"):
        cg.drift(data("lj.dump"), range=(0, 1, 2))


def test_format_error_reads_as_its_message(scratch):
    bad = scratch / "bad.dump"
    bad.write_text("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n"
                   "ITEM: ATOMS id x y z\n1 0.5 zz 0.5\n")
    with pytest.raises(cg.FormatError) as e:
        cg.omega(str(bad), var="position")
    assert str(e.value).startswith(str(bad)) and "'zz'" in str(e.value) and e.value.line == 10


def test_omega_of_every_atom_streams_from_python(data):
    """cg.omega(stream_above=0) reads the series twice in chunks (issue 17): the numbers of the
    series held whole (the default for a small one)."""
    args = dict(var="position", components="z", bins=10, quiet=True)
    streamed = cg.omega(data("lj.dump"), stream_above=0, **args)[0]
    held = cg.omega(data("lj.dump"), **args)[0]
    assert streamed.to_dict()["info"]["memory"].startswith("streamed: read twice")
    assert "memory" not in held.to_dict()["info"]
    assert streamed["density"] == pytest.approx(held["density"], rel=1e-12)
    assert streamed["density_error"] == pytest.approx(held["density_error"], rel=1e-12)


def test_drift_and_average_stream_from_python(data):
    """cg.drift and cg.average take stream_above as cg omega does: read twice, the same numbers."""
    args = dict(components="z", bins=10, quiet=True)
    for call, extra, column in ((cg.drift, {}, "drift_z"), (cg.average, {"of": "c_pe"}, "c_pe")):
        streamed = call(data("lj.dump"), stream_above=0, **args, **extra)[0]
        held = call(data("lj.dump"), **args, **extra)[0]
        assert streamed.to_dict()["info"]["memory"].startswith("streamed: read twice")
        assert "memory" not in held.to_dict()["info"]
        assert streamed[column] == pytest.approx(held[column], rel=1e-12, abs=1e-15)
        assert streamed[column + "_error"] == pytest.approx(held[column + "_error"], rel=1e-12)


def test_kinetics_streams_from_python(data):
    """cg.kinetics takes stream_above too: every atom's x read twice, the same rho and rates."""
    args = dict(components="x", states=[-0.5, 0.5], quiet=True)
    streamed = cg.kinetics(data("well.dump.gz"), stream_above=0, **args)[0]
    held = cg.kinetics(data("well.dump.gz"), **args)[0]
    assert streamed.to_dict()["info"]["memory"].startswith("streamed: read twice")
    assert "memory" not in held.to_dict()["info"]
    assert streamed["rho"] == pytest.approx(held["rho"], rel=1e-12, abs=1e-15)
    for k in ("variance", "tau", "rate_AB", "rate_AB_error", "hop_rate", "hop_rate_error"):
        assert streamed.to_dict()["scalars"][k] == pytest.approx(held.to_dict()["scalars"][k],
                                                                 rel=1e-12, nan_ok=True)


def test_self_diffusion_streams_from_python_as_from_the_shell(data):
    """cg.gk runs the command line's own code: the self-diffusion preset streams (issue 17), with
    the numbers of the series held whole (in_memory), and with a selection by time too."""
    args = dict(preset="self-diffusion", timestep=0.005, max_lag=5, quiet=True)
    streamed = cg.gk(data("lj.dump"), time_begin=0.01, **args)[0]
    whole = cg.gk(data("lj.dump"), time_begin=0.01, in_memory=True, **args)[0]
    assert streamed.to_dict()["info"]["memory"].startswith("streamed")
    assert whole.to_dict()["info"]["memory"].startswith("held whole")
    assert streamed["D"] == pytest.approx(whole["D"], rel=1e-12, abs=1e-15)
