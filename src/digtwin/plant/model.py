r"""The nonlinear plant: servovalves, valve flow, chambers, friction, end stops and the
2-DOF mechanics, as pure scalar functions compiled with numba.

Every function here is a pure function of (state, input, parameters) in SI
units; ``P`` is the array of :mod:`digtwin.plant.params`. Run with
``NUMBA_DISABLE_JIT=1`` they are plain Python: the tests compare the two.

Servovalve (2.2), (2.7): spool position xv normalised to [-1, 1], driven by the
normalised current command u,

.. math:: \ddot x_v = \omega_n^2 (u - x_v) - 2 \zeta \omega_n \dot x_v

and the opening that meters flow is xv limited to [-1, 1].

Valve flow, two-chamber formulation: a critical-centre four-way valve, each
land an orifice q = K x f(dp), f the signed square root, made linear below
the transition pressure dp0 so that its derivative stays finite:

.. math:: f(\Delta p) = \Delta p / (\Delta p^2 + \Delta p_0^2)^{1/4}

For xv >= 0 supply feeds chamber 1 and chamber 2 drains; for xv < 0 the other
way. K = qN / sqrt(dp_rated / 2). With p1 + p2 = Ps and Pr = 0 the load flow
(q1 - q2)/2 is the seed's (2.10), qN xv sqrt(1 - sign(xv) Pl/Ps) (Ps - Pr for Ps with a return).

Chambers (2.12)-(2.13), (2.17): V1 = V01 + A x, V2 = V02 + A (S - x),

.. math:: \dot p_1 = \frac{E}{V_1}(q_1 - A \dot x - C_{ip}(p_1 - p_2)),\quad
          \dot p_2 = \frac{E}{V_2}(q_2 + A \dot x + C_{ip}(p_1 - p_2))

Cavitation: a chamber cannot be expanded below ``cavitation_pressure``; a
falling pressure's rate is multiplied by 1 - exp(-(p - p_cav)/p_knee), so it
approaches p_cav without crossing it; a rising pressure is not choked.

Thesis formulation (2.10), (2.19): one load pressure per actuator,

.. math:: \dot P_l = \frac{4E}{V_t}(q_l - C_{ip} P_l - A \dot x),\quad
          q_l = q_N x_v \sqrt{1 - \mathrm{sgn}(x_v) P_l / P_s}

with Vt = V01 + V02 + A S (2.18) and the sign smoothed as in (C.1).

Friction (4.7), (C.1): Ff = Cv v + Fc (2/pi) atan(eps v) + Fs exp(-(v/vs)^2) (2/pi) atan(eps v).
Or LuGre (Canudas de Wit et al. 1995), a bristle deflection z per actuator:

.. math:: F_f = \sigma_0 z + \sigma_1 \dot z + C_v v,\quad
          \dot z = v - \sigma_0 |v| z / g(v),\quad g(v) = F_c + F_s e^{-(v/v_s)^2}

whose steady sliding force g(v) sgn(v) + Cv v is the law above with eps -> infinity;
below g the piston sticks (presliding deflection only), so it breaks away.

End stops: Hunt-Crossley contact beyond 0 and S, F = k d (1 + c dd/dt), never pulling.

Mechanics: see :mod:`digtwin.plant.mechanics`.
"""

from __future__ import annotations

import math

from numba import njit

from .._jit import variant
from .params import (G_JBB, G_LX, G_LY, G_MB, G_SOIL_CAP, G_SOIL_CV, G_SOIL_KC, G_SOIL_KG,
                     G_SOIL_ON, G_SOIL_RB, G_SOIL_S, G_SOIL_SH, G_SOIL_V0, G_THESIS_J, G_YG,
                     G_ZBX, G_ZBY, S_LOAD, A_AREA, A_CIP, A_CSTOP, A_CV, A_DPLIN, A_EPS, A_FC, A_FS, A_K, A_KSTOP,
                     A_QN, A_STROKE, A_LUGRE, A_SIG0, A_SIG1, A_V01, A_V02, A_VS, A_WN, A_ZETA, G_CALPHA, G_D, G_E,
                     G_GRAV, G_JB, G_L, G_L3, G_M1, G_M2, G_PCAV, G_PKNEE, G_PR, G_PS,
                     G_SALPHA, G_X1MAX, G_X20, G_ZX, G_ZY, OFF_H, OFF_T, S_DPSI, S_DX1, S_P1H,
                     S_P1T, S_PSI, S_VVH, S_VVT, S_WFRIC, S_WHYD, S_WSTOP,
                     S_WSUP, S_X1, S_XVH, S_XVT, S_ZH, S_ZT)

