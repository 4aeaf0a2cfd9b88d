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
