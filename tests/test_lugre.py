"""LuGre friction: its steady state is the seed's law, it sticks where the smooth law
creeps, its compiled kernel agrees with SciPy, and it leaves the default plant alone."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import digtwin
from digtwin.control import PController
from digtwin.errors import ParameterError
from digtwin.plant.model import friction_force, lugre_friction
from digtwin.plant.params import (A_CV, A_EPS, A_FC, A_FS, A_SIG0, A_SIG1, A_VS, NSTATE, NSTATE_LUGRE,
                                  OFF_H, OFF_T, pack)
from digtwin.reference import Reference
from digtwin.simulate import initial_state, simulate

LUGRE = {"horizontal.friction.law": "lugre", "tilt.friction.law": "lugre"}


@given(v=st.floats(1e-4, 0.5), sign=st.sampled_from([-1.0, 1.0]), fc=st.floats(1.0, 500.0),
       cv=st.floats(0.0, 5e3), fs=st.floats(0.0, 200.0), s0=st.floats(1e4, 1e8), s1=st.floats(0.0, 1e4))
@settings(max_examples=200)
def test_steady_sliding_is_the_seeds_law(v, sign, fc, cv, fs, s0, s1):
    """At the steady deflection z = g(v) sgn(v) / sigma0 the bristles do not move and the
    force is g(v) sgn(v) + Cv v: (4.7) with the Stribeck term, i.e. the smooth law (C.1)
    with eps -> infinity."""
    P = np.zeros(200)
    P[OFF_T + A_FC], P[OFF_T + A_CV], P[OFF_T + A_FS], P[OFF_T + A_VS] = fc, cv, fs, 5e-3
    P[OFF_T + A_SIG0], P[OFF_T + A_SIG1], P[OFF_T + A_EPS] = s0, s1, 1e12
    v *= sign
    g = fc + fs * np.exp(-(v / 5e-3) ** 2)
    f, dz = lugre_friction(v, g * sign / s0, P, OFF_T)
    assert dz == pytest.approx(0.0, abs=1e-9 * abs(v))
    assert f == pytest.approx(g * sign + cv * v, rel=1e-9)
    assert f == pytest.approx(friction_force(v, P, OFF_T), rel=1e-6)
    # below the steady deflection the bristles deflect further; beyond it they relax
    assert lugre_friction(v, 0.5 * g * sign / s0, P, OFF_T)[1] * sign > 0
    assert lugre_friction(v, 1.5 * g * sign / s0, P, OFF_T)[1] * sign < 0


def _ramp_run(rig, seconds=6.0, tau=0.5, i1=1e-3):
    """The tilt valve in open loop, its current rising exponentially to i1 (A)."""
    xp, xm = digtwin.start_pose(rig)
    ref = Reference.step(rig, xp0=xp, xm0=xm, duration=seconds)
    i = i1 * np.exp((ref.t - seconds) / tau)
    return simulate(rig, ref.with_injection(wt=i), PController(kp_tilt=0.0))


def test_lugre_sticks_where_the_smooth_law_creeps(rig):
    """The same slow current ramp: up to 90 % of the Coulomb force the LuGre piston
    moves only by its presliding displacement, z_ss ln(1 / (1 - 0.9)) with z_ss = Fc /
    sigma0 (from dz/dx = 1 - z / z_ss at rest-to-slide), while the smooth law (C.1)
    lets it creep, at a speed tan(0.9 pi / 2) / eps, ten times as far."""
    rig = rig.with_overrides({"tilt.cylinder.leakage": 0.0})   # a leak would let it sink
    fc = rig.tilt.friction.coulomb
    moved = {}
    for law in ("smooth", "lugre"):
        r = _ramp_run(rig.with_overrides({"tilt.friction.law": law}))
        static = r.force_hyd_t[0]
        k = int(np.argmax(np.abs(r.force_hyd_t - static) > 0.9 * fc))
        assert k > 0
        moved[law] = abs(r.xm[k] - r.xm[0])
    z_ss = fc / rig.tilt.friction.bristle_stiffness
    assert moved["lugre"] < 1.05 * z_ss * np.log(10.0)
    assert moved["smooth"] > 5 * moved["lugre"]          # measured: 1.1 mm against 0.11 mm


def test_lugre_state_and_kernel_against_scipy(rig):
    """The LuGre rig integrates 19 states (two bristle deflections); its compiled kernel
    and SciPy's Radau on the same right-hand side agree through breakaway."""
    lg = rig.with_overrides(LUGRE)
    xp, xm = digtwin.start_pose(lg)
    assert initial_state(lg, xp, xm).size == NSTATE_LUGRE
    assert initial_state(rig, xp, xm).size == NSTATE
    ref = Reference.step(lg, xp0=xp, xm0=xm, duration=1.5)
    i = 2e-3 * np.exp((ref.t - 1.5) / 0.3)
    ref = ref.with_injection(wt=i)
    ctl = PController(kp_tilt=0.0)
    a = simulate(lg, ref, ctl, method="bogacki-shampine", rtol=1e-9)
    b = simulate(lg, ref, ctl, integrator="scipy", rtol=1e-9)
    assert a.states.shape[1] == NSTATE_LUGRE
    assert abs(a.xm[-1] - a.xm[0]) > 1e-3            # it broke away and slid
    assert np.max(np.abs(a.xm - b.xm)) < 1e-8
    assert np.max(np.abs(a.friction_t - b.friction_t)) < 1e-3 * rig.tilt.friction.coulomb


