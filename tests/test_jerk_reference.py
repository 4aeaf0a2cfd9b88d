"""The jerk-limited reference of the planner benchmark (issue 14) against what it did not
make: the analytic time-optimal double-S profile of a straight line in joint space
(Biagiotti & Melchiorri, Trajectory Planning for Automatic Machines and Robots, 2008,
sec. 3.4), and its own timing re-checked on a denser sample than its verification's."""

from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("casadi")

from digtwin.trajectory.jerk_reference import _verify, jerk_limited_piece  # noqa: E402
from digtwin.trajectory.piecewise import PiecewisePoly  # noqa: E402


def double_s_time(L, v, a, j):
    """Rest-to-rest minimum time over distance L under |v|, |a|, |j| limits (closed form)."""
    Tj, Ta = (a / j, a / j + v / a) if v * j >= a * a else (np.sqrt(v / j), 2 * np.sqrt(v / j))
    if L / v >= Ta:                                       # the velocity limit is reached
        return L / v + Ta
    if L >= 2 * a ** 3 / j ** 2:                          # the acceleration limit is, the velocity not
        Tj = a / j
        return 2 * (Tj / 2 + np.sqrt(Tj ** 2 / 4 + L / a))
    return 4 * (L / (2 * j)) ** (1 / 3)                   # neither: a pure jerk profile


def _line(L):
    # the horizontal piston moves L over s in [0, 1], the tilt piston holds still
    return PiecewisePoly([0.0, 1.0], np.array([[[0.10, 0.20], [L, 0.0]]]))


def _limits(v, a, j):
    return SimpleNamespace(velocity=np.array([v, v]), acceleration=np.array([a, a]), jerk=np.array([j, j]))


@pytest.mark.parametrize("L, v, a, j", [
    (0.20, 0.10, 0.5, 5.0),      # all three limits reached
    (0.05, 0.20, 0.5, 5.0),      # the velocity limit not reached
    (0.002, 0.20, 0.5, 5.0),     # a pure jerk profile
    (0.30, 0.15, 0.3, 2.0),      # the dig task's ratios a/j = 0.15 s
])
def test_reference_reaches_the_analytic_double_s_time(L, v, a, j):
    r = jerk_limited_piece(_line(L), 0.0, 1.0, _limits(v, a, j), 300)
    T = double_s_time(L, v, a, j)
    assert r["status"] == "Solve_Succeeded"
    # verified feasible, so never below the optimum; and within 0.05 % of it
    assert T * (1 - 1e-9) <= r["duration_s"] <= T * 1.0005


def test_reference_timing_holds_every_limit_on_a_denser_sample():
    # a curved path (the seed's rig: a cubic in s per piston) re-checked 8x denser
    poly = PiecewisePoly([0.0, 1.0], np.array([[[0.10, 0.20], [0.12, -0.05], [0.03, 0.04], [-0.02, 0.01]]]))
    lim = _limits(0.08, 0.3, 3.0)
    r = jerk_limited_piece(poly, 0.0, 1.0, lim, 120)
    _, util = _verify(poly, r["s"], r["sdot"], r["sddot"], r["tau"], r["sdddot"], lim, per=96)
    nu = r["scale"]
    assert util["velocity"] <= nu * (1 + 1e-6)
    assert util["acceleration"] <= nu ** 2 * (1 + 1e-6)
    assert util["jerk"] <= nu ** 3 * (1 + 1e-4)
    assert util["path_residual"] < 1e-9
    assert r["duration_s"] == pytest.approx(np.sum(r["tau"]) * nu)
