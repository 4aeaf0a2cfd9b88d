"""Position controllers of the pistons, compiled for the closed-loop kernel.

The contract of a controller (``Controller`` subclasses):

1. ``code`` selects its compiled law in :func:`control_law` (one integer per law);
2. ``parameters(rig)`` returns the float64 array that law reads (SI);
3. ``sample_time(rig)``: seconds between samples with zero-order hold, 0 for continuous;
   by default the rig's ``controller.sample_time`` (1 kHz, the dSPACE board);
4. the law sees the time, the measured piston positions and velocities, the four
   chamber pressures and the reference row (xp, xm, vp, vm, ap, am), and returns the
   two valve currents [A]; the kernel limits them to the rated current and
   normalises them to the spool command [-1, 1] (the seed's scaling chain).

The seed's P controller (3.2, App. C.1.1): e [m] -> V (sensor gain) -> P gain [V/V]
-> A (amplifier gain) -> normalised by the rated current.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .errors import ParameterError

__all__ = ["Controller", "PController", "CONTROLLERS", "make_controller", "control_law"]

# parameter slots shared by the laws (per axis k = 0 horizontal, 1 tilt)
C_KP = 0          # P gain [V/V]           slots 0, 1
C_SENSOR = 2      # sensor gain [V/m]      slots 2, 3
C_AMP = 4         # amplifier gain [A/V]   slots 4, 5
C_IRATED = 6      # rated current [A]      slots 6, 7
NC = 32


class Controller:
    """Base class of the controllers; see the module docstring for the contract."""

    name = "base"
    code = -1

    def __init__(self, sample_time: float | None = None):
        if sample_time is not None and not (np.isfinite(sample_time) and sample_time >= 0):
            raise ParameterError(f"controller sample_time = {sample_time!r} s must be >= 0 (0 = continuous)")
        self._sample_time = sample_time

    def sample_time(self, rig) -> float:
        """Seconds between samples (0 = continuous)."""
        return rig.controller.sample_time if self._sample_time is None else float(self._sample_time)

    def parameters(self, rig) -> np.ndarray:
        """The float64 parameter array of the compiled law."""
        C = np.zeros(NC)
        for k, act in enumerate((rig.horizontal, rig.tilt)):
            C[C_SENSOR + k] = act.sensor.position_gain
            C[C_AMP + k] = act.valve.amplifier_gain
            C[C_IRATED + k] = act.valve.rated_current
        return C

    def describe(self, rig) -> dict:
        """Name and gains, for reports."""
        return {"name": self.name, "sample_time_s": self.sample_time(rig)}


class PController(Controller):
    """The seed's proportional position controller per axis.

    Parameters
    ----------
    kp_horizontal, kp_tilt : float, optional
        P gains [V/V]; default the rig's ``controller.kp_*``.
    sample_time : float, optional
        [s]; default the rig's ``controller.sample_time``; 0 = continuous.
    """

    name = "p"
    code = 0

    def __init__(self, kp_horizontal: float | None = None, kp_tilt: float | None = None,
                 sample_time: float | None = None):
        super().__init__(sample_time)
        for n, v in (("kp_horizontal", kp_horizontal), ("kp_tilt", kp_tilt)):
            if v is not None and not (np.isfinite(v) and v >= 0):
                raise ParameterError(f"controller {n} = {v!r} V/V must be a finite number >= 0")
        self.kp = (kp_horizontal, kp_tilt)

    def gains(self, rig):
        """The P gains in use [V/V]."""
        return (rig.controller.kp_horizontal if self.kp[0] is None else float(self.kp[0]),
                rig.controller.kp_tilt if self.kp[1] is None else float(self.kp[1]))

    def parameters(self, rig):
        C = super().parameters(rig)
        C[C_KP], C[C_KP + 1] = self.gains(rig)
        return C

    def describe(self, rig):
        d = super().describe(rig)
        d["kp_V_per_V"] = list(self.gains(rig))
        return d


#: controllers by name
CONTROLLERS = {"p": PController}


def make_controller(name: str, **kwargs) -> Controller:
    """A controller by name (see ``CONTROLLERS``)."""
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ParameterError(f"controller = {name!r} is not known: choose one of "
                             + ", ".join(repr(k) for k in CONTROLLERS)) from None
    return cls(**kwargs)


@njit(cache=True, inline="always")
def control_law(code, C, t, xp, xm, vp, vm, p1h, p2h, p1t, p2t, ref, out):
    """Valve currents [A] into ``out[0:2]`` for law `code` (see CONTROLLERS)."""
    ex = ref[0] - xp
    em = ref[1] - xm
    if code == 0:
        out[0] = C[C_AMP] * C[C_KP] * C[C_SENSOR] * ex
        out[1] = C[C_AMP + 1] * C[C_KP + 1] * C[C_SENSOR + 1] * em
    else:
        out[0] = 0.0
        out[1] = 0.0
