"""The closed loop against statics, energy, the SciPy reference, the linear model and the seed."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import digtwin
from digtwin.control import PController
from digtwin.errors import ParameterError, SimulationError
from digtwin.linear import linearise, transfer_model
from digtwin.plant import mechanics
from digtwin.plant.params import S_DPSI, S_DX1, S_PSI
from digtwin.reference import DIG_LIKE_POINTS as DIG_XY
from digtwin.reference import Reference, dig_like
from digtwin.simulate import simulate


def fast_dig(rig, fraction=0.8):
    """The same cycle with each move as fast as `fraction` of the no-load speeds allows."""
    pistons = np.array([digtwin.backward(rig, x, y) for x, y in DIG_XY])
    vmax = fraction * np.array(digtwin.max_speeds(rig))
    durs = [max(1.875 * np.max(np.abs(d) / vmax), 1.0) for d in np.diff(pistons, axis=0)]
    return Reference.point_to_point(rig, pistons, durs, dwell=1.0)


def energy(rig, states):
    b = mechanics.body(rig)
    psi, dx1, dpsi = states[:, S_PSI], states[:, S_DX1], states[:, S_DPSI]
    return (mechanics.kinetic_energy(b, psi, dx1, dpsi)
            + mechanics.potential_energy(b, psi, rig.environment.gravity))


def test_static_hold_at_the_start_pose(rig):
    """The pressures hold the static forces; the leaking tilt actuator settles where its
    P controller keeps the valve open just enough to feed the leak: below the reference
    by xv_hold i_rated / (kp K_sensor K_amp) (2.3 mm)."""
    from digtwin.linear import holding_spools
    xp0, xm0 = digtwin.start_pose(rig)
    ref = Reference.step(rig, xp0=xp0, xm0=xm0, duration=5.0)
    r = simulate(rig, ref)
    fh, ft = digtwin.static_forces(rig, xp0, xm0)
    dp_t = (r.p1_t - r.p2_t) * rig.tilt.cylinder.area
    assert np.max(np.abs(dp_t - ft)) < 0.01 * abs(ft)
    dp_h = (r.p1_h - r.p2_h) * rig.horizontal.cylinder.area
    assert np.max(np.abs(dp_h - fh)) < 0.01 * abs(ft)        # fh = 0 here: 1 % of the load scale
    assert np.max(np.abs(r.xp - xp0)) < 1e-4
    t, c = rig.tilt, rig.controller
    offset = holding_spools(rig, xp0, xm0)[1] * t.valve.rated_current / (
        c.kp_tilt * t.sensor.position_gain * t.valve.amplifier_gain)
    assert offset > 1e-3
    assert xm0 - r.xm[-1] == pytest.approx(offset, rel=0.01)


@pytest.mark.filterwarnings("ignore:the reference asks:digtwin.errors.PhysicsWarning")  # a fast point-to-point move
def test_energy_balance_without_losses(rig):
    lossless = digtwin.load_rig(overrides={
        "horizontal.friction.coulomb": 0, "horizontal.friction.viscous": 0,
        "tilt.friction.coulomb": 0, "tilt.friction.viscous": 0,
        "horizontal.cylinder.leakage": 0, "tilt.cylinder.leakage": 0})
    ref = dig_like(lossless, durations=(2.0, 4.0, 1.5, 2.5), dwell=0.0)     # 10 s
    r = simulate(lossless, ref, method="bogacki-shampine", rtol=1e-8)
    E = energy(lossless, r.states)
    W = r.work_hydraulic - r.work_hydraulic[0]
    assert np.max(np.abs(r.stop_h)) == 0 and np.max(np.abs(r.stop_t)) == 0
    dE = E - E[0]
    # the hydraulic work on the pistons is the change of kinetic + potential energy
    assert abs(W[-1] - dE[-1]) < 0.005 * np.max(np.abs(dE))
    assert np.max(np.abs(W - dE)) < 0.005 * np.max(np.abs(dE))


@pytest.mark.filterwarnings("ignore:the reference asks:digtwin.errors.PhysicsWarning")  # a fast point-to-point move
@pytest.mark.parametrize("law", ["smooth", "lugre"])
def test_energy_balance_with_losses(rig, law):
    """Hydraulic work less friction work plus end-stop work is the change of kinetic +
    potential energy. With LuGre friction too: its work F v is what the mechanism loses,
    whether the bristles store it (sigma0 z^2 / 2) or dissipate it."""
    rig = rig.with_overrides({"horizontal.friction.law": law, "tilt.friction.law": law})
    ref = dig_like(rig, durations=(2.0, 4.0, 1.5, 2.5), dwell=0.0)
    r = simulate(rig, ref, method="bogacki-shampine", rtol=1e-8)
    E = energy(rig, r.states)
    balance = (r.work_hydraulic - r.work_friction + r.work_stops) - (E - E[0])
    assert r.work_friction[-1] > 1.0                       # friction dissipates
    assert np.max(np.abs(balance)) < 0.005 * np.max(np.abs(E - E[0]))
    # the supply delivers more than the pistons take: orifice and leakage losses
    assert r.energy_supply[-1] > r.work_hydraulic[-1] > 0


def test_compiled_against_scipy_reference_on_a_40_s_dig_like_run(rig):
    ref = dig_like(rig)
    assert ref.duration == pytest.approx(40.0)
    ctl = PController(sample_time=0.0)       # continuous: one solve_ivp call over 40 s
    a = simulate(rig, ref, ctl)
    b = simulate(rig, ref, ctl, integrator="scipy", rtol=1e-9)
    assert np.max(np.abs(a.xp - b.xp)) < 1e-5
    assert np.max(np.abs(a.xm - b.xm)) < 1e-5
    np.testing.assert_allclose(a.p1_t, b.p1_t, atol=1e-4 * rig.supply.pressure)


def test_compiled_against_scipy_reference_with_zero_order_hold(rig):
    ref = dig_like(rig)
    a = simulate(rig, ref, t_end=0.6 + ref.t0)
    b = simulate(rig, ref, integrator="scipy", t_end=0.6 + ref.t0)
    assert np.max(np.abs(a.xp - b.xp)) < 1e-7
    assert np.max(np.abs(a.xm - b.xm)) < 1e-7
    # the same zero-order hold: the currents differ by the controller's gain (about
    # 1.1 A/m here) times the pistons' difference (1.6e-9 m with abm2)
    np.testing.assert_allclose(a.current_h, b.current_h, atol=5e-9)


def test_both_compiled_methods_agree(rig):
    ref = dig_like(rig)
    a = simulate(rig, ref)
    b = simulate(rig, ref, method="bogacki-shampine", rtol=1e-8)
    assert np.max(np.abs(a.xp - b.xp)) < 1e-6 and np.max(np.abs(a.xm - b.xm)) < 1e-6


@settings(max_examples=200, deadline=None)
@given(wn=st.floats(1.0, 5e3), zeta=st.one_of(st.floats(0.0, 20.0), st.sampled_from([1.0, 1 - 1e-9, 1 + 1e-9])),
       tau=st.floats(1e-9, 2.0))
def test_the_exact_spool_is_the_matrix_exponential(wn, zeta, tau):
    """The servovalve's closed-form transition (_spool_phi) against scipy's expm of
    (2.2), for any damping (under, critically and overdamped, zeta 0 to 20)."""
    from scipy.linalg import expm
    from digtwin.simulate import _spool_phi
    A = np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])
    ref = expm(A * tau)
    got = np.array(_spool_phi(tau, wn, zeta)).reshape(2, 2)
    assert np.all(np.isfinite(got))
    scale = np.array([[1.0, 1.0 / wn], [wn, 1.0]])         # the entries' natural sizes
    np.testing.assert_allclose(got / scale, ref / scale, atol=1e-9)


def test_the_default_method_takes_one_evaluation_per_sample_and_agrees(rig):
    """abm2 (the spools exact, one plant evaluation per step) against a 3(2) pair at a
    tight tolerance on the dig-like cycle, and its cost: one evaluation per 1 ms sample
    interval, where Heun-Euler with the spools integrated needed 2.9 (the spools'
    transients after every command jump drove its steps)."""
    ref = dig_like(rig)
    a = simulate(rig, ref)
    assert a.settings["method"] == "abm2"
    b = simulate(rig, ref, method="bogacki-shampine", rtol=1e-9)
    assert np.max(np.abs(a.xp - b.xp)) < 3e-7 and np.max(np.abs(a.xm - b.xm)) < 3e-7
    n = a.t.size - 1
    assert a.stats["nfev"] <= 1.01 * n and a.stats["nsteps"] >= n


@pytest.mark.parametrize("friction", ["presliding", "law"])
@pytest.mark.parametrize("actuator", ["horizontal", "tilt"])
def test_small_signal_response_agrees_with_the_linear_model(rig, actuator, friction):
    """Numerical linearisation of the nonlinear plant at the start pose (where the
    actuators decouple) against (2.26) from the physical parameters: at rest with the
    seals in presliding (a spring with damping; a slow real pole with the leakage), and
    with the smooth law's own slope at rest."""
    pose = digtwin.start_pose(rig)
    lin = linearise(rig, *pose, friction=friction)
    mode = lin.mode(actuator)
    r = rig if friction == "presliding" else rig.with_overrides(
        {f"{actuator}.friction.bristle_stiffness": 1e-6, f"{actuator}.friction.bristle_damping":
         (2 / np.pi) * rig.actuator(actuator).friction.smoothing * rig.actuator(actuator).friction.coulomb})
    tm = transfer_model(r, actuator, *pose)
    assert mode["w0"] == pytest.approx(tm.w0, rel=2e-3)
    assert mode["damping"] == pytest.approx(tm.beta, rel=5e-3)
    if friction == "presliding" and rig.actuator(actuator).cylinder.leakage > 0:
        slow = np.sort(-np.linalg.eigvals(lin.A).real)
        assert np.min(np.abs(slow - tm.pole)) < 1e-3 * tm.pole


