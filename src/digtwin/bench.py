"""Benchmarks. Speeds are reported as ratios against a baseline measured in the
same run (these machines are shared and noisy), and written as JSON.

* ``sim``: simulated seconds per wall second of a 40 s closed-loop dig-like run
  at the 1 kHz controller rate, compiled (after compilation) against the SciPy
  reference path; compile time from an empty cache and with the cache; memory.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc

__all__ = ["bench_sim", "bench_plan", "bench_identify", "bench_learn", "toppra_duration", "random_tasks", "ellipse_task",
           "BENCHMARKS"]

_FIRST_RUN = """
import time, sys
t0 = time.perf_counter()
import digtwin
from digtwin.reference import dig_like
from digtwin.simulate import simulate
rig = digtwin.load_rig()
ref = dig_like(rig)
t1 = time.perf_counter()
simulate(rig, ref)
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def _first_run(cache_dir: str) -> tuple[float, float]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", _FIRST_RUN], capture_output=True, text=True,
                         env=env, check=True).stdout.split()
    return float(out[0]), float(out[1])


def bench_sim(*, repeats: int = 7, scipy_seconds: float | None = None, progress=None) -> dict:
    """Benchmark the closed-loop simulator on the 40 s dig-like reference.

    Parameters
    ----------
    repeats : int
        timed compiled runs (the median and the best are reported).
    scipy_seconds : float, optional
        simulate only this long with the SciPy path (its speed is per simulated second,
        so the ratio holds); default the whole run.
    """
    import numpy as np

    import digtwin
    from .reference import dig_like
    from .simulate import simulate

    def step(msg):
        if progress is not None:
            progress(msg)

    rig = digtwin.load_rig()
    ref = dig_like(rig)
    T = ref.duration
    step("compile from an empty cache (subprocess)")
    with tempfile.TemporaryDirectory() as cache:
        import_s, cold_s = _first_run(cache)
        _, cached_s = _first_run(cache)
    simulate(rig, ref)                         # warm this process
    step("compiled runs")
    walls, kernels = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = simulate(rig, ref)
        walls.append(time.perf_counter() - t0)
        kernels.append(r.stats["wall_s"])
    tracemalloc.start()
    r = simulate(rig, ref)
    _ = r.series                              # all derived series, as an export would
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    step("SciPy reference path (Radau, rtol 1e-9, zero-order hold)")
    t_sc = T if scipy_seconds is None else min(T, float(scipy_seconds))
    t0 = time.perf_counter()
    rs = simulate(rig, ref, integrator="scipy", t_end=ref.t0 + t_sc)
    scipy_wall = time.perf_counter() - t0
    n = rs.t.size
    diff = max(float(np.max(np.abs(rs.xp - r.xp[:n]))), float(np.max(np.abs(rs.xm - r.xm[:n]))))
    med = statistics.median(walls)
    out = {
        "benchmark": "sim",
        "run": {"simulated_s": T, "controller_rate_Hz": 1.0 / rig.controller.sample_time,
                "integrator": r.settings["method"], "rtol": r.settings["rtol"],
                "rhs_evaluations": r.stats["nfev"], "steps": r.stats["nsteps"]},
        "compiled": {"wall_s_median": med, "wall_s_best": min(walls),
                     "kernel_s_median": statistics.median(kernels),
                     "realtime_factor_median": T / med, "realtime_factor_best": T / min(walls),
                     "kernel_realtime_factor_median": T / statistics.median(kernels)},
        "scipy": {"simulated_s": t_sc, "wall_s": scipy_wall, "realtime_factor": t_sc / scipy_wall},
        "ratio_compiled_over_scipy": (T / med) / (t_sc / scipy_wall),
        "max_piston_difference_m": diff,
        "compile": {"first_run_empty_cache_s": cold_s, "first_run_with_cache_s": cached_s,
                    "import_s": import_s},
        "memory": {"peak_traced_MB": peak / 1e6},
        "targets": {"realtime_factor_min": 2000, "memory_MB_max": 50},
    }
    return out


