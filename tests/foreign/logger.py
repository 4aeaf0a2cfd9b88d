"""Foreign rig logger: an independent reference simulator of one axis of the rig.

This module is written from first principles (Merritt, "Hydraulic Control
Systems"; the 2007 thesis's structure) and deliberately shares no code with
the package under test.  It simulates one valve-controlled symmetric cylinder
with a moving mass, friction and a digital P position controller, and writes
the records a data logger on the real rig would write, together with the
TRUE parameter values (``Record.truth``), so that the package's
identification can be checked against data it did not make itself.

Model (SI units everywhere inside; see README.md for the derivations):

* spool ``xv`` in [-1, 1]: ``xv'' = wn^2 (i/i_rated - xv) - 2 zeta wn xv'``
* critical-centre 4-way valve, one turbulent orifice per metering land,
  ``q = K xv f(dp)`` with ``f(dp) ~ sign(dp) sqrt(|dp|)`` (regularised inside
  a laminar band ``dp_lam``) and ``K = qN / sqrt(dp_rated / 2)``
* chambers ``V1 = V01 + A x``, ``V2 = V02 + A (S - x)``,
  ``V1/E dp1/dt = q1 - A v - QL``, ``V2/E dp2/dt = A v + QL - q2``,
  ``QL = (Cip + kc0)(p1 - p2)``; pressures floored at ``p_floor`` (cavitation)
* ``M dv/dt = A (p1 - p2) - F_load + f_ext + F_stop - F_friction``
* friction laws "viscous", "tanh", "hard" (switching stick-slip) and "lugre"
* P controller at ``fs_ctrl`` with zero-order hold and ``n_delay`` samples of
  computation delay; it sees the noisy, quantised position
* fixed-step classic RK4 at (by default) >= 40 kHz, compiled with numba.

Every experiment also takes ``quant`` (per-channel quantisation step, SI:
``{"y": 1e-6, "dp": 100.0}``; "x" = "y"), ``noise_std`` (absolute per-channel
noise std, SI, overriding ``snr_db`` for that channel), ``units``,
``log_delay`` (logger samples by which the measured channels arrive late) and
``inner_hz`` (minimum RK4 rate).  ``snr_db=None`` gives noise-free records.

Public API: :class:`Plant`, :func:`horizontal_like`, :func:`tilt_like`,
:func:`frf_record`, :func:`friction_record`, :func:`breakaway_record`,
:func:`flow_record`, :class:`Record`, and for tests :func:`simulate`,
:func:`plant_rhs`, :func:`operating_point`, :func:`linear_truth`,
:func:`default_kp`, :func:`steady_flow_speed`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numba import njit

BAR = 1.0e5          # [Pa]
LPM = 1.0e-3 / 60.0  # one litre per minute [m^3/s]

# --------------------------------------------------------------------------
# Plant description
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Plant:
    """One valve-controlled symmetric (double-rod) cylinder axis, SI units.

    Override any field with ``dataclasses.replace(plant, field=value)``.
    """

    name: str = "axis"                 #: label only
    A: float = 10.7e-4                 #: piston area, equal on both sides [m^2]
    S: float = 0.400                   #: stroke [m]
    V01: float = 2.4e-4                #: dead volume of chamber 1 (at x = 0) [m^3]
    V02: float = 3.0e-4                #: dead volume of chamber 2 (at x = S) [m^3]
    Cip: float = 1.0e-11               #: internal (cross-piston) leakage [m^3/(s Pa)]
    kc0: float = 0.0                   #: valve null-leakage coefficient, acts across the load [m^3/(s Pa)]
    E: float = 1.0e9                   #: oil bulk modulus [Pa]
    Ps: float = 70.0e5                 #: supply pressure (gauge) [Pa]
    Pr: float = 0.0                    #: return pressure (gauge) [Pa]
    qN: float = 3.8 * LPM              #: nominal load flow at xv = 1 and total drop dp_rated [m^3/s]
    dp_rated: float = 70.0e5           #: total valve drop (both lands) at which qN is rated [Pa]
    wn: float = 942.0                  #: spool natural frequency [rad/s]
    zeta: float = 1.0                  #: spool damping ratio [-]
    i_rated: float = 0.045             #: rated valve current; spool command = i / i_rated [A]
    M: float = 120.0                   #: moving mass [kg]
    F_load: float = 0.0                #: constant external load, opposing +x motion (gravity-like) [N]
    Fc: float = 46.0                   #: Coulomb friction force [N]
    Cv: float = 749.0                  #: viscous friction coefficient [N s/m]
    v_tanh: float = 1.0e-4             #: velocity scale of the "tanh" law [m/s]
    lugre_z: float = 2.0e-5            #: LuGre bristle deflection at sliding, s0 = Fc / lugre_z [m]
    lugre_damping: float = 0.5         #: LuGre bristle damping ratio, s1 = 2 lugre_damping sqrt(s0 M) [-]
    dp_lam: float = 0.3e5              #: laminar band of the orifice-law regularisation [Pa]
    p_floor: float = -0.9e5            #: cavitation floor of chamber pressures (gauge) [Pa]
    k_stop: float = 1.0e7              #: end-stop contact stiffness (outside [0, S]) [N/m]
    zeta_stop: float = 1.0             #: end-stop contact damping ratio [-]

    # ---- derived quantities -------------------------------------------
    @property
    def K(self) -> float:
        """Orifice coefficient per land [m^3/(s sqrt(Pa))]: qN = K sqrt(dp_rated/2)."""
        return self.qN / math.sqrt(0.5 * self.dp_rated)

    @property
    def s0(self) -> float:
        """LuGre bristle stiffness [N/m]."""
        return self.Fc / self.lugre_z

    @property
    def s1(self) -> float:
        """LuGre bristle damping [N s/m]."""
        return 2.0 * self.lugre_damping * math.sqrt(self.s0 * self.M)

    @property
    def c_stop(self) -> float:
        """End-stop contact damping [N s/m]."""
        return 2.0 * self.zeta_stop * math.sqrt(self.k_stop * self.M)

    @property
    def v_max(self) -> float:
        """No-load speed at full opening, qN / A [m/s]."""
        return self.qN / self.A


def horizontal_like(**overrides) -> Plant:
    """The thesis's horizontal actuator (Parker 2M, 3.8 l/min valve)."""
    p = Plant(name="horizontal", A=10.7e-4, S=0.400, V01=2.4e-4, V02=3.0e-4, Cip=1.0e-11,
              qN=3.8 * LPM, wn=942.0, zeta=1.0, Fc=46.0, Cv=749.0, M=120.0,
              Ps=70.0e5, E=1.0e9)
    return replace(p, **overrides)


def tilt_like(**overrides) -> Plant:
    """The thesis's tilt actuator (MTS, 19 l/min valve)."""
    p = Plant(name="tilt", A=13.5e-4, S=0.284, V01=2.052e-5, V02=2.052e-5, Cip=0.0,
              qN=19.0 * LPM, wn=565.0, zeta=1.0, Fc=16.2, Cv=945.0, M=190.0,
              Ps=70.0e5, E=1.0e9)
    return replace(p, **overrides)


