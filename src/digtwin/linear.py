r"""Linear models: the seed's transfer functions (2.22)-(2.32) from the physical
parameters at an operating point, and a numerical linearisation of the
nonlinear plant that they are checked against.

Small-signal model of one valve-controlled cylinder of dynamic mass M (the
other actuator held still) at an operating point with spool xv0, load pressure
Pl0, chamber volumes V1, V2 and velocity v0:

.. math::
    q_l = k_q x_v - k_c P_l,\qquad
    q_l = A s x + \frac{V_e}{E} s P_l + C_{ip} P_l,\qquad
    A P_l = M s^2 x + B s x

with the effective volume V_e = V1 V2 / (V1 + V2) (Vt/4 at mid-stroke with equal
chambers, as in (2.18)), B the slope of the friction law at v0. Eliminating Pl,

.. math::
    \frac{x}{x_v} = \frac{c_3}{s (c_4 s^2 + c_5 s + 1)},\quad
    c_3 = \frac{k_q A}{D},\ c_4 = \frac{V_e M}{E D},\ c_5 = \frac{K_{ce} M + B V_e / E}{D},\
    D = A^2 + K_{ce} B,\ K_{ce} = k_c + C_{ip}

so w0 = 1/sqrt(c4) and beta = c5 w0 / 2; with B = 0, Kce = 0 and V1 = V2 = Vt/2
this is (2.26) with (2.30). The pressure response (2.32) is
Pl/xv = c3 (M s + B) / (A (c4 s^2 + c5 s + 1)), c6 = c3 M / A (= kq M / A^2 for B Kce = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError
from .plant.params import (NSTATE, S_DPSI, S_DX1, S_P1H, S_P1T, S_P2H, S_P2T, S_PSI, S_X1,
                           S_XVH, S_XVT, pack, port_coefficient)
from .statics import dynamic_masses, static_forces

__all__ = ["TransferModel", "transfer_model", "Linearisation", "linearise", "ACTUATOR_STATES"]


def _f(dp, dp0):
    return dp / np.sqrt(np.sqrt(dp * dp + dp0 * dp0))


def _df(dp, dp0):
    r = dp * dp + dp0 * dp0
    return (0.5 * dp * dp + dp0 * dp0) / r ** 1.25


@dataclass(frozen=True)
class TransferModel:
    """The seed's transfer functions of one actuator at an operating point (SI).

    ``kq`` [m^3/s per unit spool], ``kc`` [m^3/(s Pa)], ``B`` friction slope [N s/m],
    ``M`` dynamic mass [kg], ``Ve`` effective volume [m^3]; ``c3`` [m/s per unit spool],
    ``c4`` [s^2], ``c5`` [s], ``c6`` [Pa s per unit spool], ``w0`` [rad/s], ``beta`` [-].
    """

    actuator: str
    xp: float
    xm: float
    area: float
    M: float
    Ve: float
    E: float
    kq: float
    kc: float
    leakage: float
    B: float
    c3: float
    c4: float
    c5: float
    c6: float
    w0: float
    beta: float

    def position_tf(self):
        """x/xv (2.26) as a scipy.signal.TransferFunction [m per unit spool]."""
        from scipy import signal
        return signal.TransferFunction([self.c3], [self.c4, self.c5, 1.0, 0.0])

    def pressure_tf(self):
        """Pl/xv (2.32) as a scipy.signal.TransferFunction [Pa per unit spool]."""
        from scipy import signal
        return signal.TransferFunction([self.c3 * self.M / self.area, self.c3 * self.B / self.area],
                                       [self.c4, self.c5, 1.0])

    def frequency_response(self, w):
        """Complex x/xv at angular frequencies `w` [rad/s]."""
        s = 1j * np.asarray(w, float)
        return self.c3 / (s * (self.c4 * s * s + self.c5 * s + 1.0))


def transfer_model(rig, actuator: str, xp: float | None = None, xm: float | None = None, *,
                   spool: float = 0.0, velocity: float = 0.0, side: str = "mean",
                   load_mass: float | None = None) -> TransferModel:
    """The transfer functions (2.26), (2.32) of `actuator` at a pose from the physical
    parameters.

    The operating point holds the pose statically with p1 + p2 = Ps + Pr. With the
    spool centred the critical-centre valve's flow gain differs for opening either
    way when the chambers are loaded; ``side`` = "mean" (default, what a symmetric
    small signal sees), "+" or "-". Default pose: both pistons at mid-stroke.
    """
    act = rig.actuator(actuator)
    xp = rig.horizontal.cylinder.stroke / 2 if xp is None else float(xp)
    xm = rig.tilt.cylinder.stroke / 2 if xm is None else float(xm)
    if side not in ("mean", "+", "-"):
        raise ParameterError(f"side = {side!r} must be 'mean', '+' or '-'")
    cyl, valve, fr = act.cylinder, act.valve, act.friction
    fh, ft = static_forces(rig, xp, xm, load_mass)
    Mp, Mm = dynamic_masses(rig, xp, xm, load_mass)
    F, M, x = (fh, Mp, xp) if actuator == "horizontal" else (ft, Mm, xm)
    A = cyl.area
    ps, pr = rig.supply.pressure, rig.supply.return_pressure
    p1 = 0.5 * (ps + pr) + 0.5 * F / A
    p2 = 0.5 * (ps + pr) - 0.5 * F / A
    K = port_coefficient(valve)
    dp0 = valve.transition_pressure
    # load flow ql = (q1 - q2)/2 and its slopes
    plus = 0.5 * K * (_f(ps - p1, dp0) + _f(p2 - pr, dp0))
    minus = 0.5 * K * (_f(p1 - pr, dp0) + _f(ps - p2, dp0))
    if spool > 0 or side == "+":
        kq = plus
    elif spool < 0 or side == "-":
        kq = minus
    else:
        kq = 0.5 * (plus + minus)
    xv = min(1.0, abs(spool))
    # dql/dPl with dp1 = dPl/2, dp2 = -dPl/2
    if spool > 0:
        kc = 0.25 * K * xv * (_df(ps - p1, dp0) + _df(p2 - pr, dp0))
    elif spool < 0:
        kc = 0.25 * K * xv * (_df(p1 - pr, dp0) + _df(ps - p2, dp0))
    else:
        kc = 0.0
    eps = fr.smoothing
    B = fr.viscous + fr.coulomb * (2 / np.pi) * eps / (1 + (eps * velocity) ** 2)
    if fr.stribeck_force > 0:
        r = velocity / fr.stribeck_velocity
        sgn = (2 / np.pi) * np.arctan(eps * velocity)
        B += fr.stribeck_force * np.exp(-r * r) * ((2 / np.pi) * eps / (1 + (eps * velocity) ** 2)
                                                   - 2 * r / fr.stribeck_velocity * sgn)
    V1 = cyl.dead_volume_1 + A * x
    V2 = cyl.dead_volume_2 + A * (cyl.stroke - x)
    Ve = V1 * V2 / (V1 + V2)
    E = rig.supply.bulk_modulus
    Kce = kc + cyl.leakage
    D = A * A + Kce * B
    c3 = kq * A / D
    c4 = Ve * M / (E * D)
    c5 = (Kce * M + B * Ve / E) / D
    w0 = 1.0 / np.sqrt(c4)
    return TransferModel(actuator, xp, xm, A, float(M), Ve, E, kq, kc, cyl.leakage, B, c3, c4, c5,
                         c3 * M / A, float(w0), float(0.5 * c5 * w0))


#: the reduced state of a linearisation: mechanism and pressures (spools are inputs)
_RED = (S_X1, S_PSI, S_DX1, S_DPSI, S_P1H, S_P2H, S_P1T, S_P2T)
#: which reduced states belong to which actuator's hydraulics
ACTUATOR_STATES = {"horizontal": (4, 5), "tilt": (6, 7)}


@dataclass(frozen=True)
class Linearisation:
    """dz/dt = A z + B u, y = C z: z the mechanism and pressure states (``_RED``),
    u the two spool positions, y the two piston positions (SI)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    y0: np.ndarray

    def modes(self):
        """Oscillatory modes as a list of dicts: w0 [rad/s], damping [-], and the
        actuator whose pressures take part most (by eigenvector weight)."""
        lam, vec = np.linalg.eig(self.A)
        out = []
        for i, l in enumerate(lam):
            if l.imag <= 1e-9:
                continue
            v = np.abs(vec[:, i])
            weights = {a: float(np.sum(v[list(idx)] ** 2)) for a, idx in ACTUATOR_STATES.items()}
            out.append({"w0": float(abs(l)), "damping": float(-l.real / abs(l)),
                        "actuator": max(weights, key=weights.get), "eigenvalue": complex(l)})
        return sorted(out, key=lambda m: m["w0"])

    def mode(self, actuator: str) -> dict:
        """The oscillatory mode dominated by `actuator`'s hydraulics."""
        ms = [m for m in self.modes() if m["actuator"] == actuator]
        if not ms:
            raise ParameterError(f"no oscillatory mode of the {actuator} actuator at this operating point")
        return ms[0]

    def frequency_response(self, w):
        """Complex piston/spool responses, shape (len(w), 2, 2) [m per unit spool]."""
        w = np.asarray(w, float)
        n = self.A.shape[0]
        out = np.empty((w.size, 2, 2), complex)
        for k, wk in enumerate(w):
            out[k] = self.C @ np.linalg.solve(1j * wk * np.eye(n) - self.A, self.B)
        return out


