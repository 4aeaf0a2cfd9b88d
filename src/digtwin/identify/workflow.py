"""Identification as workflows: one experiment's record to estimates of rig parameters,
and chapter 4 in one go (every experiment on both actuators, the seed's choices where
two estimates meet). What ``digtwin identify`` does, as a Python API with result
objects; no files, no figures, no printing.

Each estimate names the rig parameter it sets (``tilt.friction.coulomb``), carries its
95 % interval and its provenance, and, for the model's own virtual experiment, the
model's value beside it. ``to_overrides()`` turns the estimates into rig overrides,
``spread_entries()`` their intervals into an uncertainty table for
:func:`digtwin.tasks.robustness.run_robustness`.
"""

from __future__ import annotations

import math

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..control import CURRENT_MARGIN
from ..errors import ParameterError, sample_error
from .experiments import COLUMNS, breakaway_runs, frf_experiment, full_opening_run, velocity_runs

__all__ = ["KINDS", "OPTIONAL_COLUMNS", "Estimate", "IdentifyResult", "IdentifyAllResult", "run_experiment",
           "identify_record", "identify_all", "check_record", "check_simulated_hold"]

#: the experiments, in the order chapter 4 runs them
KINDS = ("frf", "friction", "breakaway", "flow")
#: record columns an estimator can do without
OPTIONAL_COLUMNS = {"frf": ("e", "x_other"), "friction": ("x_other",), "breakaway": ("x_other",), "flow": ()}
_EXPERIMENTS = {"frf": frf_experiment, "friction": velocity_runs, "breakaway": breakaway_runs,
                "flow": full_opening_run}


@dataclass
class Estimate:
    """One identified rig parameter (SI): its value, 95 % interval, provenance and, from
    the model's own virtual experiment, the model's value."""

    parameter: str
    value: float
    ci: tuple
    source: str
    model: float | None = None
    #: what the interval does not hold, when it holds the record's noise only and the
    #: estimator's model does not explain the record (None: nothing known to be left out)
    caveat: str | None = None
    #: what the interval holds
    holds: str = "the record's noise"

    def as_dict(self) -> dict:
        d = {"parameter": self.parameter, "estimate": float(self.value), "ci95": [float(v) for v in self.ci],
             "source": self.source, "ci95_holds": self.holds}
        if self.caveat:
            d["ci95_caveat"] = self.caveat
        if self.model is not None:
            d["model"] = float(self.model)
            d["error_pct"] = 100.0 * (self.value / self.model - 1.0) if self.model else None
        return d


def _overrides(estimates) -> dict:
    from ..rig import field_specs
    from .. import units
    specs = field_specs()
    out = {}
    for e in estimates:
        unit = "GPa" if e.parameter == "supply.bulk_modulus" else specs[e.parameter].edge
        out[e.parameter] = {"value": float(units.from_si(e.value, unit)), "unit": unit, "source": e.source}
    return out


def _spreads(estimates, label: str) -> dict:
    """The estimates' intervals as robustness spreads: robustness draws a parameter as its
    value times exp(rel_sd N(0, 1)), so rel_sd is the wider side's log-ratio over 1.96 (for
    a narrow symmetric interval its half-width over 1.96 times the value), and the draws'
    95 % range covers the interval on both sides, one widened to cover another estimate
    too."""
    out = {}
    for e in estimates:
        lo, hi = e.ci
        v = e.value
        if v > 0 and lo > 0:
            rel = min(1.0, max(np.log(hi / v), np.log(v / lo)) / 1.959964)
        else:
            rel = min(1.0, max(hi - v, v - lo) / (1.959964 * abs(v))) if v else 1.0
        out[e.parameter] = {"rel_sd": float(rel), "source": f"identified ({label}): 95 % interval "
                                                             f"[{lo:.6g}, {hi:.6g}] around {e.value:.6g} (SI)"
                                                             + (f"; {e.caveat}" if e.caveat else "")}
    return out


@dataclass
class IdentifyResult:
    """The outcome of one experiment's estimation.

    ``kind``, ``actuator``; ``result`` the estimator's full output (FRF, fit, per-run
    points, tests); ``estimates`` the rig parameters it sets; ``model`` the model's own
    values (virtual experiments; see :func:`digtwin.identify.frf_model_values` for the
    FRF's); ``warnings`` what is doubtful, each with what to try; ``record`` the columns
    it was made from (SI).
    """

    kind: str
    actuator: str
    result: dict
    estimates: list
    model: dict | None
    warnings: list
    record: dict = field(repr=False, default_factory=dict)

    def to_overrides(self) -> dict:
        """``{dotted name: {value, unit, source}}`` for a rig file or ``load_rig(overrides=...)``."""
        return _overrides(self.estimates)

    def spread_entries(self, label: str | None = None) -> dict:
        """The estimates' 95 % intervals as uncertainty entries ``{name: {rel_sd, source}}``."""
        return _spreads(self.estimates, label or f"{self.kind}, {self.actuator}")

    def summary(self) -> dict:
        """A JSON-able summary: the estimator's numbers, the estimates, the model's values."""
        res = {k: v for k, v in self.result.items() if k not in ("frf", "fit")}
        if "fit" in self.result:
            res["fit"] = self.result["fit"].as_dict()
        return _plain({"experiment": self.kind, "actuator": self.actuator, **res,
                            "estimates": [e.as_dict() for e in self.estimates], "model": self.model,
                            "warnings": list(self.warnings)})


