"""Statics and masses: centre of gravity, static actuator forces, dynamic masses,
hydraulic natural frequencies and no-load speeds (seed 2.3.2, 3.3-3.5).

Static forces come from virtual work, so they hold at every pose (the seed's
(3.6) is its special case): with V(q) the potential energy and
J = d(xp, xm)/d(x1, psi), equilibrium is J^T F = dV/dq, so F = J^{-T} dV/dq.
"""

from __future__ import annotations

import numpy as np

from .kinematics import _out, configuration, joint_jacobian, mechanism_constants
from .plant.mechanics import body, gravity_force, mass_matrix

__all__ = ["centre_of_gravity", "static_forces", "piston_mass_matrix", "dynamic_masses",
           "thesis_dynamic_masses", "hydraulic_stiffness", "natural_frequency",
           "thesis_natural_frequency", "max_speeds", "holding_pressure", "holding_force",
           "holding_check"]


def centre_of_gravity(rig, load_mass: float | None = None):
    """Centre of gravity of beam + load from B in the beam frame, ``(Zx, Zy)`` [m] (3.1)."""
    b = body(rig, load_mass)
    return b.cog_x, b.cog_y


def static_forces(rig, xp, xm, load_mass: float | None = None):
    """Piston forces that hold the pose statically, ``(f_horizontal, f_tilt)`` [N].

    Positive = extending the piston. Gravity only; friction is not counted.
    Raises UnreachableError outside the strokes.
    """
    x1, psi = configuration(rig, xp, xm)
    G = gravity_force(body(rig, load_mass), psi, rig.environment.gravity)
    J = joint_jacobian(rig, x1, psi)
    F = np.linalg.solve(np.swapaxes(J, -1, -2), G[..., None])[..., 0] + 0.0     # -0.0 (no gravity on x1) is 0
    return _out(F[..., 0], F[..., 1])


def piston_mass_matrix(rig, xp, xm, load_mass: float | None = None):
    """The mass matrix in piston coordinates, J^{-T} M J^{-1}, shape (..., 2, 2) [kg]."""
    x1, psi = configuration(rig, xp, xm)
    M = mass_matrix(body(rig, load_mass), psi)
    Ji = np.linalg.inv(joint_jacobian(rig, x1, psi))
    return np.swapaxes(Ji, -1, -2) @ M @ Ji


def dynamic_masses(rig, xp, xm, load_mass: float | None = None):
    """Equivalent dynamic masses ``(Mp, Mm)`` [kg] seen by each actuator with the other
    held still: the diagonal of :func:`piston_mass_matrix` (the kinetic energy of a
    motion of one piston alone is 1/2 M_ii v^2). The seed's (3.3), (3.5)."""
    Mq = piston_mass_matrix(rig, xp, xm, load_mass)
    return _out(Mq[..., 0, 0], Mq[..., 1, 1])


def thesis_dynamic_masses(rig, load_mass: float | None = None):
    """The seed's dynamic masses as App. A computes them, ``(Mp, Mm)`` [kg].

    Mm = Jm1 / l3^2 with Jm1 = m1 lm1^2 (3.5, App. A). App. A's Mp = 185.4 kg is a bare
    number; it equals Mm + m2 (the tilt's rotational mass plus the sledge) within
    0.3 %, which is how this function reproduces it. The physically derived masses
    are :func:`dynamic_masses`.
    """
    b = body(rig, load_mass)
    l3 = mechanism_constants(rig)[2]
    Mm = b.mass * b.lm1 ** 2 / l3 ** 2
    return Mm + b.sledge_mass, Mm


def _chambers(rig, actuator: str, x):
    cyl = rig.actuator(actuator).cylinder
    V1 = cyl.dead_volume_1 + cyl.area * x
    V2 = cyl.dead_volume_2 + cyl.area * (cyl.stroke - x)
    return cyl, V1, V2


def hydraulic_stiffness(rig, actuator: str, x):
    """Oil spring stiffness of a cylinder at piston position x, E A^2 (1/V1 + 1/V2) [N/m]
    (4.5 with the dead volumes)."""
    cyl, V1, V2 = _chambers(rig, actuator, np.asarray(x, float))
    if not (np.all(V1 > 0) and np.all(V2 > 0)):
        from .errors import ParameterError
        raise ParameterError(f"the {actuator} cylinder holds no oil in a chamber at x = {np.min(x) * 1e3:.1f} mm "
                             f"({actuator}.cylinder.dead_volume_1/2 = {cyl.dead_volume_1 * 1e3:g} / "
                             f"{cyl.dead_volume_2 * 1e3:g} l): its oil spring is infinitely stiff there")
    return _out(rig.supply.bulk_modulus * cyl.area ** 2 * (1.0 / V1 + 1.0 / V2))


def natural_frequency(rig, actuator: str, xp, xm, load_mass: float | None = None):
    """Hydraulic natural frequency w0 = sqrt(C / M) [rad/s] of one actuator at a pose,
    with the chamber volumes (dead volumes included) and the dynamic mass there."""
    Mp, Mm = dynamic_masses(rig, xp, xm, load_mass)
    if actuator == "horizontal":
        return _out(np.sqrt(hydraulic_stiffness(rig, actuator, xp) / Mp))
    rig.actuator(actuator)
    return _out(np.sqrt(hydraulic_stiffness(rig, actuator, xm) / Mm))


