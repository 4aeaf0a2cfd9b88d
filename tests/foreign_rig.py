"""A foreign plant (tests/foreign: an independent simulator) and the digtwin rig file that
describes it, for identification tests on records digtwin did not make."""

import dataclasses

import numpy as np

import digtwin
from digtwin.statics import dynamic_masses, static_forces
from foreign import logger as L

#: units of a logger writing mm, bar, ms and mA
LOGGER_UNITS = {"t": "ms", "y": "mm", "x": "mm", "x_other": "mm", "e": "mm", "u": "mA", "w": "mA",
                "i": "mA", "dp": "bar", "v_ref": "mm/s"}


def matched(actuator: str, law: str = "viscous", **plant_overrides):
    """``(plant, rig, pose)``: the foreign plant of `actuator` at digtwin's start pose (its
    mass the dynamic mass there, its load the static force there, the rig's leakage) and
    a digtwin rig with the same cylinder, valve and friction; without Coulomb friction
    (law "viscous") the rig has none either, so no seals in presliding."""
    base = digtwin.load_rig()
    pose = digtwin.start_pose(base)
    k = 0 if actuator == "horizontal" else 1
    M = float(dynamic_masses(base, *pose)[k])
    F = float(static_forces(base, *pose)[k])
    make = L.horizontal_like if k == 0 else L.tilt_like
    kw = dict(M=M, F_load=F, Cip=base.actuator(actuator).cylinder.leakage)
    kw.update(plant_overrides)
    plant = make(**kw)
    a = actuator
    rig = base.with_overrides({
        f"{a}.cylinder.area": f"{plant.A} m^2", f"{a}.cylinder.stroke": plant.S,
        f"{a}.cylinder.dead_volume_1": f"{plant.V01} m^3", f"{a}.cylinder.dead_volume_2": f"{plant.V02} m^3",
        f"{a}.cylinder.leakage": plant.Cip, f"{a}.valve.nominal_flow": f"{plant.qN} m^3/s",
        f"{a}.valve.transition_pressure": "0.01 bar",     # its orifice is the square root beyond 0.3 bar
        f"{a}.friction.coulomb": 0.0 if law == "viscous" else plant.Fc, f"{a}.friction.viscous": plant.Cv})
    return plant, rig, pose


def other_position(actuator, pose):
    """The other piston's position at `pose` (the x_other a logger would record)."""
    return pose[1] if actuator == "horizontal" else pose[0]


def rel(a, b):
    return float(a / b - 1.0)


def np_rel(a, b):
    return np.asarray(a, float) / b - 1.0


__all__ = ["matched", "other_position", "rel", "LOGGER_UNITS", "L", "dataclasses"]