def toppra_duration(rig, task, grid: int = 100, blends: bool = False):
    """TOPP-RA's velocity + acceleration time-optimal duration on the task's path
    (the same joint-space path per section, rest to rest, and at rest at every corner
    of it: TOPP-RA needs a path with a continuous tangent), and its compute time.
    `blends`: on the path with the task's corners rounded, as the optimal planner's."""
    import logging

    import numpy as np
    try:
        import toppra
        import toppra.algorithm as algo
        import toppra.constraint as constraint
    except ImportError:
        from .errors import ParameterError
        raise ParameterError("the planner benchmark compares with TOPP-RA: install it with "
                             "pip install toppra==0.6.10 (requirements-dev.txt has it)") from None

    from .trajectory.path import section_path
    logging.getLogger("toppra").setLevel(logging.ERROR)
    pts = np.array([[sp.x, sp.y] for sp in task.setpoints])
    lim = task.limits
    vlim = np.column_stack([-lim.velocity, lim.velocity])
    alim = np.column_stack([-lim.acceleration, lim.acceleration])
    total = 0.0
    t0 = time.perf_counter()
    for a, b in task.sections:
        m = b - a
        path = section_path(rig, pts[a:b + 1], task.pistons[a:b + 1], [sp.path for sp in task.setpoints[a + 1:b + 1]],
                            [sp.blend if blends else 0.0 for sp in task.setpoints[a:b + 1]], first=a)
        stops = [0] + list(path.corners) + [m]
        for k0, k1 in zip(stops[:-1], stops[1:]):
            ss = np.linspace(k0, k1, 200 * (k1 - k0) + 1)
            p = toppra.SplineInterpolator(ss, path.poly(ss))
            inst = algo.TOPPRA([constraint.JointVelocityConstraint(vlim), constraint.JointAccelerationConstraint(alim)],
                               p, gridpoints=np.linspace(k0, k1, grid * (k1 - k0) + 1),
                               parametrizer="ParametrizeConstAccel")
            total += inst.compute_trajectory(0, 0).duration
    return total, time.perf_counter() - t0


def random_tasks(rig, count: int, seed: int = 0, jerk_scale: float = 1.0) -> list:
    """`count` smooth random tasks (3 to 9 setpoints within 10-90 % of both strokes,
    static or dynamic, at least 30 mm apart, spline paths) that the optimal planner can
    plan (a spline that overshoots the piston limits is drawn again), seeded."""
    import numpy as np

    from .errors import PlanningError
    from .kinematics import forward
    from .trajectory import plan
    from .trajectory.task import default_limits, task_from_setpoints
    rng = np.random.default_rng(seed)
    lim = default_limits(rig)
    lim = lim.replace(jerk=lim.jerk * jerk_scale)
    out = []
    while len(out) < count:
        n = int(rng.integers(3, 10))
        u = rng.uniform(0.1, 0.9, (n, 2))
        q = lim.position[:, 0] + u * (lim.position[:, 1] - lim.position[:, 0])
        pts = [tuple(float(c) for c in forward(rig, *qq)) for qq in q]
        if min(np.hypot(*np.subtract(pts[i], pts[i - 1])) for i in range(1, n)) <= 0.03:
            continue
        kinds = ["static"] + [str(k) for k in rng.choice(["static", "dynamic"], n - 2)] + ["static"]
        task = task_from_setpoints(rig, [(x, y, k) for (x, y), k in zip(pts, kinds)], lim)
        try:
            plan(rig, task, "optimal", check=False)
        except PlanningError:
            continue
        out.append(task)
    return out


#: grid intervals per path segment of the jerk-limited reference in the benchmark (at
#: 120 it is up to 0.13 % above its converged value, at 240 within about 0.03 %)
_REFERENCE_GRID = 240


