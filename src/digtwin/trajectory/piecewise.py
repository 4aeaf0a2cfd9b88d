"""Piecewise polynomials in time with exact extrema.

A :class:`PiecewisePoly` holds, for each piece i on [t_i, t_{i+1}], a polynomial
in the local variable sigma = (t - t_i) / dt_i in [0, 1] per channel (lowest
power first). Working in sigma keeps high degrees (the seed's method composes a
cubic path with a quintic time map: degree 15) well conditioned. Derivatives in
time are d^r/dsigma^r / dt^r; uniform time scaling multiplies the breaks.

Extrema of |d^r q/dt^r| are exact to 1e-13 of the polynomial's scale: a compiled
branch and bound on the Bernstein enclosures (a polynomial on [0, 1] lies within the
hull of its Bernstein coefficients, and the end ones are its end values), halving
by de Casteljau only where the enclosure could beat the best value found (Lane and
Riesenfeld 1981; Garloff 1986). An independent path, the endpoints and the real
roots in (0, 1) of the next derivative (companion-matrix eigenvalues), is kept as
:meth:`PiecewisePoly.extrema_by_roots` and cross-checked in the tests.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["PiecewisePoly"]


_BERNSTEIN: dict = {}


def _bernstein(k: int) -> np.ndarray:
    """The (k, k) map from power-basis to Bernstein coefficients of degree k - 1:
    b_i = sum_{j <= i} C(i, j) / C(n, j) a_j (cached per degree)."""
    if k not in _BERNSTEIN:
        from math import comb
        n = k - 1
        T = np.zeros((k, k))
        for i in range(k):
            for j in range(i + 1):
                T[i, j] = comb(i, j) / comb(n, j) if n > 0 else 1.0
        _BERNSTEIN[k] = T
    return _BERNSTEIN[k]


#: the branch and bound stops where the enclosure is within this fraction of the
#: channel's largest Bernstein coefficient of the best value (or an interval is 2^-44 wide)
_EXTREMA_RTOL = 1e-13


@njit(cache=True)
def _extrema_kernel(c0, order, dtp, T, rtol):
    """Max and min per channel of the `order`-th time derivative of the polynomials
    `c0` (m, k0, nch) in sigma in [0, 1] on pieces of durations `dtp`; `T` the (k, k)
    power-to-Bernstein map of the derivative (k = k0 - order, at least 1). Returns
    ``(values (2, nch), piece (2, nch), sigma (2, nch))``, row 0 the max, row 1 the min."""
    m, k0, nch = c0.shape
    k = T.shape[0]
    val = np.empty((2, nch))
    piece = np.zeros((2, nch), np.int64)
    sig = np.zeros((2, nch))
    B = np.empty((m, k))
    depth_max = 44
    stack = np.empty((2 * depth_max + 4, k))
    st_a = np.empty(2 * depth_max + 4)
    st_w = np.empty(2 * depth_max + 4)
    tmp = np.empty(k)
    c = np.zeros(k)
    fac = np.ones(k)                                     # (q + order)! / q!
    for q in range(k):
        for z in range(q + 1, q + order + 1):
            fac[q] *= z
    for ch in range(nch):
        # the Bernstein coefficients of every piece (the first and last: its end values)
        cmax = 0.0
        for i in range(m):
            scale = dtp[i] ** order
            for q in range(k):
                c[q] = c0[i, q + order, ch] * fac[q] if q + order < k0 else 0.0
            for r in range(k):
                acc = 0.0
                for q in range(r + 1):
                    acc += T[r, q] * c[q]
                B[i, r] = acc / scale
                if abs(B[i, r]) > cmax:
                    cmax = abs(B[i, r])
        for side in range(2):
            sg = 1.0 if side == 0 else -1.0
            best = -np.inf
            bp = 0
            bs = 0.0
            for i in range(m):
                if sg * B[i, 0] > best:
                    best, bp, bs = sg * B[i, 0], i, 0.0
                if sg * B[i, k - 1] > best:
                    best, bp, bs = sg * B[i, k - 1], i, 1.0
            tol = rtol * cmax + 1e-300
            for i in range(m):
                ub = sg * B[i, 0]
                for r in range(1, k):
                    ub = max(ub, sg * B[i, r])
                if ub <= best + tol:
                    continue
                top = 0
                for r in range(k):
                    stack[0, r] = sg * B[i, r]
                st_a[0] = 0.0
                st_w[0] = 1.0
                top = 1
                while top > 0:
                    top -= 1
                    ub = stack[top, 0]
                    for r in range(1, k):
                        ub = max(ub, stack[top, r])
                    if ub <= best + tol:
                        continue
                    a0 = st_a[top]
                    w = st_w[top]
                    # de Casteljau at the middle: left into slot top, right into top + 1
                    for r in range(k):
                        tmp[r] = stack[top, r]
                    right_last = tmp[k - 1]
                    stack[top + 1, k - 1] = right_last
                    for r in range(1, k):
                        for j in range(k - r):
                            tmp[j] = 0.5 * (tmp[j] + tmp[j + 1])
                        stack[top, r] = tmp[0]
                        stack[top + 1, k - 1 - r] = tmp[k - 1 - r]
                    mid = stack[top, k - 1]
                    if mid > best:
                        best, bp, bs = mid, i, a0 + 0.5 * w
                    if w < 2.0 ** -depth_max:
                        continue
                    st_a[top + 1] = a0 + 0.5 * w
                    st_w[top + 1] = 0.5 * w
                    st_a[top] = a0
                    st_w[top] = 0.5 * w
                    top += 2
            val[side, ch] = sg * best
            piece[side, ch] = bp
            sig[side, ch] = bs
    return val, piece, sig


class PiecewisePoly:
    """``breaks`` (m+1,) increasing [s]; ``coeffs`` (m, deg+1, nch) in sigma, lowest power first."""

    def __init__(self, breaks, coeffs):
        self.breaks = np.asarray(breaks, float)
        self.coeffs = np.asarray(coeffs, float)
        if self.coeffs.ndim != 3 or self.coeffs.shape[0] != self.breaks.size - 1:
            raise ValueError("coeffs must be (pieces, degree + 1, channels) with one piece per interval")
        if np.any(np.diff(self.breaks) <= 0):
            raise ValueError("breaks must be strictly increasing")

    @property
    def duration(self) -> float:
        return float(self.breaks[-1] - self.breaks[0])

    @property
    def nch(self) -> int:
        return self.coeffs.shape[2]

    def scaled(self, factor: float) -> "PiecewisePoly":
        """The same path traversed `factor` times slower (t -> factor t)."""
        return PiecewisePoly(self.breaks[0] + factor * (self.breaks - self.breaks[0]), self.coeffs)

    def shifted(self, dt: float) -> "PiecewisePoly":
        return PiecewisePoly(self.breaks + dt, self.coeffs)

    def _deriv(self, order: int) -> np.ndarray:
        """Coefficients of d^order/dsigma^order, shape (m, deg+1-order, nch), cached."""
        cache = self.__dict__.setdefault("_dcache", {})
        if order not in cache:
            c = self.coeffs
            for _ in range(order):
                if c.shape[1] == 1:
                    c = np.zeros_like(c)
                else:
                    c = c[:, 1:] * np.arange(1, c.shape[1])[None, :, None]
            cache[order] = c
        return cache[order]

    def derivatives(self, t, orders) -> list:
        """``[self(t, r) for r in orders]``, the pieces found once."""
        t = np.atleast_1d(np.asarray(t, float))
        i = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, self.breaks.size - 2)
        dtp = np.diff(self.breaks)[i]
        sig = ((t - self.breaks[i]) / dtp)[:, None]
        out = []
        for order in orders:
            c = self._deriv(order)[i]                  # (n, k, nch)
            vals = c[:, -1]
            for k in range(c.shape[1] - 2, -1, -1):
                vals = vals * sig + c[:, k]
            out.append(vals / (dtp ** order)[:, None])
        return out

    def jumps(self, order: int) -> np.ndarray:
        """|the `order`-th derivative at the start of each piece less its value at the end
        of the one before|, shape (pieces - 1, nch): 0 where the polynomial is C^order there."""
        c = self._deriv(order)
        dtp = np.diff(self.breaks)[:, None] ** order
        end, start = c.sum(axis=1) / dtp, c[:, 0] / dtp
        return np.abs(start[1:] - end[:-1])

    def __call__(self, t, order: int = 0):
        """Values of the `order`-th time derivative at times `t`, shape (len(t), nch)."""
        t = np.atleast_1d(np.asarray(t, float))
        i = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, self.breaks.size - 2)
        dtp = np.diff(self.breaks)
        sig = (t - self.breaks[i]) / dtp[i]
        c = self._deriv(order)[i]                      # (n, k, nch)
        vals = c[:, -1]
        for k in range(c.shape[1] - 2, -1, -1):          # Horner in sigma
            vals = vals * sig[:, None] + c[:, k]
        return vals / (dtp[i] ** order)[:, None]

    def extrema(self, order: int):
        """Exact max and min of the `order`-th derivative per channel (to 1e-13 of its
        scale; see the module): ``(max (nch,), t_at_max (nch,), min (nch,), t_at_min (nch,))``."""
        k = max(self.coeffs.shape[1] - order, 1)
        dtp = np.diff(self.breaks)
        val, piece, sig = _extrema_kernel(np.ascontiguousarray(self.coeffs), int(order), dtp, _bernstein(k),
                                          _EXTREMA_RTOL)
        t = self.breaks[:-1][piece] + sig * dtp[piece]
        return val[0], t[0], val[1], t[1]

    def extrema_by_roots(self, order: int):
        """:meth:`extrema` by another way (the independent check of the tests):

        Candidates per piece: its ends and the real roots in (0, 1) of the next
        derivative (eigenvalues of its companion matrix). Roots are sought only on the
        pieces whose Bernstein enclosure (:meth:`bounds`) reaches beyond the best end
        value: the others cannot hold an extremum (branch and bound; still exact).
        """
        c = self._deriv(order)                           # (m, k, nch)
        m, k, nch = c.shape
        dtp = np.diff(self.breaks)
        scale_t = (dtp ** order)[:, None]
        v0 = c[:, 0] / scale_t                           # (m, nch) at sigma = 0
        v1 = c.sum(axis=1) / scale_t                     # at sigma = 1
        sig_parts, val_parts, piece_parts = [np.zeros((m, nch)), np.ones((m, nch))], [v0, v1], [np.arange(m)] * 2
        if k >= 3:
            emax = np.maximum(v0.max(axis=0), v1.max(axis=0))
            emin = np.minimum(v0.min(axis=0), v1.min(axis=0))
            tol = 1e-9 * (np.abs(emax) + np.abs(emin)) + 1e-300
            lo_b, hi_b = self.bounds(order)
            sub = np.flatnonzero(np.any((hi_b > emax - tol) | (lo_b < emin + tol), axis=1))
            if sub.size:
                r = self._interior_roots(c[sub])             # (s, nch, deg), 0 where none
                cs = np.moveaxis(c[sub], 1, 2)              # (s, nch, k)
                vals = np.zeros_like(r)
                for q in range(k - 1, -1, -1):
                    vals = vals * r + cs[:, :, q][..., None]
                vals = vals / scale_t[sub][..., None]
                for q in range(r.shape[2]):
                    sig_parts.append(r[:, :, q])
                    val_parts.append(vals[:, :, q])
                    piece_parts.append(sub)
        sig = np.concatenate(sig_parts, axis=0)            # (N, nch)
        vals = np.concatenate(val_parts, axis=0)
        piece = np.concatenate(piece_parts)
        tt = self.breaks[:-1][piece][:, None] + sig * dtp[piece][:, None]
        imx = np.argmax(vals, axis=0)
        imn = np.argmin(vals, axis=0)
        ar = np.arange(nch)
        return vals[imx, ar], tt[imx, ar], vals[imn, ar], tt[imn, ar]

    @staticmethod
    def _interior_roots(c):
        """Real roots in (0, 1) of the sigma-derivative of each piece's polynomials `c`
        (s, k, nch): (s, nch, k - 2), 0 (the piece start, a candidate anyway) where none."""
        s, k, nch = c.shape
        d = c[:, 1:] * np.arange(1, k)[None, :, None]   # derivative, degree k-2
        deg = k - 2
        lead = d[:, -1]
        scale = np.max(np.abs(d), axis=1) + 1e-300
        tiny = 1e-13 * scale
        lead = np.where(np.abs(lead) < tiny, np.where(lead < 0, -tiny, tiny), lead)
        if deg == 1:
            roots = (-d[:, 0] / lead)[..., None].astype(complex)
        elif deg == 2:
            # quadratic formula, in the stable form
            b, c0 = d[:, 1], d[:, 0]
            disc = (b * b - 4 * lead * c0).astype(complex)
            sq = np.sqrt(disc)
            qq = -0.5 * (b + np.where(b >= 0, 1, -1) * sq)
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                r1 = qq / lead          # a near-zero lead: a root far outside [0, 1]
                r2 = np.where(np.abs(qq) > 0, c0 / np.where(np.abs(qq) > 0, qq, 1), 0)
            r1 = np.nan_to_num(r1, nan=-1.0, posinf=-1.0, neginf=-1.0)
            roots = np.stack([r1, r2], axis=-1)
        else:
            comp = np.zeros((s, nch, deg, deg))
            comp[:, :, 1:, :-1] = np.eye(deg - 1)
            comp[:, :, :, -1] = -(np.moveaxis(d[:, :-1], 1, 2) / lead[..., None])
            roots = np.linalg.eigvals(comp)          # (s, nch, deg)
        real = np.abs(roots.imag) < 1e-7
        r = np.where(real, roots.real, -1.0)
        return np.where((r > 0) & (r < 1), r, 0.0)

    def bounds(self, order: int = 0):
        """Guaranteed enclosure of the `order`-th derivative on every piece, from the
        Bernstein coefficients (a polynomial lies in the convex hull of them):
        ``(lower (m, nch), upper (m, nch))``. Cheap; use :meth:`extrema` for exact values."""
        c = self._deriv(order)                           # (m, k, nch), power basis in sigma
        b = np.matmul(_bernstein(c.shape[1]), c) / (np.diff(self.breaks) ** order)[:, None, None]
        return b.min(axis=1), b.max(axis=1)

    def max_abs(self, order: int):
        """``(max |d^r/dt^r| (nch,), time of it (nch,))``, exact."""
        mx, tmx, mn, tmn = self.extrema(order)
        use_min = -mn > mx
        return np.where(use_min, -mn, mx), np.where(use_min, tmn, tmx)

    @classmethod
    def from_ppoly(cls, pp):
        """From a scipy PPoly (c shape (k, m[, nch]), powers of (t - x_i), highest first)."""
        c = pp.c if pp.c.ndim == 3 else pp.c[:, :, None]
        x = pp.x
        dt = np.diff(x)
        k = c.shape[0]
        # a_j (t - x_i)^j = a_j dt^j sigma^j
        low_first = c[::-1]                                # (k, m, nch), power j = index
        powers = dt[None, :, None] ** np.arange(k)[:, None, None]
        return cls(x, np.transpose(low_first * powers, (1, 0, 2)))
