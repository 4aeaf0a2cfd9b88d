r"""Closed-loop FRF measurement and transfer-function fit (seed 4.2).

White noise w is injected between controller and plant (4.1); with u the plant
input and y the measured position, the joint input-output estimate is

.. math:: \hat H = \frac{G_{wy}}{G_{wu}} = \frac{PS}{S}

(scipy's ``csd(w, y)`` convention conj(W) Y, averaged over Hann segments of about a
quarter of the record with 50 % overlap), unbiased by the feedback; the
naive G_uy / G_uu is biased in closed loop (sensor noise re-enters through the
controller). Per frequency the relative standard error of |H| is, after
Bendat and Piersol, with N averages,

.. math:: \sigma_{|H|}/|H| \approx \sqrt{\frac{1-\gamma^2_{wy}}{2\gamma^2_{wy}N} + \frac{1-\gamma^2_{wu}}{2\gamma^2_{wu}N}}

The fit is (2.26) times the servovalve (second order: the datasheet's wn and
zeta, or wn fitted), the zero-order hold of the sampled controller, e^{-j w T/2}
sinc(w T/2) with T the record's own sample time (leaving the hold out biases the
damping), and a pure delay (none, declared or fitted), by weighted least squares
on log H over the coherent band:

.. math:: H(j\omega) = \frac{g\, V(j\omega)\, Z(j\omega)\, e^{-j\omega\tau}}{(j\omega + a)\,((j\omega/\omega_0)^2 + 2\beta j\omega/\omega_0 + 1)}

g = c3 / i_rated [m/s per A]; a >= 0 the slow real pole that replaces the
integrator when the seals are held in presliding and the cylinder leaks (a = 0:
(2.26) exactly). Confidence intervals: the jackknife over the Welch segments (each
left out in turn, the fit repeated on the band of the whole), with t quantiles; the
weighted Jacobian (scaled up by the reduced chi-square when it exceeds 1) when there
are fewer than six segments. A fit that does not explain its
record (chi-square far above its degrees of freedom, residuals with structure in
frequency: a runs test) says so in ``warnings_``, with what to try.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, signal, stats

from ..errors import ParameterError, sample_error
from ..units import show_outside

#: Welch segments per record (about; 50 % overlap): long segments keep the Hann window's
#: smoothing of a lightly damped resonance (a damping bias) well below the error bars
_SEGMENTS = 4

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
    #: per-segment cross spectra ``(G_wy, G_wu)`` (segments x frequencies), for the
    #: jackknife of the fit's intervals
    segments: tuple | None = field(default=None, repr=False)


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
            raise sample_error(f"record column {name} is not finite at {{sample}}", bad[0])
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.flatnonzero(dt <= 0)[0])
        raise sample_error("record time column is not increasing at {sample}", i + 1)
    # uniform to a millionth of a step, or to what the time stamps resolve: a double at
    # an epoch's 1.7e9 s holds 2.4e-7 s, so a logger's exact 1 ms steps read back jitter
    resolved = 4.0 * float(np.spacing(np.max(np.abs(t))))
    off = np.abs(dt - np.median(dt)) > 1e-6 * np.median(dt) + 1e-9 + resolved
    if np.any(off):
        i = int(np.argmax(off))                  # the first step unlike the others
        raise sample_error(f"record time column is not uniform at {{sample}}: step {dt[i]:.6g} s, "
                           f"median {np.median(dt):.6g} s", i + 1)
    if t[-1] - t[0] < min_duration:
        shown, lo, _ = show_outside(float(t[-1] - t[0]), float(min_duration), None, 3)
        raise ParameterError(f"record is {shown} s long: at least {lo} s are needed")
    return float((t.size - 1) / (t[-1] - t[0]))       # the mean rate: a resolution's jitter averages out


def _welch_averages(n: int, nperseg: int) -> float:
    """The equivalent number of independent averages of Welch's estimate with Hann
    segments of `nperseg` at 50 % overlap over `n` samples: K / (1 + 2 sum_j (1 - j/K)
    rho_j^2), rho_j the correlation of segments j apart (Welch 1967; rho_1 = 1/6 for
    Hann, so about K / 1.056)."""
    step = nperseg // 2
    k = (n - nperseg) // step + 1
    win = signal.get_window("hann", nperseg)
    denom = float(np.sum(win * win))
    corr = 1.0
    for j in range(1, k):
        shift = j * step
        if shift >= nperseg:
            break
        rho = float(np.sum(win[:-shift] * win[shift:])) / denom
        corr += 2.0 * (1.0 - j / k) * rho * rho
    return k / corr


def estimate_frf(t, w, u, y, *, nperseg: int | None = None) -> FRF:
    """Joint closed-loop estimate H = G_wy / G_wu with coherences and error bars.

    Parameters
    ----------
    t : (n,) uniform sample times [s]
    w : (n,) injected noise [A]
    u : (n,) plant input (controller output plus w) [A]
    y : (n,) measured piston position [m]
    nperseg : Welch segment length (default: about a quarter of the record, a power of
        two: long segments keep the window's smoothing of the resonance, which biases the
        damping up (0.5 % at 20 dB with 1/16 on the horizontal actuator), below the error
        bars)
    """
    fs = _check_record(t, {"w": w, "u": u, "y": y})
    w, u, y = (np.asarray(a, float) for a in (w, u, y))
    for name, col in (("w", w), ("u", u), ("y", y)):
        if np.ptp(col) == 0.0:
            raise ParameterError(f"record column {name} is constant ({col[0]:.6g}): the record carries "
                                 "no excitation or no response, nothing to estimate")
    y = y - np.mean(y)
    if nperseg is None:
        nperseg = int(2 ** np.floor(np.log2(max(64, w.size / _SEGMENTS))))
    else:
        from .._args import whole
        nperseg = whole(nperseg, "nperseg", 16, max(16, int(np.size(w))))
    # the segments' spectra (Hann, 50 % overlap, mean removed: Welch's, as scipy's csd);
    # their means are the estimates, and each segment left out in turn gives the
    # jackknife of the fit's intervals
    f, _, W = signal.stft(w, fs=fs, window="hann", nperseg=nperseg, noverlap=nperseg // 2, boundary=None,
                          padded=False, detrend="constant")
    _, _, U = signal.stft(u, fs=fs, window="hann", nperseg=nperseg, noverlap=nperseg // 2, boundary=None,
                          padded=False, detrend="constant")
    _, _, Y = signal.stft(y, fs=fs, window="hann", nperseg=nperseg, noverlap=nperseg // 2, boundary=None,
                          padded=False, detrend="constant")
    seg_wy = np.conj(W) * Y
    seg_wu = np.conj(W) * U
    Gwy, Gwu = seg_wy.mean(axis=1), seg_wu.mean(axis=1)
    Gww = np.mean(np.abs(W) ** 2, axis=1)
    Gyy = np.mean(np.abs(Y) ** 2, axis=1)
    Guu = np.mean(np.abs(U) ** 2, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        H = Gwy / Gwu
        coh = np.abs(Gwy) ** 2 / (Gww * Gyy)
        coh_u = np.abs(Gwu) ** 2 / (Gww * Guu)
    n_eff = _welch_averages(w.size, nperseg)
    with np.errstate(divide="ignore", invalid="ignore"):
        # N - 1 rather than N: the coherence is itself estimated from the N averages
        rel = np.sqrt((1 - coh) / (2 * coh * (n_eff - 1)) + (1 - coh_u) / (2 * coh_u * (n_eff - 1)))
    keep = f > 0
    out = FRF(2 * np.pi * f[keep], H[keep], coh[keep], coh_u[keep], rel[keep], n_eff, fs,
              segments=(seg_wy[keep].T, seg_wu[keep].T))
    if not np.any(out.coherence > 0.9):
        out.warnings.append("coherence below 0.9 at every frequency: increase the noise or the record")
    return out


def naive_frf(t, u, y, *, nperseg: int | None = None):
    """The open-loop estimate G_uy / G_uu, biased in closed loop: ``(w, H)``."""
    fs = _check_record(t, {"u": u, "y": y})
    u, y = np.asarray(u, float), np.asarray(y, float) - np.mean(y)
    if nperseg is None:
        nperseg = int(2 ** np.floor(np.log2(max(64, u.size / _SEGMENTS))))
    f, Guy = signal.csd(u, y, fs=fs, nperseg=nperseg)
    _, Guu = signal.welch(u, fs=fs, nperseg=nperseg)
    keep = f > 0
    return 2 * np.pi * f[keep], (Guy / Guu)[keep]


def _model(w, g, w0, beta, pole, valve_wn, valve_zeta, hold, delay):
    """The fitted form at angular frequencies w: the actuator's (2.26), its integrator
    replaced by a slow real pole when `pole` > 0, times the servovalve, the zero-order
    hold and a pure delay [m per A]."""
    s = 1j * np.asarray(w, float)
    V = 1.0 / ((s / valve_wn) ** 2 + 2 * valve_zeta * s / valve_wn + 1.0)
    Z = np.exp(-s * hold / 2) * np.sinc(w * hold / (2 * np.pi)) if hold > 0 else 1.0
    D = np.exp(-s * delay) if delay > 0 else 1.0
    return g * V * Z * D / ((s + pole) * ((s / w0) ** 2 + 2 * beta * s / w0 + 1.0))


#: the longest pure delay the fit takes [s]: a loop's delay (computation, transport, a
#: logger's lag) is some ms; one of a second is no servo loop's
MAX_DELAY = 1.0
#: the most full turns of phase a declared pure delay may take over the fitted band (a
#: 1 ms loop's band reaches about 1260 rad/s: 50 ms): beyond, the fit follows nothing
MAX_DELAY_TURNS = 10.0
#: the fit's options for a pure delay
DELAY_ESTIMATE = "estimate"
#: a fit explains a record when its reduced chi-square is at most this (the threshold at
#: which a fit is said not to explain the record)
EXPLAINED_CHI2 = 2.0


class TransferFunctionFit:
    r"""Weighted least-squares fit of (2.26) with the valve, the hold and a delay.

    .. math:: H(j\omega) = \frac{g\, V(j\omega)\, Z(j\omega)\, e^{-j\omega\tau}}
              {(j\omega + a)((j\omega/\omega_0)^2 + 2\beta j\omega/\omega_0 + 1)}

    g = c3 / i_rated [m/s per A]; V the servovalve (second order), Z the zero-order
    hold e^{-j w T/2} sinc(w T/2), tau a pure delay (computation, transport, the
    logger), a a slow real pole (0: the integrator of (2.26); seals held in presliding
    with leakage make one, see :mod:`digtwin.linear`; fitted unbounded, so that a rig
    without one gets an unbiased estimate about 0).

    Parameters
    ----------
    valve_wn, valve_zeta : the servovalve's natural frequency [rad/s] (the datasheet's,
        or the starting value with ``fit_valve``) and damping [-]
    sample_time : hold time T [s] of the controller that drove the record (0: none);
        :func:`digtwin.identify.identify_frf` takes it from the record's time column
    rated_current : [A], to express the gain as c3 [m/s per unit spool]
    min_coherence : frequencies below it are left out (the seed's 0.9)
    band : (w_lo, w_hi) [rad/s], default (5 rad/s, 0.4 x Nyquist)
    delay : float [s], ``"estimate"`` (fitted, >= 0) or None (0)
    fit_valve : fit the valve's natural frequency too (its damping stays)
    pole : fit the slow real pole a (default True); False fixes a = 0, (2.26) exactly

    After :meth:`fit`: ``c3_``, ``c4_``, ``c5_``, ``w0_``, ``beta_``, ``pole_``,
    ``delay_``, ``valve_wn_`` and 95 % intervals ``*_ci_`` (tuples); ``chi2_red_`` and
    its p-value ``chi2_p_``, the runs test of the residuals ``runs_p_``, ``n_points_``,
    ``band_``, ``warnings_`` (what does not add up, and what to try).
    """

    def __init__(self, valve_wn: float, valve_zeta: float, sample_time: float, rated_current: float,
                 min_coherence: float = 0.9, band=None, delay=None, fit_valve: bool = False,
                 pole: bool = True, hold_given: bool = False):
        self.valve_wn, self.valve_zeta = float(valve_wn), float(valve_zeta)
        self.hold_given = bool(hold_given)      # the hold declared (--hold), not the record's step
        self.sample_time, self.rated_current = float(sample_time), float(rated_current)
        self.min_coherence = float(min_coherence)
        self.band = band
        if not (delay is None or delay == DELAY_ESTIMATE
                or (isinstance(delay, (int, float)) and np.isfinite(delay) and 0 <= delay <= MAX_DELAY)):
            raise ParameterError(f"delay = {delay!r} must be a time in [0, {MAX_DELAY:g}] s or {DELAY_ESTIMATE!r}")
        self.delay = delay
        self.fit_valve = bool(fit_valve)
        self.pole = bool(pole)

    # parameter vector: log g, log w0, log beta, [a / w_lo], [log wn], [tau / T_ref]
    def _unpack(self, x, w_lo, tref):
        g, w0, beta = np.exp(x[:3])
        i = 3
        a = 0.0
        if self.pole:
            a = x[i] * w_lo
            i += 1
        wn = self.valve_wn
        if self.fit_valve:
            wn = float(np.exp(x[i]))
            i += 1
        tau = float(self.delay) if isinstance(self.delay, (int, float)) else 0.0
        if self.delay == DELAY_ESTIMATE:
            tau = x[i] * tref
        return g, w0, beta, a, wn, tau

    def fit(self, frf: FRF, w0_guess: float = 250.0, beta_guess: float = 0.3,
            start: "TransferFunctionFit | None" = None) -> "TransferFunctionFit":
        """Fit `frf`; from a grid of starting points around the guesses, or from the
        result of an earlier fit `start` alone (the same options: a refit). Then the
        diagnosis: ``warnings_``."""
        self._fit_only(frf, w0_guess, beta_guess, start)
        self.warnings_ = [] if start is not None else self._diagnose(frf, w0_guess, beta_guess)
        return self

    def _fit_only(self, frf, w0_guess=250.0, beta_guess=0.3, start=None):
        nyq = np.pi * frf.fs
        lo, hi = self.band if self.band is not None else (5.0, 0.4 * nyq)
        m = (frf.w >= lo) & (frf.w <= hi) & _coherent(frf.coherence, self.min_coherence) & np.isfinite(frf.rel_std)
        if m.sum() < 8:
            raise ParameterError(f"only {int(m.sum())} frequencies have coherence >= {self.min_coherence:g} in "
                                 f"[{lo:.3g}, {hi:.3g}] rad/s: no fit (increase the excitation or the record)")
        # every second bin: neighbouring bins of a Hann-windowed estimate are correlated,
        # and counting them as independent would shrink the error bars
        idx = np.flatnonzero(m)[::2]
        w, H, sd = frf.w[idx], frf.H[idx], np.maximum(frf.rel_std[idx], 1e-4)
        w_lo = float(w.min())
        tref = 1.0 / float(w.max())
        g0 = np.median(np.abs(H * 1j * w))
        hold = self.sample_time

        def resid_for(HH):
            def resid(x):
                g, w0, beta, a, wn, tau = self._unpack(x, w_lo, tref)
                r = np.log(HH / _model(w, g, w0, beta, a, wn, self.valve_zeta, hold, tau))
                return np.concatenate([r.real / sd, r.imag / sd])
            return resid
        resid = resid_for(H)

        lower, upper = [-np.inf] * 3, [np.inf] * 3
        extra0 = []
        if self.pole:
            # not bounded at 0: a bound would bias the pole, and with it the damping,
            # upwards where there is none (a > 0 only with seals in presliding and leakage)
            lower.append(-np.inf)
            upper.append(np.inf)
            extra0.append([0.0, 0.5])
        if self.fit_valve:
            lower.append(np.log(0.2 * self.valve_wn))
            upper.append(np.log(20.0 * self.valve_wn))
            extra0.append([np.log(self.valve_wn)])
        if self.delay == DELAY_ESTIMATE:
            lower.append(0.0)
            upper.append(np.inf)
            extra0.append([0.0, 0.5])
        best = None
        import itertools
        if start is not None:
            ex = []
            if self.pole:
                ex.append([start.pole_ / w_lo])
            if self.fit_valve:
                ex.append([np.log(start.valve_wn_)])
            if self.delay == DELAY_ESTIMATE:
                ex.append([start.delay_ / tref])
            grid = [(start.gain_, start.w0_, start.beta_, e) for e in itertools.product(*ex)] if ex else \
                [(start.gain_, start.w0_, start.beta_, ())]
        else:
            grid = [(g0, w0, b, ex) for w0 in (w0_guess, 0.5 * w0_guess, 2 * w0_guess)
                    for b in (beta_guess, 0.05, 1.0)
                    for ex in (itertools.product(*extra0) if extra0 else [()])]
        for gg, w0, b, ex in grid:
            x0 = np.concatenate([np.log([gg, w0, b]), ex])
            x0 = np.clip(x0, np.array(lower) + 1e-9, np.array(upper) - 1e-9)
            res = optimize.least_squares(resid, x0, method="trf", bounds=(lower, upper), x_scale="jac")
            if best is None or res.cost < best.cost:
                best = res
        npar = best.x.size
        self._npar = npar
        dof = max(1, 2 * idx.size - npar)
        chi2 = 2 * best.cost / dof
        J = best.jac
        cov = np.linalg.pinv(J.T @ J) * max(1.0, chi2)
        self.interval_method_ = "jacobian"
        self._quantile = stats.norm.ppf(0.975)
        if start is None and frf.segments is not None and frf.segments[0].shape[0] >= 6:
            jk = self._jackknife(frf, idx, resid_for, best.x, best.jac)
            if jk is not None:
                # the jackknife sees what the Jacobian does not (a band that ends near the
                # resonance, few averages); its own scatter is in the t quantile
                cov, k = jk
                self.interval_method_ = f"jackknife over {k} segments"
                self._quantile = stats.t.ppf(0.975, k - 1)
        g, w0, beta, a, wn, tau = self._unpack(best.x, w_lo, tref)
        if not (np.isfinite([g, w0, beta, a, wn, tau]).all() and np.isfinite(best.cost) and w0 > 0
                and 1.0 + 2.0 * a * beta / w0 > 0):
            told = (f" with the declared delay {tau * 1e3:.4g} ms (a loop delay is some ms; "
                    f"'estimate' fits it)") if isinstance(self.delay, (int, float)) and self.delay else ""
            raise ParameterError(f"the FRF fit over [{w.min():.3g}, {w.max():.3g}] rad/s does not converge"
                                 f"{told} (the best fit has a negative c4, or none at all): no natural "
                                 "frequency or damping from this record")
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
        # a parameter the record does not determine: said so, its interval bounded
        self._undetermined = [name for name, v in zip(("gain", "w0", "beta"), se[:3]) if v > 0.5]
        se = np.minimum(se, 20.0)
        z = self._quantile
        self.gain_ = g
        self.w0_, self.beta_, self.pole_, self.valve_wn_, self.delay_ = w0, beta, a, wn, tau
        self.hold_ = hold
        # the normalised cubic c4 s^3 + c5 s^2 + s + c0 of (2.26) with a seal spring
        n1 = 1.0 + 2.0 * a * beta / w0
        self.c3_ = g * self.rated_current / n1
        self.c4_ = 1.0 / (w0 ** 2 * n1)
        self.c5_ = (2.0 * beta / w0 + a / w0 ** 2) / n1
        self.c0_ = a / n1
        self.w0_ci_ = (w0 * np.exp(-z * se[1]), w0 * np.exp(z * se[1]))
        self.beta_ci_ = (beta * np.exp(-z * se[2]), beta * np.exp(z * se[2]))
        self.c3_ci_ = (self.c3_ * np.exp(-z * se[0]), self.c3_ * np.exp(z * se[0]))
        self.c4_ci_ = (self.c4_ * np.exp(-2 * z * se[1]), self.c4_ * np.exp(2 * z * se[1]))
        # c5 = 2 beta / w0 (a = 0): delta method on the logs
        var5 = cov[2, 2] + cov[1, 1] - 2 * cov[1, 2]
        s5 = min(np.sqrt(max(var5, 0.0)), 20.0)
        self.c5_ci_ = (self.c5_ * np.exp(-z * s5), self.c5_ * np.exp(z * s5))
        i = 3
        self.pole_ci_ = None
        if self.pole:
            sa = se[i] * w_lo
            self.pole_ci_ = (a - z * sa, a + z * sa)
            i += 1
        self.valve_wn_ci_ = None
        if self.fit_valve:
            self.valve_wn_ci_ = (wn * np.exp(-z * se[i]), wn * np.exp(z * se[i]))
            i += 1
        self.delay_ci_ = None
        if self.delay == DELAY_ESTIMATE:
            st = se[i] * tref
            self.delay_ci_ = (max(0.0, tau - z * st), tau + z * st)
        self.w0_rel_se_ = se[1]
        self.cov_log_ = cov
        self.chi2_red_ = chi2
        self.chi2_p_ = float(stats.chi2.sf(chi2 * dof, dof))
        self.n_points_ = int(idx.size)
        self.band_ = (float(w.min()), float(w.max()))
        r = resid(best.x)
        self.residuals_ = r
        self.runs_p_ = _runs_test(r[:idx.size], r[idx.size:])
        return self

    def _jackknife(self, frf, idx, resid_of, x0, jac):
        """The jackknife covariance of the parameters (Quenouille-Tukey) over the Welch
        segments, each left out in turn, the band and weights those of the full fit; each
        leave-one-out fit is one Gauss-Newton step from the full one (the perturbation
        of one segment in a dozen is small). Returns (covariance, number of segments)."""
        gwy, gwu = frf.segments
        k = gwy.shape[0]
        tot_y, tot_u = gwy[:, idx].sum(axis=0), gwu[:, idx].sum(axis=0)
        step = np.linalg.pinv(jac)
        thetas = []
        for j in range(k):
            HH = (tot_y - gwy[j, idx]) / (tot_u - gwu[j, idx])
            r = resid_of(HH)(x0)
            if not np.all(np.isfinite(r)):
                return None
            thetas.append(x0 - step @ r)
        th = np.array(thetas)
        d = th - th.mean(axis=0)
        return (k - 1) / k * d.T @ d, k

    def _diagnose(self, frf, w0_guess, beta_guess) -> list:
        """Plain-language doubts about the fit, each with what to try. When the fit does
        not explain the record, the fit is repeated with a fitted delay and with a
        fitted valve: whichever explains it names the cause."""
        out = []
        lo, hi = self.band_
        if getattr(self, "_undetermined", None):
            out.append(f"the record does not determine {', '.join(self._undetermined)} (a relative standard "
                       "error above 50 %): the interval is bounded, not meaningful; increase the excitation "
                       "or lower the noise")
        if self.w0_ > 0.8 * hi:
            out.append(f"the coherent band ends at {hi:.0f} rad/s, near or below the fitted w0 = "
                       f"{self.w0_:.0f} rad/s: w0 and beta are extrapolated (increase the excitation, "
                       "lower the sensor noise or lengthen the record)")
        bad_fit = self.chi2_red_ > EXPLAINED_CHI2 and self.chi2_p_ < 1e-3
        structured = self.runs_p_ < 1e-3
        hints, weak = [], []
        tries = []
        if self.delay != DELAY_ESTIMATE:
            tries.append(("delay", dict(delay=DELAY_ESTIMATE)))
        if not self.fit_valve:
            tries.append(("valve", dict(fit_valve=True)))
        chi2_tot = self.chi2_red_ * max(1, 2 * self.n_points_ - self._npar)
        for what, opt in tries:
            kw = dict(valve_wn=self.valve_wn, valve_zeta=self.valve_zeta, sample_time=self.sample_time,
                      rated_current=self.rated_current, min_coherence=self.min_coherence, band=self.band,
                      delay=self.delay, fit_valve=self.fit_valve, pole=self.pole)
            kw.update(opt)
            alt = TransferFunctionFit(**kw)
            try:
                alt._fit_only(frf, w0_guess, beta_guess, start=self)
            except (ParameterError, ValueError, np.linalg.LinAlgError):
                continue
            alt_tot = alt.chi2_red_ * max(1, 2 * alt.n_points_ - alt._npar)
            # one more parameter: a drop of chi-square by far more than its 1 degree of
            # freedom explains (p < 1e-6), and by a tenth at least
            if chi2_tot - alt_tot > 25.0 and alt_tot < 0.9 * chi2_tot:
                if what == "delay" and not alt.delay_ > 0.05 * max(self.sample_time, 1e-4):
                    continue
                # it explains the record when the fit is then good, or the misfit halves; a
                # smaller drop is the extra parameter absorbing what another cause leaves (a
                # delay of 0.68 ms "found" in a delay-free record at a coupled pose, w0 +16 %)
                if not (alt.chi2_red_ <= EXPLAINED_CHI2 or alt_tot <= 0.5 * chi2_tot):
                    weak.append((what, alt))
                    continue
                verb = "explains it" if alt.chi2_red_ <= EXPLAINED_CHI2 else "halves the misfit"
                if what == "delay":
                    hints.append(f"a pure delay of about {alt.delay_ * 1e3:.2g} ms {verb} (chi2_red "
                                 f"{alt.chi2_red_:.3g}, w0 {alt.w0_:.0f} rad/s): --delay estimate")
                else:
                    hints.append(f"a valve of natural frequency about {alt.valve_wn_:.0f} rad/s, not "
                                 f"{self.valve_wn:.0f}, {verb} (chi2_red {alt.chi2_red_:.3g}, w0 "
                                 f"{alt.w0_:.0f} rad/s): --fit-valve")
        if not (bad_fit or structured or hints):
            return out
        if not hints:
            hints = self._unexplained_hints()
            if weak:
                names = {"delay": "a pure delay", "valve": "a fitted valve"}
                one = len(weak) == 1
                hints.append(" and ".join(f"{names[w]} (w0 {a.w0_:.0f} rad/s)" for w, a in weak)
                             + (" lowers" if one else " lower") + " chi2_red only to "
                             + " / ".join(f"{a.chi2_red_:.3g}" for _, a in weak)
                             + (": not the cause (its w0 would be biased; " if one else
                                ": not the cause (their w0 would be biased; ")
                             + "--delay and --fit-valve are for records they explain)")
        lead = "the fit does not explain the record" if (bad_fit or structured) else \
            "the fit explains the record better with another structure"
        out.append(f"{lead}: chi2_red = {self.chi2_red_:.3g} "
                   f"(p = {self.chi2_p_:.2g}), residuals {'structured' if structured else 'random'} "
                   f"(runs test p = {self.runs_p_:.2g}); " + "; ".join(hints))
        return out

    def _unexplained_hints(self) -> list:
        """What to check when neither a delay nor a fitted valve explains the record."""
        return [(f"the declared hold of {self.sample_time * 1e3:.4g} ms (--hold) against the record's own "
                 "sample time" if self.hold_given else
                 "the record's time column and units (the hold is taken from its sample time)"),
                "another mode in the band (the other actuator couples away from the start pose)",
                "a nonlinearity: repeat at another excitation amplitude"]

    def frequency_response(self, w):
        """The fitted H at `w` [rad/s] (m per A)."""
        return _model(np.asarray(w, float), self.gain_, self.w0_, self.beta_, self.pole_, self.valve_wn_,
                      self.valve_zeta, self.hold_, self.delay_)

    def as_dict(self) -> dict:
        def num(v):
            if v is None:
                return None
            return list(map(float, v)) if isinstance(v, tuple) else float(v)
        return {k: num(v) for k, v in
                (("c3", self.c3_), ("c3_ci", self.c3_ci_), ("c4", self.c4_), ("c4_ci", self.c4_ci_),
                 ("c5", self.c5_), ("c5_ci", self.c5_ci_), ("c0", self.c0_),
                 ("w0_rad_s", self.w0_), ("w0_ci", self.w0_ci_),
                 ("beta", self.beta_), ("beta_ci", self.beta_ci_), ("pole_rad_s", self.pole_),
                 ("pole_ci", self.pole_ci_), ("delay_s", self.delay_), ("delay_ci", self.delay_ci_),
                 ("valve_wn_rad_s", self.valve_wn_), ("valve_wn_ci", self.valve_wn_ci_),
                 ("hold_s", self.hold_), ("chi2_red", self.chi2_red_), ("chi2_p", self.chi2_p_),
                 ("runs_p", self.runs_p_), ("n_points", self.n_points_))} | {"warnings": list(self.warnings_)}


def _coherent(coh, threshold: float, width: int = 9):
    """Bins of the coherent band: where the coherence, averaged over `width` neighbouring
    bins, reaches `threshold` (the seed's 0.9). Each bin's own estimate is noisy: a band
    edge that jumps with it from record to record adds to the fit's scatter what its
    intervals cannot see."""
    c = np.nan_to_num(np.asarray(coh, float), nan=0.0)
    smooth = np.convolve(np.pad(c, width // 2, mode="edge"), np.ones(width) / width, mode="valid")
    return smooth >= threshold


def _runs_test(*series) -> float:
    """Two-sided p-value of the Wald-Wolfowitz runs test on the residuals' signs (each
    series in frequency order, pooled): few runs mean structure the model misses."""
    runs, n_pos, n_neg = 0, 0, 0
    for r in series:
        sg = np.sign(r[r != 0])
        if sg.size == 0:
            continue
        runs += 1 + int(np.sum(sg[1:] != sg[:-1]))
        n_pos += int(np.sum(sg > 0))
        n_neg += int(np.sum(sg < 0))
    n = n_pos + n_neg
    if n_pos == 0 or n_neg == 0 or n < 10:
        return 1.0
    k = len(series)
    mu = 2.0 * n_pos * n_neg / n + k          # each series starts a run
    var = 2.0 * n_pos * n_neg * (2.0 * n_pos * n_neg - n) / (n * n * (n - 1))
    if var <= 0:
        return 1.0
    zs = (runs - mu) / np.sqrt(var)
    return float(2 * stats.norm.sf(abs(zs)))


def bulk_modulus(fit: TransferFunctionFit, *, mass: float, area: float, V1: float, V2: float,
                 leakage: float = 0.0, seal_stiffness: float = 0.0, damping: float = 0.0):
    """The bulk modulus from the fitted c4 (4.6) with the dead volumes in V1, V2.

    (2.26) with friction damping B, seal stiffness K and leakage Cip (see
    :mod:`digtwin.linear`): c4 = Ve M / (E D), D = A^2 + Cip B + Ve K / E, Ve = V1 V2/(V1 +
    V2), so E = Ve (M - K c4) / ((A^2 + Cip B) c4): without leakage and seal spring the
    seed's (4.6) with dead volumes, E = Ve M w0^2 / A^2. Only c4 is used (as the seed
    does): c5 is dominated by the leakage on a leaky actuator, and solving it for B as
    well would carry the damping's error into E. Then the friction damping that c5
    implies, c5 D = Cip M + B Ve / E, is returned as a check.
    Returns ``(E, (E_lo, E_hi), B)`` [Pa, Pa, N s/m], the interval from c4's.
    """
    from .._args import real
    if not isinstance(fit, TransferFunctionFit) or not hasattr(fit, "c4_"):
        raise ParameterError(f"fit = {fit!r:.60} must be a fitted TransferFunctionFit")
    mass = real(mass, "mass", "kg", 0.0, None, open_lo=True)
    area = real(area, "area", "m^2", 0.0, None, open_lo=True)
    V1 = real(V1, "V1", "m^3", 0.0, None, open_lo=True)
    V2 = real(V2, "V2", "m^3", 0.0, None, open_lo=True)
    Ve = V1 * V2 / (V1 + V2)
    K = float(seal_stiffness)

    def solve(c4):
        E = Ve * (mass - K * c4) / ((area ** 2 + leakage * damping) * c4)
        if not c4 > 0:
            raise ParameterError(f"the fitted c4 = {c4:.4g} s^2 is not positive: no bulk modulus explains it")
        if not E > 0:
            raise ParameterError(f"the fitted w0 = {1 / np.sqrt(c4):.4g} rad/s is below what the seal "
                                 f"stiffness {K:.4g} N/m alone gives with the mass {mass:.4g} kg: no "
                                 "bulk modulus explains it (check the mass, the pose and the seals)")
        return float(E)

    E = solve(fit.c4_)
    lo, hi = solve(fit.c4_ci_[1]), solve(fit.c4_ci_[0])
    D = area ** 2 + leakage * damping + Ve * K / E
    B = (fit.c5_ * D - leakage * mass) * E / Ve
    return E, (min(lo, hi), max(lo, hi)), float(B)