def _bench_third_order(rig, count: int, progress) -> dict:
    """The optimal planner on smooth random tasks against the jerk-limited reference
    (CasADi + IPOPT, verified: :mod:`digtwin.trajectory.jerk_reference`) and, with a
    jerk limit that cannot bind, against TOPP-RA."""
    import numpy as np

    from .trajectory import plan
    from .trajectory.jerk_reference import jerk_limited_duration
    rows = []
    for i, task in enumerate(random_tasks(rig, count, seed=1)):
        progress(f"third-order optimality: random task {i + 1} of {count} against the jerk-limited reference")
        tr = plan(rig, task, "optimal")
        t0 = time.perf_counter()
        ref = jerk_limited_duration(rig, task, _REFERENCE_GRID)
        rows.append({"setpoints": len(task.setpoints), "optimal_s": tr.duration, "reference_s": ref["duration_s"],
                     "ratio": tr.duration / ref["duration_s"], "reference_compute_s": time.perf_counter() - t0,
                     "reference_scale": max(p["scale"] for p in ref["pieces"]),
                     "reference_status": sorted({p["status"] for p in ref["pieces"]})})
    nojerk = []
    for task in random_tasks(rig, count, seed=2, jerk_scale=1e4):
        tr = plan(rig, task, "optimal")
        d_tp, _ = toppra_duration(rig, task)
        nojerk.append({"setpoints": len(task.setpoints), "optimal_s": tr.duration, "toppra_s": d_tp,
                       "ratio": tr.duration / d_tp})
    r = np.array([x["ratio"] for x in rows])
    rn = np.array([x["ratio"] for x in nojerk])
    return {"tasks": rows, "median_over_reference": float(np.median(r)), "worst_over_reference": float(r.max()),
            "nojerk_tasks": nojerk, "nojerk_median_over_toppra": float(np.median(rn)),
            "nojerk_worst_over_toppra": float(rn.max()),
            "targets": {"median_over_reference_max": 1.005, "worst_over_reference_max": 1.02,
                        "nojerk_over_toppra_max": 1.01}}


def bench_plan(*, repeats: int = 7, random_count: int = 12, progress=None) -> dict:
    """Benchmark the planners on the default dig task: durations against the seed's
    method, TOPP-RA and the jerk-limited reference, and compute times as a ratio to
    TOPP-RA in the same run; on corner tasks; and on `random_count` smooth random tasks
    against the jerk-limited reference (and, without a binding jerk limit, TOPP-RA)."""
    from importlib import resources

    import digtwin
    from .io import load_task
    from .trajectory import plan
    rig = digtwin.load_rig()
    task = load_task(str(resources.files("digtwin").joinpath("data/dig_task.toml")), rig)
    nojerk = digtwin.task_from_setpoints(rig, task.setpoints, task.limits.replace(jerk=task.limits.jerk * 1e4))
    plan(rig, task, "optimal")                    # warm-up (compilation)
    toppra_duration(rig, task)
    times = {"thesis": [], "optimal": [], "toppra": []}
    for _ in range(repeats):
        for m in ("thesis", "optimal"):
            t0 = time.perf_counter()
            tr = plan(rig, task, m)
            times[m].append(time.perf_counter() - t0)
            if m == "thesis":
                th = tr
            else:
                op = tr
        t0 = time.perf_counter()
        d_tp, _ = toppra_duration(rig, task)
        times["toppra"].append(time.perf_counter() - t0)
    nj = plan(rig, nojerk, "optimal")
    med = {k: statistics.median(v) for k, v in times.items()}
    note = progress or (lambda m: None)
    note("the dig task against the jerk-limited reference")
    from .trajectory.jerk_reference import jerk_limited_duration
    t0 = time.perf_counter()
    ref = jerk_limited_duration(rig, task, _REFERENCE_GRID)
    ref_wall = time.perf_counter() - t0
    note("50 setpoints on an ellipse")
    ellipse = _bench_ellipse(rig, repeats)
    note("corner tasks")
    corners = _bench_corners(rig, zigzag_reference=random_count >= 8)
    third = _bench_third_order(rig, random_count, note)
    return {
        "benchmark": "plan",
        "thesis": {"duration_s": th.duration, "compute_s_median": med["thesis"], "active": th.active},
        "optimal": {"duration_s": op.duration, "compute_s_median": med["optimal"], "active": op.active,
                    "section_durations_s": op.summary()["section_durations_s"]},
        "optimal_without_jerk_limit": {"duration_s": nj.duration},
        "toppra": {"duration_s": d_tp, "compute_s_median": med["toppra"]},
        "jerk_reference": {"duration_s": ref["duration_s"], "compute_s": ref_wall,
                           "piece_durations_s": [p["duration_s"] for p in ref["pieces"]]},
        "optimal_over_jerk_reference": op.duration / ref["duration_s"],
        "third_order": third,
        "optimal_shorter_than_thesis": 1 - op.duration / th.duration,
        "optimal_longer_than_toppra": op.duration / d_tp - 1,
        "optimal_nojerk_longer_than_toppra": nj.duration / d_tp - 1,
        "compute_ratio_optimal_over_toppra": med["optimal"] / med["toppra"],
        "ellipse_50_setpoints": ellipse,
        "corners": corners,
        "targets": {"shorter_than_thesis_min": 0.40, "longer_than_toppra_max": 0.03, "compute_s_max": 0.05,
                    "compute_ratio_optimal_over_toppra_max": 0.5, "ellipse_compute_s_max": 0.05},
    }


