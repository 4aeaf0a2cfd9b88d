"""Friction and flow-gain estimators (seed 4.2.2, 4.3.2, App. D), reading the
columns of the experiments (from the model or from a real rig)."""

from __future__ import annotations

import numpy as np
from scipy import stats

from ..errors import DigtwinError, ParameterError
from .frf import _check_record

__all__ = ["estimate_friction", "estimate_flow_gain", "estimate_breakaway"]


def _arg(value, name: str, unit: str, lo: float = 0.0, *, positive: bool = False, none: bool = False):
    """A scalar argument of an estimator checked (SI; a string may carry a unit): finite,
    at least `lo` (above it if `positive`), or None where `none` allows."""
    from .._args import real
    if value is None and none:
        return None
    return real(value, name, unit, lo, None, open_lo=positive)


def _per_sample(value, name: str, n: int, unit: str = "N"):
    """A per-sample argument (one finite value for each of the record's `n` samples), or None."""
    if value is None:
        return None
    from .._args import real_array
    a = real_array(value, name, unit)
    if a.shape != (n,):
        raise ParameterError(f"{name} has shape {a.shape}: one value per sample of the record ({n}) is needed")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise ParameterError(f"{name} is not finite at sample {int(bad[0]) + 1}")
    return a


def _windows(v_ref, t, settle: float = 0.3, settle_fraction: float = 0.4):
    """Index windows of constant reference speed, with their speed: after `settle` s or
    `settle_fraction` of the stretch, whichever is longer (a slow position loop takes a
    while to settle on a new speed)."""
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
        # by count: robust to the time column's last digits
        k0 = i + max(int(round(settle / step)), int(settle_fraction * (j - i)))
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


def _friction_law(v, fc, cv, gamma):
    """Steady sliding friction Fc s(v) + Cv v with s = (2/pi) atan(v / gamma), the hard
    sign when gamma = 0 (Coulomb, LuGre in steady sliding)."""
    s = np.sign(v) if gamma <= 0 else (2 / np.pi) * np.arctan(v / gamma)
    return fc * s + cv * v


