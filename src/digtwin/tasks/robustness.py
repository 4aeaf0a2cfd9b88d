"""Robustness of a planned task to the rig's parameter uncertainty (Monte Carlo).

The trajectory is planned and the controller designed on the nominal rig; each
run simulates them on a rig whose parameters are drawn from their uncertainty
(log-normal factors, seeded), so the controller cannot know the plant it drives.
The result: the distribution of the tracking errors, and which parameters drive
them (per parameter, the share of the spread of the error's ranks its value
explains, a correlation ratio over quantile bins less its chance level; it sees a V-shaped dependence too: with
feedforward the nominal rig is the best one, and a valve off either way costs
accuracy; and Spearman's rho for the direction), so that one knows what is worth
identifying better.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..errors import ParameterError, ParameterTypeError, SimulationError
from ..units import MM

__all__ = ["default_spreads", "parse_spreads", "sample_rigs", "run_robustness", "RobustnessResult"]


def _flatten_spread(table: dict, known) -> dict:
    """The [spread] table with its keys dotted: TOML reads an unquoted dotted key
    (horizontal.valve.nominal_flow = 0.5) or a nested table ([spread.masses]) as tables
    within tables, as a rig file's are; an entry is a number or a table holding rel_sd."""
    from ..rig import flatten_tree

    def leaf(name, entry):
        return not (isinstance(entry, dict) and name not in known and not ({"rel_sd", "source"} & set(entry))
                    and any(k.startswith(name + ".") for k in known))
    return flatten_tree(table, leaf, "uncertainty:")


def parse_spreads(tree) -> dict[str, tuple[float, str]]:
    """``{rig parameter: (rel_sd, source)}`` from the ``[spread]`` table of an
    uncertainty file: entries ``name = { rel_sd = 0.05, source = "..." }`` or
    ``name = 0.05``."""
    import difflib
    from ..rig import _spec, field_specs
    if not isinstance(tree, dict):
        raise ParameterError(f"uncertainty = {tree!r:.40} must be a table: [spread] of rig parameter = rel_sd entries")
    if "spread" not in tree:
        known = field_specs()
        other = [k for k, v in tree.items() if isinstance(v, dict) and k not in known and "." not in k]
        if other:
            near = difflib.get_close_matches(other[0], ["spread"], n=1, cutoff=0.5)
            raise ParameterError(f"uncertainty: table [{other[0]}] is not known: the file holds one [spread] table "
                                 "of rig parameter = rel_sd entries" + ("; did you mean [spread]?" if near else ""))
    if "spread" in tree and len(tree) > 1:
        other = sorted(k for k in tree if k != "spread")
        raise ParameterError(f"uncertainty: {', '.join(map(repr, other))} beside the [spread] table is not known: "
                             "the file holds the [spread] table alone")
    table = tree.get("spread", tree)
    if not isinstance(table, dict) or not table:
        raise ParameterError("uncertainty file needs a [spread] table of rig parameter = rel_sd entries")
    table = _flatten_spread(table, field_specs())
    out = {}
    for name, entry in table.items():
        try:
            spec = _spec(name)
        except ParameterError as exc:
            raise ParameterError(f"uncertainty: {exc}") from None
        if spec.choices is not None:
            raise ParameterError(f"uncertainty: {name} is a choice ({spec.allowed()}), not a number to vary")
        source = ""
        if isinstance(entry, dict):
            extra = sorted(set(entry) - {"rel_sd", "source"})
            if extra:
                raise ParameterError(f"uncertainty: {name} has the unknown key(s) {', '.join(map(repr, extra))}: "
                                     "an entry is a number or { rel_sd = ..., source = ... }")
            if "rel_sd" not in entry:
                raise ParameterError(f"uncertainty: {name} lacks rel_sd: an entry is a number or "
                                     "{ rel_sd = ..., source = ... }")
            source = str(entry.get("source", ""))
            entry = entry["rel_sd"]
        if isinstance(entry, bool) or not isinstance(entry, (int, float)) or not (0.0 <= entry <= 1.0):
            raise ParameterError(f"uncertainty: {name} rel_sd = {entry!r} must be a number in [0, 1]")
        out[name] = (float(entry), source)
    return out


