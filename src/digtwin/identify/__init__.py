"""Identification (seed chapter 4, App. D): closed-loop FRF and transfer-function fit,
bulk modulus, friction and flow gain, with confidence intervals; and virtual
experiments on the model that produce the same data a rig does.

Numerical core: estimators take arrays; files are read and written in digtwin.io
and the CLI.
"""

from .estimators import estimate_breakaway, estimate_flow_gain, estimate_friction
from .experiments import (COLUMNS, breakaway_runs, frf_experiment, frf_pose, full_opening_run,
                          velocity_runs)
from .frf import FRF, TransferFunctionFit, bulk_modulus, estimate_frf, naive_frf
from ..errors import ParameterError

__all__ = ["estimate_frf", "naive_frf", "TransferFunctionFit", "bulk_modulus", "FRF", "estimate_friction",
           "estimate_flow_gain", "estimate_breakaway", "frf_experiment", "velocity_runs", "full_opening_run",
           "breakaway_runs", "COLUMNS", "identify_frf", "identify_friction", "identify_flow",
           "identify_breakaway", "physical_response", "record_pose", "frf_pose", "model_frf",
           "frf_model_values"]


class _PhysicalResponse:
    """What the FRF should measure by the physical parameters: the transfer function at
    the operating point (the seals in presliding), times the valve and the hold, in the
    fit's units (m per A)."""

    def __init__(self, rig, actuator, pose, hold=None):
        from ..linear import transfer_model
        self.tm = transfer_model(rig, actuator, *pose)
        self.valve = rig.actuator(actuator).valve
        self.sample_time = rig.controller.sample_time if hold is None else float(hold)

    def frequency_response(self, w):
        from .frf import _model
        import numpy as np
        tm, v = self.tm, self.valve
        n1 = 1.0 + 2.0 * tm.pole * tm.beta / tm.w0
        g = tm.c3 * n1 / v.rated_current
        return _model(np.asarray(w, float), g, tm.w0, tm.beta, tm.pole, v.natural_frequency, v.damping,
                      self.sample_time, 0.0)


def physical_response(rig, actuator: str, pose=None, hold=None):
    """The physical model's FRF at `pose` (default the seed's FRF pose, both pistons at
    mid-stroke) in the fitted form: ``.frequency_response(w)`` [m/A], to plot against a
    measured FRF."""
    return _PhysicalResponse(rig, actuator, frf_pose(rig) if pose is None else pose, hold)


def record_pose(rig, data: dict, actuator: str, column: str, at=None):
    """The pose ``(xp, xm)`` [m] a record was taken at: `at` if given, else the mean of
    the tested actuator's position column and of ``x_other`` when the record has it;
    without it the other piston is taken at mid-stroke. Returns ``(pose, note)``, the
    note saying what was assumed (or None)."""
    import numpy as np
    from ..kinematics import check_strokes
    k = 0 if actuator == "horizontal" else 1
    if at is not None:
        xp, xm = (float(v) for v in at)
        check_strokes(rig, xp, xm, "--at")
        # a record whose own positions are absolute and hold another pose contradicts it
        # (positions logged from a zero of their own, about 0, are what --at is for)
        for col, i in ((column, k), ("x_other", 1 - k)):
            if col not in data:
                continue
            mean = float(np.mean(data[col]))
            stroke = (rig.horizontal, rig.tilt)[i].cylinder.stroke
            tol = max(5e-3, 0.02 * stroke)
            if abs(mean) > tol and abs(mean - (xp, xm)[i]) > tol:
                raise ParameterError(f"--at {xp:g},{xm:g} puts the {('horizontal', 'tilt')[i]} piston at "
                                     f"{(xp, xm)[i] * 1e3:.1f} mm, but the record's own {col} holds it at "
                                     f"{mean * 1e3:.1f} mm (its mean): leave --at out (the pose is read from y and "
                                     "x_other) or correct it; --at is for records whose positions are not "
                                     "absolute")
        return (xp, xm), None
    x = float(np.mean(data[column]))
    note = None
    if "x_other" in data:
        xo = float(np.mean(data["x_other"]))
    else:
        other = rig.tilt if k == 0 else rig.horizontal
        xo = other.cylinder.stroke / 2
        note = ("the record has no x_other column: the other piston is taken at mid-stroke "
                f"({xo * 1e3:.1f} mm); give the pose with --at XP,XM")
    pose = (x, xo) if k == 0 else (xo, x)
    check_strokes(rig, *pose, "record pose")
    return pose, note


