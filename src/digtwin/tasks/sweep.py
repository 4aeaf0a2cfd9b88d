"""Design sweeps: the dig task planned and run at every point of a grid or a Latin
hypercube over rig parameters (``tilt.valve.nominal_flow``, ``supply.pressure``,
``masses.load_mass``, ``controller.kp_tilt``, ...) and task limits
(``limits.horizontal.velocity``, ...), each point with its controller designed on its
own rig and its task re-planned where the point changes the limits (a bigger valve is a
faster plan). Every point is a row: its parameters, the cycle time, the max and RMS
tracking errors, the energy drawn from the supply, the peak and minimum chamber
pressures, a status and the reason of a failure; never a NaN row.

Points run in chunks (:func:`run_chunk`): the points of a chunk that share a plan go
through :func:`digtwin.simulate.simulate_batch` in one compiled call. Chunks run here
one after the other, or on a Dask cluster (:func:`run_sweep` with a
``distributed.Client``), each worker running whole chunks; a chunk whose worker dies is
run again by the scheduler, and rows are keyed by their point number, so nothing is
lost or counted twice.
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass

import numpy as np

from ..errors import DigtwinError, ParameterError, ParameterTypeError

__all__ = ["SweepParameter", "sweep_parameter", "grid_points", "lhs_points", "run_chunk", "run_sweep",
           "METRICS", "sweep_key"]

#: the summary of each point (SI; the share of the cycle each valve was fully open as a
#: fraction), in row order after its parameters
METRICS = ("cycle_time_s", "max_error_p_m", "max_error_m_m", "rms_error_p_m", "rms_error_m_m",
           "energy_J", "peak_pressure_Pa", "min_pressure_Pa", "saturated_h_fraction", "saturated_t_fraction")

_LIMIT_UNITS = {"min": "m", "max": "m", "velocity": "m/s", "acceleration": "m/s^2", "jerk": "m/s^3"}


@dataclass(frozen=True)
class SweepParameter:
    """A swept quantity: a rig parameter (``kind`` "rig") or a task limit ("limit"),
    its SI unit and the unit it is given in at the edges."""

    name: str
    kind: str
    si: str
    edge: str

    def check(self, value: float, where: str = "") -> None:
        """ParameterError unless `value` (SI) may be taken by this quantity: a rig
        parameter within its allowed range, a velocity, acceleration or jerk limit above
        zero. A grid or a range reaching beyond is refused before anything runs, not
        turned into failed rows."""
        from ..rig import _spec
        at = f"{where}: " if where else ""
        if self.kind == "rig":
            try:
                _spec(self.name).check(float(value))
            except ParameterError as exc:
                raise ParameterError(f"{at}{exc}") from None
            if self.name == "controller.sample_time":
                check_sampled(float(value), at)
        elif not np.isfinite(value) or (self.name.rsplit(".", 1)[1] not in ("min", "max") and value <= 0):
            raise ParameterError(f"{at}task limit {self.name} = {value:g} {self.si} must be finite"
                                 + ("" if self.name.endswith(("min", "max")) else " and above zero"))


def check_sampled(Ts: float, at: str = "") -> None:
    """ParameterError unless `Ts` [s] is a sampled controller's period the batch kernel
    (sweep, robustness) steps: at least 10 us (0, continuous, runs in simulate and dig)."""
    from ..rig import _MIN_SAMPLE_TIME
    if Ts == 0.0:
        raise ParameterError(f"{at}controller.sample_time = 0 (continuous): sweeps and robustness run a sampled "
                             "controller, all rigs at once; give a period, e.g. 1 ms (dig and simulate run it "
                             "continuous)")
    if Ts < _MIN_SAMPLE_TIME * (1 - 1e-9):
        raise ParameterError(f"{at}controller.sample_time = {Ts * 1e3:g} ms must be at least "
                             f"{_MIN_SAMPLE_TIME * 1e3:g} ms (a {1 / _MIN_SAMPLE_TIME / 1e3:g} kHz controller); "
                             "a bare number is read in ms")


def sweep_parameter(name: str) -> SweepParameter:
    """The swept quantity `name`, or ParameterError naming the nearest known one."""
    from ..rig import _spec
    if not isinstance(name, str):
        raise ParameterError(f"sweep parameter {name!r} must be a dotted name")
    parts = name.split(".")
    if parts[0] == "limits":
        if len(parts) != 3 or parts[1] not in ("horizontal", "tilt") or parts[2] not in _LIMIT_UNITS:
            raise ParameterError(f"sweep parameter {name!r}: a task limit is limits.(horizontal|tilt)."
                                 f"({'|'.join(_LIMIT_UNITS)})")
        u = _LIMIT_UNITS[parts[2]]
        return SweepParameter(name, "limit", u, u)
    spec = _spec(name)
    if spec.choices is not None:
        raise ParameterError(f"sweep parameter {name!r} is a choice ({spec.allowed()}), not a number to sweep")
    return SweepParameter(name, "rig", spec.si, spec.edge)


def grid_points(axes: dict) -> list[dict]:
    """Every combination of `axes` ``{name: values}`` (SI numbers, or strings with a
    unit), the first name varying slowest."""
    from collections.abc import Mapping
    from .._args import real_array
    if not isinstance(axes, Mapping):
        raise ParameterTypeError(f"axes = {axes!r:.60} must be a mapping {{parameter: values}}")
    names = list(axes)
    values = {}
    for n in names:
        p = sweep_parameter(n)
        if isinstance(axes[n], str):
            raise ParameterError(f"sweep axis {n} = {axes[n]!r:.60} must be a list of values (the CLI's START:STOP:N "
                                 "is the CLI's)")
        values[n] = real_array(axes[n], f"sweep axis {n}", p.si).ravel()
        if values[n].size == 0:
            raise ParameterError(f"sweep axis {n} has no values")
        for v in values[n]:
            p.check(v, f"sweep axis {n}")
    size = int(np.prod([values[n].size for n in names])) if names else 0
    if size > MAX_POINTS:
        raise ParameterError(f"the grid has {size:,} points ({' x '.join(str(values[n].size) for n in names)}), more "
                             f"than a sweep takes ({MAX_POINTS:,}): fewer values per axis, or lhs_points")
    mesh = np.meshgrid(*[values[n] for n in names], indexing="ij")
    flat = [m.ravel() for m in mesh]
    return [{n: float(f[i]) for n, f in zip(names, flat)} for i in range(flat[0].size if flat else 0)]


#: the most points a sweep may have (the CLI's --lhs and grid limit): each is a row, a plan
#: and a run
MAX_POINTS = 10 ** 6


def lhs_points(ranges: dict, n: int, seed: int = 0) -> list[dict]:
    """`n` points of a Latin hypercube (scipy.stats.qmc, seeded) over `ranges`
    ``{name: (lo, hi)}`` (SI): each parameter's range cut into n strata, one point in each."""
    from collections.abc import Mapping
    from scipy.stats import qmc
    from .._args import real, whole
    if not isinstance(ranges, Mapping) or not ranges:
        raise ParameterError(f"ranges = {ranges!r:.60} must be a non-empty mapping {{parameter: (lo, hi)}}")
    names = list(ranges)
    for name in names:
        r = ranges[name]
        if isinstance(r, str) or not hasattr(r, "__len__") or len(r) != 2:
            raise ParameterError(f"sweep range {name} = {r!r:.60} must be a pair (lo, hi)")
    n = whole(n, "lhs n", 1, MAX_POINTS)     # the points are kept, each a row: the CLI's --lhs limit
    lo = np.array([real(ranges[k][0], f"sweep range {k} lo", sweep_parameter(k).si) for k in names], float)
    hi = np.array([real(ranges[k][1], f"sweep range {k} hi", sweep_parameter(k).si) for k in names], float)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
        raise ParameterError("every --range must be LO:HI with LO < HI, both finite")
    for k, a, b in zip(names, lo, hi):
        for v in (a, b):
            sweep_parameter(k).check(v, f"sweep range {k}")
    u = qmc.LatinHypercube(d=len(names), seed=seed).random(int(n))
    x = qmc.scale(u, lo, hi)
    return [{k: float(x[i, j]) for j, k in enumerate(names)} for i in range(int(n))]


