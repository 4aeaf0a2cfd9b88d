"""Packing of a rig into a flat float64 array for the compiled kernels.

Compiled kernels take arrays and floats, never a Rig. The named index
constants below are the one place that says which slot holds what; they are
compile-time constants of the kernels, not parameters.

General block: ``P[G_*]``. Each actuator has a block of ``NA`` slots starting
at ``OFF_H`` (horizontal) or ``OFF_T`` (tilt), indexed ``P[off + A_*]``.

State vector ``y`` (``S_*``): mechanism coordinates and velocities, spool
positions and velocities, chamber pressures, and four work integrals. In the
``thesis`` formulation the first pressure slot of each actuator holds the load
pressure Pl and the second is unused. A rig with LuGre friction on either
actuator has two more states, the bristle deflections ``S_ZH``, ``S_ZT``; the
kernels size their work arrays by the state they are given, so the default
17-state plant pays nothing for them.
"""

from __future__ import annotations

import numpy as np

from ..kinematics import mechanism_constants
from .mechanics import body

__all__ = ["pack", "pack_body", "NP", "NA", "OFF_H", "OFF_T", "NSTATE", "NSTATE_LUGRE", "NDYN",
           "state_scale", "state_count", "uses_lugre", "FORMULATIONS", "port_coefficient"]

# general block
G_M1, G_M2, G_ZX, G_ZY, G_JB, G_GRAV = 0, 1, 2, 3, 4, 5
G_L, G_L3, G_SALPHA, G_CALPHA, G_D, G_X1MAX, G_X20 = 6, 7, 8, 9, 10, 11, 12
G_PS, G_PR, G_E, G_PCAV, G_PKNEE = 13, 14, 15, 16, 17
# beam and load separately, for a load that changes (m1, Z, J_B above are for the initial load)
G_MB, G_ZBX, G_ZBY, G_JBB, G_LX, G_LY, G_THESIS_J = 18, 19, 20, 21, 22, 23, 24
# soil (G_SOIL_ON = 0: none)
G_SOIL_ON, G_YG, G_SOIL_KG, G_SOIL_KC, G_SOIL_SH, G_SOIL_CV = 25, 26, 27, 28, 29, 30
G_SOIL_S, G_SOIL_V0, G_SOIL_RB, G_SOIL_CAP = 31, 32, 33, 34
NG = 40

# actuator block
A_AREA, A_STROKE, A_V01, A_V02, A_CIP = 0, 1, 2, 3, 4
A_K, A_QN, A_DPLIN = 5, 6, 7
A_WN, A_ZETA = 8, 9
A_FC, A_CV, A_EPS, A_FS, A_VS = 10, 11, 12, 13, 14
A_KSTOP, A_CSTOP = 15, 16
A_LUGRE, A_SIG0, A_SIG1 = 17, 18, 19      # LuGre friction: flag (1 = on), sigma0, sigma1
NA = 20

OFF_H = NG
OFF_T = NG + NA
NP = NG + 2 * NA

# state
S_X1, S_PSI, S_DX1, S_DPSI = 0, 1, 2, 3
S_XVH, S_VVH, S_XVT, S_VVT = 4, 5, 6, 7
S_P1H, S_P2H, S_P1T, S_P2T = 8, 9, 10, 11
S_WHYD, S_WFRIC, S_WSTOP, S_WSUP = 12, 13, 14, 15
S_LOAD = 16    # load mass in the bucket [kg]
NDYN = 12      # states that are dynamics (error-controlled); the rest are integrals
NSTATE = 17    # the state without LuGre friction
# LuGre bristle deflections [m], appended (and error-controlled) only when a rig uses them
S_ZH, S_ZT = 17, 18
NSTATE_LUGRE = 19

#: hydraulic formulations, by name -> kernel code
FORMULATIONS = {"two-chamber": 0, "thesis": 1}


def land_flow(dp, dp0):
    """The regularised signed square root of a metering land, f(dp) = dp / (dp^2 + dp0^2)^(1/4)
    [sqrt(Pa)] (NumPy; the kernels' :func:`digtwin.plant.model.orifice`): the land passes
    K xv f(dp)."""
    return dp / np.sqrt(np.sqrt(dp * dp + dp0 * dp0))


def port_coefficient(valve) -> float:
    """Orifice coefficient K of one land [m^3/s/sqrt(Pa)]: qN at full opening with half
    the rated drop across each of the two lands, qN = K sqrt(dp_rated / 2)."""
    return valve.nominal_flow / np.sqrt(valve.rated_pressure_drop / 2.0)


def pack_body(P: np.ndarray, rig, load_mass: float | None = None) -> None:
    """Write the mass properties of beam + load into ``P`` (in place)."""
    b = body(rig, load_mass)
    P[G_M1] = b.mass
    P[G_M2] = b.sledge_mass
    P[G_ZX] = b.cog_x
    P[G_ZY] = b.cog_y
    P[G_JB] = b.inertia_pivot


