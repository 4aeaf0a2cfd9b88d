"""Statics and masses against the seed, virtual work and kinetic energy."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import digtwin
from digtwin.kinematics import configuration, forward_pose, start_pose
from digtwin.plant.mechanics import body, kinetic_energy, potential_energy
from digtwin.statics import (centre_of_gravity, hydraulic_stiffness, piston_mass_matrix,
                             thesis_dynamic_masses, thesis_natural_frequency)


def test_static_tilt_force_at_the_start_pose(rig):
    # seed 4.3.3: F_C = 1135 N by (3.6) at the level start pose, phi = 0 (Simulink: 1106 N)
    fh, ft = digtwin.static_forces(rig, *start_pose(rig))
    assert ft == pytest.approx(1135.0, rel=0.02)
    # with phi = 0 the tilt force has no horizontal component, so F_B,x = sin(phi) F_C = 0;
    # the seed's F_B = 198 N "with phi zero" contradicts its own (3.6) (see docs/model.md)
    assert fh == pytest.approx(0.0, abs=1e-9)


def test_centre_of_gravity_of_the_seed(rig):
    assert centre_of_gravity(rig) == (pytest.approx(1.026), pytest.approx(0.004))


def test_load_moves_the_centre_of_gravity_towards_the_bucket(rig):
    zx0, zy0 = centre_of_gravity(rig, 0.0)
    zx, zy = centre_of_gravity(rig, 10.0)
    m = rig.masses
    assert zx == pytest.approx((m.beam_mass * zx0 + 10 * m.load_x) / (m.beam_mass + 10))
    assert zx > zx0 and zy < zy0
    f0 = digtwin.static_forces(rig, *start_pose(rig), load_mass=0.0)[1]
    f10 = digtwin.static_forces(rig, *start_pose(rig), load_mass=10.0)[1]
    # the extra tilt force holds the load's moment about B: 10 g load_x / l1
    assert f10 - f0 == pytest.approx(10 * 9.81 * m.load_x / rig.geometry.tilt_pin_distance, rel=1e-9)


def test_no_load_max_speeds(rig):
    vh, vt = digtwin.max_speeds(rig)
    assert vh == pytest.approx(0.0592, abs=5e-5)
    assert vt == pytest.approx(0.2346, abs=5e-5)
    # at another supply, or another rated drop, the flow goes as the root of the drop (2.8):
    # the twelfth corpus's step runs measured 0.0415 m/s (rated at 140 bar) and 0.0835 m/s (140 bar supply)
    rated = rig.with_overrides({"horizontal.valve.rated_pressure_drop": "140 bar"})
    high = rig.with_overrides({"supply.pressure": "140 bar"})
    assert digtwin.max_speeds(rated)[0] == pytest.approx(vh / np.sqrt(2), rel=1e-12)
    assert digtwin.max_speeds(high)[0] == pytest.approx(vh * np.sqrt(2), rel=1e-12)
    assert digtwin.max_speeds(rated)[0] == pytest.approx(0.0415, rel=0.02)
    assert digtwin.max_speeds(high)[0] == pytest.approx(0.0835, rel=0.02)


def test_thesis_dynamic_masses_reproduce_app_a(rig):
    Mp, Mm = thesis_dynamic_masses(rig)
    assert Mp == pytest.approx(185.4, rel=0.005)       # App. A: Mp = 185.4 kg
    b = body(rig)
    assert Mm == pytest.approx(b.mass * b.lm1 ** 2 / (0.740 / np.cos(np.arctan(45 / 740))) ** 2)


def test_thesis_natural_frequency_against_the_fitted_tf(rig):
    # (2.30) with App. A's E = 1e9 Pa and Mp against c4 = 1.6e-5 of table 4.1 / App. A:
    # 1/sqrt(c4) = 250 rad/s (the seed's own model is consistent with its fit; the
    # calibrated rig reaches it with the dead volumes and the physical mass otherwise)
    w0 = thesis_natural_frequency(rig.with_overrides({"supply.bulk_modulus": "1 GPa"}), "horizontal", 185.4)
    assert w0 == pytest.approx(1 / np.sqrt(1.6e-5), rel=0.05)


def test_torque_balance_about_b(rig):
    """Independent derivation: moments about B and forces along the guide."""
    rng = np.random.default_rng(11)
    xp = rng.uniform(0, 0.4, 200)
    xm = rng.uniform(0, 0.284, 200)
    p = forward_pose(rig, xp, xm)
    b = body(rig)
    fh, ft = digtwin.static_forces(rig, xp, xm)
    rc = p.C - p.B
    u = np.stack([np.sin(p.phi), np.cos(p.phi)], axis=-1)
    torque_tilt = (rc[:, 0] * u[:, 1] - rc[:, 1] * u[:, 0]) * ft
    theta = p.psi - b.gamma
    torque_gravity = -b.mass * 9.81 * b.lm1 * np.sin(theta)
    np.testing.assert_allclose(torque_tilt + torque_gravity, 0.0, atol=1e-8)
    np.testing.assert_allclose(fh + ft * np.sin(p.phi), 0.0, atol=1e-8)   # along the guide


@settings(max_examples=50)
@given(st.floats(0.05, 0.35), st.floats(0.03, 0.25), st.floats(-1, 1), st.floats(-1, 1),
       st.floats(0.0, 20.0))
def test_virtual_work_along_random_motions(rig, xp0, xm0, a, b_, load):
    """Power of the static forces = rate of change of potential energy."""
    t = np.linspace(0.0, 1.0, 201)
    xp = xp0 + 0.04 * a * np.sin(2 * np.pi * t)
    xm = xm0 + 0.03 * b_ * np.sin(3 * np.pi * t + 0.3)
    vxp = 0.04 * a * 2 * np.pi * np.cos(2 * np.pi * t)
    vxm = 0.03 * b_ * 3 * np.pi * np.cos(3 * np.pi * t + 0.3)
    fh, ft = digtwin.static_forces(rig, xp, xm, load_mass=load)
    x1, psi = configuration(rig, xp, xm)
    bd = body(rig, load)
    V = potential_energy(bd, psi, rig.environment.gravity)
    power = fh * vxp + ft * vxm
    dVdt = np.gradient(V, t, edge_order=2)
    scale = np.abs(power).max() + 1e-9
    assert np.max(np.abs(power - dVdt)[2:-2]) < 1e-3 * scale + 1e-9


def test_dynamic_masses_from_kinetic_energy(rig):
    """1/2 v^T M_pistons v equals the kinetic energy computed from the coordinates."""
    rng = np.random.default_rng(5)
    xp = rng.uniform(0.01, 0.39, 30)
    xm = rng.uniform(0.01, 0.27, 30)
    v = rng.normal(size=(30, 2)) * 0.05
    Mq = piston_mass_matrix(rig, xp, xm)
    T_p = 0.5 * np.einsum("ni,nij,nj->n", v, Mq, v)
    h = 1e-7
    x1a, psia = configuration(rig, xp + h * v[:, 0], xm + h * v[:, 1])
    x1b, psib = configuration(rig, xp - h * v[:, 0], xm - h * v[:, 1])
    x1, psi = configuration(rig, xp, xm)
    T_q = kinetic_energy(body(rig), psi, (x1a - x1b) / (2 * h), (psia - psib) / (2 * h))
    np.testing.assert_allclose(T_p, T_q, rtol=1e-6)
    Mp, Mm = digtwin.dynamic_masses(rig, xp, xm)
    np.testing.assert_allclose(Mp, Mq[:, 0, 0])
    # at the start pose (phi = 0) moving B alone does not rotate the beam: Mp = m1 + m2
    Mp0, Mm0 = digtwin.dynamic_masses(rig, *start_pose(rig))
    assert Mp0 == pytest.approx(body(rig).mass + rig.masses.sledge_mass)
    # and the tilt actuator, perpendicular to the centre line, has lever arm l1 about B
    # (the seed's (3.5) divides by l3^2, |BC|, which is 0.4 % larger)
    assert Mm0 == pytest.approx(body(rig).inertia_pivot / 0.740 ** 2)


def test_natural_frequency_from_stiffness(rig):
    cyl = rig.horizontal.cylinder
    k = hydraulic_stiffness(rig, "horizontal", 0.2)
    V1 = cyl.dead_volume_1 + cyl.area * 0.2
    V2 = cyl.dead_volume_2 + cyl.area * 0.2
    assert k == pytest.approx(rig.supply.bulk_modulus * cyl.area ** 2 * (1 / V1 + 1 / V2))
    Mp, Mm = digtwin.dynamic_masses(rig, 0.2, 0.142)
    assert digtwin.natural_frequency(rig, "horizontal", 0.2, 0.142) == pytest.approx(np.sqrt(k / Mp))
