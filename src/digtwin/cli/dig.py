"""The command line: dig (one cycle or many) and robustness."""

from __future__ import annotations

from pathlib import Path


from ._common import (_soil_variation, _UsageError, _emit, _progress_bar, _provenance, _rig, _sensor_noise, _soil, _staged, _task, _write_summary)
from ..errors import DigtwinError, ParameterError


def _export_run(res, out: Path) -> list:
    """The planned trajectory and the closed-loop record of a dig run (CSV, .mat, Parquet)."""
    from ..io import export_series, export_trajectory
    from ..simulate import SERIES_UNITS
    names, data = res.simulation.table()
    return export_trajectory(res.trajectory, out) + export_series(out, "simulation", names, data, SERIES_UNITS)


def _check_dig_output(rig, task, planner: str):
    """The files of a dig run grow with its cycle (1 kHz samples of the plan and the
    record): refused before the run when over the output budget. Returns the plan (the
    run uses it)."""
    from ..budget import check_output
    from ..simulate import SERIES_UNITS
    from ..trajectory import plan
    from ..io import TRAJECTORY_UNITS
    traj = plan(rig, task, method=planner)
    check_output(traj.duration * 1000.0, len(TRAJECTORY_UNITS) + len(SERIES_UNITS) + 8,
                 f"the dig cycle of {traj.duration:.4g} s (1 kHz samples of the plan and the record)",
                 "raise the task's limits or the valves' nominal_flow for a shorter cycle, or raise the budget")
    return traj


def _cmd_robustness(args):
    from ..io import write_rows_csv
    from ..plots import figure_robustness, save_figure
    from ..rig import _read_toml
    from ..tasks.robustness import check_spreads, parse_spreads, run_robustness
    rig = _rig(args)
    task = _task(args, rig)
    spreads = None
    if args.spread:
        try:
            spreads = parse_spreads(_read_toml(args.spread, "uncertainty file"))
            check_spreads(rig, spreads)
        except ParameterError as exc:
            msg = str(exc)
            raise ParameterError(msg if args.spread in msg else f"--spread {args.spread}: {msg}") from None
    soil = _soil(args, task)
    bar, update = _progress_bar("robustness")
    try:
        res = run_robustness(rig, task, spreads=spreads, runs=args.runs, seed=args.seed, planner=args.planner,
                             controller=args.controller, soil=soil, cycles=args.cycles,
                             sensor_noise=_sensor_noise(args), soil_variation=_soil_variation(args, None),
                             progress=update)
    finally:
        bar.close()
    s = res.summary
    files = []
    if args.out:
        out = Path(args.out)
        cols, rows = res.rows()
        files.append(write_rows_csv(out / "runs.csv", cols, rows, {c: ("m" if c.startswith(("max", "rms")) else "-")
                                                                   for c in cols if c not in ("status", "reason", "warning")}))
        files += save_figure(figure_robustness(res), out / "robustness")
        if s.get("per_cycle"):
            from ..plots import figure_robustness_cycles
            files += save_figure(figure_robustness_cycles(s), out / "robustness_cycles")
        from ..io import write_toml
        # the spread the runs were drawn from, as a file --spread reads (the folder runs again)
        files.append(write_toml(out / "spread.toml", {"spread": {n: ({"rel_sd": e["rel_sd"], "source": e["source"]}
                                                                    if e["source"] else {"rel_sd": e["rel_sd"]})
                                                                for n, e in s["spreads"].items()}}))
        files.append(_write_summary(args, out / "robustness.json", s))
        s["files"] = [str(f) for f in files]
    lines = [f"robustness of task {s['task']} ({s['planner']} planner, {s['controller']['name']} controller "
             f"designed on the nominal rig), {s['runs']} rigs, seed {s['seed']}:"]
    for a in ("horizontal", "tilt"):
        m = {k: ("-" if v is None else f"{v:.2f}") for k, v in s["max_error"][a].items()}
        lines.append(f"  {a}: max |error| nominal {s['nominal'][a]['max_error_mm']:.2f} mm; over the rigs median "
                     f"{m['median_mm']} mm, 95 % {m['p95_mm']} mm, worst {m['max_mm']} mm")
    def mm(v):                   # a statistic of no run (every run failed) is "-"
        import math
        return "-" if v is None or not math.isfinite(v) else f"{v:.3f}"
    for pc in s.get("per_cycle", []):
        m = pc["max_error"]
        ct = pc["cycle_time_s"]
        span = f", up to {ct['max']:.2f} s" if ct["max"] > ct["median"] + 0.005 else ""
        lines.append(f"  cycle {pc['cycle']:3d} ({ct['median']:.2f} s{span}): horizontal 95 % "
                     f"{mm(m['horizontal']['p95_mm'])} mm, worst {mm(m['horizontal']['max_mm'])} mm; tilt 95 % "
                     f"{mm(m['tilt']['p95_mm'])} mm, worst {mm(m['tilt']['max_mm'])} mm")
    if s.get("per_cycle"):
        lines.append(f"  runs with a later cycle worse than the first: {len(s['runs_with_a_cycle_worse_than_the_first'])}"
                     + (f" ({len(s['runs_with_a_cycle_worse_than_the_first_by_more_than_the_sensor_step'])} by more than"
                        " the sensor's step)" if args.sensor_noise else ""))
    known = [e for e in s["sensitivity"] if any(e[a]["index"] is not None for a in ("horizontal", "tilt"))]
    if not known:
        varied = [e["parameter"] for e in s["sensitivity"] if e["parameter"] not in s.get("not_varied", [])]
        why = ("too few runs to tell (20 or more are needed)" if varied and s["runs"] < 20 else
               "nothing varies (every spread parameter's nominal value or rel_sd is 0)" if not varied else
               "the runs' errors do not spread enough to tell")
        lines.append(f"  what drives it: {why}")
    else:
        lines.append("  what drives it (share of the max error's spread each parameter explains, "
                     "horizontal / tilt):")
    for e in known[:4]:
        idx = [e[a]["index"] for a in ("horizontal", "tilt")]
        lines.append(f"    {e['parameter']:36s} " + " / ".join("  -  " if r is None else f"{r:.2f}" for r in idx))
    for w in s.get("warnings", []):
        lines.append(f"  warning: {w}")
    if s.get("not_varied"):
        lines.append("  not varied (their nominal value or their rel_sd is 0, so nothing moves them): "
                     + ", ".join(s["not_varied"]))
    if s["failures"]:
        f0 = s['failures'][0]
        lines.append(f"  {len(s['failures'])} run{'s' if len(s['failures']) != 1 else ''} failed (see runs.csv, column reason), e.g. run {f0['run']}: {f0['error']}")
    if files:
        lines.append("wrote " + ", ".join(str(f) for f in files))
    _emit(args, s, "\n".join(lines))


