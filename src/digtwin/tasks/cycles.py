"""The dig cycle repeated on one machine: each cycle's soil a little different, the sensors
noisy, and (with ``controller="ilc"``) a controller that learns from every cycle.

``ilc``: the feedforward controller with online flow-gain adaptation
(:class:`~digtwin.control.AdaptiveFeedforwardController`, in the first cycle; its
estimates then held, so that the loop repeats) plus a learned feedforward current
(:mod:`digtwin.learning`), updated after every cycle from that cycle's measured
tracking error. Two things a practitioner does on top of the update law:
* **re-plan where the valve cannot deliver**: learning cannot add flow a saturated valve
  does not have. If an axis's current sat at its limit while it moved (more than 0.5 %
  of the moving samples), the cycle is planned again with that axis's velocity,
  acceleration and jerk limits brought down to s, s^2 and s^3 times the peaks the plan
  reached (what slowing the plan down by 1/s does to them, so that its velocity falls
  by s where it was fastest, whichever limit bounded it there: a path can drive one
  axis to its peak through the other's limits), s the largest factor that keeps the flow the
  plan needs within 97 % of what the valve gives, by the adapted model and the
  cycle's measured load pressures: s A |v| + sgn(v) C_ip P_l <= 0.97 theta K
  sqrt((P_s - P_r - sgn(v) P_l) / 2) at every moving sample (a weaker valve, or a
  larger leak, than the model's both end there); the learning starts afresh on the
  new plan;
* **stop learning when it stops helping**: if a cycle's error (the measured error's
  2-norm) grows by more than 10 % over the best so far, the last update is taken back,
  learning stops and a warning says so; the last cycle too, so that what is written back
  for the next session is never a correction that made the tracking worse.

Numerical core: no files; the learned correction is returned (and given back through
``learned``) as ``(t0, dt, array (n, 2))``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError, ParameterTypeError
from ..units import MM

__all__ = ["SensorNoise", "CyclesResult", "run_cycles", "replan_scale", "remap_along_path", "LEARNING_CONTROLLERS"]

#: controllers that learn across cycles
LEARNING_CONTROLLERS = ("ilc",)


@dataclass(frozen=True)
class SensorNoise:
    """Position sensor noise per axis (index 0 horizontal, 1 tilt): white, ``std`` [m] rms,
    and quantisation ``step`` [m] (as an additive uniform error, step^2 / 12). Default:
    5 um rms and a 16-bit converter over each stroke (6.1 um, 4.3 um): reconstructed, the
    seed gives its transducers' ranges (3.6.1), not their noise."""

    std: tuple = (5e-6, 5e-6)
    step: tuple = (0.400 / 65536, 0.284 / 65536)

    def __post_init__(self):
        from .._args import real_array
        for name in ("std", "step"):
            v = real_array(getattr(self, name), f"SensorNoise {name}", "m")
            if v.shape != (2,) or not np.all(v >= 0):
                raise ParameterError(f"SensorNoise {name} = {getattr(self, name)!r:.60} must be two lengths >= 0 [m] "
                                     "(horizontal, tilt)")
            object.__setattr__(self, name, tuple(float(x) for x in v))

    def sample(self, rng, n: int) -> np.ndarray:
        """(n, 2) errors [m] of the measured positions."""
        out = np.empty((n, 2))
        for k in range(2):
            out[:, k] = rng.normal(0.0, self.std[k], n) + rng.uniform(-0.5, 0.5, n) * self.step[k]
        return out


@dataclass
class CyclesResult:
    """``cycles``: per cycle a dict (cycle, cycle_time_s, per actuator max_error_mm and
    rms_error_mm, saturation, replanned, learning state, flow_gain_estimate); the last
    ``trajectory`` and ``simulation``; the ``learned`` correction (t0, dt, (n, 2) A) or
    None; the ILC ``design``; ``warnings``."""

    cycles: list
    trajectory: object
    simulation: object
    learned: object
    design: object
    warnings: list = field(default_factory=list)
    #: the velocity, acceleration and jerk limits [SI, per axis] of the re-planned task the
    #: ``learned`` correction fits (None: the task as given): for the next session's
    #: ``learned_limits``
    learned_limits: dict | None = None

    @property
    def plan_digest(self) -> str:
        """The fingerprint (:func:`plan_digest`) of the plan the ``learned`` correction fits."""
        from ..reference import as_reference
        return plan_digest(as_reference(self.trajectory.rig, self.trajectory))

    def errors(self) -> np.ndarray:
        """(cycles, 2) max |tracking error| [m]."""
        return np.array([[c["horizontal"]["max_error_mm"] * MM, c["tilt"]["max_error_mm"] * MM]
                         for c in self.cycles])