def _check_names(planner, controller) -> None:
    """The planner and the controller of a sweep's points: names the runs take."""
    from ..control import make_controller
    from ..trajectory import PLANNERS
    make_controller(controller)
    if planner not in PLANNERS:
        raise ParameterError(f"planner = {planner!r:.40} must be one of {', '.join(map(repr, sorted(PLANNERS)))}")


def sweep_key(rig, task_tree: dict, points: list[dict], planner: str, controller: str) -> str:
    """A digest of what the rows depend on: resuming adds rows only to the same sweep."""
    _check_names(planner, controller)             # a name that runs nothing keys nothing
    h = hashlib.sha256()
    h.update(json.dumps({k: (v if isinstance(v, str) else repr(float(v))) for k, v in rig.values().items()},
                        sort_keys=True).encode())
    h.update(json.dumps(task_tree, sort_keys=True, default=str).encode())
    h.update(json.dumps(points, sort_keys=True).encode())
    h.update(f"{planner}/{controller}".encode())
    return h.hexdigest()[:16]


def _point_task_tree(task_tree: dict, point: dict) -> dict:
    tree = copy.deepcopy(task_tree)
    for name, v in point.items():
        if name.startswith("limits."):
            _, axis, key = name.split(".")
            tree.setdefault("limits", {}).setdefault(axis, {})[key] = {"value": float(v), "unit": _LIMIT_UNITS[key]}
    return tree