def as_spreads(spreads) -> dict[str, tuple[float, str]]:
    """The API's spreads, ``{name: (rel_sd, source)}`` (or ``name: rel_sd``, or ``name:
    {"rel_sd": ..., "source": ...}``), checked as an uncertainty file's entries are."""
    from collections.abc import Mapping
    if not isinstance(spreads, Mapping):
        raise ParameterTypeError(f"spreads = {spreads!r:.60} must be a mapping {{rig parameter: (rel_sd, source)}}")
    table = {}
    for name, entry in spreads.items():
        if isinstance(entry, (tuple, list)):
            if len(entry) != 2:
                raise ParameterError(f"spreads[{name!r}] = {entry!r:.60} must be (rel_sd, source), a rel_sd, or "
                                     "{'rel_sd': ..., 'source': ...}")
            entry = {"rel_sd": entry[0], "source": entry[1]}
        if isinstance(entry, (np.floating, np.integer)):
            entry = entry.item()
        table[name] = entry
    return parse_spreads({"spread": table})


def default_spreads() -> dict[str, tuple[float, str]]:
    """The shipped uncertainty of the default rig (``data/uncertainty.toml``)."""
    text = resources.files("digtwin").joinpath("data/uncertainty.toml").read_text()
    return parse_spreads(tomllib.loads(text))


def sample_rigs(rig, spreads, runs: int, seed: int = 0, failed: list | None = None):
    """`runs` rigs with the parameters in `spreads` multiplied by log-normal factors;
    returns ``(rigs, names, factors)`` with factors (runs, len(names)). With a list
    `failed`, a sample that makes no valid rig (a geometry that cannot be assembled, say)
    is None in `rigs` and ``(run, reason)`` in `failed`; without, it raises."""
    from .._args import whole
    from ..rig import field_specs
    specs = field_specs()
    spreads = as_spreads(spreads)
    runs = whole(runs, "runs", 1)
    seed = whole(seed, "seed", 0)
    if failed is not None and not isinstance(failed, list):
        raise ParameterTypeError(f"failed = {failed!r:.40} must be a list (the failed samples are appended) or None")
    names = list(spreads)
    sd = np.array([spreads[n][0] for n in names])
    rng = np.random.default_rng(seed)
    factors = np.exp(rng.normal(0.0, 1.0, (runs, len(names))) * sd)
    rigs = []
    for i, row in enumerate(factors):
        over = {n: {"value": rig.get(n) * f, "unit": specs[n].si, "source": "robustness sample"}
                for n, f in zip(names, row)}
        try:
            rigs.append(rig.with_overrides(over, source="robustness sample"))
        except ParameterError as exc:
            if failed is None:
                raise
            rigs.append(None)
            failed.append((i, f"the sampled rig is not valid: {exc}"))
    return rigs, names, factors


@dataclass
class RobustnessResult:
    """``summary`` (dict, for JSON), ``names`` of the varied parameters, ``factors``
    (runs, names), ``errors`` (runs, 2) max |tracking error| [m] per run (NaN where
    the run failed), ``rms`` (runs, 2) [m], ``trajectory``, ``nominal`` simulation."""

    summary: dict
    names: list
    factors: np.ndarray
    errors: np.ndarray
    rms: np.ndarray
    trajectory: object
    nominal: object

    def table(self):
        """``(columns, 2-D array)``: run, each parameter's factor, the errors [m]."""
        cols = ["run"] + [f"factor:{n}" for n in self.names] + ["max_error_p", "max_error_m",
                                                                 "rms_error_p", "rms_error_m"]
        data = np.column_stack([np.arange(len(self.factors)), self.factors, self.errors, self.rms])
        return cols, data

    def rows(self):
        """``(columns, rows)`` for runs.csv: the numbers of :meth:`table`, then each run's
        ``status`` ("ok" or "failed") and ``reason``; a failed run's errors are None
        (empty cells), never NaN."""
        cols, data = self.table()
        why = {f["run"]: f["error"] for f in self.summary.get("failures", [])}
        held = getattr(self, "held", None) or [[] for _ in data]
        out = []
        for i, row in enumerate(data):
            vals = [None if not np.isfinite(v) else (int(v) if j == 0 else float(v)) for j, v in enumerate(row)]
            out.append(vals + (["failed", why[i]] if i in why else ["ok", ""]) + ["; ".join(held[i])])
        return cols + ["status", "reason", "warning"], out