def plan_digest(ref) -> str:
    """SHA-256 of a plan's sample grid and its piston path (to 1 um): a learned
    correction fits only the plan it was learned on, and two plans of one task and one
    duration (its setpoints reversed, say) differ here."""
    import hashlib
    path = np.round(np.asarray(ref.table[:, :2]) / 1e-6).astype(np.int64)
    head = f"{ref.t0:.9g}/{ref.dt:.9g}/{ref.table.shape[0]}".encode()
    return hashlib.sha256(head + path.tobytes()).hexdigest()


def _vary_soil(soil, rng, variation):
    if soil is None or variation <= 0:
        return soil
    f = 1.0 + rng.uniform(-variation, variation, 2)
    return dataclasses.replace(soil, cohesion=soil.cohesion * f[0], density=soil.density * f[1])


def _after_settling(upd, t, settled, ramp: float = 0.25):
    """The first update, learnt from the cycle in which the adaptation ran: only where
    its estimates had settled (per axis after `settled` [s], with a sin^2 ramp over
    `ramp` s). Before that the error held the adaptation's own transient, which the
    next cycle (estimates frozen) does not repeat: learning it would add an error."""
    out = np.array(upd, float)
    for a in range(2):
        x = np.clip((t - settled[a]) / ramp, 0.0, 1.0) if np.isfinite(settled[a]) else np.zeros_like(t)
        out[:, a] *= np.sin(0.5 * np.pi * x) ** 2
    return out


def _on_grid(correction, t):
    """A correction (t0, dt, (m, 2)) sampled at times `t` (zero outside it)."""
    if correction is None:
        return np.zeros((t.size, 2))
    tc = correction[0] + correction[1] * np.arange(correction[2].shape[0])
    return np.column_stack([np.interp(t, tc, correction[2][:, a], left=0.0, right=0.0) for a in range(2)])


def remap_along_path(u, q_old, q_new, strokes):
    """A learned signal `u` (n, 2) on the joint path `q_old` (n, 2) [m], carried to the
    timing of `q_new` (m, 2) (the same path, planned again): each sample takes the value
    `u` had at the same arc length along the path (in stroke-normalised joint space)."""
    def arc(q):
        d = np.diff(np.asarray(q, float) / np.asarray(strokes, float), axis=0)
        s = np.concatenate([[0.0], np.cumsum(np.hypot(d[:, 0], d[:, 1]))])
        return s / s[-1] if s[-1] > 0 else s
    so, sn = arc(q_old), arc(q_new)
    so = so + 1e-12 * np.arange(so.size)          # strictly increasing through the rests
    return np.column_stack([np.interp(sn, so, u[:, a]) for a in range(2)])


def _leak_ratio(inner, design, a):
    leak = getattr(inner, "leakage", None)
    cip = (design.horizontal, design.tilt)[a].cylinder.leakage
    return 1.0 if leak is None or cip <= 0 else float(leak[a] / cip)


def _slowed_task(task, traj, factors):
    """`task` with each axis's velocity, acceleration and jerk limits brought down to
    f, f^2, f^3 times the peaks `traj` reaches (or kept, where lower): the plan slowed
    by f where it was fastest, whichever of its limits bounded it there."""
    lim = task.limits
    t = np.linspace(0.0, traj.duration, max(2000, int(traj.duration * 1000)))
    peaks = [np.max(np.abs(np.asarray(traj.at_time(t, order))), axis=0) for order in (1, 2, 3)]
    f = np.asarray(factors, float)
    return dataclasses.replace(task, limits=lim.replace(
        velocity=np.minimum(lim.velocity, np.where(f < 1, f * peaks[0], np.inf)),
        acceleration=np.minimum(lim.acceleration, np.where(f < 1, f ** 2 * peaks[1], np.inf)),
        jerk=np.minimum(lim.jerk, np.where(f < 1, f ** 3 * peaks[2], np.inf))))