def estimate_friction(t, x, v_ref, dp, *, area: float, smoothing: float | None = None,
                      static_force=None, mass: float | None = None) -> dict:
    """Coulomb and viscous friction from constant-velocity runs in both directions.

    For each run out and back over the same stretch, the force difference between
    the two directions removes gravity: (F(+v) - F(-v)) / 2 = Cv v + Fc s(v), with
    F = A dp (the inertia terms, even in v, cancel too), v the piston's speed in the
    window (the slope of a line through its position; the reference's speed would carry
    the loop's lag into the viscous term). The sign s is not assumed: s(v) = (2/pi)
    atan(v / gamma): gamma = 0, the hard sign of (4.7) (Coulomb; LuGre in steady sliding;
    what a rig's seals do), or gamma fitted where it explains the points very
    significantly better (an F test at 0.01 %; a record of a model with the smoothed law
    (C.1) at low speeds; `smoothing` eps [s/m] seeds it): left free when it is not
    needed, a weakly determined gamma would bias Fc and Cv. ``sign`` says which. The points' scatter is not assumed equal either: a variance that changes
    with the speed (a power law in |v|, fitted to the residuals) weights them (feasible
    generalised least squares). 95 % intervals from the weighted fit's covariance
    (its scale the weighted residuals' variance) with t quantiles; the
    Anderson-Darling test (App. D.2) of the weighted residuals checks their normality.
    `static_force` [N] (per sample, e.g. the statics of the measured pose) is subtracted
    first: it removes the part of the gravity load that differs between the directions
    (the other actuator's tracking error tilts the beam differently each way). The points
    are weighted by their own scatter (of the binned force along each window: the
    spread grows with the speed), the intervals from the sandwich covariance (HC3) of
    the weighted fit, which does not rest on the weights being right. With the
    dynamic `mass` [kg], the inertia force of what acceleration is left in each window
    (from a quintic through its position) is subtracted too: both directions accelerate
    along their motion while the loop settles, which does not cancel. The force and the
    speed are averaged over the same bins of position, so that a speed still settling
    does not bias the viscous term (the law is linear in the speed at a given sign).

    A record without motion in both directions, with fewer than 4 usable pairs, or
    whose friction comes out negative, is refused (ParameterError).
    """
    from scipy import optimize
    _check_record(t, {"x": x, "v_ref": v_ref, "dp": dp}, min_duration=1.0)
    t, x, v_ref, dp = (np.asarray(a, float) for a in (t, x, v_ref, dp))
    area = _arg(area, "area", "m^2", positive=True)
    smoothing = _arg(smoothing, "smoothing", "s/m", none=True)
    mass = _arg(mass, "mass", "kg", none=True)
    static_force = _per_sample(static_force, "static_force", t.size)
    if static_force is not None:
        dp = dp - static_force / area
    wins = _windows(v_ref, t)
    outs = [w for w in wins if w[2] > 0]
    backs = [w for w in wins if w[2] < 0]
    if not outs or not backs:
        raise ParameterError("friction record needs constant-speed runs in both directions (v_ref > 0 and < 0)")
    speeds, y, point_var = [], [], []
    moved_any = False
    def motion(i0, i1):
        """Position, speed and acceleration in a window from a quintic through the measured
        position (the loop may still be settling on the new speed: the speed is the
        piston's own, not the reference's, and what acceleration is left is known)."""
        tt = t[i0:i1] - t[i0]
        T = max(tt[-1], 1e-12)
        c = np.polyfit(tt / T, x[i0:i1], 5)
        pos = np.polyval(c, tt / T)
        vel = np.polyval(np.polyder(c, 1), tt / T) / T
        acc = np.polyval(np.polyder(c, 2), tt / T) / T ** 2
        return pos, vel, acc

    for (a0, a1, v), (b0, b1, vb) in zip(outs, backs):
        # compare the two directions at the same positions (the gravity load depends on
        # the pose), binned on a common grid of positions (noise averaged)
        xa, va, aa = motion(a0, a1)
        xb, vbs, ab = motion(b0, b1)
        # the piston must actually follow the reference (not stand still or run away)
        ma, mb = float(np.mean(va)), float(np.mean(vbs))
        if not (ma * v > 0 and mb * vb > 0 and 0.5 < ma / v < 2 and 0.5 < mb / vb < 2):
            continue
        moved_any = True
        lo, hi = max(xa.min(), xb.min()), min(xa.max(), xb.max())
        if hi - lo <= 0:
            continue
        grid = np.linspace(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo), 50)
        # the friction force is linear in the speed at a given sign: the bins' mean force
        # (less the inertia) goes with the bins' mean speed, whatever the settling
        fa = _binned(xa, area * dp[a0:a1] - (mass or 0.0) * aa, grid)
        fb = _binned(xb, area * dp[b0:b1] - (mass or 0.0) * ab, grid)
        sa = _binned(xa, va, grid)
        sb = _binned(xb, vbs, grid)
        speeds.append(0.5 * (np.mean(sa) - np.mean(sb)))
        y.append(0.5 * (np.mean(fa) - np.mean(fb)))
        # the point's scatter from the bins' (noise averaged within each bin)
        point_var.append(0.25 * (np.var(fa, ddof=1) / fa.size + np.var(fb, ddof=1) / fb.size))
    if not moved_any:
        raise ParameterError("friction record: the piston does not follow the constant-speed references "
                             "(no motion, or a speed more than a factor 2 off): nothing to estimate")
    if len(y) < 4:
        raise ParameterError(f"friction record has {len(y)} usable run pairs: at least 4 are needed")
    vs, y = np.array(speeds), np.array(y)
    vmax = float(np.max(vs))
    if np.ptp(vs) < 0.2 * vmax:
        raise ParameterError(f"friction record: the usable runs are all at about {vmax * 1e3:.3g} mm/s; "
                             "Coulomb and viscous friction need runs at several speeds (say 10 % to 70 % "
                             "of the no-load speed)")
    g0 = 1.0 / smoothing if smoothing else 0.0

    def linear_fit(gamma, weights):
        sw = np.sqrt(weights)
        X = np.column_stack([_friction_law(vs, 1.0, 0.0, gamma), vs])
        coef = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)[0]
        return coef, sw * (y - X @ coef), X * sw[:, None]

    def free_fit(weights, start):
        sw = np.sqrt(weights)

        def resid(p):
            return sw * (y - _friction_law(vs, p[0], p[1], p[2] * vmax))
        best = None
        for gs in {start / vmax, 0.02, 0.1}:
            r = optimize.least_squares(resid, [np.median(y), 0.0, gs], bounds=([-np.inf, -np.inf, 0.0],
                                                                              [np.inf, np.inf, 10.0]),
                                       method="trf", x_scale="jac")
            if best is None or r.cost < best.cost:
                best = r
        return best

    def choose(weights):
        """The hard sign, or a fitted smoothing where it explains the points very
        significantly better (an F test at 0.01 %): left free when it is not needed, a
        weakly determined smoothing would bias Fc and Cv."""
        coef, r, Xw = linear_fit(0.0, weights)
        rss = float(r @ r)
        free = free_fit(weights, g0)
        rss_free = float(free.fun @ free.fun)
        dof3 = y.size - 3
        if dof3 > 0 and rss_free < rss:
            F = (rss - rss_free) / (rss_free / dof3)
            if stats.f.sf(F, 1, dof3) < 1e-4:
                return "fitted", float(free.x[2] * vmax), free.x[:2], free.fun, free.jac
        return "hard sign", 0.0, coef, r, Xw

    # weights from each point's own scatter (the spread of the force grows with the speed);
    # the overall scale from the fit's residuals
    pv = np.array(point_var)
    w = 1.0 / np.maximum(pv, 1e-12 * np.max(pv) + 1e-300)
    w = w / np.mean(w)
    sign, gamma, coef, resid_w, J = choose(w)
    fc, cv = (float(c) for c in coef[:2])
    dof = max(1, y.size - J.shape[1])
    s2 = float(resid_w @ resid_w) / dof
    # the sandwich covariance (HC3, MacKinnon and White): it does not rest on the weights
    # being exactly right, and holds up with twenty points
    bread = np.linalg.pinv(J.T @ J)
    lev = np.einsum("ij,jk,ik->i", J, bread, J)
    meat = (J * (resid_w / np.maximum(1.0 - lev, 1e-6))[:, None] ** 2).T @ J
    cov = bread @ meat @ bread
    se = np.sqrt(np.diag(cov))
    tq = stats.t.ppf(0.975, dof)
    res_fun = resid_w
    if fc < 0 or cv < 0:
        raise ParameterError(f"friction record gives negative friction (Fc = {fc:.4g} N, Cv = {cv:.4g} N s/m): "
                             "the pressure difference or the speeds may have the wrong sign, or the runs do "
                             "not pair out and back")
    out = {"coulomb_N": float(fc), "coulomb_ci_N": [float(fc - tq * se[0]), float(fc + tq * se[0])],
           "viscous_N_s_m": float(cv),
           "viscous_ci_N_s_m": [float(cv - tq * se[1]), float(cv + tq * se[1])],
           "sign": sign, "sign_smoothing_m_s": float(gamma),
           "runs": int(y.size), "speeds_m_s": sorted(set(float(v) for v in vs)),
           "chi2_red": s2, "points": {"v": vs.tolist(), "force": y.tolist(), "weight": w.tolist()}}
    warnings = []
    out["anderson_darling"], warn = _normality(res_fun / np.sqrt(s2 + 1e-300), "runs")
    if warn:
        warnings.append(warn)
    elif not out["anderson_darling"]["normal"]:
        warnings.append(f"the residuals are not normal (Anderson-Darling p = {out['anderson_darling']['p_value']:.3g}): "
                        "the intervals assume they are; look for outlying runs or a friction that is not "
                        "Coulomb + viscous (Stribeck)")
    out["warnings"] = warnings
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


