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
2. **Jerk**: the path speed ds/dt(t) is averaged over a moving window of length
   tau = max over pistons of a/j (an FIR jerk limiter, as in motion controllers):
   the distance is unchanged, the acceleration stays within its bound, and a
   step of the path acceleration by a becomes a ramp of slope a/tau = j. A
   second window of tau/4 makes the jerk of the profile continuous (the quintic spline
   below keeps it so between rest points; at a rest point, where the spline fixes the
   velocity and the acceleration to zero but not the jerk, the jerk steps from 0 to up
   to about 31 % of its limit: measured on the dig task). The section takes 1.25 tau
   longer. Where the jerk still exceeds its limit (path curvature, reversals of
   the acceleration), the path speed is capped locally and the profile planned
   again, a few passes.
3. **A piecewise polynomial in time**: the path is sampled at the smoothed times
   and the pistons interpolated by a quintic spline with zero velocity and
   acceleration at the section ends; setpoints are knots, so they are passed
   exactly. Its limits are then checked exactly, and a uniform time scaling per
   section makes the most critical one exactly active (removing what the
   discretisation left over, or leaving slack where it was conservative).

Dynamic setpoints are passed at speed; a corner of the path (where a straight
line meets another segment at an angle) is passed at rest, unless it is between
two lines at a setpoint with a ``blend``: then it is rounded within it (see
:mod:`digtwin.trajectory.path`), passed at speed, and its deviation verified on
the final trajectory (``info["blends"]``).
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit
from scipy.interpolate import PPoly, make_interp_spline

from ..errors import PlanningError
from .path import section_path
from .piecewise import PiecewisePoly
from .trajectory import (Trajectory, blend_deviation, check_trajectory, critical_factor, position_violation,
                         utilisation)

__all__ = ["plan_optimal", "topp_profile", "GRID_PER_SEGMENT", "SAMPLE_DT"]

#: grid intervals in s per path segment (setpoint to setpoint)
GRID_PER_SEGMENT = 100
#: passes of the jerk iteration (local slow-downs where the jerk exceeds its limit)
_JERK_ITERATIONS = 6
#: spacing of the spline knots in time [s] (the smoothed profile is sampled five times finer)
SAMPLE_DT = 0.0075
#: span at each section end with five times denser knots [s]
_END_REFINE = 0.1
#: shortest smoothing window [s] (keeps the quintic spline from ringing at acceleration steps)
MIN_WINDOW = 0.02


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


def topp_profile(poly, k0: float, k1: float, limits, n: int, cap=None):
    """Time-optimal (velocity + acceleration) profile x = (ds/dt)^2 over [k0, k1] on
    `n` grid intervals, rest to rest; returns (s, x). `cap` (n+1,) optionally bounds
    x further (the jerk iteration's local slow-downs)."""
    s = np.linspace(k0, k1, n + 1)
    d1, d2 = poly(s, 1), poly(s, 2)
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


def _knots(t, sp, k0: int, k1: int, dt: float):
    """Spline knots from the smoothed profile (sampled finer than `dt`): about `dt`
    apart, every sample over the first and last `_END_REFINE` s of the section, where
    the jerk rises from zero (a coarse end piece would overshoot it), and a knot moved
    onto every setpoint."""
    t_sp = np.interp(np.arange(k0, k1 + 1, dtype=float), sp, t)
    t_sp[0], t_sp[-1] = t[0], t[-1]
    step = max(1, int(round(dt / (t[1] - t[0]))))
    keep = np.zeros(t.size, bool)
    keep[::step] = True
    end = min(_END_REFINE, 0.25 * (t[-1] - t[0]))
    keep |= (t <= t[0] + end) | (t >= t[-1] - end)
    keep[-1] = True
    tt, ss = t[keep].copy(), sp[keep].copy()
    for kk, tv in zip(range(k0 + 1, k1), t_sp[1:-1]):           # setpoints exactly
        i = int(np.argmin(np.abs(tt - tv)))
        tt[i], ss[i] = tv, kk
    ss[0], ss[-1] = k0, k1
    return tt, ss, t_sp


def _smoothed_times(s, x, window: float, dt: float):
    """Path parameter at uniform times after FIR smoothing of ds/dt; returns (t, s(t))."""
    sq = np.sqrt(np.maximum(x, 0.0))
    tk = np.concatenate([[0.0], np.cumsum(2 * np.diff(s) / np.maximum(sq[:-1] + sq[1:], 1e-300))])
    from ..budget import check_allocation
    check_allocation(tk[-1] / dt, 6, f"a path piece that lasts {tk[-1]:.4g} s at the task's limits, timed every "
                     f"{dt * 1e3:.2g} ms,", "raise the task's velocity, acceleration or jerk limits, or split the task")
    n = int(np.ceil(tk[-1] / dt))
    dt = tk[-1] / n
    tu = np.linspace(0.0, tk[-1], n + 1)
    v = np.interp(tu, tk, sq)
    w1 = max(1, int(round(1.02 * window / dt)))   # 2 % margin: the spline's overshoot of the ramp
    w2 = max(1, int(round(0.25 * window / dt)))
    v = np.convolve(np.convolve(v, np.ones(w1) / w1), np.ones(w2) / w2)   # tau, then tau/4
    t = dt * np.arange(v.size)
    sp = np.concatenate([[0.0], np.cumsum(0.5 * (v[:-1] + v[1:]) * dt)])
    sp = s[0] + (s[-1] - s[0]) * sp / sp[-1]
    return t, sp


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