def run_chunk(rig, task_tree: dict, points: list, planner: str = "optimal", controller: str = "feedforward",
              threads: int | None = None) -> list:
    """Rows for `points` ``[(index, {name: SI value}), ...]``: each point's rig and task,
    its plan (shared between the points that plan alike), the closed loop through the
    batch kernel. A point that cannot be made (a rig out of range, a plan that breaks a
    limit, a run that fails) is a row with status "failed" and its reason. `threads`: the
    batch kernel's threads in this call (1 on a cluster worker, whose processes are the
    parallelism; numba's setting is per thread, so it is made here, where the chunk runs)."""
    if threads is not None:
        import numba
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    from ..control import make_controller
    from ..reference import as_reference
    from ..simulate import BATCH_COLUMNS, simulate_batch
    from ..trajectory import plan
    from ..trajectory.task import task_from_dict
    from ..trajectory.task import default_limits
    from collections.abc import Mapping
    if not isinstance(points, (list, tuple)) or not all(
            isinstance(p, (list, tuple)) and len(p) == 2 and isinstance(p[1], Mapping) for p in points):
        raise ParameterTypeError(f"points = {points!r:.60} must be a list of (index, {{parameter: SI value}}) pairs")
    rows, groups, plans, tasks = {}, {}, {}, {}
    ctl = make_controller(controller)
    tree_key = json.dumps(task_tree, sort_keys=True, default=str)     # once, not per point
    col = {c: i for i, c in enumerate(BATCH_COLUMNS)}
    for idx, point in points:
        row = {"point": int(idx), **{k: float(v) for k, v in point.items()}}
        try:
            over = {k: {"value": float(v), "unit": sweep_parameter(k).si} for k, v in point.items()
                    if not k.startswith("limits.")}
            prig = rig.with_overrides(over, source="sweep point") if over else rig
            # a task depends on the rig through its geometry, its cylinders (the
            # kinematics, the strokes) and its default limits: points alike there share it
            lim = default_limits(prig)
            tkey = (tuple(sorted((k, v) for k, v in point.items() if k.startswith("limits."))),
                    prig.geometry, prig.horizontal.cylinder, prig.tilt.cylinder,
                    lim.position.tobytes(), lim.velocity.tobytes(), lim.acceleration.tobytes(), lim.jerk.tobytes())
            if tkey not in tasks:
                tasks[tkey] = task_from_dict(prig, _point_task_tree(task_tree, point), "sweep")
            task = tasks[tkey]
            key = (task.limits.position.tobytes(), task.limits.velocity.tobytes(), task.limits.acceleration.tobytes(),
                   task.limits.jerk.tobytes(), task.pistons.tobytes(), planner, tree_key,
                   prig.geometry, prig.horizontal.cylinder, prig.tilt.cylinder)
            if key not in plans:
                plans[key] = _cached_plan(key, prig, task, planner, plan, as_reference)
            from .dig import setpoint_holding_check
            row["warning"] = "; ".join(setpoint_holding_check(prig, task))
            # one compiled call runs one controller period: points of other periods apart
            groups.setdefault((key, ctl.sample_time(prig)), []).append((idx, prig, row))
        except DigtwinError as exc:
            rows[idx] = {**row, **{m: None for m in METRICS}, "status": "failed", "reason": _one_line(exc),
                         "warning": ""}
    for (key, _), members in groups.items():
        traj, ref = plans[key]
        try:
            b = simulate_batch([m[1] for m in members], ref, ctl)
        except DigtwinError as exc:
            for idx, _, row in members:
                rows[idx] = {**row, **{m: None for m in METRICS}, "status": "failed", "reason": _one_line(exc)}
            continue
        for (idx, _, row), d, why, seen in zip(members, b["data"], b["reasons"], b["warnings"]):
            if seen:               # what the run showed the oil or the supply could not hold
                row["warning"] = "; ".join([w for w in (row["warning"],) if w] + seen)
            if why:
                rows[idx] = {**row, **{m: None for m in METRICS}, "status": "failed", "reason": why}
                continue
            rows[idx] = {**row, "cycle_time_s": float(traj.duration),
                         "max_error_p_m": float(d[col["max_error_p"]]), "max_error_m_m": float(d[col["max_error_m"]]),
                         "rms_error_p_m": float(d[col["rms_error_p"]]), "rms_error_m_m": float(d[col["rms_error_m"]]),
                         "energy_J": float(d[col["energy_supply"]]),
                         "peak_pressure_Pa": float(max(d[col[c]] for c in ("peak_p1_h", "peak_p2_h", "peak_p1_t", "peak_p2_t"))),
                         "min_pressure_Pa": float(min(d[col[c]] for c in ("min_p1_h", "min_p2_h", "min_p1_t", "min_p2_t"))),
                         "saturated_h_fraction": float(d[col["saturated_h"]]),
                         "saturated_t_fraction": float(d[col["saturated_t"]]),
                         "status": "ok", "reason": ""}
    return [rows[idx] for idx, _ in points]


