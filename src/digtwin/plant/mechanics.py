r"""Rigid-body mechanics of the beam and sledge: the 2-DOF Lagrangian model (3.10)-(3.22).

Generalised coordinates q = (x1, psi): x1 the horizontal distance A..B, psi the
beam centre line's angle from vertical (the seed uses theta = psi - gamma; psi
does not move when the load, and with it gamma, changes). With the centre of
gravity Z = (Zx, Zy) of beam + load in the beam frame, m1 its mass, m2 the
sledge and J_B the rotational inertia of beam + load about B,

.. math::
    M(q) \ddot q + h(q, \dot q) + G(q) = J_{pq}(q)^T F

    M = \begin{bmatrix} m_1 + m_2 & -m_1 c \\ -m_1 c & J_B \end{bmatrix},\quad
    c = Z_x \cos\psi + Z_y \sin\psi = l_{m1}\cos\theta

    h = \begin{bmatrix} m_1 (Z_x \sin\psi - Z_y \cos\psi)\,\dot\psi^2 \\ 0 \end{bmatrix},\quad
    G = \partial V / \partial q = \begin{bmatrix} 0 \\ m_1 g (Z_y\cos\psi - Z_x \sin\psi) \end{bmatrix}

which is (3.22) with l_m1 sin(theta) = Zx sin(psi) - Zy cos(psi). F = (F_p, F_m) are
the piston forces (positive extending) and J_pq = d(xp, xm)/dq, so that
F . d(xp, xm)/dt = (J^T F) . dq/dt: mechanical power equals hydraulic power.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Body", "body", "mass_matrix", "bias", "gravity_force", "potential_energy",
           "kinetic_energy"]


@dataclass(frozen=True)
class Body:
    """Mass properties of beam + load (SI, beam frame): ``mass`` m1, centre of gravity
    ``cog_x, cog_y`` from B, ``lm1 = |Z|``, ``gamma = atan(Zy/Zx)``, ``inertia_pivot``
    J_B about B, and ``sledge_mass`` m2."""

    mass: float
    cog_x: float
    cog_y: float
    lm1: float
    gamma: float
    inertia_pivot: float
    sledge_mass: float


def body(rig, load_mass: float | None = None) -> Body:
    """Mass properties of beam + load (3.1), with an optional load mass [kg] in place of
    the rig's ``masses.load_mass`` (the load moves the centre of gravity, seed 3.3)."""
    from .._args import load_mass as _load_mass
    m = rig.masses
    mL = _load_mass(rig, load_mass)
    m1 = m.beam_mass + mL
    zx = (m.beam_mass * m.beam_cog_x + mL * m.load_x) / m1
    zy = (m.beam_mass * m.beam_cog_y + mL * m.load_y) / m1
    lm1 = float(np.hypot(zx, zy))
    if m.inertia_convention == "thesis":
        # App. A: Jm1 = m1 lm1^2, added to the point-mass term of (3.13)
        JB = 2.0 * m1 * lm1 * lm1
    else:
        JB = (m.beam_inertia + m.beam_mass * (m.beam_cog_x ** 2 + m.beam_cog_y ** 2)
              + mL * (m.load_x ** 2 + m.load_y ** 2))
    return Body(m1, zx, zy, lm1, float(np.arctan2(zy, zx)), JB, m.sledge_mass)


def mass_matrix(b: Body, psi):
    """M(q), shape (..., 2, 2); depends on psi only."""
    psi = np.asarray(psi, float)
    c = b.cog_x * np.cos(psi) + b.cog_y * np.sin(psi)
    M = np.empty(psi.shape + (2, 2))
    M[..., 0, 0] = b.mass + b.sledge_mass
    M[..., 0, 1] = M[..., 1, 0] = -b.mass * c
    M[..., 1, 1] = b.inertia_pivot
    return M


def bias(b: Body, psi, dpsi):
    """Velocity terms h(q, dq/dt), shape (..., 2)."""
    psi = np.asarray(psi, float)
    dpsi = np.asarray(dpsi, float)
    h = np.zeros(np.broadcast(psi, dpsi).shape + (2,))
    h[..., 0] = b.mass * (b.cog_x * np.sin(psi) - b.cog_y * np.cos(psi)) * dpsi * dpsi
    return h


def gravity_force(b: Body, psi, g: float):
    """G(q) = dV/dq, shape (..., 2)."""
    psi = np.asarray(psi, float)
    G = np.zeros(psi.shape + (2,))
    G[..., 1] = b.mass * g * (b.cog_y * np.cos(psi) - b.cog_x * np.sin(psi))
    return G


def potential_energy(b: Body, psi, g: float):
    """V(q) = m1 g y_cog [J], zero with the centre of gravity on the guide line."""
    psi = np.asarray(psi, float)
    return b.mass * g * (b.cog_x * np.cos(psi) + b.cog_y * np.sin(psi))


def kinetic_energy(b: Body, psi, dx1, dpsi):
    """T = 1/2 dq^T M dq [J]."""
    M = mass_matrix(b, psi)
    dq = np.stack(np.broadcast_arrays(np.asarray(dx1, float), np.asarray(dpsi, float)), axis=-1)
    return 0.5 * np.einsum("...i,...ij,...j->...", dq, M, dq)
