"""Virtual experiments on the simulated rig, producing data the way the rig does:
sampled at the controller rate, with sensor noise at a chosen signal-to-noise
ratio and seed. Each returns a dict of columns (SI) plus ``meta``; the CLI
writes them as CSV (columns documented in ``COLUMNS``).

Sensor noise is white, its standard deviation the signal's (the measured
quantity's fluctuation about its mean in a noise-free run; for the FRF, in the
identification band above 5 rad/s) times 10^(-SNR/20). The position noise
enters the loop: the controller sees the noisy position.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

from ..control import PController
from ..kinematics import start_pose
from ..reference import Reference

__all__ = ["frf_pose", "frf_experiment", "velocity_runs", "full_opening_run", "breakaway_runs", "COLUMNS"]

#: CSV columns of each experiment, with units
COLUMNS = {
    "frf": {"t": "s", "w": "A", "u": "A", "y": "m", "e": "m", "x_other": "m"},
    "friction": {"t": "s", "x": "m", "x_other": "m", "v_ref": "m/s", "dp": "Pa"},
    "flow": {"t": "s", "x": "m", "dp": "Pa"},
    "breakaway": {"t": "s", "x": "m", "x_other": "m", "i": "A", "dp": "Pa"},
}


#: position sensor noise of the constant-speed runs at 40 dB [m rms]: a 16-bit converter
#: over a stroke of some tenths of a metre (reconstructed)
POSITION_NOISE_40DB = 5e-6

#: length of the speed ramps of the constant-speed runs [s]: long against the position
#: loop's time constant (0.7 s on the horizontal), so that the piston reaches the speed
#: with little lag left to settle
RAMP_S = 2.5

#: integrator of the FRF experiment: its error must stay far below the sensor noise
_FRF_METHOD = ("bogacki-shampine", 1e-6)


def _axis(actuator):
    return 0 if actuator == "horizontal" else 1


def _begin(rig, actuator, snr_db, seed) -> int:
    """The arguments every virtual experiment takes, checked; the actuator's index."""
    from .._args import real, require_rig, whole
    require_rig(rig)
    rig.actuator(actuator)
    if snr_db is not None:       # below 0 dB the noise is stronger than the signal: a use, not a typo
        real(snr_db, "snr_db", "dB", -40.0, 200.0)
    whole(seed, "seed", 0)
    return _axis(actuator)


def _logged_at_1khz(rig, what: str) -> None:
    """The constant-speed, breakaway and full-opening experiments log at the seed's 1 kHz;
    a controller whose period does not divide 1 ms would leave them a record of its own,
    coarser rate (half a breakaway ramp's pairs lost at 2 ms): refused, saying why."""
    from .._args import divides
    from ..errors import ParameterError
    Ts = rig.controller.sample_time
    if not divides(Ts, 1e-3):
        raise ParameterError(f"controller.sample_time = {Ts * 1e3:g} ms: the virtual {what} experiment logs at 1 kHz "
                             "(the seed's logger), and the controller's period must divide its 1 ms samples "
                             "(1 ms or a whole fraction); the FRF experiment runs at any period")


def _noise_std(signal_, snr_db):
    if snr_db is None:
        return 0.0
    return float(np.std(signal_ - np.mean(signal_)) * 10 ** (-snr_db / 20))


def _holdable(rig, xp, xm, what: str) -> None:
    """ParameterError where the supply cannot hold the load at the poses (`xp`, `xm`) an
    experiment holds or passes: its record would show a sinking load, not the actuator,
    and the estimate would blame the record (a constant column, a piston off its stroke)."""
    from ..statics import holding_check
    lines = holding_check(rig, xp, xm)
    if lines:
        raise ParameterError(f"{what}: {lines[0]}: lower masses.load_mass or raise supply.pressure")


def frf_pose(rig):
    """The pose of the seed's FRF measurements (4.2.1: "around the center position"):
    both pistons at mid-stroke [m]."""
    return rig.horizontal.cylinder.stroke / 2, rig.tilt.cylinder.stroke / 2


