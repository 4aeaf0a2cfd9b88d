"""The command line: sweep (a grid or a Latin hypercube of design points, resumable,
serial or on Dask)."""

from __future__ import annotations

from pathlib import Path

from .. import units
from ._common import _UsageError, _command_line, _emit, _rig, _whole, _write_summary

_FIXED_NOTE = "(a KEY=VALUE without a range is a fixed override of the rig)"
#: the most points one sweep takes (its point list, rows and resume key are held in memory)
from ..tasks.sweep import MAX_POINTS as _MAX_POINTS   # one limit, the API's


def _axis_values(name: str, text: str):
    """START:STOP:N (units as --set; a bare number in the unit 'rig show' lists)."""
    from ..tasks.sweep import sweep_parameter
    p = sweep_parameter(name)
    parts = text.split(":")
    if len(parts) != 3:
        raise _UsageError(f"--set {name}={text!r} must be START:STOP:N, e.g. {name}=10:30:5")
    lo, hi = (_value(p, v, f"--set {name}") for v in parts[:2])
    n = _whole(parts[2])
    if n is None:
        raise _UsageError(f"--set {name}={text!r}: N = {parts[2]!r} must be a whole number >= 1")
    if n < 1:
        raise _UsageError(f"--set {name}={text!r}: N = {n} must be >= 1")
    if n == 1 and lo != hi:
        raise _UsageError(f"--set {name}={text!r}: N = 1 point cannot reach from START to STOP: give N >= 2, or "
                          f"one value as --set {name}=VALUE")
    if n > 1 and lo == hi:
        raise _UsageError(f"--set {name}={text!r}: START equals STOP, so the N = {n} points would be one "
                          f"point {n} times: give STOP != START, or one value as --set {name}=VALUE")
    if n > _MAX_POINTS:
        raise _UsageError(f"--set {name}={text!r}: N = {n} points is more than a sweep takes ({_MAX_POINTS:,}): "
                          "split it into sweeps, or sample the space with --lhs")
    import numpy as np
    return list(np.linspace(lo, hi, n)) if n > 1 else [lo]


def _value(p, text: str, where: str) -> float:
    import math
    try:
        v, unit = units.parse_quantity(text)
    except ValueError as exc:
        raise _UsageError(f"{where}: {text.strip()!r} is not a number with an optional unit: {exc}") from None
    unit = unit or p.edge
    if not units.compatible(unit, p.si):
        raise _UsageError(f"{where}: unit {unit!r} does not convert to {p.si}")
    v = float(units.to_si(v, unit))
    if not math.isfinite(v):
        raise _UsageError(f"{where}: {text.strip()!r} is beyond any float in {p.si}")
    return v


