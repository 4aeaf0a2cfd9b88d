"""One entry point for the planners: :func:`plan`."""

from __future__ import annotations

from ..errors import ParameterError
from .optimal import plan_optimal
from .task import setpoint_number
from .thesis import plan_thesis

__all__ = ["plan", "PLANNERS"]

#: planners by name
PLANNERS = {"thesis": plan_thesis, "optimal": plan_optimal}


#: the longest plan a task may have [s]: a day (the dig cycle takes 14 s; limits at the
#: allowed thousandth of the rig's defaults make hours); beyond, the planner's time grid
#: loses the setpoints' millimetres, and a valve or limit that slow is a typo or a unit
MAX_PLAN_DURATION = 86400.0


def _check_duration(rig, task) -> None:
    """Refuse, before planning, a task whose setpoints the velocity limits cannot join
    within MAX_PLAN_DURATION: its shortest time is at least the sum over the segments of
    the slower piston's travel over its velocity limit."""
    import numpy as np
    d = np.abs(np.diff(np.asarray(task.pistons, float), axis=0))
    v = np.asarray(task.limits.velocity, float)
    least = float(np.sum(np.max(d / v, axis=1))) if d.size else 0.0
    if least > MAX_PLAN_DURATION:
        k = int(np.argmax(np.sum(d / v, axis=0)))
        axis = ("horizontal", "tilt")[k]
        raise ParameterError(f"the task takes at least {least:.4g} s ({least / 86400:.3g} days) at its velocity "
                             f"limits ({axis} {v[k]:.3g} m/s, from the rig's {axis} valve unless the task sets it), "
                             f"more than a plan may ({MAX_PLAN_DURATION:g} s, a day): a valve's nominal_flow or a "
                             "velocity limit that small is a typo or a unit")


def plan(rig, task, method: str = "optimal", **kwargs):
    """Plan a trajectory for `task` on `rig`.

    Parameters
    ----------
    rig : Rig
    task : Task (see :func:`digtwin.load_task`, :func:`digtwin.trajectory.task_from_setpoints`)
    method : {"optimal", "thesis"}
        "thesis": the seed's generator (one quintic time map per section);
        "optimal": minimum time under velocity, acceleration and jerk limits.

    Returns
    -------
    Trajectory, verified: every limit holds (exact extrema), setpoints passed.

    Raises
    ------
    ParameterError, PlanningError
    """
    from .._args import require_rig
    from .task import setpoint_number, Task
    require_rig(rig)
    if not isinstance(task, Task):
        from ..errors import ParameterTypeError
        raise ParameterTypeError(f"task = {task!r:.60} must be a digtwin Task (from digtwin.load_task or "
                             "digtwin.task_from_setpoints)")
    if not isinstance(method, str):
        from ..errors import ParameterTypeError
        raise ParameterTypeError(f"method = {method!r:.60} must be one of " + ", ".join(repr(k) for k in PLANNERS))
    try:
        planner = PLANNERS[method]
    except KeyError:
        raise ParameterError(f"method = {method!r} is not known: choose one of "
                             + ", ".join(repr(k) for k in PLANNERS)) from None
    import inspect
    known = [p for p in inspect.signature(planner).parameters if p not in ("rig", "task")]
    bad = sorted(set(kwargs) - set(known))
    if bad:
        raise ParameterError(f"plan(..., {bad[0]}=...) is not an option of the {method} planner"
                             + (f": it takes {', '.join(known)}" if known else ": it takes none"))
    _check_duration(rig, task)
    from ..errors import DigtwinError
    try:
        traj = planner(rig, task, **kwargs)
    except DigtwinError as exc:
        exc.of_task = True     # the task cannot be planned so: an edge that read it from a file names the file
        raise
    sps = task.setpoints
    unused = [i for i in range(1, len(sps) - 1) if sps[i].blend > 0
              and not (method == "optimal" and not sps[i].static and sps[i].path == "line" and sps[i + 1].path == "line")]
    if unused:
        traj.info.setdefault("notes", []).append(
            f"the blend of setpoint(s) {', '.join(str(setpoint_number(i)) for i in unused)} rounds no corner and is not used: a blend rounds "
            "two straight lines meeting at a dynamic setpoint" + ("" if method == "optimal" else " (optimal planner)"))
    if sps[0].path != "spline":
        traj.info.setdefault("notes", []).append(
            f"setpoint 1 starts the task: its path = {sps[0].path!r} describes the segment arriving at a setpoint, "
            "and none arrives there; it is not used")
    if method == "optimal" and task.end_time is not None:
        traj.info.setdefault("notes", []).append(
            f"the task's end_time = {task.end_time:g} s is the seed's method's first guess of a section's time; the "
            f"optimal planner makes the fastest plan within the limits ({traj.duration:.3f} s) and does not use it")
    elif method == "thesis" and task.end_time is not None:
        traj.info.setdefault("notes", []).append(
            f"the task's end_time = {task.end_time:g} s is the first guess of the sections' times; the seed's "
            f"iteration (5.14)-(5.15) scales each until its critical limit is met, so the plan ({traj.duration:.3f} s) "
            "is the same from any guess (only the number of iterations changes)")
    return traj
