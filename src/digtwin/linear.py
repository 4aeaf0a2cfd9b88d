r"""Linear models: the seed's transfer functions (2.22)-(2.32) from the physical
parameters at an operating point, and a numerical linearisation of the
nonlinear plant that they are checked against.

Small-signal model of one valve-controlled cylinder of dynamic mass M (the
other actuator held still) at an operating point with spool xv0, load pressure
Pl0, chamber volumes V1, V2 and velocity v0:

.. math::
    q_l = k_q x_v - k_c P_l,\qquad
    q_l = A s x + \frac{V_e}{E} s P_l + C_{ip} P_l,\qquad
    A P_l = M s^2 x + B s x + K x

with the effective volume V_e = V1 V2 / (V1 + V2) (Vt/4 at mid-stroke with equal
chambers, as in (2.18)), B the friction's damping and K its stiffness: at rest the
seals' presliding spring and damping (LuGre sigma0 and sigma1 + Cv), while sliding
the slope of the friction law and K = 0. Eliminating Pl,

.. math::
    \frac{x}{x_v} = \frac{c_3}{c_4 s^3 + c_5 s^2 + s + c_0},\quad
    c_3 = \frac{k_q A}{D},\ c_4 = \frac{V_e M}{E D},\ c_5 = \frac{K_{ce} M + B V_e / E}{D},\
    c_0 = \frac{K_{ce} K}{D},\ D = A^2 + K_{ce} B + \frac{V_e K}{E},\ K_{ce} = k_c + C_{ip}

With K = 0 (sliding) c0 = 0 and this is the seed's (2.26), x/xv = c3 / (s (c4 s^2 +
c5 s + 1)), w0 = 1/sqrt(c4), beta = c5 w0 / 2; with B = 0, Kce = 0 and V1 = V2 = Vt/2
it is (2.26) with (2.30). A seal spring stiffens the actuator (w0^2 = (E A^2 / Ve +
K) / M without leakage) and, with leakage, turns the integrator into a slow real
pole: a force held by the bristles bleeds off through the leak. The pressure
response (2.32) is Pl/xv = c3 (M s^2 + B s + K) / (A (c4 s^3 + c5 s^2 + s + c0)),
c6 = c3 M / A.
"""

from __future__ import annotations

from dataclasses import dataclass

import warnings

import numpy as np

from .errors import ParameterError, PhysicsWarning
from .plant.params import (S_DPSI, S_DX1, S_P1H, S_P1T, S_P2H, S_P2T, S_PSI, S_X1, S_XVH,
                           S_XVT, S_ZH, S_ZT, land_flow, pack, port_coefficient, uses_lugre)
from .operating import holding_spools  # noqa: F401 - holding_spools is part of this module's API
from .statics import dynamic_masses, static_forces

__all__ = ["TransferModel", "transfer_model", "friction_slopes", "holding_spools", "Linearisation",
           "linearise", "linearise_along", "ACTUATOR_STATES", "HOLD"]


def _df(dp, dp0):
    r = dp * dp + dp0 * dp0
    return (0.5 * dp * dp + dp0 * dp0) / r ** 1.25


