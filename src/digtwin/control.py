"""Position controllers of the pistons, compiled for the closed-loop kernel.

The contract of a controller (``Controller`` subclasses):

1. ``code`` selects its compiled law in :func:`control_law` (one integer per law);
2. ``parameters(rig)`` returns the float64 array that law reads (SI);
3. ``sample_time(rig)``: seconds between samples with zero-order hold, 0 for continuous;
   by default the rig's ``controller.sample_time`` (1 kHz, the dSPACE board);
4. the law sees the time, the measured piston positions and velocities, the four
   chamber pressures and the reference row (xp, xm, vp, vm, ap, am), and returns the
   two valve currents [A]; the kernel limits them to the rated current and
   normalises them to the spool command [-1, 1] (the seed's scaling chain);
5. ``injection(rig, reference)``: currents [A] added to the law's output on the
   reference's grid, shape (n, 2), or None (a learned feedforward is one);
6. ``adapt_period`` [s] > 0 makes the simulation call ``adapt(rig, C, window)`` that
   often with the record of the last period (``t``, ``states``, ``currents``,
   ``pistons``) and run on with the parameter array it returns (online adaptation).

The seed's P controller (3.2, App. C.1.1): e [m] -> V (sensor gain) -> P gain [V/V]
-> A (amplifier gain) -> normalised by the rated current.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .errors import ParameterError

__all__ = ["Controller", "PController", "FeedforwardController", "PressureFeedbackController",
           "AdaptiveFeedforwardController", "LearnedFeedforward", "DesignedFor", "CONTROLLERS",
           "make_controller", "control_law"]

# parameter slots shared by the laws (per axis k = 0 horizontal, 1 tilt)
C_KP = 0          # P gain [V/V]           slots 0, 1
C_SENSOR = 2      # sensor gain [V/m]      slots 2, 3
C_AMP = 4         # amplifier gain [A/V]   slots 4, 5
C_IRATED = 6      # rated current [A]      slots 6, 7
C_LEAD = 8        # preview of the v, a references [s]  slots 8, 9
C_AREA = 10       # piston area [m^2]      slots 10, 11
C_K = 12          # valve land coefficient [m^3/s/sqrt(Pa)]  slots 12, 13
C_CIP = 14        # leakage [m^3/(s Pa)]   slots 14, 15
C_MASS = 16       # dynamic mass [kg]      slots 16, 17
C_BF = 18         # friction slope while moving [N s/m]  slots 18, 19
C_V01 = 20        # dead volumes, stroke   slots 20..25 (V01, V02, S per axis)
C_PS = 26         # supply, return pressure, bulk modulus: 26, 27, 28
C_KPL = 29        # load-pressure feedback gain [A/Pa] 29, 30; its offsets Pl0 [Pa] 31, 32
# the hardware the law drives, which may differ from what it was built on (DesignedFor):
C_AMPR = 33       # true / believed amplifier gain [1]          slots 33, 34
C_IVALVE = 35     # the valve's true rated current [A]          slots 35, 36
C_XSCALE = 37     # true / believed position sensor gain [1]    slots 37, 38
NC = 40


#: the shortest controller period a run takes [s]: 100 kHz, far past the rig's 1 kHz
MIN_SAMPLE_TIME = 1e-5

#: how far past the valve's rated current a given or recorded current may reach: the
#: controller and the valve drive clip at the rated current (a logger's offset or overshoot
#: stays well below); beyond, the number is taken for one in another unit (mA as A)
CURRENT_MARGIN = 3.0


class Controller:
    """Base class of the controllers; see the module docstring for the contract."""

    name = "base"
    code = -1
    adapt_period = 0.0

    def __init__(self, sample_time: float | None = None):
        if sample_time is not None:
            from ._args import real
            sample_time = real(sample_time, "controller sample_time", "s", 0.0, 1.0)
            if 0.0 < sample_time < MIN_SAMPLE_TIME * (1 - 1e-9):      # (10 us given in us rounds below 1e-5)
                raise ParameterError(f"controller sample_time = {sample_time:g} s must be 0 (continuous) or at least "
                                     f"{MIN_SAMPLE_TIME:g} s (a {1 / MIN_SAMPLE_TIME / 1e3:g} kHz controller)")
        self._sample_time = sample_time

    def sample_time(self, rig) -> float:
        """Seconds between samples (0 = continuous)."""
        return rig.controller.sample_time if self._sample_time is None else float(self._sample_time)

    def parameters(self, rig) -> np.ndarray:
        """The float64 parameter array of the compiled law."""
        C = np.zeros(NC)
        for k, act in enumerate((rig.horizontal, rig.tilt)):
            C[C_SENSOR + k] = act.sensor.position_gain
            C[C_AMP + k] = act.valve.amplifier_gain
            C[C_IRATED + k] = act.valve.rated_current
            C[C_AMPR + k] = 1.0
            C[C_IVALVE + k] = act.valve.rated_current
            C[C_XSCALE + k] = 1.0
        return C

    def describe(self, rig) -> dict:
        """Name and gains, for reports."""
        return {"name": self.name, "sample_time_s": self.sample_time(rig)}

    def injection(self, rig, reference):
        """Currents [A] added to the law's output on `reference`'s grid, (n, 2), or None."""
        return None

    def adapt(self, rig, C, window):
        """The parameter array to run on after `window` (online adaptation); unchanged."""
        return C


class PController(Controller):
    """The seed's proportional position controller per axis.

    Parameters
    ----------
    kp_horizontal, kp_tilt : float, optional
        P gains [V/V]; default the rig's ``controller.kp_*``.
    sample_time : float, optional
        [s]; default the rig's ``controller.sample_time``; 0 = continuous.
    """

    name = "p"
    code = 0

    def __init__(self, kp_horizontal: float | None = None, kp_tilt: float | None = None,
                 sample_time: float | None = None):
        super().__init__(sample_time)
        from ._args import real
        kp_horizontal, kp_tilt = (None if v is None else real(v, f"controller {n}", "V/V", 0.0, 1e6)
                                  for n, v in (("kp_horizontal", kp_horizontal), ("kp_tilt", kp_tilt)))
        self.kp = (kp_horizontal, kp_tilt)

    def gains(self, rig):
        """The P gains in use [V/V]."""
        return (rig.controller.kp_horizontal if self.kp[0] is None else float(self.kp[0]),
                rig.controller.kp_tilt if self.kp[1] is None else float(self.kp[1]))

    def parameters(self, rig):
        C = super().parameters(rig)
        C[C_KP], C[C_KP + 1] = self.gains(rig)
        return C

    def describe(self, rig):
        d = super().describe(rig)
        d["kp_V_per_V"] = list(self.gains(rig))
        return d


class FeedforwardController(PController):
    r"""P feedback plus model-based feedforward (the seed's recommendation, ch. 7).

    Per axis, the planned velocity (previewed by the servovalve's lag 2 zeta / wn)
    is inverted through the valve flow law with the measured load pressure Pl,

    .. math:: x_v = \frac{A v_{ref} + C_{ip} P_l + q_c}{K \sqrt{(P_s - P_r - \mathrm{sgn}(v_{ref}) P_l)/2}}

    where q_c = (Ve / E) dPl/dt is the flow that builds the pressure the planned
    acceleration and friction need, Pl = (M a_ref + B_f v_ref)/A with the dynamic
    mass M and the friction slope B_f. The P part (the seed's chain) removes what
    the model misses. Default P gains: the rig's.

    Parameters
    ----------
    kp_horizontal, kp_tilt, sample_time : see PController
    model : Rig, optional
        the rig the feedforward believes in (default: the simulated one); give an
        identified or nominal rig to study model mismatch.
    """

    name = "feedforward"
    code = 1

    def __init__(self, kp_horizontal=None, kp_tilt=None, sample_time=None, model=None):
        super().__init__(kp_horizontal, kp_tilt, sample_time)
        if model is not None:
            from ._args import require_rig
            require_rig(model, "model")
        self.model = model

    def parameters(self, rig):
        from .plant.params import port_coefficient
        from .statics import dynamic_masses
        C = super().parameters(rig)
        rig = self.model if self.model is not None else rig
        stroke_h, stroke_t = rig.horizontal.cylinder.stroke, rig.tilt.cylinder.stroke
        masses = dynamic_masses(rig, stroke_h / 2, stroke_t / 2)
        for k, act in enumerate((rig.horizontal, rig.tilt)):
            v = act.valve
            C[C_LEAD + k] = 2.0 * v.damping / v.natural_frequency
            C[C_AREA + k] = act.cylinder.area
            C[C_K + k] = port_coefficient(v)
            C[C_CIP + k] = act.cylinder.leakage
            C[C_MASS + k] = masses[k]
            C[C_BF + k] = act.friction.viscous
            C[C_V01 + 3 * k] = act.cylinder.dead_volume_1
            C[C_V01 + 3 * k + 1] = act.cylinder.dead_volume_2
            C[C_V01 + 3 * k + 2] = act.cylinder.stroke
        C[C_PS] = rig.supply.pressure
        C[C_PS + 1] = rig.supply.return_pressure
        C[C_PS + 2] = rig.supply.bulk_modulus
        return C


class PressureFeedbackController(PController):
    """Stiffer position feedback with load-pressure feedback: u = kp e - kpl (Pl - Pl0),
    Pl0 the static load pressure at the rig's start pose. The pressure feedback acts
    like a leak across the piston: it damps the hydraulic resonance, so the position
    gain can grow far beyond the seed's P controller's (a classic fluid-power remedy
    for poorly damped cylinders). Gains not given are designed on the rig's linear model
    (:func:`digtwin.feedback.design_feedback`: the largest velocity constant with a 6 dB
    gain margin and a 45 deg phase margin), and ``describe`` reports the margins.

    Parameters
    ----------
    kp_horizontal, kp_tilt : float, optional
        position gains [V/V] (the seed's chain); default designed.
    kpl_horizontal, kpl_tilt : float, optional
        pressure gains [A/Pa]; default designed.
    """

    name = "pressure-feedback"
    code = 2

    def __init__(self, kp_horizontal=None, kp_tilt=None, sample_time=None,
                 kpl_horizontal: float | None = None, kpl_tilt: float | None = None):
        super().__init__(kp_horizontal, kp_tilt, sample_time)
        self.kpl = (kpl_horizontal, kpl_tilt)

    #: designs by rig (its parameter values), shared: a design takes a second
    _designs: dict = {}

    def _at_period(self, rig):
        """`rig` with this controller's own period (a sample_time given here): the loop is
        designed, and its margins told, for the period it runs at."""
        Ts = self.sample_time(rig)
        if Ts == rig.controller.sample_time:
            return rig
        return rig.with_overrides({"controller.sample_time": Ts}, source="the controller's sample_time")

    def design(self, rig):
        """The linear-model design for `rig` at this controller's period (cached)."""
        from .feedback import design_feedback
        rig = self._at_period(rig)
        key = tuple(sorted(rig.values().items()))
        if key not in PressureFeedbackController._designs:
            if len(PressureFeedbackController._designs) > 64:
                PressureFeedbackController._designs.clear()
            PressureFeedbackController._designs[key] = design_feedback(rig)
        return PressureFeedbackController._designs[key]

    def gains(self, rig):
        """(kp [V/V], kpl [A/Pa]) per axis: given, or designed."""
        kp, kpl = [], []
        d = None
        for k, act in enumerate((rig.horizontal, rig.tilt)):
            if self.kp[k] is None or self.kpl[k] is None:
                d = d or self.design(rig)
            kp.append(float(self.kp[k]) if self.kp[k] is not None
                      else d.cp[k] / (act.sensor.position_gain * act.valve.amplifier_gain))
            kpl.append(float(self.kpl[k]) if self.kpl[k] is not None else d.kpl[k])
        return tuple(kp), tuple(kpl)

    def parameters(self, rig):
        from .kinematics import start_pose
        from .statics import static_forces
        C = Controller.parameters(self, rig)
        (C[C_KP], C[C_KP + 1]), (C[C_KPL], C[C_KPL + 1]) = self.gains(rig)
        fh, ft = static_forces(rig, *start_pose(rig))
        C[C_KPL + 2] = fh / rig.horizontal.cylinder.area
        C[C_KPL + 3] = ft / rig.tilt.cylinder.area
        return C

    def describe(self, rig):
        from .feedback import loop_margins
        kp, kpl = self.gains(rig)
        d = {"name": self.name, "sample_time_s": self.sample_time(rig), "kp_V_per_V": list(kp),
             "kpl_A_per_Pa": list(kpl)}
        at = self._at_period(rig)
        d["margins"] = {a: loop_margins(at, a, kp[k] * act.sensor.position_gain * act.valve.amplifier_gain, kpl[k])
                        for k, (a, act) in enumerate((("horizontal", rig.horizontal), ("tilt", rig.tilt)))}
        return d


class DesignedFor(Controller):
    """A controller designed for one rig (nominal or identified) and run on another:
    its parameters, gains and sample time all come from `design`, whatever plant is
    simulated. The general form of model mismatch (the feedforward's ``model`` is
    the special case): the plant may differ, the controller cannot know it.

    The hardware between the law and the plant is the simulated rig's: where its
    position sensor, amplifier gain or valve rated current differ from `design`'s, the
    law reads the sensor through the gain it believes (x_measured = x g_true / g_design),
    its current goes out through the true amplifier (i = i_law a_true / a_design), and
    the valve opens by i / i_rated,true (at most fully): a calibration error, which
    feedback does not remove."""

    def __init__(self, inner: Controller, design):
        from ._args import require_rig
        if not isinstance(inner, Controller):
            from .errors import ParameterTypeError
            raise ParameterTypeError(f"inner = {inner!r:.60} must be a digtwin.control.Controller (e.g. "
                                     "make_controller('feedforward'))")
        require_rig(design, "design")
        super().__init__()
        self.inner = inner
        self.design = design
        self.name = inner.name
        self.code = inner.code

    def sample_time(self, rig) -> float:
        return self.inner.sample_time(self.design)

    def parameters(self, rig) -> np.ndarray:
        C = np.array(self.inner.parameters(self.design), float)
        C[C_XSCALE:C_XSCALE + 2] = self.sensor_scale(rig)
        for k, (true, built) in enumerate(((rig.horizontal, self.design.horizontal), (rig.tilt, self.design.tilt))):
            C[C_AMPR + k] = true.valve.amplifier_gain / built.valve.amplifier_gain
            C[C_IVALVE + k] = true.valve.rated_current
        return C

    def sensor_scale(self, rig) -> np.ndarray:
        """What the law reads per metre of piston on `rig` against what it believes
        ``(horizontal, tilt)`` [1]: the true position sensors' gains over the design's."""
        return np.array([rig.horizontal.sensor.position_gain / self.design.horizontal.sensor.position_gain,
                         rig.tilt.sensor.position_gain / self.design.tilt.sensor.position_gain])

    def describe(self, rig) -> dict:
        return {**self.inner.describe(self.design), "designed_for": self.design.name}

    @property
    def adapt_period(self):
        return self.inner.adapt_period

    def injection(self, rig, reference):
        return self.inner.injection(self.design, reference)

    def adapt(self, rig, C, window):
        return self.inner.adapt(self.design, C, window)


class AdaptiveFeedforwardController(FeedforwardController):
    r"""The feedforward controller with online estimates of the valves' flow gains and
    the cylinders' leakage.

    Every `period` seconds, per axis, a recursive least-squares estimate (forgetting
    factor `forgetting` per period) of theta = true / modelled valve coefficient and of
    the leakage C_ip, from the last period's record:

    .. math:: A v + \frac{V_e}{E}\dot P_l = \theta\, K\, u\, \sqrt{(P_s - P_r - \mathrm{sgn}(u) P_l)/2} - C_{ip} P_l

    (v, Pl measured, u the spool position, which two-stage servovalves measure; the
    command leads it by the valve's lag). Why the leakage too: the feedforward adds
    C_ip P_l to the flow, and a leak that differs from the model's by a factor 2 (the
    seed gives no measurement of it) leaves a load-dependent velocity error that the P
    loop holds only as an error of a few mm (it is the first driver of the spread of
    the dig's error over the uncertain rigs). A weak prior (the model's values, each worth
    half the first period's information on it, never forgotten) keeps the estimate defined while the record does not tell the two apart (the valve shut,
    the load constant). The feedforward then divides by theta K and adds the estimated
    leak: a weaker valve than the model's is opened further within the same cycle.
    theta stays in [0.5, 1.5], C_ip in [0, 5] x the model's. The estimates carry over to
    the next simulation (the same rig's next cycle); ``reset()`` forgets them; ``frozen =
    True`` keeps them fixed (iterative learning needs a repeatable loop).

    Parameters
    ----------
    period : float [s], default 0.25
    forgetting : float in (0, 1], default 0.9 (per period)
    estimate_leakage : bool, default True
    kp_horizontal, kp_tilt, sample_time, model : see FeedforwardController
    """

    name = "adaptive"
    code = 1

    def __init__(self, kp_horizontal=None, kp_tilt=None, sample_time=None, model=None, period: float = 0.25,
                 forgetting: float = 0.9, estimate_leakage: bool = True):
        super().__init__(kp_horizontal, kp_tilt, sample_time, model)
        self.estimate_leakage = bool(estimate_leakage)
        if not (np.isfinite(period) and period > 0):
            raise ParameterError(f"adaptation period = {period!r} s must be > 0")
        if not (0.0 < forgetting <= 1.0):
            raise ParameterError(f"forgetting = {forgetting!r} must be in (0, 1]")
        self.adapt_period = float(period)
        self.forgetting = float(forgetting)
        self.reset()

    def reset(self):
        """Forget the estimates (theta = 1, the model's leakage, no information)."""
        self._S = np.zeros((2, 2, 2))       # per axis: discounted information matrix of (theta, C_ip)
        self._b = np.zeros((2, 2))
        self._prior = [None, None]          # per axis (the model's values, their weight), at the first window
        self.theta = np.ones(2)
        self.leakage = None                 # per axis [m^3/(s Pa)]; None: the model's
        self.frozen = False
        self.history = []                   # per adaptation: (t [s], theta (2,), leakage (2,))

    def adapt(self, rig, C, window):
        if self.frozen:                      # the estimates kept as they are (learning control on top)
            return C
        m = self.model if self.model is not None else rig
        t, Y, x = window["t"], window["states"], window["pistons"]
        if t.size < 20:
            return C
        dt = float(np.median(np.diff(t)))
        from .plant.params import S_P1H, S_P1T, S_XVH, S_XVT, port_coefficient
        out = C.copy()
        acts = (m.horizontal, m.tilt)
        if self.leakage is None:
            self.leakage = np.array([a.cylinder.leakage for a in acts], float)
        for k, act in enumerate(acts):
            i1 = S_P1H if k == 0 else S_P1T
            pl = Y[:, i1] - Y[:, i1 + 1]
            v = np.gradient(x[:, k], dt)
            dpl = np.gradient(pl, dt)
            # the spool's measured position (the valve's LVDT), not the command it lags
            u = np.clip(Y[:, S_XVH if k == 0 else S_XVT], -1.0, 1.0)
            A = act.cylinder.area
            xk = float(np.clip(np.mean(x[:, k]), 0.0, act.cylinder.stroke))
            V1 = act.cylinder.dead_volume_1 + A * xk
            V2 = act.cylinder.dead_volume_2 + A * (act.cylinder.stroke - xk)
            Ve = V1 * V2 / (V1 + V2)
            drop = np.maximum(0.5 * (m.supply.pressure - m.supply.return_pressure - np.sign(u) * pl), 1e5)
            phi = np.column_stack([port_coefficient(act.valve) * u * np.sqrt(drop), -pl])
            y = A * v + Ve / m.supply.bulk_modulus * dpl
            cip0 = act.cylinder.leakage
            if not self.estimate_leakage:        # the model's leak moved to the known side
                y = y + cip0 * pl
                phi[:, 1] = 0.0
            self._S[k] *= self.forgetting
            self._b[k] *= self.forgetting
            self._S[k] += phi.T @ phi
            self._b[k] += phi.T @ y
            if self._prior[k] is None:      # half the first window's information on each
                self._prior[k] = (np.array([1.0, cip0]), 0.5 * np.diag(np.diag(self._S[k])) + 1e-300 * np.eye(2))
            th0, R = self._prior[k]
            try:
                est = np.linalg.solve(self._S[k] + R, self._b[k] + R @ th0)
            except np.linalg.LinAlgError:
                continue
            self.theta[k] = float(np.clip(est[0], 0.5, 1.5))
            if self.estimate_leakage:
                self.leakage[k] = float(np.clip(est[1], 0.0, 5.0 * cip0))
            out[C_K + k] = port_coefficient(act.valve) * self.theta[k]
            out[C_CIP + k] = self.leakage[k]
        self.history.append((float(t[-1]), self.theta.copy(), self.leakage.copy()))
        return out

    def settled_after(self, rig, theta_tol: float = 0.005, leak_tol: float = 0.02) -> np.ndarray:
        """Per axis, the time [s] of the last adaptation that moved its estimates (theta by
        more than `theta_tol`, the leak by more than `leak_tol` of the model's); 0 when
        none did, inf when the estimates were still moving at the end of the record."""
        m = self.model if self.model is not None else rig
        cip0 = np.array([m.horizontal.cylinder.leakage, m.tilt.cylinder.leakage])
        out = np.zeros(2)
        for (t0, th0, l0), (t1, th1, l1) in zip(self.history, self.history[1:]):
            moved = (np.abs(th1 - th0) > theta_tol) | (np.abs(l1 - l0) > leak_tol * np.maximum(cip0, 1e-300))
            out[moved] = t1
        if len(self.history) >= 2:
            last = self.history[-1][0]
            out[out >= last] = np.inf
        return out

    def parameters(self, rig):
        from .plant.params import port_coefficient
        C = super().parameters(rig)
        m = self.model if self.model is not None else rig
        for k, act in enumerate((m.horizontal, m.tilt)):     # the estimates so far carry over
            C[C_K + k] = port_coefficient(act.valve) * self.theta[k]
            if self.leakage is not None:
                C[C_CIP + k] = self.leakage[k]
        return C

    def describe(self, rig):
        d = super().describe(rig)
        d["flow_gain_estimate"] = [float(v) for v in self.theta]
        if self.leakage is not None:
            d["leakage_estimate_m3_per_s_Pa"] = [float(v) for v in self.leakage]
        return d


class LearnedFeedforward(Controller):
    """A controller plus a learned feedforward current: the correction that iterative
    learning (:mod:`digtwin.learning`) built over the cycles, added to the inner law's
    output on the reference's time base (zero where it has none).

    Parameters
    ----------
    inner : Controller
    correction : (t0, dt, array (n, 2)) [s, s, A], optional
    """

    def __init__(self, inner: Controller, correction=None):
        super().__init__()
        if not isinstance(inner, Controller):
            from .errors import ParameterTypeError
            raise ParameterTypeError(f"inner = {inner!r:.60} must be a digtwin Controller (e.g. "
                                     "FeedforwardController())")
        if correction is not None:
            from ._args import learned_correction
            correction = learned_correction(correction)
        self.inner = inner
        self.correction = correction
        self.name = inner.name if correction is None else f"{inner.name}+learned"
        self.code = inner.code

    @property
    def adapt_period(self):
        return self.inner.adapt_period

    def sample_time(self, rig) -> float:
        return self.inner.sample_time(rig)

    def parameters(self, rig) -> np.ndarray:
        return self.inner.parameters(rig)

    def adapt(self, rig, C, window):
        return self.inner.adapt(rig, C, window)

    def describe(self, rig) -> dict:
        d = self.inner.describe(rig)
        d["learned"] = self.correction is not None
        if self.correction is not None:
            d["name"] = self.name
            d["learned_rms_A"] = [float(v) for v in np.sqrt(np.mean(self.correction[2] ** 2, axis=0))]
        return d

    def injection(self, rig, reference):
        base = self.inner.injection(rig, reference)
        if self.correction is None:
            return base
        t0, dt, table = self.correction
        t = reference.t
        out = np.column_stack([np.interp(t, t0 + dt * np.arange(table.shape[0]), table[:, k], left=0.0, right=0.0)
                               for k in range(2)])
        return out if base is None else out + base


#: controllers by name
CONTROLLERS = {"p": PController, "feedforward": FeedforwardController,
               "pressure-feedback": PressureFeedbackController, "adaptive": AdaptiveFeedforwardController}


def make_controller(name: str, **kwargs) -> Controller:
    """A controller by name (see ``CONTROLLERS``)."""
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ParameterError(f"controller = {name!r} is not known: choose one of "
                             + ", ".join(repr(k) for k in CONTROLLERS)) from None
    import inspect
    params = inspect.signature(cls.__init__).parameters
    for key in kwargs:
        if key not in params or key == "self":
            raise ParameterError(f"controller {name!r} takes no option {key!r}: it takes "
                                 + ", ".join(repr(p) for p in params if p != "self"))
    return cls(**kwargs)


@njit(cache=True, inline="always")
def _feedforward(k, C, x, pl, v, a, a_now):
    """Feedforward current [A] of axis k (see FeedforwardController)."""
    A = C[C_AREA + k]
    lead = max(C[C_LEAD + k], 1e-6)
    V1 = C[C_V01 + 3 * k] + A * x
    V2 = C[C_V01 + 3 * k + 1] + A * (C[C_V01 + 3 * k + 2] - x)
    Ve = V1 * V2 / (V1 + V2)
    dpl = (C[C_MASS + k] * (a - a_now) / lead + C[C_BF + k] * a_now) / A
    q = A * v + C[C_CIP + k] * pl + Ve / C[C_PS + 2] * dpl
    sgn = 1.0 if q >= 0.0 else -1.0
    drop = 0.5 * (C[C_PS] - C[C_PS + 1] - sgn * pl)
    if drop < 1e5:
        drop = 1e5
    return q / (C[C_K + k] * np.sqrt(drop)) * C[C_IRATED + k]


@njit(cache=True, inline="always")
def control_law(code, C, t, xp, xm, vp, vm, p1h, p2h, p1t, p2t, ref, out):
    """Valve currents [A] into ``out[0:2]`` for law `code` (see CONTROLLERS).

    ``ref``: xp, xm, vp, vm, ap, am, wh, wt at t, then vp, vm, ap, am previewed by
    the per-axis lead ``C[C_LEAD + k]``.
    """
    ex = ref[0] - xp
    em = ref[1] - xm
    out[0] = C[C_AMP] * C[C_KP] * C[C_SENSOR] * ex
    out[1] = C[C_AMP + 1] * C[C_KP + 1] * C[C_SENSOR + 1] * em
    if code == 1:
        out[0] += _feedforward(0, C, xp, p1h - p2h, ref[8], ref[10], ref[4])
        out[1] += _feedforward(1, C, xm, p1t - p2t, ref[9], ref[11], ref[5])
    elif code == 2:
        out[0] -= C[C_KPL] * (p1h - p2h - C[C_KPL + 2])
        out[1] -= C[C_KPL + 1] * (p1t - p2t - C[C_KPL + 3])
