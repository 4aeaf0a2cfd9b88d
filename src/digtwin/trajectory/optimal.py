r"""The minimum-time planner: time-optimal timing along the path under velocity,
acceleration and jerk limits of both pistons.

1. **Velocity and acceleration: time-optimal profile** (the problem TOPP-RA
   solves). Along a section's path q(s) the timing is x(s) = (ds/dt)^2 with the
   path acceleration u = d^2s/dt^2 constant on each interval of a grid in s
   (x_{i+1} = x_i + 2 ds u_i). Per piston,

   .. math:: \dot q = q' \dot s,\qquad \ddot q = q' u + q'' x

   so |q_dot| <= v bounds x and |q_ddot| <= a is linear in (x, u) at both ends of
   every interval. A backward pass finds the largest x from which the section can
   still stop in time (bisection on each interval's two-variable feasibility), a
   forward pass accelerates as hard as that allows (reachability analysis, as in
   TOPP-RA). Compiled with numba.
2. **Jerk**: the timing s(t) of that profile (piecewise quadratic: constant path
   acceleration on each grid interval) is averaged over a moving window of length
   tau = max over pistons of a/j (an FIR jerk limiter, as in motion controllers:
   Biagiotti & Melchiorri, "FIR filters for online trajectory planning with time- and
   frequency-domain specifications", Control Engineering Practice 20, 2012),
   exactly: the average of ds/dt over [t - tau, t] is (s(t) - s(t - tau)) / tau,
   so the averaged timing is the moving average of s(t) itself, a C^2 piecewise cubic
   (:mod:`digtwin.trajectory.timing`). The distance is kept, the path acceleration is
   averaged too, and a step of it by a becomes a ramp of slope a / tau = j: for a
   move between two rests that reaches its speed limit this is the jerk-limited
   optimum (a double-S), tau longer than the velocity + acceleration optimum. Where a
   limit is still exceeded (the jerk by the path's curvature or by a reversal of the
   path acceleration, the velocity or acceleration where the average runs above a dip
   of the profile), the path speed is capped locally, the cap smoothed (a cap with
   steps would make the path acceleration jump at its edges), and the profile planned
   again, a few passes; the best pass is kept.
3. **The pistons' trajectory is the path composed with the timing**, q(s(t)),
   exactly: degree-9 pieces in time, split where s(t) crosses a knot of the path, so
   every point of the path, the setpoints among them, is passed exactly. Its limits
   are then checked exactly (a compiled branch and bound on the pieces' Bernstein
   enclosures: :mod:`digtwin.trajectory.piecewise`), and a uniform time scaling per
   piece makes the most critical one exactly active.
4. **A double-S of the path parameter** is tried on every piece as well (seven
   phases of constant path jerk; Biagiotti & Melchiorri 2008, sec. 3.4), its limits
   from the path's largest slopes and a few shapes, scaled exactly likewise; it is
   kept where it is faster: on a straight line in joint space it is the jerk-limited
   optimum, and on short gently curved pieces it beats the averaged profile.

Planning time: the hot steps (the profile, the composition, the moving average, the
samples of the jerk iteration, the double-S estimates and the exact extrema) are
compiled kernels on arrays; the grid has 100 intervals per segment but at most
1000 per piece. On the dig task it plans in about half TOPP-RA's time, 50 setpoints
on an ellipse in about 30 ms (``digtwin bench plan``).

What holds for the jerk: it is bounded by its limit everywhere, and it is
piecewise continuous, with steps where a path-acceleration ramp begins or ends (a
jerk-limited time-optimal timing is bang-bang in the jerk: the reference of
:mod:`digtwin.trajectory.jerk_reference` steps too), at the rest points among them,
where it steps from 0 to up to its limit.

Dynamic setpoints are passed at speed; a corner of the path (where a straight
line meets another segment at an angle) is passed at rest, unless it is between
two lines at a setpoint with a ``blend``: then it is rounded within it (see
:mod:`digtwin.trajectory.path`), passed at speed, and its deviation verified on
the final trajectory (``info["blends"]``: each with its ``setpoint`` number, counted
from 1 as in the task file, and its ``index`` in ``task.setpoints``; ``info
["stops_at_corners"]``: the setpoint numbers of the corners passed at rest).
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit
from scipy.ndimage import minimum_filter1d, uniform_filter1d

from ..errors import PlanningError
from .path import section_path
from .piecewise import PiecewisePoly
from .task import setpoint_number
from .timing import compose, double_s_phases, double_s_timing, fir_timing, interval_times, times_at
from .trajectory import (Trajectory, blend_deviation, check_trajectory, critical_factor, position_violation,
                         utilisation)

__all__ = ["plan_optimal", "topp_profile", "GRID_PER_SEGMENT"]

#: grid intervals in s per path segment (setpoint to setpoint)
GRID_PER_SEGMENT = 100
#: but at most this many per piece (rest to rest): at 1000 a piece of many short
#: segments (50 setpoints on an ellipse, 7.5 s) is resolved every 7.5 ms, finer than
#: the dig task's sections (about 17 ms) and far finer than the jerk's averaging window
#: (100 ms); 100 per segment there took 5x longer to plan and came out 1 % slower
#: (7.64 s against 7.56 s); yet never fewer than MIN_GRID_PER_SEGMENT a segment (998
#: setpoints on a circle, on 1000 intervals, took 6213 s: the jerk between the grid
#: points went unseen until the exact check; on 4 a segment 27 s)
MAX_GRID_PER_PIECE = 1000
MIN_GRID_PER_SEGMENT = 4
#: passes of the jerk iteration (local slow-downs where the jerk exceeds its limit)
_JERK_ITERATIONS = 6
#: half-width of the smoothing of a local slow-down [grid points]
_CAP_SPAN = 5
#: shortest averaging window [s] (a jerk limit that cannot bind still gets a finite one)
MIN_WINDOW = 1e-3


@njit(cache=True)
def _u_range(i, x, cu, cx, a, ds, xnext_max):
    """Feasible [lo, hi] of u on interval i at speed x (lo > hi: infeasible)."""
    lo = -x / (2.0 * ds)                       # x_{i+1} >= 0
    hi = (xnext_max - x) / (2.0 * ds)          # x_{i+1} <= its bound
    for k in range(cu.shape[1]):
        c = cu[i, k]
        rest = cx[i, k] * x
        bound = a[k]
        if c > 1e-15:
            lo = max(lo, (-bound - rest) / c)
            hi = min(hi, (bound - rest) / c)
        elif c < -1e-15:
            lo = max(lo, (bound - rest) / c)
            hi = min(hi, (-bound - rest) / c)
        elif abs(rest) > bound:
            return 1.0, -1.0
    return lo, hi


@njit(cache=True)
def _topp(ds, xv, cu, cx, a):
    """Backward (controllable) and forward (greedy) passes; returns x at the grid."""
    N = ds.shape[0]
    K = np.empty(N + 1)
    K[N] = 0.0
    for i in range(N - 1, -1, -1):
        top = xv[i]
        lo, hi = _u_range(i, top, cu, cx, a, ds[i], K[i + 1])
        if lo <= hi:
            K[i] = top
            continue
        a_lo, a_hi = 0.0, top
        lo, hi = _u_range(i, 0.0, cu, cx, a, ds[i], K[i + 1])
        if lo > hi:
            K[i] = 0.0
            continue
        for _ in range(60):
            mid = 0.5 * (a_lo + a_hi)
            lo, hi = _u_range(i, mid, cu, cx, a, ds[i], K[i + 1])
            if lo <= hi:
                a_lo = mid
            else:
                a_hi = mid
        K[i] = a_lo
    x = np.empty(N + 1)
    x[0] = 0.0
    for i in range(N):
        lo, hi = _u_range(i, x[i], cu, cx, a, ds[i], K[i + 1])
        u = hi if hi >= lo else lo
        x[i + 1] = min(max(x[i] + 2.0 * ds[i] * u, 0.0), K[i + 1])
    x[N] = 0.0
    return x


def topp_profile(poly, k0: float, k1: float, limits, n: int, cap=None, derivs=None):
    """Time-optimal (velocity + acceleration) profile x = (ds/dt)^2 over [k0, k1] on
    `n` grid intervals, rest to rest; returns (s, x). `cap` (n+1,) optionally bounds
    x further (the jerk iteration's local slow-downs); `derivs` the path's first and
    second derivatives on the grid, if known already."""
    s = np.linspace(k0, k1, n + 1)
    d1, d2 = poly.derivatives(s, (1, 2)) if derivs is None else derivs
    ds = np.diff(s)
    with np.errstate(divide="ignore"):
        xv = np.min((limits.velocity[None, :] / np.abs(d1)) ** 2, axis=1)
    xv = np.minimum(xv, 1e8)
    if cap is not None:
        xv = np.minimum(xv, cap)
    xv[0] = xv[-1] = 0.0
    # constraints on interval i: cu u + cx x_i in [-a, a], at both of its ends
    cu = np.empty((n, 4))
    cx = np.empty((n, 4))
    for j in range(2):
        cu[:, 2 * j] = d1[:-1, j]
        cx[:, 2 * j] = d2[:-1, j]
        cu[:, 2 * j + 1] = d1[1:, j] + 2 * ds * d2[1:, j]
        cx[:, 2 * j + 1] = d2[1:, j]
    a = np.repeat(limits.acceleration, 2)
    return s, _topp(ds, xv, cu, cx, a)


def _scaled_utilisation(u: dict, nu: float, t_offset: float) -> dict:
    """A sub-trajectory's utilisation after the time scaling t -> nu t, shifted by t_offset:
    derivatives of order r scale by nu^-r (exact)."""
    from .trajectory import ORDERS
    out = {}
    for name, order in ORDERS.items():
        out[name] = {a: {"max": d["max"] / nu ** order, "limit": d["limit"],
                         "utilisation": d["utilisation"] / nu ** order, "t": t_offset + nu * d["t"]}
                     for a, d in u[name].items()}
    return out


def _check_path_limits(poly, limits, a, b, setpoints):
    """The section's path (in k) must stay within the position limits: the seed's known
    failure is spline overshoot between close setpoints; a straight line may also leave
    the workspace."""
    bad = position_violation(poly, limits)
    if bad is not None:
        name, val, at, bound, side = bad
        i = a + int(np.floor(at))
        j = min(i + 1, b)
        why = ("the straight line leaves the workspace; insert a setpoint there or make the segment a "
               "spline") if setpoints[j].path == "line" else ("the spline overshoots; insert a setpoint "
                                                               "there or move the neighbouring ones apart")
        raise PlanningError(
            f"the path takes the {name} piston to {val:.6g} m, {side} {bound:.6g} m, between setpoints "
            f"{setpoint_number(i)} and {setpoint_number(j)}: {why}")


def _sampled_factor(path, timing: PiecewisePoly, lim, n: int = 400) -> float:
    """The time scaling that would make `timing` meet every limit, from `n` samples (a
    cheap estimate to choose between timings; the exact check comes after)."""
    lims = np.array([lim.velocity, lim.acceleration, lim.jerk], float)
    return float(_sampled_factor_kernel(timing.breaks, np.ascontiguousarray(timing.coeffs[:, :, 0]), path.poly.breaks,
                                        np.ascontiguousarray(path.poly.coeffs), lims, n))


@njit(cache=True)
def _chain_top(s, sd, sdd, sddd, K, P, lims, top):
    """Raise `top` (3,) to the velocity, acceleration and jerk utilisations of the path
    q(s) (breaks `K`, `P` (mk, dp + 1, nch) in its sigma) at s with ds/dt `sd` and its
    derivatives: q1 sd, q2 sd^2 + q1 sdd, q3 sd^3 + 3 q2 sd sdd + q1 sddd."""
    dp = P.shape[1] - 1
    s = min(max(s, K[0]), K[-1])
    j = min(max(np.searchsorted(K, s, side="right") - 1, 0), K.size - 2)
    dK = K[j + 1] - K[j]
    y = (s - K[j]) / dK
    for ch in range(P.shape[2]):
        q1 = q2 = q3 = 0.0
        for q in range(dp, 0, -1):
            q1 = q1 * y + q * P[j, q, ch]
            if q >= 2:
                q2 = q2 * y + q * (q - 1) * P[j, q, ch]
            if q >= 3:
                q3 = q3 * y + q * (q - 1) * (q - 2) * P[j, q, ch]
        q1 /= dK
        q2 /= dK * dK
        q3 /= dK * dK * dK
        u = abs(q1 * sd) / lims[0, ch]
        if u > top[0]:
            top[0] = u
        u = abs(q2 * sd * sd + q1 * sdd) / lims[1, ch]
        if u > top[1]:
            top[1] = u
        u = abs(q3 * sd ** 3 + 3 * q2 * sd * sdd + q1 * sddd) / lims[2, ch]
        if u > top[2]:
            top[2] = u


@njit(cache=True)
def _sampled_factor_kernel(tb, tc, K, P, lims, n):
    """:func:`_sampled_factor` on arrays: the timing s(t) (breaks `tb`, rows `tc` in its
    sigma), the path q(s) (breaks `K`, `P` (mk, dp + 1, nch) in its sigma), the limits
    `lims` (3, nch), at `n` equally spaced times."""
    nt = tc.shape[1]
    top = np.zeros(3)
    sv = np.zeros(4)
    T0, T1 = tb[0], tb[-1]
    for k in range(n):
        t = T0 + (T1 - T0) * k / (n - 1)
        i = min(max(np.searchsorted(tb, t, side="right") - 1, 0), tb.size - 2)
        h = tb[i + 1] - tb[i]
        x = (t - tb[i]) / h
        # s and its time derivatives: d^r/dsigma^r by Horner, over h^r
        hr = 1.0
        for r in range(4):
            val = 0.0
            for q in range(nt - 1, r - 1, -1):
                f = 1.0
                for z in range(q - r + 1, q + 1):
                    f *= z
                val = val * x + tc[i, q] * f
            sv[r] = val / hr
            hr *= h
        _chain_top(sv[0], sv[1], sv[2], sv[3], K, P, lims, top)
    return max(top[0], top[1] ** 0.5, top[2] ** (1.0 / 3.0))


@njit(cache=True)
def _double_s_factor(sw, jk, k0, k1, K, P, lims, n):
    """:func:`_sampled_factor` of the double-S timing of switching times `sw` and jerks
    `jk` from k0 to k1 (as :func:`double_s_timing`: the second half the mirror image of
    the first, s(t) = k1 + k0 - s1(T - t)), without building it."""
    ns = sw.size - 1
    S, V, A = np.empty(ns), np.empty(ns), np.empty(ns)
    x, v, a = k0, 0.0, 0.0
    for i in range(ns):
        S[i], V[i], A[i] = x, v, a
        h = sw[i + 1] - sw[i]
        J = jk[i]
        x, v, a = x + v * h + a * h * h / 2 + J * h ** 3 / 6, v + a * h + J * h * h / 2, a + J * h
    T = sw[-1]
    top = np.zeros(3)
    for k in range(n):
        t = T * k / (n - 1)
        mirror = t > 0.5 * T
        tau = T - t if mirror else t
        i = min(max(np.searchsorted(sw, tau, side="right") - 1, 0), ns - 1)
        d = tau - sw[i]
        J = jk[i]
        s1 = S[i] + V[i] * d + A[i] * d * d / 2 + J * d ** 3 / 6
        v1 = V[i] + A[i] * d + J * d * d / 2
        a1 = A[i] + J * d
        if mirror:
            _chain_top(k1 + k0 - s1, v1, -a1, J, K, P, lims, top)
        else:
            _chain_top(s1, v1, a1, J, K, P, lims, top)
    return max(top[0], top[1] ** 0.5, top[2] ** (1.0 / 3.0))


@njit(cache=True)
def _sample_limits(coeffs, dt, lims, sig):
    """At the points `sig` of every piece (local variable in [0, 1]): the factor by which
    (ds/dt)^2 must shrink to meet the limits there (velocity ~ (ds/dt), acceleration ~
    (ds/dt)^2, jerk ~ (ds/dt)^3 where the path's speed dominates them), and the largest
    velocity, acceleration and jerk utilisations. `lims` (3, nch): the limits."""
    m, k, nch = coeffs.shape
    ns = sig.shape[0]
    req = np.empty(m * ns)
    top = np.zeros(3)
    # the derivative's coefficients: d^r/dsigma^r of sigma^(q+r) is (q+r)!/q! sigma^q
    fac = np.ones((4, k))
    for r in range(1, 4):
        for q in range(k - r):
            f = 1.0
            for z in range(q + 1, q + r + 1):
                f *= z
            fac[r, q] = f
    d = np.zeros((3, k, nch))
    inv = np.empty((3, nch))
    u = np.empty(3)
    for i in range(m):
        h = dt[i]
        hr = 1.0
        for r in range(1, 4):
            hr *= h
            for ch in range(nch):
                inv[r - 1, ch] = 1.0 / (hr * lims[r - 1, ch])
                for q in range(k - r):
                    d[r - 1, q, ch] = coeffs[i, q + r, ch] * fac[r, q]
        for p in range(ns):
            x = sig[p]
            for r in range(1, 4):
                best = 0.0
                for ch in range(nch):
                    val = 0.0
                    for q in range(k - 1 - r, -1, -1):
                        val = val * x + d[r - 1, q, ch]
                    w = abs(val) * inv[r - 1, ch]
                    if w > best:
                        best = w
                u[r - 1] = best
                if best > top[r - 1]:
                    top[r - 1] = best
            req[i * ns + p] = max(u[0] * u[0], u[1], u[2] ** (2.0 / 3.0))
    return req, top


_SAMPLE_POINTS = np.array([0.0, 0.25, 0.5, 0.75, 1.0])


def _slow_down(sub: PiecewisePoly, lim):
    """(times, factor by which (ds/dt)^2 must shrink there, the uniform time scaling
    the samples call for) at five points of every piece, both ends included (the jerk
    steps between pieces: each end is a limit of its own)."""
    dt = np.diff(sub.breaks)
    lims = np.array([lim.velocity, lim.acceleration, lim.jerk], float)
    req, top = _sample_limits(np.ascontiguousarray(sub.coeffs), dt, lims, _SAMPLE_POINTS)
    t = (sub.breaks[:-1, None] + _SAMPLE_POINTS[None, :] * dt[:, None]).ravel()
    return t, req, max(top[0], top[1] ** 0.5, top[2] ** (1.0 / 3.0))


def _range_min(n: int, i, j, f) -> np.ndarray:
    """factor (n,): 1, and the least of the `f` whose ranges [i, j) cover each point."""
    factor = np.ones(n)
    length = np.maximum(j - i, 0)
    if length.sum():
        idx = np.repeat(i - np.cumsum(np.concatenate([[0], length[:-1]])), length) + np.arange(length.sum())
        np.minimum.at(factor, idx, np.repeat(f, length))
    return factor


#: shapes of the double-S tried on a piece: (fraction of the acceleration, of the jerk)
#: that the straight-line bounds allow (the path's curvature takes the rest)
_DOUBLE_S_SHAPES = [(fa, fj) for fa in (1.0, 0.85, 0.7) for fj in (1.0, 0.8, 0.6)]


def _double_s_search(path, k0: int, k1: int, lim, floor: float):
    """The best of a few double-S timings of the path parameter by a sampled estimate:
    ``(estimated duration once scaled, timing)``, or None where the first is far above
    `floor` [s] (a path so curved that its speed must vary along it)."""
    ss = np.linspace(k0, k1, 201)
    d1 = np.max(np.abs(path.poly(ss, 1)), axis=0)
    with np.errstate(divide="ignore"):
        V, A, J = (float(np.min(np.where(d1 > 0, getattr(lim, f) / np.maximum(d1, 1e-300), np.inf)))
                   for f in ("velocity", "acceleration", "jerk"))
    if not np.isfinite(V):
        return None
    best = None
    K, P = path.poly.breaks, np.ascontiguousarray(path.poly.coeffs)
    lims = np.array([lim.velocity, lim.acceleration, lim.jerk], float)
    for i, (fa, fj) in enumerate(_DOUBLE_S_SHAPES):
        sw, jk = double_s_phases(k1 - k0, V, fa * A, fj * J)
        nu = _double_s_factor(sw, jk, float(k0), float(k1), K, P, lims, 400)
        est = sw[-1] * nu
        if best is None or est < best[0]:
            best = (est, (fa, fj))
        if i == 0 and est > 1.15 * floor:        # far off: a path this curved wants its speed varied
            return None
        if i == 0 and nu < 1.0005:                  # the straight-line bounds hold: nothing to reshape
            break
    fa, fj = best[1]
    return best[0], double_s_timing(k0, k1, V, fa * A, fj * J)


def _exact_piece(path, timing, lim, k0: int, k1: int, sub=None):
    """The piece q(s(t)) (`sub`, if composed already) scaled so that its most critical
    limit is exactly active: ``(poly, utilisation before the scaling, scale, setpoint
    times within it)``."""
    sub = compose(path.poly, timing) if sub is None else sub
    u = utilisation(sub, lim)
    nu, _, _ = critical_factor(u)
    return sub.scaled(nu), u, nu, nu * times_at(timing, np.arange(k0 + 1, k1, dtype=float))


def _plan_pieces(path, lim, grid: int, window: float):
    """The section's pieces from corner to corner (rest to rest), each timed and scaled:
    ``[(poly, utilisation, scale, setpoint times within it), ...]`` (times from the
    piece's start), and for each the timing that made it ("fir" or "double-S")."""
    stops = [0] + list(path.corners) + [path.m]
    out, kinds = [], []
    for k0, k1 in zip(stops[:-1], stops[1:]):
        n = min(grid * (k1 - k0), max(grid, MAX_GRID_PER_PIECE, MIN_GRID_PER_SEGMENT * (k1 - k0)))
        d1, d2, d3 = path.poly.derivatives(np.linspace(k0, k1, n + 1), (1, 2, 3))
        # where the path's third derivative q3 alone would take the jerk past its limit
        # at the path speed (|q3| (ds/dt)^3 > j), the speed is capped from the start
        with np.errstate(divide="ignore"):
            cap = np.min((lim.jerk[None, :] / np.abs(d3)) ** (2.0 / 3.0), axis=1)
        best = None
        s, x = topp_profile(path.poly, k0, k1, lim, n, cap, (d1, d2))
        # no averaged profile can be shorter than the velocity + acceleration optimum
        # plus the window: a double-S that is, is kept without trying
        floor = float(np.sum(interval_times(s, x))) + window
        ds = _double_s_search(path, int(k0), int(k1), lim, floor)
        ds_exact = None
        if ds is not None and ds[0] <= floor:
            ds_exact = _exact_piece(path, ds[1], lim, int(k0), int(k1))
            if ds_exact[0].duration <= floor:
                out.append(ds_exact)
                kinds.append("double-S")
                continue
        for it in range(_JERK_ITERATIONS):
            if it:
                s, x = topp_profile(path.poly, k0, k1, lim, n, cap, (d1, d2))
            timing = fir_timing(s, x, window)
            sub = compose(path.poly, timing)
            # where a limit is exceeded (the jerk by the path's curvature and by reversals
            # of the path acceleration, the velocity and acceleration by the averaging),
            # slow the path down there and plan again; keep the best pass
            tm, req, nu_est = _slow_down(sub, lim)
            if best is None or nu_est * timing.duration < best[0]:
                best = (nu_est * timing.duration, timing, sub)
            if req.max() <= 1.0 + 1e-3:
                break
            if ds is not None and timing.duration >= ds[0]:
                break                                     # slower before any scaling: the double-S stays
            over = req > 1.0
            half = 0.5 * window
            T = timing.duration
            lo = timing(np.clip(tm[over] - half, 0.0, T))[:, 0]
            hi = timing(np.clip(tm[over] + half, 0.0, T))[:, 0]
            f = 1.0 / req[over]
            # each grid point: the strongest slow-down of the windows around it ...
            i = np.searchsorted(s, lo, side="left")
            j = np.maximum(np.searchsorted(s, hi, side="left"), i + 1)
            factor = _range_min(s.size, np.minimum(i, s.size - 1), np.minimum(j, s.size), f)
            # ... smoothed (eroded, then averaged over the same span): a cap with steps
            # would itself make the path acceleration jump and the jerk peak at its edges
            factor = uniform_filter1d(minimum_filter1d(factor, 2 * _CAP_SPAN + 1, mode="nearest"),
                                      2 * _CAP_SPAN + 1, mode="nearest")
            cap = np.maximum(np.minimum(x, cap) * factor, 1e-12)
        est_fir, timing, sub = best
        # the exact check (and the uniform scaling) of the candidates that can win
        piece, kind = None, "fir"
        if ds is None or est_fir <= 1.005 * ds[0]:
            piece = _exact_piece(path, timing, lim, int(k0), int(k1), sub)
        if ds is not None and (piece is None or ds[0] <= 1.005 * piece[0].duration):
            other = ds_exact or _exact_piece(path, ds[1], lim, int(k0), int(k1))
            if piece is None or other[0].duration < piece[0].duration:
                piece, kind = other, "double-S"
        out.append(piece)
        kinds.append(kind)
    return out, kinds


def plan_optimal(rig, task, *, grid: int = GRID_PER_SEGMENT, check: bool = True,
                 _stop_in: frozenset = frozenset()) -> Trajectory:
    """Minimum-time timing along the task's path; returns a verified Trajectory.

    A section with rounded corners (blends) is also planned stopping at them, and the
    faster of the two kept: rounding a corner tightly can take longer than stopping
    there (``info["blends"]`` says which was used)."""
    t_start = time.perf_counter()
    pts = np.array([[sp.x, sp.y] for sp in task.setpoints])
    kinds = [sp.path for sp in task.setpoints[1:]]
    polys, sections, setpoint_times, utils = [], [], [0.0], []
    rounded = {}
    stops_at, timings = [], []
    t_offset = 0.0
    lim = task.limits
    window = max(MIN_WINDOW, float(np.max(lim.acceleration / lim.jerk)))
    for a, b in task.sections:
        blend = [sp.blend for sp in task.setpoints[a:b + 1]]
        path = section_path(rig, pts[a:b + 1], task.pistons[a:b + 1], kinds[a:b], blend, first=a)
        _check_path_limits(path.poly, task.limits, a, b, task.setpoints)
        if path.blends and (a, b) in _stop_in:        # rounded, it left its blend: stop there
            path = section_path(rig, pts[a:b + 1], task.pistons[a:b + 1], kinds[a:b], first=a)
        pieces, kinds_used = _plan_pieces(path, lim, grid, window)
        if path.blends:
            sharp = section_path(rig, pts[a:b + 1], task.pistons[a:b + 1], kinds[a:b], first=a)
            _check_path_limits(sharp.poly, task.limits, a, b, task.setpoints)
            stopping, kinds_stop = _plan_pieces(sharp, lim, grid, window)
            t_round = sum(p[0].duration for p in pieces)
            t_stop = sum(p[0].duration for p in stopping)
            for k, v in path.blends.items():
                rounded[a + k] = (*v, t_round, t_stop)
            if t_stop < t_round:
                path, pieces, kinds_used = sharp, stopping, kinds_stop
        stops_at += [a + int(c) for c in path.corners]
        timings += kinds_used
        sec_t0 = t_offset
        for sub, u, nu, t_sp in pieces:
            utils.append(_scaled_utilisation(u, nu, t_offset))
            polys.append(sub.shifted(t_offset))
            setpoint_times += list(t_offset + t_sp) + [t_offset + sub.duration]
            t_offset += sub.duration
        sections.append((sec_t0, t_offset))
    breaks = np.concatenate([polys[0].breaks] + [p.breaks[1:] for p in polys[1:]])
    coeffs_deg = max(p.coeffs.shape[1] for p in polys)
    coeffs = np.concatenate([np.pad(p.coeffs, ((0, 0), (0, coeffs_deg - p.coeffs.shape[1]), (0, 0)))
                             for p in polys])
    full = PiecewisePoly(breaks, coeffs)
    util = {name: {a: max((u[name][a] for u in utils), key=lambda d: d["utilisation"])
                   for a in utils[0][name]} for name in utils[0]}
    nu, name, axis = critical_factor(util)
    traj = Trajectory(full, rig, task, "optimal", np.array(setpoint_times), sections,
                      {"limit": name, "piston": axis, "t": util[name][axis]["t"]}, util,
                      time.perf_counter() - t_start, {"grid_per_segment": grid, "jerk_window_s": window,
                                                      "piece_timings": timings})
    blends = []
    for i, (tol, dev_path, _, _, t_round, t_stop) in sorted(rounded.items()):
        dev, t_at = blend_deviation(traj, i)
        blends.append({"setpoint": setpoint_number(i), "index": i, "tolerance_m": tol, "deviation_m": dev, "path_deviation_m": float(dev_path),
                       "t_s": t_at, "rounded": bool(t_round <= t_stop), "section_rounded_s": t_round,
                       "section_stopping_s": t_stop})
    # a rounded section whose timed trajectory leaves a blend (the spline in time departs
    # from its path by micrometres) is planned again stopping at its corners
    strays = {sec for sec in task.sections for bl in blends
              if sec[0] < bl["index"] < sec[1] and bl["rounded"]
              and bl["deviation_m"] > task.setpoints[bl["index"]].blend + 1e-9}
    if strays:
        return plan_optimal(rig, task, grid=grid, check=check, _stop_in=_stop_in | strays)
    traj.info["blends"] = blends
    # the corners passed at rest (two lines at an angle without a blend, a line meeting
    # a spline, a blend slower than stopping)
    traj.info["stops_at_corners"] = [setpoint_number(i) for i in stops_at]
    if check:
        check_trajectory(traj)
    return traj