def _dig_cycles(args, rig, task, soil):
    """dig --cycles N: the cycle repeated on the rig, each cycle's errors, the learning."""
    from ..io import read_learned, write_learned
    from ..plots import figure_cycles, figure_simulation, save_figure
    from ..tasks.cycles import run_cycles
    if args.learned and args.controller != "ilc":
        raise _UsageError("--learned goes with --controller ilc")
    if args.formulation != "two-chamber":
        given = [o for o, on in (("--cycles", args.cycles is not None and args.cycles > 1),
                                 ("--sensor-noise", getattr(args, "sensor_noise", False)),
                                 ("--soil-variation", getattr(args, "soil_variation", None)),
                                 ("--learned", args.learned), ("--controller ilc", args.controller == "ilc")) if on]
        raise _UsageError(f"{', '.join(given) or '--cycles'} run{'s' if len(given) < 2 else ''} the two-chamber "
                          f"model, not --formulation {args.formulation}")
    if args.controller == "ilc" and args.cycles == 1 and not (args.learned and Path(args.learned).exists()):
        raise _UsageError("--controller ilc learns from one cycle to the next: give --cycles 2 or more (or a "
                          "--learned file to apply in one cycle)")
    from ..outputset import OutputSet
    target = OutputSet.current.target if OutputSet.current is not None else None
    if (args.learned and target is not None and Path(args.learned).name == "learned_start.json"
            and Path(args.learned).absolute().parent.resolve() == target.resolve()):
        # the set's own name for the state a run started from: never the state it ends with
        raise _UsageError(f"--learned {args.learned}: the output set of --out {target} keeps the learned state a "
                          "run starts from as learned_start.json: give the learned file another name (or put it "
                          "outside the folder)")
    if args.learned and OutputSet.current is not None:
        OutputSet.current.check_external(args.learned, "--learned")
    learned, meta = None, {}
    if args.learned and Path(args.learned).exists():
        learned = read_learned(args.learned, task=task.name, meta=meta)
    digest = meta.get("plan_sha256")
    if learned is not None and digest is None:
        # the file's only tie to the path it was learned on: without it another path of the
        # same task and length would take its currents
        raise _UsageError(f"--learned {args.learned} holds no plan_sha256 (the fingerprint of the plan it was learned "
                          "on, which digtwin writes with it): it cannot be matched to this plan; give the file as "
                          "digtwin wrote it, or a new name to learn afresh")
    notes = _learned_notes(args, meta, rig) if learned is not None else []
    bar, update = _progress_bar("dig cycles")
    try:
        res = run_cycles(rig, task, controller=args.controller, cycles=args.cycles, planner=args.planner, soil=soil,
                         soil_variation=_soil_variation(args, None), sensor_noise=_sensor_noise(args), learned=learned,
                         learned_plan=digest if isinstance(digest, str) else None, progress=update,
                         learned_limits=_learned_limits(args, meta, task, rig) if learned is not None else None)
    except ParameterError as exc:
        if learned is not None and str(exc).startswith("the learned feedforward"):
            raise ParameterError(f"--learned {args.learned}: {exc}") from None     # the file it is about
        raise
    finally:
        bar.close()
    res.warnings[:0] = notes
    out = Path(args.out)
    files = _export_run(res, out)
    start = None
    if learned is not None:
        # the learned state the run started from, in the set (the run replaces the file):
        # --learned a copy of it to run the same cycles again
        import hashlib
        import shutil
        shutil.copyfile(args.learned, out / "learned_start.json")
        files.append(out / "learned_start.json")
        start = {"file": "learned_start.json", "from": str(args.learned),
                 "sha256": hashlib.sha256((out / "learned_start.json").read_bytes()).hexdigest()}
    files += save_figure(figure_cycles(res.cycles, title=f"{args.controller} controller, {args.cycles} cycles"),
                         out / "cycles")
    files += save_figure(figure_simulation(res.simulation), out / "pistons")
    summary = {"task": task.name, "planner": args.planner, "controller": {"name": args.controller},
               "cycles": args.cycles, "learned_start": start, "per_cycle": res.cycles, "warnings": res.warnings,
               "ilc_design": None if res.design is None else res.design.as_dict(),
               "cycle_time_s": res.cycles[-1]["cycle_time_s"],
               "tracking": {a: res.cycles[-1][a] for a in ("horizontal", "tilt")}}
    # the last cycle's physics, as one cycle's summary has them (each cycle's warnings are
    # in per_cycle and, grouped, in warnings)
    phys = res.simulation.physics()
    summary.update({k: phys[k] for k in ("cavitation_s", "above_supply_s", "valve_saturated_fraction")})
    if args.learned and res.learned is None:
        last = max((k for k, c in enumerate(res.cycles) if c.get("replanned")), default=None)
        if last is not None:
            why = (f"cycle {last + 1} was re-planned (its valve saturated), and the cycles after it left nothing "
                   f"to keep on the new plan: give more cycles (--cycles {args.cycles + 1} or more)")
        else:
            why = "learning needs a cycle whose error it can act on: give --cycles 2 or more"
        res.warnings.append(f"nothing was learned to write to {args.learned} ({why})")
    if args.learned and res.learned is not None:
        files.append(write_learned(_staged(args, args.learned, "--learned"), res.learned, {"rig": rig.name,
                                                               # the resolved rig it was learned on
                                                               "rig_values": rig.values(), "task": task.name,
                                                               "cycles": meta.get("cycles", 0) + args.cycles,
                                                               "plan_sha256": res.plan_digest,
                                                               # the re-planned limits the correction fits
                                                               **({"replanned_limits": res.learned_limits}
                                                                  if res.learned_limits else {})}))
    files.append(_write_summary(args, out / "summary.json", summary))
    lines = [f"dig cycles ({args.planner} planner, {args.controller} controller{', soil' if soil else ''}"
             f"{', sensor noise' if args.sensor_noise else ''}):"]
    for c in res.cycles:
        lines.append(f"  cycle {c['cycle']:3d}: {c['cycle_time_s']:.2f} s, max |error| horizontal "
                     f"{c['horizontal']['max_error_mm']:.3f} mm, tilt {c['tilt']['max_error_mm']:.3f} mm "
                     f"(rms {c['horizontal']['rms_error_mm']:.3f} / {c['tilt']['rms_error_mm']:.3f} mm)"
                     + (" re-planned" if c["replanned"] else ""))
    if _open_line(summary):
        lines.append("  last cycle's " + _open_line(summary).strip())
    for w in res.warnings:
        lines.append(f"  note: {w}")
    lines.append("wrote " + ", ".join(str(f) for f in files))
    summary["files"] = [str(f) for f in files]
    _emit(args, summary, "\n".join(lines))


