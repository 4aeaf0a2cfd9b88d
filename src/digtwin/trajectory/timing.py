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
from numba import njit

from .piecewise import PiecewisePoly

__all__ = ["profile_timing", "moving_average", "fir_timing", "double_s_timing", "double_s_phases", "compose",
           "times_at", "chain_rule", "interval_times"]


def chain_rule(path: PiecewisePoly, s, sd, sdd, sddd):
    """The pistons' velocity, acceleration and jerk, each (n, nch), along the path q(s)
    at path positions `s` with ds/dt `sd`, d2s/dt2 `sdd` and d3s/dt3 `sddd`:
    q1 sd, q2 sd^2 + q1 sdd, q3 sd^3 + 3 q2 sd sdd + q1 sddd (qk the k-th derivative in s)."""
    q1, q2, q3 = path.derivatives(s, (1, 2, 3))
    sd, sdd, sddd = (np.asarray(v, float)[:, None] for v in (sd, sdd, sddd))
    return q1 * sd, q2 * sd ** 2 + q1 * sdd, q3 * sd ** 3 + 3 * q2 * sd * sdd + q1 * sddd


def interval_times(s, x) -> np.ndarray:
    """The durations of the grid intervals of a profile x = (ds/dt)^2 with constant path
    acceleration on each: 2 ds / (sqrt(x_i) + sqrt(x_i+1))."""
    r = np.sqrt(np.maximum(np.asarray(x, float), 0.0))
    return 2 * np.diff(np.asarray(s, float)) / np.maximum(r[:-1] + r[1:], 1e-300)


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


@njit(cache=True)
def _binomials(n):
    """C(i, k) for i, k < n, as an (n, n) table."""
    binom = np.ones((n, n))
    for i in range(1, n):
        for k in range(1, i):
            binom[i, k] = binom[i - 1, k - 1] + binom[i - 1, k]
    return binom


@njit(cache=True)
def _reexpand_row(row, mu, rho, binom, out):
    """The polynomial `row` in sigma re-expanded in lambda with sigma = mu + rho lambda,
    into `out`: coefficient k is rho^k sum_i C(i, k) row_i mu^(i-k)."""
    n = row.size
    rk = 1.0
    for k in range(n):
        v = 0.0
        mp = 1.0
        for q in range(k, n):
            v += binom[q, k] * row[q] * mp
            mp *= mu
        out[k] = v * rk
        rk *= rho


@njit(cache=True)
def _reexpand(c, mu, rho):
    """Each row's polynomial c (m, d+1) in sigma, re-expanded in lambda with sigma =
    mu + rho lambda (exact)."""
    m, n = c.shape
    out = np.empty((m, n))
    binom = _binomials(n)
    for r in range(m):
        _reexpand_row(c[r], mu[r], rho[r], binom, out[r])
    return out


def profile_timing(s, x) -> PiecewisePoly:
    """The timing of the profile `x` = (ds/dt)^2 on the grid `s` (rest at both ends,
    constant path acceleration on each interval): a C^1 piecewise quadratic s(t)."""
    s = np.asarray(s, float)
    x = np.maximum(np.asarray(x, float), 0.0)
    r = np.sqrt(x)
    ds = np.diff(s)
    dt = interval_times(s, x)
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
    cf = _average_kernel(np.ascontiguousarray(C), B, nb, tau, s_first, s_last, S_end)
    return PiecewisePoly(nb, cf[:, :, None])


@njit(cache=True)
def _average_kernel(C, B, nb, tau, s_first, s_last, S_end):
    """The pieces on the breaks `nb` of (Sigma(t) - Sigma(t - tau)) / tau, Sigma the
    antiderivative of s(t) (pieces `C` (m, n + 1) in sigma on the breaks `B`), linear
    before and after the timing (s held at s_first, s_last)."""
    m, n1 = C.shape
    npc = nb.size - 1
    T0, T1 = B[0], B[-1]
    out = np.zeros((npc, n1))
    loc = np.empty(n1)
    binom = _binomials(n1)
    for i in range(npc):
        hn = nb[i + 1] - nb[i]
        for side in range(2):
            t0 = nb[i] - (tau if side else 0.0)
            mid = t0 + 0.5 * hn
            if mid < T0 or mid > T1:
                loc[:] = 0.0
                if mid < T0:
                    loc[0] = s_first * (t0 - T0)
                    loc[1] = s_first * hn
                else:
                    loc[0] = S_end + s_last * (t0 - T1)
                    loc[1] = s_last * hn
            else:
                p = min(max(np.searchsorted(B, mid, side="right") - 1, 0), m - 1)
                hp = B[p + 1] - B[p]
                _reexpand_row(C[p], (t0 - B[p]) / hp, hn / hp, binom, loc)
            sgn = -1.0 if side else 1.0
            for k in range(n1):
                out[i, k] += sgn * loc[k] / tau
    out[0, 0] = s_first
    return out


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


