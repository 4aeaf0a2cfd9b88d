r"""Exact timings s(t) along a path and the pistons' trajectory q(s(t)) they make.

A timing here is a piecewise cubic s(t) (C^2: position, speed and acceleration
continuous along the path, the path jerk piecewise constant), held as a one-channel
:class:`~digtwin.trajectory.piecewise.PiecewisePoly`. Composed with the path q(s)
(cubic pieces in s) it gives the pistons' trajectory exactly: degree 9 pieces in time,
split wherever s(t) crosses a knot of the path, so the trajectory follows the path
exactly (not a spline through samples of it) and the limit checks of
:func:`~digtwin.trajectory.trajectory.utilisation` see the true derivatives.

Two timings:

- :func:`fir_timing`: the velocity + acceleration time-optimal profile x(s) =
  (ds/dt)^2 of the reachability passes (constant path acceleration on each grid
  interval: s(t) piecewise quadratic) averaged over a moving window of length tau
  (an FIR jerk limiter): the exact moving average of s(t) itself, since the average
  of ds/dt over [t - tau, t] is (s(t) - s(t - tau)) / tau. The distance is kept, the
  acceleration stays within the profile's, the path jerk is the change of the path
  acceleration over the window divided by tau (a step of a becomes a ramp of a/tau),
  and the timing lasts tau longer.
- :func:`double_s_timing`: the rest-to-rest jerk-limited double-S (seven phases of
  constant jerk; Biagiotti & Melchiorri, *Trajectory Planning for Automatic Machines
  and Robots*, 2008, sec. 3.4) of the path parameter: the time-optimal timing of a
  straight line in joint space, and on a gently curved one-segment piece often
  better than the filtered profile.
"""

from __future__ import annotations

import numpy as np

from .piecewise import PiecewisePoly

__all__ = ["profile_timing", "moving_average", "fir_timing", "double_s_timing", "double_s_phases", "compose",
           "times_at"]


def _cubic_pieces(breaks, s0, v0, a0, jerks) -> PiecewisePoly:
    """The piecewise cubic with constant jerk `jerks[i]` on [breaks[i], breaks[i+1]]
    from (s0, v0, a0) at breaks[0]."""
    h = np.diff(breaks)
    n = h.size
    s, v, a = np.empty(n), np.empty(n), np.empty(n)
    x, xd, xdd = float(s0), float(v0), float(a0)
    for i in range(n):
        s[i], v[i], a[i] = x, xd, xdd
        J, hi = jerks[i], h[i]
        x, xd, xdd = x + xd * hi + xdd * hi ** 2 / 2 + J * hi ** 3 / 6, xd + xdd * hi + J * hi ** 2 / 2, xdd + J * hi
    c = np.stack([s, v * h, a * h ** 2 / 2, np.asarray(jerks, float) * h ** 3 / 6], axis=1)[:, :, None]
    return PiecewisePoly(breaks, c)


def _reexpand(c, mu, rho):
    """Each row's polynomial c (m, d+1) in sigma, re-expanded in lambda with sigma =
    mu + rho lambda (exact): coefficient k is rho^k sum_i C(i, k) c_i mu^(i-k)."""
    from math import comb
    m, n = c.shape
    mp = np.ones((n, m))
    for i in range(1, n):
        mp[i] = mp[i - 1] * mu
    out = np.empty_like(c)
    rk = np.ones(m)
    for k in range(n):
        acc = np.zeros(m)
        for i in range(k, n):
            acc += comb(i, k) * c[:, i] * mp[i - k]
        out[:, k] = acc * rk
        rk = rk * rho
    return out


def profile_timing(s, x) -> PiecewisePoly:
    """The timing of the profile `x` = (ds/dt)^2 on the grid `s` (rest at both ends,
    constant path acceleration on each interval): a C^1 piecewise quadratic s(t)."""
    s = np.asarray(s, float)
    x = np.maximum(np.asarray(x, float), 0.0)
    r = np.sqrt(x)
    ds = np.diff(s)
    dt = 2 * ds / np.maximum(r[:-1] + r[1:], 1e-300)
    tb = np.concatenate([[0.0], np.cumsum(dt)])
    u = (x[1:] - x[:-1]) / (2 * ds)
    c = np.stack([s[:-1], r[:-1] * dt, u * dt ** 2 / 2], axis=1)
    c[-1, 2] += s[-1] - float(np.sum(c[-1]))          # the end exactly at s[-1]
    return PiecewisePoly(tb, c[:, :, None])