#: plans made in this process, with their references sampled for the kernel, kept for the
#: next chunks (a worker runs many chunks of one sweep, most of them with the same plan):
#: the key holds all a plan depends on, the strokes its reference is checked against among it
_PLANS: dict = {}
_PLANS_KEPT = 32


def _cached_plan(key, rig, task, planner, plan, as_reference):
    """``(trajectory, reference)``: sampling the plan is a chunk's largest cost after the
    kernel (12 ms, a 14 s cycle at 1 kHz), so it is done once a plan, not once a chunk."""
    if key not in _PLANS:
        if len(_PLANS) >= _PLANS_KEPT:
            _PLANS.pop(next(iter(_PLANS)))
        traj = plan(rig, task, method=planner)
        _PLANS[key] = (traj, as_reference(rig, traj))
    return _PLANS[key]


def _one_line(exc) -> str:
    return " ".join(str(exc).split())


def _chunks(items: list, size: int) -> list:
    return [items[i:i + size] for i in range(0, len(items), size)]


#: Dask's housekeeping, made sparse for a cluster of few processes on few cores: a worker's
#: statistical profiler (a stack sample every 10 ms), the event loops' 20 ms health tick and
#: the 0.5 s system monitor took, idle, 0.28 s of CPU in 2.4 s on a 2-core machine (6 % of
#: it) between the client and 2 workers; 0.085 s so (measured with psutil, 2026-12-21)
LOCAL_CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False,
                        "distributed.admin.tick.interval": "200ms",
                        "distributed.admin.system-monitor.interval": "1s"}