LAWS = {"viscous": 0, "tanh": 1, "hard": 2, "lugre": 3}


def _law_code(law: str) -> int:
    try:
        return LAWS[law]
    except KeyError:
        raise ValueError(f"unknown friction law {law!r}; choose from {sorted(LAWS)}") from None


def _par(plant: Plant) -> np.ndarray:
    """Pack the plant into the float vector the kernels read (order = _deriv's unpacking)."""
    p = plant
    return np.array([
        p.A, p.S, p.V01, p.V02, p.Cip, p.kc0, p.E, p.Ps, p.Pr, p.K,          # 0..9
        p.dp_lam, p.M, p.F_load, p.Fc, p.Cv, p.v_tanh, p.s0, p.s1,          # 10..17
        p.k_stop, p.c_stop, p.p_floor, p.wn, p.zeta, p.i_rated,             # 18..23
    ], dtype=np.float64)


# --------------------------------------------------------------------------
# Compiled physics
# --------------------------------------------------------------------------


@njit(cache=True)
def _sqrt_reg(dp, dpl):
    """Signed square root, regularised inside |dp| < dpl.

    Outside the band it is exactly sign(dp) sqrt(|dp|).  Inside, the odd cubic
    sqrt(dpl) (5 u - u^3) / 4 with u = dp / dpl matches value and slope at
    |dp| = dpl (C1) and has a finite (laminar-like) slope 5 / (4 sqrt(dpl)) at 0.
    """
    a = abs(dp)
    if a >= dpl:
        r = math.sqrt(a)
    else:
        u = a / dpl
        r = math.sqrt(dpl) * (5.0 * u - u * u * u) * 0.25
    return r if dp >= 0.0 else -r


@njit(cache=True)
def _drive_force(x, v, p1, p2, fext, par):
    """All forces on the piston except friction [N] (+x positive)."""
    A = par[0]
    S = par[1]
    F_load = par[12]
    k_stop = par[18]
    c_stop = par[19]
    f = A * (p1 - p2) - F_load + fext
    # end stops: one-sided spring-damper contacts outside [0, S] (never pull)
    if x < 0.0:
        fs = -k_stop * x - c_stop * v
        if fs > 0.0:
            f += fs
    elif x > S:
        fs = -k_stop * (x - S) - c_stop * v
        if fs < 0.0:
            f += fs
    return f


@njit(cache=True)
def _deriv(x, v, p1, p2, xv, xvd, z, u, fext, stick, hold_p, law, par):
    """Right-hand side of the 7 states (x, v, p1, p2, xv, xv', z).

    u      normalised spool command i / i_rated (already limited to [-1, 1])
    stick  "hard" law only: 0 = stuck, +1/-1 = sliding direction
    hold_p 1 = chamber pressures held constant (friction bench), 0 = normal
    """
    A = par[0]
    S = par[1]
    V01 = par[2]
    V02 = par[3]
    Cip = par[4]
    kc0 = par[5]
    E = par[6]
    Ps = par[7]
    Pr = par[8]
    K = par[9]
    dpl = par[10]
    M = par[11]
    Fc = par[13]
    Cv = par[14]
    vt = par[15]
    s0 = par[16]
    s1 = par[17]
    pfl = par[20]
    wn = par[21]
    zeta = par[22]

    # ---- servovalve spool: 2nd-order lag ---------------------------------
    dxv = xvd
    dxvd = wn * wn * (u - xv) - 2.0 * zeta * wn * xvd

    # ---- mechanics ---------------------------------------------------------
    fd = _drive_force(x, v, p1, p2, fext, par)
    dz = 0.0
    if law == 0:                       # viscous
        ff = Cv * v
    elif law == 1:                     # tanh-smoothed Coulomb + viscous
        ff = Fc * math.tanh(v / vt) + Cv * v
    elif law == 3:                     # LuGre (no Stribeck: Fs = Fc)
        if Fc > 0.0:
            dz = v - s0 * abs(v) * z / Fc
        ff = s0 * z + s1 * dz + Cv * v
    else:                              # hard: switching stick-slip
        if stick == 0:
            ff = fd                    # sticking: friction balances the drive
        else:
            ff = Fc * stick + Cv * v
    if law == 2 and stick == 0:
        dx = 0.0
        dv = 0.0
    else:
        dx = v
        dv = (fd - ff) / M

    # ---- hydraulics ----------------------------------------------------
    if hold_p != 0:
        return dx, dv, 0.0, 0.0, dxv, dxvd, dz
    xvc = min(max(xv, -1.0), 1.0)
    if xvc >= 0.0:                     # P -> chamber 1, chamber 2 -> T
        q1 = K * xvc * _sqrt_reg(Ps - p1, dpl)
        q2 = K * xvc * _sqrt_reg(p2 - Pr, dpl)
    else:                              # chamber 1 -> T, P -> chamber 2
        q1 = K * xvc * _sqrt_reg(p1 - Pr, dpl)
        q2 = K * xvc * _sqrt_reg(Ps - p2, dpl)
    # q1: flow INTO chamber 1, q2: flow OUT OF chamber 2
    xc = min(max(x, 0.0), S)
    V1 = V01 + A * xc
    V2 = V02 + A * (S - xc)
    ql = (Cip + kc0) * (p1 - p2)       # cross-piston leak + valve null leak
    dp1 = E / V1 * (q1 - A * dx - ql)
    dp2 = E / V2 * (A * dx + ql - q2)
    # cavitation: a chamber at the floor cannot expand its pressure further down
    if p1 <= pfl and dp1 < 0.0:
        dp1 = 0.0
    if p2 <= pfl and dp2 < 0.0:
        dp2 = 0.0
    return dx, dv, dp1, dp2, dxv, dxvd, dz


@njit(cache=True)
def _rk4_step(s, u, fext, stick, hold_p, law, par, h):
    """One classic RK4 step of the 7-state vector s (in place), then the
    discrete parts: spool saturation, cavitation floor, stick/slip switching.
    Returns the new stick state."""
    a = _deriv(s[0], s[1], s[2], s[3], s[4], s[5], s[6], u, fext, stick, hold_p, law, par)
    hh = 0.5 * h
    b = _deriv(s[0] + hh * a[0], s[1] + hh * a[1], s[2] + hh * a[2], s[3] + hh * a[3],
               s[4] + hh * a[4], s[5] + hh * a[5], s[6] + hh * a[6],
               u, fext, stick, hold_p, law, par)
    c = _deriv(s[0] + hh * b[0], s[1] + hh * b[1], s[2] + hh * b[2], s[3] + hh * b[3],
               s[4] + hh * b[4], s[5] + hh * b[5], s[6] + hh * b[6],
               u, fext, stick, hold_p, law, par)
    d = _deriv(s[0] + h * c[0], s[1] + h * c[1], s[2] + h * c[2], s[3] + h * c[3],
               s[4] + h * c[4], s[5] + h * c[5], s[6] + h * c[6],
               u, fext, stick, hold_p, law, par)
    h6 = h / 6.0
    for j in range(7):
        s[j] += h6 * (a[j] + 2.0 * b[j] + 2.0 * c[j] + d[j])

    # spool end stops
    if s[4] > 1.0:
        s[4] = 1.0
        if s[5] > 0.0:
            s[5] = 0.0
    elif s[4] < -1.0:
        s[4] = -1.0
        if s[5] < 0.0:
            s[5] = 0.0
    # cavitation floor
    pfl = par[20]
    if s[2] < pfl:
        s[2] = pfl
    if s[3] < pfl:
        s[3] = pfl

    # hard law: switching between stick and slip at step boundaries
    if law == 2:
        Fc = par[13]
        fd = _drive_force(s[0], s[1], s[2], s[3], fext, par)
        if stick == 0:
            s[1] = 0.0
            if abs(fd) > Fc:           # breakaway
                stick = 1 if fd > 0.0 else -1
        elif s[1] * stick <= 0.0:      # velocity reached zero / reversed
            s[1] = 0.0
            if abs(fd) > Fc:           # keeps sliding, possibly reversed
                stick = 1 if fd > 0.0 else -1
            else:                      # sticks
                stick = 0
    return stick