def model_frf(rig, actuator: str, pose, w, *, hold: float | None = None, valve_wn: float | None = None,
              delay: float = 0.0):
    """The model's FRF of `actuator` at `pose` as the closed-loop experiment measures it:
    the linearised plant (seals in presliding) from the valve current to the measured
    position, with the other actuator held by its P controller (the two couple away
    from the start pose), times the servovalve (its natural frequency `valve_wn` if
    given), the zero-order hold and a pure `delay` [m per A].

    Returns ``(H, coupling)``: the complex response at `w` [rad/s] and, per frequency,
    how far it is from the one-actuator model (2.26) (the other actuator held still,
    :func:`digtwin.linear.transfer_model`), relative to |H|: what the coupling of the two
    does to this FRF.
    """
    import numpy as np
    from ..linear import linearise, transfer_model
    lin = linearise(rig, *pose)
    G = lin.frequency_response(w)                       # (n, 2, 2): piston / spool
    k = 0 if actuator == "horizontal" else 1
    j = 1 - k
    T = rig.controller.sample_time if hold is None else float(hold)
    s = 1j * np.asarray(w, float)
    Z = np.exp(-s * T / 2) * np.sinc(np.asarray(w) * T / (2 * np.pi)) if T > 0 else 1.0
    acts = (rig.horizontal, rig.tilt)

    def valve(a, wn=None):
        v = a.valve
        wn = v.natural_frequency if wn is None else wn
        return 1.0 / ((s / wn) ** 2 + 2 * v.damping * s / wn + 1.0)
    kp = (rig.controller.kp_horizontal, rig.controller.kp_tilt)[j]
    aj = acts[j]
    Cj = kp * aj.sensor.position_gain * aj.valve.amplifier_gain / aj.valve.rated_current * valve(aj) * Z
    through = G[:, k, j] * Cj * G[:, j, k] / (1.0 + Cj * G[:, j, j])
    Hkk = G[:, k, k] - through
    H = Hkk * valve(acts[k], valve_wn) * Z / acts[k].valve.rated_current
    if delay > 0:
        H = H * np.exp(-s * delay)
    one = transfer_model(rig, actuator, *pose).frequency_response(w)
    return H, np.abs(Hkk - one) / np.maximum(np.abs(Hkk), 1e-300)


def _fit_like(rig, actuator, fit, pose, w_fit):
    """The model's w0 and beta through the same fit as a measurement's (its band, hold,
    delay and valve): what the estimator should find on the model's own record."""
    import numpy as np
    from .frf import FRF
    act = rig.actuator(actuator)
    H, _ = model_frf(rig, actuator, pose, w_fit, hold=fit.hold_, valve_wn=fit.valve_wn_, delay=fit.delay_)
    n = w_fit.size
    fake = FRF(w_fit, H, np.ones(n), np.ones(n), np.full(n, 1e-3), 1e6, 1.0 / max(fit.hold_, 1e-4))
    f = TransferFunctionFit(fit.valve_wn_, fit.valve_zeta, fit.hold_, act.valve.rated_current,
                            band=(w_fit.min() * 0.999, w_fit.max() * 1.001), pole=fit.pole,
                            delay=fit.delay_).fit(fake, start=fit)
    return f.w0_, f.beta_


def _checked(rig, kind: str, data, actuator: str) -> dict:
    """The record's columns, checked (present, finite, of one length, the positions
    within the strokes): ParameterError naming the column otherwise."""
    from .._args import require_rig
    from .workflow import check_record
    require_rig(rig)
    rig.actuator(actuator)
    return check_record(kind, data, "data", rig, actuator)


#: how far above the valve's no-load speed (qN / A at this supply) a fitted flow gain c3
#: may come before the record is refused: a valve three times the rig file's is a finding,
#: one a thousand times is a unit slip
C3_MARGIN = 3.0