def replan_scale(design, sim, ref, theta, leakage, axis: int, margin: float = 0.97) -> float:
    """The factor (in [0.5, 1]) on `axis`'s peak speeds that keeps the flow the plan
    `ref` needs within `margin` of the valve's, by the flow law with the estimated
    valve factor `theta` and leak `leakage` [m^3/(s Pa)] and the load pressures of
    `sim` (the cycle just run), at the samples where the valve saturated and the plan
    moved at more than half its peak speed (elsewhere the load pressures of a
    saturated cycle say little about the plan), the 2 % quantile over them (the
    pressure peaks of the lagging piston's start would halve the speed for nothing).
    See the module docstring."""
    from ..plant.params import port_coefficient
    act = design.horizontal if axis == 0 else design.tilt
    n = min(sim.t.size, ref.table.shape[0])
    v = ref.table[:n, 2 + axis]
    key = "_h" if axis == 0 else "_t"
    pl = (sim.series["p1" + key] - sim.series["p2" + key])[:n]
    cur = (sim.current_h if axis == 0 else sim.current_t)[:n]
    use = (np.abs(v) > 0.5 * np.max(np.abs(v))) & (np.abs(cur) >= 0.99 * act.valve.rated_current)
    if not use.any():
        return 1.0
    sg = np.sign(v[use])
    drop = np.maximum(0.5 * (design.supply.pressure - design.supply.return_pressure - sg * pl[use]), 1e5)
    cap = margin * theta * port_coefficient(act.valve) * np.sqrt(drop)
    need = (cap - sg * leakage * pl[use]) / (act.cylinder.area * np.abs(v[use]))
    return float(np.clip(np.percentile(need, 2.0), 0.5, 1.0))   # the 2 % quantile: not a start transient's peak