def linearise(rig, xp: float | None = None, xm: float | None = None, *,
              formulation: str = "two-chamber", load_mass: float | None = None,
              spool=(0.0, 0.0)) -> Linearisation:
    """Numerical linearisation of the nonlinear plant (central differences of the
    compiled right-hand side) at rest at a pose, pressures holding it, spools at
    `spool` (default centred; their slopes there are the mean of both sides)."""
    from .plant.model import mechanism, plant_rhs
    from .simulate import _formulation, initial_state
    form = _formulation(formulation)
    if formulation != "two-chamber":
        raise ParameterError("linearise supports formulation = 'two-chamber'")
    for a in ("horizontal", "tilt"):
        if rig.actuator(a).friction.law != "smooth":
            raise ParameterError(f"linearise supports {a}.friction.law = 'smooth' (at rest the LuGre "
                                 "bristles stick: there is no single linear model)")
    xp = rig.horizontal.cylinder.stroke / 2 if xp is None else float(xp)
    xm = rig.tilt.cylinder.stroke / 2 if xm is None else float(xm)
    y0 = initial_state(rig, xp, xm, formulation, load_mass)
    y0[S_XVH], y0[S_XVT] = spool
    P = pack(rig, load_mass)
    dy = np.empty(NSTATE)

    def f(y):
        plant_rhs(0.0, y, y[S_XVH], y[S_XVT], P, form, 0.0, 0.0, dy)
        return dy[list(_RED)].copy()

    scale = np.array([1e-7, 1e-7, 1e-6, 1e-6, 1.0, 1.0, 1.0, 1.0])
    n = len(_RED)
    A = np.empty((n, n))
    for j, sj in enumerate(_RED):
        yp, ym = y0.copy(), y0.copy()
        yp[sj] += scale[j]
        ym[sj] -= scale[j]
        A[:, j] = (f(yp) - f(ym)) / (2 * scale[j])
    B = np.empty((n, 2))
    for j, sj in enumerate((S_XVH, S_XVT)):
        yp, ym = y0.copy(), y0.copy()
        yp[sj] += 1e-6
        ym[sj] -= 1e-6
        B[:, j] = (f(yp) - f(ym)) / 2e-6
    Cm = np.zeros((2, n))
    for j, sj in enumerate(_RED[:2]):
        yp, ym = y0.copy(), y0.copy()
        yp[sj] += 1e-7
        ym[sj] -= 1e-7
        a = mechanism(yp[S_X1], yp[S_PSI], 0.0, 0.0, P)
        b = mechanism(ym[S_X1], ym[S_PSI], 0.0, 0.0, P)
        Cm[:, j] = [(a[0] - b[0]) / 2e-7, (a[1] - b[1]) / 2e-7]
    return Linearisation(A, B, Cm, y0)