@njit(cache=True)
def _kernel(par, law, hold_p, mode, n_grid, m_ctrl, n_sub, h, fs_grid,
            s_init, stick_init, u_init, ref, w, i_prog, f_ext, y_noise, y_quant,
            kp, n_delay, prog, out):
    """Simulate n_grid samples of the sensor/logger grid (rate fs_grid).

    The controller runs every m_ctrl grid samples (controller sample k =
    g // m_ctrl) and computes the current command u_k; the valve receives
    u_{k - n_delay} (u_init before that) through a zero-order hold.  Between
    grid samples the plant advances n_sub RK4 steps of length h.

    mode 0  closed loop: u = kp (ref[k] - y) + w[k]  (y = noisy quantised x)
    mode 1  open loop:   u = i_prog[k]
    mode 2  breakaway program, prog = [i_a0, tau, v_stop, rest, n_ramps, t_first, ramp_max]
    mode 3  full-flow program, prog = [i_full (signed), x_end, rest, t_start]
    Every command is limited to +-i_rated.

    out[g, :] = x, v, p1, p2, xv, z, i_applied, u_cmd, y_meas, stick at the
    grid instant g / fs_grid (state before integrating the next interval).
    Returns the number of valid rows (programs 2 and 3 end by themselves).
    """
    i_rated = par[23]
    s = s_init.copy()
    stick = stick_init
    n_ctrl = (n_grid + m_ctrl - 1) // m_ctrl
    hist = np.zeros(n_ctrl)
    u_cmd = u_init
    i_app = u_init
    fe = 0.0
    # program state (modes 2 and 3)
    phase = 0
    t_phase = 0.0
    count = 0
    direction = 1.0
    next_start = prog[5] if mode == 2 else 0.0
    done = False
    for g in range(n_grid):
        t = g / fs_grid
        # sensor: the position the controller (and the logger) read
        ym = s[0] + y_noise[g]
        if y_quant > 0.0:
            ym = y_quant * math.floor(ym / y_quant + 0.5)
        if g % m_ctrl == 0:
            k = g // m_ctrl
            if mode == 0:
                u = kp * (ref[k] - ym) + w[k]
            elif mode == 1:
                u = i_prog[k]
            elif mode == 2:
                u = 0.0
                if phase == 0:
                    if count >= int(prog[4]):
                        if t - t_phase >= prog[3]:
                            done = True
                    elif t >= next_start - 1e-12:
                        phase = 1
                        t_phase = t
                if phase == 1:
                    tr = t - t_phase
                    u = direction * prog[0] * (math.exp(tr / prog[1]) - 1.0)
                    if s[1] * direction >= prog[2] or tr >= prog[6]:
                        u = 0.0
                        phase = 0
                        count += 1
                        direction = -direction
                        t_phase = t
                        next_start = t + prog[3]
            else:  # mode 3
                u = 0.0
                if phase == 0 and t >= prog[3] - 1e-12:
                    phase = 1
                if phase == 1:
                    u = prog[0]
                    if (s[0] - prog[1]) * prog[0] >= 0.0:   # reached x_end
                        phase = 2
                        t_phase = t
                        u = 0.0
                if phase == 2:
                    u = 0.0
                    if t - t_phase >= prog[2]:
                        done = True
            if u > i_rated:
                u = i_rated
            elif u < -i_rated:
                u = -i_rated
            hist[k] = u
            u_cmd = u
            i_app = hist[k - n_delay] if k >= n_delay else u_init
            fe = f_ext[k]
        out[g, 0] = s[0]
        out[g, 1] = s[1]
        out[g, 2] = s[2]
        out[g, 3] = s[3]
        out[g, 4] = s[4]
        out[g, 5] = s[6]
        out[g, 6] = i_app
        out[g, 7] = u_cmd
        out[g, 8] = ym
        out[g, 9] = stick
        if done:
            return g + 1
        us = i_app / i_rated
        for _ in range(n_sub):
            stick = _rk4_step(s, us, fe, stick, hold_p, law, par, h)
    return n_grid


# --------------------------------------------------------------------------
# Operating point and linear truth
# --------------------------------------------------------------------------


def _fprime(dp: float, dpl: float) -> float:
    """Derivative of _sqrt_reg at dp > 0."""
    if dp >= dpl:
        return 0.5 / math.sqrt(dp)
    u = dp / dpl
    return (5.0 - 3.0 * u * u) / (4.0 * math.sqrt(dpl))


def _f(dp: float, dpl: float) -> float:
    return float(_sqrt_reg(dp, dpl))


def operating_point(plant: Plant, x0: float) -> dict:
    """Static hold at position x0 with the spool held at the opening xv0 that
    feeds the leakage (Cip + kc0) pL; chamber pressures p1 + p2 = Ps
    (symmetric lands), p1 - p2 = pL = F_load / A (friction is zero at rest
    for the viscous/tanh/LuGre laws; the hard law can hold it too)."""
    p = plant
    pL = p.F_load / p.A
    if abs(pL) >= p.Ps - p.Pr:
        raise ValueError("the static load exceeds what the supply can hold")
    p1 = 0.5 * (p.Ps + p.Pr + pL)
    p2 = 0.5 * (p.Ps + p.Pr - pL)
    land = 0.5 * (p.Ps - p.Pr - abs(pL))     # drop across each metering land
    leak = (p.Cip + p.kc0) * pL
    xv0 = leak / (p.K * _f(land, p.dp_lam)) if leak != 0.0 else 0.0
    if abs(xv0) > 1.0:
        raise ValueError("the valve cannot feed the leakage at this load")
    return dict(x0=float(x0), p1=p1, p2=p2, pL=pL, land=land, xv0=xv0,
                i0=xv0 * p.i_rated, z0=0.0)


def small_signal_damping(plant: Plant, law: str) -> float:
    """B = Cv + the friction law's small-signal slope dF/dv at rest [N s/m];
    NaN where the law has no viscous small-signal form at rest (hard: stuck;
    LuGre: a bristle spring s0, not a damper)."""
    if law == "viscous":
        return plant.Cv
    if law == "tanh":
        return plant.Cv + plant.Fc / plant.v_tanh
    _law_code(law)
    return float("nan")