def run_cycles(rig, task=None, *, controller="ilc", cycles: int = 5, design=None, planner: str = "optimal",
               soil=None, soil_variation: float | None = None, sensor_noise: SensorNoise | None = SensorNoise(),
               seed: int = 0, learned=None, learned_plan: str | None = None, replan: bool = True,
               gamma: float = 0.7, progress=None, learned_limits=None) -> CyclesResult:
    """Run `cycles` dig cycles on `rig` (the machine) with a controller and a plan made
    on `design` (default `rig`: the controller knows the machine). Each cycle starts
    from rest at the plan's start (learning's identical initial condition: on the rig
    the arm is brought back there between cycles); what changes from one to the next is
    the learned correction, the sensor noise and the soil.

    Parameters
    ----------
    controller : "ilc", another controller name, or a Controller (repeated, no learning)
    soil, soil_variation : the task's soil and its cycle-to-cycle variation (cohesion and
        density each by a uniform factor in 1 +- `soil_variation`, default 0.2, at most
        SOIL_VARIATION_MAX); a variation given without a soil is refused (nothing to vary)
    sensor_noise : SensorNoise or None; enters the loop and the measured error
    learned : a correction from an earlier session, (t0, dt, (n, 2) A), to start from
    learned_plan : the :func:`plan_digest` of the plan `learned` was learned on (the
        result's ``plan_digest``): refused unless this session's plan has it
    learned_limits : the re-planned limits `learned` was learned on (the result's
        ``learned_limits``): the task is planned with them, as the session that learnt
        it ended
    """
    from ..control import AdaptiveFeedforwardController, Controller, DesignedFor, LearnedFeedforward, make_controller
    from ..learning import design_ilc, ilc_update
    from ..reference import as_reference
    from ..simulate import simulate
    from ..trajectory import plan
    from .dig import default_dig_task
    from .._args import whole
    cycles = whole(cycles, "cycles", 1, 1000)
    if not isinstance(replan, (bool, np.bool_)):
        raise ParameterTypeError(f"replan = {replan!r:.40} must be True or False")
    if learned_limits is not None and learned is None:
        raise ParameterError("learned_limits are the limits a learned correction was learned on: they go with "
                             "learned (give both, or plan the task with its own limits)")
    seed, soil_variation = check_cycle_args(seed, soil_variation, sensor_noise, soil)
    if learned is not None:
        ok = isinstance(learned, (tuple, list)) and len(learned) == 3
        tab = np.asarray(learned[2]) if ok else None
        if not ok or tab.ndim != 2 or tab.shape[1] != 2 or tab.dtype.kind not in "iuf":
            raise ParameterTypeError(f"learned = {' '.join(repr(learned).split())[:60]} must be (t0 [s], dt [s], (n, 2) "
                                     "array of currents "
                                     "[A]): a result's learned correction (CyclesResult.learned)")
    from .._args import require_rig
    require_rig(rig)
    design = rig if design is None else require_rig(design, "design")
    task = default_dig_task(design) if task is None else task
    learning = controller == "ilc"
    if learning:
        inner = AdaptiveFeedforwardController()
    elif isinstance(controller, Controller):
        inner = controller
    else:
        from ..control import CONTROLLERS
        if not isinstance(controller, str) or controller not in CONTROLLERS:
            raise ParameterError(f"controller = {controller!r:.40} is not known: choose one of "
                                 + ", ".join(repr(k) for k in (*LEARNING_CONTROLLERS, *CONTROLLERS))
                                 + ", or a digtwin Controller")
        inner = make_controller(controller)
    if learned_plan is not None:
        if learned is None:
            raise ParameterError("learned_plan is the fingerprint of the plan a learned correction was learned on: "
                                 "it goes with learned (give both)")
        if not (isinstance(learned_plan, str) and len(learned_plan) == 64
                and all(c in "0123456789abcdef" for c in learned_plan)):
            raise ParameterError(f"learned_plan = {learned_plan!r:.70} must be the 64 hex digits of a plan's "
                                 "fingerprint (a CyclesResult's plan_digest)")
    ilc = design_ilc(design, gamma=gamma) if learning else None
    correction = learned if learning else None
    rng = np.random.default_rng(seed)
    replanned = None
    if learned is not None and learned_limits is not None:
        task, replanned = _with_limits(task, learned_limits, design), learned_limits
    traj = plan(design, task, method=planner)
    if learned is not None:
        t0l, dtl, tab = learned
        rows = np.asarray(tab).shape[0]
        grid = as_reference(design, traj)
        # a correction in time fits only the plan it was learned on: the same task, rig,
        # limits and planner give the same sample grid (start, period, count); any other
        # timing (the seed's planner's 27.7 s against the optimal 14.35 s, a bigger valve's
        # 7.8 s, a t0_s or dt_s edited, a row dropped or doubled) would apply each current
        # at the wrong moment
        if (abs(t0l - grid.t0) > 1e-9 * grid.dt or abs(dtl - grid.dt) > 1e-9 * grid.dt
                or rows != grid.table.shape[0]):
            # shown with the digits that tell them apart (an edited dt_s of 0.0010000001)
            prec = next(p for p in range(6, 18) if (f"{t0l:.{p}g}", f"{dtl:.{p}g}") != (f"{grid.t0:.{p}g}",
                                                                                  f"{grid.dt:.{p}g}")
                        or rows != grid.table.shape[0] or p == 17)
            raise ParameterError(f"the learned feedforward holds {rows} samples from t0_s = {t0l:.{prec}g} s every "
                                 f"dt_s = {dtl:.{prec}g} s, and this cycle's plan {grid.table.shape[0]} from "
                                 f"{grid.t0:.{prec}g} s every {grid.dt:.{prec}g} s ({traj.duration:.6g} s): a "
                                 "correction in time fits only the plan it was learned on (the same task, rig, "
                                 "limits and planner); start without it")
        # the learning law bounds each current to a share of its valve's rated current:
        # more is a file edited, or one learned with other valves, not a correction to apply
        from ..learning import BOUND_FRACTION
        bounds = ilc.bound_A if ilc is not None else tuple(BOUND_FRACTION * a.valve.rated_current
                                                           for a in (design.horizontal, design.tilt))
        for k, act in enumerate(("horizontal", "tilt")):
            peak = float(np.max(np.abs(np.asarray(tab)[:, k])))
            if peak > bounds[k] * (1 + 1e-9):
                i = int(np.argmax(np.abs(np.asarray(tab)[:, k])))
                raise ParameterError(f"the learned feedforward's {act} current reaches {peak * 1e3:.4g} mA (sample "
                                     f"{i}), beyond the {bounds[k] * 1e3:.4g} mA the learning law gives this rig (half "
                                     f"its valve's rated current): a file edited, or learned with other valves; start "
                                     "without it")
        if learned_plan is not None and learned_plan != plan_digest(grid):
            raise ParameterError("the learned feedforward was learned on another plan of this task (the same duration, "
                                 "another path: setpoints changed or reordered?): a correction in time fits only the "
                                 "plan it was learned on; start without it")
    grid = check_cycle_period(inner, design, traj)
    # what the sensors show per metre: their true gain against the one the controller was built on
    scale = DesignedFor(inner, design).sensor_scale(rig)
    from .dig import setpoint_holding_check
    warnings, out = setpoint_holding_check(rig, task), []
    best_norm, prev_correction, active = np.inf, None, learning
    cur_task = task
    sim = None
    for k in range(cycles):
        ctl = DesignedFor(LearnedFeedforward(inner, correction), design)
        ref = as_reference(design, traj)
        noise = sensor_noise.sample(rng, ref.table.shape[0]) if sensor_noise is not None else np.zeros((ref.table.shape[0], 2))
        table = ref.table.copy()
        strokes = (design.horizontal.cylinder.stroke, design.tilt.cylinder.stroke)
        for a in range(2):   # the controller sees x + noise: the same as a reference r - noise
            table[:, a] = np.clip(table[:, a] - noise[:, a], 0.0, strokes[a])
        noisy = type(ref)(ref.t0, ref.dt, table)
        kw = {}
        soil_k = _vary_soil(soil, rng, soil_variation)
        if soil_k is not None:
            kw["soil"] = soil_k
        sim = simulate(rig, noisy, ctl, output_rate=1.0 / grid, **kw)
        if sensor_noise is not None:
            sim = sim.against(ref)    # its record against the plan: the true error, not the noisy one
        n = min(sim.t.size, ref.table.shape[0])
        true_err = np.column_stack([ref.table[:n, 0] - sim.xp[:n], ref.table[:n, 1] - sim.xm[:n]])
        meas_err = ref.table[:n, :2] - np.column_stack([sim.xp[:n], sim.xm[:n]]) * scale - noise[:n]
        moving = np.abs(ref.table[:n, 2:4]) > 1e-4
        rated = np.array([design.horizontal.valve.rated_current, design.tilt.valve.rated_current])
        cur = np.column_stack([sim.current_h[:n], sim.current_t[:n]])
        sat = [float(np.mean(np.abs(cur[moving[:, a], a]) >= 0.99 * rated[a])) if moving[:, a].any() else 0.0
               for a in range(2)]
        # what the cycle showed the oil, the supply or the valves could not give
        shown = [w for w in sim.physics()["warnings"] if w not in sim.settings.get("warnings", [])]
        entry = {"cycle": k + 1, "cycle_time_s": float(traj.duration), "warnings": shown,
                 "horizontal": {"max_error_mm": float(np.max(np.abs(true_err[:, 0]))) / MM,
                                "rms_error_mm": float(np.sqrt(np.mean(true_err[:, 0] ** 2))) / MM},
                 "tilt": {"max_error_mm": float(np.max(np.abs(true_err[:, 1]))) / MM,
                          "rms_error_mm": float(np.sqrt(np.mean(true_err[:, 1] ** 2))) / MM},
                 "saturation": {"horizontal": sat[0], "tilt": sat[1]}, "replanned": False,
                 "learning": "off" if not learning else ("on" if active else "stopped")}
        if isinstance(inner, AdaptiveFeedforwardController):
            entry["flow_gain_estimate"] = [float(v) for v in inner.theta]
        out.append(entry)
        if progress is not None:
            progress((k + 1) / cycles)
        if learning and active and k == cycles - 1 and np.isfinite(best_norm):
            # the last cycle is held to the others too: the correction written back is the
            # one that did best, not one that made the tracking worse
            norm = float(np.sqrt(np.mean(meas_err ** 2)))
            if norm > 1.1 * best_norm:
                correction = prev_correction
                entry["learning"] = "taken back"
                warnings.append(f"cycle {k + 1}: the error grew ({norm / MM:.4g} mm rms against {best_norm / MM:.4g} "
                                "mm): its correction is taken back, and what was learned is the one before it")
        if not learning or k == cycles - 1:
            continue
        theta = np.asarray(getattr(inner, "theta", np.ones(2)), float)
        adapting = not inner.frozen   # this cycle's estimates moved while it ran: the loop did not repeat
        inner.frozen = True          # from here the loop must repeat: the learning takes over
        weak = [a for a in range(2) if sat[a] > 0.005]
        if replan and weak:
            leak = getattr(inner, "leakage", None)
            fac = np.ones(2)
            for a in weak:
                cip = (design.horizontal, design.tilt)[a].cylinder.leakage if leak is None else leak[a]
                f = replan_scale(design, sim, ref, theta[a], cip, a)
                fac[a] = f if f < 1.0 else 0.97      # saturated although the law says it fits: 3 % less
            cur_task = _slowed_task(cur_task, traj, fac)
            new_traj = plan(design, cur_task, method=planner)
            # the axes that did not saturate keep what they learnt (this cycle's update), carried
            # to the new timing along the path; the re-planned axes start afresh
            keep = None
            if active:
                upd = ilc_update(ilc, _on_grid(correction, ref.t[:n]), meas_err, ref.dt)
                if adapting:
                    upd = _after_settling(upd, ref.t[:n], inner.settled_after(design))
                upd[:, weak] = 0.0
                new_ref = as_reference(design, new_traj)
                keep = (new_ref.t0, new_ref.dt, remap_along_path(upd, ref.table[:n, :2], new_ref.table[:, :2],
                                                                 (design.horizontal.cylinder.stroke,
                                                                  design.tilt.cylinder.stroke)))
                if not np.any(keep[2]):
                    keep = None
            traj = new_traj
            replanned = {k: [float(v) for v in getattr(cur_task.limits, k)] for k in ("velocity", "acceleration", "jerk")}
            correction, prev_correction, best_norm = keep, None, np.inf
            entry["replanned"] = True
            warnings.append(f"cycle {k + 1}: the {' and '.join(('horizontal', 'tilt')[a] for a in weak)} valve "
                            f"saturated ({', '.join(f'{100 * sat[a]:.1f} %' for a in weak)} of the motion; flow gain "
                            f"{', '.join(f'{theta[a]:.3f}' for a in weak)} of the model's, leak "
                            f"{', '.join(f'{_leak_ratio(inner, design, a):.2f}' for a in weak)} of the model's): "
                            "re-planned with its "
                            f"peak speed scaled by {', '.join(f'{fac[a]:.3f}' for a in weak)} (cycle "
                            f"{traj.duration:.2f} s)")
            continue
        if not active:
            continue
        norm = float(np.sqrt(np.mean(meas_err ** 2)))
        if norm > 1.1 * best_norm:
            correction, active = prev_correction, False
            warnings.append(f"cycle {k + 1}: the error grew ({norm / MM:.4g} mm rms against {best_norm / MM:.4g} mm): "
                            "the last update is taken back and learning stopped")
            continue
        best_norm = min(best_norm, norm)
        prev_correction = correction
        upd = ilc_update(ilc, _on_grid(correction, ref.t[:n]), meas_err, ref.dt)
        if adapting:
            upd = _after_settling(upd, ref.t[:n], inner.settled_after(design))
        correction = (ref.t0, ref.dt, upd)
    warnings += _cycle_warnings(out)
    return CyclesResult(out, traj, sim, correction if learning else None, ilc, warnings,
                        replanned if learning and correction is not None else None)