def _presliding(rig, actuators=("horizontal", "tilt"), why="experiment at rest: LuGre law"):
    """The rig with the LuGre law of the same Coulomb, viscous and Stribeck values on
    `actuators`: a rig held at rest sticks in presliding, which the smooth law (C.1)
    cannot do (at rest its slope (2/pi) eps Fc acts as a damper the rig does not have)."""
    smooth = [a for a in actuators if rig.actuator(a).friction.law == "smooth"
              and rig.actuator(a).friction.coulomb > 0.0]
    if not smooth:
        return rig
    return rig.with_overrides({f"{a}.friction.law": "lugre" for a in smooth}, source=why)


def _held_inside(rig, run, n0: int, pose) -> None:
    """ParameterError where the P loops hold a piston in its end stop over the record (from
    sample `n0`): a loaded piston settles off its reference by the error that holds its
    load (3.8 mm for the horizontal one at the start pose's tilt), and a reference 1 mm
    inside the stroke then rests on the stop, whose contact the FRF would measure (w0
    three times the oil column's)."""
    from ..linear import END_STOP_ZONE
    for name, x, ref, s in (("horizontal", run.xp[n0:], pose[0], rig.horizontal.cylinder.stroke),
                            ("tilt", run.xm[n0:], pose[1], rig.tilt.cylinder.stroke)):
        lo, hi = float(np.min(x)), float(np.max(x))
        if lo < END_STOP_ZONE or hi > s - END_STOP_ZONE:
            held = hi if hi > s - END_STOP_ZONE else lo
            inside = abs(held - ref) + 1e-3
            raise ParameterError(f"pose: the P loop holds the {name} piston at {held * 1e3:.3f} mm, "
                                 f"{abs(held - ref) * 1e3:.2g} mm off its reference {ref * 1e3:.4g} mm (the error "
                                 f"that holds its load), in its end stop (its stroke is 0 to {s * 1e3:g} mm): an "
                                 f"FRF there measures the stop's contact; choose a pose at least "
                                 f"{inside * 1e3:.2g} mm inside the stroke")