def linear_truth(plant: Plant, x0: float, law: str = "viscous") -> dict:
    """Coefficients of x/xv = c3 / (s (c4 s^2 + c5 s + 1)) of the plant
    linearised at the static hold at x0, with NO valve dynamics, hold or
    delay.  See README.md for the derivation:

        Ve  = V1 V2 / (V1 + V2)
        Kce = Cip + kc0 + kc_valve          (kc_valve = 0 when xv0 = 0)
        c3  = A kq / (A^2 + Kce B)
        c4  = Ve M / (E (A^2 + Kce B))
        c5  = (Kce M + B Ve / E) / (A^2 + Kce B)
        w0  = 1 / sqrt(c4),  beta = c5 w0 / 2
    """
    p = plant
    op = operating_point(p, x0)
    xc = min(max(x0, 0.0), p.S)
    V1 = p.V01 + p.A * xc
    V2 = p.V02 + p.A * (p.S - xc)
    Ve = V1 * V2 / (V1 + V2)
    # valve coefficients of the load flow qL = (q1 + q2)/2 at the opening xv0
    kc_valve = 0.5 * p.K * abs(op["xv0"]) * _fprime(op["land"], p.dp_lam)
    Kce = p.Cip + p.kc0 + kc_valve
    if op["xv0"] != 0.0 or op["pL"] == 0.0:
        kq = p.K * _f(op["land"], p.dp_lam)
    else:  # critical centre with a load and no leak: the two sides differ
        kq = 0.5 * p.K * (_f(0.5 * (p.Ps - p.Pr - op["pL"]), p.dp_lam)
                          + _f(0.5 * (p.Ps - p.Pr + op["pL"]), p.dp_lam))
    B = small_signal_damping(p, law)
    den = p.A ** 2 + Kce * B
    c3 = p.A * kq / den
    c4 = Ve * p.M / (p.E * den)
    c5 = (Kce * p.M + B * Ve / p.E) / den
    w0 = 1.0 / math.sqrt(c4) if c4 > 0 else float("nan")
    # The form is exact for the 4-state plant when the spool is centred
    # (xv0 = 0: no load or no leakage) or the chambers are equal; otherwise a
    # slow sum-pressure mode couples in (relative error ~1e-4..1e-2, README).
    exact = bool(np.isfinite(B)) and (op["xv0"] == 0.0 or abs(V1 - V2) <= 1e-12 * (V1 + V2))
    return dict(V1_m3=V1, V2_m3=V2, Ve_m3=Ve, Kce=Kce, kc_valve=kc_valve, kq=kq, B_N_s_m=B,
                c3=c3, c4=c4, c5=c5, w0_rad_s=w0, beta=0.5 * c5 * w0,
                xv0=op["xv0"], p1_Pa=op["p1"], p2_Pa=op["p2"], form_exact=exact)


def plant_rhs(plant: Plant, state, xv: float, law: str = "viscous", stick: int = 1,
              f_ext: float = 0.0) -> np.ndarray:
    """The simulator's own right-hand side without the valve states:
    state = (x, v, p1, p2, z) with the spool frozen at xv; returns
    (dx, dv, dp1, dp2, dz) / dt.  Used by the linearisation test."""
    x, v, p1, p2, z = (float(a) for a in state)
    d = _deriv(x, v, p1, p2, float(xv), 0.0, z, float(xv), float(f_ext), int(stick), 0,
               _law_code(law), _par(plant))
    return np.array([d[0], d[1], d[2], d[3], d[6]])


def steady_flow_speed(plant: Plant, law: str = "hard", xv: float = 1.0) -> tuple[float, float]:
    """Steady sliding speed v > 0 and load pressure pL at spool opening xv > 0
    (the orifice law with load, friction and leakage):

        A v + (Cip + kc0) pL = K xv f((Ps - Pr - pL) / 2),
        A pL = F_load + F_friction(v).

    F_friction = Fc + Cv v for hard/LuGre, Fc tanh(v/v_tanh) + Cv v for tanh,
    Cv v for viscous.  Solved with Brent's method.  Returns (v, pL)."""
    from scipy.optimize import brentq

    p = plant

    def friction(v):
        if law == "viscous":
            return p.Cv * v
        if law == "tanh":
            return p.Fc * math.tanh(v / p.v_tanh) + p.Cv * v
        return p.Fc + p.Cv * v

    def resid(v):
        pL = (p.F_load + friction(v)) / p.A
        return p.K * xv * _f(0.5 * (p.Ps - p.Pr - pL), p.dp_lam) - p.A * v - (p.Cip + p.kc0) * pL

    v = brentq(resid, 1e-9, 2.0 * p.v_max * max(xv, 1e-3), xtol=1e-15, rtol=1e-13)
    return v, (p.F_load + friction(v)) / p.A


def default_kp(plant: Plant, kv: float = 5.0) -> float:
    """P gain [A/m] giving the loop velocity gain kv [1/s]:
    kv = kp / i_rated * qN / A (no-load flow gain).  kv = 5 1/s gives a gain
    margin of 2.8 (9 dB) on the very lightly damped tilt preset (beta 0.008)
    and 10 on the horizontal one, crossover 40-60 times below the hydraulic
    resonances.  Horizontal 3.80 A/m, tilt 0.959 A/m."""
    return kv * plant.i_rated * plant.A / plant.qN


# --------------------------------------------------------------------------
# Time base, simulation driver
# --------------------------------------------------------------------------


PRE_ROLL_S = 0.25   # simulated time before t = 0 of every record [s]


@dataclass(frozen=True)
class _TimeBase:
    fs_ctrl: int     # controller rate [Hz]
    fs_log: int      # logger rate [Hz]
    fs_grid: int     # sensor/integration grid rate = max(fs_ctrl, fs_log) [Hz]
    m_ctrl: int      # grid samples per controller sample
    m_log: int       # grid samples per logger sample
    n_sub: int       # RK4 steps per grid sample
    n_pre: int       # grid samples simulated before t = 0 (logger-delay history)

    @property
    def h(self) -> float:
        return 1.0 / (self.fs_grid * self.n_sub)

    @property
    def t_pre(self) -> float:
        return self.n_pre / self.fs_grid


def _as_rate(f, name) -> int:
    fi = int(round(float(f)))
    if fi <= 0 or abs(fi - float(f)) > 1e-9:
        raise ValueError(f"{name} must be a positive integer rate in Hz, got {f!r}")
    return fi


def _timebase(fs_ctrl, fs_log, log_delay, inner_hz) -> _TimeBase:
    fc = _as_rate(fs_ctrl, "fs_ctrl")
    fl = fc if fs_log is None else _as_rate(fs_log, "fs_log")
    fg = max(fc, fl)
    if fg % fc or fg % fl:
        raise ValueError("fs_ctrl and fs_log must be integer multiples of one another")
    m_ctrl, m_log = fg // fc, fg // fl
    if int(log_delay) != log_delay or log_delay < 0:
        raise ValueError("log_delay must be a non-negative integer")
    # Every record is preceded by PRE_ROLL_S of simulated (unlogged) time, so a
    # logger delay has history to draw on without changing the simulation.
    L = max(m_ctrl, m_log)
    n_pre = max(int(math.ceil(PRE_ROLL_S * fg / L)), int(math.ceil(int(log_delay) * m_log / L))) * L
    n_sub = max(1, int(math.ceil(float(inner_hz) / fg)))
    return _TimeBase(fc, fl, fg, m_ctrl, m_log, n_sub, n_pre)