def ellipse_task(rig, count: int = 50):
    """`count` setpoints on an ellipse (semi-axes 80 and 40 mm about (0.90, -0.10) m),
    dynamic but the first and last: one rest-to-rest piece of count - 1 spline segments."""
    import numpy as np
    from .trajectory.task import task_from_setpoints
    th = np.linspace(0.0, 2 * np.pi, count)
    return task_from_setpoints(rig, [(0.90 + 0.08 * np.cos(a), -0.10 + 0.04 * np.sin(a),
                                      "static" if i in (0, count - 1) else "dynamic") for i, a in enumerate(th)])


def _bench_ellipse(rig, repeats: int) -> dict:
    """Planning time and duration on :func:`ellipse_task`, against TOPP-RA in the same run."""
    from .trajectory import plan
    task = ellipse_task(rig)
    plan(rig, task, "optimal")
    times, tp_times = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        tr = plan(rig, task, "optimal")
        times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        d_tp, _ = toppra_duration(rig, task)
        tp_times.append(time.perf_counter() - t0)
    return {"duration_s": tr.duration, "compute_s_median": statistics.median(times), "toppra_duration_s": d_tp,
            "toppra_compute_s_median": statistics.median(tp_times),
            "compute_ratio_optimal_over_toppra": statistics.median(times) / statistics.median(tp_times)}


def _corner_tasks(rig):
    """Tasks of straight lines meeting at dynamic setpoints: a right-angle L and a
    zigzag of 49 lines, each with no blend and with 5 and 20 mm."""
    import numpy as np
    from .trajectory.task import task_from_setpoints
    out = {}
    for blend in (0.0, 0.005, 0.02):
        out[f"L, blend {blend * 1e3:g} mm"] = task_from_setpoints(
            rig, [(0.80, -0.02, "static"), (1.00, -0.02, "dynamic", "line", blend), (1.00, -0.22, "static", "line")])
        xs = np.linspace(0.78, 1.02, 50)
        ys = np.where(np.arange(50) % 2 == 0, -0.05, -0.12)
        sps = ([(xs[0], ys[0], "static")] + [(xs[i], ys[i], "dynamic", "line", blend) for i in range(1, 49)]
               + [(xs[49], ys[49], "static", "line")])
        out[f"zigzag of 49 lines, blend {blend * 1e3:g} mm"] = task_from_setpoints(rig, sps)
    return out