#: the relative half-width the flow-gain interval gets for its law's own error (its
#: approximations): 3e-3, twice the largest bias measured on the model's nearly
#: noiseless records (1.3e-4 of qN on the horizontal at rest; 1.3e-3 on the tilt with a
#: 150 kg load or 2.3 times its leakage, where the law's chambers symmetric about half
#: the supply depart most from the model's)
FLOW_LAW_ERROR = 3e-3


def estimate_flow_gain(t, x, dp, *, area: float, supply: float, return_pressure: float = 0.0,
                       leakage: float = 0.0, rated_drop: float | None = None, window=None,
                       transition_pressure: float = 0.0, compliance: float = 0.0) -> dict:
    """The valve's nominal flow from the maximum velocity (4.2), corrected for the load.

    At full opening in steady motion A v + Cip Pl = qN' sqrt(1 - Pl/(Ps - Pr)) with
    qN' the no-load flow at this supply; qN (at the rated drop) = qN' sqrt(dp_rated /
    (Ps - Pr)). The velocity is the slope of a straight-line fit to the position in
    the window, with its 95 % interval. Default window: the run at full speed, found in
    the record itself (a file and a virtual experiment give the same answer): the
    longest stretch where the speed (smoothed over 0.2 s) stays within 10 % of its peak,
    less a sixth of it at either end; a record may rest before and after the run.
    With a `transition_pressure` dp0 [Pa] the orifice law is the rig file's regularised
    one, f(dp) = dp / (dp^2 + dp0^2)^(1/4), instead of the square root; with the oil's
    `compliance` Ve / E [m^3/Pa] the flow that the changing load pressure compresses,
    (Ve/E) dPl/dt, is added (the load changes along the stroke).
    """
    from scipy.signal import savgol_filter
    fs = _check_record(t, {"x": x, "dp": dp}, min_duration=0.5)
    t, x, dp = (np.asarray(a, float) for a in (t, x, dp))
    area = _arg(area, "area", "m^2", positive=True)
    supply = _arg(supply, "supply", "Pa", positive=True)
    return_pressure = _arg(return_pressure, "return_pressure", "Pa")
    if return_pressure >= supply:
        raise ParameterError(f"return_pressure = {return_pressure:g} Pa must be below supply = {supply:g} Pa")
    leakage = _arg(leakage, "leakage", "m^3/(s*Pa)")
    rated_drop = _arg(rated_drop, "rated_drop", "Pa", positive=True, none=True)
    if window is not None:              # (t0, t1) [s], t1 None: to the record's end
        try:
            w0, w1 = window
            window = (_arg(w0, "window start", "s", -np.inf), None if w1 is None else _arg(w1, "window end", "s",
                                                                                         -np.inf))
        except (TypeError, ValueError) as exc:
            if isinstance(exc, DigtwinError):
                raise
            raise ParameterError(f"window = {window!r:.60} must be (t0, t1) [s], t1 None for the record's end") from None
    transition_pressure = _arg(transition_pressure, "transition_pressure", "Pa")
    compliance = _arg(compliance, "compliance", "m^3/Pa")
    if window is None:
        if np.ptp(x) < 1e-3:
            raise ParameterError("flow record: the piston does not move (less than 1 mm over the record): "
                                 "nothing to estimate")
        n = min(max(5, int(round(max(0.2, 0.05 * (t[-1] - t[0])) * fs)) | 1), (x.size - 2) | 1)
        v = savgol_filter(x, n, 1, deriv=1, delta=1.0 / fs)
        sgn = 1.0 if abs(np.max(v)) >= abs(np.min(v)) else -1.0
        fast = sgn * v >= 0.9 * np.max(sgn * v)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], fast.astype(int), [0]])))
        starts, ends = edges[::2], edges[1::2]
        k = int(np.argmax(ends - starts))
        a, b = int(starts[k]), int(ends[k]) - 1
        trim = (b - a) // 6
        window = (t[a + trim], t[b - trim])
    t0 = window[0]
    t1 = t[-1] if window[1] is None else window[1]
    m = (t >= t0) & (t <= t1)
    if m.sum() < 20:
        raise ParameterError(f"flow record has {int(m.sum())} samples in the window [{t0:g}, {t1:g}] s")
    # the mean speed over the window: the linear term of a parabola in centred time (the
    # load, and with it the speed, changes a little along the stroke; a straight line
    # would count that as noise)
    tc = t[m] - np.mean(t[m])
    X = np.column_stack([np.ones_like(tc), tc, tc * tc])
    coef, *_ = np.linalg.lstsq(X, x[m], rcond=None)
    res = x[m] - X @ coef
    dof = int(m.sum()) - 3
    cov = np.linalg.inv(X.T @ X) * float(res @ res) / dof
    v, sv = float(coef[1]), float(np.sqrt(cov[1, 1]))
    if abs(v) * (t1 - t0) < 1e-3:
        raise ParameterError(f"flow record: the piston moves {abs(v) * (t1 - t0) * 1e3:.3g} mm over the steady "
                             "window: no full-opening run to estimate from")
    span = supply - return_pressure
    sgn = np.sign(v)
    pls = dp[m]
    pl = float(np.mean(pls))
    # A v = q sqrt(1 - sgn Pl / span) - Cip Pl at every sample: averaged over the window
    drop = np.maximum(0.5 * (span - sgn * pls), 1.0)          # across each metering land
    roots = drop / (drop * drop + transition_pressure ** 2) ** 0.25 / np.sqrt(0.5 * span)
    root = float(np.mean(roots))
    scale = np.sqrt((rated_drop or span) / span)
    # the flow that compresses the oil as the load pressure changes over the window
    dpl_dt = float(np.linalg.lstsq(X, pls, rcond=None)[0][1])
    q = (area * abs(v) + sgn * leakage * pl + sgn * compliance * dpl_dt) / root * scale
    tq = stats.t.ppf(0.975, dof)
    # the speed's uncertainty and the mean load pressure's (its noise about a parabola
    # in time, white)
    pres = pls - X @ np.linalg.lstsq(X, pls, rcond=None)[0]
    sp = float(np.std(pres) / np.sqrt(pls.size))
    dq_dpl = scale * (sgn * leakage / root + (area * abs(v) + sgn * leakage * pl) / root ** 3 * 0.5 * sgn / span)
    dq = tq * np.hypot(area * sv / root * scale, dq_dpl * sp)
    # and the law's own error (its approximations: the chambers' pressures symmetric
    # about half the supply, the flow steady over the window): on the model's own
    # nearly noiseless records the estimate is off by up to 1.3e-3 of qN (a loaded or
    # leakier tilt), far outside the speed's interval alone
    dq = float(np.hypot(dq, FLOW_LAW_ERROR * abs(q)))
    return {"nominal_flow_m3_s": float(q), "nominal_flow_ci_m3_s": [float(q - dq), float(q + dq)],
            "max_velocity_m_s": float(v), "load_pressure_Pa": pl}