def _learned_notes(args, meta: dict, rig) -> list:
    """What the run takes from a learned file that the command line does not show: the rig
    it was learned on, where it is another, and the re-planned limits it plans with."""
    from ..rig import load_rig
    notes = []
    old = meta.get("rig_values")
    if old is not None:
        try:
            learned_rig = load_rig(overrides=old)
        except (DigtwinError, TypeError, AttributeError):
            raise ParameterError(f"--learned {args.learned}: its rig_values are not a rig's values (edited?): give "
                                 "the file as digtwin wrote it, or a new name to learn afresh") from None
        k = rig.first_difference(learned_rig, rtol=1e-12)
        if k is not None:
            from ._common import _difference
            notes.append(f"{args.learned} was learned on another rig ({_difference(rig, learned_rig, k)}, and "
                         "perhaps more): its correction and re-planned limits are that rig's, a start for this one")
    if meta.get("replanned_limits"):
        notes.append(f"planned with the limits {args.learned} was re-planned with (its replanned_limits), not the "
                     "task's own")
    return notes


def _learned_limits(args, meta: dict, task, rig):
    """The re-planned limits a learned file was learned on (None: the task as given),
    checked as the task's own are."""
    lim = meta.get("replanned_limits")
    if lim is None:
        return None
    from ..tasks.cycles import _with_limits
    try:
        _with_limits(task, lim, rig, "replanned_limits")
    except ParameterError as exc:
        raise ParameterError(f"--learned {args.learned}: {exc}") from None
    return lim


