"""The planned trajectory and its verification (seed 5.3, 5.4).

A :class:`Trajectory` is a piecewise polynomial in time for the two pistons
(exact derivatives to any order) plus what the planner knows about it: the
section and setpoint times, the active constraint, the utilisation of every
limit. :func:`check_trajectory` verifies it exactly - the extrema of the
polynomial pieces, not samples - and raises PlanningError naming the limit,
where, and what to try.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError, PlanningError
from .piecewise import PiecewisePoly
from .task import setpoint_number

__all__ = ["Trajectory", "check_trajectory", "position_violation", "utilisation", "blend_deviation", "ORDERS"]

#: derivative order of each dynamic limit
ORDERS = {"velocity": 1, "acceleration": 2, "jerk": 3}
#: the sample over which a step of a plan's acceleration between two pieces is counted as
#: jerk [s]: a controller's 1 ms (a step above jerk limit x 1 ms is a limit broken)
ACCELERATION_STEP_TIME = 1e-3
_AXES = ("horizontal", "tilt")


def utilisation(poly: PiecewisePoly, limits) -> dict:
    """Exact max |derivative| / limit per limit and piston, with where it occurs."""
    out = {}
    for name, order in ORDERS.items():
        lim = getattr(limits, name)
        mx, tm = poly.max_abs(order)
        out[name] = {a: {"max": float(mx[k]), "limit": float(lim[k]), "utilisation": float(mx[k] / lim[k]),
                         "t": float(tm[k])} for k, a in enumerate(_AXES)}
    return out


def critical_factor(util: dict) -> tuple[float, str, str]:
    """The end-time factor (5.14)-(5.15): max over limits of utilisation^(1/order), with
    the limit and piston that set it."""
    best = (-1.0, "", "")
    for name, order in ORDERS.items():
        for a, d in util[name].items():
            f = d["utilisation"] ** (1.0 / order)
            if f > best[0]:
                best = (f, name, a)
    return best


@dataclass
class Trajectory:
    """A verified piston trajectory (SI).

    ``poly``: the pistons (xp, xm) as a PiecewisePoly in time; ``setpoint_times``;
    ``section_times`` (start, end) per section; ``active``: the active constraint
    (limit, piston, t); ``utilisation``: see :func:`utilisation`; ``method``;
    ``compute_time_s``.
    """

    poly: PiecewisePoly
    rig: object = field(repr=False)
    task: object = field(repr=False)
    method: str = ""
    setpoint_times: np.ndarray = None
    section_times: list = None
    active: dict = None
    utilisation: dict = None
    compute_time_s: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Total time [s]."""
        return self.poly.duration

    def at_time(self, t, order: int = 0):
        """Piston positions (order 0) or derivatives (1 velocity, 2 acceleration, 3 jerk) at
        times `t` [s] within the trajectory, shape (len(t), 2)."""
        from .._args import real_array, whole
        order = whole(order, "order", 0, 3)
        tt = real_array(t, "t", "s")
        t0, t1 = self.poly.breaks[0], self.poly.breaks[-1]
        bad = ~np.isfinite(tt) | (tt < t0 - 1e-9) | (tt > t1 + 1e-9)
        if np.any(bad):
            v = float(np.atleast_1d(tt)[np.flatnonzero(np.atleast_1d(bad))[0]])
            raise ParameterError(f"t = {v!r} s is outside the trajectory [{t0:g}, {t1:g}] s")
        return self.poly(np.clip(tt, t0, t1), order)

    def sample(self, rate: float = 1000.0) -> dict:
        """Samples at `rate` [Hz]: t, xp, xm, vp, vm, ap, am, jp, jm [SI], and L (x, y)."""
        from .._args import real
        from ..budget import check_allocation
        from ..kinematics import forward
        rate = real(rate, "rate", "Hz", 0.0, None, open_lo=True)
        check_allocation(self.duration * rate + 2, 12, f"the trajectory ({self.duration:.4g} s) sampled at {rate:g} Hz",
                         "lower the sample rate, or plan a shorter task (higher limits)")
        n = int(np.floor(self.duration * rate + 1e-9)) + 1
        t = self.poly.breaks[0] + np.arange(n) / rate
        if t[-1] < self.poly.breaks[-1] - 1e-12:
            t = np.append(t, self.poly.breaks[-1])
        out = {"t": t}
        for order, (a, b) in enumerate((("xp", "xm"), ("vp", "vm"), ("ap", "am"), ("jp", "jm"))):
            v = self.poly(t, order)
            out[a], out[b] = v[:, 0], v[:, 1]
        lo = np.zeros(2)
        hi = np.array([self.rig.horizontal.cylinder.stroke, self.rig.tilt.cylinder.stroke])
        x, y = forward(self.rig, np.clip(out["xp"], lo[0], hi[0]), np.clip(out["xm"], lo[1], hi[1]))
        out["x"], out["y"] = x, y
        return out

    def summary(self) -> dict:
        """Duration, per-section durations, active constraint, utilisation, compute time."""
        return {"method": self.method, "duration_s": self.duration,
                "section_durations_s": [float(b - a) for a, b in self.section_times],
                "setpoint_times_s": [float(v) for v in self.setpoint_times],
                "active_constraint": self.active, "utilisation": self.utilisation,
                "compute_time_s": self.compute_time_s, **self.info}


