"""The dig task end to end: seed reproduction, feedforward to millimetres, soil, outputs."""

import json

import numpy as np
import pytest

import digtwin
from digtwin.control import FeedforwardController
from digtwin.plant.soil import Soil, mckyes_factors
from digtwin.tasks import default_dig_task, run_dig


@pytest.fixture(scope="module")
def task(rig):
    return default_dig_task(rig)


def test_seed_reproduction_thesis_planner_p_control(rig, task):
    """Seed chapter 6, numeric model with P control: 36 mm horizontal, 10 mm tilt;
    each within a factor of two."""
    r = run_dig(rig, task, planner="thesis", controller="p", formulation="thesis")
    tr = r.summary["tracking"]
    assert 18 <= tr["horizontal"]["max_error_mm"] <= 72
    assert 5 <= tr["tilt"]["max_error_mm"] <= 20
    assert r.summary["active_constraint"]["limit"] == "velocity"       # seed: the horizontal valve
    assert r.summary["active_constraint"]["piston"] == "horizontal"


@pytest.mark.parametrize("planner, bound", [("thesis", 2.0), ("optimal", 3.0)])
def test_feedforward_tracks_to_millimetres(rig, task, planner, bound):
    r = run_dig(rig, task, planner=planner, controller="feedforward")
    tr = r.summary["tracking"]
    assert tr["horizontal"]["max_error_mm"] <= bound
    assert tr["tilt"]["max_error_mm"] <= bound


def test_optimal_cycle_is_40_percent_shorter(rig, task):
    th = run_dig(rig, task, planner="thesis").summary["cycle_time_s"]
    op = run_dig(rig, task, planner="optimal").summary["cycle_time_s"]
    assert op <= 0.6 * th


def test_feedforward_with_a_mismatched_model(rig, task):
    """The plant differs from the controller's model by the seed's measured flow-gain
    errors (5.7 %, 12.4 %), its identified bulk modulus, more friction and a load."""
    plant = digtwin.load_rig(overrides={"horizontal.valve.nominal_flow": f"{3.8 * 1.057} l/min",
                                        "tilt.valve.nominal_flow": f"{19 * 0.876} l/min", "supply.bulk_modulus": "0.95 GPa",
                                        "horizontal.friction.coulomb": 60, "tilt.friction.viscous": 1200,
                                        "masses.load_mass": 3})
    traj = digtwin.plan(rig, task)
    r = digtwin.simulate(plant, traj, FeedforwardController(model=rig))
    s = r.summary()
    assert s["horizontal"]["max_error_mm"] < 5 and s["tilt"]["max_error_mm"] < 5


def test_mckyes_factors_against_hand_values():
    """Vertical blade (rho = 90 deg), smooth (delta = 0): the passive Rankine case,
    N_gamma = tan(45 + phi/2)^2 / 2 ... with the failure plane at 45 - phi/2."""
    phi = np.radians(30.0)
    ng, nc, beta = mckyes_factors(np.radians(89.999), phi, 1e-6, cohesion_weight=0.0)
    assert np.degrees(beta) == pytest.approx(45 - 15, abs=0.5)
    assert ng == pytest.approx(0.5 * np.tan(np.radians(45 + 15)) ** 2, rel=1e-3)


def test_soil_interaction(rig, task):
    soil = Soil.default()
    r = run_dig(rig, task, soil=soil)
    sim = r.simulation
    below = sim.y_L < soil.ground
    force = np.hypot(sim.soil_fx, sim.soil_fy)
    assert np.all(force[~below] == 0.0)              # no soil force above ground
    assert force[below].max() > 10.0
    dm = np.diff(sim.load_mass)
    grows = dm > 1e-9
    assert np.all(below[1:][grows] | below[:-1][grows])   # load grows only while below ground
    assert 0.2 < sim.load_mass[-1] <= soil.capacity
    assert r.summary["bucket_fill_kg"] == pytest.approx(sim.load_mass[-1])
    # the dig still completes and the error stays bounded
    tr = r.summary["tracking"]
    assert tr["horizontal"]["max_error_mm"] < 3 and tr["tilt"]["max_error_mm"] < 3
    # the compiled soil force agrees with the NumPy reference
    s = soil.ground - sim.y_L
    d = np.where(s <= 0, 0.0, np.where(s < soil.depth_smoothing, s ** 2 / (2 * soil.depth_smoothing),
                                       s - 0.5 * soil.depth_smoothing))
    vx = np.gradient(sim.x_L, sim.t)
    fx, fy = soil.force(d, vx)
    np.testing.assert_allclose(sim.soil_fx, fx, atol=0.5, rtol=0.02)