def frf_experiment(rig, actuator: str, *, duration: float = 60.0, amplitude: float = 0.001,
                   snr_db: float | None = 40.0, seed: int = 0, pose=None, settle: float = 2.0,
                   presliding: bool = True) -> dict:
    """Closed-loop noise injection at an operating point (the seed's 4.2.1).

    The rig holds `pose` (default the seed's: both pistons at mid-stroke, "around the
    center position") under its P controllers; white noise of `amplitude` x the rated
    current (standard deviation; the seed's is lost: 0.1 %, small enough that the seals
    stay in presliding, where the FRF is close to linear) is added to the chosen
    valve's current. The record
    starts after `settle` seconds, once the loop has taken up the leakage flow of the
    static load. The seals are held in presliding: the experiment runs the rig with the
    LuGre law of the same friction values (``meta["friction_law"]``; `presliding`
    False keeps the rig's own law). Columns: t, w
    (injected), u (plant input), y (measured position, with noise), e (reference minus
    measured position), x_other (the other piston, measured).
    """
    from ..errors import ParameterError
    from ..simulate import simulate
    from .._args import real
    amplitude = real(amplitude, "amplitude", "-", 0.0, 1.0, open_lo=True)
    duration = real(duration, "duration", "s", 5.0)
    settle = real(settle, "settle", "s", 0.0)
    k = _begin(rig, actuator, snr_db, seed)
    if presliding:
        rig = _presliding(rig)
    act = rig.actuator(actuator)
    if pose is None:
        xp0, xm0 = frf_pose(rig)
    else:
        from .._args import real_array
        pp = real_array(pose, "pose", "m")
        if pp.shape != (2,) or not (0 <= pp[0] <= rig.horizontal.cylinder.stroke
                                    and 0 <= pp[1] <= rig.tilt.cylinder.stroke):
            raise ParameterError(f"pose = {pose!r:.60} must be (xp, xm) within the strokes [m]")
        xp0, xm0 = (float(v) for v in pp)
        from ..linear import END_STOP_ZONE
        for name, x, s in (("xp", xp0, rig.horizontal.cylinder.stroke), ("xm", xm0, rig.tilt.cylinder.stroke)):
            if min(x, s - x) < END_STOP_ZONE:      # before the run: its estimate would be refused after it
                raise ParameterError(f"pose: {name} = {x:g} m is at its piston's end stop (within "
                                     f"{END_STOP_ZONE * 1e6:g} um of 0 or {s:g} m): an FRF there measures the "
                                     "stop's contact, not the oil column; choose a pose inside the stroke")
    _holdable(rig, xp0, xm0, f"the frf experiment on the {actuator} actuator")
    rng = np.random.default_rng(seed)
    dt = rig.controller.sample_time or 1e-3
    n0 = int(round(settle / dt))
    ref = Reference.step(rig, xp0=xp0, xm0=xm0, duration=duration + n0 * dt, dt=dt)
    n = ref.t.size
    w = rng.normal(0.0, amplitude * act.valve.rated_current, n)
    w[:n0] = 0.0
    inj = {"wh": w} if k == 0 else {"wt": w}
    # recorded at the controller's rate, sample by sample with the injected noise
    opts = dict(method=_FRF_METHOD[0], rtol=_FRF_METHOD[1], output_rate=1.0 / dt)
    clean = simulate(rig, ref.with_injection(**inj), **opts)
    _held_inside(rig, clean, n0, (xp0, xm0))
    x_clean = (clean.xp if k == 0 else clean.xm)[n0:]
    # the SNR counts the signal in the identification band (above 5 rad/s): below it the
    # closed loop's slow wander of the position would set the noise level
    from scipy import signal as _sig
    sos = _sig.butter(2, 5.0 / (np.pi / dt), btype="high", output="sos")
    sd = _noise_std(_sig.sosfiltfilt(sos, x_clean), snr_db)
    noise = rng.normal(0.0, sd, n) if sd > 0 else np.zeros(n)
    noise_o = rng.normal(0.0, sd, n) if sd > 0 else np.zeros(n)
    # the controller sees x + noise: the same as a reference of r - noise
    table = ref.table.copy()
    table[:, k] = np.clip(table[:, k] - noise, 0.0, act.cylinder.stroke)
    noisy_ref = Reference(ref.t0, ref.dt, table).with_injection(**inj)
    r = simulate(rig, noisy_ref, **opts)
    keep = slice(n0, r.t.size)
    x = r.xp if k == 0 else r.xm
    xo = r.xm if k == 0 else r.xp
    y = (x + noise[:r.t.size])[keep]
    u = (r.current_h if k == 0 else r.current_t)[keep]
    e = (xp0 if k == 0 else xm0) - y
    return {"t": r.t[keep] - r.t[n0], "w": w[:r.t.size][keep], "u": u, "y": y, "e": e,
            "x_other": (xo + noise_o[:r.t.size])[keep],
            "meta": {"experiment": "frf", "actuator": actuator, "pose_m": [xp0, xm0], "snr_db": snr_db,
                     "seed": seed, "amplitude_rated": amplitude, "sample_time_s": dt,
                     "friction_law": act.friction.law, "settle_s": settle}}


def _hold_current(rig, k: int, pose) -> float:
    """The valve current [A] that holds actuator `k`'s loaded, leaking piston still at
    `pose` (its valve closed, it sinks), within the rated current."""
    from ..linear import holding_spools
    act = (rig.horizontal, rig.tilt)[k]
    return float(np.clip(holding_spools(rig, pose[0], pose[1])[k], -1.0, 1.0)) * act.valve.rated_current


def _loaded_speed(rig, actuator: str, xp, xm):
    """(the largest static force [N] over the poses, the speed [m/s] the fully open valve
    gives against it): the no-load speed times sqrt(1 - Pl / (Ps - Pr)), less what leaks
    past the piston at that load (Cip Pl / A)."""
    from ..statics import static_forces
    k = _axis(actuator)
    act = rig.actuator(actuator)
    f = np.abs(np.atleast_1d(static_forces(rig, xp, xm)[k]))
    drop = rig.supply.pressure - rig.supply.return_pressure
    pl = float(np.max(f)) / act.cylinder.area
    speed = act.max_speed * float(np.sqrt(max(0.0, 1.0 - pl / drop))) - act.cylinder.leakage * pl / act.cylinder.area
    return f, max(0.0, speed)