def _initial_state(plant: Plant, x0: float, law: str) -> tuple[np.ndarray, int, float]:
    """State vector, stick state and held current of the static hold at x0."""
    op = operating_point(plant, x0)
    s = np.array([x0, 0.0, op["p1"], op["p2"], op["xv0"], 0.0, 0.0])
    return s, 0, op["i0"]


_OUT = ("x", "v", "p1", "p2", "xv", "z", "i_applied", "u_cmd", "y_meas", "stick")


def _run(plant, law, tb: _TimeBase, n_grid, mode, s0, stick0, u_init, *, ref=None, w=None,
         i_prog=None, f_ext=None, y_noise=None, y_quant=0.0, kp=0.0, n_delay=0, prog=None,
         hold_p=False) -> dict:
    """Call the kernel; return the grid signals (truncated at the program end)."""
    n_ctrl = (n_grid + tb.m_ctrl - 1) // tb.m_ctrl

    def vec(a, n):
        out = np.zeros(n)
        if a is not None:
            a = np.asarray(a, dtype=np.float64)
            out[: min(n, a.size)] = a[:n]
        return out

    out = np.empty((n_grid, len(_OUT)))
    n_end = _kernel(_par(plant), _law_code(law), int(bool(hold_p)), int(mode), int(n_grid),
                    tb.m_ctrl, tb.n_sub, tb.h, float(tb.fs_grid),
                    np.asarray(s0, dtype=np.float64), int(stick0), float(u_init),
                    vec(ref, n_ctrl), vec(w, n_ctrl), vec(i_prog, n_ctrl), vec(f_ext, n_ctrl),
                    vec(y_noise, n_grid), float(y_quant), float(kp), int(n_delay),
                    vec(prog, 8), out)
    res = {name: out[:n_end, j].copy() for j, name in enumerate(_OUT)}
    res["n_end"] = int(n_end)
    return res


def simulate(plant: Plant, *, duration: float, law: str = "viscous", fs_ctrl: int = 1000,
             mode: str = "closed", ref=None, w=None, current=None, f_ext=None, kp=None,
             n_delay: int = 0, x_init=None, state_init=None, hold_pressures: bool = False,
             inner_hz: float = 40000.0) -> dict:
    """Low-level, noise-free simulation at the controller rate (for tests).

    mode "closed": current = kp (ref - x) + w; "open": current = the array
    ``current`` [A].  ``ref``, ``w``, ``current``, ``f_ext`` (external force
    along +x [N]) are per controller sample (scalars broadcast).
    ``state_init`` = (x, v, p1, p2, xv, xv', z) overrides the static hold at
    ``x_init`` (default mid-stroke).  ``hold_pressures`` freezes p1, p2 (a
    friction bench: the chambers connected to pressure sources).
    Returns a dict of arrays: t, x, v, p1, p2, xv, z, i_applied, u_cmd, stick.
    """
    tb = _timebase(fs_ctrl, None, 0, inner_hz)
    n = int(round(duration * tb.fs_ctrl))
    x0 = 0.5 * plant.S if x_init is None else float(x_init)
    s0, stick0, i0 = _initial_state(plant, x0, law)
    if state_init is not None:
        s0 = np.asarray(state_init, dtype=np.float64).copy()
        i0 = 0.0
    if kp is None:
        kp = default_kp(plant)

    def full(a):
        if a is None:
            return None
        a = np.asarray(a, dtype=np.float64)
        return np.full(n, float(a)) if a.ndim == 0 else a

    res = _run(plant, law, tb, n, 0 if mode == "closed" else 1, s0, stick0,
               i0 if mode == "closed" else 0.0,
               ref=full(ref if ref is not None else x0), w=full(w), i_prog=full(current),
               f_ext=full(f_ext), kp=kp, n_delay=n_delay, hold_p=hold_pressures)
    res.pop("y_meas")
    res["t"] = np.arange(res["n_end"]) / tb.fs_ctrl
    return res


# --------------------------------------------------------------------------
# Units and the Record object
# --------------------------------------------------------------------------

_KIND = {"t": "time", "w": "current", "u": "current", "i": "current",
         "y": "position", "x": "position", "x_other": "position", "e": "position",
         "v_ref": "speed", "dp": "pressure"}

_SCALE = {
    "time": {"s": 1.0, "ms": 1e-3},
    "current": {"A": 1.0, "mA": 1e-3, "uA": 1e-6},
    "position": {"m": 1.0, "mm": 1e-3, "um": 1e-6, "cm": 1e-2},
    "speed": {"m/s": 1.0, "mm/s": 1e-3, "cm/s": 1e-2},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5, "mbar": 1e2,
                 "psi": 6894.757293168361},
}
_SI = {"time": "s", "current": "A", "position": "m", "speed": "m/s", "pressure": "Pa"}


def unit_scale(name: str, unit: str) -> float | None:
    """SI value = record value * scale; None for a unit this module does not know."""
    return _SCALE[_KIND[name]].get(unit)


@dataclass
class Record:
    """What the rig's logger wrote, plus the truth behind it.

    columns  name -> array IN THE RECORD'S UNITS (``units[name]``)
    units    name -> unit string (an unknown string is passed through and the
             column is then left in SI: for negative tests of readers)
    truth    the true parameter values, SI (see README.md)
    meta     the experiment's settings
    internal noise-free SI signals at the log instants (not written to CSV)
    """

    kind: str
    columns: dict
    units: dict
    truth: dict
    meta: dict
    internal: dict = field(default_factory=dict, repr=False)

    @property
    def names(self) -> list[str]:
        return list(self.columns)

    def header(self) -> list[str]:
        return [f"{n} [{self.units[n]}]" for n in self.columns]

    def to_si(self) -> dict:
        """The columns converted to SI (s, m, m/s, Pa, A)."""
        out = {}
        for n, a in self.columns.items():
            sc = unit_scale(n, self.units[n])
            if sc is None:
                raise ValueError(f"unknown unit {self.units[n]!r} for column {n!r}")
            out[n] = np.asarray(a, dtype=np.float64) * sc
        return out

    def write_csv(self, path) -> Path:
        """Header row 'name [unit],...', then one row per sample, 12 significant digits."""
        path = Path(path)
        data = np.column_stack([np.asarray(self.columns[n], dtype=np.float64) for n in self.columns])
        np.savetxt(path, data, delimiter=",", fmt="%.12g", header=",".join(self.header()),
                   comments="")
        return path


def _make_record(kind, si_columns: dict, units, truth, meta, internal) -> Record:
    units = dict(units or {})
    cols, ulabels = {}, {}
    for n, a in si_columns.items():
        u = units.get(n, _SI[_KIND[n]])
        sc = unit_scale(n, u)
        cols[n] = np.asarray(a, dtype=np.float64) / (sc if sc is not None else 1.0)
        ulabels[n] = u
    return Record(kind, cols, ulabels, truth, meta, internal)


