"""The exact timings of the optimal planner (digtwin.trajectory.timing) against what they
did not make: the moving average taken by quadrature, the chain rule on the path, the
closed-form double-S, and seeded random profiles (hypothesis)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from digtwin.trajectory.piecewise import PiecewisePoly
from digtwin.trajectory.timing import (compose, double_s_phases, double_s_timing, fir_timing, moving_average,
                                       profile_timing, times_at)


def _profile(seed, n=60):
    """A rest-to-rest (ds/dt)^2 profile on an uneven grid."""
    rng = np.random.default_rng(seed)
    s = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, n))])
    s = 3.0 * s / s[-1]
    x = rng.uniform(0.05, 1.0, n + 1) * np.sin(np.pi * s / 3.0) ** 2
    x[0] = x[-1] = 0.0
    return s, x


def _plain_s(s, x, t):
    """s(t) of the profile by integrating its constant-acceleration intervals directly."""
    r = np.sqrt(x)
    out = np.empty_like(t)
    t0 = 0.0
    bounds = []
    for i in range(s.size - 1):
        dt = 2 * (s[i + 1] - s[i]) / (r[i] + r[i + 1])
        bounds.append((t0, t0 + dt, s[i], r[i], (x[i + 1] - x[i]) / (2 * (s[i + 1] - s[i]))))
        t0 += dt
    for k, tk in enumerate(t):
        if tk <= 0:
            out[k] = s[0]
            continue
        if tk >= t0:
            out[k] = s[-1]
            continue
        for a, b, si, ri, ui in bounds:
            if a <= tk < b:
                d = tk - a
                out[k] = si + ri * d + ui * d * d / 2
                break
    return out, t0


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), tau=st.floats(0.01, 0.5))
def test_moving_average_is_the_average_by_quadrature(seed, tau):
    s, x = _profile(seed)
    f = fir_timing(s, x, tau)
    _, T = _plain_s(s, x, np.array([0.0]))
    assert f.duration == pytest.approx(T + tau, rel=1e-12)
    t = np.linspace(0.0, f.duration, 41)
    # Gauss-Legendre over the window, on the plain integration of the profile
    g, w = np.polynomial.legendre.leggauss(200)
    num = [np.sum(w * _plain_s(s, x, tk - tau / 2 + tau / 2 * g)[0]) / 2 for tk in t]
    np.testing.assert_allclose(f(t)[:, 0], num, atol=1e-6)
    # rest at both ends, and C2 across every break
    for o in (1, 2):
        assert abs(f(0.0, o)[0, 0]) < 1e-12 and abs(f(f.duration, o)[0, 0]) < 1e-9
    inner = f.breaks[1:-1]
    for o in range(3):
        jump = np.abs(f(inner - 1e-11, o) - f(inner + 1e-11, o))
        assert np.max(jump) < 1e-6 * (1 + np.max(np.abs(f(inner, o))))


def test_a_second_average_adds_a_degree_and_keeps_the_distance():
    s, x = _profile(3)
    one = profile_timing(s, x)
    two = moving_average(moving_average(one, 0.1), 0.025)
    assert two.coeffs.shape[1] == one.coeffs.shape[1] + 2
    assert two(two.duration)[0, 0] == pytest.approx(s[-1], abs=1e-12)
    assert two.duration == pytest.approx(one.duration + 0.125, rel=1e-12)
    # its path acceleration is the average of the single average's over the second window
    t = np.linspace(0.2, two.duration - 0.2, 9)
    g, w = np.polynomial.legendre.leggauss(64)
    f1 = moving_average(one, 0.1)
    num = [np.sum(w * f1(tk - 0.0125 + 0.0125 * g, 2)[:, 0]) / 2 for tk in t]
    np.testing.assert_allclose(two(t, 2)[:, 0], num, rtol=1e-6, atol=1e-9)


def test_composition_is_the_path_along_the_timing_by_the_chain_rule():
    rng = np.random.default_rng(7)
    K = np.array([0.0, 0.7, 1.5, 2.2, 3.0])
    path = PiecewisePoly(K, rng.normal(0.0, 0.1, (4, 4, 2)))
    s, x = _profile(11)
    timing = fir_timing(s, x, 0.08)
    q = compose(path, timing)
    assert q.coeffs.shape[1] == 10                      # cubic path, cubic timing: degree 9
    t = np.linspace(0.0, q.duration, 3001)
    sv = timing(t)[:, 0]
    sd, sdd, sddd = (timing(t, o)[:, 0] for o in (1, 2, 3))
    q1, q2, q3 = path(sv, 1), path(sv, 2), path(sv, 3)
    np.testing.assert_allclose(q(t), path(sv), atol=1e-13)
    np.testing.assert_allclose(q(t, 1), q1 * sd[:, None], atol=1e-11)
    np.testing.assert_allclose(q(t, 2), q2 * sd[:, None] ** 2 + q1 * sdd[:, None], atol=1e-9)
    np.testing.assert_allclose(q(t, 3), q3 * sd[:, None] ** 3 + 3 * q2 * (sd * sdd)[:, None] + q1 * sddd[:, None],
                               atol=1e-7)
    # the path's knots are breaks in time, where s(t) reaches them
    tk = times_at(timing, K[1:-1])
    np.testing.assert_allclose(timing(tk)[:, 0], K[1:-1], atol=1e-13)
    assert np.all(np.min(np.abs(q.breaks[:, None] - tk[None, :]), axis=0) < 1e-12)


@pytest.mark.parametrize("L, v, a, j", [(2.0, 0.5, 1.0, 5.0), (0.2, 0.5, 1.0, 5.0), (0.01, 0.5, 1.0, 5.0),
                                        (1.0, 0.3, 1.0, 1e4), (1.0, 0.3, 0.05, 1.0)])
def test_double_s_meets_its_limits_and_the_closed_form_time(L, v, a, j):
    p = double_s_timing(0.5, 0.5 + L, v, a, j)
    sw, _ = double_s_phases(L, v, a, j)
    assert p.duration == pytest.approx(sw[-1], rel=1e-12)
    # Biagiotti & Melchiorri (3.30)-(3.31) with the limits reached: T = L/v + v/a + a/j
    if L / v >= v / a + a / j and v * j >= a * a:
        assert p.duration == pytest.approx(L / v + v / a + a / j, rel=1e-12)
    assert p.breaks[-1] - p.breaks[0] == pytest.approx(p.duration)
    for o, lim in ((1, v), (2, a), (3, j)):
        mx, _ = p.max_abs(o)
        assert mx[0] <= lim * (1 + 1e-9)
    for o in (1, 2):
        assert p(0.0, o)[0, 0] == 0.0 and abs(p(p.duration, o)[0, 0]) < 1e-12
    assert p(p.duration)[0, 0] == pytest.approx(0.5 + L, abs=1e-15)


@settings(max_examples=40, deadline=None)
@given(v=st.floats(0.05, 2.0), a=st.floats(0.02, 2.0), j=st.floats(0.05, 5.0), seed=st.integers(0, 2 ** 31))
def test_the_double_s_estimate_without_building_it_is_the_built_timing_s(v, a, j, seed):
    """The double-S search estimates each shape from its switching times alone (the
    compiled `_double_s_factor`); it must give what sampling the built timing gives."""
    from digtwin.trajectory.optimal import _double_s_factor, _sampled_factor
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 6))
    path = PiecewisePoly(np.arange(m + 1.0), rng.normal(size=(m, 4, 2)))

    class Lim:
        velocity, acceleration, jerk = (np.array([0.1, 0.2]), np.array([0.5, 0.4]), np.array([2.0, 3.0]))

    class Path:
        poly = path
    sw, jk = double_s_phases(float(m), v, a, j)
    lims = np.array([Lim.velocity, Lim.acceleration, Lim.jerk])
    fast = _double_s_factor(sw, jk, 0.0, float(m), path.breaks, np.ascontiguousarray(path.coeffs), lims, 400)
    built = _sampled_factor(Path, double_s_timing(0.0, float(m), v, a, j), Lim)
    assert fast == pytest.approx(built, rel=1e-12)
