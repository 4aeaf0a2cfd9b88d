"""Every object a run is made of pickles, so a run can go to another process or machine,
and gives there what it gives here."""

import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import digtwin
from digtwin.control import (AdaptiveFeedforwardController, FeedforwardController, PController,
                             PressureFeedbackController)
from digtwin.tasks import default_dig_task


@pytest.fixture(scope="module")
def run():
    rig = digtwin.load_rig(overrides={"supply.pressure": "65 bar", "masses.load_mass": 1.5})
    task = default_dig_task(rig)
    traj = digtwin.plan(rig, task)
    return rig, task, traj


def test_round_trips(run):
    rig, task, traj = run
    r2 = pickle.loads(pickle.dumps(rig))
    assert r2 == rig and dict(r2.sources) == dict(rig.sources) and hash(r2) == hash(rig)
    with pytest.raises(Exception):
        r2.sources["supply.pressure"] = "x"                  # still read-only
    t2 = pickle.loads(pickle.dumps(task))
    assert t2.setpoints == task.setpoints and np.array_equal(t2.pistons, task.pistons)
    tr2 = pickle.loads(pickle.dumps(traj))
    ts = np.linspace(0, traj.duration, 101)
    assert np.array_equal(tr2.at_time(ts, 3), traj.at_time(ts, 3))
    for ctl in (PController(), FeedforwardController(), PressureFeedbackController(), AdaptiveFeedforwardController()):
        c2 = pickle.loads(pickle.dumps(ctl))
        assert np.array_equal(c2.parameters(rig), ctl.parameters(rig))
    res = digtwin.simulate(rig, traj, FeedforwardController())
    res2 = pickle.loads(pickle.dumps(res))
    assert res2.summary() == res.summary() and np.array_equal(res2.states, res.states)


def _simulate(args):
    rig, traj, ctl = args
    return digtwin.simulate(rig, traj, ctl)


def test_a_run_in_another_process_is_the_same_run(run):
    rig, _, traj = run
    here = digtwin.simulate(rig, traj, FeedforwardController())
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("fork")) as ex:
        there = ex.submit(_simulate, (rig, traj, FeedforwardController())).result()
    assert np.array_equal(there.states, here.states), "bit for bit"


@pytest.mark.filterwarnings("ignore:the reference asks:digtwin.errors.PhysicsWarning")  # a sampled rig's weaker valve
def test_the_batch_kernel_gives_each_run_as_simulate_does(run):
    """simulate_batch (parallel over runs, summaries only) against simulate run by run, on
    rigs drawn from the shipped uncertainty: errors to 1e-12 m, energy to 1e-9 relative."""
    from digtwin.control import DesignedFor
    from digtwin.simulate import simulate_batch
    from digtwin.tasks.robustness import default_spreads, sample_rigs
    rig, _, traj = run
    ctl = DesignedFor(FeedforwardController(), rig)
    rigs, _, _ = sample_rigs(rig, default_spreads(), 6, seed=3)
    b = simulate_batch(rigs, traj, ctl)
    cols = list(b["columns"])
    for k, r in enumerate(rigs):
        s = digtwin.simulate(r, traj, ctl)
        d = dict(zip(cols, b["data"][k]))
        assert b["status"][k] == "ok" and b["reasons"][k] == ""
        assert abs(d["max_error_p"] - np.max(np.abs(s.error_p))) < 1e-12
        assert abs(d["max_error_m"] - np.max(np.abs(s.error_m))) < 1e-12
        assert abs(d["rms_error_m"] - np.sqrt(np.mean(s.error_m ** 2))) < 1e-12
        assert d["energy_supply"] == pytest.approx(s.energy_supply[-1] - s.energy_supply[0], rel=1e-9)
        assert d["peak_p1_t"] == pytest.approx(s.p1_t.max(), rel=1e-9)
        assert d["min_p2_h"] == pytest.approx(s.p2_h.min(), rel=1e-6, abs=1.0)


@pytest.mark.filterwarnings("ignore::digtwin.errors.PhysicsWarning")   # the weak supply is the point
def test_the_batch_kernel_counts_a_saturated_valve_as_simulate_does(run):
    """At a supply too weak for the planned speed the valves open fully: the batch run's
    share of the cycle at full opening is simulate's, sample for sample, and its warning
    is simulate's words; a sweep row and a robustness run carry it."""
    from digtwin.simulate import simulate_batch
    rig, _, traj = run
    weak = rig.with_overrides({"supply.pressure": {"value": 25e5, "unit": "Pa"}}, source="test")
    ctl = FeedforwardController()
    b = simulate_batch([rig, weak], traj, ctl)
    d = [dict(zip(b["columns"], row)) for row in b["data"]]
    for k, r in enumerate((rig, weak)):
        ph = digtwin.simulate(r, traj, ctl).physics()
        for a, ab in (("horizontal", "h"), ("tilt", "t")):
            assert d[k][f"saturated_{ab}"] == pytest.approx(ph["valve_saturated_fraction"][a], abs=1e-12)
        said = [w for w in ph["warnings"] if "saturated" in w]
        assert said == [w for w in b["warnings"][k] if "saturated" in w]
    assert d[0]["saturated_h"] < 0.1 and d[0]["saturated_t"] < 0.1 and not any("saturated" in w for w in b["warnings"][0])
    assert max(d[1]["saturated_h"], d[1]["saturated_t"]) >= 0.1
    from digtwin.tasks.sweep import run_chunk
    import tomllib
    from importlib import resources
    tree = tomllib.loads(resources.files("digtwin").joinpath("data/dig_task.toml").read_text())
    rows = run_chunk(rig, tree, [(0, {"supply.pressure": 25e5}), (1, {"supply.pressure": 65e5})])
    assert rows[0]["status"] == "ok" and "saturated" in rows[0]["warning"]
    assert max(rows[0]["saturated_h_fraction"], rows[0]["saturated_t_fraction"]) >= 0.1
    assert "saturated" not in rows[1]["warning"] and rows[1]["saturated_h_fraction"] < 0.1