def test_linearisation_frequency_response_matches_the_transfer_function(rig):
    xp, xm = digtwin.start_pose(rig)
    lin = linearise(rig, xp, xm)
    w = np.logspace(0.5, 3, 40)
    H = lin.frequency_response(w)
    for k, act in enumerate(("horizontal", "tilt")):
        tm = transfer_model(rig, act, xp, xm)
        np.testing.assert_allclose(np.abs(H[:, k, k]), np.abs(tm.frequency_response(w)), rtol=0.02)


def test_small_step_response_has_the_linear_models_frequency(rig):
    """A small spool step through the injection point: the pressure oscillation of the
    nonlinear simulation rings at the linear model's damped frequency (sliding at the
    step's speed; the tilt without its leak, which would damp the ringing away)."""
    rig = rig.with_overrides({"tilt.cylinder.leakage": 0.0})
    xp, xm = digtwin.start_pose(rig)
    v = 0.02 * rig.tilt.max_speed * np.sqrt(1 - digtwin.static_forces(rig, xp, xm)[1] /
                                            rig.tilt.cylinder.area / rig.supply.pressure)
    tm = transfer_model(rig, "tilt", xp, xm, side="+", spool=0.02, velocity=v)
    ref = Reference.step(rig, xp0=xp, xm0=xm, duration=0.3)
    wt = np.where(ref.t > 0.05, 0.02 * rig.tilt.valve.rated_current, 0.0)
    ctl = PController(kp_horizontal=10, kp_tilt=0.0, sample_time=0.0)
    r = simulate(rig, ref.with_injection(wt=wt), ctl, output_rate=20000.0)
    dp = (r.p1_t - r.p2_t)[r.t > 0.06]
    dp = dp - np.mean(dp[-200:])
    zero = np.flatnonzero(np.diff(np.sign(dp)) != 0)
    period = 2 * np.mean(np.diff(r.t[r.t > 0.06][zero][:6]))
    wd = tm.w0 * np.sqrt(1 - tm.beta ** 2)
    assert 2 * np.pi / period == pytest.approx(wd, rel=0.05)