def _correlation_ratio(x, y, bins: int = 10) -> float:
    """The share of var(y) explained by E[y | x], x in quantile bins (at most `bins`,
    at least 6 runs each), less what bins of an unrelated x explain by chance, (bins -
    1) / (n - 1) on average: a first-order sensitivity index that sees a V or a knee
    as well as a slope. 0 (unrelated) to 1."""
    n = x.size
    bins = max(2, min(bins, n // 6))
    edges = np.quantile(x, np.linspace(0, 1, bins + 1)[1:-1])
    idx = np.searchsorted(edges, x)
    total = np.var(y)
    if total == 0:
        return 0.0
    counts = np.bincount(idx, minlength=bins)
    sums = np.bincount(idx, weights=y, minlength=bins)
    means = np.where(counts > 0, sums / np.maximum(counts, 1), y.mean())
    eta2 = float(np.sum(counts * (means - y.mean()) ** 2) / (n * total))
    chance = (bins - 1) / (n - 1)
    return max(0.0, (eta2 - chance) / (1 - chance))


def _sensitivity(rig, spreads, names, factors, errors):
    """Per varied parameter and axis: the share of the spread of the max error's ranks
    that the parameter's value explains (a correlation ratio over its quantiles) and
    Spearman's rho (its direction, when monotonic); sorted, strongest first, with the
    standard deviation of each axis's log error (how much there is to explain)."""
    from scipy.stats import rankdata, spearmanr
    ok = np.all(np.isfinite(errors), axis=1) & np.all(errors > 0, axis=1)
    spread = {a: float(np.std(np.log(errors[ok, k]))) if ok.sum() > 1 else 0.0
              for k, a in enumerate(("horizontal", "tilt"))}
    out = []
    for j, n in enumerate(names):
        entry = {"parameter": n, "rel_sd": spreads[n][0], "source": spreads[n][1]}
        for k, axis in enumerate(("horizontal", "tilt")):
            x, y = np.log(factors[ok, j]), errors[ok, k]
            if ok.sum() < 20 or np.ptp(x) == 0 or np.ptp(y) == 0:
                entry[axis] = {"index": None, "rho": None}
                continue
            rho, _ = spearmanr(x, y)
            # on the errors' ranks: a few runs far out (a valve that saturates) do not
            # dominate, and a V stays a V (on a log scale it would be a deep notch)
            entry[axis] = {"index": _correlation_ratio(x, rankdata(y)), "rho": float(rho)}
        out.append(entry)
    # strongest first: the share explained, weighted by how much that axis's error varies
    out.sort(key=lambda e: max((e[a]["index"] or 0.0) * spread[a] for a in ("horizontal", "tilt")),
             reverse=True)
    return out, spread


def _stats(e):
    ok = e[np.isfinite(e)]
    if ok.size == 0:
        return {"median_mm": None, "p95_mm": None, "max_mm": None}
    return {"median_mm": float(np.median(ok)) / MM, "p95_mm": float(np.percentile(ok, 95)) / MM,
            "max_mm": float(np.max(ok)) / MM}


def _sd(entry) -> float:
    """A spread entry's relative standard deviation: ``(rel_sd, source)`` or a number."""
    return float(entry[0] if isinstance(entry, (tuple, list)) else entry)


def _source(entry) -> str:
    return str(entry[1]) if isinstance(entry, (tuple, list)) and len(entry) > 1 else ""


def check_spreads(rig, spreads) -> None:
    """ParameterError for a spread parameter the runs cannot vary: one that leaves the
    simulated plant's parameters, and the hardware its controller drives, as they are.
    The runs keep the plan and the controller made for `rig` (its gains and sample
    time), so a spread there would give every run the nominal one's result. A sensor
    gain, amplifier gain or rated current is varied as the hardware's error against the
    controller's belief (see :class:`digtwin.control.DesignedFor`). Parameters at 0 are
    left to ``not_varied``."""
    from ..control import DesignedFor, PController
    from ..plant.params import pack
    from ..rig import field_specs
    specs, P0 = field_specs(), None
    law = DesignedFor(PController(), rig)
    C0 = law.parameters(rig)
    for name, entry in spreads.items():
        sd = entry[0] if isinstance(entry, (tuple, list)) else entry
        try:
            v = rig.get(name)
        except (ParameterError, KeyError, AttributeError):
            continue                                   # sample_rigs names an unknown key
        if not sd or not isinstance(v, (int, float)) or isinstance(v, bool) or v == 0.0 or name not in specs:
            continue
        moved = None
        for f in (1.01, 0.99):
            try:
                moved = rig.with_overrides({name: {"value": v * f, "unit": specs[name].si}}, source="spread check")
                break
            except ParameterError:
                continue
        if moved is None:
            continue
        P0 = pack(rig) if P0 is None else P0
        if not np.array_equal(pack(moved), P0) or not np.array_equal(law.parameters(moved), C0):
            continue
        if name.startswith("controller."):
            why = "it is the controller's own setting, and every run keeps the controller designed for the nominal rig"
        else:
            why = "it shapes only the plan (its position limits), made once for the nominal rig"
        raise ParameterError(f"uncertainty: {name} does not enter the simulated plant: {why}; a spread on it would "
                             f"vary nothing (vary it with digtwin sweep --set {name}=LO:HI:N, which designs and "
                             "plans each point on its own rig)")


def _outside_strokes(r, table) -> str:
    """Why the plan's piston path (a reference table) leaves rig `r`'s strokes, or ''."""
    for k, (a, name) in enumerate(((r.horizontal, "horizontal"), (r.tilt, "tilt"))):
        reach = float(np.max(table[:, k]))
        if reach > a.cylinder.stroke:
            return (f"the plan's {name} piston reaches {reach * 1e3:.1f} mm, beyond this rig's {name}.cylinder.stroke "
                    f"= {a.cylinder.stroke * 1e3:.1f} mm (drawn): the task cannot run on it")
    return ""


#: memory a Monte Carlo run keeps until the summary [bytes], reconstructed from a
#: measurement: its sampled rig takes 3.6 KiB (5000 rigs, 18 MB resident) and the whole
#: run about 5.8 KiB (20,000 runs 447 MB resident against 333 MB for 200); 8 KiB leaves
#: a margin. A cycle adds three numbers (two errors and its time).
RUN_BYTES = 8 * 1024


def _check_run_memory(runs: int, cycles: int) -> None:
    from ..budget import check_memory, memory_budget
    per_run = RUN_BYTES + 3 * 8 * cycles
    most = int(memory_budget() // per_run)
    check_memory(runs * per_run, f"runs = {runs} (--runs; {cycles} cycle{'s' if cycles > 1 else ''} each)",
                 f"give at most {most} runs, or raise the budget" if most >= 2 else
                 f"the budget holds {most} run{'s' if most != 1 else ''}, fewer than the 2 a Monte Carlo needs: "
                 "raise it")


def run_robustness(rig, task=None, *, spreads=None, runs: int = 100, seed: int = 0,
                   planner: str = "optimal", controller: str = "feedforward", soil=None,
                   cycles: int = 1, sensor_noise=None, soil_variation: float | None = None,
                   progress=None) -> RobustnessResult:
    """Plan `task` and design `controller` on `rig`, then run them on `runs` rigs drawn
    from `spreads` (default :func:`default_spreads`); see the module docstring.

    With `cycles` > 1 (or ``controller="ilc"``) each rig runs that many dig cycles
    (:func:`digtwin.tasks.cycles.run_cycles`: the soil varying by `soil_variation` from
    cycle to cycle, the sensors noisy with `sensor_noise`, and the ILC learning); the
    summary then has ``per_cycle`` percentiles, and ``max_error`` is the last cycle's.
    `soil_variation` (default 0.2) belongs to those runs of cycles: given to a run of
    one cycle without sensor noise (every rig in one batch, the soil as the task has it),
    it is refused rather than ignored."""
    from ..control import DesignedFor, make_controller
    from ..simulate import simulate
    from ..trajectory import plan
    from .dig import default_dig_task
    from .._args import whole
    from .cycles import check_cycle_args
    runs = whole(runs, "runs", 2)
    cycles = whole(cycles, "cycles", 1, 1000)
    _check_run_memory(runs, cycles)
    given_variation = soil_variation      # None: the cycles' default; passed on as given
    seed, soil_variation = check_cycle_args(seed, soil_variation, sensor_noise, soil)
    if controller == "ilc" and cycles == 1:
        raise ParameterError("controller 'ilc' learns from one cycle to the next: give cycles = 2 or more "
                             "(--cycles N)")
    if given_variation is not None and not (cycles > 1 or sensor_noise is not None):
        raise ParameterError(f"soil_variation = {given_variation!r} varies the soil from one cycle to the next: it "
                             "goes with cycles = 2 or more (or sensor_noise); a run of one cycle takes the task's "
                             "soil as it is")
    spreads = default_spreads() if spreads is None else as_spreads(spreads)
    check_spreads(rig, spreads)
    task = default_dig_task(rig) if task is None else task
    traj = plan(rig, task, method=planner)
    ctl = DesignedFor(make_controller("feedforward" if controller == "ilc" else controller), rig)
    multi = cycles > 1 or controller == "ilc" or sensor_noise is not None
    if not multi:                 # every rig at once in the batch kernel: a sampled controller
        from .sweep import check_sampled
        check_sampled(ctl.sample_time(rig), "the rig's ")
    if multi:                     # a period the cycles cannot run at is refused once, not per rig
        from .cycles import check_cycle_period
        check_cycle_period(ctl, rig, traj)
    kwargs = {} if soil is None else {"soil": soil}
    if multi:
        # the nominal rig run as every sampled one is (the same controller, cycles, noise and
        # soil variation): a feedforward cycle had been shown as the 'nominal' of an ILC run
        from .cycles import run_cycles
        crn = run_cycles(rig, task, controller=controller, cycles=cycles, design=rig, planner=planner, soil=soil,
                         soil_variation=given_variation, sensor_noise=sensor_noise, seed=seed + runs)
        nominal = crn.simulation
        nominal_max = {a: crn.cycles[-1][a]["max_error_mm"] for a in ("horizontal", "tilt")}
    else:
        nominal = simulate(rig, traj, ctl, **kwargs)
        nominal_max = {a: nominal.summary()[a]["max_error_mm"] for a in ("horizontal", "tilt")}
    unbuilt = []
    rigs, names, factors = sample_rigs(rig, spreads, runs, seed, failed=unbuilt)
    why_not = dict(unbuilt)
    errors = np.full((runs, 2), np.nan)
    rms = np.full((runs, 2), np.nan)
    failures = []
    per_cycle = np.full((runs, max(1, cycles), 2), np.nan)
    cycle_times = np.full((runs, max(1, cycles)), np.nan)
    worse_than_first, worse_beyond = [], []
    # what the position sensors resolve: one quantisation step (none without sensor noise)
    resolution = np.asarray(sensor_noise.step, float) if sensor_noise is not None else np.zeros(2)
    from .dig import setpoint_holding_check
    from ..errors import UnreachableError
    from ..reference import as_reference
    table = as_reference(rig, traj).table
    held = []                          # what each cannot hold or deliver
    for i, r in enumerate(rigs):
        if r is None:
            held.append([])
            continue
        # a rig drawn with strokes the plan leaves cannot run it: that run fails, the others go on
        why = _outside_strokes(r, table)
        if not why:
            try:
                held.append(setpoint_holding_check(r, task))
                continue
            except UnreachableError as exc:
                why = f"the task does not fit this rig: {exc}"
        rigs[i], why_not[i] = None, why
        held.append([])
    seen = [[] for _ in rigs]          # what each run showed the oil, the supply or the valves could not give
    batch = None
    built = [i for i, r in enumerate(rigs) if r is not None]
    if not multi and getattr(ctl, "adapt_period", 0) <= 0 and built:
        from ..simulate import simulate_batch
        ran = simulate_batch([rigs[i] for i in built], traj, ctl, soil=soil)   # every run at once, parallel
        batch = {"data": {i: ran["data"][k] for k, i in enumerate(built)},
                 "reasons": {i: ran["reasons"][k] for k, i in enumerate(built)}}
        for k, i in enumerate(built):      # what the run showed: cavitation, above the supply, a valve fully open
            seen[i] = ran["warnings"][k]
        if progress is not None:
            progress(1.0)
    for i, r in enumerate(rigs):
        if r is None:
            failures.append({"run": i, "error": why_not[i]})
            continue
        if batch is not None:
            d = batch["data"][i]
            if batch["reasons"][i]:
                failures.append({"run": i, "error": batch["reasons"][i]})
            else:
                errors[i] = d[2], d[3]
                rms[i] = d[4], d[5]
            continue
        try:
            if multi:
                from .cycles import run_cycles
                cr = run_cycles(r, task, controller=controller, cycles=cycles, design=rig, planner=planner,
                                soil=soil, soil_variation=given_variation, sensor_noise=sensor_noise, seed=seed + i)
                e = cr.errors()
                # what its cycles showed (the oil, the supply, the valves) and where they re-planned
                seen[i] = [w for w in cr.warnings if w not in held[i]]
                per_cycle[i] = e
                cycle_times[i] = [c["cycle_time_s"] for c in cr.cycles]
                errors[i] = e[-1]
                rms[i] = [cr.cycles[-1][a]["rms_error_mm"] * MM for a in ("horizontal", "tilt")]
                if np.any(e[1:] > e[0] * (1 + 1e-9)):
                    worse_than_first.append(i)
                if np.any(e[1:] > e[0] + resolution):
                    worse_beyond.append(i)
            else:
                sim = simulate(r, traj, ctl, **kwargs)
                seen[i] = [w for w in sim.physics()["warnings"] if w not in sim.settings.get("warnings", [])]
                for k, e in enumerate((sim.error_p, sim.error_m)):
                    errors[i, k] = np.max(np.abs(e))
                    rms[i, k] = np.sqrt(np.mean(e ** 2))
        except (SimulationError, ParameterError) as exc:
            failures.append({"run": i, "error": str(exc)})
        if progress is not None:
            progress((i + 1) / runs)
    sens, log_spread = _sensitivity(rig, spreads, names, factors, errors)
    summary = {
        "task": task.name, "planner": planner, "controller": ctl.describe(rig), "runs": runs, "seed": seed,
        "cycle_time_s": traj.duration,
        "nominal": {a: {"max_error_mm": nominal_max[a]} for a in ("horizontal", "tilt")},
        "max_error": {a: _stats(errors[:, k]) for k, a in enumerate(("horizontal", "tilt"))},
        "rms_error": {a: _stats(rms[:, k]) for k, a in enumerate(("horizontal", "tilt"))},
        "failures": failures,
        "warnings": setpoint_holding_check(rig, task) + (
            [f"{sum(bool(h) for h in held)} of {runs} sampled rigs cannot hold the load or deliver the task's speed "
             "at some setpoint (see runs.csv, column warning)"] if any(held) else []) + (
            [f"{sum(bool(w) for w in seen)} of {runs} runs had a chamber cavitate or rise above the supply, or a valve "
             "fully open (or its drive at its limit) a tenth of the run or more, or re-planned (see runs.csv, "
             "column warning)"] if any(seen) else []),
        "not_varied": [n for n in names if rig.get(n) == 0.0 or not _sd(spreads[n])],
        "spreads": {n: {"rel_sd": float(_sd(spreads[n])), "source": _source(spreads[n])} for n in names},
        "log_error_sd": log_spread,
        "sensitivity": sens,
    }
    if multi:
        summary["controller"] = {**summary["controller"], "name": controller}
        summary["cycles"] = cycles
        summary["per_cycle"] = [{"cycle": c + 1,
                                 "max_error": {a: _stats(per_cycle[:, c, k]) for k, a in enumerate(("horizontal", "tilt"))},
                                 "cycle_time_s": {"median": float(np.nanmedian(cycle_times[:, c])),
                                                  "max": float(np.nanmax(cycle_times[:, c]))}}
                                for c in range(cycles)]
        summary["runs_with_a_cycle_worse_than_the_first"] = worse_than_first
        summary["runs_with_a_cycle_worse_than_the_first_by_more_than_the_sensor_step"] = worse_beyond
    res = RobustnessResult(summary, names, factors, errors, rms, traj, nominal)
    res.held = [h + w for h, w in zip(held, seen)]
    res.per_cycle = per_cycle if multi else None
    return res