def _spec(args):
    """(points, swept names, fixed overrides) from --set, --lhs and --range."""
    from ..tasks.sweep import grid_points, lhs_points, sweep_parameter
    axes, fixed, fixed_keys = {}, [], set()
    for pair in args.set or ():
        if "=" not in pair:
            raise _UsageError(f"--set {pair!r} must be KEY=START:STOP:N or KEY=VALUE {_FIXED_NOTE}")
        key, val = (s.strip() for s in pair.split("=", 1))
        if key in axes or key in fixed_keys:
            raise _UsageError(f"--set {key} is given twice: a key is swept (KEY=START:STOP:N) or fixed "
                              "(KEY=VALUE), once")
        if ":" in val:
            axes[key] = _axis_values(key, val)
        else:
            fixed.append(pair)
            fixed_keys.add(key)
    ranges = {}
    for pair in args.range or ():
        if "=" not in pair or pair.split("=", 1)[1].count(":") != 1:
            raise _UsageError(f"--range {pair!r} must be KEY=LO:HI")
        key, val = (s.strip() for s in pair.split("=", 1))
        if key in ranges:
            raise _UsageError(f"--range {key} is given twice")
        if key in fixed_keys:
            raise _UsageError(f"--range {key} and --set {key}=VALUE: a key is sampled or fixed, not both")
        p = sweep_parameter(key)
        lo, hi = (_value(p, v, f"--range {key}") for v in val.split(":"))
        if not lo < hi:
            raise _UsageError(f"--range {key}={val!r}: LO = {lo:g} {p.si} must be below HI = {hi:g} {p.si}")
        ranges[key] = (lo, hi)
    if args.lhs is not None and not 1 <= args.lhs <= _MAX_POINTS:
        raise _UsageError(f"--lhs = {args.lhs} must be a number of points in [1, {_MAX_POINTS:,}]")
    size = 1
    for v in axes.values():
        size *= len(v)
    if axes and size > _MAX_POINTS:
        raise _UsageError(f"the grid has {size:,} points ({' x '.join(str(len(v)) for v in axes.values())}), more "
                          f"than a sweep takes ({_MAX_POINTS:,}): fewer points per --set, or --lhs")
    if args.lhs is not None:
        if not ranges:
            raise _UsageError("--lhs N samples over the --range KEY=LO:HI options: give at least one")
        if axes:
            raise _UsageError("give either a grid (--set KEY=START:STOP:N) or --lhs N with --range, not both")
        points = lhs_points(ranges, args.lhs, seed=0 if args.seed is None else args.seed)
        names = list(ranges)
    else:
        if ranges:
            raise _UsageError("--range goes with --lhs N")
        if args.seed is not None:
            raise _UsageError(f"--seed {args.seed} seeds the Latin hypercube (--lhs N); a grid has no randomness")
        if not axes:
            raise _UsageError("nothing to sweep: give --set KEY=START:STOP:N (a grid) or --lhs N --range KEY=LO:HI")
        points = grid_points(axes)
        names = list(axes)
    return points, names, fixed


