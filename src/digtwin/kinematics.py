"""Kinematics: piston positions <-> end-effector, Jacobians, start pose.

Frame (global, SI): origin on the guide line straight above the swivel A,
x horizontal towards the end-effector side, y up. Then

* A = (0, -d), the tilt actuator's swivel (``geometry.swivel_depth`` = d);
* B = (-x1, 0), the pivot on the linear guide, x1 = x1_max - xp (4.16);
* psi is the angle of the beam's centre line from the vertical (+y towards +x);
  the seed's generalised coordinate is theta = psi - gamma (3.10), the angle of
  the line B -> centre of gravity; the beam is level at psi = pi/2;
* C = B + l3 (sin(psi + alpha), cos(psi + alpha)), the tilt pin, l1 along the
  centre line and ``tilt_pin_offset`` below it;
* L = B + l (sin psi, cos psi), the end-effector ("bucket");
* phi is the tilt actuator's angle from the vertical, positive leaning towards +x
  (C.2); x2 = |AC| = tilt_length_retracted + xm.

This reproduces App. B of the seed: L = (-x1 + l sin(theta + gamma),
l cos(theta + gamma)), and the start pose (4.17) at L = (0.75, 0) m.
All functions broadcast over NumPy arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._args import real_array, require_rig
from .errors import ParameterError, UnreachableError

__all__ = ["Pose", "forward", "forward_pose", "backward", "jacobian", "inverse_jacobian",
           "configuration", "pistons", "joint_jacobian", "start_pose", "check_strokes",
           "mechanism_constants"]

_TOL = 1e-12  # m: rounding allowance at the stroke ends


def mechanism_constants(rig):
    """``(l, l1, l3, alpha, d, x1_max, x2_0)`` of the rig's geometry [m, rad]."""
    g = rig.geometry
    alpha = np.arctan2(g.tilt_pin_offset, g.tilt_pin_distance)
    l3 = np.hypot(g.tilt_pin_distance, g.tilt_pin_offset)
    return (g.beam_length, g.tilt_pin_distance, float(l3), float(alpha), g.swivel_depth,
            g.x1_max, g.tilt_length_retracted)


@dataclass(frozen=True)
class Pose:
    """A configuration of the mechanism (arrays or floats, SI).

    ``x, y``: end-effector L; ``psi``: centre line from vertical; ``beam_angle``:
    centre line above horizontal (pi/2 - psi); ``phi``: tilt actuator from
    vertical; ``x1, x2``: |A..B| horizontally and |AC|; ``A, B, C, L``: points,
    each an array of shape (..., 2).
    """

    xp: np.ndarray
    xm: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    beam_angle: np.ndarray
    phi: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    L: np.ndarray


def _out(*arrays):
    """Return 0-d results as floats, others as arrays."""
    res = tuple(float(a) if np.ndim(a) == 0 else a for a in arrays)
    return res if len(res) > 1 else res[0]


def _first_bad(mask) -> int | None:
    idx = np.flatnonzero(np.atleast_1d(mask))
    return int(idx[0]) if idx.size else None


def _at(arr, i):
    """Element `i` of `arr` in C order (the flat index :func:`_first_bad` gives)."""
    return float(np.ravel(arr)[i])


def _index_text(n: int, i: int, shape=None) -> str:
    """Which element of an array (or of a CLI comma list): its index, from 0 (a tuple
    for an array of more than one dimension)."""
    if n <= 1:
        return ""
    if shape is not None and len(shape) > 1:
        return f" at index {tuple(int(k) for k in np.unravel_index(i, shape))}"
    return f" at index {i}"


def _broadcast(a, b, na: str, nb: str):
    """`a` and `b` of one shape, or one of them a single number spread over the other's: no
    other broadcasting (an n x 1 column beside an n-long one would make n^2 poses)."""
    if a.shape != b.shape and a.size != 1 and b.size != 1:
        raise ParameterError(f"{na} (shape {a.shape}) and {nb} (shape {b.shape}) must have the same shape "
                             "(or one be a single number)")
    return np.broadcast_arrays(a, b)


def check_strokes(rig, xp, xm, what: str = "pistons") -> None:
    """Raise UnreachableError unless 0 <= xp <= Sp and 0 <= xm <= Sm everywhere; returns
    (xp, xm) as broadcast float arrays (SI; a string may carry a unit)."""
    require_rig(rig)
    xp, xm = _broadcast(real_array(xp, "xp", "m"), real_array(xm, "xm", "m"), "xp", "xm")
    n = xp.size
    for name, val, stroke in (("horizontal piston xp", xp, rig.horizontal.cylinder.stroke),
                              ("tilt piston xm", xm, rig.tilt.cylinder.stroke)):
        bad = ~np.isfinite(val) | (val < -_TOL) | (val > stroke + _TOL)
        i = _first_bad(bad)
        if i is not None:
            v = float(_at(val, i))
            why = "is outside its stroke" if np.isfinite(v) else "is not finite (a number within its stroke is)"
            raise UnreachableError(
                f"{what}{_index_text(n, i, np.shape(xp))} (xp={_at(xp, i):.10g}, xm={_at(xm, i):.10g}) m: "
                f"{name} = {v!r} m {why} [0, {stroke:g}] m")
    return xp, xm