@dataclass(frozen=True)
class TransferModel:
    """The seed's transfer functions of one actuator at an operating point (SI).

    ``kq`` [m^3/s per unit spool], ``kc`` [m^3/(s Pa)], ``B`` friction damping [N s/m],
    ``K`` the seals' presliding stiffness [N/m] (0 while sliding), ``M`` dynamic mass
    [kg], ``Ve`` effective volume [m^3]; ``c3`` [m/s per unit spool], ``c4`` [s^2],
    ``c5`` [s], ``c0`` [-] (0 without a seal spring: (2.26) exactly), ``c6`` [Pa s per
    unit spool]; ``w0`` [rad/s], ``beta`` [-] of the oscillatory pair and ``pole``
    [rad/s] the slow real pole a seal spring and leakage make (0: the integrator of
    (2.26)); ``regime``: "presliding" (at rest) or "sliding".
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
    K: float
    c3: float
    c4: float
    c5: float
    c0: float
    c6: float
    w0: float
    beta: float
    pole: float
    regime: str

    def _den(self):
        return [self.c4, self.c5, 1.0, self.c0]

    def position_tf(self):
        """x/xv as a scipy.signal.TransferFunction [m per unit spool]:
        c3 / (c4 s^3 + c5 s^2 + s + c0), (2.26) when c0 = 0."""
        from scipy import signal
        return signal.TransferFunction([self.c3], self._den())

    def pressure_tf(self):
        """Pl/xv (2.32) as a scipy.signal.TransferFunction [Pa per unit spool]:
        c3 (M s^2 + B s + K) / (A (c4 s^3 + c5 s^2 + s + c0))."""
        from scipy import signal
        num = np.array([self.M, self.B, self.K]) * self.c3 / self.area
        return signal.TransferFunction(num, self._den())

    def frequency_response(self, w):
        """Complex x/xv at angular frequencies `w` [rad/s]."""
        s = 1j * np.asarray(w, float)
        return self.c3 / (((self.c4 * s + self.c5) * s + 1.0) * s + self.c0)

    def coefficients(self) -> dict:
        """Numerators and denominators (highest power first, SI) of x/xv and Pl/xv."""
        return {"position": {"num": [self.c3], "den": self._den()},
                "pressure": {"num": list(np.array([self.M, self.B, self.K]) * self.c3 / self.area),
                             "den": self._den()}}

    def to_control(self, output: str = "position"):
        """x/xv (``output="position"``, m per unit spool) or Pl/xv (``"pressure"``, Pa per
        unit spool) as a python-control TransferFunction (``pip install digtwin[control]``)."""
        ct = _control()
        if output not in ("position", "pressure"):
            raise ParameterError(f"output = {output!r} must be 'position' or 'pressure'")
        c = self.coefficients()[output]
        return ct.tf(c["num"], c["den"], inputs="spool", outputs=output,
                     name=f"{self.actuator}_{output}")


def _factor(c4, c5, c0):
    """w0, beta of the oscillatory pair and the slow real pole of c4 s^3 + c5 s^2 + s + c0
    (with c0 = 0: the pair of c4 s^2 + c5 s + 1 and the integrator)."""
    if c0 == 0.0:
        w0 = 1.0 / np.sqrt(c4)
        return float(w0), float(0.5 * c5 * w0), 0.0
    r = np.roots([c4, c5, 1.0, c0])
    real = np.sort(r[np.abs(r.imag) <= 1e-9 * np.abs(r)].real)
    pole = float(-real[-1])                    # the slowest real root
    rest = np.delete(r, int(np.argmin(np.abs(r - real[-1]))))
    w0 = float(np.sqrt(abs(rest[0] * rest[1])))
    beta = float(-np.sum(rest).real / (2.0 * w0))
    return w0, beta, pole


def friction_slopes(rig, actuator: str, velocity: float = 0.0):
    """Small-signal friction ``(B, K)`` [N s/m, N/m] of `actuator` at `velocity`.

    At rest (velocity 0) the seals are in presliding: the LuGre bristles act as a spring
    sigma0 with damping sigma1 + Cv, whatever law the time simulation uses for sliding
    (the smooth law's slope at rest, (2/pi) eps Fc, is a regularisation: 30 kN s/m on
    the horizontal actuator, which would pass for damping the rig does not have). While
    sliding, the slope of the rig's sliding law at that speed, and no spring.
    """
    fr = rig.actuator(actuator).friction
    if velocity == 0.0:
        if fr.coulomb <= 0.0:              # no Coulomb friction: no seals that stick
            return fr.viscous, 0.0
        return fr.bristle_damping + fr.viscous, fr.bristle_stiffness
    B = fr.viscous
    r = velocity / fr.stribeck_velocity
    if fr.law == "smooth":
        eps = fr.smoothing
        sgn = (2 / np.pi) * np.arctan(eps * velocity)
        dsgn = (2 / np.pi) * eps / (1 + (eps * velocity) ** 2)
        B += fr.coulomb * dsgn
        if fr.stribeck_force > 0:
            B += fr.stribeck_force * np.exp(-r * r) * (dsgn - 2 * r / fr.stribeck_velocity * sgn)
    elif fr.stribeck_force > 0:                     # LuGre steady sliding: g(v) sgn(v) + Cv v
        B += -fr.stribeck_force * np.exp(-r * r) * 2 * r / fr.stribeck_velocity * np.sign(velocity)
    return float(B), 0.0


HOLD = "hold"


def _physics_warnings(rig, xp, xm, load_mass) -> None:
    """A PhysicsWarning where the supply cannot hold the load at the operating point:
    the model is of a pose the rig cannot keep (its load sinks)."""
    from .statics import holding_check
    for line in holding_check(rig, xp, xm, load_mass):
        warnings.warn(f"linear model at an operating point the rig cannot hold: {line}", PhysicsWarning, stacklevel=3)


def transfer_model(rig, actuator: str, xp: float | None = None, xm: float | None = None, *,
                   spool=HOLD, velocity: float = 0.0, side: str = "mean",
                   load_mass: float | None = None) -> TransferModel:
    """The transfer functions (2.26), (2.32) of `actuator` at a pose from the physical
    parameters.

    The operating point holds the pose statically with p1 + p2 = Ps + Pr, the spool at
    `spool`: by default ("hold") the opening that feeds the leakage under the static load
    (:func:`holding_spools`), whose flow-pressure coefficient kc adds to the leakage's
    damping. With the spool centred the critical-centre valve's flow gain differs for
    opening either way when the chambers are loaded; ``side`` = "mean" (default, what a
    symmetric small signal sees), "+" or "-". Default pose: both pistons at mid-stroke. At rest
    (`velocity` 0) the friction is the seals' presliding spring and damping, see
    :func:`friction_slopes`; the spring K adds to the oil's and, with leakage, turns the
    integrator of (2.26) into a slow real pole:

    .. math:: \frac{x}{x_v} = \frac{k_q A}{\frac{V_e M}{E} s^3 + (K_{ce} M + \frac{V_e B}{E}) s^2
              + (A^2 + K_{ce} B + \frac{V_e K}{E}) s + K_{ce} K}
    """
    from ._args import real, require_rig
    require_rig(rig)
    act = rig.actuator(actuator)
    xp = rig.horizontal.cylinder.stroke / 2 if xp is None else real(xp, "xp", "m")
    xm = rig.tilt.cylinder.stroke / 2 if xm is None else real(xm, "xm", "m")
    vmax = act.max_speed
    velocity = real(velocity, "velocity", "m/s", -vmax, vmax)     # what the valve can give at no load
    if side not in ("mean", "+", "-"):
        raise ParameterError(f"side = {side!r} must be 'mean', '+' or '-'")
    cyl, valve = act.cylinder, act.valve
    if isinstance(spool, str):
        if spool != HOLD:
            raise ParameterError(f"spool = {spool!r} must be an opening in [-1, 1] or {HOLD!r}")
        spool = holding_spools(rig, xp, xm, load_mass)[0 if actuator == "horizontal" else 1]
    else:
        spool = real(spool, "spool", "-", -1.0, 1.0)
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
    plus = 0.5 * K * (land_flow(ps - p1, dp0) + land_flow(p2 - pr, dp0))
    minus = 0.5 * K * (land_flow(p1 - pr, dp0) + land_flow(ps - p2, dp0))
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
    B, Ks = friction_slopes(rig, actuator, velocity)
    V1 = cyl.dead_volume_1 + A * x
    V2 = cyl.dead_volume_2 + A * (cyl.stroke - x)
    for k, V, dead in ((1, V1, cyl.dead_volume_1), (2, V2, cyl.dead_volume_2)):
        if not V > 0.0:
            raise ParameterError(f"{actuator} chamber {k} holds no oil at {'xp' if actuator == 'horizontal' else 'xm'} = "
                                 f"{x * 1e3:.1f} mm ({actuator}.cylinder.dead_volume_{k} = {dead * 1e3:g} l): the oil "
                                 "spring is infinitely stiff, there is no linear model; give a pose inside the stroke "
                                 "or a dead volume > 0")
    Ve = V1 * V2 / (V1 + V2)
    E = rig.supply.bulk_modulus
    Kce = kc + cyl.leakage
    D = A * A + Kce * B + Ve * Ks / E
    c3 = kq * A / D
    c4 = Ve * M / (E * D)
    c5 = (Kce * M + B * Ve / E) / D
    c0 = Kce * Ks / D
    w0, beta, pole = _factor(c4, c5, c0)
    _physics_warnings(rig, xp, xm, load_mass)
    if c3 <= 0:
        warnings.warn(f"the {actuator} flow gain at xp = {xp * 1e3:.1f} mm, xm = {xm * 1e3:.1f} mm is not positive "
                      f"(c3 = {c3:.4g} m/s): the valve cannot move the piston against this load; the linear model "
                      "describes no working actuator", PhysicsWarning, stacklevel=2)
    return TransferModel(actuator, xp, xm, A, float(M), Ve, E, kq, kc, cyl.leakage, float(B), float(Ks),
                         c3, c4, c5, c0, c3 * M / A, w0, beta, pole,
                         "presliding" if velocity == 0.0 else "sliding")


#: the reduced state of a linearisation: mechanism and pressures (spools are inputs), and
#: with the seals in presliding the two bristle deflections
_RED = (S_X1, S_PSI, S_DX1, S_DPSI, S_P1H, S_P2H, S_P1T, S_P2T)
_RED_SEALS = _RED + (S_ZH, S_ZT)
#: which reduced states belong to which actuator's hydraulics
ACTUATOR_STATES = {"horizontal": (4, 5), "tilt": (6, 7)}
#: how near an end of its stroke a piston may be linearised [m]: the derivatives'
#: differences reach 0.1 um (in x1 and psi) and must not straddle the end stop's kink
END_STOP_ZONE = 1e-6
#: how friction enters a linearisation at rest
FRICTION_MODES = ("presliding", "law")


@dataclass(frozen=True)
class Linearisation:
    """dz/dt = A z + B u, y = C z: z the mechanism and pressure states (``_RED``, and
    the bristle deflections in presliding), u the two spool positions, y the two piston
    positions (SI)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    y0: np.ndarray
    friction: str = "presliding"
    t: float | None = None          #: the instant of a trajectory it was taken at (None: at rest)

    def modes(self):
        """Oscillatory modes as a list of dicts: w0 [rad/s], damping [-], each
        actuator's `share` of the mode's pressure motion (eigenvector weight), and the
        `actuator` it belongs to. One mode per actuator, paired by the largest shares
        first: where the two hydraulic modes couple strongly (the horizontal piston far
        out, 217 and 301 rad/s at xp = 0.3 m) both may lean to the tilt's pressures, and
        the horizontal's is still the one with more of its own; any further mode is
        `assigned` False, labelled by its larger share."""
        lam, vec = np.linalg.eig(self.A)
        out = []
        for i, l in enumerate(lam):
            if l.imag <= 1e-9:
                continue
            v = np.abs(vec[:, i])
            weights = {a: float(np.sum(v[list(idx)] ** 2)) for a, idx in ACTUATOR_STATES.items()}
            total = sum(weights.values()) or 1.0
            share = {a: w / total for a, w in weights.items()}
            out.append({"w0": float(abs(l)), "damping": float(-l.real / abs(l)), "share": share,
                        "actuator": max(share, key=share.get), "assigned": False, "eigenvalue": complex(l)})
        out.sort(key=lambda m: m["w0"])
        pairs = sorted(((m["share"][a], -k, a) for k, m in enumerate(out) for a in ACTUATOR_STATES), reverse=True)
        taken = set()
        for _, k, a in pairs:
            m = out[-k]
            if a in taken or m["assigned"]:
                continue
            m["actuator"], m["assigned"] = a, True
            taken.add(a)
        return out

    def mode(self, actuator: str) -> dict:
        """The oscillatory mode of `actuator`'s hydraulics (see :meth:`modes`)."""
        ms = [m for m in self.modes() if m["actuator"] == actuator and m["assigned"]]
        if not ms:
            raise ParameterError(f"no oscillatory mode of the {actuator} actuator at this operating point")
        return ms[0]

    @property
    def D(self) -> np.ndarray:
        """The feedthrough: none (2 x 2 zeros)."""
        return np.zeros((self.C.shape[0], self.B.shape[1]))

    def to_control(self):
        """dz/dt = A z + B u, y = C z as a python-control StateSpace (inputs: the two
        spools, outputs: the two pistons [m]; ``pip install digtwin[control]``)."""
        ct = _control()
        return ct.ss(self.A, self.B, self.C, self.D, inputs=["spool_h", "spool_t"], outputs=["xp", "xm"])

    def as_dict(self) -> dict:
        """A, B, C, D (lists of rows, SI) and the operating point."""
        return {"A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(), "D": self.D.tolist(),
                "inputs": ["spool_h", "spool_t"], "outputs": ["xp [m]", "xm [m]"], "friction": self.friction,
                "t": self.t}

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
              spool=HOLD, friction: str = "presliding") -> Linearisation:
    """Numerical linearisation of the nonlinear plant (central differences of the
    compiled right-hand side) at rest at a pose, pressures holding it, spools at
    `spool`: by default ("hold") the openings that feed the leakage under the static
    load (:func:`holding_spools`); centred spools' slopes are the mean of both sides.

    friction : {"presliding", "law"}
        "presliding" (default): the seals at rest are the LuGre bristles, relaxed, with
        the rig's sigma0, sigma1 (a spring and a damper, as :func:`transfer_model`),
        whatever law the rig simulates sliding with; "law": the rig's own law at rest
        (for the smooth law, its slope (2/pi) eps Fc, a regularisation). An actuator without
    Coulomb friction has no seals that stick: its friction is viscous either way.
    """
    from ._args import real, require_rig
    from .operating import formulation_code as _formulation, initial_state
    require_rig(rig)
    form = _formulation(formulation)
    if formulation != "two-chamber":
        raise ParameterError(f"formulation = {formulation!r}: linearise supports 'two-chamber' only (the seed's "
                             "load-pressure model has no chamber pressures to linearise about)")
    if friction not in FRICTION_MODES:
        raise ParameterError(f"friction = {friction!r} is not known: choose one of "
                             + ", ".join(repr(f) for f in FRICTION_MODES))
    if friction == "presliding":
        stick = {f"{a}.friction.law": "lugre" for a in ("horizontal", "tilt")
                 if rig.actuator(a).friction.coulomb > 0.0}
        if stick:
            rig = rig.with_overrides(stick, source="linearisation at rest: presliding seals")
    lugre = uses_lugre(rig)
    red = _RED_SEALS if lugre else _RED
    xp = rig.horizontal.cylinder.stroke / 2 if xp is None else real(xp, "xp", "m")
    xm = rig.tilt.cylinder.stroke / 2 if xm is None else real(xm, "xm", "m")
    for name, x, a in (("xp", xp, "horizontal"), ("xm", xm, "tilt")):
        stroke = rig.actuator(a).cylinder.stroke
        if min(abs(x), abs(x - stroke)) < END_STOP_ZONE:
            raise ParameterError(f"{name} = {x:g} m is at the {a} piston's end stop (within "
                                 f"{END_STOP_ZONE * 1e6:g} um of 0 or {stroke:g} m): a linearisation there is of "
                                 "the stop's contact, not of the oil column; choose a pose inside the stroke")
    y0 = initial_state(rig, xp, xm, formulation, load_mass)
    _physics_warnings(rig, xp, xm, load_mass)
    if isinstance(spool, str):
        if spool != HOLD:
            raise ParameterError(f"spool = {spool!r} must be two openings in [-1, 1] or {HOLD!r}")
        spool = holding_spools(rig, xp, xm, load_mass)
    y0[S_XVH], y0[S_XVT] = spool
    return _linearise_at(rig, y0, pack(rig, load_mass), form, red, lugre, friction)