#: the memory a local worker takes [bytes]: 216 MiB resident after planning and simulating
#: the dig cycle, its nanny beside it (measured with psutil, 2026-12-25); Dask gives each of
#: n workers 1/n of the machine's memory and ends one that passes 95 % of it
WORKER_MEMORY = 300 * 2**20
#: local workers per core at most: more one-thread processes than cores only take turns
WORKERS_PER_CORE = 4


def local_cores() -> int:
    """The cores this process may run on (its affinity; the machine's count elsewhere)."""
    import os
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def max_local_workers() -> tuple[int, str]:
    """The most workers a local cluster may start here, and why: :data:`WORKERS_PER_CORE`
    per core, and no more than the available memory holds at :data:`WORKER_MEMORY` each
    (200 workers on 2 cores and 23 GiB had each 115 MiB from Dask and were killed)."""
    cores = local_cores()
    by_cores = WORKERS_PER_CORE * cores
    try:
        import psutil
        avail = psutil.virtual_memory().available
    except ImportError:                        # distributed brings psutil; without it, cores only
        return by_cores, f"{WORKERS_PER_CORE} per core on {cores} cores"
    by_memory = max(1, int(avail // WORKER_MEMORY))
    why = (f"{WORKERS_PER_CORE} per core on {cores} cores" if by_cores <= by_memory else
           f"{avail / 2**30:.1f} GiB available at {WORKER_MEMORY / 2**20:.0f} MiB a worker")
    return min(by_cores, by_memory), why


def local_cluster(workers: int, **kwargs):
    """A ``distributed.LocalCluster`` of `workers` one-thread processes for a sweep, with
    :data:`LOCAL_CLUSTER_CONFIG` (given to its scheduler and, through their nannies, to
    its workers). `kwargs` go to LocalCluster. More workers than :func:`max_local_workers`
    are refused (they would take turns on the cores, or be killed for memory)."""
    import dask
    from distributed import LocalCluster
    most, why = max_local_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= most:
        raise ParameterError(f"workers = {workers!r}: a local cluster here runs 1 to {most} ({why}); for more, "
                             "a scheduler of a larger cluster")
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                            **kwargs)


def run_sweep(rig, task_tree: dict, points: list[dict], *, planner: str = "optimal",
              controller: str = "feedforward", done=(), chunk: int = 16, client=None, on_rows=None,
              progress=None) -> dict:
    """Run every point of `points` whose index is not in `done`, in chunks of `chunk`
    points; here (``client`` None) or on a Dask cluster (a ``distributed.Client``).
    `on_rows(rows)` gets each finished chunk's rows (to write them as they come);
    `progress(done, total)` the count. Returns ``{"rows": [...], "skipped": n}``."""
    _check_names(planner, controller)             # a bad name fails before anything runs
    if not isinstance(chunk, int) or chunk < 1:
        raise ParameterError(f"chunk = {chunk!r} must be a whole number >= 1")
    if any("controller.sample_time" not in p for p in points) or not points:
        check_sampled(rig.controller.sample_time, "the rig's ")      # the period of the points that keep it
    try:
        done = set(int(i) for i in done)
    except (TypeError, ValueError):
        raise ParameterTypeError(f"done = {done!r:.60} must be the indexes of the points already done "
                                 "(whole numbers)") from None
    for name, f in (("on_rows", on_rows), ("progress", progress)):
        if f is not None and not callable(f):
            raise ParameterTypeError(f"{name} = {f!r:.60} must be a function (or None)")
    todo = [(i, p) for i, p in enumerate(points) if i not in done]
    total, finished, out = len(todo), 0, []
    parts = _chunks(todo, chunk)
    if progress is not None:
        progress(0, total)
    if client is None:
        results = (run_chunk(rig, task_tree, part, planner, controller) for part in parts)
    else:
        from distributed import as_completed
        futures = [client.submit(run_chunk, rig, task_tree, part, planner, controller, 1, pure=False)
                   for part in parts]
        results = (fut.result() for fut in as_completed(futures))
    for rows in results:                  # each chunk's rows as it finishes
        out += rows
        finished += len(rows)
        if on_rows is not None:
            on_rows(rows)
        if progress is not None:
            progress(finished, total)
    out.sort(key=lambda r: r["point"])
    return {"rows": out, "skipped": len(points) - total}
