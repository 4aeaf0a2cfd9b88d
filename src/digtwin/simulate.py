"""Closed-loop simulation: controller + valves + cylinders + mechanics.

Two integrators behind one API (:func:`simulate`):

* ``"compiled"`` (default): explicit methods with error control, compiled with
  numba, no Python in the inner loop. With a sampled controller (zero-order hold)
  steps end at every sample instant, where the command jumps, and the two
  servovalves are solved exactly over each step (:func:`_spool_phi`: linear, their
  command held), so the steps are for the chambers and the mechanics alone:
  ``"abm2"`` (default; Adams-Bashforth 2 predictor, trapezoidal corrector, PEC: one
  evaluation per step, the derivative carried across the sample instant since the
  chambers see the spools, not the commands), ``"heun-euler"`` (2(1), two
  evaluations) or ``"bogacki-shampine"`` (3(2), three, the spools integrated with
  the rest, its last stage carried over the command jump since the plant is affine
  in its inputs). Each sample interval is usually one step.
* ``"scipy"``: :func:`scipy.integrate.solve_ivp` (Radau by default) on the same
  compiled right-hand side, as the reference.

The kernel records the state and the valve currents at every output instant;
derived signals (piston positions, forces, flows) are computed afterwards by
the same compiled plant functions.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
from numba import njit, prange

from .control import (C_AMPR, C_IRATED, C_IVALVE, C_LEAD, C_XSCALE, CURRENT_MARGIN, Controller, PController,
                      control_law)
from ._args import require_rig
from .budget import check_allocation
from .errors import ParameterError, ParameterTypeError, PhysicsWarning, SimulationError, UnreachableError
from ._jit import variant
from .plant.model import _FM, NOUT, input_step, mechanism, plant_outputs, plant_rhs, plant_rhs_lugre
from .plant.params import (A_WN, A_ZETA, G_PCAV, OFF_H, OFF_T, NDYN, NSTATE, NSTATE_LUGRE, S_DPSI, S_DX1, S_LOAD, S_P1H, S_P1T,
                           S_P2H, S_P2T, S_PSI, S_WFRIC, S_WHYD, S_WSTOP, S_WSUP, S_X1, S_XVH,
                           S_XVT, pack, state_count, uses_lugre)
from .plant.params import state_scale as _state_scale
from .reference import as_reference
from .operating import formulation_code as _formulation, holding_openings, initial_state
from .statics import holding_check
from .units import BAR, MM

__all__ = ["simulate", "simulate_batch", "BATCH_COLUMNS", "SimulationResult", "PlantStepper", "initial_state", "holding_openings", "INTEGRATORS", "METHODS"]


#: the most controller periods (or output intervals) one run may take: 2e8, a 55 h run
#: at 1 kHz, or about an hour of computing
MAX_INTERVALS = 2e8

#: integrators by name
INTEGRATORS = ("compiled", "scipy")

#: length of the state the default kernels integrate (the LuGre variants rebind it)
_NS = NSTATE


# ---------------------------------------------------------------- kernels
@njit(cache=True, inline="always")
def _ref_at(t, r0, rdt, n):
    """Row index and weight of time t in a uniform table of n rows (held at the ends)."""
    idx = (t - r0) / rdt
    if idx < 0.0:
        idx = 0.0
    if idx > n - 1.0:
        idx = n - 1.0
    i = int(idx)
    if i > n - 2:
        i = n - 2
    return i, idx - i


@njit(cache=True, inline="always")
def _control(t, y, P, form, C, code, ref, r0, rdt, rowbuf, cur):
    """Valve currents at (t, y) into `cur`: measured pistons, interpolated reference,
    law. Returns the piston positions (xp, xm) it measured, for the record."""
    i, w = _ref_at(t, r0, rdt, ref.shape[0])
    for k in range(8):
        rowbuf[k] = ref[i, k] * (1.0 - w) + ref[i + 1, k] * w
    # preview of the velocity and acceleration references, `lead` seconds ahead per axis
    for k in range(2):
        if C[C_LEAD + k] == 0.0:
            rowbuf[8 + k] = rowbuf[2 + k]
            rowbuf[10 + k] = rowbuf[4 + k]
            continue
        i, w = _ref_at(t + C[C_LEAD + k], r0, rdt, ref.shape[0])
        rowbuf[8 + k] = ref[i, 2 + k] * (1.0 - w) + ref[i + 1, 2 + k] * w
        rowbuf[10 + k] = ref[i, 4 + k] * (1.0 - w) + ref[i + 1, 4 + k] * w
    xp, xm, vp, vm = _pistons(y, P)
    # the law reads the pistons through the sensors (their gain against the one it was built on)
    sh = C[C_XSCALE]
    st = C[C_XSCALE + 1]
    control_law(code, C, t, xp * sh, xm * st, vp * sh, vm * st, y[S_P1H], y[S_P2H], y[S_P1T], y[S_P2T], rowbuf, cur)
    cur[0] += rowbuf[6]        # injected currents (FRF noise, open-loop commands)
    cur[1] += rowbuf[7]
    for k in range(2):
        lim = C[6 + k]
        if cur[k] > lim:
            cur[k] = lim
        elif cur[k] < -lim:
            cur[k] = -lim
    return xp, xm


@njit(cache=True)
def _reach(C, k):
    """How far valve k opens at the law's current limit [1]: 1 (or more) where the
    hardware is the law's own, less where a valve rated above the law's belief, or an
    amplifier weaker than it, leaves the valve short of fully open however hard the law
    drives (a calibration error: :class:`digtwin.control.DesignedFor`)."""
    return C[C_AMPR + k] * C[C_IRATED + k] / C[C_IVALVE + k]


def drive_reach(C) -> list:
    """:func:`_reach` of both valves."""
    C = np.asarray(C, float)
    return [float(_reach(C, k)) for k in range(2)]


@njit(cache=True, inline="always")
def _u(cur, C, k):
    """The normalised opening valve k is commanded: the law's current through the true
    amplifier (against the gain the law was built on) over the valve's own rated
    current, at most fully open. The law's own rig: cur / rated, to the last bit."""
    u = cur[k] * C[C_AMPR + k] / C[C_IVALVE + k]
    if u > 1.0:
        return 1.0
    if u < -1.0:
        return -1.0
    return u


@njit(cache=True, inline="always")
def _pistons(y, P):
    xp, xm, vp, vm, j21, j22, sphi, cphi, sn, cs = mechanism(y[S_X1], y[S_PSI], y[S_DX1], y[S_DPSI], P)
    return xp, xm, vp, vm


@njit(cache=True, fastmath=_FM)
def _f(t, y, P, form, C, code, ref, r0, rdt, cont, cur, rowbuf, dy):
    if cont:
        _control(t, y, P, form, C, code, ref, r0, rdt, rowbuf, cur)
    plant_rhs(t, y, _u(cur, C, 0), _u(cur, C, 1), P, form, 0.0, 0.0, dy)


@njit(cache=True, inline="always")
def _quantise(h):
    """A step size with 4 significant bits (rounded down, within 6 %): the error norm's
    last bits, which the compiler may sum in a different order in another caller of the
    kernel (fast-math reassociation), then cannot change the steps, so simulate and the
    batch kernel take the same ones and agree to rounding."""
    m, e = math.frexp(h)
    return math.ldexp(math.floor(m * 32.0) / 32.0, e)


@njit(cache=True, fastmath=_FM, inline="always")
def _spool_phi(tau, wn, zeta):
    """The servovalve's (2.2) solved exactly over tau [s] at a held command u: the
    transition matrix ``(a11, a12, a21, a22)`` of (xv - u, vv), any damping (written
    without cosh/sinh overflow for an overdamped spool, and smooth through zeta = 1)."""
    sig = zeta * wn
    d = zeta * zeta - 1.0
    if d < 0.0:
        om = wn * math.sqrt(-d)
        x = om * tau
        E = math.exp(-sig * tau)
        if x > 1e-6:
            c = E * math.cos(x)
            sw = E * math.sin(x) / om
        else:
            c = E * (1.0 - 0.5 * x * x)
            sw = E * tau * (1.0 - x * x / 6.0)
    else:
        om = wn * math.sqrt(d)
        x = om * tau
        if x > 1e-6:
            ep = math.exp((om - sig) * tau)
            em = math.exp(-(om + sig) * tau)
            c = 0.5 * (ep + em)
            sw = 0.5 * (ep - em) / om
        else:
            E = math.exp(-sig * tau)
            c = E * (1.0 + 0.5 * x * x)
            sw = E * tau * (1.0 + x * x / 6.0)
    return c + sig * sw, sw, -wn * wn * sw, c - sig * sw


#: length of a kernel's `info` array: status, time, counters, last step, then the
#: multistep history (a flag, the last step, two derivatives of up to 19 states)
INFO_LEN = 8 + 2 * NSTATE_LUGRE

#: methods of the compiled integrator -> kernel code, default rtol
METHODS = {"heun-euler": (0, 1e-4), "bogacki-shampine": (1, 1e-6), "abm2": (2, 1e-4)}

# the error below which a step grows by the most (5x): (0.9 / 5)^order, for order 2 and 3
_GROW2, _GROW3 = (0.9 / 5.0) ** 2, (0.9 / 5.0) ** 3

