"""The workspace: area by an independent integral, containment, one-to-one map."""

import numpy as np
import pytest

import digtwin
from digtwin.kinematics import start_pose


def test_area_equals_the_integral_of_the_jacobian_determinant(rig):
    """Change of variables: area = integral over the piston rectangle of |det J|."""
    ws = digtwin.workspace(rig, n=400)
    g, w = np.polynomial.legendre.leggauss(24)
    Sp, Sm = rig.horizontal.cylinder.stroke, rig.tilt.cylinder.stroke
    xp = (g + 1) * Sp / 2
    xm = (g + 1) * Sm / 2
    XP, XM = np.meshgrid(xp, xm, indexing="ij")
    det = np.linalg.det(digtwin.jacobian(rig, XP, XM))
    area = np.sum(np.outer(w, w) * np.abs(det)) * Sp * Sm / 4
    assert ws.area == pytest.approx(area, rel=1e-4)


def test_map_is_one_to_one_inside_the_strokes(rig):
    xp, xm = np.meshgrid(np.linspace(0, 0.4, 60), np.linspace(0, 0.284, 60))
    det = np.linalg.det(digtwin.jacobian(rig, xp, xm))
    assert np.all(det > 0) or np.all(det < 0)


def test_contains(rig):
    ws = digtwin.workspace(rig)
    x0, y0 = digtwin.forward(rig, *start_pose(rig))
    assert ws.contains(x0 + 0.05, y0)
    assert not ws.contains(0.0, 0.0)
    assert not ws.contains(2.0, 0.0)
    # inside points of the piston rectangle map inside, the boundary's neighbours outside
    rng = np.random.default_rng(2)
    xp = rng.uniform(0.001, 0.399, 50)
    xm = rng.uniform(0.001, 0.283, 50)
    assert ws.contains(*digtwin.forward(rig, xp, xm)).all()
    b = ws.boundary
    centre = b.mean(axis=0)
    outside = b + 0.01 * (b - centre) / np.linalg.norm(b - centre, axis=1, keepdims=True)
    assert ws.contains(outside[:, 0], outside[:, 1]).mean() < 0.05


def test_limits_shrink_the_workspace(rig):
    full = digtwin.workspace(rig)
    c = rig.tilt.cylinder.cushion_length
    inner = digtwin.workspace(rig, limits=(0.01, 0.39, c, rig.tilt.cylinder.stroke - c))
    assert inner.area < full.area
    xmin, xmax, ymin, ymax = full.bounds()
    assert 0.6 < xmin < xmax < 1.3 and -0.7 < ymin < 0 < ymax < 0.5