#: the largest cycle-to-cycle soil variation (a factor in 1 +- it on cohesion and density;
#: the CLI's --soil-variation too): at 1 a soil could lose all its cohesion
SOIL_VARIATION_MAX = 0.9


def check_cycle_args(seed, soil_variation, sensor_noise, soil=None) -> tuple:
    """``(seed, soil_variation)`` checked (a variation of None is the default 0.2; one
    given without a `soil` is refused: there is nothing to vary), `sensor_noise` a
    SensorNoise or None and `soil` a Soil or None: the arguments the cycles take
    (run_robustness checks them before drawing any rig)."""
    from .._args import real, whole
    from ..errors import ParameterTypeError
    from ..plant.soil import Soil
    if soil is not None and not isinstance(soil, Soil):
        raise ParameterTypeError(f"soil = {soil!r:.40} must be a digtwin.plant.soil.Soil (e.g. Soil.default()) "
                                 "or None (the CLI's --soil fee is Soil.default())")
    if soil_variation is not None and soil is None:
        raise ParameterError(f"soil_variation = {soil_variation!r:.40} varies the soil from one cycle to the next, but "
                             "soil is None (no soil): give soil (e.g. digtwin.plant.soil.Soil.default()) or leave "
                             "soil_variation out")
    soil_variation = real(0.2 if soil_variation is None else soil_variation, "soil_variation", "-", 0.0,
                          SOIL_VARIATION_MAX)
    if sensor_noise is not None and not isinstance(sensor_noise, SensorNoise):
        raise ParameterTypeError(f"sensor_noise = {sensor_noise!r:.40} must be a digtwin.tasks.cycles.SensorNoise "
                                 "or None")
    return whole(seed, "seed", 0), soil_variation