def _open_line(s: dict) -> str:
    """How much of the run each valve was fully open, when either was at all (a warning
    follows from 10 %)."""
    sat = s.get("valve_saturated_fraction", {})
    if not any(v > 0 for v in sat.values()):
        return ""
    return "  valve fully open: " + ", ".join(f"{a} {100 * v:.1f} % of the run" for a, v in sat.items()) + "\n"


def _cmd_dig(args):
    from ..io import write_text
    from ..plots import figure_dig_path, figure_plan_profiles, figure_simulation, figure_soil, save_figure
    from ..report import dig_report_html
    from ..tasks import run_dig
    rig = _rig(args)
    task = _task(args, rig)
    soil = _soil(args, task)
    if args.cycles != 1 or args.controller == "ilc" or args.learned or args.sensor_noise:
        return _dig_cycles(args, rig, task, soil)
    if args.soil_variation is not None:
        _soil_variation(args)                 # refused: one cycle has nothing to vary
    traj = _check_dig_output(rig, task, args.planner)
    bar, update = _progress_bar("dig")
    try:
        res = run_dig(rig, task, planner=args.planner, controller=args.controller,
                      formulation=args.formulation, soil=soil, progress=update, trajectory=traj)
    finally:
        bar.close()
    out = Path(args.out)
    files = _export_run(res, out)
    figs = [(save_figure(figure_dig_path(rig, res.trajectory, res.simulation,
                                         ground=None if soil is None else soil.ground), out / "path")[0],
             "End-effector path over the workspace: generated (dashed) and executed (seed figures 6.1/6.3)."),
            (save_figure(figure_simulation(res.simulation), out / "pistons")[0],
             "Piston positions against their references, tracking errors, chamber pressures and "
             "hydraulic forces (seed figures 6.2/6.4)."),
            (save_figure(figure_plan_profiles(res.trajectory), out / "profiles")[0],
             "Planned piston position, velocity, acceleration and jerk with their limits (seed 5.5/5.6).")]
    if soil is not None:
        figs.append((save_figure(figure_soil(res.simulation), out / "soil")[0],
                     "Soil force on the bucket and the load in it."))
    files += [f for f, _ in figs]
    files.append(write_text(out / "report.html", dig_report_html({**res.summary, "provenance": _provenance(args)}, figs)))
    files.append(_write_summary(args, out / "summary.json", res.summary))
    s = res.summary
    tr = s["tracking"]
    text = (f"dig cycle ({s['planner']} planner, {s['controller']['name']} controller, {s['formulation']} model"
            f"{', soil' if soil is not None else ''}): {s['cycle_time_s']:.2f} s\n"
            f"  max |error|: horizontal {tr['horizontal']['max_error_mm']:.2f} mm "
            f"({tr['horizontal']['max_error_pct_stroke']:.2f} % of stroke), tilt {tr['tilt']['max_error_mm']:.2f} mm "
            f"({tr['tilt']['max_error_pct_stroke']:.2f} %); seed (P control): model 36 mm / 10 mm, rig 18 mm / 14 mm\n"
            f"  end-effector: {s['max_end_effector_tracking_error_mm']:.2f} mm max; energy from the supply "
            f"{s['energy_supply_J']:.0f} J; bucket fill {s['bucket_fill_kg']:.2f} kg\n"
            + _open_line(s) + f"  report: {out / 'report.html'}")
    for w in s.get("warnings", []):
        text += f"\n  warning: {w}"
    s = dict(s, files=[str(f) for f in files])
    _emit(args, s, text)
