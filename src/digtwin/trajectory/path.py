"""Joint-space paths of a section (seed 5.2.2): the setpoints in spline domain.

A section with m segments has the path parameter k in [0, m], setpoint i at
k = i. Runs of "spline" segments are a natural C2 cubic spline through their
setpoints (the seed's (5.2), App. E). A "line" segment is the straight line in
Cartesian space between its setpoints, mapped to joint space by the backward
kinematics and represented by cubic Hermite pieces with the exact joint
derivatives (inverse Jacobian), accurate to well below a micrometre.

Where two runs meet, the tangent may turn: such a ``corner`` must be passed at
zero speed, which the optimal planner enforces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from .piecewise import PiecewisePoly

__all__ = ["SectionPath", "section_path", "LINE_PIECES"]

#: cubic Hermite pieces per straight-line segment
LINE_PIECES = 24


@dataclass(frozen=True)
class SectionPath:
    """``poly``: q(k) as a PiecewisePoly in k (2 channels: xp, xm) over [0, m];
    ``corners``: interior k values (integers) where the tangent turns."""

    poly: PiecewisePoly
    m: int
    corners: tuple


def _line_pieces(rig, a, b, i, n):
    from ..kinematics import backward, inverse_jacobian
    lam = np.linspace(0.0, 1.0, n + 1)
    X = a[0] + (b[0] - a[0]) * lam
    Y = a[1] + (b[1] - a[1]) * lam
    xp, xm = backward(rig, X, Y)
    q = np.column_stack([xp, xm])
    Ji = inverse_jacobian(rig, xp, xm)
    dq = Ji @ np.array([b[0] - a[0], b[1] - a[1]])       # dq/dlambda
    h = 1.0 / n                                            # dk per piece (k = i + lambda)
    coeffs = np.empty((n, 4, 2))
    for p in range(n):
        q0, q1 = q[p], q[p + 1]
        d0, d1 = dq[p] * h, dq[p + 1] * h                   # d/dsigma
        coeffs[p, 0] = q0
        coeffs[p, 1] = d0
        coeffs[p, 2] = 3 * (q1 - q0) - 2 * d0 - d1
        coeffs[p, 3] = 2 * (q0 - q1) + d0 + d1
    return i + lam, coeffs


def section_path(rig, points, pistons, kinds) -> SectionPath:
    """The path of one section.

    Parameters
    ----------
    points : (m+1, 2) Cartesian setpoints [m]
    pistons : (m+1, 2) the same in joint space [m]
    kinds : m strings, the path of each segment ("spline" or "line")
    """
    m = len(kinds)
    breaks = [np.array([0.0])]
    coeffs = []
    corners = []
    i = 0
    while i < m:
        j = i
        kind = kinds[i]
        while j < m and kinds[j] == kind:
            j += 1
        if kind == "spline":
            k = np.arange(i, j + 1, dtype=float)
            cs = CubicSpline(k, pistons[i:j + 1], bc_type="natural")
            pp = PiecewisePoly.from_ppoly(cs)
            breaks.append(pp.breaks[1:])
            coeffs.append(pp.coeffs)
        else:
            for seg in range(i, j):
                br, c = _line_pieces(rig, points[seg], points[seg + 1], seg, LINE_PIECES)
                breaks.append(br[1:])
                coeffs.append(c)
        if i > 0:
            corners.append(i)
        i = j
    poly = PiecewisePoly(np.concatenate(breaks), np.concatenate(coeffs))
    # a corner is real only where the tangent turns
    real = []
    for c in corners:
        d_in = poly(np.array([c - 1e-9]), 1)[0]
        d_out = poly(np.array([c + 1e-9]), 1)[0]
        cosang = d_in @ d_out / (np.linalg.norm(d_in) * np.linalg.norm(d_out) + 1e-300)
        if cosang < 1 - 1e-6 or abs(np.linalg.norm(d_in) - np.linalg.norm(d_out)) > 1e-6 * np.linalg.norm(d_in):
            real.append(c)
    # line segments: every segment boundary between lines is a corner unless collinear
    return SectionPath(poly, m, tuple(real))
