r"""Feedback designed on the linear model: the position loop with load-pressure feedback,
its stability margins, and gains chosen for the stiffest loop that keeps them.
Numerical core.

Per axis, sliding (the dig), at mid-stroke: the plant from the valve current to the
position G_x = V (x/xv) / i_rated and to the load pressure G_p = V (Pl/xv) / i_rated
(:mod:`digtwin.linear`, the servovalve V and the zero-order hold included). The law
u = Cp (r - x) - Kpl Pl makes the loop

.. math:: L(s) = \frac{C_p G_x(s)}{1 + K_{pl} G_p(s)}

Pressure feedback damps the hydraulic resonance (it acts like a leak across the
piston), so a larger Cp fits under the same margins; it also softens the loop at low
frequency. :func:`design_feedback` searches (Cp, Kpl) for the largest velocity constant
K_v = lim s L(s) with a gain margin >= 6 dB and a phase margin >= 45 deg.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError

__all__ = ["plant_responses", "loop_margins", "design_feedback", "FeedbackDesign"]


def plant_responses(rig, actuator: str, w):
    """``(G_x, G_p)`` at `w` [rad/s]: position [m/A] and load pressure [Pa/A] per valve
    current, sliding at a fifth of the no-load speed, mid-stroke."""
    from .linear import transfer_model
    act = rig.actuator(actuator)
    tm = transfer_model(rig, actuator, velocity=0.2 * act.max_speed)
    s = 1j * np.asarray(w, float)
    v = act.valve
    V = 1.0 / ((s / v.natural_frequency) ** 2 + 2 * v.damping * s / v.natural_frequency + 1.0)
    T = rig.controller.sample_time
    Z = np.exp(-s * T / 2) * np.sinc(np.asarray(w) * T / (2 * np.pi)) if T > 0 else 1.0
    den = ((tm.c4 * s + tm.c5) * s + 1.0) * s + tm.c0
    Gx = tm.c3 / v.rated_current * V * Z / den
    Gp = tm.c3 / v.rated_current * V * Z * (tm.M * s * s + tm.B * s + tm.K) / (tm.area * den)
    return Gx, Gp


def loop_margins(rig, actuator: str, cp: float, kpl: float = 0.0) -> dict:
    """Gain margin [dB], phase margin [deg], crossover [rad/s] and velocity constant
    [1/s] of the loop with position gain `cp` [A/m] and pressure gain `kpl` [A/Pa]."""
    w = np.geomspace(0.01, np.pi / max(rig.controller.sample_time, 1e-4), 4000)
    Gx, Gp = plant_responses(rig, actuator, w)
    L = cp * Gx / (1.0 + kpl * Gp)
    mag, ph = np.abs(L), np.unwrap(np.angle(L))
    ic = np.flatnonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))
    pm = float(180.0 + np.degrees(ph[ic[0]])) if ic.size else 180.0
    wc = float(w[ic[0]]) if ic.size else 0.0
    i180 = np.flatnonzero((ph[:-1] > -np.pi) & (ph[1:] <= -np.pi))
    gm = float(-20 * np.log10(mag[i180[0]])) if i180.size else np.inf
    kv = float(mag[0] * w[0])
    return {"gain_margin_dB": gm, "phase_margin_deg": pm, "crossover_rad_s": wc, "Kv_per_s": kv}


@dataclass(frozen=True)
class FeedbackDesign:
    """Per axis (0 horizontal, 1 tilt): position gain ``cp`` [A/m], pressure gain
    ``kpl`` [A/Pa], their ``margins`` (dicts), and the seed's P loop's for comparison."""

    cp: tuple
    kpl: tuple
    margins: tuple
    p_margins: tuple

    def as_dict(self) -> dict:
        return {"cp_A_per_m": list(self.cp), "kpl_A_per_Pa": list(self.kpl), "margins": list(self.margins),
                "p_controller_margins": list(self.p_margins)}


def design_feedback(rig, *, gm_db: float = 6.0, pm_deg: float = 45.0) -> FeedbackDesign:
    """Gains (Cp, Kpl) per axis for the largest K_v with both margins met (module docstring)."""
    cps, kpls, ms, pms = [], [], [], []
    for a in ("horizontal", "tilt"):
        act = rig.actuator(a)
        kp = rig.controller.kp_horizontal if a == "horizontal" else rig.controller.kp_tilt
        cp0 = kp * act.sensor.position_gain * act.valve.amplifier_gain
        pms.append(loop_margins(rig, a, cp0))
        best = None
        # the search spans what a valve can take whatever the seed's P gain (a small
        # controller.kp_* had capped it: kp = 0 gave no position feedback at all): up to its
        # rated current for a micrometre of error
        top = max(200 * cp0, act.valve.rated_current / 1e-6)
        for kpl in np.concatenate([[0.0], np.geomspace(1e-11, 1e-7, 25)]):
            lo, hi = 0.0, top
            for _ in range(45):                      # bisection on Cp: margins fall as it grows (to 1e-9 A/m)
                mid = 0.5 * (lo + hi)
                m = loop_margins(rig, a, mid, kpl)
                if m["gain_margin_dB"] >= gm_db and m["phase_margin_deg"] >= pm_deg:
                    lo = mid
                else:
                    hi = mid
            if lo <= 0:
                continue
            m = loop_margins(rig, a, lo, kpl)
            if best is None or m["Kv_per_s"] > best[2]["Kv_per_s"]:
                best = (lo, float(kpl), m)
        if best is None:
            raise ParameterError(f"no feedback for the {a} actuator meets {gm_db:g} dB and {pm_deg:g} deg")
        cps.append(best[0])
        kpls.append(best[1])
        ms.append(best[2])
    return FeedbackDesign(tuple(cps), tuple(kpls), tuple(ms), tuple(pms))