@njit(cache=True)
def _times_at_kernel(c, p, values):
    """Local variables in [0, 1] at which the pieces c[p] (rows of coefficients, lowest
    power first, non-decreasing) reach `values`: 12 bisections, then 6 Newton steps kept
    within the bracket."""
    n = c.shape[1]
    out = np.empty(values.size)
    for v in range(values.size):
        cp = c[p[v]]
        lo, hi = 0.0, 1.0
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            f = cp[n - 1]
            for i in range(n - 2, -1, -1):
                f = f * mid + cp[i]
            if f < values[v]:
                lo = mid
            else:
                hi = mid
        x = 0.5 * (lo + hi)
        for _ in range(6):
            f = cp[n - 1]
            d = (n - 1) * cp[n - 1]
            for i in range(n - 2, -1, -1):
                f = f * x + cp[i]
                if i >= 1:
                    d = d * x + i * cp[i]
            if d > 0:
                x = min(max(x - (f - values[v]) / d, lo), hi)
        out[v] = x
    return out


def times_at(timing: PiecewisePoly, values) -> np.ndarray:
    """The times at which the non-decreasing timing s(t) reaches `values`: inside the
    piece that holds each, bisection to 2^-12 of it, then Newton steps kept within
    the bracket (to the last bits)."""
    values = np.atleast_1d(np.asarray(values, float))
    if values.size == 0:
        return np.empty(0)
    c = np.ascontiguousarray(timing.coeffs[:, :, 0])
    p = np.clip(np.searchsorted(c[:, 0], values, side="right") - 1, 0, c.shape[0] - 1)
    x = _times_at_kernel(c, p, values)
    return timing.breaks[p] + x * np.diff(timing.breaks)[p]


@njit(cache=True)
def _compose_kernel(tb, c, nb, K, P):
    """The pieces of q(s(t)) on the breaks `nb`: the timing (breaks `tb`, rows `c` in
    sigma) re-expanded on each new piece, then the path piece (breaks `K`, coefficients
    `P` (mk, dp + 1, nch) in its own sigma) it lies on composed with it by Horner's
    rule in polynomials."""
    npc = nb.size - 1
    nt = c.shape[1]
    dp = P.shape[1] - 1
    nch = P.shape[2]
    deg = (nt - 1) * dp
    out = np.zeros((npc, deg + 1, nch))
    sc = np.empty(nt)
    sig = np.empty(nt)
    acc = np.empty((deg + 1, nch))
    new = np.empty((deg + 1, nch))
    binom = _binomials(nt)
    for i in range(npc):
        a, b = nb[i], nb[i + 1]
        p = min(max(np.searchsorted(tb, a + 0.5 * (b - a), side="right") - 1, 0), c.shape[0] - 1)
        hp = tb[p + 1] - tb[p]
        _reexpand_row(c[p], (a - tb[p]) / hp, (b - a) / hp, binom, sc)       # the timing on the new piece
        s_mid = 0.0
        w = 1.0
        for k in range(nt):
            s_mid += sc[k] * w
            w *= 0.5
        j = min(max(np.searchsorted(K, s_mid, side="right") - 1, 0), K.size - 2)
        dK = K[j + 1] - K[j]
        for k in range(nt):
            sig[k] = sc[k] / dK
        sig[0] -= K[j] / dK
        # Horner: acc = P_dp; acc = acc sig + P_m for m = dp - 1 ... 0
        acc[:, :] = 0.0
        for ch in range(nch):
            acc[0, ch] = P[j, dp, ch]
        cur = 0                                          # degree of acc
        for m in range(dp - 1, -1, -1):
            new[:cur + nt, :] = 0.0
            for q in range(cur + 1):
                for r in range(nt):
                    for ch in range(nch):
                        new[q + r, ch] += acc[q, ch] * sig[r]
            cur += nt - 1
            for ch in range(nch):
                new[0, ch] += P[j, m, ch]
            acc[:cur + 1, :] = new[:cur + 1, :]
        out[i, :cur + 1, :] = acc[:cur + 1, :]
    return out


def compose(path: PiecewisePoly, timing: PiecewisePoly) -> PiecewisePoly:
    """The trajectory q(s(t)) of the path `path` (pieces in s) along the timing s(t)
    (cubic pieces): split where s(t) crosses the path's knots, each piece the exact
    composition (degree 3 x the path's)."""
    c = np.ascontiguousarray(timing.coeffs[:, :, 0])
    s_lo, s_hi = c[0, 0], float(np.sum(c[-1]))
    K = path.breaks
    inner = K[(K > s_lo) & (K < s_hi)]
    tk = times_at(timing, inner) if inner.size else np.empty(0)
    nb = np.unique(np.concatenate([timing.breaks, tk]))
    keep = np.concatenate([[True], np.diff(nb) > 1e-13 * max(timing.duration, 1.0)])
    nb = nb[keep]
    nb[-1] = timing.breaks[-1]
    out = _compose_kernel(timing.breaks, c, nb, K, np.ascontiguousarray(path.coeffs))
    return PiecewisePoly(nb, out)
