"""cg.Simulation: a scene held in memory, stepped from Python, its state as numpy arrays; the
same dynamics as `cg simulate` of the same scene."""
import numpy as np
import pytest

import cg

DPD2 = {"system": {"dim": 2, "lattice": [12, 12], "temperature": 1.0, "seed": 3},
        "model": {"kind": "dpd", "h": 2.0, "gamma": 4.5, "repulsion": 25.0, "fluctuations": True},
        "run": {"dt": 0.005, "steps": 40, "output_every": 40, "threads": 1}}


def test_file_scene_steps_and_reads_state(data):
    s = cg.Simulation(data("dpd.toml"))
    assert (len(s), s.dim, s.model, s.steps_done) == (1000, 3, "dpd", 0)
    r0 = s.positions()
    assert r0.shape == (1000, 3) and s.velocities().shape == (1000, 3)
    assert s.step(10) is s and s.steps_done == 10 and s.time == pytest.approx(10 * s.dt)
    assert not np.array_equal(r0, s.positions())
    t = s.thermo()
    assert abs(sum(t["momentum"])) < 1e-9 and 0.5 < t["kinetic_temperature"] < 1.5
    assert s.run["steps"] == 1000 and s.box == [10.0, 10.0, 10.0]


def test_dict_scene_matches_cg_simulate(scratch):
    """The dict's run in memory ends where the command line's run of the same scene ends."""
    s = cg.Simulation(DPD2)
    s.step(40)
    scene = scratch / "dpd2.toml"
    scene.write_text("".join(f"[{sec}]\n" + "".join(f"{k} = {cg._toml_value(v)}\n" for k, v in keys.items())
                             for sec, keys in DPD2.items()))
    cg.simulate(str(scene), o=str(scratch / "run"), quiet=True)
    last = cg.open(str(scratch / "run.h5md"))[-1]
    assert last.step == 40
    r = last.positions if last.ids is None else last.positions[np.argsort(last.ids)]
    assert r.shape[0] == len(s) and np.allclose(r[:, :2] % 24.0, s.positions() % 24.0, atol=1e-9)


def test_bad_scenes_raise_input_error(scratch):
    with pytest.raises(cg.InputError, match=r"the scene dict: \[system\] dim is 2 or 3"):
        cg.Simulation({"system": {"dim": 4}})
    with pytest.raises(cg.InputError, match="stability estimate"):
        cg.Simulation({**DPD2, "run": {"dt": 5.0}})
    with pytest.raises(cg.InputError, match="a finite number"):
        cg.Simulation({"system": {"temperature": float("nan")}})
    with pytest.raises(cg.InputError, match="steps"):
        cg.Simulation(DPD2).step(-1)
    assert cg.Simulation({**DPD2, "run": {"dt": 5.0}}, force=True).steps_done == 0


def test_scene_mistakes_name_the_dict_or_file(scratch):
    with pytest.raises(cg.InputError, match=r"\[run\] is 5; each section is a dict"):
        cg.Simulation({"run": 5})
    with pytest.raises(cg.InputError, match=r"the scene dict: \[model\] gamma has the wrong type"):
        cg.Simulation({**DPD2, "model": {**DPD2["model"], "gamma": "x"}})
    with pytest.raises(cg.FileError, match="no such file"):
        cg.Simulation("nope.toml")
    with pytest.raises(cg.InputError, match="a scene file's path, or a dict"):
        cg.Simulation(5)
    with pytest.raises(cg.InputError, match=r"stress = true"):
        cg.Simulation(DPD2).pressure_tensor()