def _bench_corners(rig, zigzag_reference: bool = True) -> dict:
    """The optimal planner on corner tasks against TOPP-RA, which stops at every corner
    (and, for reference, TOPP-RA on the optimal planner's rounded path), and against
    the jerk-limited reference stopping at every corner (the zigzag's 49 pieces take a
    minute: `zigzag_reference`)."""
    from .trajectory import plan
    from .trajectory.jerk_reference import jerk_limited_duration
    res = {}
    stop_ref = {}
    for name, task in _corner_tasks(rig).items():
        shape = name.split(",")[0]
        if shape not in stop_ref and (shape == "L" or zigzag_reference):
            stop_ref[shape] = jerk_limited_duration(rig, task, _REFERENCE_GRID)["duration_s"]
        t0 = time.perf_counter()
        tr = plan(rig, task, "optimal")
        wall = time.perf_counter() - t0
        t0 = time.perf_counter()
        tp, _ = toppra_duration(rig, task)
        tp_wall = time.perf_counter() - t0
        tpb, _ = toppra_duration(rig, task, blends=True)
        b = tr.info["blends"]
        res[name] = {"duration_s": tr.duration, "compute_s": wall, "toppra_stopping_s": tp, "toppra_rounded_s": tpb,
                     "toppra_stopping_compute_s": tp_wall,
                     "corners_rounded": sum(x["rounded"] for x in b), "corners_stopped": len(tr.info["stops_at_corners"]),
                     "max_deviation_m": max([x["deviation_m"] for x in b] or [0.0]),
                     "over_toppra_stopping": tr.duration / tp - 1,
                     "jerk_reference_stopping_s": stop_ref.get(shape)}
    return res


def _timed(times: list, fn, *args, **kwargs):
    """``fn(*args, **kwargs)``, its wall time appended to `times`."""
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    times.append(time.perf_counter() - t0)
    return out


def bench_identify(*, repeats: int = 5, progress=None) -> dict:
    """Benchmark identification: FRF estimation and fit of a 60 s record at 1 kHz, and a
    full virtual FRF experiment including its simulations; the simulated seconds of the
    experiment per wall second as the baseline ratio. Also the breakaway tests (16 slow
    ramps of the tilt actuator, LuGre plant) and their estimator."""
    import digtwin
    from .identify import breakaway_runs, frf_experiment, identify_breakaway, identify_frf
    rig = digtwin.load_rig()
    data = frf_experiment(rig, "tilt", snr_db=20, seed=0)      # warm-up (compilation)
    identify_frf(rig, data, "tilt")
    identify_breakaway(rig, breakaway_runs(rig, "tilt", snr_db=20, seed=0), "tilt")
    est, exp, bexp, best = [], [], [], []
    for i in range(repeats):
        data = _timed(exp, frf_experiment, rig, "tilt", snr_db=20, seed=i)
        _timed(est, identify_frf, rig, data, "tilt")
        data = _timed(bexp, breakaway_runs, rig, "tilt", snr_db=20, seed=i)
        _timed(best, identify_breakaway, rig, data, "tilt")
    e, x = statistics.median(est), statistics.median(exp)
    bx = statistics.median(bexp)
    b_seconds = float(data["t"][-1] - data["t"][0])
    return {"benchmark": "identify", "record_s": 60.0, "rate_Hz": 1000.0,
            "estimate_and_fit_s_median": e, "experiment_s_median": x,
            "experiment_realtime_factor": 2 * 60.0 / x,     # two closed-loop runs of 60 s
            "breakaway": {"record_s": b_seconds, "experiment_s_median": bx,
                          "experiment_realtime_factor": b_seconds / bx,
                          "estimate_s_median": statistics.median(best)},
            "targets": {"estimate_and_fit_s_max": 0.5, "experiment_s_max": 5.0}}