# --------------------------------------------------------------------------
# Noise, quantisation, logging
# --------------------------------------------------------------------------


def _ratio(snr_db):
    return 0.0 if snr_db is None else 10.0 ** (-float(snr_db) / 20.0)


def _detrended_std(a: np.ndarray) -> float:
    t = np.arange(a.size, dtype=np.float64)
    coef = np.polyfit(t, a, 1)
    return float(np.std(a - np.polyval(coef, t)))


def _quantise(a, q):
    return a if not q else q * np.floor(a / q + 0.5)


def _closed_loop_noise(run, signal_std, snr_db, tol=1e-3, max_runs=6, sigma_abs=None):
    """The sensor noise enters the loop, so its std (set by the SNR of the
    noise-free signal of the very run it belongs to) is a fixed point:
    sigma = ratio * std(x_true(sigma)).  Iterate (usually 2 runs).
    sigma_abs (an absolute std [m]) bypasses the SNR."""
    if sigma_abs is not None:
        return run(float(sigma_abs)), float(sigma_abs), 1
    sim = run(0.0)
    ratio = _ratio(snr_db)
    if ratio == 0.0:
        return sim, 0.0, 1
    sigma, runs = 0.0, 1
    while runs < max_runs:
        target = ratio * signal_std(sim)
        if sigma > 0.0 and abs(target - sigma) <= tol * target:
            break
        sigma = target
        sim = run(sigma)
        runs += 1
    return sim, sigma, runs


def _truth(plant: Plant, x0: float, law: str, tb: _TimeBase, n_delay: int, log_delay: int,
           kp: float) -> dict:
    lt = linear_truth(plant, x0, law)
    t = dict(
        w0_rad_s=lt["w0_rad_s"], beta=lt["beta"], c3=lt["c3"], c4=lt["c4"], c5=lt["c5"],
        bulk_modulus_Pa=plant.E, coulomb_N=plant.Fc, viscous_N_s_m=plant.Cv,
        nominal_flow_m3_s=plant.qN, rated_drop_Pa=plant.dp_rated,
        valve_wn_rad_s=plant.wn, valve_zeta=plant.zeta,
        hold_s=1.0 / tb.fs_ctrl,
        delay_s=n_delay / tb.fs_ctrl + log_delay / tb.fs_log,
        loop_delay_s=n_delay / tb.fs_ctrl, log_delay_s=log_delay / tb.fs_log,
        mass_kg=plant.M, area_m2=plant.A, stroke_m=plant.S,
        V1_m3=lt["V1_m3"], V2_m3=lt["V2_m3"], Ve_m3=lt["Ve_m3"],
        leakage=plant.Cip, kc0=plant.kc0, Kce=lt["Kce"], B_N_s_m=lt["B_N_s_m"],
        form_exact=lt["form_exact"], xv0=lt["xv0"],
        x0_m=float(x0), law=law, load_N=plant.F_load, supply_Pa=plant.Ps,
        i_rated_A=plant.i_rated, kp_A_m=float(kp),
        static_dp_Pa=plant.F_load / plant.A,
    )
    if law == "lugre":
        t.update(lugre_s0_N_m=plant.s0, lugre_s1_N_s_m=plant.s1)
    if law == "tanh":
        t.update(v_tanh_m_s=plant.v_tanh)
    return t


def _log_channels(sim, tb: _TimeBase, n_log, log_delay, rng_streams, sig_y, snr_db, quant,
                  x_other=None, noise_std=None):
    """Sample the grid signals at the logger instants and add the logger's
    view of the sensors (noise, quantisation, delay)."""
    gi = tb.n_pre + tb.m_log * np.arange(n_log)        # log instants on the grid
    gd = gi - int(log_delay) * tb.m_log                 # measured channels arrive late
    quant = quant or {}
    dp_true = sim["p1"] - sim["p2"]
    sig_dp = _ratio(snr_db) * float(np.std(dp_true[gi]))
    if noise_std and "dp" in noise_std:
        sig_dp = float(noise_std["dp"])
    ch = {
        "t": np.arange(n_log) / tb.fs_log,
        "y": sim["y_meas"][gd],                          # what the controller's sensor read
        "dp": _quantise(dp_true[gd] + sig_dp * rng_streams["dp"][gd], quant.get("dp", 0.0)),
    }
    if x_other is not None:
        ch["x_other"] = _quantise(x_other + sig_y * rng_streams["x_other"][gd],
                                  quant.get("x_other", 0.0))
    internal = {n: sim[n][gi] for n in ("x", "v", "p1", "p2", "xv", "z", "i_applied", "u_cmd")}
    internal["dp"] = dp_true[gi]
    internal["k"] = gi // tb.m_ctrl - tb.n_pre // tb.m_ctrl   # controller sample in effect
    return ch, internal, dict(sigma_y=sig_y, sigma_dp=sig_dp, sigma_x_other=sig_y)


def _noise_streams(seed, n_ctrl, n_grid):
    """Independent, seeded standard-normal streams (one generator, fixed order)."""
    rng = np.random.default_rng(seed)
    return {"w": rng.standard_normal(n_ctrl), "y": rng.standard_normal(n_grid),
            "dp": rng.standard_normal(n_grid), "x_other": rng.standard_normal(n_grid)}


def _pos_quant(quant):
    quant = quant or {}
    return float(quant.get("y", quant.get("x", 0.0)))


def _pos_sigma(noise_std):
    """Absolute position-noise std [m] if the caller fixed it, else None."""
    noise_std = noise_std or {}
    v = noise_std.get("y", noise_std.get("x"))
    return None if v is None else float(v)


# --------------------------------------------------------------------------
# Experiments
# --------------------------------------------------------------------------