__all__ = ["orifice", "spool_opening", "spool_accel", "port_flows", "chamber_rates",
           "thesis_load_flow", "friction_force", "lugre_friction", "end_stop_force", "mechanism",
           "plant_rhs", "plant_rhs_lugre", "plant_outputs", "input_step", "NOUT"]

_TWO_PI = 2.0 / math.pi
#: whether the plant carries the LuGre bristle states; a compile-time constant, True only
#: in the LuGre variants at the end of this module
_LUGRE = False
#: fast-math flags of the kernels: everything but the no-NaN / no-Inf assumptions,
#: so that non-finite states are still detected
_FM = {"contract", "arcp", "nsz", "afn", "reassoc"}


@njit(cache=True, fastmath=_FM, inline="always")
def orifice(dp, dp0):
    """Regularised signed square root f(dp) = dp / (dp^2 + dp0^2)^(1/4) [sqrt(Pa)]."""
    return dp / math.sqrt(math.sqrt(dp * dp + dp0 * dp0))


@njit(cache=True, fastmath=_FM, inline="always")
def spool_opening(xv):
    """The metering opening: spool position limited to [-1, 1]."""
    return min(1.0, max(-1.0, xv))


@njit(cache=True, fastmath=_FM, inline="always")
def spool_accel(xv, vv, u, wn, zeta):
    """Spool acceleration of the second-order servovalve (2.2) [1/s^2]."""
    return wn * wn * (u - xv) - 2.0 * zeta * wn * vv


@njit(cache=True, fastmath=_FM, inline="always")
def port_flows(xv, p1, p2, ps, pr, K, dp0):
    """Flows into chamber 1 and chamber 2 and from the supply, ``(q1, q2, qs)`` [m^3/s]."""
    x = spool_opening(xv)
    if x >= 0.0:
        q1 = K * x * orifice(ps - p1, dp0)
        q2 = -K * x * orifice(p2 - pr, dp0)
        qs = q1
    else:
        q1 = K * x * orifice(p1 - pr, dp0)          # x < 0: chamber 1 drains
        q2 = -K * x * orifice(ps - p2, dp0)         # supply feeds chamber 2
        qs = q2
    return q1, q2, qs


@njit(cache=True, fastmath=_FM, inline="always")
def _choke(rate, p, pcav, pknee):
    # beyond 40 knees the factor 1 - exp(-40) is 1 to machine precision: skip the exponential
    if rate < 0.0 and p - pcav < 40.0 * pknee:
        return rate * max(0.0, -math.expm1(-(p - pcav) / pknee))
    return rate


@njit(cache=True, fastmath=_FM, inline="always")
def chamber_rates(q1, q2, x, v, p1, p2, P, off):
    """Pressure rates ``(dp1/dt, dp2/dt)`` of the two chambers [Pa/s] (2.12)-(2.13)."""
    A = P[off + A_AREA]
    V1 = max(P[off + A_V01] + A * x, 1e-9)
    V2 = max(P[off + A_V02] + A * (P[off + A_STROKE] - x), 1e-9)
    leak = P[off + A_CIP] * (p1 - p2)
    E = P[G_E]
    r1 = E / V1 * (q1 - A * v - leak)
    r2 = E / V2 * (q2 + A * v + leak)
    return _choke(r1, p1, P[G_PCAV], P[G_PKNEE]), _choke(r2, p2, P[G_PCAV], P[G_PKNEE])


@njit(cache=True, fastmath=_FM, inline="always")
def thesis_load_flow(xv, pl, P, off):
    """Load flow of the seed's (2.10) [m^3/s], sign smoothed by (C.1) with eps = 1e4.

    The square root is the same regularised orifice law as the two-chamber model's,
    on the normalised drop 1 - sgn(xv) Pl/(Ps - Pr) (the seed's Pl/Ps, its return at 0:
    A_QN holds qN at the drop Ps - Pr, so the load takes its share of that drop, as in
    the two-chamber model and the controllers' flow law), so the two agree in the
    symmetric case; beyond |Pl| = Ps - Pr, where (2.10) is undefined, the flow reverses.
    """
    x = spool_opening(xv)
    sgn = _TWO_PI * math.atan(1e4 * x)
    span = P[G_PS] - P[G_PR]
    arg = 1.0 - sgn * pl / span
    return P[off + A_QN] * x * orifice(arg, 2.0 * P[off + A_DPLIN] / span)