def bench_learn(*, repeats: int = 7, progress=None) -> dict:
    """Benchmark the learning's cost per dig cycle against the cycle's simulation in the
    same run: the ILC update (filter, derivative, bound) on the cycle's record, the
    online adaptation (the adaptive controller's simulation against the plain
    feedforward's), and the ILC design (once per session)."""
    import numpy as np

    import digtwin
    from .control import AdaptiveFeedforwardController, FeedforwardController
    from .learning import design_ilc, ilc_update
    from .tasks.dig import default_dig_task
    rig = digtwin.load_rig()
    traj = digtwin.plan(rig, default_dig_task(rig))
    design = design_ilc(rig)
    n = int(round(traj.duration / rig.controller.sample_time)) + 1
    e = np.random.default_rng(0).normal(0.0, 1e-5, (n, 2))
    u = np.zeros((n, 2))
    digtwin.simulate(rig, traj, AdaptiveFeedforwardController())      # warm-up (compilation)
    upd, sim_ff, sim_ad, des = [], [], [], []
    for i in range(repeats):
        _timed(upd, ilc_update, design, u, e, rig.controller.sample_time)
        _timed(sim_ff, digtwin.simulate, rig, traj, FeedforwardController())
        _timed(sim_ad, digtwin.simulate, rig, traj, AdaptiveFeedforwardController())
        _timed(des, design_ilc, rig)
        if progress is not None:
            progress((i + 1) / repeats)
    m = {k: statistics.median(v) for k, v in (("u", upd), ("ff", sim_ff), ("ad", sim_ad), ("d", des))}
    return {"benchmark": "learn", "cycle_s": traj.duration, "samples": n,
            "ilc_update_s_median": m["u"], "simulation_s_median": m["ff"], "adaptive_simulation_s_median": m["ad"],
            "design_s_median": m["d"],
            "ilc_update_per_simulation": m["u"] / m["ff"],
            "adaptation_overhead_per_simulation": (m["ad"] - m["ff"]) / m["ff"],
            "targets": {"ilc_update_per_simulation_max": 0.5}}


def _point_rigs(rig, points: list) -> list:
    """The rig of each point of the sweep benchmark's grid (SI values)."""
    return [rig.with_overrides(p) for p in points]           # a bare number is SI


def _timed_kernel(rig, points: list, start_at: float) -> tuple:
    """(start, end) wall-clock times of the batch kernel over `points` on one thread in
    this process, started at `start_at` (time.time()) so that several processes run it
    at once: what the machine gives to processes that share nothing."""
    import numba
    from .control import FeedforwardController
    from .simulate import simulate_batch
    from .tasks import default_dig_task
    from .trajectory import plan
    numba.set_num_threads(1)
    rigs = _point_rigs(rig, points)
    traj = plan(rig, default_dig_task(rig))
    simulate_batch(rigs[:1], traj, FeedforwardController())
    while time.time() < start_at:
        time.sleep(0.01)
    t0 = time.time()
    simulate_batch(rigs, traj, FeedforwardController())
    return t0, time.time()