def _cmd_sweep(args):
    from importlib import resources
    from ..io import read_rows_parquet, write_rows_parquet, write_text
    from ..outputset import OutputSet, check_output_folder
    from ..plots import figure_sweep, save_figure
    from ..report import sweep_report_html
    from ..tasks.sweep import METRICS, run_sweep, sweep_key, sweep_parameter
    from ._common import _progress_bar
    from . import _now
    started = _now()
    if args.workers is not None and args.scheduler:
        raise _UsageError(f"--workers {args.workers} starts a local cluster of that many processes and --scheduler "
                          f"{args.scheduler} uses an existing one, whose workers are its own: give one of the two")
    if args.workers and not args.scheduler:
        from ..tasks.sweep import local_cores, max_local_workers
        most, why = max_local_workers()
        if args.workers > most:
            raise _UsageError(f"--workers {args.workers}: this machine runs at most {most} local workers ({why}); "
                              f"give --workers {min(most, local_cores())} (one a core) or --scheduler of a larger cluster")
    points, names, fixed = _spec(args)
    args.set = fixed
    rig = _rig(args)
    task_file = args.task or str(resources.files("digtwin").joinpath("data/dig_task.toml"))
    from ..rig import _read_toml
    tree = _read_toml(task_file, "task file")
    from ..errors import DigtwinError
    from ..rig import _in_file
    from ..trajectory.task import task_from_dict
    try:
        task = task_from_dict(rig, tree, Path(task_file).stem)
    except DigtwinError as exc:               # named as load_task names its file
        raise _in_file(exc, "task file", task_file) from None
    args._task_obj, args._task_file = task, args.task or "(the shipped dig task)"
    args._task_tree = tree
    if names and all(n.startswith("limits.") for n in names):
        # the task's limits on this one rig: a value the task itself refuses is refused
        # here, before anything runs (with swept rig parameters the range moves per point)
        from ..tasks.sweep import _point_task_tree
        for n in names:
            vals = [p[n] for p in points]
            for v in sorted({min(vals), max(vals)}):
                try:
                    task_from_dict(rig, _point_task_tree(tree, {n: v}), "sweep")
                except DigtwinError as exc:
                    raise _UsageError(f"sweep axis {n}: {exc}") from None
    key = sweep_key(rig, tree, points, args.planner, args.controller)
    out = check_output_folder(args.out)
    path = out / "sweep.parquet"
    # the rows of a sweep under way live beside the folder (the folder keeps its complete
    # set until the new one is whole); the next run of the same sweep resumes from them
    partial = out.parent / f".{out.name}.sweep-rows.parquet"
    columns = ["point", *names, *METRICS, "status", "reason", "warning", "digest"]
    unit_of = {n: sweep_parameter(n).si for n in names}
    unit_of.update({m: "1" if m.endswith("_fraction") else m.rsplit("_", 1)[1] for m in METRICS})
    rows = {}
    redo = 0
    for src in (path, partial):
        if src.exists():
            try:
                old, meta = read_rows_parquet(src)
            except DigtwinError:
                what = ("the rows of an earlier sweep, kept to resume it" if src == partial
                        else "the earlier sweep's results")
                raise _UsageError(f"--out {str(out)!r}: {src} ({what}) is not a Parquet file digtwin can read "
                                  "(damaged or cut short?): delete it to start the sweep afresh") from None
            if meta.get("key") != key:
                raise _UsageError(f"--out {str(out)!r} holds another sweep (different points, rig, task or "
                                  f"controller): give another folder, or delete {src} to start again")
            kept, bad = _reusable(old, points, names, src, columns, key)
            rows.update(kept)
            redo += bad
    meta = {"key": key, "parameters": names, "points": len(points), "planner": args.planner,
            "controller": args.controller, "rig": rig.name, "task": args._task_file}
    state = {"pending": 0, "last": 0.0}

    def flush():
        out.parent.mkdir(parents=True, exist_ok=True)
        write_rows_parquet(partial, [rows[i] for i in sorted(rows)], columns, meta, unit_of)
        state["pending"] = 0

    def on_rows(new):
        import time
        for r in new:
            r["digest"] = _digest(r, columns, key)
            rows[int(r["point"])] = r
        state["pending"] += len(new)
        if time.perf_counter() - state["last"] > 2.0:
            flush()
            state["last"] = time.perf_counter()

    client = cluster = None
    bar, update = _progress_bar("sweep")
    try:
        if args.workers or args.scheduler:
            client, cluster = _dask_client(args)
        res = run_sweep(rig, tree, points, planner=args.planner, controller=args.controller, done=set(rows),
                        chunk=args.chunk, client=client, on_rows=on_rows,
                        progress=lambda d, t: update(d / t if t else 1.0))
    finally:
        bar.close()
        if state["pending"]:
            flush()
        where = partial if partial.exists() else path       # nothing new computed: the folder's own rows
        args._interrupt_note = (f": {out} left as it was; {len(rows)} of {len(points)} rows, each complete, are kept "
                                f"in {where}: run the same command again to resume" if where.exists() else
                                f": {out} left as it was; no row was complete")
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    all_rows = [rows[i] for i in sorted(rows)]
    failed = sum(r["status"] != "ok" for r in all_rows)
    names_out = ["sweep.parquet", "sweep.png", "sweep.svg", "report.html", "sweep.json", "rig.toml", "task.toml",
                 "run.json"]
    summary = {**meta, "rows": len(all_rows), "computed": len(res["rows"]), "skipped": res["skipped"],
               "failed": failed, "files": [str(out / n) for n in names_out]}
    from . import _now, _write_provenance
    with OutputSet(out, command=_command_line(args), keep=True) as oset:   # the folder's new set, whole
        d = oset.dir
        files = [write_rows_parquet(d / "sweep.parquet", all_rows, columns, meta, unit_of)]
        files += save_figure(figure_sweep(all_rows, names, title="sweep"), d / "sweep")
        files.append(write_text(d / "report.html", sweep_report_html(summary, all_rows, names,
                                                                     [(d / "sweep.png", "the sweep")])))
        files.append(_write_summary(args, d / "sweep.json", summary))
        _write_provenance(args, d, started)                  # rig.toml, task.toml, run.json
        files += [d / "rig.toml", d / "task.toml", d / "run.json"]
    partial.unlink(missing_ok=True)
    files = [oset.shown(f) for f in files]
    summary["files"] = [str(f) for f in files]
    ok = [r for r in all_rows if r["status"] == "ok"]
    best = min(ok, key=lambda r: max(r["max_error_p_m"], r["max_error_m_m"]), default=None)
    text = (f"sweep of {', '.join(names)}: {len(points)} points, {len(res['rows'])} computed, {res['skipped']} "
            f"skipped (computed by an earlier run), {failed} failed")
    warned = [r for r in all_rows if r["status"] == "ok" and r.get("warning")]
    if warned:
        text += (f"\n  warning: {len(warned)} ok row(s) carry a physics warning (e.g. point {int(warned[0]['point'])}: "
                 f"{warned[0]['warning']}): see the 'warning' column")
    if redo:
        text += (f"\n  {redo} row(s) of the earlier run did not match this sweep's points, held a value that is "
                 "not finite or did not match their digest (edited by hand?): computed again")
    if best is not None:
        shown = {n: (units.from_si(best[n], sweep_parameter(n).edge), sweep_parameter(n).edge) for n in names}
        text += ("\n  most accurate: " + ", ".join(f"{n} = {v:.4g} {u}" for n, (v, u) in shown.items())
                 + f" -> max |error| {max(best['max_error_p_m'], best['max_error_m_m']) * 1e3:.3f} mm, "
                   f"cycle {best['cycle_time_s']:.2f} s")
    text += "\nwrote " + ", ".join(str(f) for f in files)
    _emit(args, summary, text)