@njit(cache=True, fastmath=_FM, inline="always")
def friction_force(v, P, off):
    """Friction force opposing the piston velocity v [N] (4.7), smooth sign (C.1)."""
    s = _TWO_PI * math.atan(P[off + A_EPS] * v)
    f = P[off + A_CV] * v + P[off + A_FC] * s
    fs = P[off + A_FS]
    if fs > 0.0:
        r = v / P[off + A_VS]
        f += fs * math.exp(-r * r) * s
    return f


@njit(cache=True, fastmath=_FM, inline="always")
def lugre_friction(v, z, P, off):
    """LuGre friction force [N] and bristle deflection rate dz/dt [m/s] at (v, z)."""
    g = P[off + A_FC]
    fs = P[off + A_FS]
    if fs > 0.0:
        r = v / P[off + A_VS]
        g += fs * math.exp(-r * r)
    s0 = P[off + A_SIG0]
    dz = v - s0 * abs(v) * z / g
    return s0 * z + P[off + A_SIG1] * dz + P[off + A_CV] * v, dz


@njit(cache=True, fastmath=_FM, inline="always")
def end_stop_force(x, v, P, off):
    """End-stop force on the piston [N], positive extending; zero inside the stroke."""
    k = P[off + A_KSTOP]
    c = P[off + A_CSTOP]
    S = P[off + A_STROKE]
    if x < 0.0:
        d = -x
        return max(0.0, k * d * (1.0 - c * v))      # pushes out, damps -v (penetrating)
    if x > S:
        d = x - S
        return -max(0.0, k * d * (1.0 + c * v))
    return 0.0


@njit(cache=True, fastmath=_FM, inline="always")
def body_with_load(mL, P):
    """(m1, Zx, Zy, J_B) of beam + a load mL [kg] at the load point (3.1)."""
    mb = P[G_MB]
    m1 = mb + mL
    zx = (mb * P[G_ZBX] + mL * P[G_LX]) / m1
    zy = (mb * P[G_ZBY] + mL * P[G_LY]) / m1
    if P[G_THESIS_J] > 0.5:
        JB = 2.0 * m1 * (zx * zx + zy * zy)
    else:
        JB = P[G_JBB] + mL * (P[G_LX] * P[G_LX] + P[G_LY] * P[G_LY])
    return m1, zx, zy, JB


@njit(cache=True, fastmath=_FM, inline="always")
def soil_force(yL, vxL, mL, P):
    """Soil force on L (fx, fy) [N] and the load rate [kg/s] (see plant.soil)."""
    pen = P[G_YG] - yL
    if pen <= 0.0:
        return 0.0, 0.0, 0.0
    s = P[G_SOIL_S]
    d = pen * pen / (2.0 * s) if pen < s else pen - 0.5 * s
    F = P[G_SOIL_KG] * d * d + P[G_SOIL_KC] * d
    sg = math.tanh(vxL / P[G_SOIL_V0])
    rate = P[G_SOIL_RB] * d * abs(vxL) * max(0.0, 1.0 - mL / P[G_SOIL_CAP])
    return -F * P[G_SOIL_SH] * sg, F * P[G_SOIL_CV] * abs(sg), rate


@njit(cache=True, fastmath=_FM, inline="always")
def mechanism(x1, psi, dx1, dpsi, P):
    """Piston positions and velocities and the joint Jacobian entries at (q, dq).

    Returns ``(xp, xm, vp, vm, j21, j22, sphi, cphi, sin psi, cos psi)`` with
    J = [[-1, 0], [j21, j22]].
    """
    s = math.sin(psi)
    c = math.cos(psi)
    sa = s * P[G_CALPHA] + c * P[G_SALPHA]          # sin(psi + alpha)
    ca = c * P[G_CALPHA] - s * P[G_SALPHA]          # cos(psi + alpha)
    l3 = P[G_L3]
    cx = -x1 + l3 * sa
    cy = l3 * ca + P[G_D]
    x2 = math.sqrt(cx * cx + cy * cy)
    inv = 1.0 / x2
    sphi = cx * inv
    cphi = cy * inv
    j21 = -sphi
    j22 = l3 * (sphi * ca - cphi * sa)               # l3 sin(phi - psi - alpha)
    xp = P[G_X1MAX] - x1
    xm = x2 - P[G_X20]
    return xp, xm, -dx1, j21 * dx1 + j22 * dpsi, j21, j22, sphi, cphi, s, c