def check_cycle_period(controller, rig, traj) -> float:
    """The plan's sample period [s], at which the cycles are compared with it and learnt
    from; ParameterError where `controller`'s period on `rig` does not divide it."""
    from .._args import divides
    from ..reference import as_reference
    Ts = controller.sample_time(rig)
    grid = as_reference(rig, traj).dt
    if not divides(Ts, grid):
        raise ParameterError(f"the controller's sample time {Ts:g} s (controller.sample_time) does not divide the "
                             f"plan's {grid:g} s samples, at which the cycles are compared and learnt from: give "
                             f"a period of {grid:g} s or a whole fraction of it (a single run, digtwin simulate or "
                             "dig without --cycles, takes any)")
    return grid


def _with_limits(task, limits, rig, name: str = "learned_limits"):
    """`task` with the velocity, acceleration and jerk limits of `limits` ({name: [h, t]} SI),
    checked as a task file's are (within the span of `rig`'s default limits); errors name
    them `name` (a learned file's key: replanned_limits)."""
    from ..trajectory.task import _validate
    arrays = check_learned_limits(limits, name)
    try:
        new = _validate(rig, task.setpoints, task.limits.replace(**arrays), task.name, task.end_time)
    except ParameterError as exc:
        raise ParameterError(f"{name}: {exc}") from None
    return dataclasses.replace(new, soil=task.soil)