def test_full_opening_speed_and_the_square_root_law(rig):
    """Open loop at full current: without gravity and leakage the speed is qN/A (the
    seals' own friction aside, < 1 %); against a load it falls as sqrt(1 - |Pl|/Ps),
    less the internal leakage Cip Pl."""
    for overrides in ({"environment.gravity": 0.0, "horizontal.cylinder.leakage": 0.0}, {}):
        r_ = digtwin.load_rig(overrides=overrides)
        ref = Reference.step(r_, xp0=0.05, xm0=0.142, duration=3.0)
        wh = np.where(ref.t > 0.1, r_.horizontal.valve.rated_current, 0.0)
        ctl = PController(kp_horizontal=0.0, kp_tilt=10.0)
        r = simulate(r_, ref.with_injection(wh=wh), ctl)
        cyl = r_.horizontal.cylinder
        for a, b in ((1.0, 1.5), (1.5, 2.0), (2.0, 2.5), (2.5, 3.0)):
            m = (r.t > a) & (r.t <= b)
            v = np.mean(r.vp[m])
            pl = np.mean(r.p1_h[m] - r.p2_h[m])
            q = r_.horizontal.valve.nominal_flow * np.sqrt(1 - pl / r_.supply.pressure)   # (2.10), xv > 0
            assert v == pytest.approx((q - cyl.leakage * pl) / cyl.area, rel=2e-3)
            if not overrides.get("environment.gravity", 1):
                assert v == pytest.approx(r_.horizontal.max_speed, rel=0.01)
        if not overrides:
            assert np.max(np.abs(r.p1_h - r.p2_h)[r.t > 1]) > 2e5   # a real load: the law was exercised


