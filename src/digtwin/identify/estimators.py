"""Friction and flow-gain estimators (seed 4.2.2, 4.3.2, App. D), reading the
columns of the experiments (from the model or from a real rig)."""

from __future__ import annotations

import numpy as np
from scipy import stats

from ..errors import ParameterError
from .frf import _check_record

__all__ = ["estimate_friction", "estimate_flow_gain"]


def _windows(v_ref, t, settle: float = 0.3):
    """Index windows of constant reference speed (after `settle` s), with their speed."""
    v = np.asarray(v_ref)
    dv = np.abs(np.diff(v, prepend=v[0]))
    const = dv < 1e-9 * max(np.max(np.abs(v)), 1e-12) + 1e-12
    const &= np.abs(v) > 0
    out = []
    i = 0
    n = v.size
    while i < n:
        if not const[i]:
            i += 1
            continue
        j = i
        while j < n and const[j] and abs(v[j] - v[i]) < 1e-12:
            j += 1
        k0 = np.searchsorted(t, t[i] + settle)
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
    if len(y) >= 8:
        ad = stats.anderson(resid / np.sqrt(s2 + 1e-300), dist="norm", method="interpolate")
        out["anderson_darling"] = {"statistic": float(ad.statistic), "p_value": float(ad.pvalue),
                                   "normal": bool(ad.pvalue > 0.05)}
    else:
        out["anderson_darling"] = None
        out["warnings"] = ["fewer than 8 runs: no normality test"]
    return out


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