def frf_record(plant: Plant, *, x0=None, duration: float = 60.0, fs_ctrl: int = 1000,
               fs_log=None, amplitude: float = 0.05, kp=None, n_delay: int = 0,
               log_delay: int = 0, snr_db=20.0, seed: int = 0, include_e: bool = True,
               law: str = "viscous", quant=None, units=None, noise_std=None,
               inner_hz: float = 40000.0) -> Record:
    """Closed-loop FRF experiment (thesis 4.2): hold x0 under P control and
    inject white noise w (std = amplitude * i_rated, held per controller
    sample) between controller and valve.  Columns t, w, u, y[, e] with
    u = limited total command kp e + w, y the measured position, e = r - y.
    The reference r is set to x0 + i0/kp so the piston holds exactly at x0
    (i0 = the static current feeding the leakage under load; 0 without load).
    """
    tb = _timebase(fs_ctrl, fs_log, log_delay, inner_hz)
    x0 = 0.5 * plant.S if x0 is None else float(x0)
    kp = default_kp(plant) if kp is None else float(kp)
    n_log = int(round(duration * tb.fs_log))
    n_grid = tb.n_pre + n_log * tb.m_log
    n_ctrl = (n_grid + tb.m_ctrl - 1) // tb.m_ctrl
    rs = _noise_streams(seed, n_ctrl, n_grid)
    w = amplitude * plant.i_rated * rs["w"]
    s0, stick0, i0 = _initial_state(plant, x0, law)
    r = x0 + i0 / kp
    qy = _pos_quant(quant)
    gi = tb.n_pre + tb.m_log * np.arange(n_log)

    def run(sigma):
        return _run(plant, law, tb, n_grid, 0, s0, stick0, i0, ref=np.full(n_ctrl, r), w=w,
                    y_noise=sigma * rs["y"], y_quant=qy, kp=kp, n_delay=n_delay)

    sim, sig, runs = _closed_loop_noise(run, lambda s: _detrended_std(s["x"][gi]), snr_db,
                                        sigma_abs=_pos_sigma(noise_std))
    ch, internal, sigmas = _log_channels(sim, tb, n_log, log_delay, rs, sig, snr_db, quant,
                                         noise_std=noise_std)
    k = gi // tb.m_ctrl                        # controller sample in effect at each log instant
    cols = {"t": ch["t"], "w": w[k], "u": sim["u_cmd"][gi], "y": ch["y"]}
    if include_e:
        cols["e"] = r - ch["y"]
    sat = int(np.sum(np.abs(sim["u_cmd"][gi]) >= plant.i_rated))
    meta = dict(experiment="frf", plant=plant.name, fs_ctrl=tb.fs_ctrl, fs_log=tb.fs_log,
                duration=duration, amplitude=amplitude, w_std_A=amplitude * plant.i_rated,
                kp=kp, n_delay=n_delay, log_delay=log_delay, snr_db=snr_db, seed=seed,
                reference_m=r, inner_step_s=tb.h, noise_runs=runs, saturated_samples=sat,
                quant=dict(quant or {}), **sigmas)
    return _make_record("frf", cols, units, _truth(plant, x0, law, tb, n_delay, log_delay, kp),
                        meta, internal)


def _move_profile(tau, T, Tr, V, travel):
    """Distance and speed along one move of duration T = travel/V + Tr with
    raised-cosine speed ramps of length Tr (vectorised over tau in [0, T])."""
    d = np.empty_like(tau)
    s = np.empty_like(tau)
    up = tau < Tr
    dn = tau > T - Tr
    mid = ~(up | dn)
    a = tau[up]
    s[up] = 0.5 * V * (1.0 - np.cos(np.pi * a / Tr))
    d[up] = V * (0.5 * a - Tr / (2 * np.pi) * np.sin(np.pi * a / Tr))
    s[mid] = V
    d[mid] = 0.5 * V * Tr + V * (tau[mid] - Tr)
    b = T - tau[dn]
    s[dn] = 0.5 * V * (1.0 - np.cos(np.pi * b / Tr))
    d[dn] = travel - V * (0.5 * b - Tr / (2 * np.pi) * np.sin(np.pi * b / Tr))
    return d, s


def friction_schedule(plant: Plant, speeds, repeats, travel, ramp_s, rest_s, x_start):
    """List of moves (t_start, T, x_from, sign, V) and the total duration."""
    moves, t = [], rest_s
    for _ in range(int(repeats)):
        for V in speeds:
            if travel < V * ramp_s:
                raise ValueError("travel too short for the speed and ramp time")
            T = travel / V + ramp_s
            moves.append((t, T, x_start, +1.0, V))
            t += T + rest_s
            moves.append((t, T, x_start + travel, -1.0, V))
            t += T + rest_s
    return moves, t


def _eval_schedule(t, moves, travel, ramp_s, x_start):
    r = np.full_like(t, x_start)
    v = np.zeros_like(t)
    for (t0, T, xf, sg, V) in moves:
        after = t >= t0 + T
        r[after] = xf + sg * travel
        inside = (t >= t0) & ~after
        d, s = _move_profile(t[inside] - t0, T, ramp_s, V, travel)
        r[inside] = xf + sg * d
        v[inside] = sg * s
    return r, v


def friction_record(plant: Plant, *, law: str = "hard", speeds=None, repeats: int = 4,
                    travel=None, ramp_s: float = 0.3, rest_s: float = 1.0, kp=None,
                    snr_db=40.0, seed: int = 0, fs: int = 1000, fs_log=None, n_delay: int = 0,
                    log_delay: int = 0, x_other: float = 0.142, quant=None, units=None,
                    noise_std=None, inner_hz: float = 40000.0) -> Record:
    """Constant-speed friction experiment (thesis 4.3.2, App. D): out-and-back
    runs over one stretch centred on mid-stroke under P control following a
    reference with raised-cosine speed ramps (ramp_s), constant speed in
    between, and rest_s at rest between runs.  speeds [m/s] default to 10, 25,
    40, 55, 70 % of qN/A; travel defaults to 0.7 S.  Columns t, x, x_other,
    v_ref, dp."""
    tb = _timebase(fs, fs_log, log_delay, inner_hz)
    if speeds is None:
        speeds = tuple(f * plant.v_max for f in (0.10, 0.25, 0.40, 0.55, 0.70))
    speeds = tuple(float(v) for v in speeds)
    travel = 0.7 * plant.S if travel is None else float(travel)
    kp = default_kp(plant) if kp is None else float(kp)
    x_a = 0.5 * (plant.S - travel)
    moves, total = friction_schedule(plant, speeds, repeats, travel, ramp_s, rest_s, x_a)
    n_log = int(round(total * tb.fs_log))
    n_grid = tb.n_pre + n_log * tb.m_log
    n_ctrl = (n_grid + tb.m_ctrl - 1) // tb.m_ctrl
    rs = _noise_streams(seed, n_ctrl, n_grid)
    r_ctrl, _ = _eval_schedule(np.arange(n_ctrl) / tb.fs_ctrl - tb.t_pre, moves, travel,
                               ramp_s, x_a)
    s0, stick0, i0 = _initial_state(plant, x_a, law)
    s0[0] = x_a - i0 / kp                     # P-loop offset of the static hold
    qy = _pos_quant(quant)
    gi = tb.n_pre + tb.m_log * np.arange(n_log)

    def run(sigma):
        return _run(plant, law, tb, n_grid, 0, s0, stick0, i0, ref=r_ctrl,
                    y_noise=sigma * rs["y"], y_quant=qy, kp=kp, n_delay=n_delay)

    sim, sig, runs = _closed_loop_noise(run, lambda s: float(np.std(s["x"][gi])), snr_db,
                                        sigma_abs=_pos_sigma(noise_std))
    ch, internal, sigmas = _log_channels(sim, tb, n_log, log_delay, rs, sig, snr_db, quant,
                                         x_other=x_other, noise_std=noise_std)
    _, v_log = _eval_schedule(ch["t"], moves, travel, ramp_s, x_a)
    r_log, _ = _eval_schedule(ch["t"], moves, travel, ramp_s, x_a)
    internal["r"] = r_log
    cols = {"t": ch["t"], "x": ch["y"], "x_other": ch["x_other"], "v_ref": v_log, "dp": ch["dp"]}
    meta = dict(experiment="friction", plant=plant.name, fs_ctrl=tb.fs_ctrl, fs_log=tb.fs_log,
                speeds_m_s=speeds, repeats=repeats, travel_m=travel, x_start_m=x_a,
                ramp_s=ramp_s, rest_s=rest_s, kp=kp, n_delay=n_delay, log_delay=log_delay,
                snr_db=snr_db, seed=seed, x_other_m=x_other, inner_step_s=tb.h,
                noise_runs=runs, duration=total,
                moves=[dict(t0=m[0], T=m[1], x_from=m[2], sign=m[3], V=m[4]) for m in moves],
                quant=dict(quant or {}), **sigmas)
    return _make_record("friction", cols, units,
                        _truth(plant, 0.5 * plant.S, law, tb, n_delay, log_delay, kp),
                        meta, internal)


