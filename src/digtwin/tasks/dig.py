"""The autonomous dig task (seed chapter 6): plan the cycle, run it in closed loop,
compare generated and executed, tabulate the errors as tables 6.1/6.2."""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..control import Controller, make_controller
from ..errors import ParameterError
from ..trajectory.task import setpoint_number
from ..units import MM

__all__ = ["run_dig", "DigResult", "default_dig_task", "SEED_RESULTS"]

#: the seed's tables 6.1 / 6.2: max |e| of the dig task with P control (mm, % as printed)
SEED_RESULTS = {
    "hydraulic motion system (rig)": {"horizontal": (18.0, 6.0), "tilt": (14.0, 9.0)},
    "numeric model": {"horizontal": (36.0, 17.0), "tilt": (10.0, 6.0)},
}


def default_dig_task(rig):
    """The shipped dig task (``data/dig_task.toml``) validated against `rig`."""
    import tomllib
    from ..trajectory.task import task_from_dict
    text = resources.files("digtwin").joinpath("data/dig_task.toml").read_text()
    return task_from_dict(rig, tomllib.loads(text), "dig")


@dataclass
class DigResult:
    """The planned trajectory, the simulation and the summary of a dig cycle."""

    trajectory: object
    simulation: object
    summary: dict


def _path_error(traj, sim):
    """Max distance [m] of the executed end-effector from the planned one at the same
    time, and from the planned path (closest point)."""
    s = traj.sample(sim.settings.get("output_rate_Hz", 1000.0))      # at the run's own samples
    n = min(s["t"].size, sim.t.size)
    ex, ey = sim.x_L[:n], sim.y_L[:n]
    tracking = float(np.max(np.hypot(ex - s["x"][:n], ey - s["y"][:n])))
    from scipy.spatial import cKDTree
    # both point sets on a 10 um lattice, each point once: a slow plan (hours of small
    # valves) holds millions of samples, nearly all repeats, on which a k-d tree's query
    # crawls; the distance is then exact to 10 um
    res = 1e-5
    path, done = (np.unique(np.round(np.column_stack(p) / res), axis=0) * res
                  for p in ((s["x"], s["y"]), (ex, ey)))
    dev = float(np.max(cKDTree(path).query(done)[0]))
    return tracking, dev


def setpoint_holding_check(rig, task) -> list[str]:
    """:func:`digtwin.statics.holding_check` at the task's setpoints, each named by its
    number and coordinates."""
    from ..statics import holding_check
    labels = [f"setpoint {setpoint_number(i)} ({sp.x:.3f}, {sp.y:.3f}) m" for i, sp in enumerate(task.setpoints)]
    out = holding_check(rig, task.pistons[:, 0], task.pistons[:, 1], labels=labels)
    from ..statics import max_speeds, supply_speed_factor
    sup = rig.supply
    for k, (a, vmax) in enumerate(zip(("horizontal", "tilt"), max_speeds(rig))):   # limits the valves cannot deliver
        act = rig.actuator(a)
        f = supply_speed_factor(rig, a)           # without load at this supply (2.8)
        v = float(task.limits.velocity[k])
        if v > vmax:
            from ..units import BAR, show_outside
            vs, _, ms = show_outside(v, None, vmax, 3)
            how = ("qN/A without load" if abs(f - 1.0) < 1e-9 else
                   f"qN/A without load, scaled by the root of the {(sup.pressure - sup.return_pressure) / BAR:.4g} bar "
                   f"supply over the {act.valve.rated_pressure_drop / BAR:.4g} bar qN is rated at")
            out.append(f"the task's {a} velocity limit {vs} m/s is above what the {a} valve delivers "
                       f"({ms} m/s, {how}): the plan asks for more than the valve can give, "
                       "the valve will saturate and the piston lag")
    return out