def moving_average(timing: PiecewisePoly, tau: float) -> PiecewisePoly:
    """The average of s(t) over [t - tau, t] (s held at its ends before and after):
    one degree more, one more continuous derivative, tau longer. Its speed is the
    average of the speed over the window, so an acceleration step of a becomes a ramp
    of slope a / tau."""
    c = timing.coeffs[:, :, 0]
    B = timing.breaks
    m, n = c.shape
    h = np.diff(B)
    # the antiderivative Sigma(t) = int_{B0}^t s, piece by piece (one degree more)
    C = np.zeros((m, n + 1))
    C[:, 1:] = c * (h[:, None] / np.arange(1, n + 1)[None, :])
    C[:, 0] = np.concatenate([[0.0], np.cumsum(np.sum(C[:, 1:], axis=1))[:-1]])
    s_first, s_last = c[0, 0], float(np.sum(c[-1]))
    S_end = float(C[-1].sum())
    T0, T1 = B[0], B[-1]
    nb = np.unique(np.concatenate([B, B + tau]))
    nb = nb[(nb >= T0) & (nb <= T1 + tau)]
    keep = np.concatenate([[True], np.diff(nb) > 1e-12 * max(T1 + tau - T0, 1.0)])
    nb = nb[keep]
    nb[-1] = T1 + tau
    a = nb[:-1]
    hn = np.diff(nb)

    def local(t0):
        """Sigma on [t0, t0 + hn] in its own variable (linear outside the timing)."""
        mid = t0 + 0.5 * hn
        p = np.clip(np.searchsorted(B, mid, side="right") - 1, 0, m - 1)
        out = _reexpand(C[p], (t0 - B[p]) / h[p], hn / h[p])
        before, after = mid < T0, mid > T1
        lin = np.zeros_like(out)
        lin[:, 0] = np.where(before, s_first * (t0 - T0), S_end + s_last * (t0 - T1))
        lin[:, 1] = np.where(before, s_first, s_last) * hn
        return np.where((before | after)[:, None], lin, out)

    cf = (local(a) - local(a - tau)) / tau
    cf[0, 0] = s_first
    return PiecewisePoly(nb, cf[:, :, None])


def fir_timing(s, x, tau, passes: int = 1) -> PiecewisePoly:
    """The profile's timing (:func:`profile_timing`) averaged `passes` times, over
    windows of tau, tau/4, tau/16, ... [s]."""
    timing = profile_timing(s, x)
    for k in range(passes):
        timing = moving_average(timing, tau / 4 ** k)
    return timing


def double_s_phases(L: float, v: float, a: float, j: float):
    """Switching times (8,) and jerks (7,) of the rest-to-rest double-S over a
    distance L > 0 with limits v, a, j > 0 (phases of zero length included)."""
    if v * j >= a * a:
        Tj, Ta = a / j, a / j + v / a
    else:
        Tj = np.sqrt(v / j)
        Ta = 2 * Tj
    Tv = L / v - Ta
    if Tv < 0:                                   # the velocity limit is not reached
        Tv = 0.0
        if L >= 2 * a ** 3 / j ** 2:
            Tj = a / j
            Ta = Tj / 2 + np.sqrt(Tj ** 2 / 4 + L / a)
        else:                                    # nor the acceleration limit
            Tj = (L / (2 * j)) ** (1 / 3)
            Ta = 2 * Tj
    T = 2 * Ta + Tv
    sw = np.array([0.0, Tj, Ta - Tj, Ta, Ta + Tv, Ta + Tv + Tj, T - Tj, T])
    return sw, np.array([j, 0.0, -j, 0.0, -j, 0.0, j])


def double_s_timing(k0: float, k1: float, v: float, a: float, j: float) -> PiecewisePoly:
    """The double-S timing of the path parameter from k0 to k1 (limits on ds/dt and its
    derivatives). The second half is the mirror image of the first, s(t) = k1 - (s_acc(T
    - t) - k0), so both ends are at rest exactly (integrating the phases one after the
    other would leave rounding in the last, short ones)."""
    sw, jk = double_s_phases(k1 - k0, v, a, j)
    T = sw[-1]
    half = 0.5 * T
    # the first half: the acceleration phases and half the cruise
    cuts = np.concatenate([sw[sw < half], [half]])
    keep = np.concatenate([[True], np.diff(cuts) > 1e-12 * T])
    cuts = cuts[keep]
    cuts[-1] = half
    first = _cubic_pieces(cuts, k0, 0.0, 0.0, jk[np.searchsorted(sw, cuts[:-1], side="right") - 1])
    c = first.coeffs[:, :, 0]
    # the mirror: on [T - b, T - a], s(sigma) = k1 + k0 - P(1 - sigma)
    m = _reexpand(c[::-1], np.ones(c.shape[0]), -np.ones(c.shape[0]))
    m = -m
    m[:, 0] += k1 + k0
    breaks = np.concatenate([cuts, T - cuts[-2::-1]])
    return PiecewisePoly(breaks, np.concatenate([c, m])[:, :, None])