def bench_sweep(*, points: int = 768, repeats: int = 3, progress=None) -> dict:
    """Dig cycles per hour on this machine: a sweep of `points` design points that share
    one plan (bucket load and supply pressure: the simulation is the work), through
    ``run_sweep`` on a Dask LocalCluster of 1 and of 2 worker processes, against the
    serial per-run path (``simulate`` run by run, full records) and the batch kernel
    alone (``simulate_batch`` on one thread), all in the same run; the two sweeps
    alternate `repeats` times and each keeps its best."""
    import tomllib
    from importlib import resources
    import numba
    import numpy as np
    from .control import FeedforwardController
    from .rig import load_rig
    from .simulate import simulate, simulate_batch
    from .tasks import default_dig_task
    from .tasks.sweep import grid_points, local_cluster, run_chunk, run_sweep
    from .trajectory import plan
    note = progress or (lambda m: None)
    rig = load_rig()
    tree = tomllib.loads(resources.files("digtwin").joinpath("data/dig_task.toml").read_text())
    n_load = max(1, points // 8)
    pts = grid_points({"masses.load_mass": np.linspace(0.0, 3.0, n_load), "supply.pressure": np.linspace(6e6, 8e6, 8)})
    traj = plan(rig, default_dig_task(rig))
    cycle = traj.duration
    ctl = FeedforwardController()
    rigs = _point_rigs(rig, pts)
    out = {"points": len(pts), "cycle_s": cycle, "cores": os.cpu_count()}
    note("serial per-run path (simulate, full records)")
    simulate(rigs[0], traj, ctl)
    t0 = time.perf_counter()
    for r in rigs[:16]:
        simulate(r, traj, ctl)
    per = (time.perf_counter() - t0) / 16
    out["serial_per_run_s"] = per
    note("the batch kernel alone, one thread")
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        simulate_batch(rigs[:2], traj, ctl)
        t0 = time.perf_counter()
        simulate_batch(rigs, traj, ctl)
        kern = (time.perf_counter() - t0) / len(rigs)
    finally:
        numba.set_num_threads(threads)
    out["kernel_per_cycle_one_core_s"] = kern
    from contextlib import ExitStack

    from distributed import Client
    walls = {1: [], 2: []}
    client_cpu = {1: [], 2: []}
    with ExitStack() as stack:
        clients = {}
        for workers in (1, 2):
            cl = stack.enter_context(local_cluster(workers))
            clients[workers] = stack.enter_context(Client(cl))
            # every worker warm (imports, the compiled kernel loaded) before the clock starts
            clients[workers].run(run_chunk, rig, tree, list(enumerate(pts[:1])), "optimal", "feedforward", 1)
        # the two alternate, three times each, and each keeps its best: on a shared machine
        # the load of others comes and goes, and a slow spell must not fall on one of them
        for rep in range(repeats):
            for workers in (1, 2):
                note(f"sweep on a LocalCluster of {workers} worker(s), run {rep + 1} of {repeats}")
                t0, c0 = time.perf_counter(), time.process_time()
                res = run_sweep(rig, tree, pts, client=clients[workers], chunk=max(1, len(pts) // (4 * workers)))
                walls[workers].append(time.perf_counter() - t0)
                # what the client and the scheduler (threads of this process) took of the cores
                client_cpu[workers].append(time.process_time() - c0)
                assert all(r["status"] == "ok" for r in res["rows"])
        # the machine's own ceiling: the batch kernel alone in the same worker processes, all
        # of them at once (client.run, no scheduler, no chunks, no rows), best of `repeats`
        half = pts[: max(1, len(pts) // 2)]
        for workers in (1, 2):
            clients[workers].run(_timed_kernel, rig, half, 0.0)
        ceiling = {1: [], 2: []}
        for rep in range(repeats):
            for workers in (1, 2):
                note(f"the batch kernel alone in {workers} worker process(es) at once, run {rep + 1} of {repeats}")
                spans = list(clients[workers].run(_timed_kernel, rig, half, time.time() + 0.5).values())
                ceiling[workers].append(workers * len(half) / (max(b for _, b in spans) - min(a for a, _ in spans)))
    out["kernel_1_process_cycles_per_hour"] = 3600.0 * max(ceiling[1])
    out["kernel_2_processes_cycles_per_hour"] = 3600.0 * max(ceiling[2])
    out["machine_scaling_1_to_2_processes"] = max(ceiling[2]) / max(ceiling[1])
    for workers in (1, 2):
        wall = min(walls[workers])
        out[f"sweep_{workers}_workers_s"] = wall
        out[f"sweep_{workers}_workers_s_all"] = walls[workers]
        out[f"sweep_{workers}_workers_client_cpu_s"] = min(client_cpu[workers])
        out[f"sweep_{workers}_workers_cycles_per_hour"] = 3600.0 * len(pts) / wall
    out["serial_cycles_per_hour"] = 3600.0 / per
    out["kernel_cycles_per_hour_per_core"] = 3600.0 / kern
    out["scaling_1_to_2_workers"] = out["sweep_1_workers_s"] / out["sweep_2_workers_s"]
    out["scaling_over_machine"] = out["scaling_1_to_2_workers"] / out["machine_scaling_1_to_2_processes"]
    out["sweep_2_workers_over_serial"] = out["sweep_2_workers_cycles_per_hour"] / out["serial_cycles_per_hour"]
    out["sweep_2_workers_over_kernel_one_core"] = (out["sweep_2_workers_cycles_per_hour"]
                                                    / out["kernel_cycles_per_hour_per_core"])
    return out


#: benchmarks by name
BENCHMARKS = {"sim": bench_sim, "plan": bench_plan, "identify": bench_identify, "learn": bench_learn,
              "sweep": bench_sweep}