def test_soil_load_moves_the_mechanics_like_statics(rig):
    """A load grown in the bucket is held like a static load of the same mass."""
    from digtwin.reference import Reference
    xp, xm = digtwin.start_pose(rig)
    heavy = digtwin.load_rig(overrides={"masses.load_mass": 2.0})
    ref = Reference.step(heavy, xp0=xp, xm0=xm, duration=2.0)
    r = digtwin.simulate(heavy, ref)
    ft = digtwin.static_forces(heavy, xp, xm)[1]
    assert (r.p1_t[-1] - r.p2_t[-1]) * rig.tilt.cylinder.area == pytest.approx(ft, rel=0.01)


def test_dig_cli_outputs_agree(tmp_path, capsys):
    from digtwin.cli import main
    from digtwin.io import read_csv_columns
    assert main(["dig", "--out", str(tmp_path), "--soil", "fee", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    s = json.loads((tmp_path / "summary.json").read_text())
    cols = read_csv_columns(tmp_path / "simulation.csv")
    assert np.max(np.abs(cols["error_p"])) * 1e3 == pytest.approx(s["tracking"]["horizontal"]["max_error_mm"], rel=1e-6)
    assert np.max(np.abs(cols["error_m"])) * 1e3 == pytest.approx(s["tracking"]["tilt"]["max_error_mm"], rel=1e-6)
    assert s["cycle_time_s"] == pytest.approx(out["cycle_time_s"])
    html = (tmp_path / "report.html").read_text()
    for fig in ("path", "pistons", "profiles", "soil"):
        assert (tmp_path / f"{fig}.png").exists()
    assert html.count("data:image/png;base64,") == 4
    assert "36 mm" in html and "this run" in html
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("argv, words", [
    (["dig", "--task", "/nonexistent.toml"], ["does not exist"]),
    (["dig", "--set", "tilt.valv.nominal_flow=3"], ["did you mean"]),
    (["dig", "--set", "supply.pressure=lots"], ["not a number"]),
])
def test_dig_bad_input_writes_nothing(tmp_path, capsys, argv, words):
    from digtwin.cli import main
    out = tmp_path / "run"
    assert main(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    for w in words:
        assert w in err
    assert not out.exists()


def test_task_file_soil(rig, tmp_path):
    from digtwin.errors import ParameterError
    task = default_dig_task(rig)
    assert task.soil is not None and task.soil.cohesion == pytest.approx(5000.0)
    assert task.soil.friction_angle == pytest.approx(np.radians(30.0))
    f = tmp_path / "t.toml"
    f.write_text('[soil]\nground = -0.1\ncohesoin = 3\n[[setpoints]]\nx = 0.75\ny = 0\nkind = "static"\n'
                 '[[setpoints]]\nx = 0.9\ny = -0.1\nkind = "static"\n')
    with pytest.raises(ParameterError, match="cohesion"):
        digtwin.load_task(f, rig)
    f.write_text('[soil]\nground = -0.1\nfriction_angle = 75\n[[setpoints]]\nx = 0.75\ny = 0\nkind = "static"\n'
                 '[[setpoints]]\nx = 0.9\ny = -0.1\nkind = "static"\n')
    with pytest.raises(ParameterError, match="friction_angle"):
        digtwin.load_task(f, rig)