def identify_frf(rig, data: dict, actuator: str, pose=None, *, delay=None, fit_valve: bool = False,
                 hold: float | None = None, pole: bool = True) -> dict:
    """FRF estimate, fit and bulk modulus from an FRF record (columns t, w, u, y; x_other
    optional).

    The hold time of the fit is the record's own sample time unless `hold` [s] is given;
    `delay` is None, a time [s] or "estimate"; `fit_valve` fits the valve's natural
    frequency. The pose is the record's (:func:`record_pose`) or `pose`.

    The bulk modulus: the value for which the model, at the record's pose, measured by
    the same fit, gives the fitted w0 (the rig's masses, volumes, leakage and seals
    otherwise). At the start pose, where the actuators do not couple, this is the seed's
    (4.6) with the dead volumes, the leakage and the seals' presliding stiffness
    (``bulk_modulus_4_6_Pa``, always given); elsewhere the other actuator's mode enters
    the measured response and (4.6), which assumes it held, is biased.
    """
    import numpy as np
    from ..statics import dynamic_masses
    data = _checked(rig, "frf", data, actuator)
    act = rig.actuator(actuator)
    frf = estimate_frf(data["t"], data["w"], data["u"], data["y"])
    if hold is None:
        tt = np.asarray(data["t"], float)
        T = float((tt[-1] - tt[0]) / (tt.size - 1))       # the mean step (its time stamps may jitter)
    else:
        from .._args import real
        T = real(hold, "hold", "s", 0.0, 1.0, open_lo=True)
    fit = TransferFunctionFit(act.valve.natural_frequency, act.valve.damping, T, act.valve.rated_current,
                              delay=delay, fit_valve=fit_valve, pole=pole, hold_given=hold is not None).fit(frf)
    if hold is not None and T * fit.band_[1] > np.pi:
        # a controller that holds its output for T cannot drive a response above its own
        # Nyquist frequency pi/T: the hold's model e^{-jwT/2} sinc(wT/2) has passed its
        # first zero there, and the fit is of nothing physical (E at its bound)
        raise ParameterError(f"hold = {T:g} s: a controller holding its output that long has its Nyquist "
                             f"frequency at pi/T = {np.pi / T:.3g} rad/s, below the record's fitted band "
                             f"(to {fit.band_[1]:.0f} rad/s): hold must be at most {np.pi / fit.band_[1]:.3g} s "
                             "(or leave it out to take the record's sample time)")
    from .frf import DELAY_ESTIMATE, MAX_DELAY_TURNS
    if delay is not None and delay != DELAY_ESTIMATE and float(delay) * fit.band_[1] > 2 * np.pi * MAX_DELAY_TURNS:
        # a pure delay turns the phase by w tau: over many turns across the band the fit
        # lands anywhere (its chi-square is then no guide), and no servo loop lags so long
        turns = float(delay) * fit.band_[1] / (2 * np.pi)
        raise ParameterError(f"delay = {float(delay):g} s turns the phase by {turns:.3g} turns over the record's "
                             f"fitted band (to {fit.band_[1]:.0f} rad/s), more than the {MAX_DELAY_TURNS:g} a fit "
                             f"can follow: a loop's delay is some ms; give at most "
                             f"{2 * np.pi * MAX_DELAY_TURNS / fit.band_[1] * 1e3:.3g} ms, or 'estimate'")
    (xp, xm), note = record_pose(rig, data, actuator, "y", pose)
    k = 0 if actuator == "horizontal" else 1
    from ..statics import max_speeds
    vmax = max_speeds(rig)[k]
    if fit.c3_ > C3_MARGIN * vmax:
        # c3 is the speed per unit spool opening: above the valve's no-load speed only by
        # a valve larger than the rig file's, not by a thousand
        raise ParameterError(f"the fitted flow gain c3 = {fit.c3_:.4g} m/s is {fit.c3_ / vmax:.3g} times the {actuator} "
                             f"valve's no-load speed at this supply ({vmax:.3g} m/s, from its nominal_flow): check "
                             "the units of the current columns u and w (values in A headed [mA]?) or the rig "
                             "file's nominal_flow")
    M = dynamic_masses(rig, xp, xm)[k]
    x = (xp, xm)[k]
    c = act.cylinder
    from ..linear import friction_slopes
    seal_b, seal_k = friction_slopes(rig, actuator, 0.0)
    E46, E46_ci, B = bulk_modulus(fit, mass=M, area=c.area, V1=c.dead_volume_1 + c.area * x,
                                  V2=c.dead_volume_2 + c.area * (c.stroke - x), leakage=c.leakage,
                                  seal_stiffness=seal_k, damping=seal_b)
    warnings = list(frf.warnings) + list(fit.warnings_) + ([note] if note else [])
    lo, hi = fit.band_
    w_fit = np.geomspace(lo, hi, 60)
    _, coupling = model_frf(rig, actuator, (xp, xm), w_fit, hold=T)
    if np.max(coupling) > 0.05:
        i = int(np.argmax(coupling))
        warnings.append(f"at this pose (xp = {xp * 1e3:.0f} mm, xm = {xm * 1e3:.0f} mm) the other actuator "
                        f"couples into this FRF (by {100 * coupling[i]:.0f} % of the response at "
                        f"{w_fit[i]:.0f} rad/s, by the model): a one-mode fit is approximate; at the start "
                        "pose the two decouple")
    E, E_ci = _matched_bulk_modulus(rig, actuator, fit, (xp, xm), w_fit, E46, E46_ci)
    return {"frf": frf, "fit": fit, "bulk_modulus_Pa": E, "bulk_modulus_ci_Pa": list(E_ci),
            "bulk_modulus_4_6_Pa": E46, "friction_slope_N_s_m": B, "dynamic_mass_kg": float(M),
            "pose_m": [xp, xm], "hold_s": T, "max_coupling": float(np.max(coupling)), "warnings": warnings}