def velocity_runs(rig, actuator: str, speeds=None, *, travel: float | None = None,
                  repeats: int = 4, snr_db: float | None = 40.0, seed: int = 0) -> dict:
    """Constant-velocity runs in both directions over the same stretch (seed 4.3.2):
    for each speed and repeat, out and back at constant speed under P control.
    Columns: t, x (measured position), x_other (the other piston), v_ref, dp
    (measured pressure difference p1 - p2).

    The tested actuator runs with the LuGre law of the rig's friction values (its steady
    sliding force is the seed's (4.7), the hard sign; the smooth law (C.1) is a
    simulation's regularisation that a rig's seals do not have).

    Sensor noise: the pressure at `snr_db` relative to its fluctuation over a run; the
    positions 5 um rms at 40 dB (a 16-bit converter over the stroke: a signal-relative
    level would put millimetres of noise on a run that travels 25 cm), ten times that per
    20 dB less."""
    from ..simulate import simulate
    k = _begin(rig, actuator, snr_db, seed)
    _logged_at_1khz(rig, "constant-speed friction")
    rig = _presliding(rig, (actuator,), "friction test: the LuGre law of the same friction")
    act = rig.actuator(actuator)
    xp0, xm0 = start_pose(rig)
    centre = [xp0, xm0]
    c = act.cylinder
    lo = c.cushion_length + 0.03
    hi = c.stroke - c.cushion_length - 0.03
    span = np.linspace(lo, hi, 9)
    _holdable(rig, span if k == 0 else np.full(9, xp0), np.full(9, xm0) if k == 0 else span,
              f"the friction test on the {actuator} actuator")
    if k == 0:
        lo, hi = max(lo, 0.05), min(hi, 0.30)
    from .._args import real, real_array, whole
    travel = (hi - lo) if travel is None else real(travel, "travel", "m", 0.0, hi - lo, open_lo=True)
    repeats = whole(repeats, "repeats", 1, 1000)
    f_static, loaded = _loaded_speed(rig, actuator, span if k == 0 else np.full(9, xp0),
                                     np.full(9, xm0) if k == 0 else span)
    if speeds is None:
        # 10 % to 70 % of the no-load speed, those the valve gives under the load with a
        # tenth to spare; where fewer than three are left, the fractions of the loaded
        # speed (lower speeds than needed leave the sign law ambiguous: a leaky tilt's
        # runs at 8 to 57 mm/s took a smoothed sign and gave Fc 27 % high)
        fractions = (0.1, 0.2, 0.35, 0.5, 0.7)
        speeds = tuple(v for v in (act.max_speed * f for f in fractions) if v <= 0.9 * loaded)
        if len(speeds) < 3:
            speeds = tuple(loaded * f for f in fractions)
    sp = np.atleast_1d(real_array(speeds, "speeds", "m/s"))
    if sp.ndim != 1 or sp.size == 0 or not np.all(np.isfinite(sp) & (sp > 0) & (sp <= act.max_speed)):
        raise ParameterError(f"speeds = {speeds!r:.60} must be piston speeds in (0, {act.max_speed:.3g}] m/s "
                             "(what the valve gives at no load)")
    speeds = tuple(float(v) for v in sp)
    rng = np.random.default_rng(seed)
    ts, xs, xos, vs, dps = [], [], [], [], []
    t_off = 0.0
    for v in speeds:
        for _ in range(repeats):
            T = travel / v
            ramp = RAMP_S
            times = np.arange(0.0, 2 * (T + 2 * ramp) + 1.0, 1e-3)
            # out: lo -> hi at v, back: hi -> lo at -v, smooth starts
            seg = 2 * ramp + T
            out = times < seg
            pos, vel = _smooth_move(np.where(out, times, times - seg), np.where(out, lo, hi),
                                    np.where(out, hi, lo), T, ramp)
            other = np.full_like(times, centre[1 - k])
            xp, xm = (pos, other) if k == 0 else (other, pos)
            vp, vm = (vel, np.zeros_like(vel)) if k == 0 else (np.zeros_like(vel), vel)
            ref = Reference.from_arrays(rig, times, xp, xm, vp, vm, dt=1e-3)
            r = simulate(rig, ref, initial=(xp[0], xm[0]))
            sat = r.physics()["valve_saturated_fraction"][actuator]
            if sat > 0.0:       # the loop could not hold the speed: the record would not be of it
                raise ParameterError(f"the friction test on the {actuator} actuator at {v * 1e3:.4g} mm/s: its valve "
                                     f"was fully open {sat:.1%} of the run, so the piston could not hold that speed "
                                     f"(against a static load of up to {np.max(f_static):.0f} N the valve gives "
                                     f"{loaded * 1e3:.3g} mm/s): give speeds below it, or a lighter masses.load_mass")
            x = r.xp if k == 0 else r.xm
            dp = (r.p1_h - r.p2_h) if k == 0 else (r.p1_t - r.p2_t)
            sdx = 0.0 if snr_db is None else POSITION_NOISE_40DB * 10 ** ((40.0 - snr_db) / 20)
            sdp = _noise_std(dp, snr_db)
            ts.append(r.t + t_off)
            xs.append(x + rng.normal(0, sdx, x.size))
            xo = r.xm if k == 0 else r.xp
            xos.append(xo + rng.normal(0, sdx, xo.size))
            vs.append(ref.at(r.t)[:, 2 + k])
            dps.append(dp + rng.normal(0, sdp, dp.size))
            t_off = ts[-1][-1] + 1e-3
    return {"t": np.concatenate(ts), "x": np.concatenate(xs), "x_other": np.concatenate(xos),
            "v_ref": np.concatenate(vs),
            "dp": np.concatenate(dps),
            "meta": {"experiment": "friction", "actuator": actuator, "speeds_m_s": list(speeds),
                     "repeats": repeats, "stretch_m": [lo, hi], "snr_db": snr_db, "seed": seed}}


