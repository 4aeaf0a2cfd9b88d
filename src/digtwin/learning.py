r"""Iterative learning control for the repeated dig cycle: design on the linear model,
the update law, and its convergence check. Numerical core: arrays in, arrays out.

The law (per axis, a phase-lead PD-type update with a zero-phase robustness filter,
Longman's "learning control" and Bristow et al., IEEE Control Systems 2006): after
cycle k with tracking error e_k(t), the learned feedforward current of cycle k + 1 is

.. math:: u_{k+1} = Q\left[u_k + \gamma\, C_p \left(e_k + \frac{1}{K_v}\dot e_k\right)\right]

with C_p the position loop's gain [A/m] and K_v its velocity constant [1/s]. Why this
form: the learned current enters before the valve, and the error it removes responds
to it through the position loop, e = e0 - T_u u with T_u = G / (1 + C_p G). Below the
hydraulic resonance C_p T_u is the loop's first-order lag K_v / (s + K_v): the (1 +
s/K_v) in L inverts it, so L T_u ~ gamma and every cycle multiplies that band of the
error by 1 - gamma. Above the resonance the inversion fails (valve lag, the oil's
spring), and the zero-phase Butterworth filter Q (applied forward and backward, no
phase) cuts the learning there. The design is checked before it runs:

.. math:: \rho = \max_\omega |Q(j\omega)|\,|1 - L(j\omega) T_u(j\omega)| < 1

(monotone convergence of the error's 2-norm on the linear model; rho is the rate). The
design's Q cutoff is the highest (of a geometric series, at most 4 Hz: the cycle's
content is below, and higher cutoffs learn the sensor noise) that keeps rho <=
`rho_max` for the nominal plant and for its flow gain scaled by 0.7 and 1.3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError

__all__ = ["ILCDesign", "design_ilc", "ilc_update", "loop_response", "zero_phase_lowpass"]


def loop_response(rig, actuator: str, w, *, flow_scale: float = 1.0, velocity: float | None = None):
    """``(T_u, C_p, K_v)``: the position's response to a current injected before the
    valve, with the axis's P loop closed, at angular frequencies `w` [rad/s] [m/A]; the
    loop gain [A/m] and velocity constant [1/s]. The actuator sliding (the dig), at
    mid-stroke, its flow gain scaled by `flow_scale`."""
    from ._args import real, real_array, require_rig
    from .linear import transfer_model
    require_rig(rig)
    w = real_array(w, "w", "rad/s")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ParameterError(f"w: angular frequencies must be finite and >= 0 rad/s (got {w.ravel()[:3]}...)")
    flow_scale = real(flow_scale, "flow_scale", "1", 0.0, 100.0, open_lo=True)
    act = rig.actuator(actuator)
    v = 0.2 * act.max_speed if velocity is None else float(velocity)
    tm = transfer_model(rig, actuator, velocity=v)
    s = 1j * np.asarray(w, float)
    val = act.valve
    V = 1.0 / ((s / val.natural_frequency) ** 2 + 2 * val.damping * s / val.natural_frequency + 1.0)
    T = rig.controller.sample_time
    Z = np.exp(-s * T / 2) * np.sinc(np.asarray(w) * T / (2 * np.pi)) if T > 0 else 1.0
    G = flow_scale * tm.c3 / val.rated_current * V * Z / (((tm.c4 * s + tm.c5) * s + 1.0) * s + tm.c0)
    kp = rig.controller.kp_horizontal if actuator == "horizontal" else rig.controller.kp_tilt
    Cp = kp * act.sensor.position_gain * val.amplifier_gain
    Kv = Cp * tm.c3 / val.rated_current * flow_scale
    return G / (1.0 + Cp * G), Cp, Kv


def zero_phase_lowpass(x, cutoff_hz: float, fs: float, order: int = 2):
    """`x` (n, ...) filtered forward and backward by a Butterworth low-pass: no phase,
    |Q|^2 of the filter's magnitude (order 2: |Q| = 1 / (1 + (f/fc)^4))."""
    from scipy import signal

    from ._args import real, real_array, whole
    x = real_array(x, "x", "1")
    if x.ndim == 0 or not np.all(np.isfinite(x)):
        raise ParameterError(f"x must be an array of finite numbers (n, ...), got "
                             f"{'a scalar' if x.ndim == 0 else 'values that are not finite'}")
    fs = real(fs, "fs", "Hz", 0.0, None, open_lo=True)
    cutoff_hz = real(cutoff_hz, "ILC filter cutoff", "Hz")
    order = whole(order, "order", 1, 10)
    if not (0 < cutoff_hz < 0.5 * fs):
        raise ParameterError(f"ILC filter cutoff = {cutoff_hz!r} Hz must lie in (0, {0.5 * fs:g}) Hz")
    sos = signal.butter(order, cutoff_hz, fs=fs, output="sos")
    pad = 3 * (2 * sos.shape[0] + 1)
    if x.shape[0] <= pad:
        raise ParameterError(f"x has {x.shape[0]} samples: the zero-phase filter of order {order} needs more "
                             f"than {pad}")
    return signal.sosfiltfilt(sos, x, axis=0)