def linearise_along(rig, result, times=None, *, every: float | None = None) -> list[Linearisation]:
    """State-space models of the nonlinear plant along a simulated run: at each of
    `times` [s] (default every `every` s of the run) the plant linearised about the
    recorded state (moving, loaded, the spools where they were), inputs the spools.
    The friction is the rig's own law there (sliding or not). ``result``: a
    :class:`digtwin.simulate.SimulationResult` of `rig`'s two-chamber model (of this
    rig: another rig's run is refused). A run the oil or the supply could not hold (a
    chamber at the cavitation floor, above the supply) raises a PhysicsWarning: its
    models are of states the rig passed through without holding them."""
    from ._args import real, real_array, require_rig
    from .budget import check_allocation
    from .operating import formulation_code as _formulation
    require_rig(rig)
    if not hasattr(result, "settings") or not hasattr(result, "states"):
        raise ParameterError(f"result = {result!r:.60} must be a digtwin SimulationResult (from digtwin.simulate)")
    if result.settings.get("formulation") != "two-chamber":
        raise ParameterError("linearise_along needs a run of the two-chamber formulation")
    ran = getattr(result, "rig", None)
    key = rig.first_difference(ran) if ran is not None else None
    if key is not None:
        raise ParameterError(f"result is a run of another rig ({key} = {ran.values().get(key)!r} there, "
                             f"{rig.values().get(key)!r} in rig): linearise along a run of the same rig")
    t = result.t
    if times is None:
        every = real(0.5 if every is None else every, "every", "s", 0.0, None, open_lo=True)
        check_allocation((t[-1] - t[0]) / every + 1, 200, f"linearisations every {every:g} s of a "
                         f"{t[-1] - t[0]:.4g} s run", "lengthen every, or give the times")
        times = np.arange(t[0], t[-1] + 1e-12, every)
    else:
        if every is not None:
            raise ParameterError(f"every = {every!r} and times both given: give the instants (times) or their "
                                 "spacing (every), not both")
        times = np.atleast_1d(real_array(times, "times", "s"))
    if times.size == 0 or times.ndim != 1:
        raise ParameterError(f"times = {times!r:.60} must be one or more instants [s]")
    outside = times[(times < t[0] - 1e-9) | (times > t[-1] + 1e-9)]
    if outside.size:
        raise ParameterError(f"times = {outside[0]:g} s is not within the run [{t[0]:g}, {t[-1]:g}] s")
    phys = result.physics() if hasattr(result, "physics") else {}
    unheld = [f"{k} at the cavitation floor for {v:.3g} s" for k, v in phys.get("cavitation_s", {}).items() if v > 0]
    unheld += [f"{k} above the supply for {v:.3g} s" for k, v in phys.get("above_supply_s", {}).items() if v > 0]
    if unheld:
        warnings.warn("linear models along a run the rig could not hold: " + ", ".join(unheld), PhysicsWarning,
                      stacklevel=2)
    lugre = uses_lugre(rig)
    red = _RED_SEALS if lugre else _RED
    P = pack(rig)
    form = _formulation("two-chamber")
    out = []
    for tk in times:
        i = int(np.argmin(np.abs(t - tk)))
        y0 = np.array(result.states[i], float)
        out.append(_linearise_at(rig, y0, P, form, red, lugre, "law", t=float(t[i])))
    return out


