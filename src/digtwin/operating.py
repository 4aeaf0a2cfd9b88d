"""The operating point the models start from: a pose held at rest, the chamber
pressures that hold it and the spool openings that feed the leakage under the load
(both the simulation's initial state and the linearisation's operating point), below
both :mod:`digtwin.simulate` and :mod:`digtwin.linear`."""

from __future__ import annotations

import numpy as np

from .errors import ParameterError
from .kinematics import configuration
from .plant.params import (FORMULATIONS, S_LOAD, S_P1H, S_P1T, S_PSI, S_X1, S_XVH, S_XVT, land_flow,
                           port_coefficient, state_count)
from .statics import static_forces

__all__ = ["holding_spools", "holding_openings", "initial_state", "formulation_code"]


def holding_spools(rig, xp, xm, load_mass: float | None = None, forces=None):
    """The spool openings ``(xv_h, xv_t)`` that hold a pose at rest: with leakage a loaded
    cylinder needs its valve open just enough to feed the leak, Cip Pl = K xv f(Delta)
    with p1 + p2 = Ps + Pr and Delta = (Ps - Pr - |Pl|) / 2 across each metering land
    (0 without leakage or load). Its flow-pressure coefficient there damps the actuator.
    `forces`: the static forces at the pose, when the caller has them."""
    if forces is None:
        fh, ft = static_forces(rig, xp, xm, load_mass)
    else:
        from ._args import real_array
        f = real_array(forces, "forces", "N")
        if f.shape != (2,):
            raise ParameterError(f"forces = {forces!r:.60} must be the two static piston forces [N]")
        fh, ft = (float(v) for v in f)
    ps, pr = rig.supply.pressure, rig.supply.return_pressure
    out = []
    for F, act in ((fh, rig.horizontal), (ft, rig.tilt)):
        pl = F / act.cylinder.area
        leak = act.cylinder.leakage * pl
        if leak == 0.0:
            out.append(0.0)
            continue
        drop = max(0.5 * (ps - pr - abs(pl)), 1.0)
        xv = leak / (port_coefficient(act.valve) * land_flow(drop, act.valve.transition_pressure))
        out.append(float(np.clip(xv, -1.0, 1.0)))
    return tuple(out)


def holding_openings(rig, xp: float, xm: float, formulation: str = "two-chamber",
                     load_mass: float | None = None, forces=None):
    """The spool openings ``(xv_h, xv_t)`` that hold (xp, xm) at rest: a loaded cylinder
    that leaks needs its valve open just enough to feed the leak (0 without either); in
    the two-chamber model :func:`digtwin.linear.holding_spools`, in the seed's (2.10)
    qN xv sqrt(1 - Pl/(Ps - Pr)) = Cip Pl (qN at the drop Ps - Pr)."""
    form = formulation_code(formulation)
    if forces is None:
        forces = static_forces(rig, xp, xm, load_mass)
    if form == 0:
        return holding_spools(rig, xp, xm, load_mass, forces)
    out = []
    ps = rig.supply.pressure
    for f, act in zip(forces, (rig.horizontal, rig.tilt)):
        pl = f / act.cylinder.area
        qn = act.valve.nominal_flow * np.sqrt((ps - rig.supply.return_pressure) / act.valve.rated_pressure_drop)
        xv = act.cylinder.leakage * pl / (qn * np.sqrt(max(1.0 - abs(pl) / (ps - rig.supply.return_pressure), 1e-6)))
        out.append(float(np.clip(xv, -1.0, 1.0)))
    return tuple(out)


def initial_state(rig, xp: float, xm: float, formulation: str = "two-chamber",
                  load_mass: float | None = None, spools=None) -> np.ndarray:
    """A consistent initial state: at rest at (xp, xm), chamber pressures that hold the
    pose statically, symmetric about (Ps + Pr)/2, the spools open just enough to feed
    the leakage under that load (:func:`holding_openings`; or `spools`), and, with LuGre
    friction, relaxed bristles: the pressures alone hold the pose."""
    form = formulation_code(formulation)
    x1, psi = configuration(rig, xp, xm)
    fh, ft = static_forces(rig, xp, xm, load_mass)
    y = np.zeros(state_count(rig))
    xv = holding_openings(rig, xp, xm, formulation, load_mass, (fh, ft)) if spools is None else spools
    y[S_XVH], y[S_XVT] = xv
    y[S_X1] = x1
    y[S_PSI] = psi
    y[S_LOAD] = rig.masses.load_mass if load_mass is None else float(load_mass)
    mid = 0.5 * (rig.supply.pressure + rig.supply.return_pressure)
    span = rig.supply.pressure - rig.supply.return_pressure
    for f, act, i1 in ((fh, rig.horizontal, S_P1H), (ft, rig.tilt, S_P1T)):
        # a load the supply cannot hold starts from the most it can: one chamber at the
        # supply, the other at the return (see holding_check); it sinks from there
        dp = float(np.clip(f / act.cylinder.area, -span, span))
        if form == 0:
            y[i1] = mid + 0.5 * dp
            y[i1 + 1] = mid - 0.5 * dp
        else:
            y[i1] = dp
    return y


def formulation_code(name: str) -> int:
    try:
        return FORMULATIONS[name]
    except KeyError:
        raise ParameterError(f"formulation = {name!r} is not known: choose one of "
                             + ", ".join(repr(k) for k in FORMULATIONS)) from None