def pack(rig, load_mass: float | None = None, soil=None) -> np.ndarray:
    """The rig (and optionally a :class:`~digtwin.plant.soil.Soil`) as a float64 array
    of length ``NP`` (SI)."""
    P = np.zeros(NP)
    pack_body(P, rig, load_mass)
    m = rig.masses
    P[G_MB] = m.beam_mass
    P[G_ZBX] = m.beam_cog_x
    P[G_ZBY] = m.beam_cog_y
    P[G_JBB] = m.beam_inertia + m.beam_mass * (m.beam_cog_x ** 2 + m.beam_cog_y ** 2)
    P[G_LX] = m.load_x
    P[G_LY] = m.load_y
    P[G_THESIS_J] = 1.0 if m.inertia_convention == "thesis" else 0.0
    if soil is not None:
        ng, nc, _ = soil.factors()
        a = soil.rake_angle + soil.tool_friction_angle
        P[G_SOIL_ON] = 1.0
        P[G_YG] = soil.ground
        P[G_SOIL_KG] = soil.width * soil.density * rig.environment.gravity * ng
        P[G_SOIL_KC] = soil.width * soil.cohesion * nc
        P[G_SOIL_SH] = np.sin(a)
        P[G_SOIL_CV] = np.cos(a)
        P[G_SOIL_S] = soil.depth_smoothing
        P[G_SOIL_V0] = soil.velocity_smoothing
        P[G_SOIL_RB] = soil.density * soil.width
        P[G_SOIL_CAP] = soil.capacity
    l, l1, l3, alpha, d, x1max, x20 = mechanism_constants(rig)
    P[G_GRAV] = rig.environment.gravity
    P[G_L] = l
    P[G_L3] = l3
    P[G_SALPHA] = np.sin(alpha)
    P[G_CALPHA] = np.cos(alpha)
    P[G_D] = d
    P[G_X1MAX] = x1max
    P[G_X20] = x20
    s = rig.supply
    P[G_PS] = s.pressure
    P[G_PR] = s.return_pressure
    P[G_E] = s.bulk_modulus
    P[G_PCAV] = s.cavitation_pressure
    P[G_PKNEE] = s.cavitation_knee
    for off, act in ((OFF_H, rig.horizontal), (OFF_T, rig.tilt)):
        c, v, f = act.cylinder, act.valve, act.friction
        P[off + A_AREA] = c.area
        P[off + A_STROKE] = c.stroke
        P[off + A_V01] = c.dead_volume_1
        P[off + A_V02] = c.dead_volume_2
        P[off + A_CIP] = c.leakage
        P[off + A_K] = port_coefficient(v)
        P[off + A_QN] = v.nominal_flow * np.sqrt((s.pressure - s.return_pressure) / v.rated_pressure_drop)
        P[off + A_DPLIN] = v.transition_pressure
        P[off + A_WN] = v.natural_frequency
        P[off + A_ZETA] = v.damping
        P[off + A_FC] = f.coulomb
        P[off + A_CV] = f.viscous
        P[off + A_EPS] = f.smoothing
        P[off + A_FS] = f.stribeck_force
        P[off + A_VS] = f.stribeck_velocity
        P[off + A_LUGRE] = 1.0 if f.law == "lugre" else 0.0
        P[off + A_SIG0] = f.bristle_stiffness
        P[off + A_SIG1] = f.bristle_damping
        P[off + A_KSTOP] = c.end_stop_stiffness
        P[off + A_CSTOP] = c.end_stop_damping
    return P


def uses_lugre(rig) -> bool:
    """Whether either actuator has LuGre friction (and the state its two bristle states)."""
    return rig.horizontal.friction.law == "lugre" or rig.tilt.friction.law == "lugre"


def state_count(rig) -> int:
    """Length of the state vector for this rig: 17, or 19 with LuGre friction."""
    return NSTATE_LUGRE if uses_lugre(rig) else NSTATE


def state_scale(rig) -> np.ndarray:
    """Typical magnitude of each state, for absolute tolerances (atol = rtol * scale)."""
    ps = rig.supply.pressure
    wn_h = rig.horizontal.valve.natural_frequency
    wn_t = rig.tilt.valve.natural_frequency
    scale = [0.1, 0.1, 0.1, 0.1, 1.0, wn_h, 1.0, wn_t, ps, ps, ps, ps, 1e3, 1e3, 1e3, 1e3, 1.0]
    if uses_lugre(rig):       # the steady bristle deflection Fc / sigma0
        scale += [max(a.friction.coulomb, 1e-3) / a.friction.bristle_stiffness for a in (rig.horizontal, rig.tilt)]
    return np.array(scale)