def position_violation(poly: PiecewisePoly, limits, tol: float = 1e-9):
    """The first piston position outside its limits anywhere on `poly`, as
    ``(piston, value, where, bound, "below its minimum" | "above its maximum")``, or None.

    From the exact extrema (whose branch and bound proves most pieces inside by their
    Bernstein enclosure alone).
    """
    mx, tmx, mn, tmn = poly.extrema(0)
    for k, a in enumerate(_AXES):
        lo, hi = limits.position[k]
        if mn[k] < lo - tol:
            return a, float(mn[k]), float(tmn[k]), float(lo), "below its minimum"
        if mx[k] > hi + tol:
            return a, float(mx[k]), float(tmx[k]), float(hi), "above its maximum"
    return None


def check_trajectory(traj: Trajectory, tol: float = 1e-6) -> None:
    """Verify a trajectory exactly; raise PlanningError on the first broken limit.

    Checks: max |v|, |a|, |j| of every piece against the limits (relative `tol`);
    piston positions within their limits over the whole path; setpoints passed
    within 1e-6 m; zero velocity and acceleration at static setpoints.
    """
    if not isinstance(traj, Trajectory):
        from ..errors import ParameterTypeError
        raise ParameterTypeError(f"traj = {traj!r:.60} must be a digtwin Trajectory (from digtwin.plan)")
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.floating)) or not (0.0 <= tol < 1.0):
        raise ParameterError(f"tol = {tol!r} must be a relative tolerance in [0, 1)")
    task, lim = traj.task, traj.task.limits
    util = traj.utilisation if traj.utilisation is not None else utilisation(traj.poly, lim)
    for name in ORDERS:
        for k, a in enumerate(_AXES):
            d = util[name][a]
            if d["utilisation"] > 1 + tol:
                raise PlanningError(
                    f"{traj.method} trajectory exceeds the {a} {name} limit: {d['max']:.6g} > "
                    f"{d['limit']:.6g} ({100 * (d['utilisation'] - 1):.3g} % over) at t = {d['t']:.4f} s"
                    f"{_near(traj, d['t'])}; lower the speed or add a setpoint there")
    # the pieces' jerk holds inside each; a step of the acceleration between two of them is
    # a jerk without bound, which a controller sampling at 1 ms sees as a step over one
    # sample: said in the plan's notes (a guard: the lines' paths were C1 in k, their q''
    # stepping at every knot, until they became C2 splines; see trajectory.path)
    if traj.poly.breaks.size > 2:
        steps = traj.poly.jumps(2) / (np.asarray(lim.jerk, float) * ACCELERATION_STEP_TIME)
        i, k = np.unravel_index(int(np.argmax(steps)), steps.shape)
        notes = traj.info.setdefault("notes", [])
        if steps[i, k] > 1.0 and not any(n.startswith("the plan's") for n in notes):
            t = float(traj.poly.breaks[i + 1])
            da = steps[i, k] * lim.jerk[k] * ACCELERATION_STEP_TIME
            n = int(np.sum(np.any(steps > 1.0, axis=1)))
            notes.append(
                f"the plan's {_AXES[k]} acceleration steps by {da:.3g} m/s^2 at t = {t:.4f} s{_near(traj, t)}"
                f"{f' (and at {n - 1} more joins of its pieces)' if n > 1 else ''}: its jerk is without bound there "
                f"({da / ACCELERATION_STEP_TIME:.3g} m/s^3 over a 1 ms sample, the limit {lim.jerk[k]:.4g} m/s^3)")
    bad = position_violation(traj.poly, lim)
    if bad is not None:
        a, val, t, bound, side = bad
        raise PlanningError(
            f"{traj.method} path takes the {a} piston to {val:.6g} m, {side} {bound:.6g} m, at "
            f"t = {t:.4f} s{_near(traj, t)}: the spline overshoots between close setpoints, or a straight "
            f"line leaves the workspace; insert a setpoint there or move the neighbouring ones apart")
    q = traj.poly(traj.setpoint_times)
    err = np.max(np.abs(q - task.pistons), axis=1)
    rounded = [i for i, sp in enumerate(task.setpoints) if sp.blend > 0 and 0 < i < len(task.setpoints) - 1]
    err[rounded] = 0.0                       # checked against their blend below
    i = int(np.argmax(err))
    if err[i] > 1e-6:
        raise PlanningError(f"{traj.method} trajectory misses setpoint {setpoint_number(i)} by {err[i]:.3g} m (limit 1e-6 m)")
    for i in rounded:
        dev, _ = blend_deviation(traj, i)
        if dev > task.setpoints[i].blend + 1e-9:
            raise PlanningError(f"{traj.method} trajectory passes setpoint {setpoint_number(i)} at {dev * 1e3:.4g} mm, beyond its "
                                f"blend of {task.setpoints[i].blend * 1e3:.4g} mm")
    static = [i for i, sp in enumerate(task.setpoints) if sp.static]
    ts = traj.setpoint_times[static]
    for order, name in ((1, "velocity"), (2, "acceleration")):
        v = np.abs(traj.poly(ts, order))
        scale = getattr(lim, name)
        bad = np.max(v / scale, axis=1)
        j = int(np.argmax(bad))
        if bad[j] > 1e-6:
            raise PlanningError(f"{traj.method} trajectory has {name} {np.max(v[j]):.3g} at static "
                                f"setpoint {setpoint_number(static[j])}: it must be zero")


