r"""Closed-loop FRF measurement and transfer-function fit (seed 4.2).

White noise w is injected between controller and plant (4.1); with u the plant
input and y the measured position, the joint input-output estimate is

.. math:: \hat H = \frac{G_{wy}}{G_{wu}} = \frac{PS}{S}

(scipy's ``csd(w, y)`` convention conj(W) Y), unbiased by the feedback; the
naive G_uy / G_uu is biased in closed loop (sensor noise re-enters through the
controller). Per frequency the relative standard error of |H| is, after
Bendat and Piersol, with N averages,

.. math:: \sigma_{|H|}/|H| \approx \sqrt{\frac{1-\gamma^2_{wy}}{2\gamma^2_{wy}N} + \frac{1-\gamma^2_{wu}}{2\gamma^2_{wu}N}}

The fit is (2.26) in its velocity-free form times the known servovalve
(second order, the datasheet's wn and zeta) and the zero-order hold of the
sampled controller, e^{-j w T/2} sinc(w T/2) (leaving the hold out biases the
damping), by weighted least squares on log H over the coherent band:

.. math:: H(j\omega) = \frac{g\, V(j\omega)\, Z(j\omega)}{j\omega\,((j\omega/\omega_0)^2 + 2\beta j\omega/\omega_0 + 1)}

g = c3 / i_rated [m/s per A]. Confidence intervals come from the weighted
Jacobian (scaled up by the reduced chi-square when it exceeds 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, signal, stats

from ..errors import ParameterError

__all__ = ["FRF", "estimate_frf", "naive_frf", "TransferFunctionFit", "bulk_modulus"]


@dataclass
class FRF:
    """Frequency response estimate: ``w`` [rad/s], ``H`` (complex, m per A),
    ``coherence`` (w -> y), ``coherence_u`` (w -> u), ``rel_std`` of |H| per
    frequency, ``n_averages``, ``fs`` [Hz]; ``warnings`` lists what is doubtful."""

    w: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    coherence_u: np.ndarray
    rel_std: np.ndarray
    n_averages: float
    fs: float
    warnings: list = field(default_factory=list)


def _check_record(t, cols: dict, min_duration: float = 5.0):
    t = np.asarray(t, float)
    if t.ndim != 1 or t.size < 64:
        raise ParameterError(f"record has {t.size} samples: at least 64 are needed")
    for name, c in {"t": t, **cols}.items():
        c = np.asarray(c, float)
        if c.shape != t.shape:
            raise ParameterError(f"record column {name} has {c.size} samples, t has {t.size}")
        bad = np.flatnonzero(~np.isfinite(c))
        if bad.size:
            raise ParameterError(f"record column {name} is not finite at row {bad[0]}")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.flatnonzero(dt <= 0)[0])
        raise ParameterError(f"record time column is not increasing at row {i + 1}")
    if np.max(np.abs(dt - np.median(dt))) > 1e-6 * np.median(dt) + 1e-9:
        i = int(np.argmax(np.abs(dt - np.median(dt))))
        raise ParameterError(f"record time column is not uniform at row {i + 1}: step {dt[i]:.6g} s, "
                             f"median {np.median(dt):.6g} s")
    if t[-1] - t[0] < min_duration:
        raise ParameterError(f"record is {t[-1] - t[0]:.3g} s long: at least {min_duration:g} s are needed")
    return float(1.0 / np.median(dt))


def estimate_frf(t, w, u, y, *, nperseg: int | None = None) -> FRF:
    """Joint closed-loop estimate H = G_wy / G_wu with coherences and error bars.

    Parameters
    ----------
    t : (n,) uniform sample times [s]
    w : (n,) injected noise [A]
    u : (n,) plant input (controller output plus w) [A]
    y : (n,) measured piston position [m]
    nperseg : Welch segment length (default: 1/16 of the record, a power of two: long
        segments keep the window's smoothing bias at the resonance below the error bars)
    """
    fs = _check_record(t, {"w": w, "u": u, "y": y})
    w, u, y = (np.asarray(a, float) for a in (w, u, y))
    y = y - np.mean(y)
    if nperseg is None:
        nperseg = int(2 ** np.floor(np.log2(max(64, w.size / 16))))
    _, Gwy = signal.csd(w, y, fs=fs, nperseg=nperseg)
    _, Gwu = signal.csd(w, u, fs=fs, nperseg=nperseg)
    _, Gww = signal.welch(w, fs=fs, nperseg=nperseg)
    _, Gyy = signal.welch(y, fs=fs, nperseg=nperseg)
    f, Guu = signal.welch(u, fs=fs, nperseg=nperseg)
    with np.errstate(divide="ignore", invalid="ignore"):
        H = Gwy / Gwu
        coh = np.abs(Gwy) ** 2 / (Gww * Gyy)
        coh_u = np.abs(Gwu) ** 2 / (Gww * Guu)
    n_avg = 2.0 * w.size / nperseg - 1.0          # Hann windows, 50 % overlap
    n_eff = n_avg / 1.9                           # overlap correlation (Welch)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.sqrt((1 - coh) / (2 * coh * n_eff) + (1 - coh_u) / (2 * coh_u * n_eff))
    keep = f > 0
    out = FRF(2 * np.pi * f[keep], H[keep], coh[keep], coh_u[keep], rel[keep], n_eff, fs)
    if not np.any(out.coherence > 0.9):
        out.warnings.append("coherence below 0.9 at every frequency: increase the noise or the record")
    return out


def naive_frf(t, u, y, *, nperseg: int | None = None):
    """The open-loop estimate G_uy / G_uu, biased in closed loop: ``(w, H)``."""
    fs = _check_record(t, {"u": u, "y": y})
    u, y = np.asarray(u, float), np.asarray(y, float) - np.mean(y)
    if nperseg is None:
        nperseg = int(2 ** np.floor(np.log2(max(64, u.size / 16))))
    f, Guy = signal.csd(u, y, fs=fs, nperseg=nperseg)
    _, Guu = signal.welch(u, fs=fs, nperseg=nperseg)
    keep = f > 0
    return 2 * np.pi * f[keep], (Guy / Guu)[keep]


def _model(theta, w, valve_wn, valve_zeta, Ts):
    g, w0, beta = np.exp(theta)
    s = 1j * w
    V = 1.0 / ((s / valve_wn) ** 2 + 2 * valve_zeta * s / valve_wn + 1.0)
    Z = np.exp(-s * Ts / 2) * np.sinc(w * Ts / (2 * np.pi)) if Ts > 0 else 1.0
    return g * V * Z / (s * ((s / w0) ** 2 + 2 * beta * s / w0 + 1.0))


class TransferFunctionFit:
    """Weighted least-squares fit of (2.26) with the valve and the hold.

    Parameters
    ----------
    valve_wn, valve_zeta : the servovalve's (known) natural frequency [rad/s] and damping
    sample_time : controller sample time [s] (0: continuous, no hold)
    rated_current : [A], to express the gain as c3 [m/s per unit spool]
    min_coherence : frequencies below it are left out (the seed's 0.9)
    band : (w_lo, w_hi) [rad/s], default (5 rad/s, 0.4 x Nyquist)

    After :meth:`fit`: ``c3_``, ``c4_``, ``c5_``, ``w0_``, ``beta_`` and their 95 %
    intervals ``*_ci_`` (tuples), ``chi2_red_``, ``n_points_``.
    """

    def __init__(self, valve_wn: float, valve_zeta: float, sample_time: float, rated_current: float,
                 min_coherence: float = 0.9, band=None):
        self.valve_wn, self.valve_zeta = float(valve_wn), float(valve_zeta)
        self.sample_time, self.rated_current = float(sample_time), float(rated_current)
        self.min_coherence = float(min_coherence)
        self.band = band

    def fit(self, frf: FRF, w0_guess: float = 200.0, beta_guess: float = 0.3) -> "TransferFunctionFit":
        nyq = np.pi * frf.fs
        lo, hi = self.band if self.band is not None else (5.0, 0.4 * nyq)
        m = (frf.w >= lo) & (frf.w <= hi) & (frf.coherence >= self.min_coherence) & np.isfinite(frf.rel_std)
        if m.sum() < 6:
            raise ParameterError(f"only {int(m.sum())} frequencies have coherence >= {self.min_coherence:g} in "
                                 f"[{lo:.3g}, {hi:.3g}] rad/s: no fit (increase the excitation or the record)")
        # every second bin: neighbouring bins of a Hann-windowed estimate are correlated,
        # and counting them as independent would shrink the error bars
        idx = np.flatnonzero(m)[::2]
        w, H, sd = frf.w[idx], frf.H[idx], np.maximum(frf.rel_std[idx], 1e-4)
        g0 = np.median(np.abs(H * 1j * w))

        def resid(theta):
            r = np.log(H / _model(theta, w, self.valve_wn, self.valve_zeta, self.sample_time))
            return np.concatenate([r.real / sd, r.imag / sd])

        best = None
        for w0 in (w0_guess, 0.5 * w0_guess, 2 * w0_guess):
            for b in (beta_guess, 0.05, 1.0):
                res = optimize.least_squares(resid, np.log([g0, w0, b]), method="lm")
                if best is None or res.cost < best.cost:
                    best = res
        dof = max(1, 2 * idx.size - 3)
        chi2 = 2 * best.cost / dof
        J = best.jac
        cov = np.linalg.inv(J.T @ J) * max(1.0, chi2)
        g, w0, beta = np.exp(best.x)
        se = np.sqrt(np.diag(cov))                    # of the logs: relative errors
        z = stats.norm.ppf(0.975)
        self.gain_ = g
        self.w0_, self.beta_ = w0, beta
        self.c3_ = g * self.rated_current
        self.c4_ = 1.0 / w0 ** 2
        self.c5_ = 2.0 * beta / w0
        self.w0_ci_ = (w0 * np.exp(-z * se[1]), w0 * np.exp(z * se[1]))
        self.beta_ci_ = (beta * np.exp(-z * se[2]), beta * np.exp(z * se[2]))
        self.c3_ci_ = (self.c3_ * np.exp(-z * se[0]), self.c3_ * np.exp(z * se[0]))
        self.c4_ci_ = (1 / self.w0_ci_[1] ** 2, 1 / self.w0_ci_[0] ** 2)
        # c5 = 2 beta / w0: delta method on the logs
        var5 = cov[2, 2] + cov[1, 1] - 2 * cov[1, 2]
        s5 = np.sqrt(max(var5, 0.0))
        self.c5_ci_ = (self.c5_ * np.exp(-z * s5), self.c5_ * np.exp(z * s5))
        self.w0_rel_se_ = se[1]
        self.cov_log_ = cov
        self.chi2_red_ = chi2
        self.n_points_ = int(idx.size)
        self.band_ = (float(w.min()), float(w.max()))
        return self

    def frequency_response(self, w):
        return _model(np.log([self.gain_, self.w0_, self.beta_]), np.asarray(w, float), self.valve_wn,
                      self.valve_zeta, self.sample_time)

    def as_dict(self) -> dict:
        return {k: (list(map(float, v)) if isinstance(v, tuple) else float(v)) for k, v in
                (("c3", self.c3_), ("c3_ci", self.c3_ci_), ("c4", self.c4_), ("c4_ci", self.c4_ci_),
                 ("c5", self.c5_), ("c5_ci", self.c5_ci_), ("w0_rad_s", self.w0_), ("w0_ci", self.w0_ci_),
                 ("beta", self.beta_), ("beta_ci", self.beta_ci_), ("chi2_red", self.chi2_red_),
                 ("n_points", self.n_points_))}


def bulk_modulus(fit: TransferFunctionFit, *, mass: float, area: float, V1: float, V2: float,
                 leakage: float = 0.0):
    """The bulk modulus from the fitted c4, c5 (4.6) with the dead volumes in V1, V2.

    (2.26) with friction slope B and leakage Cip: c4 = Ve M / (E D), c5 = (Cip M +
    B Ve/E) / D, D = A^2 + Cip B, Ve = V1 V2/(V1 + V2). With Cip known, both E and B
    follow; without leakage E = Ve M w0^2 / A^2 (the seed's (4.6) with dead volumes).
    Returns ``(E, (E_lo, E_hi), B)`` [Pa, Pa, N s/m], the interval from w0's.
    """
    Ve = V1 * V2 / (V1 + V2)

    def solve(c4, c5):
        if leakage <= 0:
            E = Ve * mass / (c4 * area ** 2)
            return E, c5 * area ** 2 * E / Ve
        # unknowns E, B: E (A^2 + Cip B) c4 = Ve M;  c5 (A^2 + Cip B) = Cip M + B Ve / E
        def f(x):
            E, B = np.exp(x[0]), x[1]
            D = area ** 2 + leakage * B
            return [np.log(E * D * c4 / (Ve * mass)), (c5 * D - leakage * mass - B * Ve / E) / (area ** 2 * c5)]
        E0 = Ve * mass / (c4 * area ** 2)
        sol = optimize.fsolve(f, [np.log(E0), 0.0], full_output=True, xtol=1e-12)
        return float(np.exp(sol[0][0])), float(sol[0][1])

    E, B = solve(fit.c4_, fit.c5_)
    lo, _ = solve(1 / fit.w0_ci_[0] ** 2, fit.c5_)
    hi, _ = solve(1 / fit.w0_ci_[1] ** 2, fit.c5_)
    return E, (min(lo, hi), max(lo, hi)), B