def run_dig(rig, task=None, *, planner: str = "optimal", controller: str | Controller = "feedforward",
            formulation: str = "two-chamber", soil=None, progress=None, trajectory=None) -> DigResult:
    """Plan and run the dig cycle; returns a :class:`DigResult`.

    Parameters
    ----------
    rig : Rig
    task : Task, optional
        default the shipped dig task.
    planner : {"optimal", "thesis"}
    controller : name ("p", "feedforward", "pressure-feedback") or Controller
    formulation : {"two-chamber", "thesis"}
    soil : Soil, optional
        soil-tool interaction (None: digging in air).
    progress : callable, optional
        ``progress(fraction)``.
    trajectory : Trajectory, optional
        the task's plan by `planner`, if made already (it is then not made again).
    """
    from .._args import require_rig
    from ..simulate import simulate
    from ..trajectory import plan
    require_rig(rig)
    if progress is not None and not callable(progress):
        raise ParameterError(f"progress = {progress!r:.40} must be a callable progress(fraction), or None")
    if planner not in ("optimal", "thesis"):
        raise ParameterError(f"planner = {planner!r} is not known: choose 'optimal' or 'thesis'")
    task = default_dig_task(rig) if task is None else task
    from ..errors import ParameterTypeError
    from ..trajectory import Trajectory
    if not isinstance(controller, (str, Controller)):
        raise ParameterTypeError(f"controller = {controller!r:.60} must be a controller name "
                                 "(e.g. 'feedforward') or a digtwin.control.Controller")
    ctl = make_controller(controller) if isinstance(controller, str) else controller
    if trajectory is not None and not isinstance(trajectory, Trajectory):
        raise ParameterTypeError(f"trajectory = {trajectory!r:.60} must be a digtwin Trajectory (digtwin.plan) or None")
    if trajectory is not None and (trajectory.task is not task or trajectory.rig is not rig):
        raise ParameterError("trajectory must be the plan of this task on this rig (digtwin.plan(rig, task))")
    traj = plan(rig, task, method=planner) if trajectory is None else trajectory
    if progress is not None:
        progress(0.05)
    kwargs = {} if soil is None else {"soil": soil}
    held = setpoint_holding_check(rig, task)
    sim = simulate(rig, traj, ctl, formulation=formulation,
                   progress=None if progress is None else (lambda f: progress(0.05 + 0.9 * f)), **kwargs)
    s = sim.summary()
    tracking, deviation = _path_error(traj, sim)
    summary = {
        "task": task.name, "planner": planner, "controller": ctl.describe(rig), "formulation": formulation,
        "soil": None if soil is None else soil.describe(),
        "cycle_time_s": traj.duration,
        "section_durations_s": traj.summary()["section_durations_s"],
        "active_constraint": traj.active,
        "utilisation": {k: {a: d["utilisation"] for a, d in v.items()} for k, v in traj.utilisation.items()},
        # the plan's rounded corners (their deviations, verified), the corners stopped at
        # and its notes, as plan.json has them
        "blends": traj.info.get("blends", []), "stops_at_corners": traj.info.get("stops_at_corners", []),
        "plan_notes": list(traj.info.get("notes", [])),
        "tracking": {a: s[a] for a in ("horizontal", "tilt")},
        "max_end_effector_tracking_error_mm": tracking / MM,
        "max_end_effector_path_deviation_mm": deviation / MM,
        "peak_pressure_bar": s["peak_pressure_bar"], "min_pressure_bar": s["min_pressure_bar"],
        "energy_supply_J": s["energy_supply_J"], "work_hydraulic_J": s["work_hydraulic_J"],
        "friction_loss_J": s["friction_loss_J"],
        "bucket_fill_kg": float(sim.load_mass[-1] - sim.load_mass[0]),
        "cavitation_s": s["cavitation_s"], "above_supply_s": s["above_supply_s"],
        "valve_saturated_fraction": s["valve_saturated_fraction"],
        # the setpoint check (held) already said what the reference's own checks say: a
        # plan within the task's limits asks more speed of a valve only if a limit does
        "warnings": held + [w for w in s["warnings"]
                            if not w.startswith(("the supply cannot hold", "the reference asks"))],
        "simulation_wall_s": sim.stats["wall_s"], "planning_s": traj.compute_time_s,
        "seed_tables_6_1_6_2": SEED_RESULTS,
    }
    if progress is not None:
        progress(1.0)
    return DigResult(traj, sim, summary)
