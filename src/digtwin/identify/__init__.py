"""Identification (seed chapter 4, App. D): closed-loop FRF and transfer-function fit,
bulk modulus, friction and flow gain, with confidence intervals; and virtual
experiments on the model that produce the same data a rig does.

Numerical core: estimators take arrays; files are read and written in digtwin.io
and the CLI.
"""

from .estimators import estimate_breakaway, estimate_flow_gain, estimate_friction
from .experiments import COLUMNS, breakaway_runs, frf_experiment, full_opening_run, velocity_runs
from .frf import FRF, TransferFunctionFit, bulk_modulus, estimate_frf, naive_frf

__all__ = ["estimate_frf", "naive_frf", "TransferFunctionFit", "bulk_modulus", "FRF", "estimate_friction",
           "estimate_flow_gain", "estimate_breakaway", "frf_experiment", "velocity_runs", "full_opening_run",
           "breakaway_runs", "COLUMNS", "identify_frf", "identify_friction", "identify_flow",
           "identify_breakaway", "physical_response"]


class _PhysicalResponse:
    """What the FRF should measure by the physical parameters: (2.26) at the operating
    point, times the valve and the hold, in the fit's units (m per A)."""

    def __init__(self, rig, actuator, pose):
        from ..linear import transfer_model
        self.tm = transfer_model(rig, actuator, *pose)
        self.valve = rig.actuator(actuator).valve
        self.sample_time = rig.controller.sample_time

    def frequency_response(self, w):
        from .frf import _model
        import numpy as np
        tm, v = self.tm, self.valve
        return _model(np.log([tm.c3 / v.rated_current, tm.w0, tm.beta]), np.asarray(w, float),
                      v.natural_frequency, v.damping, self.sample_time)


def physical_response(rig, actuator: str, pose=None):
    """The physical model's FRF at `pose` (default the start pose) in the fitted form:
    ``.frequency_response(w)`` [m/A], to plot against a measured FRF."""
    from ..kinematics import start_pose
    return _PhysicalResponse(rig, actuator, start_pose(rig) if pose is None else pose)


def identify_frf(rig, data: dict, actuator: str, pose=None) -> dict:
    """FRF estimate, fit and bulk modulus from an FRF record (columns t, w, u, y)."""
    from ..kinematics import start_pose
    from ..statics import dynamic_masses
    act = rig.actuator(actuator)
    frf = estimate_frf(data["t"], data["w"], data["u"], data["y"])
    fit = TransferFunctionFit(act.valve.natural_frequency, act.valve.damping, rig.controller.sample_time,
                              act.valve.rated_current).fit(frf)
    xp, xm = start_pose(rig) if pose is None else pose
    k = 0 if actuator == "horizontal" else 1
    M = dynamic_masses(rig, xp, xm)[k]
    x = (xp, xm)[k]
    c = act.cylinder
    E, E_ci, B = bulk_modulus(fit, mass=M, area=c.area, V1=c.dead_volume_1 + c.area * x,
                              V2=c.dead_volume_2 + c.area * (c.stroke - x), leakage=c.leakage)
    return {"frf": frf, "fit": fit, "bulk_modulus_Pa": E, "bulk_modulus_ci_Pa": list(E_ci),
            "friction_slope_N_s_m": B, "dynamic_mass_kg": float(M), "warnings": list(frf.warnings)}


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
    the gravity load of the measured pose from the rig's statics."""
    act = rig.actuator(actuator)
    static = _static_load(rig, data, 0 if actuator == "horizontal" else 1)
    return estimate_friction(data["t"], data["x"], data["v_ref"], data["dp"], area=act.cylinder.area,
                             smoothing=act.friction.smoothing, static_force=static)


def identify_breakaway(rig, data: dict, actuator: str) -> dict:
    """Coulomb friction from a breakaway record (t, x, x_other, i, dp), the gravity load
    of the measured pose from the rig's statics, the dynamic mass at the median pose."""
    import numpy as np
    from ..kinematics import start_pose
    from ..statics import dynamic_masses
    act = rig.actuator(actuator)
    k = 0 if actuator == "horizontal" else 1
    static = _static_load(rig, data, k)
    x, xo = float(np.median(data["x"])), float(np.median(data.get("x_other", [start_pose(rig)[1 - k]])))
    pose = (x, xo) if k == 0 else (xo, x)
    mass = float(dynamic_masses(rig, *pose)[k])
    return estimate_breakaway(data["t"], data["x"], data["i"], data["dp"], area=act.cylinder.area,
                              static_force=static, mass=mass)


def identify_flow(rig, data: dict, actuator: str, window=None) -> dict:
    """The valve's nominal flow from a full-opening record (t, x, dp)."""
    act = rig.actuator(actuator)
    return estimate_flow_gain(data["t"], data["x"], data["dp"], area=act.cylinder.area,
                              supply=rig.supply.pressure, return_pressure=rig.supply.return_pressure,
                              leakage=act.cylinder.leakage, rated_drop=act.valve.rated_pressure_drop,
                              window=window)