def configuration(rig, xp, xm):
    """Piston positions -> ``(x1, psi)``, the mechanism's coordinates.

    Raises UnreachableError when the pistons are outside their strokes.
    """
    xp, xm = check_strokes(rig, xp, xm)
    return _configuration(rig, xp, xm)


def _configuration(rig, xp, xm):
    l, l1, l3, alpha, d, x1max, x20 = mechanism_constants(rig)
    x1 = x1max - xp
    x2 = x20 + xm
    e2 = x1 * x1 + d * d
    e = np.sqrt(e2)
    cosb = (e2 + l3 * l3 - x2 * x2) / (2.0 * e * l3)
    bad = np.abs(cosb) > 1.0
    i = _first_bad(bad)
    if i is not None:
        raise UnreachableError(
            f"pistons (xp={_at(xp, i):.6g}, xm={_at(xm, i):.6g}) m cannot be assembled: "
            f"|AC| = {_at(x2, i):.6g} m is outside [{abs(_at(e, i) - l3):.6g}, {_at(e, i) + l3:.6g}] m")
    beta = np.arccos(cosb)                 # angle at B between BA and BC (3.7)
    psi_c = np.arctan2(x1, -d) - beta      # direction of BC from vertical
    return x1, psi_c - alpha


def pistons(rig, x1, psi):
    """``(x1, psi)`` -> piston positions ``(xp, xm)`` (no stroke check)."""
    l, l1, l3, alpha, d, x1max, x20 = mechanism_constants(rig)
    x1 = np.asarray(x1, float)
    psi = np.asarray(psi, float)
    cx = -x1 + l3 * np.sin(psi + alpha)
    cy = l3 * np.cos(psi + alpha) + d
    return x1max - x1, np.hypot(cx, cy) - x20


def tilt_angle(rig, x1, psi):
    """phi, the tilt actuator's angle from vertical (C.2), for ``(x1, psi)``."""
    l, l1, l3, alpha, d, x1max, x20 = mechanism_constants(rig)
    return np.arctan2(-x1 + l3 * np.sin(psi + alpha), l3 * np.cos(psi + alpha) + d)


def joint_jacobian(rig, x1, psi):
    r"""d(xp, xm)/d(x1, psi), shape (..., 2, 2).

    .. math::
        J = \begin{bmatrix} -1 & 0 \\ -\sin\phi & l_3 \sin(\phi - \psi - \alpha) \end{bmatrix}

    Its transpose maps the piston forces to generalised forces (virtual work).
    """
    l, l1, l3, alpha, d, x1max, x20 = mechanism_constants(rig)
    x1, psi = np.broadcast_arrays(np.asarray(x1, float), np.asarray(psi, float))
    phi = tilt_angle(rig, x1, psi)
    J = np.zeros(x1.shape + (2, 2))
    J[..., 0, 0] = -1.0
    J[..., 1, 0] = -np.sin(phi)
    J[..., 1, 1] = l3 * np.sin(phi - psi - alpha)
    return J


def forward_pose(rig, xp, xm) -> Pose:
    """Piston positions -> the full :class:`Pose`. Raises UnreachableError outside the strokes."""
    xp, xm = check_strokes(rig, xp, xm)
    x1, psi = configuration(rig, xp, xm)
    l, l1, l3, alpha, d, x1max, x20 = mechanism_constants(rig)
    B = np.stack([-x1, np.zeros_like(x1)], axis=-1)
    A = np.broadcast_to(np.array([0.0, -d]), B.shape).copy()
    C = B + l3 * np.stack([np.sin(psi + alpha), np.cos(psi + alpha)], axis=-1)
    L = B + l * np.stack([np.sin(psi), np.cos(psi)], axis=-1)
    phi = np.arctan2(C[..., 0] - A[..., 0], C[..., 1] - A[..., 1])
    return Pose(xp=xp, xm=xm, x=L[..., 0], y=L[..., 1], psi=psi, beam_angle=np.pi / 2 - psi,
                phi=phi, x1=x1, x2=x20 + xm, A=A, B=B, C=C, L=L)


def forward(rig, xp, xm):
    """Piston positions ``(xp, xm)`` [m] -> end-effector ``(x, y)`` [m].

    Raises UnreachableError when a piston is outside its stroke.
    """
    x1, psi = configuration(rig, xp, xm)
    l = rig.geometry.beam_length
    return _out(-x1 + l * np.sin(psi), l * np.cos(psi))