def check_learned_limits(limits, name: str = "learned_limits") -> dict:
    """``{velocity, acceleration, jerk: array (2,)}`` from a learned file's re-planned limits;
    ParameterError naming what is wrong."""
    from collections.abc import Mapping
    if not isinstance(limits, Mapping) or set(limits) != {"velocity", "acceleration", "jerk"}:
        raise ParameterError(f"{name} = {limits!r:.80} must hold velocity, acceleration and jerk, each "
                             "[horizontal, tilt] (SI)")
    arrays = {}
    for k, v in limits.items():
        ok = isinstance(v, (list, tuple, np.ndarray)) and all(
            isinstance(e, (int, float, np.integer, np.floating)) and not isinstance(e, (bool, np.bool_)) for e in v)
        a = np.asarray(v, float) if ok else np.array([np.nan])
        if a.shape != (2,) or not np.all(np.isfinite(a) & (a > 0)):
            raise ParameterError(f"{name}: {k} = {v!r:.60} must be two positive numbers [horizontal, tilt] (SI)")
        arrays[k] = a
    return arrays


def _cycle_warnings(cycles) -> list:
    """One line for each run of consecutive cycles whose physics warnings say the same
    (their numbers aside), with the last of them's numbers: a thousand cycles with a
    saturated valve give one line, not a thousand."""
    import re
    lines, start, key, prev = [], None, None, None
    for c in cycles + [None]:
        k = None if c is None or not c["warnings"] else re.sub(r"\d+(\.\d+)?", "#", "; ".join(c["warnings"]))
        if k != key:
            if key is not None:
                first, last = start["cycle"], prev["cycle"]
                which = f"cycle {first}" if first == last else f"cycles {first}-{last} (the numbers of cycle {last})"
                lines.append(f"{which}: " + "; ".join(prev["warnings"]))
            start, key = c, k
        prev = c
    return lines