def blend_deviation(traj: Trajectory, i: int) -> tuple[float, float]:
    """How close the end-effector passes to setpoint `i` between its neighbours' times:
    ``(distance [m], t [s])``, the minimum of the forward kinematics of the trajectory
    (sampled, then refined to 1e-9 s)."""
    from scipy.optimize import minimize_scalar

    from ..kinematics import forward
    sp = traj.task.setpoints[i]
    st = traj.setpoint_times
    lo_t, hi_t = float(st[max(i - 1, 0)]), float(st[min(i + 1, len(st) - 1)])
    lo = np.zeros(2)
    hi = np.array([traj.rig.horizontal.cylinder.stroke, traj.rig.tilt.cylinder.stroke])

    def dist(t):
        q = np.clip(traj.poly(np.atleast_1d(t)), lo, hi)
        x, y = forward(traj.rig, q[:, 0], q[:, 1])
        return np.hypot(np.asarray(x) - sp.x, np.asarray(y) - sp.y)

    t = np.linspace(lo_t, hi_t, 2001)
    d = dist(t)
    j = int(np.argmin(d))
    a, b = t[max(j - 1, 0)], t[min(j + 1, t.size - 1)]
    if b <= a:
        return float(d[j]), float(t[j])
    r = minimize_scalar(lambda v: float(dist(v)[0]), bounds=(a, b), method="bounded", options={"xatol": 1e-9})
    return (float(r.fun), float(r.x)) if r.fun < d[j] else (float(d[j]), float(t[j]))


def _near(traj, t) -> str:
    st = np.asarray(traj.setpoint_times)
    i = int(np.searchsorted(st, t, side="right")) - 1
    i = min(max(i, 0), len(st) - 2)
    return f", between setpoints {setpoint_number(i)} and {setpoint_number(i + 1)}"
