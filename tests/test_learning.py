"""Learning and adaptation for the repeated dig cycle: the ILC converges on the linear
model at the rate its design predicts; the adaptation recovers a flow gain set off; the
nominal rig's tracking is unchanged; on a rig that differs from the model the learning
takes the error below a millimetre within five cycles."""

import json

import numpy as np
import pytest
from scipy import signal

import digtwin
from digtwin.control import AdaptiveFeedforwardController, DesignedFor, FeedforwardController
from digtwin.errors import ParameterError
from digtwin.learning import design_ilc, ilc_update
from digtwin.linear import transfer_model
from digtwin.tasks.dig import default_dig_task


def _closed_loop_lti(rig, actuator):
    """T_u = G / (1 + Cp G) as a continuous LTI system (valve, (2.26) sliding; the hold
    left out), an independent path to the loop response the design uses."""
    act = rig.actuator(actuator)
    tm = transfer_model(rig, actuator, velocity=0.2 * act.max_speed)
    wn, z = act.valve.natural_frequency, act.valve.damping
    num = np.array([tm.c3 / act.valve.rated_current])
    den = np.polymul([1 / wn ** 2, 2 * z / wn, 1.0], [tm.c4, tm.c5, 1.0, tm.c0])
    kp = rig.controller.kp_horizontal if actuator == "horizontal" else rig.controller.kp_tilt
    cp = kp * act.sensor.position_gain * act.valve.amplifier_gain
    return signal.lti(num, np.polyadd(den, cp * num))


@pytest.mark.parametrize("actuator", ["horizontal", "tilt"])
def test_ilc_converges_on_the_linear_model_at_the_rate_its_design_predicts(rig, actuator):
    """Trials on the linear loop, e_k = e0 - T_u u_k: the error's 2-norm falls every trial
    by at least the design's rho, and a slow error (the dig cycle's content) by its
    in-band rate |1 - gamma| = 0.3."""
    d = design_ilc(rig)
    k = 0 if actuator == "horizontal" else 1
    sys = _closed_loop_lti(rig, actuator)
    dt = 1e-3
    t = np.arange(0.0, 12.0, dt)
    e0 = 2e-3 * np.sin(np.pi * t / 12.0) ** 2 * np.sin(2 * np.pi * 0.25 * t)     # slow, zero at both ends
    u = np.zeros((t.size, 2))
    e = np.zeros((t.size, 2))
    norms = []
    for _ in range(6):
        e[:, k] = e0 - signal.lsim(sys, u[:, k], t)[1]
        norms.append(np.sqrt(np.mean(e[:, k] ** 2)))
        u = ilc_update(d, u, e, dt)
    ratios = np.array(norms[1:]) / np.array(norms[:-1])
    assert np.all(ratios <= d.rho[k] + 0.02), (ratios, d.rho)
    assert ratios[0] == pytest.approx(d.rate_in_band[k], abs=0.08)
    assert norms[-1] < 0.01 * norms[0]


def test_ilc_design_is_checked_before_it_runs(rig):
    d = design_ilc(rig)
    assert all(r < 1 for r in d.rho) and d.cutoff_hz[0] <= 4.0
    with pytest.raises(ParameterError, match="gamma"):
        design_ilc(rig, gamma=2.5)
    with pytest.raises(ParameterError, match="no ILC design"):
        design_ilc(rig, gamma=1.9, rho_max=0.5)


@pytest.mark.parametrize("factor", [0.9, 1.1])
def test_adaptation_recovers_a_flow_gain_set_10_percent_off(rig, factor):
    """Within one dig cycle the estimates reach the plant's flow gains within 1 % (the leak
    is estimated alongside: on the tilt, whose load pressure hardly varies, the two trade
    off a little), and the tracking error falls against the plain feedforward's."""
    traj = digtwin.plan(rig, default_dig_task(rig))
    plant = rig.with_overrides({"horizontal.valve.nominal_flow": f"{3.8 * factor} l/min",
                                "tilt.valve.nominal_flow": f"{19.0 * factor} l/min"})
    ad = AdaptiveFeedforwardController()
    a = digtwin.simulate(plant, traj, DesignedFor(ad, rig)).summary()
    f = digtwin.simulate(plant, traj, DesignedFor(FeedforwardController(), rig)).summary()
    np.testing.assert_allclose(ad.theta, factor, rtol=1e-2)
    for axis in ("horizontal", "tilt"):
        assert a[axis]["max_error_mm"] < 0.5 * f[axis]["max_error_mm"]


@pytest.mark.parametrize("leak", [0.5, 2.0])
def test_adaptation_recovers_the_horizontal_leak(rig, leak):
    """The horizontal cylinder's leak (the uncertain rig's first driver of the error) set a
    factor 2 off, the flow gain 5 % off (stronger: a weaker valve with a doubled leak
    saturates on this plan, which re-planning handles): within one cycle both estimates
    are within 2 %, and the error is below a third of the plain feedforward's."""
    traj = digtwin.plan(rig, default_dig_task(rig))
    cip = rig.horizontal.cylinder.leakage
    plant = rig.with_overrides({"horizontal.cylinder.leakage": {"value": cip * leak, "unit": "m^3/(s Pa)"},
                                "horizontal.valve.nominal_flow": "3.99 l/min"})
    ad = AdaptiveFeedforwardController()
    a = digtwin.simulate(plant, traj, DesignedFor(ad, rig)).summary()
    f = digtwin.simulate(plant, traj, DesignedFor(FeedforwardController(), rig)).summary()
    assert ad.theta[0] == pytest.approx(1.05, rel=0.02)
    assert ad.leakage[0] == pytest.approx(cip * leak, rel=0.02)
    assert a["horizontal"]["max_error_mm"] < f["horizontal"]["max_error_mm"] / 3