@njit(cache=True, fastmath=_FM, inline="always")
def _actuator(y, u, P, off, ixv, ip1, iz, x, v, form, dy):
    """Valve, chambers and forces of one actuator; writes spool and pressure rates.

    Returns ``(f_hydraulic, f_friction, f_stop, q_supply, dz/dt)``, the last the LuGre
    bristle rate (0 with the smooth law).
    """
    xv = y[ixv]
    vv = y[ixv + 1]
    dy[ixv] = vv
    dy[ixv + 1] = spool_accel(xv, vv, u, P[off + A_WN], P[off + A_ZETA])
    A = P[off + A_AREA]
    if form == 0:
        p1 = y[ip1]
        p2 = y[ip1 + 1]
        q1, q2, qs = port_flows(xv, p1, p2, P[G_PS], P[G_PR], P[off + A_K], P[off + A_DPLIN])
        r1, r2 = chamber_rates(q1, q2, x, v, p1, p2, P, off)
        dy[ip1] = r1
        dy[ip1 + 1] = r2
        fh = A * (p1 - p2)
    else:
        pl = y[ip1]
        ql = thesis_load_flow(xv, pl, P, off)
        Vt = P[off + A_V01] + P[off + A_V02] + A * P[off + A_STROKE]
        dy[ip1] = 4.0 * P[G_E] / Vt * (ql - P[off + A_CIP] * pl - A * v)
        dy[ip1 + 1] = 0.0
        fh = A * pl
        qs = abs(ql)
    dz = 0.0
    ff = friction_force(v, P, off)
    if _LUGRE:                   # a compile-time constant: no trace in the default plant
        if P[off + A_LUGRE] > 0.5:
            ff, dz = lugre_friction(v, y[iz], P, off)
    fst = end_stop_force(x, v, P, off)
    return fh, ff, fst, qs, dz


@njit(cache=True, fastmath=_FM, inline="always")
def plant_rhs(t, y, uh, ut, P, form, fx, fy, dy):
    """State derivative of the whole plant, written into ``dy``.

    Parameters
    ----------
    t : float
        time [s] (the plant is time-invariant; kept for the fixed argument order).
    y : ndarray (17,) or (19,)
        state, see :mod:`digtwin.plant.params` (19 with LuGre friction).
    uh, ut : float
        normalised current commands of the horizontal and tilt valves [-1, 1].
    P : ndarray
        packed parameters.
    form : int
        0 two-chamber, 1 thesis.
    fx, fy : float
        external force on the end-effector L (soil, contact) [N].
    dy : ndarray, like y
        output.
    """
    x1 = y[S_X1]
    psi = y[S_PSI]
    dx1 = y[S_DX1]
    dpsi = y[S_DPSI]
    xp, xm, vp, vm, j21, j22, sphi, cphi, s, c = mechanism(x1, psi, dx1, dpsi, P)
    fhh, ffh, fsh, qsh, dzh = _actuator(y, uh, P, OFF_H, S_XVH, S_P1H, S_ZH, xp, vp, form, dy)
    fht, fft, fst, qst, dzt = _actuator(y, ut, P, OFF_T, S_XVT, S_P1T, S_ZT, xm, vm, form, dy)
    Fh = fhh - ffh + fsh
    Ft = fht - fft + fst
    # generalised forces Q = J^T F, plus the external force at L: dL/dq^T f
    l = P[G_L]
    if P[G_SOIL_ON] > 0.5:
        m1, zx, zy, M22 = body_with_load(y[S_LOAD], P)
        vxL = -dx1 + l * c * dpsi
        sfx, sfy, rate = soil_force(l * c, vxL, y[S_LOAD], P)
        fx += sfx
        fy += sfy
        dy[S_LOAD] = rate
    else:
        m1 = P[G_M1]
        zx = P[G_ZX]
        zy = P[G_ZY]
        M22 = P[G_JB]
        dy[S_LOAD] = 0.0
    Q1 = -Fh + j21 * Ft - fx
    Q2 = j22 * Ft + l * (c * fx - s * fy)
    M11 = m1 + P[G_M2]
    M12 = -m1 * (zx * c + zy * s)
    h1 = m1 * (zx * s - zy * c) * dpsi * dpsi
    G2 = m1 * P[G_GRAV] * (zy * c - zx * s)
    r1 = Q1 - h1
    r2 = Q2 - G2
    inv_det = 1.0 / (M11 * M22 - M12 * M12)
    dy[S_X1] = dx1
    dy[S_PSI] = dpsi
    dy[S_DX1] = (M22 * r1 - M12 * r2) * inv_det
    dy[S_DPSI] = (M11 * r2 - M12 * r1) * inv_det
    # work integrals: hydraulic work on the pistons, friction dissipation, end stops, supply
    dy[S_WHYD] = fhh * vp + fht * vm
    dy[S_WFRIC] = ffh * vp + fft * vm
    dy[S_WSTOP] = fsh * vp + fst * vm
    dy[S_WSUP] = (P[G_PS] - P[G_PR]) * (qsh + qst)
    if _LUGRE:
        dy[S_ZH] = dzh
        dy[S_ZT] = dzt