# Bogacki-Shampine 3(2), first same as last (stages at c = 0, 1/2, 3/4, 1)
_B1, _B2, _B3 = 2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0
_E1, _E2, _E3, _E4 = 2.0 / 9.0 - 7.0 / 24.0, 1.0 / 3.0 - 1.0 / 4.0, 4.0 / 9.0 - 1.0 / 3.0, -1.0 / 8.0


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _integrate(y, t0, n_int, T, rec_every, P, form, C, code, ref, r0, rdt, cont, method,
               rtol, atol, h0, max_steps, out_t, out_y, out_i, rec0, info):
    """Integrate `n_int` intervals of length T from (t0, y) in place with an embedded
    explicit Runge-Kutta pair and error control (rms norm over the dynamic states;
    compiled with NumPy's error model: a division by zero gives inf, not an exception,
    and the finiteness checks below catch it):
    method 0 Heun-Euler 2(1), 1 Bogacki-Shampine 3(2), 2 Adams-Bashforth 2 / trapezoid
    (PEC; with `cont` it runs as 0).

    At each interval start a sampled controller sets new valve commands. For the
    first-same-as-last Bogacki-Shampine pair the last stage carries over the jump
    with :func:`input_step`, since the plant is affine in its inputs.
    With a sampled controller (not `cont`) methods 0 and 2 take the two servovalve
    spools exactly (:func:`_spool_phi`: linear, their command held), so their steps
    and their error control are for the chambers and the mechanics alone; method 2
    carries the derivative at the predicted point to the next step, across samples
    too (the spools' rows, the only ones a new command changes, are not used).
    Records every `rec_every`-th interval end into out_* from row `rec0`.
    info: [status, t_fail, nfev, nsteps, nreject, h_last, history...]; status 0 ok,
    1 step size underflow, 2 non-finite state, 3 more than `max_steps` steps; with
    INFO_LEN entries method 2 keeps its history there between calls (zeros: none).
    """
    ns = _NS               # a compile-time constant: 17, or 19 with the LuGre bristle states
    nerr = NDYN + ns - NSTATE   # the bristle states are error-controlled too
    k1 = np.empty(ns)
    k2 = np.empty(ns)
    k3 = np.empty(ns)
    k4 = np.empty(ns)
    yt = np.empty(ns)
    cur = np.zeros(2)
    rowbuf = np.zeros(12)
    h = h0
    nfev = 0
    nsteps = 0
    nrej = 0
    rec = rec0
    if method == 2 and cont:
        method = 0                # a continuous controller: the spools are not linear in time
    order = 2 if method == 0 else 3          # order of the higher member of the pair
    expo = -1.0 / order
    grow_lim = (0.9 / 5.0) ** order
    t = t0
    _control(t, y, P, form, C, code, ref, r0, rdt, rowbuf, cur)
    have_k1 = False
    if method == 1:
        _f(t, y, P, form, C, code, ref, r0, rdt, cont, cur, rowbuf, k1)
        nfev += 1
    exact = method != 1 and not cont
    restart = False
    fprev = np.empty(ns)
    hprev = 0.0
    have_prev = False
    if method == 2 and not cont and info.shape[0] >= INFO_LEN and info[6] > 0.5:
        # the multistep history the last call left: the run goes on as if in one call
        have_k1 = True
        have_prev = info[6] > 1.5
        hprev = info[7]
        for j in range(ns):
            k1[j] = info[8 + j]
            fprev[j] = info[8 + ns + j]
    wnh = P[OFF_H + A_WN]
    zh = P[OFF_H + A_ZETA]
    wnt = P[OFF_T + A_WN]
    zt = P[OFF_T + A_ZETA]
    # the spools' transition over a whole period, the usual step
    h11, h12, h21, h22 = _spool_phi(T, wnh, zh)
    t11, t12, t21, t22 = _spool_phi(T, wnt, zt)
    if exact:
        nerr = 8 + ns - NSTATE
    for k in range(n_int):
        t_end = t0 + (k + 1) * T
        t_start = t
        # the multistep pair carries f(t, y) over the sample: the spools' rows, the only
        # ones the new command changes, are not used
        have_k1 = have_k1 and method == 2
        uh = _u(cur, C, 0)
        ut = _u(cur, C, 1)
        eh0 = y[S_XVH] - uh
        vh0 = y[S_XVH + 1]
        et0 = y[S_XVT] - ut
        vt0 = y[S_XVT + 1]
        while t < t_end - 1e-13 * T:
            if h > t_end - t:
                h = t_end - t
            if exact:
                # Heun (method 0) or the Adams-Bashforth 2 / trapezoid pair in PEC mode
                # (method 2) on the chambers and the mechanics, the spools exact at t + h
                if not have_k1:
                    plant_rhs(t, y, uh, ut, P, form, 0.0, 0.0, k1)
                    nfev += 1
                multi = method == 2 and have_prev
                tau = t + h - t_start
                if t == t_start and t + h == t_end:      # the whole period: its transition, exact
                    a11, a12, a21, a22 = h11, h12, h21, h22
                    b11, b12, b21, b22 = t11, t12, t21, t22
                else:
                    a11, a12, a21, a22 = _spool_phi(tau, wnh, zh)
                    b11, b12, b21, b22 = _spool_phi(tau, wnt, zt)
                if multi:
                    w = h / hprev
                    for j in range(ns):
                        k3[j] = y[j] + h * ((1.0 + 0.5 * w) * k1[j] - 0.5 * w * fprev[j])
                    # the trapezoid's local error from the two: -(h^3/12) y''' =
                    # -(yc - yp) w / (3 (w + 1)) for AB2 with the step ratio w
                    ce = w / (3.0 * (w + 1.0))
                    order = 3
                else:
                    for j in range(ns):
                        k3[j] = y[j] + h * k1[j]
                    ce = 1.0          # Heun against its Euler predictor
                    order = 2
                expo = -1.0 / order
                grow_lim = _GROW3 if order == 3 else _GROW2
                xvh = uh + a11 * eh0 + a12 * vh0
                vvh = a21 * eh0 + a22 * vh0
                xvt = ut + b11 * et0 + b12 * vt0
                vvt = b21 * et0 + b22 * vt0
                k3[S_XVH] = xvh
                k3[S_XVH + 1] = vvh
                k3[S_XVT] = xvt
                k3[S_XVT + 1] = vvt
                plant_rhs(t + h, k3, uh, ut, P, form, 0.0, 0.0, k2)
                nfev += 1
                err = 0.0
                for j in range(ns):
                    yt[j] = y[j] + 0.5 * h * (k1[j] + k2[j])
                yt[S_XVH] = xvh
                yt[S_XVH + 1] = vvh
                yt[S_XVT] = xvt
                yt[S_XVT + 1] = vvt
                for j in range(4):
                    r = ce * (yt[j] - k3[j]) / (atol[j] + rtol * max(abs(y[j]), abs(yt[j])))
                    err += r * r
                # oil holds no tension: a step that takes a chamber below the cavitation
                # floor (the choked rate goes to 0 there) is too long; it is retried
                # shorter from a fresh derivative, the carried one being from above
                if form == 0:
                    for j in range(S_P1H, S_P1H + 4):
                        if yt[j] < P[G_PCAV] and yt[j] < y[j]:
                            restart = True
                for j in range(S_P1H, NDYN):
                    r = ce * (yt[j] - k3[j]) / (atol[j] + rtol * max(abs(y[j]), abs(yt[j])))
                    err += r * r
                for j in range(NSTATE, ns):
                    r = ce * (yt[j] - k3[j]) / (atol[j] + rtol * max(abs(y[j]), abs(yt[j])))
                    err += r * r
            elif method == 0:
                # Heun (2nd order), error against its Euler predictor (1st order)
                if not have_k1:
                    if cont:
                        _f(t, y, P, form, C, code, ref, r0, rdt, cont, cur, rowbuf, k1)
                    else:   # the common case: the plant inlined, the openings of the sample
                        plant_rhs(t, y, uh, ut, P, form, 0.0, 0.0, k1)
                    nfev += 1
                for j in range(ns):
                    k3[j] = y[j] + h * k1[j]
                if cont:
                    _f(t + h, k3, P, form, C, code, ref, r0, rdt, cont, cur, rowbuf, k2)
                else:
                    plant_rhs(t + h, k3, uh, ut, P, form, 0.0, 0.0, k2)
                nfev += 1
                err = 0.0
                for j in range(ns):
                    yt[j] = y[j] + 0.5 * h * (k1[j] + k2[j])
                for j in range(NDYN):
                    r = 0.5 * h * (k2[j] - k1[j]) / (atol[j] + rtol * max(abs(y[j]), abs(yt[j])))
                    err += r * r
                for j in range(NSTATE, ns):
                    r = 0.5 * h * (k2[j] - k1[j]) / (atol[j] + rtol * max(abs(y[j]), abs(yt[j])))
                    err += r * r
            else:
                # Bogacki-Shampine 3(2), first same as last
                for j in range(ns):
                    yt[j] = y[j] + 0.5 * h * k1[j]
                _f(t + 0.5 * h, yt, P, form, C, code, ref, r0, rdt, cont, cur, rowbuf, k2)
                for j in range(ns):
                    yt[j] = y[j] + 0.75 * h * k2[j]
                _f(t + 0.75 * h, yt, P, form, C, code, ref, r0, rdt, cont, cur, rowbuf, k3)
                for j in range(ns):
                    yt[j] = y[j] + h * (_B1 * k1[j] + _B2 * k2[j] + _B3 * k3[j])
                _f(t + h, yt, P, form, C, code, ref, r0, rdt, cont, cur, rowbuf, k4)
                nfev += 3
                err = 0.0
                for j in range(NDYN):
                    e = h * (_E1 * k1[j] + _E2 * k2[j] + _E3 * k3[j] + _E4 * k4[j])
                    r = e / (atol[j] + rtol * max(abs(y[j]), abs(yt[j])))
                    err += r * r
                for j in range(NSTATE, ns):
                    e = h * (_E1 * k1[j] + _E2 * k2[j] + _E3 * k3[j] + _E4 * k4[j])
                    r = e / (atol[j] + rtol * max(abs(y[j]), abs(yt[j])))
                    err += r * r
            finite = True
            for j in range(ns):
                if not math.isfinite(yt[j]):
                    finite = False
            err = math.sqrt(err / nerr)
            if not finite or not math.isfinite(err):
                err = 1e10
            elif restart:
                err = max(err, 4.0)
            if err <= 1.0:
                t += h
                for j in range(ns):
                    y[j] = yt[j]
                if method == 0:
                    have_k1 = False
                elif method == 2:
                    # PEC: the derivative at the predicted point is the next step's
                    for j in range(ns):
                        fprev[j] = k1[j]
                        k1[j] = k2[j]
                    hprev = h
                    have_prev = True
                    have_k1 = True
                else:
                    for j in range(ns):
                        k1[j] = k4[j]
                nsteps += 1
                if err < grow_lim:
                    h = _quantise(h * 5.0)     # (avoids a pow when the sample caps the step anyway)
                else:
                    h = _quantise(h * min(5.0, 0.9 * err ** expo))
                if nsteps + nrej > max_steps:
                    _finish(info, 3, t, nfev, nsteps, nrej, h)
                    return rec
            else:
                nrej += 1
                if method != 1:
                    have_k1 = not restart    # k1 = f(t, y) is still valid
                if restart:
                    have_prev = False
                    restart = False
                h = _quantise(h * max(0.1, 0.9 * err ** expo))
                if h < 1e-12 or nsteps + nrej > max_steps:
                    _finish(info, 3 if h >= 1e-12 else (1 if finite else 2), t, nfev, nsteps, nrej, h)
                    return rec
        # the controller samples at t_end: its command holds over the next interval
        u0h = _u(cur, C, 0)
        u0t = _u(cur, C, 1)
        xp, xm = _control(t_end, y, P, form, C, code, ref, r0, rdt, rowbuf, cur)
        if method == 1 and not cont:
            # the plant is affine in u: carry the last stage across the sample
            input_step(_u(cur, C, 0) - u0h, _u(cur, C, 1) - u0t, P, k1)
        if (k + 1) % rec_every == 0:
            out_t[rec] = t_end
            for j in range(ns):
                out_y[rec, j] = y[j]
            out_i[rec, 0] = cur[0]
            out_i[rec, 1] = cur[1]
            out_i[rec, 2] = rowbuf[0]
            out_i[rec, 3] = rowbuf[1]
            out_i[rec, 4] = xp
            out_i[rec, 5] = xm
            rec += 1
    _finish(info, 0, t, nfev, nsteps, nrej, h)
    if method == 2 and not cont and info.shape[0] >= INFO_LEN:
        info[6] = (2.0 if have_prev else 1.0) if have_k1 else 0.0
        info[7] = hprev
        for j in range(ns):
            info[8 + j] = k1[j]
            info[8 + ns + j] = fprev[j]
    return rec