@dataclass(frozen=True)
class ILCDesign:
    """An ILC design per axis (index 0 horizontal, 1 tilt): learning gain ``gamma``,
    the loops' ``Cp`` [A/m] and ``Kv`` [1/s], the Q filter's ``cutoff_hz``, the predicted
    convergence ``rho`` (max over frequency of |Q (1 - L T_u)|, < 1: monotone), the rate
    in the learnt band ``rate_in_band`` (|1 - L T_u| at 1 Hz), and ``bound_A`` the most
    learned current it may build per axis [A]."""

    gamma: float
    Cp: tuple
    Kv: tuple
    cutoff_hz: tuple
    rho: tuple
    rate_in_band: tuple
    bound_A: tuple
    sample_time: float

    def as_dict(self) -> dict:
        return {"gamma": self.gamma, "Cp_A_per_m": list(self.Cp), "Kv_per_s": list(self.Kv),
                "cutoff_Hz": list(self.cutoff_hz), "rho": list(self.rho),
                "rate_in_band": list(self.rate_in_band), "bound_A": list(self.bound_A)}


def _response(rig, actuator, w, gamma, cutoff_hz, flow_scale):
    Tu, Cp, Kv = loop_response(rig, actuator, w, flow_scale=flow_scale)
    _, Cp0, Kv0 = loop_response(rig, actuator, w)          # L is designed on the nominal plant
    s = 1j * w
    L = gamma * Cp0 * (1.0 + s / Kv0)
    Q = 1.0 / (1.0 + (w / (2 * np.pi * cutoff_hz)) ** 4)  # second-order Butterworth, both ways
    return Q * np.abs(1.0 - L * Tu), np.abs(1.0 - L * Tu)


#: the share of its valve's rated current the learned current of an axis is bounded to
BOUND_FRACTION = 0.5


