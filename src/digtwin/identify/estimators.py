"""Friction and flow-gain estimators (seed 4.2.2, 4.3.2, App. D), reading the
columns of the experiments (from the model or from a real rig)."""

from __future__ import annotations

import numpy as np
from scipy import stats

from ..errors import ParameterError
from .frf import _check_record

__all__ = ["estimate_friction", "estimate_flow_gain", "estimate_breakaway"]


def _windows(v_ref, t, settle: float = 0.3):
    """Index windows of constant reference speed (after `settle` s), with their speed."""
    v = np.asarray(v_ref)
    # constant to 1e-7 of the top speed: a record written with 10 digits reads back the same
    tol = 1e-7 * max(np.max(np.abs(v)), 1e-12)
    dv = np.abs(np.diff(v, prepend=v[0]))
    const = dv < tol
    const &= np.abs(v) > tol
    out = []
    i = 0
    n = v.size
    step = float(np.median(np.diff(t)))
    while i < n:
        if not const[i]:
            i += 1
            continue
        j = i
        while j < n and const[j] and abs(v[j] - v[i]) < tol:
            j += 1
        k0 = i + int(round(settle / step))          # by count: robust to the time column's last digits
        if j - k0 > 50:
            out.append((k0, j, float(v[i])))
        i = j
    return out


def _binned(x, f, grid):
    """Mean of f in bins of x centred on the grid points (noise averaged, not interpolated)."""
    edges = np.concatenate([[grid[0] - 0.5 * (grid[1] - grid[0])], 0.5 * (grid[:-1] + grid[1:]),
                            [grid[-1] + 0.5 * (grid[-1] - grid[-2])]])
    idx = np.digitize(x, edges) - 1
    out = np.empty(grid.size)
    for i in range(grid.size):
        m = idx == i
        out[i] = np.mean(f[m]) if m.any() else np.nan
    return out[np.isfinite(out)] if np.isfinite(out).any() else out


def estimate_friction(t, x, v_ref, dp, *, area: float, smoothing: float | None = None,
                      static_force=None) -> dict:
    """Coulomb and viscous friction from constant-velocity runs in both directions.

    For each run out and back over the same stretch, the force difference between
    the two directions removes gravity: (F(+v) - F(-v)) / 2 = Cv v + Fc s(v), with
    F = A dp (the inertia terms, even in v, cancel too) and s the sign, smoothed by
    (2/pi) atan(eps v) when `smoothing` eps [s/m] is given. Ordinary least squares
    over all runs gives Fc, Cv and their 95 % intervals; the Anderson-Darling test
    (App. D.2) checks the residuals for normality. `static_force` [N] (per sample,
    e.g. the statics of the measured pose) is subtracted first: it removes the part of
    the gravity load that differs between the directions (the other actuator's
    tracking error tilts the beam differently each way).
    """
    _check_record(t, {"x": x, "v_ref": v_ref, "dp": dp}, min_duration=1.0)
    t, x, v_ref, dp = (np.asarray(a, float) for a in (t, x, v_ref, dp))
    if static_force is not None:
        dp = dp - np.asarray(static_force, float) / area
    wins = _windows(v_ref, t)
    outs = [w for w in wins if w[2] > 0]
    backs = [w for w in wins if w[2] < 0]
    if not outs or not backs:
        raise ParameterError("friction record needs constant-speed runs in both directions (v_ref > 0 and < 0)")
    rows, y = [], []
    for (a0, a1, v), (b0, b1, vb) in zip(outs, backs):
        # compare the two directions at the same positions (the gravity load depends on
        # the pose); in a constant-speed window the position is a straight line in time,
        # fitted to take the sensor noise out of the matching
        xa = np.polyval(np.polyfit(t[a0:a1], x[a0:a1], 1), t[a0:a1])
        xb = np.polyval(np.polyfit(t[b0:b1], x[b0:b1], 1), t[b0:b1])
        lo, hi = max(xa.min(), xb.min()), min(xa.max(), xb.max())
        if hi - lo <= 0:
            continue
        grid = np.linspace(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo), 50)
        fa = _binned(xa, area * dp[a0:a1], grid)
        fb = _binned(xb, area * dp[b0:b1], grid)
        d = 0.5 * (np.mean(fa) - np.mean(fb))
        vm = 0.5 * (v - vb)
        s = (2 / np.pi) * np.arctan(smoothing * vm) if smoothing else 1.0
        rows.append([s, vm])
        y.append(d)
    if len(rows) < 3:
        raise ParameterError(f"friction record has {len(rows)} usable run pairs: at least 3 are needed")
    X, y = np.array(rows), np.array(y)
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    resid = y - X @ coef
    dof = max(1, len(y) - 2)
    s2 = resid @ resid / dof
    cov = s2 * np.linalg.inv(X.T @ X)
    tq = stats.t.ppf(0.975, dof)
    se = np.sqrt(np.diag(cov))
    out = {"coulomb_N": float(coef[0]), "coulomb_ci_N": [float(coef[0] - tq * se[0]), float(coef[0] + tq * se[0])],
           "viscous_N_s_m": float(coef[1]),
           "viscous_ci_N_s_m": [float(coef[1] - tq * se[1]), float(coef[1] + tq * se[1])],
           "runs": len(y), "speeds_m_s": sorted(set(float(r[1]) for r in rows)),
           "points": {"v": X[:, 1].tolist(), "force": y.tolist()}}
    out["anderson_darling"], warn = _normality(resid / np.sqrt(s2 + 1e-300), "runs")
    if warn:
        out["warnings"] = [warn]
    return out


