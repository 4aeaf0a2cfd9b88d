r"""A jerk-limited time-optimal reference: the bench's and the tests' yardstick for the
planner's third-order optimality (issue 14), computed by an NLP (CasADi + IPOPT,
``pip install casadi``; a bench/test dependency, not a runtime one).

The problem is the planner's own: along a rest-to-rest piece of path q(s),
s in [s_0, s_N], find the fastest timing s(t) such that every piston keeps
|q_dot| <= v, |q_ddot| <= a and |q_dddot| <= j, with

.. math:: \dot q = q'\dot s,\quad \ddot q = q''\dot s^2 + q'\ddot s,\quad
          \dddot q = q'''\dot s^3 + 3q''\dot s\ddot s + q'\dddot s .

**Discretisation** (path-parameter domain, a direct transcription on a fixed grid in s
clustered towards the rest ends, so that the path's derivatives are numbers):
variables r_i = ds/dt and c_i = d^2s/dt^2 at the grid points. Between two interior
points the path acceleration c is linear in s, so (ds/dt)^2 is quadratic,
r_{i+1}^2 = r_i^2 + (c_i + c_{i+1}) ds_i, and d^3s/dt^3 = w_i ds/dt with w_i =
(c_{i+1} - c_i)/ds_i. The first and last intervals, where the path leaves and
reaches rest, are the exact jerk-limited start s = J t^3 / 6 (a constant s-jerk
J from rest: c_1 = 2 r_1^2 / (3 ds_0), J = 2 r_1^3 / (9 ds_0^2), duration 3 ds_0 / r_1),
which the interior model could not represent (its s-jerk w ds/dt would need w
unbounded there). The limits are imposed at every grid point (the jerk on both of its
sides) and at the interval midpoints; the objective is the duration, each interior
interval taken as 2 ds_i / (r_i + r_{i+1}).

**Verification** (what makes it a reference and not a claim): the solution defines
a continuous timing exactly (piecewise quadratic (ds/dt)^2 in s, the cubic ends in
time); its limits are evaluated on a dense sample of every interval with the exact
path derivatives, its duration by exact quadrature, and the whole piece is then
scaled uniformly in time (v, a, j scale by nu^-1, nu^-2, nu^-3) so that every limit
holds. The returned duration is that of a feasible timing: an upper bound on the true
optimum, converging to it as the grid is refined (``test_jerk_reference``: the analytic
double-S profile of a straight line in joint space within 0.1 %).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

__all__ = ["jerk_limited_piece", "jerk_limited_duration"]


def _casadi():
    try:
        import casadi
    except ImportError:
        raise ParameterError("the jerk-limited reference needs CasADi (with IPOPT): pip install casadi==3.8.2 "
                             "(requirements-dev.txt has it)") from None
    return casadi


def _grid(k0: float, k1: float, n: int) -> np.ndarray:
    """n intervals over [k0, k1], half uniform and half cosine-clustered at the ends
    (the rest phases, where ds/dt rises from zero, need the fine spacing)."""
    u = np.linspace(0.0, 1.0, n + 1)
    g = 0.5 * u + 0.5 * 0.5 * (1.0 - np.cos(np.pi * u))
    return k0 + (k1 - k0) * g


def _derivs(poly, s):
    return poly.derivatives(s, (1, 2, 3))


def _initial(poly, s, limits):
    """A feasible-ish start: the velocity + acceleration optimum, slowed until its
    jerk is (roughly) within the limit."""
    from .optimal import topp_profile
    ss, x = topp_profile(poly, s[0], s[-1], limits, 4 * (s.size - 1))
    b = np.interp(s, ss, x)
    r = np.sqrt(np.maximum(b, 0.0))
    for scale in (0.9, 0.7, 0.5, 0.35, 0.25):
        rr = scale * r
        c = 0.5 * np.gradient(rr ** 2, s)
        d1, d2, d3 = _derivs(poly, s)
        w = np.gradient(c, s)
        jerk = np.abs(d3 * rr[:, None] ** 3 + 3 * d2 * (rr * c)[:, None] + d1 * (w * rr)[:, None])
        if np.all(jerk[1:-1] <= limits.jerk[None, :]):
            break
    c[0] = c[-1] = 0.0
    rr[0] = rr[-1] = 0.0
    return rr, c


def jerk_limited_piece(poly, k0: float, k1: float, limits, n: int = 300, *, refine: int = 2,
                       tol: float = 1e-9, max_iter: int = 3000) -> dict:
    """The jerk-limited minimum time of the rest-to-rest piece of `poly` (q(s), a
    PiecewisePoly in s with 2 channels) over [k0, k1] on `n` grid intervals, the grid
    moved `refine` times to spread the intervals evenly over time and path (the rest
    phases, slow in s, get the points their short jerk ramps need), each solve started
    from the last. Returns ``{"duration_s": verified duration, "nlp_duration_s": the
    NLP's objective, "exact_duration_s": its timing's exact duration before the scaling,
    "scale": nu, "utilisation": {limit: max ratio before scaling}, "status": IPOPT's,
    "s", "sdot", "sddot"}``."""
    s = _grid(float(k0), float(k1), int(n))
    r0, c0 = _initial(poly, s, limits)
    tau0 = _interval_times(s, r0, c0)
    best = None
    for it in range(int(refine) + 1):
        res = _solve(poly, s, limits, r0, c0, tau0, tol, max_iter)
        if res[4] != "Solve_Succeeded" and best is None:
            # IPOPT lost its way from this start: once more from a timing half as fast
            r0, c0 = 0.5 * r0, 0.25 * c0
            res = _solve(poly, s, limits, r0, c0, _interval_times(s, r0, c0), tol, max_iter)
        if res[4] != "Solve_Succeeded" and best is not None:
            break                                   # keep the last grid's solution
        best = (s, res)
        rv, cv, tv, Jv, status, nlp_T = res
        if it == refine or status != "Solve_Succeeded":
            break
        t = np.concatenate([[0.0], np.cumsum(tv)])
        m = 0.5 * t / t[-1] + 0.5 * (s - s[0]) / (s[-1] - s[0])
        s_new = np.interp(np.linspace(0.0, 1.0, s.size), m, s)
        s_new[0], s_new[-1] = s[0], s[-1]
        t_new = np.interp(s_new, s, t)
        r0, c0, tau0 = np.interp(s_new, s, rv), np.interp(s_new, s, cv), np.diff(t_new)
        s = s_new
    s, (rv, cv, tv, Jv, status, nlp_T) = best
    exact_T, util = _verify(poly, s, rv, cv, tv, Jv, limits)
    nu = max(1.0, util["velocity"], util["acceleration"] ** 0.5, util["jerk"] ** (1.0 / 3.0))
    return {"duration_s": exact_T * nu, "nlp_duration_s": nlp_T, "exact_duration_s": exact_T, "scale": nu,
            "utilisation": util, "status": status, "s": s, "sdot": rv, "sddot": cv, "tau": tv, "sdddot": Jv}


def _interval_times(s, r, c):
    """Interval durations of a timing (r, c) on the grid, as the start of a solve (the
    rest phases from rest at constant jerk: 3 ds / r)."""
    from .timing import interval_times
    ds = np.diff(s)
    t = interval_times(s, np.asarray(r) ** 2)
    t[0], t[-1] = 3 * ds[0] / max(r[1], 1e-300), 3 * ds[-1] / max(r[-2], 1e-300)
    return t


def _solve(poly, s, limits, r0, c0, tau0, tol, max_iter):
    """One NLP solve on the grid `s` from (r0, c0, tau0): (r, c, tau, J, status, objective)."""
    ca = _casadi()
    ds = np.diff(s)
    d1, d2, d3 = _derivs(poly, s)
    m1, m2, m3 = _derivs(poly, 0.5 * (s[:-1] + s[1:]))
    v, a, j = (np.asarray(x, float) for x in (limits.velocity, limits.acceleration, limits.jerk))
    N = s.size - 1
    opti = ca.Opti()
    r_in = opti.variable(N - 1)          # ds/dt at the interior points 1..N-1
    c_in = opti.variable(N - 1)          # d2s/dt2 there
    tau = opti.variable(N)               # the intervals' durations
    J = opti.variable(N)                 # d3s/dt3 on each interval, constant in time
    r = ca.vertcat(0, r_in, 0)
    c = ca.vertcat(0, c_in, 0)
    opti.subject_to(r_in >= 0)
    opti.subject_to(tau >= 1e-9)
    ri, ri1, ci, ci1 = r[:N], r[1:], c[:N], c[1:]
    # the exact motion along s over each interval: a cubic in time
    opti.subject_to(ri * tau + ci * tau ** 2 / 2 + J * tau ** 3 / 6 == ca.DM(ds))
    opti.subject_to(ri + ci * tau + J * tau ** 2 / 2 == ri1)
    opti.subject_to(ci + J * tau == ci1)
    for k in range(2):
        if not any(np.any(d[:, k] != 0) for d in (d1, d2, d3)):
            continue                                       # a piston that does not move on this piece
        q1, q2, q3 = (ca.DM(d[:, k]) for d in (d1, d2, d3))
        opti.subject_to(opti.bounded(-v[k], q1[1:N] * r[1:N], v[k]))
        opti.subject_to(opti.bounded(-a[k], q2[1:N] * r[1:N] ** 2 + q1[1:N] * c[1:N], a[k]))
        base = q3 * r ** 3 + 3 * q2 * r * c
        # at every point, the jerk of the interval after it and of the one before it
        opti.subject_to(opti.bounded(-j[k], base[:N] + q1[:N] * J, j[k]))
        opti.subject_to(opti.bounded(-j[k], base[1:] + q1[1:] * J, j[k]))
        # and halfway through each interval in time (the path's derivatives taken halfway
        # in s: the curvature of the path moves the jerk between the points)
        p1, p2, p3 = (ca.DM(mm[:, k]) for mm in (m1, m2, m3))
        rh, ch = ri + ci * tau / 2 + J * tau ** 2 / 8, ci + J * tau / 2
        opti.subject_to(opti.bounded(-v[k], p1 * rh, v[k]))
        opti.subject_to(opti.bounded(-a[k], p2 * rh ** 2 + p1 * ch, a[k]))
        opti.subject_to(opti.bounded(-j[k], p3 * rh ** 3 + 3 * p2 * rh * ch + p1 * J, j[k]))
    T = ca.sum1(tau)
    opti.minimize(T)
    opti.set_initial(r_in, np.maximum(r0[1:N], 1e-6))
    opti.set_initial(c_in, c0[1:N])
    opti.set_initial(tau, tau0)
    opti.set_initial(J, np.diff(c0) / tau0)
    opti.solver("ipopt", {"print_time": False, "expand": True}, {"print_level": 0, "tol": tol, "max_iter": int(max_iter),
                                                 "sb": "yes", "mu_strategy": "adaptive"})
    try:
        sol = opti.solve()
        val, status = sol.value, "Solve_Succeeded"
    except RuntimeError:
        val, status = opti.debug.value, opti.stats().get("return_status", "failed")
    out = [np.atleast_1d(np.asarray(val(x), float)).ravel() for x in (r, c, tau, J)]
    return (*out, status, float(val(T)))


def _verify(poly, s, r, c, tau, J, limits, per: int = 12):
    """The timing's duration and the max utilisation of each limit on a dense sample of
    every interval (the cubic in time exactly, the path's derivatives at its s(t))."""
    lim = {"velocity": np.asarray(limits.velocity), "acceleration": np.asarray(limits.acceleration),
           "jerk": np.asarray(limits.jerk)}
    x = np.linspace(0.0, 1.0, per + 1)[None, :] * tau[:, None]          # (N, per+1)
    Jx = J[:, None]
    sv = s[:-1, None] + r[:-1, None] * x + c[:-1, None] * x ** 2 / 2 + Jx * x ** 3 / 6
    sd = r[:-1, None] + c[:-1, None] * x + Jx * x ** 2 / 2
    sdd = c[:-1, None] + Jx * x
    sv, sd, sdd = (np.clip(sv, s[0], s[-1]).ravel(), sd.ravel(), sdd.ravel())
    sddd = np.broadcast_to(Jx, x.shape).ravel()
    from .timing import chain_rule
    vals = dict(zip(("velocity", "acceleration", "jerk"), chain_rule(poly, sv, sd, sdd, sddd)))
    util = {name: float(np.max(np.abs(vals[name]) / lim[name][None, :])) for name in vals}
    # how far the cubics miss the grid points they were constrained to reach
    end = s[:-1] + r[:-1] * tau + c[:-1] * tau ** 2 / 2 + J * tau ** 3 / 6
    util["path_residual"] = float(np.max(np.abs(end - s[1:])))
    return float(np.sum(tau)), util


def jerk_limited_duration(rig, task, n_per_segment: int = 120, **kwargs) -> dict:
    """The jerk-limited reference on the task's path as the optimal planner stops on it
    (rest at static setpoints and at the corners it does not round): the sum of the
    pieces' verified durations, and each piece's result."""
    from .path import section_path
    pts = np.array([[sp.x, sp.y] for sp in task.setpoints])
    pieces = []
    for a, b in task.sections:
        path = section_path(rig, pts[a:b + 1], task.pistons[a:b + 1], [sp.path for sp in task.setpoints[a + 1:b + 1]], first=a)
        stops = [0] + list(path.corners) + [path.m]
        for k0, k1 in zip(stops[:-1], stops[1:]):
            pieces.append(jerk_limited_piece(path.poly, k0, k1, task.limits,
                                             max(40, int(n_per_segment * (k1 - k0))), **kwargs))
    return {"duration_s": float(sum(p["duration_s"] for p in pieces)), "pieces": pieces}