@njit(cache=True, inline="always")
def _finish(info, status, t, nfev, nsteps, nrej, h):
    """Report a kernel call: status, time reached, counters (accumulated), last step."""
    info[0] = status
    info[1] = t
    info[2] += nfev
    info[3] += nsteps
    info[4] += nrej
    info[5] = h


@njit(cache=True)
def _outputs(Y, P, form):
    n = Y.shape[0]
    out = np.empty((n, NOUT))
    for i in range(n):
        plant_outputs(Y[i], P, form, out[i])
    return out


@njit(cache=True)
def _rhs_eval(t, y, P, form, C, code, ref, r0, rdt, cont, cur):
    dy = np.empty(y.shape[0])
    rowbuf = np.zeros(12)
    _f(t, y, P, form, C, code, ref, r0, rdt, cont, cur, rowbuf, dy)
    return dy


# The kernels of a plant with LuGre friction (19 states): the same code with the plant
# rebound (digtwin._jit.variant); compiled on first use, cached apart.
_f_lugre = variant(_f, "_f_lugre", plant_rhs=plant_rhs_lugre)
_integrate_lugre = variant(_integrate, "_integrate_lugre", plant_rhs=plant_rhs_lugre, _f=_f_lugre,
                           _NS=NSTATE_LUGRE)
_rhs_eval_lugre = variant(_rhs_eval, "_rhs_eval_lugre", _f=_f_lugre)


@njit(cache=True)
def _control_eval(t, y, P, form, C, code, ref, r0, rdt):
    """The kernel's record row at (t, y): currents, references, pistons."""
    cur = np.zeros(2)
    rowbuf = np.zeros(12)
    xp, xm = _control(t, y, P, form, C, code, ref, r0, rdt, rowbuf, cur)
    return np.array([cur[0], cur[1], rowbuf[0], rowbuf[1], xp, xm])


# ---------------------------------------------------------------- initial state
def _equilibrium(rig, ref, formulation, P, form, C, code):
    """Pistons at rest where the controller, holding the reference's first pose before
    the run, commands the openings that hold them (see `initial` of :func:`simulate`):
    fixed-point steps on the position-feedback part of the law (at most three) until
    they move the pistons by less than 0.1 nm. The hold is the law on the first row at
    rest: its rates, and what a feedforward previews of the motion to come (a jerk at
    t = 0 makes the previewed speed nonzero), left out; the machine waited there before
    the run, and the motion's command begins at t = 0. Returns ``(xp, xm, y0)``, y0 the
    initial state there (None where it could not be made)."""
    from .control import C_AMP, C_IRATED, C_KP, C_SENSOR
    x = np.array([ref.table[0, 0], ref.table[0, 1]], float)
    at_rest = np.ascontiguousarray(ref.table[:1].copy())
    at_rest[:, 2:6] = 0.0
    strokes = (rig.horizontal.cylinder.stroke, rig.tilt.cylinder.stroke)
    y = None
    for _ in range(3):
        try:
            y = initial_state(rig, x[0], x[1], formulation)
        except ParameterError:
            y = None
            break
        hold = np.array([y[S_XVH], y[S_XVT]])
        cur = _control_eval(ref.t0, y, P, form, C, code, at_rest, ref.t0, ref.dt)[:2]
        step = np.zeros(2)
        for k in range(2):
            gain = C[C_AMP + k] * C[C_KP + k] * C[C_SENSOR + k] / C[C_IRATED + k]   # spool per metre
            # through the hardware (1 on the law's own rig, to the last bit)
            gain *= C[C_XSCALE + k] * C[C_AMPR + k] * C[C_IRATED + k] / C[C_IVALVE + k]
            u = _u(cur, C, k)
            if gain > 0 and abs(cur[k]) < C[C_IRATED + k] and abs(u) < 1.0:
                step[k] = float(np.clip(x[k] - (hold[k] - u) / gain, 0.0, strokes[k])) - x[k]
        if np.max(np.abs(step)) < 1e-10:          # converged: y is the state at x
            return float(x[0]), float(x[1]), y
        x += step
        y = None
    return float(x[0]), float(x[1]), y


# ---------------------------------------------------------------- result
#: names of the time series of a SimulationResult, with their SI units
SERIES_UNITS = {
    "t": "s", "xp": "m", "xm": "m", "vp": "m/s", "vm": "m/s",
    "xp_ref": "m", "xm_ref": "m", "error_p": "m", "error_m": "m",
    "p1_h": "Pa", "p2_h": "Pa", "p1_t": "Pa", "p2_t": "Pa",
    "pl_h": "Pa", "pl_t": "Pa",          # the thesis formulation's load pressures, in place of p1, p2
    "spool_h": "-", "spool_t": "-", "current_h": "A", "current_t": "A",
    "force_hyd_h": "N", "force_hyd_t": "N", "friction_h": "N", "friction_t": "N",
    "stop_h": "N", "stop_t": "N", "flow_supply_h": "m^3/s", "flow_supply_t": "m^3/s",
    "x_L": "m", "y_L": "m", "phi": "rad", "psi": "rad",
    "work_hydraulic": "J", "work_friction": "J", "work_stops": "J", "energy_supply": "J",
    "soil_fx": "N", "soil_fy": "N", "load_mass": "kg",
}