def test_thesis_formulation_reproduces_the_seeds_dig_errors(rig):
    """Seed chapter 6: P control on the dig task, numeric model max |e| 36 mm horizontal,
    10 mm tilt; within a factor of two on a dig-like cycle at 80 % of the no-load speeds."""
    r = simulate(rig, fast_dig(rig), formulation="thesis")
    s = r.summary()
    assert 18 <= s["horizontal"]["max_error_mm"] <= 72
    # the calibrated tilt leak adds its holding offset (2.3 mm) in one direction
    assert 5 <= s["tilt"]["max_error_mm"] <= 25


@settings(max_examples=12)
@given(st.integers(0, 2 ** 31 - 1))
def test_random_commands_and_end_stop_collisions_stay_physical(rig, seed):
    rng = np.random.default_rng(seed)
    ref = Reference.step(rig, xp0=0.2, xm0=0.142, duration=4.0)
    n = ref.t.size
    hold = rng.integers(100, 800)
    levels = rng.uniform(-1.3, 1.3, (n // hold + 1, 2))
    w = np.repeat(levels, hold, axis=0)[:n]
    ctl = PController(kp_horizontal=0.0, kp_tilt=0.0)
    inj = ref.with_injection(wh=w[:, 0] * rig.horizontal.valve.rated_current,
                             wt=w[:, 1] * rig.tilt.valve.rated_current)
    r = simulate(rig, inj, ctl)
    assert np.all(np.isfinite(r.states))
    pmin = rig.supply.cavitation_pressure - 1e3
    for p in (r.p1_h, r.p2_h, r.p1_t, r.p2_t):
        assert p.min() >= pmin and p.max() < 5 * rig.supply.pressure
    assert -2e-3 < r.xp.min() and r.xp.max() < rig.horizontal.cylinder.stroke + 2e-3
    assert -2e-3 < r.xm.min() and r.xm.max() < rig.tilt.cylinder.stroke + 2e-3
    assert np.all(np.abs(r.spool_h) <= 1) and np.all(np.abs(r.spool_t) <= 1)


@pytest.mark.parametrize("make, words", [
    (lambda rig: (np.array([0, 1, np.nan]), np.full(3, 0.1), np.full(3, 0.1)), ["not finite", "sample 3"]),
    (lambda rig: (np.array([0, 1, 1.0]), np.full(3, 0.1), np.full(3, 0.1)), ["not increasing", "sample 3"]),
    (lambda rig: (np.array([0, 1, 2.0]), np.array([0.1, 0.5, 0.1]), np.full(3, 0.1)), ["xp", "stroke"]),
    (lambda rig: (np.array([0.0]), np.array([0.1]), np.array([0.1])), ["at least 2"]),
])
def test_bad_references_are_refused_before_simulating(rig, make, words):
    with pytest.raises(ParameterError) as info:
        simulate(rig, make(rig))
    for w in words:
        assert w in str(info.value), (w, str(info.value))


def test_bad_options(rig):
    ref = Reference.step(rig, xp0=0.1, xm0=0.1, duration=0.1)
    for kwargs, word in (({"integrator": "euler"}, "integrator"), ({"formulation": "x"}, "formulation"),
                         ({"method": "rk4"}, "method"), ({"output_rate": 300.0}, "divide"),
                         ({"t_end": -1.0}, "t_end")):
        with pytest.raises(ParameterError, match=word):
            simulate(rig, ref, **kwargs)


def test_numerical_failure_names_time_and_state(rig):
    ref = Reference.step(rig, xp0=0.1, xm0=0.1, xp1=0.3, duration=0.5)
    with pytest.raises(SimulationError) as info:
        simulate(rig, ref, rtol=1e-12, max_steps=300)
    msg = str(info.value)
    assert "t = " in msg and "pressures" in msg and "x1 =" in msg


def test_a_motion_that_starts_with_a_jerk_starts_from_its_pose(rig):
    """The machine waited at the start pose before the run: its initial state is the hold
    of the law at rest, not the command that already previews the motion to come. A plan
    whose jerk steps at t = 0 (the optimal planner's) starts at its first pose, off by no
    more than the P law's hold error against leakage (about 1 um, as for a plain hold of
    that pose); the feedforward's preview of that jerk had moved the start by 29 um."""
    from digtwin.control import FeedforwardController
    from digtwin.tasks import default_dig_task
    traj = digtwin.plan(rig, default_dig_task(rig))
    assert np.max(np.abs(traj.poly(np.array([0.0]), 3))) > 1.0          # the jerk steps at the start
    r = simulate(rig, traj, FeedforwardController())
    assert abs(r.error_p[0]) < 3e-6 and abs(r.error_m[0]) < 3e-6
    # and still rests there: the first millisecond moves it by what the plan does (nm)
    assert abs(r.xp[1] - r.xp[0]) < 1e-6 and abs(r.xm[1] - r.xm[0]) < 1e-6