def _matched_bulk_modulus(rig, actuator, fit, pose, w_fit, E0, E0_ci):
    """E such that the model's w0 through the same fit equals the fitted one (secant on
    log E from the (4.6) value), with the interval mapped by the local slope."""
    import numpy as np
    from ..errors import ParameterError

    def w0_of(E):
        r = rig.with_overrides({"supply.bulk_modulus": f"{E} Pa"}, source="bulk-modulus match")
        return _fit_like(r, actuator, fit, pose, w_fit)[0]
    try:
        x0, x1 = np.log(E0), np.log(E0) + 0.05
        f0, f1 = np.log(w0_of(np.exp(x0)) / fit.w0_), np.log(w0_of(np.exp(x1)) / fit.w0_)
        for _ in range(8):
            if abs(f1) < 1e-6 or f1 == f0:
                break
            x0, x1, f0 = x1, x1 - f1 * (x1 - x0) / (f1 - f0), f1
            x1 = float(np.clip(x1, np.log(1e6), np.log(1e11)))
            f1 = np.log(w0_of(np.exp(x1)) / fit.w0_)
        slope = (f1 - f0) / (x1 - x0) if x1 != x0 else 0.5      # d log w0 / d log E
    except (ParameterError, ValueError, np.linalg.LinAlgError):
        return E0, E0_ci
    if not np.isfinite(x1) or slope <= 0:
        return E0, E0_ci
    E = float(np.exp(x1))
    rel = [np.log(fit.w0_ci_[0] / fit.w0_) / slope, np.log(fit.w0_ci_[1] / fit.w0_) / slope]
    return E, (E * float(np.exp(min(rel))), E * float(np.exp(max(rel))))


def frf_model_values(rig, actuator: str, result: dict) -> dict:
    """The model's own values beside an FRF estimate from its virtual experiment: w0 and
    beta of the model's linearised response at the record's pose through the same fit,
    and the bulk modulus."""
    import numpy as np
    lo, hi = result["fit"].band_
    w0, beta = _fit_like(rig, actuator, result["fit"], tuple(result["pose_m"]), np.geomspace(lo, hi, 60))
    return {"w0_rad_s": w0, "beta": beta, "bulk_modulus_Pa": rig.supply.bulk_modulus}


def _static_load(rig, data: dict, k: int):
    """The gravity load [N] on actuator k at each measured pose (columns x, x_other), or
    None without the other actuator's position."""
    import numpy as np
    from ..statics import static_forces
    if "x_other" not in data:
        return None
    x, xo = np.asarray(data["x"]), np.asarray(data["x_other"])
    xp, xm = (x, xo) if k == 0 else (xo, x)
    return static_forces(rig, np.clip(xp, 0.0, rig.horizontal.cylinder.stroke),
                         np.clip(xm, 0.0, rig.tilt.cylinder.stroke))[k]