def test_lugre_and_smooth_laws_agree_in_sliding(rig):
    """A dig-like run (fast sliding most of the time): the two laws give the same motion
    to within a fraction of a millimetre, and the smooth rig's result does not depend on
    the LuGre parameters (its kernel has no bristles)."""
    ref = digtwin.reference.dig_like(rig)
    a = simulate(rig, ref, t_end=ref.t0 + 10.0)
    b = simulate(rig.with_overrides(LUGRE), ref, t_end=ref.t0 + 10.0)
    c = simulate(rig.with_overrides({"tilt.friction.bristle_stiffness": 1.0}), ref, t_end=ref.t0 + 10.0)
    assert np.max(np.abs(a.xp - b.xp)) < 0.3e-3       # measured: 0.11 mm and 0.0002 mm
    assert np.max(np.abs(a.xm - b.xm)) < 0.3e-3
    np.testing.assert_array_equal(a.states, c.states)


def test_lugre_needs_coulomb_friction_and_linearises_in_presliding(rig):
    """At rest with relaxed bristles LuGre is a spring sigma0 and a damper sigma1 + Cv: a
    LuGre rig's linearisation is the smooth rig's in presliding, and its stiffness
    raises the hydraulic natural frequency as w0^2 = (E A^2 (1/V1 + 1/V2) + sigma0) / M
    (no leakage: the horizontal actuator with its leak removed)."""
    with pytest.raises(ParameterError, match="tilt.friction.coulomb"):
        digtwin.load_rig(overrides={"tilt.friction.law": "lugre", "tilt.friction.coulomb": 0.0})
    with pytest.raises(ParameterError, match="friction.law"):
        digtwin.load_rig(overrides={"tilt.friction.law": "karnopp"})
    from digtwin.linear import linearise
    from digtwin.statics import dynamic_masses, hydraulic_stiffness
    pose = digtwin.start_pose(rig)
    a = linearise(rig.with_overrides(LUGRE), *pose, friction="law")
    b = linearise(rig, *pose)
    np.testing.assert_allclose(a.A, b.A, rtol=1e-6, atol=1e-6 * np.max(np.abs(b.A)))
    r = rig.with_overrides({"horizontal.cylinder.leakage": 0.0, "horizontal.friction.viscous": 0.0,
                            "horizontal.friction.bristle_damping": 0.0})
    w0 = linearise(r, *pose).mode("horizontal")["w0"]
    k = hydraulic_stiffness(r, "horizontal", pose[0]) + r.horizontal.friction.bristle_stiffness
    assert w0 == pytest.approx(np.sqrt(k / dynamic_masses(r, *pose)[0]), rel=1e-3)


def test_an_actuator_with_the_smooth_law_leaves_its_bristles_at_rest(rig):
    """LuGre on the tilt actuator only: the rig carries both bristle states, the
    horizontal one never moves, and the horizontal piston's friction is still (C.1)."""
    from digtwin.plant.params import S_ZH, S_ZT
    lg = rig.with_overrides({"tilt.friction.law": "lugre"})
    ref = digtwin.reference.dig_like(lg)
    r = simulate(lg, ref, t_end=ref.t0 + 6.0)
    assert r.states.shape[1] == NSTATE_LUGRE
    assert np.all(r.states[:, S_ZH] == 0.0)
    assert np.max(np.abs(r.states[:, S_ZT])) > 0.5 * rig.tilt.friction.coulomb / rig.tilt.friction.bristle_stiffness
    P = pack(lg)
    np.testing.assert_allclose(r.friction_h, [friction_force(v, P, OFF_H) for v in r.vp], rtol=1e-12, atol=1e-12)