def backward(rig, x, y):
    """End-effector ``(x, y)`` [m] -> piston positions ``(xp, xm)`` [m].

    Raises UnreachableError, naming the point (and its index for arrays) and
    the limit it breaks, when the point is outside the workspace.
    """
    require_rig(rig)
    x, y = _broadcast(real_array(x, "x", "m"), real_array(y, "y", "m"), "x", "y")
    n = x.size
    l = rig.geometry.beam_length
    bad = ~(np.isfinite(x) & np.isfinite(y))
    i = _first_bad(bad)
    if i is not None:
        raise UnreachableError(f"point{_index_text(n, i, np.shape(x))} (x={_at(x, i)}, y={_at(y, i)}) m is not finite")
    bad = np.abs(y) > l
    i = _first_bad(bad)
    if i is not None:
        raise UnreachableError(f"point{_index_text(n, i, np.shape(x))} (x={_at(x, i):.6g}, y={_at(y, i):.6g}) m is "
                               f"unreachable: |y| exceeds the beam length {l:g} m")
    psi = np.arccos(y / l)
    x1 = l * np.sin(psi) - x
    xp, xm = pistons(rig, x1, psi)
    for name, val, stroke in (("horizontal piston xp", xp, rig.horizontal.cylinder.stroke),
                              ("tilt piston xm", xm, rig.tilt.cylinder.stroke)):
        bad = (val < -_TOL) | (val > stroke + _TOL)
        i = _first_bad(bad)
        if i is not None:
            side = "below 0" if _at(val, i) < 0 else f"above its stroke {stroke:g} m"
            raise UnreachableError(
                f"point{_index_text(n, i, np.shape(x))} (x={_at(x, i):.6g}, y={_at(y, i):.6g}) m is outside the "
                f"workspace: it needs {name} = {_at(val, i):.6g} m, {side}")
    return _out(np.clip(xp, 0.0, rig.horizontal.cylinder.stroke), np.clip(xm, 0.0, rig.tilt.cylinder.stroke))


def _cartesian_jacobian_q(rig, x1, psi):
    """d(x, y)/d(x1, psi), shape (..., 2, 2)."""
    l = rig.geometry.beam_length
    x1, psi = np.broadcast_arrays(np.asarray(x1, float), np.asarray(psi, float))
    J = np.zeros(x1.shape + (2, 2))
    J[..., 0, 0] = -1.0
    J[..., 0, 1] = l * np.cos(psi)
    J[..., 1, 1] = -l * np.sin(psi)
    return J


def jacobian(rig, xp, xm):
    """d(x, y)/d(xp, xm) at piston positions, shape (..., 2, 2) (analytic)."""
    x1, psi = configuration(rig, xp, xm)
    return _cartesian_jacobian_q(rig, x1, psi) @ np.linalg.inv(joint_jacobian(rig, x1, psi))


def inverse_jacobian(rig, xp, xm):
    """d(xp, xm)/d(x, y) at piston positions, shape (..., 2, 2) (analytic)."""
    x1, psi = configuration(rig, xp, xm)
    return joint_jacobian(rig, x1, psi) @ np.linalg.inv(_cartesian_jacobian_q(rig, x1, psi))


def start_pose(rig):
    """The start pose (4.17) as piston positions ``(xp, xm)``: beam level, tilt actuator
    perpendicular to it.

    With the beam level (psi = pi/2) the tilt actuator is perpendicular to it when C
    lies straight above A, i.e. x1 = l1, so xp = x1_max - l1 (3.9). Raises
    ParameterError when that pose is outside the strokes.
    """
    require_rig(rig)
    g = rig.geometry
    xp = g.x1_max - g.tilt_pin_distance
    if not (-_TOL <= xp <= rig.horizontal.cylinder.stroke + _TOL):
        raise ParameterError(
            f"the start pose (beam level, tilt actuator perpendicular) needs horizontal piston "
            f"xp = geometry.x1_max - geometry.tilt_pin_distance = {xp:.6g} m, outside its stroke "
            f"[0, {rig.horizontal.cylinder.stroke:g}] m")
    _, xm = pistons(rig, g.tilt_pin_distance, np.pi / 2)
    xm = float(xm)
    if not (-_TOL <= xm <= rig.tilt.cylinder.stroke + _TOL):
        raise ParameterError(
            f"the start pose (beam level, tilt actuator perpendicular) needs tilt piston "
            f"xm = {xm:.6g} m, outside its stroke [0, {rig.tilt.cylinder.stroke:g}] m: check "
            f"geometry.swivel_depth and geometry.tilt_length_retracted")
    return float(xp), xm
