"""Joint-space paths of a section (seed 5.2.2): the setpoints in spline domain.

A section with m segments has the path parameter k in [0, m], setpoint i at
k = i. Runs of "spline" segments are a natural C2 cubic spline through their
setpoints (the seed's (5.2), App. E). A "line" segment is the straight line in
Cartesian space between its setpoints, mapped to joint space by the backward
kinematics at 24 points per segment. A run of lines joined by blends (below) is
one cubic spline in k through those samples, clamped at its ends to the exact
joint derivatives (inverse Jacobian): C2 in k, so the pistons' acceleration
q' s'' + q'' (ds/dt)^2 is continuous wherever the timing passes a knot at speed
(cubic Hermite pieces with the exact derivative at every knot, as before, were
within 1 nm of the line but stepped q'' at each knot: the optimal plan's
acceleration then stepped, a jerk without bound, up to 5 times what one 1 ms
sample allows at the jerk limit). The spline keeps within 0.32 um of the line
(the most over 40 random blended tasks, beside a blend taking 45 % of a short
line; mid-line far less).

Where two runs meet, or two straight lines meet at an angle, the tangent turns:
such a ``corner`` must be passed at zero speed, which the optimal planner
enforces. A corner between two lines at a dynamic setpoint that allows a
``blend`` is rounded instead: each line is cut back by the same distance d and a
quintic Hermite curve in Cartesian space joins the cut points, tangent to both
lines and with zero curvature where it meets them (C2 in Cartesian space, and in
k with the lines it joins, one spline with them), d the largest for which the
curve passes within the blend of the setpoint (and at most 45 % of either line). The corner is then passed at speed;
``blends`` reports each one's deviation from its setpoint.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from .piecewise import PiecewisePoly

__all__ = ["SectionPath", "section_path", "LINE_PIECES"]

#: cubic Hermite pieces per straight-line segment
LINE_PIECES = 24
#: cubic Hermite pieces per corner blend
BLEND_PIECES = 24
#: the share of a blend the rounded path uses (the rest: the joint-space path's cubic
#: pieces between the blend curve's samples depart from it by micrometres)
BLEND_MARGIN = 0.98


@dataclass(frozen=True)
class SectionPath:
    """``poly``: q(k) as a PiecewisePoly in k (2 channels: xp, xm) over [0, m];
    ``corners``: interior k values (integers) where the tangent turns (passed at
    rest); ``blends``: ``{k: (tolerance, deviation, k_in, k_out)}`` of the rounded
    corners [m], the curve between k_in and k_out."""

    poly: PiecewisePoly
    m: int
    corners: tuple
    blends: dict = field(default_factory=dict)


def _hermite_pieces(rig, X, dX, k):
    """Cubic Hermite pieces in k of the backward kinematics of a Cartesian curve given
    at the knots k (n+1,) by its points X (n+1, 2) and derivatives dX/dk (n+1, 2)."""
    from ..kinematics import backward, inverse_jacobian
    xp, xm = backward(rig, X[:, 0], X[:, 1])
    q = np.column_stack([xp, xm])
    Ji = inverse_jacobian(rig, xp, xm)
    dq = np.einsum("nij,nj->ni", Ji, dX)                     # dq/dk
    h = np.diff(k)[:, None]
    q0, q1, d0, d1 = q[:-1], q[1:], dq[:-1] * h, dq[1:] * h    # d/dsigma
    coeffs = np.stack([q0, d0, 3 * (q1 - q0) - 2 * d0 - d1, 2 * (q0 - q1) + d0 + d1], axis=1)
    return k, coeffs


def _blend_curve(C, u_in, u_out, d, L_in, L_out, sigma):
    """The blend of a corner C between lines of directions u_in, u_out (unit) and
    lengths L_in, L_out, cut back by d: the quintic Hermite from C - d u_in to
    C + d u_out with dX/dk of the lines (L u) and no curvature at its ends, at its
    parameter sigma in [0, 1]; returns (X, dX/dk) with k running over
    [i - d / L_in, i + d / L_out]."""
    span = d / L_in + d / L_out                       # its length in k
    p0, p1 = C - d * u_in, C + d * u_out
    m0, m1 = span * L_in * u_in, span * L_out * u_out  # dX/dsigma at the ends
    s = sigma[:, None]
    h0 = 1 - 10 * s ** 3 + 15 * s ** 4 - 6 * s ** 5
    h1 = s - 6 * s ** 3 + 8 * s ** 4 - 3 * s ** 5
    h3 = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    h4 = -4 * s ** 3 + 7 * s ** 4 - 3 * s ** 5
    g0 = -30 * s ** 2 + 60 * s ** 3 - 30 * s ** 4
    g1 = 1 - 18 * s ** 2 + 32 * s ** 3 - 15 * s ** 4
    g4 = -12 * s ** 2 + 28 * s ** 3 - 15 * s ** 4
    X = h0 * p0 + h1 * m0 + h3 * p1 + h4 * m1
    dX = (g0 * p0 + g1 * m0 - g0 * p1 + g4 * m1) / span
    return X, dX


def _blend_cut(C, u_in, u_out, tol, L_in, L_out):
    """The cut-back d whose blend passes within `tol` of C (the deviation is linear in
    d), at most 45 % of either line; returns (d, deviation)."""
    sig = np.linspace(0.0, 1.0, 401)
    X, _ = _blend_curve(np.zeros(2), u_in, u_out, 1.0, L_in, L_out, sig)
    dev1 = float(np.min(np.hypot(X[:, 0], X[:, 1])))
    # 2 % inside the blend: the path in joint space, cubic pieces through samples of
    # the curve, passes it within micrometres, not exactly
    d = min(BLEND_MARGIN * tol / max(dev1, 1e-12), 0.45 * L_in, 0.45 * L_out)
    return d, d * dev1


def _blend_half(rig, points, i, d, info_i, second: bool):
    """Hermite pieces of one half of the blend at corner i (cut back by d): the half
    before setpoint i (``second`` False) or after it."""
    _, _, k_in, k_out = info_i
    a, c, b = points[i - 1], points[i], points[i + 1]
    L_in, L_out = np.hypot(*(c - a)), np.hypot(*(b - c))
    mid = (i - k_in) / (k_out - k_in)               # setpoint i's place on the curve
    sig = np.linspace(mid, 1.0, BLEND_PIECES // 2 + 1) if second else np.linspace(0.0, mid, BLEND_PIECES // 2 + 1)
    X, dX = _blend_curve(c, (c - a) / L_in, (b - c) / L_out, d, L_in, L_out, sig)
    return _hermite_pieces(rig, X, dX, k_in + sig * (k_out - k_in))


def _c2_run(run):
    """One cubic spline in k through the knots of a run of Hermite pieces (lines joined by
    blends, C2 in Cartesian space), clamped to their first and last slopes: the same
    points, now C2 in k too. The Hermite pieces' second derivative steps at every knot,
    and the pistons' acceleration q' s'' + q'' (ds/dt)^2 with it, a jerk without bound
    at speed (the thirty-second corpus's steps of the optimal plan)."""
    k = np.concatenate([run[0][0][:1]] + [br[1:] for br, _ in run])
    c = np.concatenate([c for _, c in run])
    q = np.concatenate([c[:, 0], c[-1:, 0] + c[-1:, 1] + c[-1:, 2] + c[-1:, 3]])
    h0, h1 = k[1] - k[0], k[-1] - k[-2]
    slope0 = c[0, 1] / h0
    slope1 = (c[-1, 1] + 2 * c[-1, 2] + 3 * c[-1, 3]) / h1
    cs = CubicSpline(k, q, bc_type=((1, slope0), (1, slope1)))
    pp = PiecewisePoly.from_ppoly(cs)
    return pp.breaks, pp.coeffs


def _line_pieces(rig, X, dX, lam, i: int):
    """:func:`_hermite_pieces` of the straight line from task setpoint index i to i + 1;
    a line leaving the workspace is named by its setpoints (not by its samples)."""
    from ..errors import UnreachableError
    from .task import setpoint_number
    try:
        return _hermite_pieces(rig, X, dX, lam)
    except UnreachableError:
        from ..kinematics import backward
        for x, y in X:
            try:
                backward(rig, float(x), float(y))
            except UnreachableError as exc:
                why = str(exc).split(": ", 1)[-1]
                raise UnreachableError(
                    f"the straight line from setpoint {setpoint_number(i)} to setpoint {setpoint_number(i + 1)} "
                    f"leaves the workspace at (x={x:.6g}, y={y:.6g}) m: {why}; insert a setpoint there or make "
                    "the segment a spline") from None
        raise


def section_path(rig, points, pistons, kinds, blends=None, first: int = 0) -> SectionPath:
    """The path of one section.

    Parameters
    ----------
    points : (m+1, 2) Cartesian setpoints [m]
    pistons : (m+1, 2) the same in joint space [m]
    kinds : m strings, the path of each segment ("spline" or "line")
    blends : (m+1,) optional, the blend tolerance at each setpoint [m] (0: none); a
        corner between two lines at an interior setpoint with a blend is rounded
    first : the index in the task of points[0] (to name setpoints in errors)
    """
    points = np.asarray(points, float)
    m = len(kinds)
    blends = np.zeros(m + 1) if blends is None else np.asarray(blends, float)
    # the rounded corners: between two lines, with a blend, where the direction turns
    cut = np.zeros(m + 1)
    info = {}
    for i in range(1, m):
        if kinds[i - 1] == "line" and kinds[i] == "line" and blends[i] > 0:
            a, c, b = points[i - 1], points[i], points[i + 1]
            L_in, L_out = np.hypot(*(c - a)), np.hypot(*(b - c))
            u_in, u_out = (c - a) / L_in, (b - c) / L_out
            if u_in @ u_out < 1 - 1e-12:
                cut[i], dev = _blend_cut(c, u_in, u_out, blends[i], L_in, L_out)
                info[i] = (float(blends[i]), dev, i - cut[i] / L_in, i + cut[i] / L_out)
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
            run = []                               # the Hermite pieces of lines joined by blends
            for seg in range(i, j):
                a, b = points[seg], points[seg + 1]
                L = np.hypot(*(b - a))
                if seg in info:                    # the second half of the blend at seg
                    run.append(_blend_half(rig, points, seg, cut[seg], info[seg], second=True))
                k0 = seg + cut[seg] / L
                k1 = seg + 1 - cut[seg + 1] / L
                lam = np.linspace(k0, k1, LINE_PIECES + 1)
                X = a + np.outer(lam - seg, b - a)
                dX = np.tile(b - a, (lam.size, 1))
                run.append(_line_pieces(rig, X, dX, lam, first + seg))
                if seg + 1 in info:                # the first half of the blend at seg + 1
                    run.append(_blend_half(rig, points, seg + 1, cut[seg + 1], info[seg + 1], second=False))
                else:                              # the run ends at a corner (or the section's end)
                    br, c = _c2_run(run)
                    breaks.append(br[1:])
                    coeffs.append(c)
                    run = []
                if seg > i and seg not in info:
                    corners.append(seg)            # two lines meet: a corner unless collinear
        if i > 0:
            corners.append(i)
        i = j
    poly = PiecewisePoly(np.concatenate(breaks), np.concatenate(coeffs))
    # a corner is real only where the tangent turns
    real = []
    for c in sorted(corners):
        d_in = poly(np.array([c - 1e-9]), 1)[0]
        d_out = poly(np.array([c + 1e-9]), 1)[0]
        cosang = d_in @ d_out / (np.linalg.norm(d_in) * np.linalg.norm(d_out) + 1e-300)
        if cosang < 1 - 1e-6 or abs(np.linalg.norm(d_in) - np.linalg.norm(d_out)) > 1e-6 * np.linalg.norm(d_in):
            real.append(c)
    return SectionPath(poly, m, tuple(real), info)