def test_learned_correction_leaves_the_start_pose_alone(rig):
    """ILC assumes every cycle starts from the same state: the correction is zero at the
    start, so the pose the loop holds at t = 0 does not creep from cycle to cycle (an
    error e0 exp(-Kv t) that the PD-type law cannot see)."""
    from digtwin.learning import ilc_update
    from digtwin.tasks.cycles import SensorNoise, run_cycles
    d = design_ilc(rig)
    t = np.arange(0, 2.0, 1e-3)
    e = np.column_stack([1e-4 * np.exp(-d.Kv[0] * t), np.full_like(t, 2e-5)])
    u = ilc_update(d, np.zeros_like(e), e, 1e-3)
    assert np.all(u[0] == 0.0) and np.all(np.abs(u[:10]) <= np.abs(u[50]) + 1e-12)
    res = run_cycles(rig, cycles=6, sensor_noise=SensorNoise(), seed=1)
    assert res.simulation.error_p[0] == pytest.approx(0.0, abs=5e-6)
    assert np.all(res.errors()[1:] <= res.errors()[0])


def test_a_correction_follows_the_path_when_the_plan_is_slowed(rig):
    """A plan slowed uniformly by a factor c (the same path): the correction carried along
    the path is u(t / c), to the interpolation's accuracy."""
    from digtwin.tasks.cycles import remap_along_path
    t = np.linspace(0.0, 1.0, 1001)
    q = np.column_stack([0.1 + 0.2 * (3 * t ** 2 - 2 * t ** 3), 0.05 + 0.1 * (3 * t ** 2 - 2 * t ** 3)])
    u = np.column_stack([np.sin(3 * t), t ** 2])
    c = 1.3
    tn = np.linspace(0.0, c, 1301)
    qn = np.column_stack([np.interp(tn / c, t, q[:, 0]), np.interp(tn / c, t, q[:, 1])])
    un = remap_along_path(u, q, qn, (0.4, 0.284))
    np.testing.assert_allclose(un[:, 0], np.sin(3 * tn / c), atol=2e-3)
    np.testing.assert_allclose(un[:, 1], (tn / c) ** 2, atol=2e-3)


def test_the_nominal_rig_tracks_as_before(rig):
    """The controller knows the rig: adaptation finds nothing to change (0.05 / 0.04 mm),
    and learning keeps it within 0.1 mm."""
    from digtwin.tasks.cycles import run_cycles
    traj = digtwin.plan(rig, default_dig_task(rig))
    ff = digtwin.simulate(rig, traj, FeedforwardController()).summary()
    ad = digtwin.simulate(rig, traj, AdaptiveFeedforwardController()).summary()
    for axis in ("horizontal", "tilt"):
        assert ff[axis]["max_error_mm"] < 0.1
        assert ad[axis]["max_error_mm"] == pytest.approx(ff[axis]["max_error_mm"], abs=0.01)
    res = run_cycles(rig, cycles=3, sensor_noise=None)
    assert np.all(res.errors()[-1] < 0.1e-3)


def test_learning_on_a_rig_that_differs_from_the_model(rig):
    """The valves 15 % weaker and the horizontal leak doubled: the first cycle saturates
    (30 mm), the cycle is planned again for the valves the adaptation found, and the
    learning takes both axes below 1 mm by the fifth cycle, no cycle worse than the first."""
    from digtwin.plant.soil import Soil
    from digtwin.tasks.cycles import run_cycles
    plant = rig.with_overrides({"horizontal.valve.nominal_flow": "3.23 l/min", "tilt.valve.nominal_flow": "16.15 l/min",
                                "horizontal.cylinder.leakage": 2e-11})
    res = run_cycles(plant, design=rig, cycles=5, soil=Soil.default(), seed=3)
    e = res.errors()
    assert e[0, 0] > 10e-3 and res.cycles[0]["replanned"] and any("re-planned" in w for w in res.warnings)
    assert res.cycles[1]["cycle_time_s"] > res.cycles[0]["cycle_time_s"]
    assert np.all(e[-1] < 1e-3), e
    assert np.all(e[1:] <= e[0]), e


def test_learned_feedforward_is_saved_and_loaded(tmp_path, capsys):
    from digtwin.cli import main
    learned = tmp_path / "learned.json"
    assert main(["dig", "--controller", "ilc", "--cycles", "2", "--out", str(tmp_path / "a"),
                 "--learned", str(learned), "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    assert len(first["per_cycle"]) == 2 and {"max_error_mm", "rms_error_mm"} <= set(first["per_cycle"][0]["tilt"])
    assert (tmp_path / "a" / "cycles.png").exists()
    tree = json.loads(learned.read_text())
    assert tree["format"] == "digtwin learned feedforward" and len(tree["current_A"][0]) == 2
    # the next session starts from it: its first cycle is better than a fresh first cycle
    assert main(["dig", "--controller", "ilc", "--cycles", "1", "--out", str(tmp_path / "b"),
                 "--learned", str(learned), "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["per_cycle"][0]["horizontal"]["max_error_mm"] < first["per_cycle"][0]["horizontal"]["max_error_mm"]
    learned.write_text("{}")
    assert main(["dig", "--controller", "ilc", "--out", str(tmp_path / "c"), "--learned", str(learned)]) == 2
    assert "not a digtwin learned feedforward" in capsys.readouterr().err


def test_robustness_per_cycle(rig):
    from digtwin.tasks.robustness import run_robustness
    res = run_robustness(rig, runs=3, controller="ilc", cycles=3)
    s = res.summary
    assert [c["cycle"] for c in s["per_cycle"]] == [1, 2, 3]
    assert s["max_error"] == s["per_cycle"][-1]["max_error"]
    assert res.per_cycle.shape == (3, 3, 2)
