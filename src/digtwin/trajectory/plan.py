"""One entry point for the planners: :func:`plan`."""

from __future__ import annotations

from ..errors import ParameterError
from .optimal import plan_optimal
from .task import setpoint_number
from .thesis import plan_thesis

__all__ = ["plan", "PLANNERS"]

#: planners by name
PLANNERS = {"thesis": plan_thesis, "optimal": plan_optimal}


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
        raise ParameterError(f"method = {method!r:.60} must be one of " + ", ".join(repr(k) for k in PLANNERS))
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
    traj = planner(rig, task, **kwargs)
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
