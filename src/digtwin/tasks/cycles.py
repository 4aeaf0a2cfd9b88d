"""The dig cycle repeated on one machine: each cycle's soil a little different, the sensors
noisy, and (with ``controller="ilc"``) a controller that learns from every cycle.

``ilc``: the feedforward controller with online flow-gain adaptation
(:class:`~digtwin.control.AdaptiveFeedforwardController`, in the first cycle; its
estimates then held, so that the loop repeats) plus a learned feedforward current
(:mod:`digtwin.learning`), updated after every cycle from that cycle's measured
tracking error. Two things a practitioner does on top of the update law:
* **re-plan where the valve cannot deliver**: learning cannot add flow a saturated valve
  does not have. If an axis's current sat at its limit while it moved (more than 1 %
  of the moving samples) and the adaptation found its valve weaker than the model's
  (theta < 1), the cycle is planned again with that axis's velocity, acceleration and
  jerk limits scaled by 0.97 theta, and the learning starts afresh on the new plan;
* **stop learning when it stops helping**: if a cycle's error (the measured error's
  2-norm) grows by more than 10 % over the best so far, the last update is taken back,
  learning stops and a warning says so.

Numerical core: no files; the learned correction is returned (and given back through
``learned``) as ``(t0, dt, array (n, 2))``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..units import MM

__all__ = ["SensorNoise", "CyclesResult", "run_cycles", "LEARNING_CONTROLLERS"]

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

    def errors(self) -> np.ndarray:
        """(cycles, 2) max |tracking error| [m]."""
        return np.array([[c["horizontal"]["max_error_mm"] * MM, c["tilt"]["max_error_mm"] * MM]
                         for c in self.cycles])


def _vary_soil(soil, rng, variation):
    if soil is None or variation <= 0:
        return soil
    f = 1.0 + rng.uniform(-variation, variation, 2)
    return dataclasses.replace(soil, cohesion=soil.cohesion * f[0], density=soil.density * f[1])


def _scaled_task(task, scale):
    lim = task.limits
    s = np.asarray(scale, float)
    return dataclasses.replace(task, limits=lim.replace(velocity=lim.velocity * s, acceleration=lim.acceleration * s,
                                                        jerk=lim.jerk * s))


def run_cycles(rig, task=None, *, controller="ilc", cycles: int = 5, design=None, planner: str = "optimal",
               soil=None, soil_variation: float = 0.2, sensor_noise: SensorNoise | None = SensorNoise(),
               seed: int = 0, learned=None, replan: bool = True, gamma: float = 0.7,
               progress=None) -> CyclesResult:
    """Run `cycles` dig cycles on `rig` (the machine) with a controller and a plan made
    on `design` (default `rig`: the controller knows the machine).

    Parameters
    ----------
    controller : "ilc", another controller name, or a Controller (repeated, no learning)
    soil, soil_variation : the task's soil and its cycle-to-cycle variation (cohesion and
        density each by a uniform factor in 1 +- `soil_variation`)
    sensor_noise : SensorNoise or None; enters the loop and the measured error
    learned : a correction from an earlier session, (t0, dt, (n, 2) A), to start from
    """
    from ..control import AdaptiveFeedforwardController, Controller, DesignedFor, LearnedFeedforward, make_controller
    from ..learning import design_ilc, ilc_update
    from ..reference import as_reference
    from ..simulate import simulate
    from ..trajectory import plan
    from .dig import default_dig_task
    if not isinstance(cycles, int) or isinstance(cycles, bool) or not 1 <= cycles <= 1000:
        raise ParameterError(f"cycles = {cycles!r} must be an integer from 1 to 1000")
    if not (0.0 <= soil_variation < 1.0):
        raise ParameterError(f"soil_variation = {soil_variation!r} must be in [0, 1)")
    design = rig if design is None else design
    task = default_dig_task(design) if task is None else task
    learning = controller == "ilc"
    if learning:
        inner = AdaptiveFeedforwardController()
    elif isinstance(controller, Controller):
        inner = controller
    else:
        inner = make_controller(controller)
    ilc = design_ilc(design, gamma=gamma) if learning else None
    correction = learned if learning else None
    rng = np.random.default_rng(seed)
    traj = plan(design, task, method=planner)
    warnings, out = [], []
    best_norm, prev_correction, active = np.inf, None, learning
    scale = np.ones(2)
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
        sim = simulate(rig, noisy, ctl, **kw)
        n = min(sim.t.size, ref.table.shape[0])
        true_err = np.column_stack([ref.table[:n, 0] - sim.xp[:n], ref.table[:n, 1] - sim.xm[:n]])
        meas_err = true_err - noise[:n]
        moving = np.abs(ref.table[:n, 2:4]) > 1e-4
        rated = np.array([design.horizontal.valve.rated_current, design.tilt.valve.rated_current])
        cur = np.column_stack([sim.current_h[:n], sim.current_t[:n]])
        sat = [float(np.mean(np.abs(cur[moving[:, a], a]) >= 0.99 * rated[a])) if moving[:, a].any() else 0.0
               for a in range(2)]
        entry = {"cycle": k + 1, "cycle_time_s": float(traj.duration),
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
        if not learning or k == cycles - 1:
            continue
        theta = np.asarray(getattr(inner, "theta", np.ones(2)), float)
        inner.frozen = True          # from here the loop must repeat: the learning takes over
        weak = [a for a in range(2) if sat[a] > 0.01 and theta[a] < 1.0]
        if replan and weak:
            for a in weak:
                scale[a] *= 0.97 * theta[a]
            traj = plan(design, _scaled_task(task, scale), method=planner)
            correction, prev_correction, best_norm = None, None, np.inf
            entry["replanned"] = True
            warnings.append(f"cycle {k + 1}: the {' and '.join(('horizontal', 'tilt')[a] for a in weak)} valve "
                            f"saturated ({', '.join(f'{100 * sat[a]:.1f} %' for a in weak)} of the motion; flow gain "
                            f"{', '.join(f'{theta[a]:.3f}' for a in weak)} of the model's): re-planned with its "
                            f"limits scaled by {', '.join(f'{scale[a]:.3f}' for a in weak)} (cycle "
                            f"{traj.duration:.2f} s)")
            continue
        if not active:
            continue
        norm = float(np.sqrt(np.mean(meas_err ** 2)))
        if norm > 1.1 * best_norm:
            correction, active = prev_correction, False
            warnings.append(f"cycle {k + 1}: the error grew ({norm / MM:.3f} mm rms against {best_norm / MM:.3f} mm): "
                            "the last update is taken back and learning stopped")
            continue
        best_norm = min(best_norm, norm)
        u = np.zeros((n, 2)) if correction is None else np.column_stack(
            [np.interp(ref.t[:n], correction[0] + correction[1] * np.arange(correction[2].shape[0]),
                       correction[2][:, a], left=0.0, right=0.0) for a in range(2)])
        prev_correction = correction
        correction = (ref.t0, ref.dt, ilc_update(ilc, u, meas_err, ref.dt))
    return CyclesResult(out, traj, sim, correction if learning else None, ilc, warnings)
