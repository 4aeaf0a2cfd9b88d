r"""The seed's trajectory generator (chapter 5), faithfully.

Per section (static setpoint to static setpoint, m segments):

1. setpoints to joint space by backward kinematics (5.2.1);
2. a C2 cubic spline path Phi(k), k in [0, m] (5.2), App. E;
3. one quintic time map k(t) (5.4) with k(0) = 0, k(T) = m and zero dk/dt and
   d^2k/dt^2 at both ends (5.5): k = m (10 tau^3 - 15 tau^4 + 6 tau^5), tau = t/T;
4. derivatives by the chain rule (5.9)-(5.11);
5. the end-time iteration (5.12)-(5.15): eps = (limit - max|derivative|)/limit per
   order, the smallest over both pistons; nu = max(1 - eps1, (1 - eps2)^(1/2),
   (1 - eps3)^(1/3)); T <- nu T until nu = 1 within the tolerance.

The seed took the maxima on a discrete grid (its stated weakness); here they
are exact: Phi(k(t)) is a polynomial of degree 15 in t on each segment, and its
extrema are the roots of its next derivative. Because k(t) is one polynomial in
t/T the time scaling is exact (v ~ 1/T, a ~ 1/T^2, j ~ 1/T^3) and the iteration
converges in one correction.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.polynomial import polynomial as npoly
from scipy.optimize import brentq

from ..errors import ParameterError
from .path import section_path
from .piecewise import PiecewisePoly
from .trajectory import Trajectory, check_trajectory, critical_factor, utilisation

__all__ = ["plan_thesis", "time_map", "TOLERANCE"]

#: the iteration stops when the end-time factor is within this of 1
TOLERANCE = 1e-9
_TAU5 = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])   # 10 t^3 - 15 t^4 + 6 t^5


def time_map(m: int):
    """k(tau) of (5.4) with the boundary conditions of (5.5), as power coefficients in tau."""
    return m * _TAU5


def _compose_section(path, m: int, T: float) -> PiecewisePoly:
    """q(t) = Phi(k(t)) on each segment as exact polynomials in the local sigma."""
    kt = time_map(m)
    taus = [0.0]
    for i in range(1, m):
        taus.append(brentq(lambda x: npoly.polyval(x, kt) - i, 0.0, 1.0, xtol=1e-15, rtol=1e-15))
    taus.append(1.0)
    taus = np.array(taus)
    pieces = path.poly
    coeffs = np.zeros((m, 16, 2))
    for i in range(m):
        t0, t1 = taus[i], taus[i + 1]
        # tau = t0 + (t1 - t0) sigma;  kappa = k(tau) - i, the local spline variable
        tau_sig = np.array([t0, t1 - t0])
        ksig = np.zeros(1)
        for c in kt[::-1]:                              # Horner: k(tau(sigma))
            ksig = npoly.polyadd(npoly.polymul(ksig, tau_sig), [c])
        kappa = npoly.polysub(ksig, [float(i)])
        for ch in range(2):
            c = pieces.coeffs[i, :, ch]                  # cubic in kappa (unit piece i)
            q = np.zeros(1)
            for a in c[::-1]:
                q = npoly.polyadd(npoly.polymul(q, kappa), [a])
            coeffs[i, :q.size, ch] = q
    return PiecewisePoly(T * taus, coeffs)


def plan_thesis(rig, task, *, tolerance: float = TOLERANCE, max_iterations: int = 50,
                check: bool = True) -> Trajectory:
    """The seed's generator; returns a verified :class:`Trajectory`.

    Raises ParameterError when a section has a straight-line segment (the seed's
    generator only knows splines) and PlanningError when the result breaks a limit
    the iteration cannot fix (a position limit: spline overshoot).
    """
    t_start = time.perf_counter()
    if any(sp.path != "spline" for sp in task.setpoints[1:]):
        raise ParameterError("method 'thesis' builds spline paths only: remove path = 'line' "
                             "or use method 'optimal'")
    pts = np.array([[sp.x, sp.y] for sp in task.setpoints])
    polys, sections, iterations, actives = [], [], [], []
    t_offset = 0.0
    setpoint_times = [0.0]
    for a, b in task.sections:
        m = b - a
        path = section_path(rig, pts[a:b + 1], task.pistons[a:b + 1], ["spline"] * m)
        # first guess: the user's end time shared by path length, else 1 s per segment
        T = (task.end_time / len(task.sections)) if task.end_time else float(m)
        history = []
        for it in range(max_iterations):
            poly = _compose_section(path, m, T)
            util = utilisation(poly, task.limits)
            nu, name, axis = critical_factor(util)
            history.append({"end_time_s": T, "factor": nu, "critical": f"{axis} {name}"})
            if abs(nu - 1.0) <= tolerance:
                break
            T *= nu                                     # (5.14)-(5.15)
        poly = _compose_section(path, m, T)
        util = utilisation(poly, task.limits)          # of the section as it is kept
        nu, name, axis = critical_factor(util)
        polys.append(poly.shifted(t_offset))
        sections.append((t_offset, t_offset + T))
        setpoint_times += list(t_offset + poly.breaks[1:])
        iterations.append(history)
        actives.append({"limit": name, "piston": axis, "t": util[name][axis]["t"] + t_offset,
                        "section": len(sections) - 1, "factor": nu})
        t_offset += T
    breaks = np.concatenate([polys[0].breaks] + [p.breaks[1:] for p in polys[1:]])
    coeffs = np.concatenate([p.coeffs for p in polys])
    full = PiecewisePoly(breaks, coeffs)
    util = utilisation(full, task.limits)
    # every section is scaled until its own constraint is at its limit, so all of them tie
    # to the tolerance: the trajectory's active constraint is the first section's at the
    # top (not whichever the last digit of the maxima picks)
    top = max(a["factor"] for a in actives)
    first = next(a for a in actives if a["factor"] >= top - tolerance)
    traj = Trajectory(full, rig, task, "thesis", np.array(setpoint_times), sections,
                      {"limit": first["limit"], "piston": first["piston"], "t": first["t"]}, util,
                      time.perf_counter() - t_start,
                      {"iterations": iterations, "section_active_constraints": actives})
    if check:
        check_trajectory(traj)
    return traj