def design_ilc(rig, *, gamma: float = 0.7, rho_max: float = 0.95, bound_fraction: float = BOUND_FRACTION,
               max_cutoff_hz: float = 4.0) -> ILCDesign:
    """The ILC of the module docstring designed on `rig`'s linear model. The Q cutoff is
    the highest that converges monotonically, but not above `max_cutoff_hz`: the dig
    cycle's motions have little above a few hertz, and the (1 + s/Kv) term amplifies the
    sensor noise the error carries by omega/Kv, which every cycle would learn anew.
    Raises ParameterError when no Q cutoff (down to 0.2 Hz) gives monotone convergence."""
    from ._args import real, require_rig
    require_rig(rig)
    gamma = real(gamma, "ILC gain gamma", "1")
    if not (0 < gamma < 2):
        raise ParameterError(f"ILC gain gamma = {gamma!r} must be in (0, 2)")
    rho_max = real(rho_max, "rho_max", "1", 0.0, 1.0, open_lo=True)
    bound_fraction = real(bound_fraction, "bound_fraction", "1", 0.0, 1.0, open_lo=True)
    max_cutoff_hz = real(max_cutoff_hz, "max_cutoff_hz", "Hz", 0.2, None)
    T = rig.controller.sample_time or 1e-3
    w = np.geomspace(0.05, np.pi / T, 800)
    cps, kvs, cuts, rhos, rates, bounds = [], [], [], [], [], []
    for a in ("horizontal", "tilt"):
        act = rig.actuator(a)
        _, Cp, Kv = loop_response(rig, a, w)
        chosen = None
        for fc in np.geomspace(min(0.45 / T, max_cutoff_hz), 0.2, 60):       # from the highest down
            worst = max(float(np.max(_response(rig, a, w, gamma, fc, f)[0])) for f in (1.0, 0.7, 1.3))
            if worst <= rho_max:
                chosen = (fc, worst)
                break
        kp_key = f"controller.kp_{a}"
        if Cp <= 0 or Kv <= 0:
            # the learning acts through the position loop (its gain gamma * Cp): none, nothing learns
            raise ParameterError(f"no ILC design for the {a} actuator: its position loop has no gain (Cp = {Cp:.3g} "
                                 f"A/m, from {kp_key} = {getattr(rig.controller, kp_key.split('.')[1]):g}): the "
                                 "learning acts through it; give the loop a gain")
        if chosen is None:
            raise ParameterError(f"no ILC design for the {a} actuator converges monotonically (rho <= "
                                 f"{rho_max:g}) down to a 0.2 Hz filter with its position loop's Cp = {Cp:.3g} A/m "
                                 f"({kp_key} = {getattr(rig.controller, kp_key.split('.')[1]):g}): lower the "
                                 "learning gain (gamma, in the API) or change the loop's gain")
        fc, rho = chosen
        band = float(np.interp(2 * np.pi * 1.0, w, _response(rig, a, w, gamma, fc, 1.0)[1]))
        cps.append(float(Cp))
        kvs.append(float(Kv))
        cuts.append(float(fc))
        rhos.append(float(rho))
        rates.append(band)
        bounds.append(bound_fraction * act.valve.rated_current)
    return ILCDesign(float(gamma), tuple(cps), tuple(kvs), tuple(cuts), tuple(rhos), tuple(rates), tuple(bounds), T)


def ilc_update(design: ILCDesign, u, e, dt: float, taper: float = 0.05):
    """The next cycle's learned current (n, 2) [A] from this cycle's `u` (n, 2) [A] and
    tracking error `e` (n, 2) [m] sampled every `dt` [s] (see the module docstring);
    each axis bounded by ``design.bound_A``.

    The correction is brought to zero at the cycle's start over `taper` [s] (a sin^2
    ramp): the machine waits at the start pose under the position loop alone, so every
    cycle starts from the same state (the premise of iterative learning). Without it a
    learned current at t = 0 moves the pose the loop holds by u(0) / C_p, and the error
    this leaves decays as e0 exp(-K_v t), which is exactly the error the PD-type law
    cannot see (e + de/dt / K_v = 0): it would grow unchecked from cycle to cycle."""
    from ._args import real, real_array
    if not isinstance(design, ILCDesign):
        from .errors import ParameterTypeError
        raise ParameterTypeError(f"design = {design!r:.60} must be an ILCDesign (from design_ilc)")
    u = real_array(u, "u", "A")
    e = real_array(e, "e", "m")
    if u.shape != e.shape or u.ndim != 2 or u.shape[1] != 2:
        raise ParameterError(f"ILC update: u and e must both be (n, 2), got {u.shape} and {e.shape}")
    for name, arr in (("u", u), ("e", e)):
        if not np.all(np.isfinite(arr)):
            raise ParameterError(f"ILC update: {name} holds {int(np.sum(~np.isfinite(arr)))} values that are not "
                                 "finite")
    dt = real(dt, "dt", "s", 0.0, 1.0, open_lo=True)
    taper = real(taper, "ILC taper", "s", 0.0, None)
    fs = 1.0 / dt
    out = np.empty_like(u)
    for k in range(2):
        # the error's derivative from the error filtered at the Q cutoff (no phase)
        ef = zero_phase_lowpass(e[:, k], design.cutoff_hz[k], fs)
        de = np.gradient(ef, dt)
        corr = u[:, k] + design.gamma * design.Cp[k] * (ef + de / design.Kv[k])
        out[:, k] = np.clip(zero_phase_lowpass(corr, design.cutoff_hz[k], fs), -design.bound_A[k],
                            design.bound_A[k])
    if taper < 0 or not np.isfinite(taper):
        raise ParameterError(f"ILC taper = {taper!r} s must be >= 0")
    m = min(int(round(taper / dt)), u.shape[0])
    if m > 0:
        out[:m] *= (np.sin(0.5 * np.pi * np.arange(m) / m) ** 2)[:, None]
    return out