def _smooth_move(t, a, b, T, ramp):
    """Position and velocity of moves a -> b (arrays): a half-cosine ramp up, constant
    speed for T, a ramp down."""
    t = np.asarray(t, float)
    v = (b - a) / (T + ramp)
    s0 = v * ramp / 2
    up = t < ramp
    mid = (t >= ramp) & (t < ramp + T)
    tt = np.clip(t - ramp - T, 0.0, ramp)
    pos = np.where(up, a + v * (t - ramp / np.pi * np.sin(np.pi * t / ramp)) / 2,
                   np.where(mid, a + s0 + v * (t - ramp),
                            a + s0 + v * T + v * (tt + ramp / np.pi * np.sin(np.pi * tt / ramp)) / 2))
    vel = np.where(up, v * (1 - np.cos(np.pi * t / ramp)) / 2,
                   np.where(mid, v, v * (1 + np.cos(np.pi * tt / ramp)) / 2))
    return pos, vel


def full_opening_run(rig, actuator: str, *, snr_db: float | None = 40.0, seed: int = 0) -> dict:
    """Full valve current from rest (the seed's 4.2.2 maximum-velocity test), over the
    stroke less 20 mm at each end. Columns: t, x (measured position), dp (measured
    p1 - p2). The pressure noise is set by its fluctuation over the steady stretch, the
    position noise as in :func:`velocity_runs` (5 um rms at 40 dB)."""
    from ..simulate import simulate
    k = _begin(rig, actuator, snr_db, seed)
    _logged_at_1khz(rig, "full-opening flow")
    act = rig.actuator(actuator)
    xp0, xm0 = start_pose(rig)
    start = [xp0, xm0]
    start[k] = act.cylinder.cushion_length + 0.02
    travel = act.cylinder.stroke - 2 * (act.cylinder.cushion_length + 0.02)
    span = np.linspace(start[k], start[k] + travel, 9)
    _holdable(rig, span if k == 0 else np.full(9, start[0]), np.full(9, start[1]) if k == 0 else span,
              f"the flow-gain test on the {actuator} actuator")
    t_travel = travel / act.max_speed
    duration = 0.1 + t_travel
    ref = Reference.step(rig, xp0=start[0], xm0=start[1], duration=duration)
    # at rest the first 0.1 s on the current that holds a loaded, leaking piston (with the
    # valve closed it sinks, faster than the loaded valve then lifts it: the estimate
    # took the sinking for the valve's speed)
    i_hold = _hold_current(rig, k, start)
    w = np.where(ref.t > 0.1, act.valve.rated_current, i_hold)
    gains = (0.0, None) if k == 0 else (None, 0.0)
    ctl = PController(kp_horizontal=gains[0], kp_tilt=gains[1])
    r = simulate(rig, ref.with_injection(**({"wh": w} if k == 0 else {"wt": w})), ctl)
    x = r.xp if k == 0 else r.xm
    dp = (r.p1_h - r.p2_h) if k == 0 else (r.p1_t - r.p2_t)
    rng = np.random.default_rng(seed)
    window = (0.1 + 0.25 * t_travel, 0.1 + 0.9 * t_travel)
    m = (r.t > window[0]) & (r.t < window[1])
    # the run must be of the valve, not of the load: near the holding limit the leak
    # takes most of the flow (and the piston sinks while the valve is still closed)
    f_static, loaded = _loaded_speed(rig, actuator, span if k == 0 else np.full(9, start[0]),
                                     np.full(9, start[1]) if k == 0 else span)
    moved = float(np.polyfit(r.t[m], x[m], 1)[0]) if m.sum() > 2 else 0.0
    if moved < 0.5 * loaded or loaded <= 0.0:
        raise ParameterError(f"the flow-gain test on the {actuator} actuator: at full opening the piston moved at "
                             f"{moved * 1e3:.3g} mm/s, where the valve gives {act.max_speed * 1e3:.3g} mm/s at no load "
                             f"and {loaded * 1e3:.3g} mm/s against its static load of up to {np.max(f_static):.0f} N "
                             "less the leak: the run is of the load and the leak, not of the valve; lower "
                             "masses.load_mass or raise supply.pressure")
    sdx = 0.0 if snr_db is None else POSITION_NOISE_40DB * 10 ** ((40.0 - snr_db) / 20)
    sdp = _noise_std(dp[m], snr_db) if snr_db is not None else 0.0
    return {"t": r.t, "x": x + rng.normal(0, sdx, x.size), "dp": dp + rng.normal(0, sdp, dp.size),
            "meta": {"experiment": "flow", "actuator": actuator, "snr_db": snr_db, "seed": seed,
                     "t_open_s": 0.1}}


