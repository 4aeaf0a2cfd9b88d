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
    if len(got) < len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise _UsageError(f"--format = {text!r} names {', '.join(twice)} twice: give each format once")
    return got


def _cmd_plan(args):
    from ..io import export_trajectory
    from ..plots import figure_plan_path, figure_plan_profiles, save_figure
    from ..trajectory import plan
    rig = _rig(args)
    task = _task(args, rig)
    traj = plan(rig, task, method=args.method)
    from ..tasks.dig import setpoint_holding_check
    summary = traj.summary()
    # what dig would warn of before running it: a load the supply cannot hold at a
    # setpoint, a velocity limit above what a valve delivers
    summary["warnings"] = setpoint_holding_check(rig, task)
    formats = _formats("csv,json,mat" if args.format is None else args.format)
    if args.format is not None and not args.out:
        raise _UsageError(f"--format {args.format} chooses the files --out writes: give --out FOLDER")
    if args.ros2_rate is not None and "ros2" not in formats:
        raise _UsageError(f"--ros2-rate {args.ros2_rate:g} sets the points per second of the ROS 2 trajectory: "
                          "add ros2 to --format")
    if args.out:
        out = Path(args.out)
        files = []
        if formats & {"csv", "json", "mat"}:      # io.TRAJECTORY_FORMATS
            from ..budget import check_output
            from ..io import TRAJECTORY_FORMATS, TRAJECTORY_UNITS
            check_output(traj.duration * 1000.0, len(TRAJECTORY_UNITS),
                         f"the trajectory of {traj.duration:.4g} s (1 kHz samples)",
                         "raise the task's limits for a shorter plan, write only --format ros2, or raise the budget")
            files += export_trajectory(traj, out, formats=tuple(f for f in TRAJECTORY_FORMATS if f in formats))
        if "ros2" in formats:
            from ..io import write_ros2_trajectory
            files.append(write_ros2_trajectory(out / "trajectory_ros2.yaml", traj, rate=100.0 if args.ros2_rate is None else args.ros2_rate))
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
    for w in summary["warnings"]:
        text += f"\n  warning: {w}"
    if args.out:
        text += "\nwrote " + ", ".join(summary["files"])
    _emit(args, summary, text)


def _cmd_gui(args):
    from ..gui import run_gui
    rig = _rig(args)
    run_gui(rig, _task(args, rig), method=args.method, out_dir=args.out)
    _emit(args, {"closed": True}, "digtwin gui: closed")