def _normality(samples, what: str):
    """The Anderson-Darling normality test (App. D.2) of `samples`, or None and a warning
    when there are fewer than 8."""
    samples = np.asarray(samples, float)
    if samples.size < 8:
        return None, f"fewer than 8 {what}: no normality test"
    ad = stats.anderson(samples, dist="norm", method="interpolate")
    return {"statistic": float(ad.statistic), "p_value": float(ad.pvalue),
            "normal": bool(ad.pvalue > 0.05)}, None


def estimate_flow_gain(t, x, dp, *, area: float, supply: float, return_pressure: float = 0.0,
                       leakage: float = 0.0, rated_drop: float | None = None, window=None) -> dict:
    """The valve's nominal flow from the maximum velocity (4.2), corrected for the load.

    At full opening in steady motion A v + Cip Pl = qN' sqrt(1 - Pl/(Ps - Pr)) with
    qN' the no-load flow at this supply; qN (at the rated drop) = qN' sqrt(dp_rated /
    (Ps - Pr)). The velocity is the slope of a straight-line fit to the position in
    the window, with its 95 % interval. Default window: from a quarter to nine tenths
    of the way between the start of the motion (1 mm moved) and the end of the record.
    """
    _check_record(t, {"x": x, "dp": dp}, min_duration=0.5)
    t, x, dp = (np.asarray(a, float) for a in (t, x, dp))
    if window is None:
        moved = np.flatnonzero(np.abs(x - np.median(x[:20])) > 1e-3)
        ts = t[moved[0]] if moved.size else t[0]
        window = (ts + 0.25 * (t[-1] - ts), ts + 0.9 * (t[-1] - ts))
    t0 = window[0]
    t1 = t[-1] if window[1] is None else window[1]
    m = (t >= t0) & (t <= t1)
    if m.sum() < 20:
        raise ParameterError(f"flow record has {int(m.sum())} samples in the window [{t0:g}, {t1:g}] s")
    fit = stats.linregress(t[m], x[m])
    v, sv = fit.slope, fit.stderr
    pl = float(np.mean(dp[m]))
    span = supply - return_pressure
    sgn = np.sign(v)
    root = np.sqrt(max(1 - sgn * pl / span, 1e-6))
    scale = np.sqrt((rated_drop or span) / span)
    q = (area * abs(v) + sgn * leakage * pl) / root * scale
    tq = stats.t.ppf(0.975, m.sum() - 2)
    dq = area * tq * sv / root * scale
    return {"nominal_flow_m3_s": float(q), "nominal_flow_ci_m3_s": [float(q - dq), float(q + dq)],
            "max_velocity_m_s": float(v), "load_pressure_Pa": pl}