def identify_friction(rig, data: dict, actuator: str) -> dict:
    """Coulomb and viscous friction from a friction record (t, x, x_other, v_ref, dp),
    the gravity load of the measured pose from the rig's statics, the dynamic mass at the
    median pose."""
    import numpy as np
    from ..kinematics import start_pose
    from ..statics import dynamic_masses
    data = _checked(rig, "friction", data, actuator)
    act = rig.actuator(actuator)
    k = 0 if actuator == "horizontal" else 1
    static = _static_load(rig, data, k)
    x, xo = float(np.median(data["x"])), float(np.median(data.get("x_other", [start_pose(rig)[1 - k]])))
    mass = float(dynamic_masses(rig, *((x, xo) if k == 0 else (xo, x)))[k])
    return estimate_friction(data["t"], data["x"], data["v_ref"], data["dp"], area=act.cylinder.area,
                             smoothing=act.friction.smoothing, static_force=static, mass=mass)


def identify_breakaway(rig, data: dict, actuator: str) -> dict:
    """Coulomb friction from a breakaway record (t, x, x_other, i, dp), the gravity load
    of the measured pose from the rig's statics, the dynamic mass at the median pose."""
    import numpy as np
    from ..kinematics import start_pose
    from ..statics import dynamic_masses
    data = _checked(rig, "breakaway", data, actuator)
    act = rig.actuator(actuator)
    k = 0 if actuator == "horizontal" else 1
    static = _static_load(rig, data, k)
    x, xo = float(np.median(data["x"])), float(np.median(data.get("x_other", [start_pose(rig)[1 - k]])))
    pose = (x, xo) if k == 0 else (xo, x)
    mass = float(dynamic_masses(rig, *pose)[k])
    plain = estimate_breakaway(data["t"], data["x"], data["i"], data["dp"], area=act.cylinder.area,
                               static_force=static, mass=mass)
    if static is not None:
        return plain
    # without x_other no statics is subtracted (a one-axis bench has none of the rig file's
    # mechanism); on the rig file's two-axis mechanism the gravity load changes over the
    # ramps (which the up and down breakaways do not cancel where the piston moves), by
    # how much depends on where the other actuator is: the interval covers both cases,
    # the other actuator anywhere over its stroke
    other = (rig.horizontal, rig.tilt)[1 - k].cylinder.stroke
    ests = [plain]
    for xo in (start_pose(rig)[1 - k], *np.linspace(0.0, other, 9)):
        load = _static_load(rig, {**data, "x_other": np.full(len(data["x"]), xo)}, k)
        ests.append(estimate_breakaway(data["t"], data["x"], data["i"], data["dp"], area=act.cylinder.area,
                                       static_force=load, mass=mass))
    res = dict(plain)
    vals = [e["coulomb_N"] for e in ests[1:]]
    res["coulomb_ci_N"] = [min(e["coulomb_ci_N"][0] for e in ests), max(e["coulomb_ci_N"][1] for e in ests)]
    res["warnings"] = list(res.get("warnings", [])) + [
        f"the record has no x_other: no gravity load is subtracted (as on a one-axis bench); on this rig's "
        f"mechanism, with the {('tilt', 'horizontal')[k]} piston anywhere over its stroke, Fc would be "
        f"{min(vals):.4g} to {max(vals):.4g} N, which the interval covers (give x_other to narrow it)"]
    return res


def identify_flow(rig, data: dict, actuator: str, window=None) -> dict:
    """The valve's nominal flow from a full-opening record (t, x, dp)."""
    import numpy as np
    data = _checked(rig, "flow", data, actuator)
    act = rig.actuator(actuator)
    c = act.cylinder
    x = float(np.clip(np.median(data["x"]), 0.0, c.stroke))
    V1, V2 = c.dead_volume_1 + c.area * x, c.dead_volume_2 + c.area * (c.stroke - x)
    compliance = V1 * V2 / (V1 + V2) / rig.supply.bulk_modulus
    return estimate_flow_gain(data["t"], data["x"], data["dp"], area=act.cylinder.area,
                              supply=rig.supply.pressure, return_pressure=rig.supply.return_pressure,
                              leakage=act.cylinder.leakage, rated_drop=act.valve.rated_pressure_drop,
                              window=window, transition_pressure=act.valve.transition_pressure,
                              compliance=compliance)