def _plain(obj):
    """NumPy scalars and arrays to Python numbers and lists (for JSON), recursively."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _frf_caveat(rig, res: dict) -> str | None:
    """What an FRF's bulk-modulus interval leaves out: it is the record's noise only, and a
    one-mode fit that does not explain the record (chi2_red above EXPLAINED_CHI2), or the
    other actuator coupling into the response (by more than 5 %), adds an error it does
    not hold (at the seed's centre pose the tilt's E came 7 % off, its interval 0.3 % wide)."""
    from .frf import EXPLAINED_CHI2
    fit, why = res["fit"], []
    if fit.chi2_red_ > EXPLAINED_CHI2:
        why.append(f"the one-mode fit does not explain the record (chi2_red {fit.chi2_red_:.3g})")
    if res["max_coupling"] > 0.05:
        why.append(f"the other actuator couples into the response at this pose (by {100 * res['max_coupling']:.0f} "
                   "% by the model)")
    if not why:
        return None
    from ..kinematics import start_pose
    xp, xm = (float(v) for v in start_pose(rig))
    text = f"the interval is the record's noise only and leaves out the fit's model error: {' and '.join(why)}"
    if res["max_coupling"] > 0.05:
        text += (f"; an FRF taken at the start pose (xp = {xp * 1e3:.0f} mm, xm = {xm * 1e3:.0f} mm), where the two "
                 "decouple, is the one to trust")
    return text


def run_experiment(rig, kind: str, actuator: str, *, snr_db: float | None = None, seed: int = 0,
                   pose=None) -> dict:
    """The virtual experiment `kind` on the model (see :mod:`digtwin.identify.experiments`),
    at its default signal-to-noise ratio unless `snr_db` [dB] (> 0) is given; the FRF at
    `pose` (xp, xm) [m] if given (default the seed's centre position; the others run at
    the start pose)."""
    from .._args import require_rig, whole
    require_rig(rig)
    _kind(kind)
    rig.actuator(actuator)
    seed = whole(seed, "seed", 0)
    if snr_db is not None and not (isinstance(snr_db, (int, float)) and np.isfinite(snr_db) and snr_db > 0):
        raise ParameterError(f"snr_db = {snr_db!r} must be a signal-to-noise ratio > 0 dB (None: the "
                             "experiment's default)")
    kw = {} if snr_db is None else {"snr_db": float(snr_db)}
    if pose is not None:
        if kind != "frf":
            raise ParameterError(f"pose = {pose!r:.60}: the virtual {kind} experiment runs at the start pose (4.17); "
                                 "only the FRF's pose can be chosen")
        kw["pose"] = pose
    return _EXPERIMENTS[kind](rig, actuator, seed=int(seed), **kw)


def _kind(kind):
    if kind not in KINDS:
        raise ParameterError(f"experiment = {kind!r} is not known: choose one of " + ", ".join(map(repr, KINDS)))


#: the columns of each record that are piston positions: of the actuator, of the other
_POSITIONS = {"frf": (("y", 0), ("x_other", 1)), "friction": (("x", 0), ("x_other", 1)),
              "breakaway": (("x", 0), ("x_other", 1)), "flow": (("x", 0),)}
#: how far a recorded position may lie outside its stroke, as a fraction of it, plus 5 mm:
#: a logger's offset, a sensor's zero, a piston in its end stop (an independent model's
#: records reach 19 mm past the tilt's end); beyond, a wrong column or unit
STROKE_MARGIN = 0.1
#: the most a recorded piston position may move from one sample to the next, as a fraction
#: of its stroke: 10 % of the tilt's 284 mm in 2 ms (a 500 Hz logger) is 14 m/s, a hundred
#: times what the rig's valves can drive; a bigger step, unless the record's noise makes
#: steps of that size (20 robust deviations of its sample-to-sample steps), is two runs
#: joined or a glitch
JUMP_FRACTION = 0.1
#: the fewest samples a record may have: what the estimators need (the FRF's spectra,
#: the friction and flow fits), said once here rather than by each in its own words
MIN_SAMPLES = 64


#: an estimate this many times the rig file's value (or its inverse) gets a warning: a
#: worn seal or a re-spooled valve moves a parameter by tens of percent, not threefold
FAR_FACTOR = 3.0

#: the longest sample period of an identification record [s]: 20 Hz is a tenth of the
#: slowest logger the rig has used (the seed's 1 kHz, a 500 Hz one) and below what a
#: breakaway ramp or a constant-speed run needs; a record slower than that is a time unit
#: slip (ms headed [s]), not an experiment
MAX_SAMPLE_PERIOD = 0.05


def check_record(kind: str, data: Mapping[str, Any], where: str = "record", rig=None,
                 actuator: str | None = None) -> dict:
    """The record's columns as float arrays, checked: every needed column present, all of
    one length, finite; with `rig` and `actuator`, the positions within the strokes (to
    a tenth of the stroke and 5 mm). Its time counts from its first sample: a logger's
    time stamps since an epoch (1.7e9 s) would leave the estimators' fits in t
    ill-conditioned. Raises ParameterError naming the column."""
    _kind(kind)
    if not isinstance(data, Mapping):
        raise ParameterError(f"{where} = {data!r:.60} must be a record: a mapping of column names to arrays (SI)")
    need = [c for c in COLUMNS[kind] if c not in OPTIONAL_COLUMNS[kind]]
    missing = [c for c in need if c not in data]
    if missing:
        raise ParameterError(f"{where} lacks the column {missing[0]!r}; a {kind} record has "
                             + ", ".join(f"{c} [{u}]" for c, u in COLUMNS[kind].items())
                             + (f" ({', '.join(OPTIONAL_COLUMNS[kind])} optional)" if OPTIONAL_COLUMNS[kind] else ""))
    out = {}
    n = None
    for c in COLUMNS[kind]:
        if c not in data:
            continue
        a = np.asarray(data[c], float)
        if a.ndim != 1:
            raise ParameterError(f"{where}: column {c} must be one-dimensional, it has shape {a.shape}")
        if n is None:
            n = a.size
            if n < MIN_SAMPLES:
                raise ParameterError(f"{where}: column {c} has {n} samples: a record needs at least {MIN_SAMPLES}")
            from ..budget import check_allocation
            # the columns and the estimators' working copies (segments, spectra, fits)
            check_allocation(n, len(COLUMNS[kind]) + 16, f"{where} ({n} samples)",
                             "shorten or decimate the record, or raise DIGTWIN_MEMORY_BUDGET")
        elif a.size != n:
            raise ParameterError(f"{where}: column {c} has {a.size} samples, t has {n}")
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise sample_error(f"{where}: column {c} is not finite at {{sample}}", bad[0])
        out[c] = a
    if "t" in out and n > 1:
        t = out["t"]
        # the time from the first sample. Stamps within a thousandth of a step of an even
        # grid are an even logger's, rounded where they were stored (a double at an epoch's
        # 1.7e9 s holds 2.4e-7 s, a single-precision time at 10 s 1e-6 s): the grid is
        # taken; a thousandth of a millisecond step shifts a 300 rad/s phase by 3e-4 rad
        out["t"] = t - t[0]
        if np.all(np.diff(t) > 0):
            step = (t[-1] - t[0]) / (n - 1)
            grid = step * np.arange(n)
            off = float(np.max(np.abs(out["t"] - grid)))
            if off <= max(1e-3 * step, 8.0 * float(np.spacing(np.max(np.abs(t))))):
                out["t"] = grid
            elif off <= (single := 8.0 * float(np.spacing(np.float32(np.max(np.abs(t)))))) and \
                    float(np.max(np.abs(np.diff(t) - step))) <= single:
                # (each step within a single's rounding too: a dropped sample, a step twice
                # the others, is not one, and is said so below)
                raise ParameterError(f"{where}: column t is {off:.3g} s off an even {step:.6g} s grid, what a "
                                     f"single-precision time resolves at {np.max(np.abs(t)):.4g} s: log the time "
                                     "in double precision (or as a sample count)")
        step = float(np.median(np.diff(out["t"])))
        if step > MAX_SAMPLE_PERIOD:
            raise ParameterError(f"{where}: column t steps {step:.4g} s a sample ({1 / step:.3g} Hz): the rig's "
                                 f"experiments are logged at {1 / MAX_SAMPLE_PERIOD:.0f} Hz or faster (the seed's at 1 "
                                 "kHz, a logger's at 500 Hz): a time in ms headed [s]?")
    if kind == "frf" and "e" in out:
        # the loop makes u = w + K e (K > 0, the controller's gain): with u and w swapped,
        # or e of the other sign, u - w falls as e rises
        du, e = out["u"] - out["w"], out["e"]
        if np.std(du) > 0 and np.std(e) > 0:
            c = float(np.corrcoef(e, du)[0, 1])
            if c < -0.5:
                raise ParameterError(f"{where}: u - w falls as e rises (correlation {c:.2f}), where the loop makes "
                                     "u = w + K e with K > 0: the columns u and w swapped, or e written as y - r?")
    if rig is not None and actuator is not None and kind in ("frf", "breakaway"):
        rated = rig.actuator(actuator).valve.rated_current
        for c in ("w", "u") if kind == "frf" else ("i",):
            peak = float(np.max(np.abs(out[c])))
            if peak > CURRENT_MARGIN * rated:
                raise ParameterError(f"{where}: column {c} reaches {peak:.4g} A, {peak / rated:.0f} times the {actuator} "
                                     f"valve's rated {rated * 1e3:.4g} mA (the controller clips at the rated current): "
                                     "a current in mA written as A?")
    if rig is not None and actuator is not None:
        other = "tilt" if actuator == "horizontal" else "horizontal"
        for c, which in _POSITIONS[kind]:
            if c not in out:
                continue
            name = (actuator, other)[which]
            stroke = rig.actuator(name).cylinder.stroke
            lo, hi = float(out[c].min()), float(out[c].max())
            margin = STROKE_MARGIN * stroke + 0.005
            if lo < -margin or hi > stroke + margin:
                raise ParameterError(f"{where}: column {c} (the {name} piston) runs from {lo * 1e3:.4g} to "
                                     f"{hi * 1e3:.4g} mm, outside its stroke [0, {stroke * 1e3:.4g}] mm: a wrong "
                                     "column or unit (mm written as m?), or a logger's offset to remove")
            d = np.diff(out[c])
            jump = np.abs(d)
            k = int(np.argmax(jump))
            # beyond a tenth of the stroke and far beyond the record's own sample-to-sample
            # scatter (a noisy sensor's steps, robustly: 20 median absolute deviations)
            med = float(np.median(d))
            scatter = 1.4826 * float(np.median(np.abs(d - med)))
            if jump[k] > max(JUMP_FRACTION * stroke, 20.0 * scatter + abs(med)):
                t = out.get("t")
                at = f" between t = {t[k]:.6g} and {t[k + 1]:.6g} s" if t is not None else ""
                raise ParameterError(f"{where}: column {c} (the {name} piston) jumps by {jump[k] * 1e3:.4g} mm in one "
                                     f"sample (samples {k + 1} and {k + 2}{at}, counting from 1), more than "
                                     f"{JUMP_FRACTION:.0%} of its {stroke * 1e3:.4g} mm stroke: a record must be one "
                                     "continuous run (records joined end to end? a glitch of the logger?)")
    return out


def _check_dp_unit(kind: str, actuator: str, act, cols) -> None:
    """A record whose |dp| never reaches a tenth of what the seals alone need to move (the
    rig's Coulomb force over the piston area) is a unit slip (bar or kPa headed [Pa]):
    its pistons moved, so the pressure that moved them must be in it. Refused, named so,
    before an estimate of negative friction sends the user to the signs."""
    peak, seal = float(np.max(np.abs(cols["dp"]))), act.friction.coulomb / act.cylinder.area
    if seal > 0 and peak < 0.1 * seal:
        raise ParameterError(f"the {kind} record of the {actuator} actuator has |dp| at most {peak:.3g} Pa, where "
                             f"the {actuator} seals alone need {seal / 1e5:.3g} bar to move (the rig's "
                             f"{actuator}.friction.coulomb over its area): a pressure in bar or kPa headed [Pa]? "
                             "(check the record's dp unit)")


#: how far past the most the rig can hold across a piston (the supply in one chamber, the
#: cavitation floor in the other) a sample of |dp| in a friction or breakaway record may lie:
#: the pressure sensors' error (2 %, reconstructed: a data sheet's accuracy with margin);
#: beyond, a sample is a glitch or another unit
SUPPLY_PEAK_MARGIN = 1.02


def _check_dp_supply(kind: str, actuator: str, rig, cols) -> None:
    """A friction or breakaway record whose |dp| stays beyond what the supply gives
    (Ps - Pr) over more than a twentieth of it cannot come from the rig: a pressure in
    another unit, or another rig's supply; and no sample may pass what the rig can hold
    across a piston at all (Ps less the cavitation floor, with the sensors' error). The flow record's check is its own,
    on the load pressure its estimate finds."""
    span = rig.supply.pressure - rig.supply.return_pressure
    dp = np.abs(cols["dp"])
    high, peak = float(np.percentile(dp, 95)), float(np.max(dp))
    if high > span:
        raise ParameterError(f"the {kind} record of the {actuator} actuator has |dp| above {high / 1e5:.4g} bar over a "
                             f"twentieth of it (peak {peak / 1e5:.4g} bar), beyond what the supply gives "
                             f"(supply.pressure - supply.return_pressure = {span / 1e5:.4g} bar): no friction "
                             "follows from it (check the record's dp unit, or the rig's supply.pressure)")
    most = SUPPLY_PEAK_MARGIN * (rig.supply.pressure - rig.supply.cavitation_pressure)
    if peak > most:
        over = dp > most
        raise ParameterError(f"the {kind} record of the {actuator} actuator has {int(np.count_nonzero(over))} "
                             f"sample(s) of |dp| up to {peak / 1e5:.4g} bar (the first at t = "
                             f"{float(cols['t'][np.argmax(over)]):.6g} s), more than the supply in one chamber and the "
                             f"cavitation floor in the other can make ({most / 1e5:.4g} bar with the sensors' "
                             f"{SUPPLY_PEAK_MARGIN - 1:.0%}): glitches in the logger, or another unit? remove those "
                             "samples")


def check_simulated_hold(rig, hold, option: str = "hold", with_what: str = "a simulated record",
                         how: str = "set controller.sample_time", shown: str | None = None) -> None:
    """A declared controller hold [s] on a simulated FRF record must be the hold its
    controller ran with (controller.sample_time): the fit takes that one, and a hold
    declares a measured record's. `option`, `with_what` and `how` (a template with
    ``{ms}``) word the refusal for the caller (the CLI names --hold and --set); `shown`,
    the hold as given (default in ms). The way to simulate that hold is given only when
    the rig allows it as its controller's period."""
    if hold is None:
        return
    own = float(rig.controller.sample_time)
    if not math.isclose(float(hold), own, rel_tol=1e-6):
        from ..rig import field_specs
        ms = f"{float(hold) * 1e3:.6g}"
        spec = field_specs()["controller.sample_time"]
        try:
            spec.check(float(hold))
            rig.with_overrides({"controller.sample_time": float(hold)}, source="check")
            way = f"to simulate one of {ms} ms, {how.format(ms=ms)}"
        except ParameterError as exc:
            way = f"the rig cannot simulate that period ({exc})"
        raise ParameterError(f"{option} {shown or ms + ' ms'} with {with_what}: its controller held for "
                             f"{own * 1e3:.6g} ms (controller.sample_time), which the fit takes; {option} declares "
                             f"a measured record's; {way}")


def identify_record(rig, kind: str, actuator: str, data: Mapping[str, Any], *, simulated: bool = False,
                    delay=None, fit_valve: bool = False, hold: float | None = None, at=None) -> IdentifyResult:
    """Estimate rig parameters from one record (SI columns, see ``COLUMNS``).

    Parameters
    ----------
    rig : Rig
        the rig file's model: masses, volumes, leakage, the valve's datasheet values.
    kind : {"frf", "friction", "breakaway", "flow"}
    actuator : {"horizontal", "tilt"}
    data : dict of arrays
        the record (SI); a virtual experiment's output works as is.
    simulated : bool
        the record is the model's own virtual experiment: the model's values are given
        beside the estimates.
    delay, fit_valve, hold, at :
        FRF only: a pure delay [s] or "estimate", fit the valve's natural frequency, the
        hold time [s] (default: the record's sample time), the pose ``(xp, xm)`` [m]
        (default: from the record).
    """
    from . import (frf_model_values, identify_breakaway, identify_flow, identify_frf, identify_friction)
    from .._args import require_rig
    require_rig(rig)
    if not isinstance(data, Mapping):
        raise ParameterError(f"data = {data!r:.60} must be a record: a mapping of column names to arrays (SI)")
    _kind(kind)
    act = rig.actuator(actuator)
    if kind != "frf" and (delay is not None or fit_valve or hold is not None or at is not None):
        raise ParameterError(f"delay, fit_valve, hold and at apply to the FRF, not to a {kind} record")
    cols = check_record(kind, data, rig=rig, actuator=actuator)
    ests, model = [], None
    if kind == "frf" and simulated:
        check_simulated_hold(rig, hold)
    if kind == "frf":
        res = identify_frf(rig, cols, actuator, pose=at, delay=delay, fit_valve=fit_valve, hold=hold)
        warnings = list(res["warnings"])
        if simulated:
            model = frf_model_values(rig, actuator, res)
            model["bulk_modulus_Pa"] = rig.supply.bulk_modulus
        ests.append(Estimate("supply.bulk_modulus", res["bulk_modulus_Pa"], tuple(res["bulk_modulus_ci_Pa"]),
                             f"identified: closed-loop FRF of the {actuator} actuator, (4.6) at "
                             f"xp = {res['pose_m'][0] * 1e3:.0f} mm, xm = {res['pose_m'][1] * 1e3:.0f} mm",
                             rig.supply.bulk_modulus if simulated else None, _frf_caveat(rig, res)))
    elif kind == "friction":
        _check_dp_unit(kind, actuator, act, cols)
        _check_dp_supply(kind, actuator, rig, cols)
        res = identify_friction(rig, cols, actuator)
        warnings = list(res.get("warnings", []))
        fr = act.friction
        if simulated:
            model = {"coulomb_N": fr.coulomb, "viscous_N_s_m": fr.viscous}
        ests += [Estimate(f"{actuator}.friction.coulomb", res["coulomb_N"], tuple(res["coulomb_ci_N"]),
                          "identified: constant-velocity runs (4.8)", fr.coulomb if simulated else None),
                 Estimate(f"{actuator}.friction.viscous", res["viscous_N_s_m"], tuple(res["viscous_ci_N_s_m"]),
                          "identified: constant-velocity runs (4.13)", fr.viscous if simulated else None)]
    elif kind == "breakaway":
        _check_dp_unit(kind, actuator, act, cols)
        _check_dp_supply(kind, actuator, rig, cols)
        res = identify_breakaway(rig, cols, actuator)
        warnings = list(res.get("warnings", []))
        if simulated:
            model = {"coulomb_N": act.friction.coulomb}
        from .estimators import BREAKAWAY_METHOD_ERROR
        holds = f"the record's noise and the method's own error ({100 * BREAKAWAY_METHOD_ERROR:g} %)"
        if res.get("quantisation_shift_N"):
            holds += (f", widened by the most the positions' {res['quantum_m'] * 1e3:.3g} mm steps can shift the "
                      "estimate")
        caveat = None
        if act.friction.stribeck_force > 0:
            caveat = (f"the rig file gives the {actuator} actuator a Stribeck (static) friction of "
                      f"{act.friction.stribeck_force:.4g} N: a breakaway test measures the force it breaks away at, "
                      "the Coulomb level with what of the Stribeck term its sliding band still holds, not the Coulomb "
                      "level alone (the constant-speed runs give that)")
        ests.append(Estimate(f"{actuator}.friction.coulomb", res["coulomb_N"], tuple(res["coulomb_ci_N"]),
                             "identified: slow-ramp breakaway tests (4.8)",
                             act.friction.coulomb if simulated else None, caveat, holds=holds))
    else:
        res = identify_flow(rig, cols, actuator)
        warnings = list(res.get("warnings", []))
        span = rig.supply.pressure - rig.supply.return_pressure
        pl = float(res["load_pressure_Pa"])
        if not abs(pl) < span:
            raise ParameterError(f"the flow record of the {actuator} actuator moves against a load pressure of "
                                 f"{pl / 1e5:.4g} bar, beyond what the supply gives ({span / 1e5:.4g} bar): no flow "
                                 "gain follows from it (check the record's dp unit, or the rig's supply.pressure)")
        # the load the actuator carries at the record's position, wherever the other one is:
        # a load pressure a hundredth of the least of it is a unit slip, not a measurement
        from ..statics import static_forces
        k = 0 if actuator == "horizontal" else 1
        x = float(np.clip(np.median(cols["x"]), 0.0, act.cylinder.stroke))
        other = np.linspace(0.0, (rig.horizontal, rig.tilt)[1 - k].cylinder.stroke, 41)
        f = static_forces(rig, *((np.full_like(other, x), other) if k == 0 else (other, np.full_like(other, x))))[k]
        least = float(np.min(np.abs(f))) / act.cylinder.area
        if least > 0.1 * span and abs(pl) < 0.01 * least:
            raise ParameterError(f"the flow record of the {actuator} actuator moves against a load pressure of "
                                 f"{pl:.3g} Pa, where the {actuator} cylinder carries at least {least / 1e5:.3g} bar "
                                 "at this position (the beam's weight, wherever the other actuator is): a pressure "
                                 "in bar headed [Pa]? (check the record's dp unit)")
        # the same load has one sign at every pose: a load pressure of the other sign, beyond
        # what the seals' friction at the run's speed could give, is p1 and p2 swapped
        seals = (act.friction.coulomb + act.friction.viscous * abs(float(res["max_velocity_m_s"]))) / act.cylinder.area
        if least > max(0.1 * span, seals) and (np.all(f > 0) or np.all(f < 0)) and pl * np.sign(f[0]) < 0:
            raise ParameterError(f"the flow record of the {actuator} actuator moves against a load pressure of "
                                 f"{pl / 1e5:.3g} bar, where the {actuator} cylinder carries {least / 1e5:.3g} bar or more "
                                 f"of the other sign at this position (the beam's weight; the seals give at most "
                                 f"{seals / 1e5:.2g} bar at its speed): dp logged as p2 - p1? (dp is p1 - p2)")
        # where the static load passes through zero (the horizontal), the seals still need
        # their Coulomb force to move: a record whose dp never reaches a tenth of it
        # (the valve opening, the piston accelerating, running) is a unit slip too
        _check_dp_unit(kind, actuator, act, cols)
        if simulated:
            model = {"nominal_flow_m3_s": act.valve.nominal_flow}
        ests.append(Estimate(f"{actuator}.valve.nominal_flow", res["nominal_flow_m3_s"],
                             tuple(res["nominal_flow_ci_m3_s"]),
                             "identified: maximum velocity at full opening (4.2)",
                             act.valve.nominal_flow if simulated else None))
    from ..rig import field_specs
    specs = field_specs()
    for e in ests:
        if not (np.isfinite(e.value) and e.value > 0):
            raise ParameterError(f"the {kind} record of the {actuator} actuator gives {e.parameter} = "
                                 f"{e.value:.6g}: not a physical value, nothing is written")
        spec = specs.get(e.parameter)
        if spec is not None:
            try:
                spec.check(e.value)
            except ParameterError as exc:
                raise ParameterError(f"the {kind} record of the {actuator} actuator gives an estimate outside the "
                                     f"parameter's range: {exc}") from None
        before = rig.get(e.parameter)
        if isinstance(before, (int, float)) and before > 0 and not 1 / FAR_FACTOR <= e.value / before <= FAR_FACTOR:
            # a finding, or the record of the other actuator (the records carry no name)
            from .. import units
            unit = "GPa" if e.parameter == "supply.bulk_modulus" else (spec.edge if spec is not None else "")
            shown = (lambda v: f"{units.from_si(v, unit):.4g} {unit}") if unit else (lambda v: f"{v:.4g}")
            warnings.append(f"{e.parameter} = {shown(e.value)} is {e.value / before:.3g} times the rig file's "
                            + (f"{shown(before)}, from a record simulated on that very rig: the estimate does not "
                               "hold at this record's noise (raise the SNR), and is no value to write to a rig file"
                               if simulated else
                               f"{shown(before)}: if the rig is right, this is the record of another actuator or "
                               "experiment (check the file's name)"))
    return IdentifyResult(kind, actuator, res, ests, model, warnings, cols)


@dataclass
class IdentifyAllResult:
    """Every experiment's result and the combined estimates: the bulk modulus the mean
    of the FRF estimates weighted by their intervals (the seed's 4.2.2 took the plain
    mean), Coulomb friction from the breakaway tests (4.8) where
    both they and constant-speed runs gave one, viscous friction from constant speed."""

    results: dict
    estimates: list
    skipped: list
    notes: list = field(default_factory=list)      # what the combination found (estimates that disagree)

    def table(self) -> list:
        """Rows ``{parameter, estimate, ci95, source[, model, error_pct]}`` (SI)."""
        return [e.as_dict() for e in self.estimates]

    def to_overrides(self) -> dict:
        return _overrides(self.estimates)

    def spread_entries(self, label: str = "all experiments") -> dict:
        return _spreads(self.estimates, label)

    def warnings(self) -> list:
        return [f"{r.actuator} {r.kind}: {w}" for r in self.results.values() for w in r.warnings] + list(self.notes)

    def summary(self) -> dict:
        return {"estimates": self.table(), "skipped": list(self.skipped), "warnings": list(self.notes),
                "results": {k: r.summary() for k, r in self.results.items()}}


def identify_all(rig, records: Mapping, *, simulated: bool = False) -> IdentifyAllResult:
    """Chapter 4 in one go from ``{(kind, actuator): record}`` (any subset).

    Raises ParameterError when `records` is empty: no record, no estimate.
    """
    if not isinstance(records, Mapping):
        raise ParameterError(f"records = {records!r:.60} must be a mapping {{(kind, actuator): record}}")
    if not records:
        raise ParameterError("identify all: no records (give the folder that holds "
                             "{frf,friction,breakaway,flow}_{horizontal,tilt}.csv)")
    for key in records:
        if not (isinstance(key, tuple) and len(key) == 2 and key[0] in KINDS and key[1] in ("horizontal", "tilt")):
            raise ParameterError(f"records key {key!r:.40} must be a pair (kind, actuator): kind one of "
                                 f"{', '.join(KINDS)}, actuator 'horizontal' or 'tilt'")
    order = sorted(records, key=lambda ka: (("horizontal", "tilt").index(ka[1]), KINDS.index(ka[0])))
    results, merged, e_frf, notes = {}, {}, [], []
    for kind, act in order:
        try:
            r = identify_record(rig, kind, act, records[(kind, act)], simulated=simulated)
        except ParameterError as exc:
            err = ParameterError(f"the {kind} record of the {act} actuator: {exc}")
            err.record = (kind, act)          # which record: the CLI names its file
            err.sample = getattr(exc, "sample", None)
            raise err from None
        results[f"{kind}_{act}"] = r
        for e in r.estimates:
            if kind == "frf":
                e_frf.append((act, e))
            elif not (kind == "friction" and e.parameter in merged and "breakaway" in merged[e.parameter].source):
                if kind == "breakaway" and e.parameter in merged:
                    if e.caveat:              # a Stribeck rig: the runs' Coulomb level stands
                        notes.append(f"{e.parameter}: the constant-speed runs' value is kept, not the breakaway "
                                     f"test's {e.value:.4g} N: {e.caveat}")
                        continue
                    e = _against_friction_runs(e, merged[e.parameter], notes)
                merged[e.parameter] = e        # breakaway (after friction) sets the Coulomb friction
    if e_frf:
        # the seed took the plain mean of its two estimates (4.2.2); weighting each by its
        # interval keeps the better-determined one from being spoilt by the other
        E, hE, scale = _weighted_mean([e for _, e in e_frf])
        acts = ", ".join(sorted({k.split("_")[1] for k in results if k.startswith("frf_")}))
        how = "weighted by their intervals"
        if scale > 1.0:
            # estimates further apart than their intervals allow: something neither interval
            # holds (a one-mode fit at a coupled pose, a linearisation the record does not
            # follow) differs between them; the interval takes the scatter (the Particle
            # Data Group's scale factor), and says so
            shown = ", ".join(f"{a} {e.value / 1e9:.4g} GPa [{e.ci[0] / 1e9:.4g}, {e.ci[1] / 1e9:.4g}]"
                              for a, e in e_frf)
            notes.append(f"supply.bulk_modulus: the FRF estimates disagree beyond their intervals ({shown}): "
                         f"the combined interval is widened {scale:.3g} times to their scatter (the PDG scale "
                         "factor), and the fits' own warnings say what each record does not follow")
            how += f", the interval widened {scale:.3g} times to their scatter"
        # the caveats of the estimates stand unless their scatter widened the interval
        left = [f"{a}: {e.caveat}" for a, e in e_frf if e.caveat] if scale <= 1.0 else []
        merged["supply.bulk_modulus"] = Estimate(
            "supply.bulk_modulus", E, (E - hE, E + hE),
            f"identified: mean of the closed-loop FRF estimates of {acts}, {how} (4.6)",
            rig.supply.bulk_modulus if simulated else None, "; ".join(left) or None,
            "the records' noise" if scale <= 1.0 else "the records' noise, widened to the estimates' scatter")
    skipped = [f"{k} {a}" for k in KINDS for a in ("horizontal", "tilt") if (k, a) not in records]
    ordered = sorted(merged.values(), key=lambda e: e.parameter)
    return IdentifyAllResult(results, ordered, skipped, notes)


def _against_friction_runs(brk: Estimate, runs: Estimate, notes: list) -> Estimate:
    """The breakaway tests' Coulomb friction, which the combination takes, held against the
    constant-speed runs' estimate of the same parameter: where the two intervals do not
    overlap, something one of the records does not follow (another actuator's record, a
    seal that changed between them) is in them, so the interval is widened to cover both
    and the note says so; the runs' viscous friction was fitted with their own Fc."""
    if brk.ci[0] <= runs.ci[1] and runs.ci[0] <= brk.ci[1]:
        return brk
    notes.append(f"{brk.parameter}: the breakaway tests give {brk.value:.4g} N [{brk.ci[0]:.4g}, {brk.ci[1]:.4g}] and "
                 f"the constant-speed runs {runs.value:.4g} N [{runs.ci[0]:.4g}, {runs.ci[1]:.4g}], beyond their "
                 "intervals: the breakaway value is kept, its interval widened to cover both (the viscous friction "
                 "was fitted with the runs' own Fc; check that both records are of this actuator and rig)")
    lo, hi = min(brk.ci[0], runs.ci[0]), max(brk.ci[1], runs.ci[1])
    return Estimate(brk.parameter, brk.value, (lo, hi), brk.source + ", the interval widened to cover the "
                    "constant-speed runs' estimate, which disagrees", brk.model,
                    holds="the record's noise, widened to cover the constant-speed runs' estimate")


#: the 97.5 % quantile of the normal distribution: a 95 % half-width in standard errors
_Z95 = 1.959963984540054


def _weighted_mean(estimates) -> tuple[float, float, float]:
    """``(mean, 95 % half-width, scale)`` of estimates weighted by their intervals. Where
    they scatter more than their intervals allow (chi-square over n - 1 degrees of
    freedom above 1), the half-width is widened by the root of that ratio, the Particle
    Data Group's scale factor (Review of Particle Physics, Introduction 5.2.2), and
    `scale` says by how much (1 where they agree)."""
    vals = np.array([e.value for e in estimates], float)
    half = np.array([max((e.ci[1] - e.ci[0]) / 2, 1e-12 * abs(e.value)) for e in estimates])
    wts = 1.0 / half ** 2
    mean = float(np.sum(wts * vals) / np.sum(wts))
    h = float(1.0 / np.sqrt(np.sum(wts)))
    scale = 1.0
    if len(vals) > 1:
        chi2 = float(np.sum(wts * (vals - mean) ** 2)) * _Z95 ** 2     # half-widths are 1.96 standard errors
        scale = max(1.0, float(np.sqrt(chi2 / (len(vals) - 1))))
    return mean, h * scale, scale