def _spline_in_time(t, q) -> PiecewisePoly:
    bc = ([(1, np.zeros(2)), (2, np.zeros(2))], [(1, np.zeros(2)), (2, np.zeros(2))])
    spl = make_interp_spline(t, q, k=5, bc_type=bc)
    # the Taylor coefficients at each knot, f^(j)(t_i) / j!, are the pieces (PPoly form)
    c = np.empty((6, t.size - 1, q.shape[1]))
    fact = 1.0
    for j in range(6):
        fact *= max(j, 1)
        c[5 - j] = spl(t[:-1], nu=j) / fact
    return PiecewisePoly.from_ppoly(PPoly(c, t))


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
            f"the path takes the {name} piston to {val:.6g} m, {side} {bound:.6g} m, between setpoints {i} "
            f"and {j}: {why}")


def _plan_pieces(path, lim, grid: int, window: float):
    """The section's pieces from corner to corner (rest to rest), each timed and scaled:
    ``[(poly, utilisation, setpoint times within it), ...]`` (times from the piece's start)."""
    stops = [0] + list(path.corners) + [path.m]
    out = []
    for k0, k1 in zip(stops[:-1], stops[1:]):
        n = grid * (k1 - k0)
        cap = None
        for _ in range(_JERK_ITERATIONS):
            s, x = topp_profile(path.poly, k0, k1, lim, n, cap)
            t, sp = _smoothed_times(s, x, window, SAMPLE_DT / 5)
            tt, ss, t_sp = _knots(t, sp, int(k0), int(k1), SAMPLE_DT)
            sub = _spline_in_time(tt, path.poly(ss))
            # where the jerk exceeds its limit, slow the path down there and plan again
            tm = 0.5 * (tt[:-1] + tt[1:])
            r = np.max(np.abs(sub(tm, 3)) / lim.jerk, axis=1)
            if r.max() <= 1.0 + 1e-3:
                break
            over = r > 1.0
            factor = np.ones(s.size)
            half = 0.5 * window
            for tc, rc in zip(tm[over], r[over]):
                lo, hi = np.interp([tc - half, tc + half], t, sp)
                near = (s >= lo) & (s <= hi)
                factor[near] = np.minimum(factor[near], rc ** (-2.0 / 3.0))
            base = x if cap is None else np.minimum(x, cap)
            cap = np.maximum(base * factor, 1e-12)
        # uniform scaling: the most critical limit exactly active
        u = utilisation(sub, lim)
        nu, _, _ = critical_factor(u)
        out.append((sub.scaled(nu), u, nu, nu * t_sp[1:-1]))
    return out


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
    stops_at = []
    t_offset = 0.0
    lim = task.limits
    window = max(MIN_WINDOW, float(np.max(lim.acceleration / lim.jerk)))
    for a, b in task.sections:
        blend = [sp.blend for sp in task.setpoints[a:b + 1]]
        path = section_path(rig, pts[a:b + 1], task.pistons[a:b + 1], kinds[a:b], blend)
        _check_path_limits(path.poly, task.limits, a, b, task.setpoints)
        if path.blends and (a, b) in _stop_in:        # rounded, it left its blend: stop there
            path = section_path(rig, pts[a:b + 1], task.pistons[a:b + 1], kinds[a:b])
        pieces = _plan_pieces(path, lim, grid, window)
        if path.blends:
            sharp = section_path(rig, pts[a:b + 1], task.pistons[a:b + 1], kinds[a:b])
            _check_path_limits(sharp.poly, task.limits, a, b, task.setpoints)
            stopping = _plan_pieces(sharp, lim, grid, window)
            t_round = sum(p[0].duration for p in pieces)
            t_stop = sum(p[0].duration for p in stopping)
            for k, v in path.blends.items():
                rounded[a + k] = (*v, t_round, t_stop)
            if t_stop < t_round:
                path, pieces = sharp, stopping
        stops_at += [a + int(c) for c in path.corners]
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
                      time.perf_counter() - t_start, {"grid_per_segment": grid, "jerk_window_s": window})
    blends = []
    for i, (tol, dev_path, _, _, t_round, t_stop) in sorted(rounded.items()):
        dev, t_at = blend_deviation(traj, i)
        blends.append({"setpoint": i, "tolerance_m": tol, "deviation_m": dev, "path_deviation_m": float(dev_path),
                       "t_s": t_at, "rounded": bool(t_round <= t_stop), "section_rounded_s": t_round,
                       "section_stopping_s": t_stop})
    # a rounded section whose timed trajectory leaves a blend (the spline in time departs
    # from its path by micrometres) is planned again stopping at its corners
    strays = {sec for sec in task.sections for bl in blends
              if sec[0] < bl["setpoint"] < sec[1] and bl["rounded"]
              and bl["deviation_m"] > task.setpoints[bl["setpoint"]].blend + 1e-9}
    if strays:
        return plan_optimal(rig, task, grid=grid, check=check, _stop_in=_stop_in | strays)
    traj.info["blends"] = blends
    # the corners passed at rest (two lines at an angle without a blend, a line meeting
    # a spline, a blend slower than stopping)
    traj.info["stops_at_corners"] = stops_at
    if check:
        check_trajectory(traj)
    return traj
