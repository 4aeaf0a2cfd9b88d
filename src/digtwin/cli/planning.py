"""The command line: plan and gui."""

from __future__ import annotations

from pathlib import Path


from ._common import (_UsageError, _emit, _rig, _task, _write_summary)


_FORMATS = ("csv", "json", "mat", "ros2")


def _formats(text: str) -> set:
    names = [f.strip() for f in text.split(",")]
    got = set(names)
    bad = sorted(got - set(_FORMATS))
    if bad or "" in got:
        raise _UsageError(f"--format = {text!r}: choose from {', '.join(_FORMATS)} (a comma list)")
    return got


def _cmd_plan(args):
    from ..io import export_trajectory
    from ..plots import figure_plan_path, figure_plan_profiles, save_figure
    from ..trajectory import plan
    rig = _rig(args)
    task = _task(args, rig)
    traj = plan(rig, task, method=args.method)
    summary = traj.summary()
    formats = _formats(args.format)
    if args.out:
        out = Path(args.out)
        files = []
        if formats & {"csv", "json", "mat"}:
            from ..budget import check_output
            from ..io import TRAJECTORY_UNITS
            check_output(traj.duration * 1000.0, len(TRAJECTORY_UNITS),
                         f"the trajectory of {traj.duration:.4g} s (1 kHz samples)",
                         "raise the task's limits for a shorter plan, write only --format ros2, or raise the budget")
            files += [f for f in export_trajectory(traj, out) if f.suffix[1:] in formats]
        if "ros2" in formats:
            from ..io import write_ros2_trajectory
            files.append(write_ros2_trajectory(out / "trajectory_ros2.yaml", traj, rate=args.ros2_rate))
        files += save_figure(figure_plan_path(rig, traj), out / "path")
        files += save_figure(figure_plan_profiles(traj), out / "profiles")
        files.append(_write_summary(args, out / "plan.json", summary))
        summary["files"] = [str(f) for f in files]
    a = traj.active
    text = (f"task {task.name}, method {args.method}: {traj.duration:.3f} s "
            f"(sections {', '.join(f'{d:.2f}' for d in summary['section_durations_s'])} s), "
            f"active constraint: {a['piston']} {a['limit']} at t = {a['t']:.2f} s, "
            f"computed in {traj.compute_time_s * 1e3:.1f} ms")
    for name in ("velocity", "acceleration", "jerk"):
        u = traj.utilisation[name]
        text += (f"\n  {name}: horizontal {100 * u['horizontal']['utilisation']:.1f} %, "
                 f"tilt {100 * u['tilt']['utilisation']:.1f} % of the limit")
    for n in traj.info.get("notes", []):
        text += f"\n  note: {n}"
    if args.out:
        text += "\nwrote " + ", ".join(summary["files"])
    _emit(args, summary, text)


def _cmd_gui(args):
    from ..gui import run_gui
    rig = _rig(args)
    run_gui(rig, _task(args, rig), method=args.method, out_dir=args.out)
    _emit(args, {"closed": True}, "digtwin gui: closed")