def _digest(row: dict, columns: list, key: str) -> str:
    """SHA-256 of a row's values (as its Parquet file holds them) and the sweep's key: a
    resumed sweep keeps only rows whose digest matches, so no edited row is passed on."""
    import hashlib
    import json
    import math
    vals = []
    for c in columns:
        if c == "digest":
            continue
        v = row.get(c)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and c != "point":
            v = float(v) if math.isfinite(float(v)) else None
        vals.append(v)
    return hashlib.sha256(json.dumps([key, vals]).encode()).hexdigest()


def _reusable(old: list, points: list, names: list, src, columns: list, key: str) -> tuple[dict, int]:
    """The earlier rows this sweep may keep: ``({point: row}, how many were dropped)``.
    A row is kept when its point number is one of this sweep's, its parameters are that
    point's values, an "ok" row's results are finite and its digest matches its values
    (no row edited by hand); the others are computed again, and so is a row that failed
    on the memory budget (DIGTWIN_MEMORY_BUDGET: the machine's, not the point's)."""
    import math

    from ..tasks.sweep import METRICS
    kept, bad = {}, 0
    for r in old:
        if "point" not in r or not isinstance(r.get("point"), (int, float)):
            raise _UsageError(f"{src} has no 'point' column of row numbers: not a digtwin sweep's rows (edited?); "
                              "delete it to start again")
        i = int(r["point"])
        ok = 0 <= i < len(points) and all(
            isinstance(r.get(n), (int, float)) and r[n] == points[i][n] for n in names)
        if ok and r.get("status") == "ok":
            ok = all(isinstance(r.get(m), (int, float)) and math.isfinite(r[m]) for m in METRICS)
        if ok:
            ok = r.get("digest") == _digest(r, columns, key)
        if ok and r.get("status") != "ok" and "DIGTWIN_MEMORY_BUDGET" in str(r.get("reason", "")):
            continue            # failed on this machine's budget, not on the point: computed again
        if ok:
            kept[i] = r
        else:
            bad += 1
    return kept, bad


def _dask_client(args):
    """A Client on a LocalCluster of --workers processes, or on --scheduler."""
    try:
        from distributed import Client
    except ImportError:
        raise _UsageError("--workers and --scheduler need dask.distributed: pip install 'digtwin[dask]'") from None
    import logging
    # Dask's own log lines (a task cancelled by Ctrl-C, a heartbeat to a scheduler that is
    # shutting down) are not answers: the sweep reports every row's fate itself
    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    if args.scheduler:
        try:
            client = Client(args.scheduler, timeout=10)
        except (OSError, ValueError, TypeError) as exc:
            raise _UsageError(f"--scheduler {args.scheduler!r}: cannot connect ({exc})") from None
        return client, None
    from ..tasks.sweep import local_cluster
    cluster = local_cluster(args.workers, silence_logs=logging.CRITICAL)
    return Client(cluster), cluster