def _linearise_at(rig, y0, P, form, red, lugre, friction, t=None) -> Linearisation:
    """Central differences of the compiled right-hand side about the state y0 (the
    spools as inputs), and of the mechanism for the piston outputs."""
    from .plant.model import mechanism, plant_rhs, plant_rhs_lugre
    dy = np.empty(y0.size)
    rhs = plant_rhs_lugre if lugre else plant_rhs

    def f(y):
        rhs(0.0, y, y[S_XVH], y[S_XVT], P, form, 0.0, 0.0, dy)
        return dy[list(red)].copy()

    scale = np.array([1e-7, 1e-7, 1e-6, 1e-6, 1.0, 1.0, 1.0, 1.0, 1e-9, 1e-9])[:len(red)]
    n = len(red)
    A = np.empty((n, n))
    for j, sj in enumerate(red):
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
    for j, sj in enumerate(red[:2]):
        yp, ym = y0.copy(), y0.copy()
        yp[sj] += 1e-7
        ym[sj] -= 1e-7
        a = mechanism(yp[S_X1], yp[S_PSI], 0.0, 0.0, P)
        b = mechanism(ym[S_X1], ym[S_PSI], 0.0, 0.0, P)
        Cm[:, j] = [(a[0] - b[0]) / 2e-7, (a[1] - b[1]) / 2e-7]
    return Linearisation(A, B, Cm, y0, friction, t)


def _control():
    """python-control, or an error that says how to get it."""
    try:
        import control
    except ImportError:
        raise ParameterError("python-control is not installed: pip install 'digtwin[control]' "
                             "(or pip install control)") from None
    return control