class SimulationResult:
    """Time series of a closed-loop run (SI) and its summary.

    ``result.series`` maps each name of ``SERIES_UNITS`` to an array; each is also
    an attribute (``result.xp``). ``states`` is the raw state history (see
    :mod:`digtwin.plant.params`). Positions, references and errors come straight
    from the kernel's record; the other derived series (forces, flows, L) are
    computed on first access, by the same compiled plant functions.
    """

    def __init__(self, t, states, record, rig, P, form, settings, stats):
        self.states = states
        self.rig = rig
        self.settings = settings
        # the seed's formulation (2.13) has one load pressure per actuator, no chambers: its
        # record holds pl_h, pl_t where the two-chamber model's holds p1, p2
        self.thesis = settings.get("formulation") == "thesis"
        self.stats = stats
        self._P = P
        self._form = form
        self._series = {"t": t, "xp": record[:, 4], "xm": record[:, 5],
                        "xp_ref": record[:, 2], "xm_ref": record[:, 3],
                        "error_p": record[:, 2] - record[:, 4], "error_m": record[:, 3] - record[:, 5],
                        "current_h": record[:, 0], "current_t": record[:, 1],
                        **({"pl_h": states[:, S_P1H], "pl_t": states[:, S_P1T]} if self.thesis else
                           {"p1_h": states[:, S_P1H], "p2_h": states[:, S_P2H],
                            "p1_t": states[:, S_P1T], "p2_t": states[:, S_P2T]}),
                        "work_hydraulic": states[:, S_WHYD], "work_friction": states[:, S_WFRIC],
                        "work_stops": states[:, S_WSTOP], "energy_supply": states[:, S_WSUP],
                        "load_mass": states[:, S_LOAD]}
        self._complete = False

    @property
    def series(self) -> dict:
        """All named time series (computes the derived ones on first access)."""
        if not self._complete:
            O = _outputs(self.states, self._P, self._form)
            Y = self.states
            self._series.update({
                "vp": O[:, 2], "vm": O[:, 3],
                "spool_h": np.clip(Y[:, S_XVH], -1, 1), "spool_t": np.clip(Y[:, S_XVT], -1, 1),
                "force_hyd_h": O[:, 6], "force_hyd_t": O[:, 7], "friction_h": O[:, 8],
                "friction_t": O[:, 9], "stop_h": O[:, 10], "stop_t": O[:, 11],
                "flow_supply_h": O[:, 12], "flow_supply_t": O[:, 13], "x_L": O[:, 4],
                "y_L": O[:, 5], "phi": O[:, 14], "psi": O[:, 15], "soil_fx": O[:, 16],
                "soil_fy": O[:, 17]})
            self._complete = True
        return self._series

    def against(self, reference) -> "SimulationResult":
        """The same run held against another reference: ``xp_ref``, ``xm_ref`` and the
        errors from `reference` (a :class:`digtwin.reference.Reference`) at the run's
        samples, everything else as it was. Where the loop was given a shifted reference
        (a noisy sensor's r - n), the plan's error is the true one."""
        import copy
        from .reference import Reference
        if not isinstance(reference, Reference):
            raise ParameterTypeError(f"reference = {reference!r:.60} must be a digtwin.reference.Reference (e.g. "
                                     "digtwin.reference.as_reference(rig, trajectory))")
        rows = reference.at(self.t)
        out = copy.copy(self)
        out._series = dict(self._series)
        out._series.update({"xp_ref": rows[:, 0], "xm_ref": rows[:, 1], "error_p": rows[:, 0] - self._series["xp"],
                            "error_m": rows[:, 1] - self._series["xm"]})
        return out

    def __getattr__(self, name):
        if name.startswith("_") or name not in SERIES_UNITS:
            raise AttributeError(name)
        if name[:2] in ("p1", "p2", "pl") and name not in self._series:
            raise AttributeError(f"{name}: the {'thesis' if self.thesis else 'two-chamber'} formulation's record holds "
                                 + ("one load pressure per actuator (pl_h, pl_t), no chamber pressures" if self.thesis
                                    else "the chamber pressures p1_h, p2_h, p1_t, p2_t, no load pressure"))
        if name in self._series:
            return self._series[name]
        return self.series[name]

    @property
    def t(self):
        """Sample times [s]."""
        return self._series["t"]

    def __repr__(self):
        return (f"SimulationResult({self.t.size} samples, {self.t[-1] - self.t[0]:.3f} s, "
                f"{self.settings.get('integrator')}/{self.settings.get('method')})")

    def summary(self) -> dict:
        """Max and RMS tracking error per actuator (mm and % of stroke), peak pressures,
        energy drawn from the supply, duration."""
        s = self._series
        out = {"duration_s": float(s["t"][-1] - s["t"][0])}
        Ts, rate = self.settings.get("sample_time_s", 0.0), self.settings.get("output_rate_Hz")
        if Ts and rate and rate * Ts < 1.0 - 1e-9:
            # what the record holds: the errors between its samples are not seen
            out["note"] = (f"errors and pressures from the {rate:g} Hz output samples; the controller ran at "
                           f"{1.0 / Ts:g} Hz (record at its rate, output_rate = {1.0 / Ts:g}, for every sample)")
        elif Ts and Ts > 1e-3 * (1 + 1e-9):
            # a run is recorded at its controller's samples: a slow one's are far apart
            out["note"] = (f"errors and pressures at the controller's own {1.0 / Ts:g} Hz samples: the motion between "
                           "them is not in the record")
        for key, err, stroke in (("horizontal", s["error_p"], self.rig.horizontal.cylinder.stroke),
                                 ("tilt", s["error_m"], self.rig.tilt.cylinder.stroke)):
            emax = float(np.max(np.abs(err)))
            erms = float(np.sqrt(np.mean(err ** 2)))
            out[key] = {"max_error_mm": emax / MM, "rms_error_mm": erms / MM,
                        "max_error_pct_stroke": 100 * emax / stroke,
                        "rms_error_pct_stroke": 100 * erms / stroke}
        if self.settings.get("formulation") == "thesis":
            peaks = {"load_h": s["pl_h"], "load_t": s["pl_t"]}
        else:
            peaks = {k: s[k] for k in ("p1_h", "p2_h", "p1_t", "p2_t")}
        out["peak_pressure_bar"] = {k: float(np.max(v)) / BAR for k, v in peaks.items()}
        out["min_pressure_bar"] = {k: float(np.min(v)) / BAR for k, v in peaks.items()}
        out.update(self.physics())
        if "note" in out:              # a summary of fewer samples than the controller took is said so
            out["warnings"] = list(out.get("warnings", [])) + [out["note"]]
        out["energy_supply_J"] = float(s["energy_supply"][-1] - s["energy_supply"][0])
        out["work_hydraulic_J"] = float(s["work_hydraulic"][-1] - s["work_hydraulic"][0])
        out["friction_loss_J"] = float(s["work_friction"][-1] - s["work_friction"][0])
        return out

    def physics(self) -> dict:
        """What the run did that the supply or the oil could not hold, with warnings:
        the time each chamber spent at the cavitation floor (within one knee of
        ``cavitation_pressure``: the oil there has released vapour and air, and the
        piston moves without the chamber holding it) or above the supply pressure (the
        load drives oil back into the supply), and the share of the run each valve was
        fully open (saturated). Thesis formulation: the time its load pressure was
        beyond Ps - Pr."""
        s = self._series            # the recorded series: no derived outputs are computed for this
        t = s["t"]
        dt = np.diff(t, prepend=t[0]) if t.size > 1 else np.zeros(1)
        dur = max(float(t[-1] - t[0]), 1e-300)
        sup = self.rig.supply
        floor = sup.cavitation_pressure + min(sup.cavitation_knee, 0.1e5)   # at the floor: within a knee, 0.1 bar at most
        names = {"p1_h": "horizontal chamber 1", "p2_h": "horizontal chamber 2",
                 "p1_t": "tilt chamber 1", "p2_t": "tilt chamber 2"}
        cav, above, warn = {}, {}, list(self.settings.get("warnings", []))
        if self.settings.get("formulation") == "thesis":
            for k, a in (("pl_h", "horizontal"), ("pl_t", "tilt")):
                above[f"load_{a[0]}"] = float(np.sum(dt[np.abs(s[k]) > sup.pressure - sup.return_pressure]))
                if above[f"load_{a[0]}"] > 0:
                    warn.append(f"the {a} load pressure was beyond the supply's {(sup.pressure - sup.return_pressure) / BAR:.3g} "
                                f"bar for {above[f'load_{a[0]}']:.3g} s: the load exceeds what the supply can hold "
                                "(the seed's model has no cavitation; use the two-chamber formulation)")
        else:
            for k, label in names.items():
                cav[k] = float(np.sum(dt[s[k] <= floor]))
                above[k] = float(np.sum(dt[s[k] > sup.pressure + sup.cavitation_knee]))
                if cav[k] > 0:
                    warn.append(f"{label} cavitated for {cav[k]:.3g} s (pressure at the {sup.cavitation_pressure / BAR:.1f} "
                                "bar floor: the oil cannot follow the piston)")
                if above[k] > 0:
                    warn.append(f"{label} was above the supply pressure for {above[k]:.3g} s: the load drives oil "
                                "back through the valve")
        sat = {}
        reach = self.settings.get("drive_reach", [1.0, 1.0])
        limit = self.settings.get("current_limit_A", [np.inf, np.inf])
        for j, (k, a) in enumerate(((S_XVH, "horizontal"), (S_XVT, "tilt"))):
            full = np.abs(self.states[:, k]) >= 0.999             # the opening is clipped at 1
            if reach[j] < 0.999:    # the law's current at its limit, the valve short of fully open
                full |= np.abs(s[f"current_{a[0]}"]) >= 0.999 * limit[j]
            sat[a] = float(np.sum(dt[full])) / dur
            if sat[a] >= 0.1:
                warn.append(_saturated(a, sat[a], reach[j]))
        return {"cavitation_s": cav, "above_supply_s": above, "valve_saturated_fraction": sat, "warnings": warn}

    def table(self, names=None):
        """``(names, 2-D array)`` of the series, for export."""
        series = self.series
        if names is not None and (isinstance(names, str) or not hasattr(names, "__iter__")):
            raise ParameterTypeError(f"names = {names!r:.60} must be a list of series names (e.g. ['t', 'xp'])")
        names = [n for n in SERIES_UNITS if n in series] if names is None else list(names)
        unknown = [n for n in names if n not in series]
        if unknown or not names:
            raise ParameterError(f"names = {names!r:.60}: " + (f"{unknown[0]!r} is not a series of this run"
                                                                if unknown else "give one or more series")
                                 + f" (allowed: {', '.join(series)})")
        return names, np.column_stack([series[n] for n in names])


