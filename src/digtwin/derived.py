"""Derived figures of a rig, as one dictionary: the start pose, the static forces there,
the masses, the hydraulic natural frequencies, the linearised modes, the speeds and
the workspace (what ``digtwin rig show`` and ``digtwin demo`` print)."""

from __future__ import annotations

from .errors import DigtwinError

__all__ = ["rig_summary"]


def rig_summary(rig) -> dict:
    """Derived figures of a rig: start pose, static forces, masses, speeds, frequencies."""
    from .kinematics import forward, start_pose
    from .plant.mechanics import body
    from .statics import (dynamic_masses, max_speeds, natural_frequency, static_forces,
                          thesis_dynamic_masses)
    from .workspace import workspace
    xp0, xm0 = start_pose(rig)
    x, y = forward(rig, xp0, xm0)
    fh, ft = static_forces(rig, xp0, xm0)
    b = body(rig)
    xpc, xmc = rig.horizontal.cylinder.stroke / 2, rig.tilt.cylinder.stroke / 2
    Mp, Mm = dynamic_masses(rig, xpc, xmc)
    Mp_t, Mm_t = thesis_dynamic_masses(rig)
    vh, vt = max_speeds(rig)
    ws = workspace(rig)
    xmin, xmax, ymin, ymax = ws.bounds()
    return {
        "name": rig.name,
        "start_pose": {"xp_m": xp0, "xm_m": xm0, "x_m": x, "y_m": y},
        "static_forces_at_start_N": {"horizontal": fh, "tilt": ft},
        "centre_of_gravity_m": {"x": b.cog_x, "y": b.cog_y, "mass_kg": b.mass},
        "dynamic_masses_at_mid_stroke_kg": {"horizontal": Mp, "tilt": Mm},
        "thesis_dynamic_masses_kg": {"horizontal": Mp_t, "tilt": Mm_t},
        "natural_frequency_at_mid_stroke_rad_s": {
            "horizontal": natural_frequency(rig, "horizontal", xpc, xmc),
            "tilt": natural_frequency(rig, "tilt", xpc, xmc)},
        "linearised_modes_at_mid_stroke": _modes(rig, xpc, xmc),
        "max_speed_m_s": {"horizontal": vh, "tilt": vt},
        "workspace": {"area_m2": ws.area, "x_range_m": [xmin, xmax], "y_range_m": [ymin, ymax]},
    }


def _modes(rig, xp, xm) -> dict:
    """The coupled linearisation's modes (seals at rest in presliding) per actuator."""
    from .linear import linearise
    try:
        lin = linearise(rig, xp, xm)
        return {a: {"w0_rad_s": lin.mode(a)["w0"], "damping": lin.mode(a)["damping"]} for a in ("horizontal", "tilt")}
    except DigtwinError:
        return {}