def thesis_natural_frequency(rig, actuator: str, mass: float):
    """The seed's minimum natural frequency (2.30), sqrt(4 E A^2 / (M Vt)) with
    Vt = A S (App. A, no dead volumes) at mid-stroke [rad/s]."""
    cyl = rig.actuator(actuator).cylinder
    return float(np.sqrt(4.0 * rig.supply.bulk_modulus * cyl.area ** 2 / (mass * cyl.area * cyl.stroke)))


def supply_speed_factor(rig, actuator: str) -> float:
    """How the valve's no-load flow at this supply compares with qN: the root of the
    supply's drop (Ps - Pr) over the drop qN is rated at (2.8); 1 for the seed's rig."""
    act = rig.actuator(actuator)
    return float(np.sqrt(max(rig.supply.pressure - rig.supply.return_pressure, 0.0) / act.valve.rated_pressure_drop))


def max_speeds(rig):
    """No-load piston speeds at full valve opening at this supply, qN / A scaled by
    :func:`supply_speed_factor`, ``(horizontal, tilt)`` [m/s]."""
    from ._args import require_rig
    require_rig(rig)
    return tuple(rig.actuator(a).max_speed * supply_speed_factor(rig, a) for a in ("horizontal", "tilt"))


def holding_pressure(rig, actuator: str) -> float:
    """The largest load pressure |Pl| = |p1 - p2| an actuator holds at rest [Pa]: without
    leakage Ps - Pr (one chamber at the supply, the other at the return's); with it, the
    valve fully open must also feed the leak across the piston, Cip Pl = K f((Ps - Pr - Pl) / 2)
    (the holding openings of :func:`digtwin.operating.holding_spools` at xv = 1), which
    it does only up to a lower Pl: beyond it the piston sinks, its leak more than the open
    land passes (the seed's tilt, Cip = 3.32e-11 m^3/(s Pa), from 70 bar down to 50.4 bar)."""
    from ._args import require_rig
    from .plant.params import land_flow, port_coefficient
    require_rig(rig)
    act = rig.actuator(actuator)
    span = rig.supply.pressure - rig.supply.return_pressure
    cl = act.cylinder.leakage
    if cl <= 0.0 or span <= 0.0:
        return float(max(span, 0.0))
    k, dp0 = port_coefficient(act.valve), act.valve.transition_pressure

    def excess(pl):                 # the leak less what the open land passes at that Pl
        return cl * pl - k * land_flow(max(0.5 * (span - pl), 1.0), dp0)
    if excess(span) <= 0.0:
        return float(span)
    from scipy.optimize import brentq
    return float(brentq(excess, 0.0, span, xtol=1e-6 * span, rtol=1e-12))


def holding_force(rig, actuator: str) -> float:
    """The largest static force an actuator holds at rest, A |Pl|max [N]
    (:func:`holding_pressure`: A (Ps - Pr) for a cylinder that does not leak; a symmetric
    cylinder, so the same either way)."""
    p = holding_pressure(rig, actuator)
    return float(rig.actuator(actuator).cylinder.area * p)


def holding_check(rig, xp, xm, load_mass: float | None = None, labels=None, poses: str = "poses") -> list[str]:
    """Where the supply cannot hold the load: one line per actuator, at the first pose
    (of the arrays `xp`, `xm`) whose static force exceeds :func:`holding_force`, naming
    the pose (``labels[i]``, default its piston positions), the force needed and the
    force available. Empty when every pose can be held. `labels`: a list, or a function
    of the pose's index (built only for the pose reported); `poses`: what the poses are,
    in the count of those that cannot be held ("(3 of 9 poses)")."""
    xp = np.atleast_1d(np.asarray(xp, float))
    xm = np.atleast_1d(np.asarray(xm, float))
    fh, ft = (np.atleast_1d(f) for f in static_forces(rig, xp, xm, load_mass))
    out = []
    sup = rig.supply          # the pressure the force is held by: the supply's less the return's
    span = sup.pressure - sup.return_pressure
    drop = f"{(sup.pressure - sup.return_pressure) / 1e5:.3g} bar"
    less = "" if sup.return_pressure == 0 else (f": the {sup.pressure / 1e5:.3g} bar supply less the "
                                                f"{sup.return_pressure / 1e5:.3g} bar return")
    for name, f in (("horizontal", fh), ("tilt", ft)):
        cap = holding_force(rig, name)
        area = rig.actuator(name).cylinder.area
        over = np.flatnonzero(np.abs(f) > cap)
        if over.size == 0:
            continue
        i = int(over[np.argmax(np.abs(f[over]))]) if labels is None else int(over[0])
        if labels is None:
            where = f"xp = {xp[i] * 1e3:.1f} mm, xm = {xm[i] * 1e3:.1f} mm"
        else:
            where = labels(i) if callable(labels) else labels[i]
        more = f" ({over.size} of {f.size} {poses})" if f.size > 1 else ""
        if cap < area * span * (1.0 - 1e-9):          # the leak takes part of what the supply gives
            leak = rig.actuator(name).cylinder.leakage * 6e4 * 1e5
            of = f"{drop}" + (f" ({less[2:]})" if less else " supply")
            how = (f"{cap / area / 1e5:.3g} bar over {area * 1e4:.2f} cm^2 of the {of}: beyond it the piston's "
                   f"leak, {leak:.3g} l/min/bar, is more than the fully open valve feeds)")
        else:
            how = f"{drop} over {area * 1e4:.2f} cm^2{less})"
        out.append(f"the supply cannot hold the load: at {where} the {name} cylinder needs {abs(f[i]):.0f} N, "
                   f"the supply gives at most {cap:.0f} N ({how}{more}; the load will sink")
    return out