# ---------------------------------------------------------------- API
def simulate(rig, reference, controller: Controller | None = None, *, integrator: str = "compiled",
             formulation: str = "two-chamber", t_end: float | None = None, rtol: float | None = None,
             output_rate: float | None = None, initial=None, method: str | None = None,
             max_steps: int | None = None, soil=None, progress=None, state_scale=None) -> SimulationResult:
    """Run the closed loop.

    Parameters
    ----------
    rig : Rig
    reference : Reference, trajectory with ``.sample(rate)``, or ``(t, xp, xm)`` arrays
        piston references [m]; held at its last value after its end.
    controller : Controller, optional
        default :class:`~digtwin.control.PController` with the rig's gains.
    integrator : {"compiled", "scipy"}
    formulation : {"two-chamber", "thesis"}
        hydraulic model: two chamber pressures (default) or the seed's load pressure.
    t_end : float, optional
        end time [s]; default the reference's end.
    rtol : float, optional
        relative tolerance of the local error per step; default per method (see
        `method`), 1e-9 for scipy. Absolute tolerances are rtol times a typical
        magnitude of each state (0.1 m, 0.1 rad, 1 for spools, Ps for pressures).
        With a sampled controller no step is longer than its period: on the dig
        cycle at 1 kHz every rtol from 1e-5 up takes the same one step per sample
        (the tolerance binds below, e.g. 2507 steps instead of 1752 at 1e-7).
    output_rate : float, optional
        samples per second of the result [Hz]; with a sampled controller it must
        divide the controller rate. Default 1 kHz, or the controller's own rate where
        its period does not divide 1 ms (a 2 ms controller: 500 Hz). The run's last instant is always recorded; below
        the controller rate the summary's errors and pressures are those of the output
        samples, and it says so (``note``).
    initial : (xp, xm), optional
        initial piston positions [m]; default the loop's equilibrium at the reference's
        first row: at rest, pressures holding the pose, the valves open just enough to
        feed the leakage under the load, and the pistons where the controller commands
        that opening (for a P controller holding a leaking, loaded actuator, short of the
        reference by the error that opens its valve: 2.3 mm on the tilt at the start
        pose; the feedforward controller feeds the leak itself).
    method : str, optional
        compiled: "abm2" (default: Adams-Bashforth 2 / trapezoid in PEC mode, the
        spools exact, one evaluation per step, rtol 1e-4; with a continuous
        controller Heun-Euler), "heun-euler" (2(1), rtol 1e-4) or "bogacki-shampine"
        (3(2), rtol 1e-6); scipy: any solve_ivp method (default "Radau").
    soil : digtwin.plant.soil.Soil, optional
        soil-tool interaction at the end-effector (FEE) with a growing bucket load.
    state_scale : array, optional
        typical magnitude of each state for the absolute tolerances (atol = rtol x
        scale); default :func:`digtwin.plant.params.state_scale` (0.1 m, 0.1 rad, ...).
        Motions of micrometres (an FRF at rest) need smaller position scales.
    max_steps : int, optional
        step budget of the compiled integrator; default 1000 per sample interval or
        per millisecond of the run, whichever is more (:func:`step_budget`).
        Exceeding it (a problem too stiff for an explicit method) is an error.
    progress : callable, optional
        ``progress(fraction)`` called as the run advances.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ParameterError
        bad reference, unknown integrator, formulation or method.
    SimulationError
        numerical failure, with the time and the state.
    """
    require_rig(rig)
    if integrator not in INTEGRATORS:
        raise ParameterError(f"integrator = {integrator!r} is not known: choose one of "
                             + ", ".join(repr(k) for k in INTEGRATORS))
    form = _formulation(formulation)
    ref = as_reference(rig, reference)
    controller = PController() if controller is None else controller
    if not isinstance(controller, Controller):
        raise ParameterTypeError(f"controller = {controller!r:.60} must be a digtwin.control.Controller "
                                 "(e.g. digtwin.control.make_controller('feedforward'))")
    Ts = controller.sample_time(rig)
    inj = controller.injection(rig, ref)
    if inj is not None:
        inj = np.asarray(inj, float)
        if inj.shape != (ref.table.shape[0], 2) or not np.all(np.isfinite(inj)):
            raise ParameterError(f"controller injection must be a finite ({ref.table.shape[0]}, 2) array of currents")
        ref = ref.with_injection(wh=ref.table[:, 6] + inj[:, 0], wt=ref.table[:, 7] + inj[:, 1])
    t0 = ref.t0
    from ._args import divides, real, whole
    t_end = ref.t0 + ref.duration if t_end is None else real(t_end, "t_end", "s")
    if output_rate is None:
        # 1 kHz, or the controller's own rate where its period does not divide 1 ms
        output_rate = 1000.0 if divides(Ts, 1e-3) else 1.0 / Ts
    output_rate = real(output_rate, "output_rate", "Hz", 0.0, None, open_lo=True)
    if rtol is not None:
        rtol = real(rtol, "rtol", "-")
    if max_steps is not None:
        max_steps = whole(max_steps, "max_steps", 1)
    if progress is not None and not callable(progress):
        raise ParameterError(f"progress = {progress!r:.40} must be a callable progress(fraction), or None")
    if soil is not None and not hasattr(soil, "validate"):
        raise ParameterError(f"soil = {soil!r:.40} must be a digtwin.plant.soil.Soil (e.g. Soil.default()) or None")
    if initial is not None:
        if isinstance(initial, (str, bytes)) or not hasattr(initial, "__len__") or len(initial) != 2:
            raise ParameterError(f"initial = {initial!r:.40} must be the two piston positions (xp, xm) [m]")
        initial = (real(initial[0], "initial xp", "m"), real(initial[1], "initial xm", "m"))
    if not (np.isfinite(t_end) and t_end > t0):
        raise ParameterError(f"t_end = {t_end!r} s must be after the reference's start {t0:g} s")
    if not (np.isfinite(output_rate) and output_rate > 0):
        raise ParameterError(f"output_rate = {output_rate!r} Hz must be > 0")
    dt_out = 1.0 / output_rate
    if Ts > 0:
        rec_every = int(round(dt_out / Ts))
        if rec_every < 1 or abs(rec_every * Ts - dt_out) > 1e-9 * dt_out:
            raise ParameterError(f"the controller's sample time {Ts:g} s (controller.sample_time, --sample-time) "
                                 f"must divide the output interval {dt_out:g} s (output_rate = {output_rate:g} Hz): "
                                 f"record at the controller's own rate ({1.0 / Ts:.6g} Hz) or a whole fraction of it")
        T = Ts
    else:
        rec_every = 1
        T = dt_out
    # the periods that cover [t0, t_end]: the run ends at the first sample at or after
    # t_end (a 0.5 s reference at a 3 ms period runs 167 periods, to 0.501 s)
    n_int = periods(t_end - t0, T)
    t_run = t0 + n_int * T
    if n_int > MAX_INTERVALS:
        raise ParameterError(f"a {t_end - t0:.4g} s run at a {T:g} s controller period is {n_int:.3g} periods, over "
                             f"the {MAX_INTERVALS:.0e} a run may take (hours of computing): shorten the run or "
                             "lengthen the controller's sample time")
    if n_int < 1 or t_end - t0 < T * (1.0 - 1e-9):
        raise ParameterError(f"the run lasts {t_end - t0:.3g} s, shorter than one "
                             f"{'controller period' if Ts > 0 else 'output interval'} ({T:g} s): "
                             "give a reference (or t_end) at least that long")
    if n_int // rec_every < 1:
        raise ParameterError(f"output_rate = {output_rate:g} Hz records no sample after the start of the "
                             f"{t_end - t0:.4g} s run (its summary would rest on one sample): at least "
                             f"{1.0 / (t_end - t0):.3g} Hz, e.g. 1000 Hz")
    if rtol is not None and not (np.isfinite(rtol) and 0 < rtol < 1):
        raise ParameterError(f"rtol = {rtol!r} must be a relative tolerance in (0, 1), e.g. 1e-6")
    if rtol is not None and integrator == "scipy" and rtol < 100 * np.finfo(float).eps:
        raise ParameterError(f"rtol = {rtol:g} is below what SciPy's solvers take (100 x the machine epsilon, "
                             f"{100 * np.finfo(float).eps:.3g}): give at least that")
    check_allocation(n_int / rec_every + 1, record_columns(rig),
                     f"a {t_end - t0:.4g} s run recorded at {output_rate:g} Hz",
                     "shorten the run (its reference, t_end) or record it at a lower output_rate")
    P = pack(rig, soil=None if soil is None else soil.validate())
    C = controller.parameters(rig)
    code = controller.code
    y0 = None
    if initial is None:
        xp0, xm0, y0 = _equilibrium(rig, ref, formulation, P, form, C, code)
    else:
        xp0, xm0 = initial
    if y0 is None:
        y0 = initial_state(rig, xp0, xm0, formulation)
    holding = list(getattr(ref, "notes", ())) + _holding_warnings(rig, ref, y0[S_LOAD]) + _speed_warnings(rig, ref)
    for w in holding:
        warnings.warn(w, PhysicsWarning, stacklevel=2)
    cont = Ts == 0
    if state_scale is None:
        scale = _state_scale(rig)
    else:
        from ._args import real_array
        scale = real_array(state_scale, "state_scale", "-")
    if scale.shape != (state_count(rig),) or not np.all(np.isfinite(scale) & (scale > 0)):
        raise ParameterError(f"state_scale must be {state_count(rig)} positive numbers (one per state)")
    lugre = uses_lugre(rig)
    # the run's last instant is recorded even where the output stride does not divide the
    # run (a 7.059 s plan at 10 Hz ended at 7.000 s): it is the final state
    tail = n_int % rec_every != 0
    n_rec = n_int // rec_every + 1 + int(tail)
    out_t = np.empty(n_rec)
    out_y = np.empty((n_rec, y0.size))
    out_i = np.empty((n_rec, 6))
    out_t[0] = t0
    out_y[0] = y0
    out_i[0] = _control_eval(t0, y0, P, form, C, code, ref.table, ref.t0, ref.dt)
    wall = time.perf_counter()
    if integrator == "compiled":
        name = method or "abm2"
        if name not in METHODS:
            raise ParameterError(f"method = {name!r} is not known for the compiled integrator: "
                                 "choose one of " + ", ".join(repr(k) for k in METHODS))
        mcode, rtol_default = METHODS[name]
        rtol = rtol_default if rtol is None else float(rtol)
        atol = rtol * scale
        info = np.zeros(INFO_LEN)
        kernel = _integrate_lugre if lugre else _integrate
        y = y0.copy()
        h = min(T, 1e-4)
        chunk = max(rec_every, int(round(8.0 / T)) // rec_every * rec_every)   # 8 s per call
        adapting = controller.adapt_period > 0
        if adapting:          # the controller adapts its parameters from each period's record
            chunk = max(rec_every, int(round(controller.adapt_period / T)) // rec_every * rec_every)
        done = 0
        rec = 1
        budget = step_budget(n_int, T) if max_steps is None else int(max_steps)
        while done < n_int:
            n = min(chunk, n_int - done)
            rec = kernel(y, t0 + done * T, n, T, rec_every, P, form, C, code, ref.table,
                             ref.t0, ref.dt, cont, mcode, rtol, atol, h,
                             budget - int(info[3] + info[4]), out_t, out_y, out_i, rec, info)
            if info[0] != 0:
                _fail(info[1], y, {1: "step size underflow", 2: "non-finite state",
                                   3: f"more than max_steps = {budget} steps: too stiff for the "
                                      "explicit integrator; try integrator='scipy' (CLI: --integrator scipy)"}[int(info[0])])
            h = info[5]
            done += n
            if adapting and done < n_int:
                lo = max(0, rec - n // rec_every - 1)
                C = np.asarray(controller.adapt(rig, C.copy(), {
                    "t": out_t[lo:rec], "states": out_y[lo:rec], "currents": out_i[lo:rec, :2],
                    "pistons": out_i[lo:rec, 4:6] * C[C_XSCALE:C_XSCALE + 2]}), float)
            if progress is not None:
                progress(done / n_int)
        stats = {"nfev": int(info[2]), "nsteps": int(info[3]), "nreject": int(info[4])}
        if tail:
            out_t[rec] = t0 + n_int * T
            out_y[rec] = y
            out_i[rec] = _control_eval(out_t[rec], y, P, form, C, code, ref.table, ref.t0, ref.dt)
    else:
        from scipy.integrate._ivp.ivp import METHODS as _IVP
        if method is not None and method not in _IVP:
            raise ParameterError(f"method = {method!r} is not a solve_ivp method: choose one of "
                                 + ", ".join(repr(k) for k in _IVP))
        rtol = 1e-9 if rtol is None else float(rtol)
        stats = _run_scipy(_rhs_eval_lugre if lugre else _rhs_eval, y0, t0, n_int, T, rec_every, P,
                           form, C, code, ref, cont, rtol, rtol * scale, method or "Radau", out_t,
                           out_y, out_i, progress)
        name = method or "Radau"
    stats["wall_s"] = time.perf_counter() - wall
    if abs(t_run - t_end) > 1e-9 * max(1.0, abs(t_end)):
        holding = holding + [f"the run ends at {t_run:.6g} s, the first controller sample at or after the "
                             f"asked end {t_end:.6g} s (a {T:g} s period does not divide the {t_end - t0:.6g} s run)"]
    # the compiled kernel refuses every non-finite step itself (status 2); SciPy does not
    if integrator != "compiled" and not np.all(np.isfinite(out_y)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(out_y), axis=1))[0])
        _fail(out_t[bad], out_y[bad - 1], "non-finite state")
    if integrator == "compiled" and name == "abm2" and Ts == 0:
        name = "abm2 (heun-euler: a continuous controller changes the command within a step)"
    settings = {"integrator": integrator, "method": name, "formulation": formulation, "rtol": rtol,
                "warnings": holding, "current_limit_A": [float(C[6]), float(C[7])], "drive_reach": drive_reach(C),
                "sample_time_s": Ts, "output_rate_Hz": output_rate, "t_end_s": t_run,
                "controller": controller.describe(rig),
                "soil": None if soil is None else soil.describe()}
    return _assemble(rig, ref, out_t, out_y, out_i, P, form, settings, stats)


class PlantStepper:
    """The plant (or the closed loop) advanced one communication step at a time, its
    state kept between steps: what a co-simulation master (an FMU importer, a ROS node)
    drives. The same compiled kernel and plant as :func:`simulate`.

    Parameters
    ----------
    rig : Rig
    inputs : {"currents", "references"}
        "currents": the two valve currents [A] drive the plant directly (held over each
        step, limited to the rated current); "references": piston references [m] go
        to `controller` (default the rig's P controller) inside.
    initial : (xp, xm), optional
        piston positions at rest to start from [m]; default the start pose (4.17), and
        with "references" the loop's equilibrium there, as :func:`simulate` starts (a P
        loop holds a leaking, loaded tilt 2.35 mm short of its reference).
    method, rtol : as in :func:`simulate`; default Bogacki-Shampine 3(2), rtol 1e-6.

    ``step(h, u1, u2)`` advances by h [s]; ``outputs()`` gives the pistons, their
    velocities, the four chamber pressures and the end-effector (SI).
    """

    OUTPUTS = ("xp", "xm", "vp", "vm", "p1_h", "p2_h", "p1_t", "p2_t", "x_L", "y_L")

    def __init__(self, rig, inputs: str = "currents", controller: Controller | None = None, *,
                 initial=None, method: str = "bogacki-shampine", rtol: float | None = None):
        from .kinematics import start_pose
        require_rig(rig)
        if inputs not in ("currents", "references"):
            raise ParameterError(f"inputs = {inputs!r} must be 'currents' or 'references'")
        if method not in METHODS:
            raise ParameterError(f"method = {method!r} is not known: choose one of "
                                 + ", ".join(repr(k) for k in METHODS))
        if inputs == "currents":
            if controller is not None:
                raise ParameterError("inputs = 'currents' drives the valves directly: no controller")
            controller = PController(kp_horizontal=0.0, kp_tilt=0.0, sample_time=0.0)
        controller = PController() if controller is None else controller
        if not isinstance(controller, Controller):
            raise ParameterTypeError(f"controller = {controller!r:.60} must be a digtwin.control.Controller "
                                 "(e.g. digtwin.control.make_controller('feedforward'))")
        self.rig, self.inputs, self.controller = rig, inputs, controller
        self.Ts = controller.sample_time(rig)
        self._P = pack(rig)
        self._C = np.asarray(controller.parameters(rig), float)
        self._code = controller.code
        self._form = _formulation("two-chamber")
        from ._args import real_array
        if initial is None:
            xp0, xm0 = start_pose(rig)
        else:
            ini = real_array(initial, "initial", "m")
            if ini.shape != (2,):
                raise ParameterError(f"initial = {initial!r:.60} must be the two piston positions (xp, xm) [m]")
            xp0, xm0 = _within_strokes(rig, ini, "initial")
        self.y = initial_state(rig, float(xp0), float(xm0))
        if inputs == "references" and initial is None:
            # the loop at rest with its references at the start pose: where simulate starts
            from .reference import Reference
            held = Reference.step(rig, xp0=xp0, xm0=xm0, duration=1.0)
            try:
                xa, xb, y0 = _equilibrium(rig, held, "two-chamber", self._P, self._form, self._C, self._code)
                self.y = y0 if y0 is not None else initial_state(rig, xa, xb)
            except UnreachableError:
                pass                      # no equilibrium: at rest at the pose, as given
        for line in holding_check(rig, xp0, xm0):
            warnings.warn(f"PlantStepper starts where the rig cannot hold its load: {line}", PhysicsWarning,
                          stacklevel=2)
        self.t = 0.0
        self._mcode, rdef = METHODS[method]
        self._rtol = rdef if rtol is None else float(rtol)
        if not (np.isfinite(self._rtol) and 0 < self._rtol < 1):
            raise ParameterError(f"rtol = {rtol!r} must be a relative tolerance in (0, 1)")
        self._atol = self._rtol * _state_scale(rig)
        self._h = 1e-5
        self._kernel = _integrate_lugre if uses_lugre(rig) else _integrate
        self._rec = (np.empty(2), np.empty((2, self.y.size)), np.empty((2, 6)))
        self._info = np.zeros(INFO_LEN)

    def step(self, h: float, u1: float, u2: float) -> None:
        """Advance by `h` [s] with the inputs (currents [A] or references [m]) held."""
        from ._args import real
        h = real(h, "step size h", "s", 0.0, None, open_lo=True)
        unit = "A" if self.inputs == "currents" else "m"
        u = np.array([real(u1, "u1", unit), real(u2, "u2", unit)])
        if self.inputs == "references":
            u = _within_strokes(self.rig, u, "references (u1, u2)")
        else:                # limited to the rated current; far beyond it, a number in another unit
            for name, k, axis in (("u1", 0, "horizontal"), ("u2", 1, "tilt")):
                act = self.rig.actuator(axis)
                rated = act.valve.rated_current
                if abs(u[k]) > CURRENT_MARGIN * rated:
                    times = f"{abs(u[k]) / rated:.4g} times" if abs(u[k]) < 1e300 else "far beyond"   # no overflow
                    raise ParameterError(f"{name} = {u[k]:.4g} A is {times} the {axis} "
                                         f"valve's rated {rated * 1e3:.4g} mA; the valve drive limits a current to "
                                         f"the rated one, and takes one up to {CURRENT_MARGIN:g} times it: a current "
                                         "in mA given as A?")
        xp, xm = _pistons(self.y, self._P)[:2]
        table = np.zeros((2, 8))
        if self.inputs == "currents":
            table[:, 0], table[:, 1], table[:, 6], table[:, 7] = xp, xm, u[0], u[1]
        else:
            table[:, 0], table[:, 1] = u
        cont = self.Ts == 0
        if cont:
            # the plant's own time scale sets the integrator's steps, about one a millisecond:
            # a step is held to the run's limit of periods counted in milliseconds
            if h > MAX_INTERVALS * 1e-3:
                raise ParameterError(f"step size h = {h:g} s is over the {MAX_INTERVALS * 1e-3:g} s a step may take "
                                     f"({MAX_INTERVALS:.0e} intervals of 1 ms, the plant's time scale; hours of "
                                     "computing): take shorter steps")
            n, T = 1, h
        else:
            n = int(round(min(h / self.Ts, 1e18)))
            if n < 1 or abs(n * self.Ts - h) > 1e-9 * h:
                raise ParameterError(f"step size h = {h:g} s must be a multiple of the controller period "
                                     f"{self.Ts:g} s")
            if n > MAX_INTERVALS:
                raise ParameterError(f"step size h = {h:g} s is {n:.3g} controller periods of {self.Ts:g} s, over "
                                     f"the {MAX_INTERVALS:.0e} a run may take: take shorter steps")
            T = self.Ts
        out_t, out_y, out_i = self._rec
        info = self._info
        info[:] = 0.0
        self._kernel(self.y, self.t, n, T, n, self._P, self._form, self._C, self._code, table, self.t, h,
                     cont, self._mcode, self._rtol, self._atol, min(self._h, T), step_budget(n, T), out_t, out_y, out_i,
                     0, info)
        if info[0] != 0:
            _fail(info[1], self.y, {1: "step size underflow", 2: "non-finite state",
                                    3: "too many steps"}[int(info[0])])
        self._h = info[5] if info[5] > 0 else self._h
        self.t += h

    def outputs(self) -> dict:
        """``{name: value}`` for :attr:`OUTPUTS` at the current time (SI)."""
        o = _outputs(self.y[None, :], self._P, self._form)[0]
        y = self.y
        return {"xp": o[0], "xm": o[1], "vp": o[2], "vm": o[3], "p1_h": y[S_P1H], "p2_h": y[S_P2H],
                "p1_t": y[S_P1T], "p2_t": y[S_P2T], "x_L": o[4], "y_L": o[5]}


def _within_strokes(rig, x, name) -> np.ndarray:
    """Piston positions (xp, xm) [m] checked against the strokes."""
    from .units import show_outside
    for k, (a, stroke) in enumerate((("horizontal", rig.horizontal.cylinder.stroke),
                                     ("tilt", rig.tilt.cylinder.stroke))):
        if not 0.0 <= x[k] <= stroke:
            v, lo, hi = show_outside(float(x[k]), 0.0, stroke)
            raise ParameterError(f"{name}: the {a} piston at {v} m is outside its stroke [{lo}, {hi}] m")
    return x


def _speed_warnings(rig, ref) -> list[str]:
    """Where the reference asks a piston for more speed than its valve delivers without
    load at this supply (the valve will saturate and the piston lag)."""
    from .statics import max_speeds
    out = []
    for k, (a, vmax) in enumerate(zip(("horizontal", "tilt"), max_speeds(rig))):
        v = np.abs(ref.table[:, 2 + k])
        i = int(np.argmax(v))
        if v[i] > vmax * (1 + 1e-9):
            out.append(f"the reference asks the {a} piston for {v[i]:.4g} m/s at t = {ref.t0 + i * ref.dt:.3f} s, "
                       f"more than its valve delivers without load at this supply ({vmax:.4g} m/s): the valve will "
                       "saturate and the piston lag")
    return out


def _holding_warnings(rig, ref, load_mass) -> list[str]:
    """holding_check over the reference (up to 2000 of its rows, with the first and last)."""
    n = ref.table.shape[0]
    idx = np.unique(np.r_[np.linspace(0, n - 1, min(n, 2000)).astype(int), n - 1])
    t = ref.t0 + ref.dt * idx
    xp = np.clip(ref.table[idx, 0], 0.0, rig.horizontal.cylinder.stroke)
    xm = np.clip(ref.table[idx, 1], 0.0, rig.tilt.cylinder.stroke)
    def label(i):
        return f"t = {t[i]:.3f} s of the reference (xp = {xp[i] * 1e3:.1f} mm, xm = {xm[i] * 1e3:.1f} mm)"
    rows = "rows of the reference" if idx.size == n else f"rows of the reference checked, evenly spread over its {n}"
    try:
        return holding_check(rig, xp, xm, load_mass, label, rows)
    except UnreachableError:
        return []


def _fail(t, y, what):
    raise SimulationError(
        f"simulation failed at t = {t:.6f} s ({what}): x1 = {y[S_X1]:.6g} m, psi = {y[S_PSI]:.6g} rad, "
        f"dx1 = {y[S_DX1]:.6g} m/s, dpsi = {y[S_DPSI]:.6g} rad/s, spools = ({y[S_XVH]:.4g}, {y[S_XVT]:.4g}), "
        f"pressures = ({y[S_P1H] / BAR:.4g}, {y[S_P2H] / BAR:.4g}, {y[S_P1T] / BAR:.4g}, "
        f"{y[S_P2T] / BAR:.4g}) bar")


def _run_scipy(rhs_eval, y0, t0, n_int, T, rec_every, P, form, C, code, ref, cont, rtol, atol, method,
               out_t, out_y, out_i, progress):
    from scipy.integrate import solve_ivp
    cur = np.zeros(2)
    stats = {"nfev": 0, "nsteps": 0, "nreject": 0}

    def fun(t, y):
        return rhs_eval(t, y, P, form, C, code, ref.table, ref.t0, ref.dt, cont, cur)

    y = y0.copy()
    if cont:
        t_eval = t0 + T * np.arange(1, n_int + 1)
        sol = solve_ivp(fun, (t0, t0 + n_int * T), y, method=method, rtol=rtol, atol=atol,
                        t_eval=t_eval, dense_output=False)
        if not sol.success:
            raise SimulationError(f"simulation failed (solve_ivp: {sol.message}) at t = {sol.t[-1]:.6f} s")
        out_t[1:] = sol.t
        out_y[1:] = sol.y.T
        for i in range(1, out_t.size):
            out_i[i] = _control_eval(out_t[i], out_y[i], P, form, C, code, ref.table, ref.t0, ref.dt)
        stats["nfev"] = int(sol.nfev)
        return stats
    rec = 1
    for k in range(n_int):
        ta = t0 + k * T
        cur[:] = _control_eval(ta, y, P, form, C, code, ref.table, ref.t0, ref.dt)[:2]
        sol = solve_ivp(fun, (ta, ta + T), y, method=method, rtol=rtol, atol=atol)
        if not sol.success:
            raise SimulationError(f"simulation failed (solve_ivp: {sol.message}) at t = {ta:.6f} s")
        y = sol.y[:, -1].copy()
        stats["nfev"] += int(sol.nfev)
        if (k + 1) % rec_every == 0:
            out_t[rec] = ta + T
            out_y[rec] = y
            out_i[rec] = _control_eval(ta + T, y, P, form, C, code, ref.table, ref.t0, ref.dt)
            rec += 1
        if progress is not None and k % 1000 == 0:
            progress(k / n_int)
    if rec < out_t.size:                  # the run's last instant (see simulate)
        out_t[rec] = t0 + n_int * T
        out_y[rec] = y
        out_i[rec] = _control_eval(out_t[rec], y, P, form, C, code, ref.table, ref.t0, ref.dt)
    return stats


def _assemble(rig, ref, t, Y, I, P, form, settings, stats) -> SimulationResult:
    return SimulationResult(t, Y, I, rig, P, form, settings, stats)


# ---------------------------------------------------------------- many runs at once
#: columns of the per-run summary of :func:`simulate_batch`
BATCH_COLUMNS = ("status", "t_end", "max_error_p", "max_error_m", "rms_error_p", "rms_error_m",
                 "energy_supply", "peak_p1_h", "peak_p2_h", "peak_p1_t", "peak_p2_t",
                 "min_p1_h", "min_p2_h", "min_p1_t", "min_p2_t", "nsteps", "saturated_h", "saturated_t")
#: what a run's status code means
BATCH_STATUS = {0: "ok", 1: "step size underflow", 2: "non-finite state", 3: "too many steps",
                4: "could not start"}


@njit(cache=True)
def step_budget(n: int, T: float) -> int:
    """The compiled integrator's default step budget for `n` periods of `T` [s]: 1000
    steps per period or per millisecond of the run, whichever is more (the plant's own
    time scale sets the steps, about one per millisecond here, not the controller's:
    a 1 s period takes about as many steps per second as a 1 ms one). Compiled, so the
    batch kernel calls the same rule."""
    return int(1000 * n * max(1.0, T / 1e-3))


@njit(cache=True, parallel=True, error_model="numpy")
def _batch(Y0, Ps, Cs, code, refs, r0, rdt, cont, t0, T, n_int, chunk, method, rtol, Atol, h0, form, out):
    """Each run r from Y0[r] with parameters Ps[r], controller Cs[r] and reference
    refs[r or 0]; only the summary (BATCH_COLUMNS) is kept, in out[r]. Parallel over runs."""
    R = Y0.shape[0]
    ns = Y0.shape[1]
    for r in prange(R):
        y = Y0[r].copy()
        P = Ps[r]
        C = Cs[r]
        ir = np.int64(r) * np.int64(refs.shape[0] > 1)      # r, or 0 for a shared reference
        ref = refs[ir]
        atol = Atol[r]
        out_t = np.empty(chunk + 1)
        out_y = np.empty((chunk + 1, ns))
        out_i = np.empty((chunk + 1, 6))
        info = np.zeros(INFO_LEN)
        cur = np.zeros(2)
        rowbuf = np.zeros(12)
        xp, xm = _control(t0, y, P, form, C, code, ref, r0, rdt, rowbuf, cur)
        e0p = rowbuf[0] - xp
        e0m = rowbuf[1] - xm
        emp, emm = abs(e0p), abs(e0m)
        s2p, s2m = e0p * e0p, e0m * e0m
        cnt = 1
        pk = np.empty(4)
        mn = np.empty(4)
        for j in range(4):
            pk[j] = y[S_P1H + j]
            mn[j] = y[S_P1H + j]
        w0 = y[S_WSUP]
        sat_h, sat_t = 0, 0           # samples with the spool fully open (clipped at 1)
        short_h = _reach(C, 0) < 0.999
        short_t = _reach(C, 1) < 0.999
        done = 0
        h = h0
        status = 0
        while done < n_int:
            n = min(chunk, n_int - done)
            info[0] = 0.0
            rec = _integrate(y, t0 + done * T, n, T, 1, P, form, C, code, ref, r0, rdt, cont, method,
                             rtol, atol, h, step_budget(n, T), out_t, out_y, out_i, 0, info)
            for k in range(rec):
                ep = out_i[k, 2] - out_i[k, 4]
                em = out_i[k, 3] - out_i[k, 5]
                emp = max(emp, abs(ep))
                emm = max(emm, abs(em))
                s2p += ep * ep
                s2m += em * em
                cnt += 1
                for j in range(4):
                    pk[j] = max(pk[j], out_y[k, S_P1H + j])
                    mn[j] = min(mn[j], out_y[k, S_P1H + j])
                # fully open, or the law's current at its limit where that opens the valve less
                if abs(out_y[k, S_XVH]) >= 0.999 or (short_h and abs(out_i[k, 0]) >= 0.999 * C[6]):
                    sat_h += 1
                if abs(out_y[k, S_XVT]) >= 0.999 or (short_t and abs(out_i[k, 1]) >= 0.999 * C[7]):
                    sat_t += 1
            if info[0] != 0:
                status = int(info[0])
                break
            h = info[5]
            done += n
        out[r, 0] = status
        out[r, 1] = info[1] if status != 0 else t0 + n_int * T
        out[r, 2] = emp
        out[r, 3] = emm
        out[r, 4] = math.sqrt(s2p / cnt)
        out[r, 5] = math.sqrt(s2m / cnt)
        out[r, 6] = y[S_WSUP] - w0
        for j in range(4):
            out[r, 7 + j] = pk[j]
            out[r, 11 + j] = mn[j]
        out[r, 15] = info[3]
        out[r, 16] = sat_h / max(cnt - 1, 1)       # the share of the samples after the first, as simulate's
        out[r, 17] = sat_t / max(cnt - 1, 1)


_batch_lugre = variant(_batch, "_batch_lugre", _integrate=_integrate_lugre, _control=_control)


def simulate_batch(rigs, reference, controller: Controller | None = None, *, rtol: float | None = None,
                   method: str = "abm2", chunk_s: float = 1.0, initial=None, soil=None) -> dict:
    """Many closed-loop runs of one reference in one compiled call, parallel over the runs
    (numba ``prange``, one run per thread at a time), keeping only each run's summary.

    Every run is the run :func:`simulate` makes of its rig (the same kernel, steps and
    initial equilibrium), without the record: the result is ``{"columns":
    BATCH_COLUMNS, "data": (len(rigs), len(columns)) array, "status": [text per run],
    "reasons": [why a run failed, or ""], "warnings": [[what a run showed the oil or
    the supply could not hold: a chamber at the cavitation floor, above the supply], ...]}``
    with the max and RMS tracking errors [m] (at the 1 kHz samples), the energy drawn
    from the supply [J], the peak and minimum chamber pressures [Pa] and a status (0
    ok; otherwise the integrator's failure at ``t_end``) and the share of the run each
    valve was fully open (``saturated_h``, ``saturated_t``). Two-chamber formulation, a
    sampled controller without online adaptation; the rigs' friction laws must agree
    (smooth or LuGre)."""
    from ._args import require_rig
    from ._args import real, real_array
    from .rig import Rig
    if isinstance(rigs, Rig) or not hasattr(rigs, "__iter__") or isinstance(rigs, (str, bytes)):
        raise ParameterError(f"rigs = {rigs!r:.60} must be a list of Rigs (one Rig: [rig])")
    rigs = list(rigs)
    chunk_s = real(chunk_s, "chunk_s", "s", 0.0, None, open_lo=True)
    if initial is not None:
        ini = real_array(initial, "initial", "m")
        if ini.shape != (2,):
            raise ParameterError(f"initial = {initial!r:.60} must be the two piston positions (xp, xm) [m]")
        initial = (float(ini[0]), float(ini[1]))
    if soil is not None and not hasattr(soil, "validate"):
        raise ParameterError(f"soil = {soil!r:.40} must be a digtwin.plant.soil.Soil (e.g. Soil.default()) or None")
    if not rigs:
        raise ParameterError("rigs must hold at least one Rig")
    for k, r in enumerate(rigs):
        require_rig(r, f"rigs[{k}]")
    if method not in METHODS:
        raise ParameterError(f"method = {method!r} is not known: choose one of " + ", ".join(map(repr, METHODS)))
    lugre = {uses_lugre(r) for r in rigs}
    if len(lugre) > 1:
        raise ParameterError("simulate_batch: the rigs mix friction laws (smooth and LuGre): batch them apart")
    controller = PController() if controller is None else controller
    if not isinstance(controller, Controller):
        raise ParameterTypeError(f"controller = {controller!r:.60} must be a digtwin.control.Controller "
                                 "(e.g. digtwin.control.make_controller('feedforward'))")
    if controller.adapt_period > 0:
        raise ParameterError(f"simulate_batch: the {controller.name} controller adapts online between periods: "
                             "run it with simulate()")
    base = as_reference(rigs[0], reference)
    Ts = controller.sample_time(rigs[0])
    other = next((k for k, r in enumerate(rigs) if controller.sample_time(r) != Ts), None)
    if other is not None:          # one call steps every run at one period
        raise ParameterError(f"simulate_batch: rigs[{other}]'s controller runs every {controller.sample_time(rigs[other]):g} "
                             f"s, rigs[0]'s every {Ts:g} s: batch rigs of one controller period together")
    if Ts <= 0:
        raise ParameterError("simulate_batch needs a sampled controller (sample_time > 0)")
    mcode, rdef = METHODS[method]
    rtol = rdef if rtol is None else float(rtol)
    if not (np.isfinite(rtol) and 0 < rtol < 1):
        raise ParameterError(f"rtol = {rtol!r} must be a relative tolerance in (0, 1)")
    form = _formulation("two-chamber")
    refs, Y0, Ps, Cs, At = [], [], [], [], []
    reach = [(1.0, 1.0)] * len(rigs)
    reasons = [""] * len(rigs)
    soil = None if soil is None else soil.validate()
    for k, r in enumerate(rigs):
        ref = base
        try:
            inj = controller.injection(r, base)
            if inj is not None:
                inj = np.asarray(inj, float)
                ref = base.with_injection(wh=base.table[:, 6] + inj[:, 0], wt=base.table[:, 7] + inj[:, 1])
            P = pack(r, soil=soil)
            C = np.asarray(controller.parameters(r), float)
            reach[k] = drive_reach(C)
            y0 = None
            if initial is None:
                xp0, xm0, y0 = _equilibrium(r, ref, "two-chamber", P, form, C, controller.code)
            else:
                xp0, xm0 = initial
            if y0 is None:
                y0 = initial_state(r, xp0, xm0)
        except (ParameterError, UnreachableError) as exc:
            reasons[k] = f"could not start: {exc}"          # not run: its row says why
            continue
        Y0.append(y0)
        Ps.append(P)
        Cs.append(C)
        At.append(rtol * _state_scale(r))
        refs.append(ref.table)
    n_int = periods(base.duration, Ts)          # as simulate runs it: to the first sample at or after the end
    if n_int > MAX_INTERVALS:
        raise ParameterError(f"a {base.duration:.4g} s run at a {Ts:g} s controller period is {n_int:.3g} periods, "
                             f"over the {MAX_INTERVALS:.0e} a run may take: shorten the reference")
    t_run = base.t0 + n_int * Ts
    ends = ([f"the run ends at {t_run:.6g} s, the first controller sample at or after the reference's end "
             f"{base.t0 + base.duration:.6g} s (a {Ts:g} s period does not divide the {base.duration:.6g} s run)"]
            if abs(n_int * Ts - base.duration) > 1e-9 * max(1.0, base.duration) else [])
    chunk = max(1, int(round(chunk_s / Ts)))
    out = np.full((len(rigs), len(BATCH_COLUMNS)), np.nan)
    out[:, 0] = 4
    started = [k for k, why in enumerate(reasons) if not why]
    if started:
        shared = all(t is refs[0] or np.array_equal(t, refs[0]) for t in refs[1:])
        table = np.ascontiguousarray(np.stack(refs[:1] if shared else refs))
        ran = np.zeros((len(started), len(BATCH_COLUMNS)))
        kernel = _batch_lugre if lugre.pop() else _batch
        kernel(np.stack(Y0), np.stack(Ps), np.stack(Cs), controller.code, table, base.t0, base.dt, False, base.t0,
               Ts, n_int, chunk, mcode, rtol, np.stack(At), min(Ts, 1e-4), form, ran)
        out[started] = ran
    for k in started:
        if out[k, 0] != 0:
            reasons[k] = f"simulation failed at t = {out[k, 1]:.6f} s ({BATCH_STATUS[int(out[k, 0])]})"
    return {"columns": BATCH_COLUMNS, "data": out, "status": [BATCH_STATUS[int(s)] for s in out[:, 0]],
            "reasons": reasons, "warnings": [_batch_physics(rigs[k], out[k], reach[k]) + ends
                                             if k in started and out[k, 0] == 0 else [] for k in range(len(rigs))]}


def _saturated(actuator: str, share: float, reach: float) -> str:
    """The warning of a valve that could give no more: fully open, or (`reach` < 1) its
    drive at the law's current limit with the valve short of fully open."""
    if reach < 0.999:
        return (f"{actuator} valve drive saturated {100 * share:.0f} % of the run: the controller's current at its "
                f"limit opens the valve only {100 * reach:.0f} % (the valve's rated current or the amplifier's gain "
                "is not what the controller was built on)")
    return f"{actuator} valve saturated (fully open) {100 * share:.0f} % of the run"


def record_columns(rig) -> int:
    """Float64 columns a run's record takes per output sample: the state, the kernel's
    record (references, currents, pistons) and the named series."""
    return state_count(rig) + 7 + len(SERIES_UNITS)


def periods(duration: float, T: float) -> int:
    """The controller periods of `T` [s] that cover a run of `duration` [s]: the run ends
    at the first sample at or after its end (a 0.5 s reference at a 3 ms period runs
    167 periods, to 0.501 s)."""
    return int(np.ceil(min(duration / T, 1e18) - 1e-9))


def _batch_physics(rig, row, reach=(1.0, 1.0)) -> list[str]:
    """What a batch run's summary shows the oil or the supply could not hold: a chamber
    at the cavitation floor (within the choke's knee: the load sank, or the motion
    pulled oil faster than it could flow in), or above the supply pressure (the load
    drove oil back into it); and a valve fully open a tenth of the run or more, as
    :meth:`SimulationResult.physics` says it."""
    col = {c: i for i, c in enumerate(BATCH_COLUMNS)}
    sup, out = rig.supply, []
    floor = sup.cavitation_pressure + sup.cavitation_knee
    for a, ab in (("horizontal", "h"), ("tilt", "t")):
        lo = min(row[col[f"min_p1_{ab}"]], row[col[f"min_p2_{ab}"]])
        hi = max(row[col[f"peak_p1_{ab}"]], row[col[f"peak_p2_{ab}"]])
        if lo <= floor:
            out.append(f"a {a} chamber reached the cavitation floor ({lo / BAR:.2f} bar): the oil could not hold "
                       "the load or follow the motion")
        if hi > sup.pressure + sup.cavitation_knee:
            out.append(f"a {a} chamber rose to {hi / BAR:.1f} bar, above the {sup.pressure / BAR:.3g} bar supply: "
                       "the load drove oil back into it")
    for j, (a, ab) in enumerate((("horizontal", "h"), ("tilt", "t"))):
        if row[col[f"saturated_{ab}"]] >= 0.1:
            out.append(_saturated(a, row[col[f"saturated_{ab}"]], reach[j]))
    return out
