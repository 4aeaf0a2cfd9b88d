"""Kinematics against the seed's reference pose, round trips, Jacobians."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import digtwin
from digtwin.errors import UnreachableError
from digtwin.kinematics import configuration, forward_pose, joint_jacobian, start_pose

unit_floats = arrays(np.float64, 100, elements=st.floats(0.0, 1.0))


def test_start_pose_of_the_seed(rig):
    # (4.17) + 3.6.3: xp = 0.02 m, beam level, tilt actuator perpendicular -> L = (0.75, 0)
    xp, xm = start_pose(rig)
    assert xp == pytest.approx(0.02, abs=1e-12)
    p = forward_pose(rig, xp, xm)
    assert (p.x, p.y) == (pytest.approx(0.75, abs=1e-3), pytest.approx(0.0, abs=1e-3))
    assert p.beam_angle == pytest.approx(0.0, abs=1e-12)           # level
    assert p.phi == pytest.approx(0.0, abs=1e-12)                  # tilt actuator vertical
    # perpendicular to the beam: AC . centre line = 0
    ac = p.C - p.A
    assert ac @ np.array([np.sin(p.psi), np.cos(p.psi)]) == pytest.approx(0.0, abs=1e-12)
    # near mid-stroke, as reconstructed
    assert abs(xm - rig.tilt.cylinder.stroke / 2) < 0.01


def test_forward_matches_the_seed_appendix_b_formulas(rig):
    """App. B written out literally (the thesis's own script, theta and gamma included)."""
    g = rig.geometry
    d, l, l3 = g.swivel_depth, g.beam_length, np.hypot(g.tilt_pin_distance, g.tilt_pin_offset)
    alpha = np.arctan(0.045 / 0.740)
    zx, zy = rig.masses.beam_cog_x, rig.masses.beam_cog_y
    gamma = np.arctan(zy / zx)
    rng = np.random.default_rng(7)
    xp = rng.uniform(0, 0.4, 50)
    xm = rng.uniform(0, 0.284, 50)
    x1 = g.x1_max - xp
    x2 = g.tilt_length_retracted + xm
    delta = np.arctan(x1 / d)
    e = x1 / np.sin(delta)
    beta = np.arccos((e ** 2 + l3 ** 2 - x2 ** 2) / (2 * e * l3))
    theta = np.pi - delta - beta - alpha - gamma
    lam = np.arccos((e ** 2 + x2 ** 2 - l3 ** 2) / (2 * e * x2))
    phi_seed = lam - delta
    Lx = -x1 + l * np.sin(theta + gamma)
    Ly = l * np.cos(theta + gamma)
    p = forward_pose(rig, xp, xm)
    np.testing.assert_allclose(p.x, Lx, atol=1e-12)
    np.testing.assert_allclose(p.y, Ly, atol=1e-12)
    np.testing.assert_allclose(p.psi, theta + gamma, atol=1e-12)
    # the seed measures phi the other way round (from AB's side); |phi| agrees via (C.2)
    np.testing.assert_allclose(np.tan(p.phi), (l3 * np.sin(theta + alpha + gamma) - x1)
                               / (d + l3 * np.cos(theta + alpha + gamma)), atol=1e-12)
    assert np.all(np.isfinite(phi_seed))


@settings(max_examples=100)
@given(unit_floats, unit_floats)
def test_forward_then_backward_round_trip(rig, u, v):
    # 100 examples x 100 poses = 10,000 random reachable poses
    xp = u * rig.horizontal.cylinder.stroke
    xm = v * rig.tilt.cylinder.stroke
    x, y = digtwin.forward(rig, xp, xm)
    xp2, xm2 = digtwin.backward(rig, x, y)
    np.testing.assert_allclose(xp2, xp, atol=1e-9, rtol=0)
    np.testing.assert_allclose(xm2, xm, atol=1e-9, rtol=0)


@settings(max_examples=30)
@given(arrays(np.float64, 20, elements=st.floats(0.01, 0.99)),
       arrays(np.float64, 20, elements=st.floats(0.01, 0.99)))
def test_jacobian_matches_central_differences(rig, u, v):
    xp = u * rig.horizontal.cylinder.stroke
    xm = v * rig.tilt.cylinder.stroke
    J = digtwin.jacobian(rig, xp, xm)
    h = 1e-6
    fd = np.empty_like(J)
    for k, (dxp, dxm) in enumerate(((h, 0.0), (0.0, h))):
        xa, ya = digtwin.forward(rig, xp + dxp, xm + dxm)
        xb, yb = digtwin.forward(rig, xp - dxp, xm - dxm)
        fd[..., 0, k] = (xa - xb) / (2 * h)
        fd[..., 1, k] = (ya - yb) / (2 * h)
    scale = np.abs(J).max(axis=(-1, -2), keepdims=True)
    np.testing.assert_array_less(np.abs(J - fd) / scale, 1e-6)
    Ji = digtwin.inverse_jacobian(rig, xp, xm)
    np.testing.assert_allclose(J @ Ji, np.broadcast_to(np.eye(2), J.shape), atol=1e-10)


def test_joint_jacobian_matches_central_differences(rig):
    from digtwin.kinematics import pistons
    rng = np.random.default_rng(3)
    x1 = rng.uniform(0.4, 0.75, 40)
    psi = rng.uniform(1.3, 1.9, 40)
    J = joint_jacobian(rig, x1, psi)
    h = 1e-6
    for k, (a, b) in enumerate(((h, 0), (0, h))):
        pa = np.array(pistons(rig, x1 + a, psi + b))
        pb = np.array(pistons(rig, x1 - a, psi - b))
        np.testing.assert_allclose(J[..., :, k], ((pa - pb) / (2 * h)).T, atol=1e-8)


def test_scalar_in_scalar_out(rig):
    x, y = digtwin.forward(rig, 0.1, 0.1)
    assert isinstance(x, float) and isinstance(y, float)
    xp, xm = digtwin.backward(rig, x, y)
    assert isinstance(xp, float)


@pytest.mark.parametrize("x, y, words", [
    (2.0, 0.0, ["(x=2, y=0)", "xp", "above its stroke"]),
    (0.2, 0.0, ["xp", "below 0"]),
    (0.9, 2.0, ["|y| exceeds", "1.49"]),
    (1.1, 0.25, ["xm", "above its stroke"]),
    (float("nan"), 0.0, ["not finite"]),
])
def test_unreachable_points_are_named(rig, x, y, words):
    with pytest.raises(UnreachableError) as info:
        digtwin.backward(rig, x, y)
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)
    assert isinstance(info.value, ValueError)


def test_unreachable_point_in_an_array_names_its_index(rig):
    with pytest.raises(UnreachableError, match=r"point at index 2 \(x=2"):
        digtwin.backward(rig, [0.8, 0.9, 2.0], [0.0, 0.0, 0.0])


@pytest.mark.parametrize("xp, xm, words", [
    (-0.01, 0.1, ["horizontal piston xp = -0.01", "[0, 0.4]"]),
    (0.1, 0.3, ["tilt piston xm = 0.3", "[0, 0.284]"]),
    (np.nan, 0.1, ["xp = nan"]),
])
def test_pistons_outside_their_strokes(rig, xp, xm, words):
    with pytest.raises(UnreachableError) as info:
        digtwin.forward(rig, xp, xm)
    for w in words:
        assert w in str(info.value), (w, str(info.value))


def test_configuration_and_pistons_are_inverse(rig):
    from digtwin.kinematics import pistons
    xp = np.linspace(0, 0.4, 9)
    xm = np.linspace(0, 0.284, 9)
    x1, psi = configuration(rig, xp, xm)
    np.testing.assert_allclose(np.array(pistons(rig, x1, psi)), np.array([xp, xm]), atol=1e-12)
