"""Plant functions: valve flow law, friction, end stops, mechanics; compiled vs plain Python."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from digtwin.kinematics import joint_jacobian
from digtwin.plant import mechanics
from digtwin.plant.model import (chamber_rates, end_stop_force, friction_force, orifice,
                                 plant_rhs, port_flows, thesis_load_flow)
from digtwin.plant.params import (A_K, NSTATE, OFF_H, OFF_T, S_DPSI, S_DX1, S_P1H, S_P1T,
                                  S_PSI, S_X1, pack, port_coefficient)
from digtwin.simulate import initial_state


@pytest.fixture(scope="module")
def P(rig):
    return pack(rig)


def test_no_load_flow_is_the_nominal_flow(rig, P):
    ps = rig.supply.pressure
    for off, act in ((OFF_H, rig.horizontal), (OFF_T, rig.tilt)):
        q1, q2, qs = port_flows(1.0, ps / 2, ps / 2, ps, 0.0, P[off + A_K], act.valve.transition_pressure)
        assert q1 == pytest.approx(act.valve.nominal_flow, rel=1e-3)
        assert q2 == pytest.approx(-act.valve.nominal_flow, rel=1e-3)
        assert qs == q1


@given(st.floats(-1, 1), st.floats(-0.95, 0.95))
@settings(max_examples=200)
def test_symmetric_case_is_the_seeds_2_10(rig, P, xv, pn):
    """With p1 + p2 = Ps and Pr = 0, (q1 - q2)/2 = qN xv sqrt(1 - sign(xv) Pl/Ps)."""
    ps = rig.supply.pressure
    pl = pn * ps
    K = P[OFF_T + A_K]
    dp0 = rig.tilt.valve.transition_pressure
    q1, q2, _ = port_flows(xv, (ps + pl) / 2, (ps - pl) / 2, ps, 0.0, K, dp0)
    ql = 0.5 * (q1 - q2)
    seed = rig.tilt.valve.nominal_flow * xv * np.sqrt(1 - np.sign(xv) * pn)
    # the regularisation changes the square root by less than (dp0/dp)^2/4 relative,
    # dp the drop across each land
    dp = ps * (1 - np.sign(xv) * pn) / 2
    rel = 0.26 * (dp0 / dp) ** 2 + 1e-9
    assert ql == pytest.approx(seed, rel=rel, abs=1e-12)
    # the thesis formulation's load flow is the same law, its sign smoothed by (C.1)
    sgn = 2 / np.pi * np.arctan(1e4 * xv)
    seed_c1 = rig.tilt.valve.nominal_flow * xv * np.sqrt(1 - sgn * pn)
    dp = ps * (1 - sgn * pn) / 2
    assert thesis_load_flow(xv, pl, P, OFF_T) == pytest.approx(seed_c1, rel=0.26 * (dp0 / dp) ** 2 + 1e-9,
                                                               abs=1e-12)


def test_orifice_is_odd_finite_and_smooth_at_zero():
    dp0 = 1e5
    x = np.linspace(-5e5, 5e5, 2001)
    f = np.array([orifice(v, dp0) for v in x])
    assert np.all(np.isfinite(f))
    np.testing.assert_allclose(f, -f[::-1], atol=1e-12)
    slope0 = (orifice(1.0, dp0) - orifice(-1.0, dp0)) / 2.0
    assert slope0 == pytest.approx(1 / np.sqrt(dp0), rel=1e-6)      # finite derivative at 0
    assert orifice(100e5, dp0) == pytest.approx(np.sqrt(100e5), rel=1e-4)


def test_reverse_flow_is_sign_correct(rig, P):
    ps = rig.supply.pressure
    K = P[OFF_H + A_K]
    dp0 = rig.horizontal.valve.transition_pressure
    # chamber 1 above supply (overrunning load), valve opened to supply: flow back to supply
    q1, q2, qs = port_flows(0.5, ps + 10e5, 10e5, ps, 0.0, K, dp0)
    assert q1 < 0
    # chamber 2 below tank (cavitating side), valve opened 2 -> tank: tank refills it
    q1, q2, qs = port_flows(0.5, 40e5, -0.5e5, ps, 0.0, K, dp0)
    assert q2 > 0


def test_spool_saturates_at_full_opening(rig, P):
    ps = rig.supply.pressure
    K = P[OFF_H + A_K]
    dp0 = rig.horizontal.valve.transition_pressure
    assert port_flows(1.7, ps / 2, ps / 2, ps, 0.0, K, dp0) == port_flows(1.0, ps / 2, ps / 2, ps, 0.0, K, dp0)


def test_friction_law(rig, P):
    fr = rig.horizontal.friction
    for v in (-0.1, -0.01, 0.0, 0.003, 0.05):
        expected = fr.viscous * v + fr.coulomb * (2 / np.pi) * np.arctan(fr.smoothing * v)
        assert friction_force(v, P, OFF_H) == pytest.approx(expected, abs=1e-12)
    assert friction_force(0.05, P, OFF_H) == pytest.approx(fr.viscous * 0.05 + fr.coulomb, rel=1e-2)


def test_end_stops_push_back_and_never_pull(rig, P):
    S = rig.tilt.cylinder.stroke
    assert end_stop_force(0.1, 0.5, P, OFF_T) == 0.0
    assert end_stop_force(-1e-4, 0.0, P, OFF_T) == pytest.approx(5e7 * 1e-4)
    assert end_stop_force(S + 1e-4, 0.0, P, OFF_T) == pytest.approx(-5e7 * 1e-4)
    assert end_stop_force(-1e-4, 0.1, P, OFF_T) >= 0.0           # leaving fast: never pulls
    assert end_stop_force(S + 1e-4, -0.1, P, OFF_T) <= 0.0


def test_cavitation_chokes_falling_pressure_only(rig):
    P = pack(rig.with_overrides({"tilt.cylinder.leakage": 0.0}))
    pcav = rig.supply.cavitation_pressure
    r_fall, _ = chamber_rates(0.0, 0.0, 0.1, 0.01, pcav + 1.0, 30e5, P, OFF_T)      # expanding chamber 1
    r_fall_far, _ = chamber_rates(0.0, 0.0, 0.1, 0.01, 20e5, 30e5, P, OFF_T)
    assert r_fall < 0 and abs(r_fall) < 1e-3 * abs(r_fall_far)
    r_rise, _ = chamber_rates(0.0, 0.0, 0.1, -0.01, pcav + 1.0, 30e5, P, OFF_T)
    r_rise_far, _ = chamber_rates(0.0, 0.0, 0.1, -0.01, 20e5, 30e5, P, OFF_T)
    # a rising pressure is not choked: near cavitation it rises as fast as far from it
    # (without leakage the rate does not depend on the pressure)
    assert r_rise > 0 and r_rise == pytest.approx(r_rise_far, rel=1e-12)


def test_mechanics_against_a_direct_lagrangian(rig):
    """Equations of motion of plant_rhs against M q'' + h + G = J^T F built from
    digtwin.plant.mechanics and kinematics (independent NumPy path)."""
    P = pack(rig)
    rng = np.random.default_rng(1)
    b = mechanics.body(rig)
    for _ in range(30):
        xp, xm = rng.uniform(0.02, 0.38), rng.uniform(0.02, 0.26)
        y = initial_state(rig, xp, xm)
        y[S_DX1], y[S_DPSI] = rng.normal(0, 0.05), rng.normal(0, 0.05)
        y[S_P1H] += rng.normal(0, 3e5)
        y[S_P1T] += rng.normal(0, 3e5)
        dy = np.empty(NSTATE)
        plant_rhs(0.0, y, 0.0, 0.0, P, 0, 0.0, 0.0, dy)
        x1, psi = y[S_X1], y[S_PSI]
        J = joint_jacobian(rig, x1, psi)
        vp, vm = J @ np.array([y[S_DX1], y[S_DPSI]])
        F = np.array([rig.horizontal.cylinder.area * (y[S_P1H] - y[S_P1H + 1])
                      - rig.horizontal.friction.viscous * vp
                      - rig.horizontal.friction.coulomb * 2 / np.pi * np.arctan(1000 * vp),
                      rig.tilt.cylinder.area * (y[S_P1T] - y[S_P1T + 1])
                      - rig.tilt.friction.viscous * vm
                      - rig.tilt.friction.coulomb * 2 / np.pi * np.arctan(1000 * vm)])
        M = mechanics.mass_matrix(b, psi)
        rhs = J.T @ F - mechanics.bias(b, psi, y[S_DPSI]) - mechanics.gravity_force(b, psi, 9.81)
        qdd = np.linalg.solve(M, rhs)
        np.testing.assert_allclose([dy[S_DX1], dy[S_DPSI]], qdd, rtol=1e-9, atol=1e-9)


def test_external_force_at_L_enters_by_virtual_work(rig):
    """A force f at L does work f . dL/dt: it must act as dL/dq^T f."""
    P = pack(rig)
    y = initial_state(rig, 0.2, 0.1)
    d0, d1 = np.empty(NSTATE), np.empty(NSTATE)
    plant_rhs(0.0, y, 0.0, 0.0, P, 0, 0.0, 0.0, d0)
    plant_rhs(0.0, y, 0.0, 0.0, P, 0, 120.0, -80.0, d1)
    psi = y[S_PSI]
    l = rig.geometry.beam_length
    JL = np.array([[-1.0, l * np.cos(psi)], [0.0, -l * np.sin(psi)]])
    Q = JL.T @ np.array([120.0, -80.0])
    M = mechanics.mass_matrix(mechanics.body(rig), psi)
    np.testing.assert_allclose([d1[S_DX1] - d0[S_DX1], d1[S_DPSI] - d0[S_DPSI]],
                               np.linalg.solve(M, Q), rtol=1e-9)


@pytest.mark.parametrize("law", ["smooth", "lugre"])
def test_compiled_kernel_against_plain_python(rig, tmp_path, law):
    """The same plant functions run by CPython (NUMBA_DISABLE_JIT=1) and compiled: the
    default plant, and its LuGre variant (19 states, bristles deflected at random)."""
    from digtwin.plant import model
    if law == "lugre":
        rig = rig.with_overrides({"horizontal.friction.law": "lugre", "tilt.friction.law": "lugre"})
    name = "plant_rhs" if law == "smooth" else "plant_rhs_lugre"
    rhs = getattr(model, name)
    rng = np.random.default_rng(4)
    P = pack(rig)
    states = []
    for _ in range(20):
        y = initial_state(rig, rng.uniform(0.01, 0.39), rng.uniform(0.01, 0.27))
        y[2:8] = rng.normal(0, 0.05, 6)
        y[8:12] += rng.normal(0, 5e5, 4)
        y[NSTATE:] = rng.normal(0, 5e-5, y.size - NSTATE)
        states.append(y)
    inputs = rng.uniform(-1, 1, (20, 2))
    data = tmp_path / "in.json"
    data.write_text(json.dumps({"P": P.tolist(), "y": [s.tolist() for s in states],
                                "u": inputs.tolist()}))
    script = (
        "import json, sys, numpy as np\n"
        f"from digtwin.plant.model import {name} as rhs\n"
        "d = json.load(open(sys.argv[1]))\n"
        "P = np.array(d['P']); out = []\n"
        "for form in (0, 1):\n"
        "    for y, u in zip(d['y'], d['u']):\n"
        "        dy = np.empty(len(y)); rhs(0.0, np.array(y), u[0], u[1], P, form, 10.0, -5.0, dy)\n"
        "        out.append(dy.tolist())\n"
        "print(json.dumps(out))\n")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    proc = subprocess.run([sys.executable, "-c", script, str(data)], capture_output=True, text=True,
                          env=env, check=True)
    plain = np.array(json.loads(proc.stdout))
    compiled = []
    for form in (0, 1):
        for y, u in zip(states, inputs):
            dy = np.empty(y.size)
            rhs(0.0, y, u[0], u[1], P, form, 10.0, -5.0, dy)
            compiled.append(dy)
    compiled = np.array(compiled)
    scale = np.abs(plain).max(axis=0) + 1e-300
    assert np.max(np.abs(compiled - plain) / scale) < 1e-9


def test_port_coefficient_scales_with_the_rated_drop(rig):
    v = rig.horizontal.valve
    assert port_coefficient(v) * np.sqrt(v.rated_pressure_drop / 2) == pytest.approx(v.nominal_flow)