def times_at(timing: PiecewisePoly, values) -> np.ndarray:
    """The times at which the non-decreasing timing s(t) reaches `values`: inside the
    piece that holds each, bisection to 2^-12 of it, then Newton steps kept within
    the bracket (to the last bits)."""
    values = np.atleast_1d(np.asarray(values, float))
    if values.size == 0:
        return np.empty(0)
    c = timing.coeffs[:, :, 0]
    start = c[:, 0]
    p = np.clip(np.searchsorted(start, values, side="right") - 1, 0, start.size - 1)
    cp = c[p]
    n = cp.shape[1]
    dc = cp[:, 1:] * np.arange(1, n)[None, :]

    def horner(cc, x):
        f = cc[:, -1].copy()
        for i in range(cc.shape[1] - 2, -1, -1):
            f = f * x + cc[:, i]
        return f

    lo, hi = np.zeros(values.size), np.ones(values.size)
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        below = horner(cp, mid) < values
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    x = 0.5 * (lo + hi)
    for _ in range(6):
        f, d = horner(cp, x) - values, horner(dc, x)
        step = np.where(d > 0, f / np.where(d > 0, d, 1.0), 0.0)
        x = np.clip(x - step, lo, hi)
    return timing.breaks[p] + x * np.diff(timing.breaks)[p]


def _pmul(a, b):
    """Products of polynomials row by row (coefficients lowest power first)."""
    out = np.zeros((a.shape[0], a.shape[1] + b.shape[1] - 1))
    for i in range(a.shape[1]):
        out[:, i:i + b.shape[1]] += a[:, i:i + 1] * b
    return out


def compose(path: PiecewisePoly, timing: PiecewisePoly) -> PiecewisePoly:
    """The trajectory q(s(t)) of the path `path` (pieces in s) along the timing s(t)
    (cubic pieces): split where s(t) crosses the path's knots, each piece the exact
    composition (degree 3 x the path's)."""
    c = timing.coeffs[:, :, 0]
    s_lo, s_hi = c[0, 0], float(np.sum(c[-1]))
    K = path.breaks
    inner = K[(K > s_lo) & (K < s_hi)]
    tk = times_at(timing, inner) if inner.size else np.empty(0)
    nb = np.unique(np.concatenate([timing.breaks, tk]))
    keep = np.concatenate([[True], np.diff(nb) > 1e-13 * max(timing.duration, 1.0)])
    nb = nb[keep]
    nb[-1] = timing.breaks[-1]
    a, b = nb[:-1], nb[1:]
    # each new piece's s in its own variable, re-expanded from its parent's
    p = np.clip(np.searchsorted(timing.breaks, a + 0.5 * (b - a), side="right") - 1, 0, c.shape[0] - 1)
    hp = np.diff(timing.breaks)[p]
    sc = _reexpand(c[p], (a - timing.breaks[p]) / hp, (b - a) / hp)
    # the path piece each lies on, and its local variable sigma = (s - K_j) / dK_j
    s_mid = np.sum(sc * 0.5 ** np.arange(sc.shape[1])[None, :], axis=1)
    jj = np.clip(np.searchsorted(K, s_mid, side="right") - 1, 0, K.size - 2)
    dK = np.diff(K)[jj]
    sig = sc / dK[:, None]
    sig[:, 0] -= K[jj] / dK
    P = path.coeffs[jj]                                  # (m, deg+1, nch)
    deg = P.shape[1] - 1
    out = np.zeros((a.size, (sc.shape[1] - 1) * deg + 1, P.shape[2]))
    power = np.ones((a.size, 1))
    for m in range(deg + 1):
        out[:, :power.shape[1]] += P[:, m, None, :] * power[:, :, None]
        if m < deg:
            power = _pmul(power, sig)
    return PiecewisePoly(nb, out)