def breakaway_record(plant: Plant, *, law: str = "lugre", pairs: int = 8, snr_db=40.0,
                     seed: int = 0, fs: int = 1000, fs_log=None, x0=None,
                     ramp_start: float = 1e-6, ramp_tau_s: float = 0.5, v_stop: float = 3e-3,
                     rest_s: float = 1.0, log_delay: int = 0, x_other: float = 0.142,
                     quant=None, units=None, noise_std=None,
                     inner_hz: float = 40000.0) -> Record:
    """Breakaway experiment (thesis 4.3.2, App. D.1): at rest, open loop, the
    current rises as i = +-ramp_start i_rated (exp(t/ramp_tau_s) - 1) until
    the piston reaches v_stop (true speed), then drops to 0 for rest_s; the
    next ramp goes the other way (2 * pairs ramps).  Columns t, x, x_other,
    i, dp."""
    tb = _timebase(fs, fs_log, log_delay, inner_hz)
    x0 = 0.5 * plant.S if x0 is None else float(x0)
    ramp_max = ramp_tau_s * math.log(1.0 + 1.0 / ramp_start)   # time to reach i_rated
    total_max = rest_s + 2 * pairs * (ramp_max + rest_s) + rest_s + 1.0
    n_grid = tb.n_pre + int(math.ceil(total_max * tb.fs_grid))
    n_ctrl = (n_grid + tb.m_ctrl - 1) // tb.m_ctrl
    rs = _noise_streams(seed, n_ctrl, n_grid)
    s0, stick0, _ = _initial_state(plant, x0, law)
    s0[4] = 0.0                                  # valve closed: open loop, current 0
    prog = [ramp_start * plant.i_rated, ramp_tau_s, v_stop, rest_s, 2 * pairs,
            tb.t_pre + rest_s, ramp_max]
    sim = _run(plant, law, tb, n_grid, 2, s0, stick0, 0.0, prog=prog)
    n_log = (sim["n_end"] - 1 - tb.n_pre) // tb.m_log + 1
    gi = tb.n_pre + tb.m_log * np.arange(n_log)
    sig = _pos_sigma(noise_std)
    if sig is None:   # open loop: the noise does not enter the plant, set it afterwards
        sig = _ratio(snr_db) * float(np.std(sim["x"][gi]))
    sim["y_meas"] = _quantise(sim["x"] + sig * rs["y"][: sim["n_end"]], _pos_quant(quant))
    ch, internal, sigmas = _log_channels(sim, tb, n_log, log_delay, rs, sig, snr_db, quant,
                                         x_other=x_other, noise_std=noise_std)
    cols = {"t": ch["t"], "x": ch["y"], "x_other": ch["x_other"], "i": sim["u_cmd"][gi],
            "dp": ch["dp"]}
    meta = dict(experiment="breakaway", plant=plant.name, fs_ctrl=tb.fs_ctrl, fs_log=tb.fs_log,
                pairs=pairs, ramp_start=ramp_start, ramp_tau_s=ramp_tau_s, v_stop_m_s=v_stop,
                rest_s=rest_s, log_delay=log_delay, snr_db=snr_db, seed=seed,
                x_other_m=x_other, inner_step_s=tb.h, duration=n_log / tb.fs_log,
                quant=dict(quant or {}), **sigmas)
    return _make_record("breakaway", cols, units,
                        _truth(plant, x0, law, tb, 0, log_delay, 0.0), meta, internal)


def flow_record(plant: Plant, *, law: str = "hard", snr_db=40.0, seed: int = 0, fs: int = 1000,
                fs_log=None, x_start=None, x_end=None, rest_s: float = 0.5,
                log_delay: int = 0, quant=None, units=None, noise_std=None,
                inner_hz: float = 40000.0) -> Record:
    """Maximum-flow experiment (thesis 4.2.2, eq. 4.2): from rest near one end
    (default 0.1 S), full current +-i_rated open loop until the piston passes
    x_end (default 0.9 S), then current 0 and rest_s at rest.  The direction
    follows sign(x_end - x_start).  Columns t, x, dp."""
    tb = _timebase(fs, fs_log, log_delay, inner_hz)
    xs = 0.1 * plant.S if x_start is None else float(x_start)
    xe = 0.9 * plant.S if x_end is None else float(x_end)
    sgn = 1.0 if xe > xs else -1.0
    v_guess = 0.5 * plant.v_max
    total_max = 2 * rest_s + abs(xe - xs) / v_guess + 2.0
    n_grid = tb.n_pre + int(math.ceil(total_max * tb.fs_grid))
    n_ctrl = (n_grid + tb.m_ctrl - 1) // tb.m_ctrl
    rs = _noise_streams(seed, n_ctrl, n_grid)
    s0, stick0, _ = _initial_state(plant, xs, law)
    s0[4] = 0.0
    prog = [sgn * plant.i_rated, xe, rest_s, tb.t_pre + rest_s]
    sim = _run(plant, law, tb, n_grid, 3, s0, stick0, 0.0, prog=prog)
    n_log = (sim["n_end"] - 1 - tb.n_pre) // tb.m_log + 1
    gi = tb.n_pre + tb.m_log * np.arange(n_log)
    sig = _pos_sigma(noise_std)
    if sig is None:   # open loop: the noise does not enter the plant, set it afterwards
        sig = _ratio(snr_db) * float(np.std(sim["x"][gi]))
    sim["y_meas"] = _quantise(sim["x"] + sig * rs["y"][: sim["n_end"]], _pos_quant(quant))
    ch, internal, sigmas = _log_channels(sim, tb, n_log, log_delay, rs, sig, snr_db, quant,
                                         noise_std=noise_std)
    cols = {"t": ch["t"], "x": ch["y"], "dp": ch["dp"]}
    # steady sliding at full opening; a run towards -x is the mirror image of
    # a run towards +x against the load -F_load
    v_ss, pL_ss = steady_flow_speed(plant if sgn > 0 else replace(plant, F_load=-plant.F_load),
                                    law)
    truth = _truth(plant, xs, law, tb, 0, log_delay, 0.0)
    truth.update(steady_speed_m_s=sgn * v_ss, steady_dp_Pa=sgn * pL_ss)
    meta = dict(experiment="flow", plant=plant.name, fs_ctrl=tb.fs_ctrl, fs_log=tb.fs_log,
                x_start_m=xs, x_end_m=xe, rest_s=rest_s, log_delay=log_delay, snr_db=snr_db,
                seed=seed, inner_step_s=tb.h, duration=n_log / tb.fs_log,
                quant=dict(quant or {}), **sigmas)
    return _make_record("flow", cols, units, truth, meta, internal)