@njit(cache=True, fastmath=_FM, inline="always")
def input_step(duh, dut, P, dy):
    """Change of the state derivative when the valve commands change by (duh, dut).

    The plant is affine in its inputs: they enter only the spool accelerations, as
    wn^2 u. The integrator uses this to carry its last stage across a controller
    sample (first-same-as-last) without a new evaluation.
    """
    wh = P[OFF_H + A_WN]
    wt = P[OFF_T + A_WN]
    dy[S_VVH] += wh * wh * duh
    dy[S_VVT] += wt * wt * dut


#: number of columns of :func:`plant_outputs`
NOUT = 18


@njit(cache=True, fastmath=_FM, inline="always")
def plant_outputs(y, P, form, out):
    """Derived signals at a state, written into ``out`` (NOUT,):

    xp, xm, vp, vm, x_L, y_L, F_hyd_h, F_hyd_t, F_fric_h, F_fric_t, F_stop_h, F_stop_t,
    q_supply_h, q_supply_t, phi, pl_h... (see ``OUTPUT_NAMES`` in digtwin.simulate).
    """
    x1 = y[S_X1]
    psi = y[S_PSI]
    xp, xm, vp, vm, j21, j22, sphi, cphi, s, c = mechanism(x1, psi, y[S_DX1], y[S_DPSI], P)
    l = P[G_L]
    out[0] = xp
    out[1] = xm
    out[2] = vp
    out[3] = vm
    out[4] = -x1 + l * s
    out[5] = l * c
    for k in range(2):
        off = OFF_H if k == 0 else OFF_T
        ixv = S_XVH if k == 0 else S_XVT
        ip1 = S_P1H if k == 0 else S_P1T
        x = xp if k == 0 else xm
        v = vp if k == 0 else vm
        A = P[off + A_AREA]
        if form == 0:
            q1, q2, qs = port_flows(y[ixv], y[ip1], y[ip1 + 1], P[G_PS], P[G_PR], P[off + A_K],
                                    P[off + A_DPLIN])
            out[6 + k] = A * (y[ip1] - y[ip1 + 1])
        else:
            qs = abs(thesis_load_flow(y[ixv], y[ip1], P, off))
            out[6 + k] = A * y[ip1]
        if P[off + A_LUGRE] > 0.5:
            out[8 + k] = lugre_friction(v, y[S_ZH if k == 0 else S_ZT], P, off)[0]
        else:
            out[8 + k] = friction_force(v, P, off)
        out[10 + k] = end_stop_force(x, v, P, off)
        out[12 + k] = qs
    out[14] = math.atan2(sphi, cphi)
    out[15] = psi
    if P[G_SOIL_ON] > 0.5:
        fx, fy, rate = soil_force(out[5], -y[S_DX1] + l * c * y[S_DPSI], y[S_LOAD], P)
        out[16] = fx
        out[17] = fy
    else:
        out[16] = 0.0
        out[17] = 0.0


# The plant with LuGre friction: plant_rhs compiled with the LuGre friction law and
# the two bristle states (see digtwin._jit). The default plant_rhs has neither.
_actuator_lugre = variant(_actuator, "_actuator_lugre", _LUGRE=True)
plant_rhs_lugre = variant(plant_rhs, "plant_rhs_lugre", _actuator=_actuator_lugre, _LUGRE=True)