def breakaway_runs(rig, actuator: str, *, pairs: int = 8, snr_db: float | None = 40.0, seed: int = 0,
                   final_speed: float = 5e-3, tau: float = 0.5, ramp_time: float = 6.0,
                   pause: float = 1.0) -> dict:
    """Slow-ramp breakaway tests (the seed's 4.3.2, App. D.1): the valve current of the
    tested actuator, in open loop, rises slowly from nothing until the piston breaks
    away and speeds up to about `final_speed`, then drops to zero; the next ramp goes
    the other way. `pairs` out-and-back pairs at the start pose (4.17), the other
    actuator holding it under P control. There the horizontal actuator carries no
    gravity load: with a load and the valve closed, its internal leakage would let the
    piston sink instead of stick.

    The ramps are exponential, i(t) = i1 exp((t - T) / tau) over T = `ramp_time`: a
    pressure build-up slow against the hydraulics at first, a sliding phase that
    reaches measurable speeds at the end. i1 gives `final_speed` with the rig's nominal
    flow, load and leakage.

    The smooth friction law (C.1) never sticks (any force makes the piston creep), so
    it cannot break away: the experiment runs the rig with the LuGre law of the same
    Coulomb, viscous and Stribeck values (``meta["friction_law"]``), whose steady
    sliding force is the same. A loaded actuator that leaks would sink with its valve
    closed: the ramps then start from the current that holds it (``meta["hold_current_A"]``).
    Columns: t, x (measured position), x_other, i (the valve current command), dp
    (measured p1 - p2).
    """
    from ..simulate import simulate
    from ..statics import static_forces
    from .._args import real, whole
    pairs = whole(pairs, "pairs", 1, 1000)
    final_speed = real(final_speed, "final_speed", "m/s", 0.0, None, open_lo=True)
    tau = real(tau, "tau", "s", 0.0, None, open_lo=True)
    ramp_time = real(ramp_time, "ramp_time", "s", 0.0, None, open_lo=True)
    pause = real(pause, "pause", "s", 0.0)
    k = _begin(rig, actuator, snr_db, seed)
    _logged_at_1khz(rig, "breakaway")
    if rig.actuator(actuator).friction.law == "smooth":
        rig = rig.with_overrides({f"{actuator}.friction.law": "lugre"}, source="breakaway test: LuGre law")
    act = rig.actuator(actuator)
    pose = list(start_pose(rig))
    _holdable(rig, pose[0], pose[1], f"the breakaway test on the {actuator} actuator")
    c, v = act.cylinder, act.valve
    f_load = abs(static_forces(rig, pose[0], pose[1])[k]) + act.friction.coulomb + act.friction.stribeck_force
    span = rig.supply.pressure - rig.supply.return_pressure
    pl = min(f_load / c.area, 0.9 * span)
    q_noload = v.nominal_flow * np.sqrt(span / v.rated_pressure_drop)
    i1 = v.rated_current * (c.area * final_speed + c.leakage * pl) / (q_noload * np.sqrt(1.0 - pl / span))
    # a loaded cylinder that leaks sinks with its valve closed: the ramps start from the
    # current that holds it (as on the rig: hold the pose in closed loop, then switch to
    # that current)
    i_hold = _hold_current(rig, k, pose)
    # the ramps stay within the valve's rated current: beyond it the valve saturates and
    # the speed no longer follows the command the record logs
    room = v.rated_current - abs(i_hold)
    if room < 0.05 * v.rated_current:
        raise ParameterError(f"the breakaway test on the {actuator} actuator: holding its load takes "
                             f"{abs(i_hold) * 1e3:.3g} mA of the valve's rated {v.rated_current * 1e3:.3g} mA, which "
                             "leaves the ramps no room: lower masses.load_mass or raise supply.pressure")
    i1 = min(i1, room)
    dt = 1e-3
    tr = np.arange(0.0, ramp_time, dt)
    ramp = i1 * np.exp((tr - ramp_time) / tau)
    rest = np.zeros(int(round(pause / dt)))
    one = np.concatenate([rest, ramp, rest])
    i_cmd = i_hold + np.concatenate([s * one for _ in range(pairs) for s in (1.0, -1.0)] + [rest])
    t = np.arange(i_cmd.size) * dt
    ref = Reference.step(rig, xp0=pose[0], xm0=pose[1], duration=t[-1], dt=dt)
    i_cmd = i_cmd[:ref.t.size]
    gains = (0.0, None) if k == 0 else (None, 0.0)
    r = simulate(rig, ref.with_injection(**({"wh": i_cmd} if k == 0 else {"wt": i_cmd})),
                 PController(kp_horizontal=gains[0], kp_tilt=gains[1]))
    x = r.xp if k == 0 else r.xm
    xo = r.xm if k == 0 else r.xp
    dp = (r.p1_h - r.p2_h) if k == 0 else (r.p1_t - r.p2_t)
    rng = np.random.default_rng(seed)
    sdx = _noise_std(x, snr_db)
    sdp = _noise_std(dp, snr_db)
    return {"t": r.t, "x": x + rng.normal(0, sdx, x.size), "x_other": xo + rng.normal(0, sdx, xo.size),
            "i": i_cmd[:r.t.size], "dp": dp + rng.normal(0, sdp, dp.size),
            "meta": {"experiment": "breakaway", "actuator": actuator, "pairs": pairs, "snr_db": snr_db,
                     "seed": seed, "friction_law": act.friction.law, "final_current_A": float(i1),
                     "hold_current_A": float(i_hold),
                     "tau_s": tau, "ramp_time_s": ramp_time, "pose_m": pose}}