def estimate_breakaway(t, x, i_cmd, dp, *, area: float, static_force=None, mass: float | None = None,
                       window: float = 0.2, band=(0.4, 0.9)) -> dict:
    """Coulomb friction from slow-ramp breakaway tests (4.8): Fc = A Pc.

    Each ramp is a stretch of valve command `i_cmd` of one sign (zero between ramps, or
    reversing straight into the next); ramps alternate in sign.
    The pressure builds up while the piston sticks; when A dp overcomes the friction
    the piston breaks away and slides, and then A dp = F_b + k v, F_b the force at
    which it broke away (friction plus the gravity load) and k v the viscous and
    inertial part that grows with the speed. Per ramp, A dp is regressed on the
    velocity over the sliding stretch, from when the speed passes the lower `band`
    fraction of the ramp's peak speed to when it last stays below the upper (the
    velocity a Savitzky-Golay derivative of the position over `window` seconds,
    fitted as an affine function of the valve command over the stretch), and the
    intercept is the breakaway force: the pressure "when the piston starts to move",
    free of the speed it has when the motion is seen. A pair of
    ramps, out and back, gives Fc = (F_b+ - F_b-) / 2, in which the gravity load and
    any pressure-sensor offset cancel. `static_force` [N] per sample (the statics of
    the measured pose) is subtracted first, for the small change of the load between
    the two breakaway positions; with the dynamic `mass` [kg] the inertia force M a
    too (a from the same fit), so that the intercept does not depend on how the
    speed grows (with leakage the speed is not proportional to the command, and
    without this the intercept would carry M a at v = 0). The band starts at 40 % of
    the peak speed: below it the piston has not slid far enough since breaking away
    for the bristles (LuGre) or the seals to reach their sliding state.

    Returns Fc with its 95 % t-interval over the pairs, the per-pair values (with the
    breakaway forces and the time each ramp's sliding band starts), the Anderson-Darling
    test of them (8 pairs or more) and warnings.
    """
    from scipy.signal import savgol_filter
    fs = _check_record(t, {"x": x, "i": i_cmd, "dp": dp}, min_duration=1.0)
    t, x, i_cmd, dp = (np.asarray(a, float) for a in (t, x, i_cmd, dp))
    lo_f, hi_f = band
    if not 0.0 < lo_f < hi_f <= 1.0:
        raise ParameterError(f"band = {band!r} must be two fractions 0 < lo < hi <= 1 of the peak speed")
    force = area * dp
    if static_force is not None:
        force = force - np.asarray(static_force, float)
    n_win = max(5, int(round(window * fs)) | 1)
    if n_win >= x.size:
        raise ParameterError(f"window = {window:g} s is longer than the record ({x.size / fs:.3g} s)")
    v = savgol_filter(x, n_win, 2, deriv=1, delta=1.0 / fs)
    # a ramp: a run of samples whose command has one sign (pauses at zero between them,
    # or none: a ramp may reverse straight into the next)
    sign = np.sign(i_cmd)
    on = sign != 0
    cuts = np.flatnonzero(np.diff(sign)) + 1
    bounds = np.concatenate([[0], cuts, [x.size]])
    ramps = []
    warnings = []
    half = n_win // 2
    for a, b in zip(bounds[:-1], bounds[1:]):
        if sign[a] == 0:
            continue
        sgn = float(sign[a])
        sl = slice(a, max(a, b - half))              # the derivative's window stays in the ramp
        vs = sgn * v[sl]
        if vs.size == 0:
            continue
        peak = float(np.max(vs))
        above = np.flatnonzero(vs > lo_f * peak)
        i0 = int(above[0]) if above.size else vs.size
        below = np.flatnonzero(vs[i0:] < hi_f * peak)
        i1 = i0 + int(below[-1]) + 1 if below.size else i0
        if i1 - i0 < 20 or peak <= 0:
            warnings.append(f"ramp at t = {t[a]:.3g} s: the piston did not slide measurably (skipped)")
            continue
        # The speed regressed on is affine in the (noise-free) valve command, v = alpha +
        # beta i (sliding, the valve meters a flow proportional to its opening, less the
        # leakage), alpha and beta fitted to the position itself, x = x0 + alpha t + beta
        # int(i dt), whose noise is white, over the whole sliding stretch (from half the
        # band's lower edge to the end of the ramp: far more travel than the band):
        # regressing on the noisy derivative would bias the intercept (errors in the
        # variable). The acceleration is beta di/dt.
        j0 = int(np.flatnonzero(vs > 0.5 * lo_f * peak)[0])
        ia = i_cmd[a:b][j0:]
        ta = t[a:b][j0:] - t[a:b][j0]
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (ia[1:] + ia[:-1]) * np.diff(ta))])
        X = np.column_stack([np.ones_like(ta), ta, cum])
        _, alpha, beta = np.linalg.lstsq(X, x[a:b][j0:], rcond=None)[0]
        iw = i_cmd[sl][i0:i1]
        v_hat = alpha + beta * iw
        f_w = force[sl][i0:i1]
        if mass:                                     # the inertia force of the speeding up
            f_w = f_w - mass * beta * np.gradient(iw, t[sl][i0:i1])
        fit = stats.linregress(v_hat, f_w)
        ramps.append((sgn, float(fit.intercept), float(t[a + i0]), peak))
    # pairs of consecutive ramps of opposite sign
    values, pairs = [], []
    i = 0
    while i + 1 < len(ramps):
        (s1, f1, t1, _), (s2, f2, t2, _) = ramps[i], ramps[i + 1]
        if s1 * s2 < 0:
            fc = 0.5 * (f1 - f2) * s1
            values.append(fc)
            pairs.append({"t_slide_s": [t1, t2], "breakaway_N": [f1, f2], "coulomb_N": fc,
                          "offset_N": 0.5 * (f1 + f2)})
            i += 2
        else:
            i += 1
    if len(values) < 2:
        raise ParameterError(f"breakaway record has {len(values)} usable ramp pairs (out and back): "
                             "at least 2 are needed")
    vals = np.array(values)
    n = vals.size
    mean = float(np.mean(vals))
    se = float(np.std(vals, ddof=1) / np.sqrt(n))
    tq = stats.t.ppf(0.975, n - 1)
    # the noise floor of the derivative, against the band's lower edge
    rest = ~on
    if rest.any():
        floor = 1.4826 * float(np.median(np.abs(v[rest] - np.median(v[rest]))))
        low = min(r[3] for r in ramps) * lo_f
        if low < 3 * floor:
            warnings.append(f"the velocity noise ({floor * 1e3:.3g} mm/s) is close to the band's lower edge "
                            f"({low * 1e3:.3g} mm/s): use a longer window or faster ramps")
    ad, warn = _normality(vals, "pairs")
    if warn:
        warnings.append(warn)
    return {"coulomb_N": mean, "coulomb_ci_N": [mean - tq * se, mean + tq * se],
            "coulomb_sd_N": float(np.std(vals, ddof=1)), "pairs": pairs, "anderson_darling": ad,
            "warnings": warnings}