def _slide_onset(t, x, cum, tail: int):
    """The least-squares hinge of a ramp's position: at rest (x = x0) up to sample c, then
    x = x0 + alpha (t - t_c) + beta (cum - cum_c), the speed affine in the valve command
    (cum its integral), over every c in [1, n - tail] at once (from suffix sums of the
    normal equations). Returns (c, alpha, beta, F), F the statistic of the slide against
    a piston at rest throughout (2 and n - 4 degrees of freedom)."""
    n = t.size
    xc = x - x.mean()
    T = t - t[0]
    C = cum / max(float(np.ptp(cum)), 1e-300)

    def suffix(a):
        return np.cumsum(a[::-1])[::-1]
    St, SC, Sx = suffix(T), suffix(C), suffix(xc)
    c = np.arange(1, n - tail + 1)
    m, tc, cc = n - c, T[c], C[c]
    A = np.empty((c.size, 3, 3))
    A[:, 0, 0] = n
    A[:, 0, 1] = A[:, 1, 0] = St[c] - m * tc
    A[:, 0, 2] = A[:, 2, 0] = SC[c] - m * cc
    A[:, 1, 1] = suffix(T * T)[c] - 2 * tc * St[c] + m * tc ** 2
    A[:, 2, 2] = suffix(C * C)[c] - 2 * cc * SC[c] + m * cc ** 2
    A[:, 1, 2] = A[:, 2, 1] = suffix(T * C)[c] - cc * St[c] - tc * SC[c] + m * tc * cc
    b = np.stack([np.full(c.size, xc.sum()), suffix(T * xc)[c] - tc * Sx[c], suffix(C * xc)[c] - cc * Sx[c]], axis=1)
    # a constant command makes t and its integral collinear: a ridge of 1e-10 of the
    # diagonal keeps every system solvable (its bias far below any noise)
    A += 1e-10 * np.einsum("kii->ki", A)[:, :, None] * np.eye(3)
    with np.errstate(all="ignore"):
        coef = np.linalg.solve(A, b[..., None])[..., 0]
        sse = np.sum(xc * xc) - np.sum(coef * b, axis=1)
    sse[~np.isfinite(sse)] = np.inf
    k = int(c[int(np.argmin(sse))])
    after = np.arange(n) >= k
    X = np.column_stack([np.ones(n), np.where(after, t - t[k], 0.0), np.where(after, cum - cum[k], 0.0)])
    coef = np.linalg.lstsq(X, x, rcond=None)[0]
    sse1, sse0 = float(np.sum((X @ coef - x) ** 2)), float(np.sum(xc * xc))
    F = (sse0 - sse1) / 2 / (sse1 / (n - 4)) if sse1 > 0 else np.inf
    return k, float(coef[1]), float(coef[2]), F


#: the breakaway estimator's own relative error, in every interval: twice the largest
#: bias on noise-free records (+0.097 % on the model's tilt, -0.002 % its horizontal,
#: +0.001 % on the independent simulator's LuGre and hard-Coulomb tilt)
BREAKAWAY_METHOD_ERROR = 0.002


def _quantum(x) -> float:
    """The step of quantised positions (a converter's or a logger's resolution): the
    smallest change between samples when 99 % of the changes are whole multiples of it
    and there are at least 20; 0.0 for positions that are not quantised (noise, a record
    written with its full digits)."""
    d = np.abs(np.diff(np.asarray(x, float)))
    d = d[d > 0]
    if d.size < 20:
        return 0.0
    q = float(np.min(d))
    k = d / q
    whole = np.abs(k - np.round(k)) < 1e-3
    return q if np.mean(whole) >= 0.99 and np.median(k) < 1e3 else 0.0


#: the hinge's F statistic below which a ramp counts as not sliding (a record of noise
#: alone gives about 7 at most, a slide at -6 dB SNR 60 or more)
_SLIDE_F = 20.0


def estimate_breakaway(t, x, i_cmd, dp, *, area: float, static_force=None, mass: float | None = None,
                       window: float = 0.2, band=(0.4, 0.9)) -> dict:
    """Coulomb friction from slow-ramp breakaway tests (4.8): Fc = A Pc.

    The record starts at rest: its first command is the rest command (zero, or the
    current that holds a loaded, leaking piston still). Each ramp is a stretch of valve
    command `i_cmd` on one side of it (a rest between ramps, or none: a ramp reversing
    straight into the next); ramps alternate in direction.
    The pressure builds up while the piston sticks; when A dp overcomes the friction
    the piston breaks away and slides, and then A dp = F_b + k v, F_b the force at
    which it broke away (friction plus the gravity load) and k v the viscous and
    inertial part that grows with the speed. Per ramp, A dp is regressed on the
    velocity over the sliding stretch, from when the speed passes the lower `band`
    fraction of the ramp's peak speed to when it last stays below the upper, and the
    intercept is the breakaway force: the pressure "when the piston starts to move",
    free of the speed it has when the motion is seen.

    The speed is never differentiated from the noisy position: it is affine in the
    (noise-free) valve command while the piston slides, v = alpha + beta i (the valve
    meters a flow proportional to its opening, less the leakage), and alpha and beta are
    fitted to the position itself, x = x0 + alpha t + beta int(i dt), whose noise is
    white. First as a hinge over the whole ramp (at rest, then sliding: the break found
    by least squares, :func:`_slide_onset`), which places the band; then refitted from
    half the band's lower edge to the end of the ramp. (A band placed on a
    differentiated speed is placed by its noise: at 6 dB SNR it started while the piston
    still stuck and halved the estimate.) The band ends `window` / 2 before the ramp
    does, where the piston's speed lags the command's last rise. A pair of
    ramps, out and back, gives Fc = (F_b+ - F_b-) / 2, in which the gravity load and
    any pressure-sensor offset cancel. `static_force` [N] per sample (the statics of
    the measured pose) is subtracted first, for the small change of the load between
    the two breakaway positions; with the dynamic `mass` [kg] the inertia force M a
    too (a = beta di/dt), so that the intercept does not depend on how the
    speed grows (with leakage the speed is not proportional to the command, and
    without this the intercept would carry M a at v = 0). The band starts at 40 % of
    the peak speed: below it the piston has not slid far enough since breaking away
    for the bristles (LuGre) or the seals to reach their sliding state.

    Returns Fc with its 95 % t-interval over the pairs, the per-pair values (with the
    breakaway forces and the time each ramp's sliding band starts), the Anderson-Darling
    test of them (8 pairs or more) and warnings.
    """
    fs = _check_record(t, {"x": x, "i": i_cmd, "dp": dp}, min_duration=1.0)
    t, x, i_cmd, dp = (np.asarray(a, float) for a in (t, x, i_cmd, dp))
    area = _arg(area, "area", "m^2", positive=True)
    mass = _arg(mass, "mass", "kg", none=True)
    window = _arg(window, "window", "s", positive=True)
    try:
        lo_f, hi_f = (float(b) for b in band)
    except (TypeError, ValueError):
        lo_f = hi_f = float("nan")
    if not 0.0 < lo_f < hi_f <= 1.0:
        raise ParameterError(f"band = {band!r:.60} must be two fractions 0 < lo < hi <= 1 of the peak speed")
    force = area * dp
    static_force = _per_sample(static_force, "static_force", t.size)
    if static_force is not None:
        force = force - static_force
    n_win = max(5, int(round(window * fs)) | 1)
    if n_win >= x.size:
        raise ParameterError(f"window = {window:g} s is longer than the record ({x.size / fs:.3g} s)")
    # a ramp: a run of samples whose command departs from the rest command one way
    # (pauses at rest between them, or none: a ramp may reverse straight into the next).
    # The record starts at rest: its first command is the rest command (zero, or the
    # current that holds a loaded, leaking piston still)
    base = float(i_cmd[0])
    sign = np.sign(i_cmd - base)
    cuts = np.flatnonzero(np.diff(sign)) + 1
    bounds = np.concatenate([[0], cuts, [x.size]])
    ramps = []
    warnings = []
    half = n_win // 2
    quantum = _quantum(x)
    for a, b in zip(bounds[:-1], bounds[1:]):
        if sign[a] == 0:
            continue
        sgn = float(sign[a])
        if b - a < 2 * half + 40:
            warnings.append(f"ramp at t = {t[a]:.3g} s: {b - a} samples, too short to slide on (skipped)")
            continue
        ia, ta, xa, fa = i_cmd[a:b], t[a:b] - t[a], x[a:b], force[a:b]
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (ia[1:] + ia[:-1]) * np.diff(ta))])
        onset, alpha, beta, F = _slide_onset(ta, xa, cum, tail=2 * half + 20)
        v1 = sgn * (alpha + beta * ia)
        v1[:onset] = 0.0
        end = ia.size - half                          # the band ends half a window before the ramp
        peak = float(v1[end - 1])
        if not (F > _SLIDE_F and peak > 0):
            warnings.append(f"ramp at t = {t[a]:.3g} s: the piston did not slide measurably (skipped)")
            continue
        # refit the sliding speed from half the band's lower edge to the end of the ramp
        j0 = int(np.flatnonzero(v1 > 0.5 * lo_f * peak)[0])
        X = np.column_stack([np.ones(ia.size - j0), ta[j0:] - ta[j0], cum[j0:] - cum[j0]])
        _, alpha, beta = np.linalg.lstsq(X, xa[j0:], rcond=None)[0]
        vs = sgn * (alpha + beta * ia[:end])
        above = np.flatnonzero(vs > lo_f * peak)
        i0 = int(above[0]) if above.size else end
        below = np.flatnonzero(vs[i0:] < hi_f * peak)
        i1 = i0 + int(below[-1]) + 1 if below.size else i0
        if i1 - i0 < 20:
            warnings.append(f"ramp at t = {t[a]:.3g} s: its sliding band ({lo_f:.0%} to {hi_f:.0%} of the peak "
                            f"speed) holds {i1 - i0} samples, fewer than 20 at {fs:.3g} Hz: log faster, or ramp "
                            "more slowly (skipped)")
            continue
        iw = ia[i0:i1]
        v_hat = alpha + beta * iw
        f_w = fa[i0:i1]
        if mass:                                     # the inertia force of the speeding up
            f_w = f_w - mass * beta * np.gradient(iw, ta[i0:i1])
        if not np.ptp(v_hat) > 0:
            warnings.append(f"ramp at t = {t[a]:.3g} s: the command does not change while the piston "
                            "slides (skipped)")
            continue
        fit = stats.linregress(v_hat, f_w)
        # quantised positions: the worst the reading's error (at most q/2 a sample) can
        # shift the fitted speed at the band's ends, through the least-squares weights
        # of alpha + beta i, times the force's slope on the speed, shifts the intercept
        shift = 0.0
        if quantum > 0:
            W = np.linalg.pinv(X)                      # (3, m): the fit's weights on x
            ends = (ia[i0], ia[i1 - 1])
            dv = max(float(np.sum(np.abs(W[1] + i_e * W[2]))) for i_e in ends) * quantum / 2
            shift = abs(float(fit.slope)) * dv
        ramps.append((sgn, float(fit.intercept), float(t[a + i0]), peak, shift))
    # pairs of consecutive ramps of opposite sign
    values, pairs = [], []
    i = 0
    shifts = []
    while i + 1 < len(ramps):
        (s1, f1, t1, _, q1), (s2, f2, t2, _, q2) = ramps[i], ramps[i + 1]
        if s1 * s2 < 0:
            fc = 0.5 * (f1 - f2) * s1
            values.append(fc)
            shifts.append(0.5 * (q1 + q2))
            pairs.append({"t_slide_s": [t1, t2], "breakaway_N": [f1, f2], "coulomb_N": fc,
                          "offset_N": 0.5 * (f1 + f2)})
            i += 2
        else:
            i += 1
    if len(values) < 2:
        n_ramps = sum(1 for a in bounds[:-1] if sign[a] != 0)
        if n_ramps == 0:
            why = (f"; its valve command never leaves its first value {base:.4g} A (a breakaway record starts at "
                   "rest, its first command the rest command, and ramps away from it)")
        else:
            why = ""
            if warnings:
                was = "was" if len(warnings) == 1 else "were"
                why = (f"; {len(warnings)} of its {n_ramps} ramps {was} skipped, the first: "
                       f"{warnings[0].removesuffix(' (skipped)')}")
            if len(ramps) >= 2:
                why += f"; the {len(ramps)} ramps {'left ' if warnings else ''}do not alternate in direction"
        raise ParameterError(f"breakaway record has {len(values)} usable ramp pairs (out and back): "
                             f"at least 2 are needed{why}")
    vals = np.array(values)
    n = vals.size
    mean = float(np.mean(vals))
    se = float(np.std(vals, ddof=1) / np.sqrt(n))
    tq = stats.t.ppf(0.975, n - 1)
    ad, warn = _normality(vals, "pairs")
    if warn:
        warnings.append(warn)
    # the interval: the pairs' scatter, with the method's own error (BREAKAWAY_METHOD_ERROR,
    # in quadrature) and, for quantised positions, the worst shift the quantisation can
    # give (added: it is the same in every pair, and the pairs' scatter does not show it)
    h = float(np.hypot(tq * se, BREAKAWAY_METHOD_ERROR * abs(mean)))
    q_shift = float(np.mean(shifts)) if quantum > 0 else 0.0
    if quantum > 0:
        warnings.append(f"the positions are quantised in steps of {quantum * 1e3:.3g} mm: the interval is widened "
                        f"by {q_shift:.3g} N, the most that resolution can shift the estimate")
    return {"coulomb_N": mean, "coulomb_ci_N": [mean - h - q_shift, mean + h + q_shift],
            "quantum_m": quantum, "quantisation_shift_N": q_shift,
            "coulomb_sd_N": float(np.std(vals, ddof=1)), "pairs": pairs, "anderson_darling": ad,
            "warnings": warnings}
