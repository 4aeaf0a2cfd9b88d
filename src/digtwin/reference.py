"""Reference trajectories for the closed loop: piston positions (and, where known,
velocities and accelerations) on a uniform time grid.

A :class:`Reference` is what the simulator's compiled kernel reads: a table of
``(xp, xm, vp, vm, ap, am, wh, wt)`` rows at ``t0 + k dt``, linearly
interpolated and held at the last row after its end. ``wh, wt`` are currents
[A] added to the controller's output before the valves: the injection point of
the seed's closed-loop FRF measurement (4.1), or an open-loop command. Build one from arrays
(:meth:`Reference.from_arrays`), from a step (:meth:`Reference.step`), or from any
object with a ``sample(rate)`` method returning ``t, xp, xm, vp, vm, ap, am``
(the planner's trajectories).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError, ParameterTypeError, sample_error
from .units import show_outside

__all__ = ["Reference", "as_reference", "dig_like", "DIG_LIKE_POINTS"]

#: end-effector points (x, y) [m] of a dig-like cycle in the default rig's workspace:
#: start, down to the ground, along it, up, back (the shape of the seed's figure 3.7)
_COLUMNS = ("xp", "xm", "vp", "vm", "ap", "am", "wh", "wt")

DIG_LIKE_POINTS = ((0.75, 0.0), (0.80, -0.25), (1.00, -0.28), (1.05, -0.10), (0.75, 0.0))


#: stamps within this fraction of a step of an even grid are taken as that grid
SNAP = 1e-3


def _shown(table) -> str:
    return f"an array of shape {table.shape} ({table.dtype})" if isinstance(table, np.ndarray) else f"{table!r:.40}"


@dataclass(frozen=True)
class Reference:
    """Piston references on a uniform grid (SI).

    ``table`` has shape (n, 8): xp, xm [m], vp, vm [m/s], ap, am [m/s^2], wh, wt [A].
    """

    t0: float
    dt: float
    table: np.ndarray
    #: what the resampling did that the run should say (a gap bridged by a straight line)
    notes: tuple = ()

    def __post_init__(self):
        from ._args import real
        object.__setattr__(self, "t0", real(self.t0, "Reference t0", "s"))
        object.__setattr__(self, "dt", real(self.dt, "Reference dt", "s", 0.0, None, open_lo=True))
        table = self.table
        if not (isinstance(table, np.ndarray) and table.ndim == 2 and table.shape[1] == 8 and table.shape[0] >= 1
                and table.dtype.kind in "iuf"):
            raise ParameterTypeError(f"Reference table = {_shown(table)} must be an (n, 8) array of numbers: xp, xm "
                                     "[m], vp, vm [m/s], ap, am [m/s^2], wh, wt [A]")

    @property
    def t(self) -> np.ndarray:
        """Sample times [s]."""
        return self.t0 + self.dt * np.arange(self.table.shape[0])

    @property
    def duration(self) -> float:
        """Time span of the table [s]."""
        return self.dt * (self.table.shape[0] - 1)

    def at(self, t):
        """Rows at times `t` (linear interpolation, held at the ends), shape (..., 8)."""
        t = np.asarray(t, float)
        idx = np.clip((t - self.t0) / self.dt, 0.0, self.table.shape[0] - 1.0)
        i = np.minimum(np.floor(idx).astype(int), self.table.shape[0] - 2)
        w = (idx - i)[..., None]
        return self.table[i] * (1.0 - w) + self.table[i + 1] * w

    def validate(self, rig) -> "Reference":
        """Check the table (finite, at least two rows, positions within the strokes);
        returns self. Raises ParameterError."""
        tab = self.table
        if tab.ndim != 2 or tab.shape[0] < 2 or tab.shape[1] != 8:
            raise ParameterError(f"reference table has shape {tab.shape}: (n >= 2, 8) is needed")
        if not (np.isfinite(self.dt) and self.dt > 0 and np.isfinite(self.t0)):
            raise ParameterError(f"reference t0 = {self.t0!r} s, dt = {self.dt!r} s: need finite, dt > 0")
        bad = ~np.isfinite(tab)
        if bad.any():
            row, col = np.argwhere(bad)[0]
            raise sample_error(f"reference column {_COLUMNS[col]} is not finite at {{sample}}", row)
        for k, (name, stroke) in enumerate((("xp", rig.horizontal.cylinder.stroke),
                                            ("xm", rig.tilt.cylinder.stroke))):
            a = tab[:, k]
            if a.min() < 0.0 or a.max() > stroke:
                row = int(np.flatnonzero((a < 0.0) | (a > stroke))[0])
                v, lo, hi = show_outside(float(a[row]), 0.0, stroke)
                raise sample_error(f"reference column {name} = {v} m at {{sample}} "
                                   f"(t = {self.t0 + row * self.dt:.6g} s) is outside the stroke [{lo}, {hi}] m", row)
        return self

    @classmethod
    def from_arrays(cls, rig, t, xp, xm, vp=None, vm=None, ap=None, am=None, wh=None, wt=None,
                    *, dt=None):
        """Validate and resample arrays of a reference onto a uniform grid.

        Velocities and accelerations default to finite differences of the
        positions, the injected currents `wh`, `wt` [A] to zero. `dt` defaults to
        the median spacing of `t` for evenly spaced rows; uneven rows (knots) are resampled
        at the rig's controller period where that is finer, so no row falls between grid
        points. The grid covers the last row (holding it less than a step past it).

        Raises ParameterError on NaN, a non-increasing time column, fewer than two
        samples, positions outside the strokes, or velocities or accelerations given
        that their positions contradict: a column in other units
        than its header says (mm as m, a time in ms) moves the piston by a thousand
        times what its rate integrates to. Rates that are zero throughout are taken
        only where their positions hold, or step in a few samples (a step reference).
        """
        from ._args import real, real_array, require_rig
        require_rig(rig)
        t = real_array(t, "reference t", "s")
        if xp is None or xm is None:
            raise ParameterError("a reference needs xp and xm (the piston positions [m])")
        if dt is not None:
            dt = real(dt, "dt", "s", 0.0, None, open_lo=True)
        units_of = {"xp": "m", "xm": "m", "vp": "m/s", "vm": "m/s", "ap": "m/s^2", "am": "m/s^2", "wh": "A", "wt": "A"}
        cols = {k: (None if v is None else real_array(v, f"reference column {k}", units_of[k]))
                for k, v in (("xp", xp), ("xm", xm), ("vp", vp), ("vm", vm), ("ap", ap), ("am", am), ("wh", wh),
                             ("wt", wt))}
        if t.ndim != 1:
            raise ParameterError(f"reference time column has the shape {t.shape}: give a 1-D array of times [s]"
                                 + (" (a column vector: ravel it)" if t.ndim == 2 and 1 in t.shape else ""))
        if t.size < 2:
            raise ParameterError(f"reference time column has {t.size} samples: at least 2 are needed")
        arrays = {}
        for name, col in cols.items():
            if col is None:
                continue
            a = np.asarray(col, float)
            if a.shape != t.shape:
                raise ParameterError(f"reference column {name} has {a.size} samples, the time column {t.size}"
                                     if a.ndim == 1 else f"reference column {name} has the shape {a.shape}: give a "
                                     f"1-D array of {t.size} samples, as the time column")
            arrays[name] = a
        for name, a in {"t": t, **arrays}.items():
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                raise sample_error(f"reference column {name} = {float(a[bad[0]])!r} is not finite at {{sample}}"
                                   + (f" (t = {t[bad[0]]:g} s)" if name != "t" else ""), bad[0])
        dts = np.diff(t)
        bad = np.flatnonzero(dts <= 0)
        if bad.size:
            raise sample_error(f"reference time column is not increasing at {{sample}}: "
                               f"t = {t[bad[0]]:.9g} then {t[bad[0] + 1]:.9g} s", bad[0] + 1)
        for name, stroke in (("xp", rig.horizontal.cylinder.stroke), ("xm", rig.tilt.cylinder.stroke)):
            a = arrays[name]
            bad = np.flatnonzero((a < 0.0) | (a > stroke))
            if bad.size:
                v, lo, hi = show_outside(float(a[bad[0]]), 0.0, stroke)
                raise sample_error(f"reference column {name} = {v} m at {{sample}} "
                                   f"(t = {t[bad[0]]:.6g} s) is outside the stroke [{lo}, {hi}] m", bad[0])
        for xn, vn, un in (("xp", "vp", "m"), ("xm", "vm", "m"), ("vp", "ap", "m/s"), ("vm", "am", "m/s")):
            if vn in arrays and xn in arrays and (np.any(arrays[vn] != 0.0) or _moves(arrays[xn])):
                _check_rate(t, arrays[xn], arrays[vn], xn, vn, un)      # (zero rates: a step's, held)
        if dt is None:
            dt = float(np.median(dts))
            span_step = float(t[-1] - t[0]) / (t.size - 1)
            if np.max(np.abs(t - (t[0] + span_step * np.arange(t.size)))) <= SNAP * span_step:
                # stamps on an even grid: its step is the span's share, not the median of
                # rounded differences (a float32 logger's 1 ms read as 0.99998713 ms)
                dt = span_step
            # the shortest decimal within a millionth (a logger's 0.01 s step, read back from
            # single-precision stamps as 0.0099999905)
            dt = next((v for v in (float(f"{dt:.{p}g}") for p in range(1, 16)) if abs(v - dt) <= 1e-6 * dt), dt)
            fine = rig.controller.sample_time or 1e-3      # a continuous controller: 1 ms
            # stamps within a thousandth of a step of an even grid are that grid (an epoch's
            # 1.7e9 s in a double, a single-precision logger's), as a record's are
            uneven = np.max(np.abs(dts - dt)) > SNAP * dt
            if uneven and (dt > fine or (t[-1] - t[0]) / dt > 10 * t.size):
                # uneven rows (knots): a grid of their median step would pass between some of
                # them, or (a dense burst among knots) fill the whole span at the burst's step;
                # the controller's period keeps each row within a sample of where it was
                dt = float(fine)
        if not (np.isfinite(dt) and dt > 0):
            raise ParameterError(f"reference sample spacing dt = {dt!r} s must be > 0")
        from .budget import check_allocation
        check_allocation((t[-1] - t[0]) / dt + 1, 10, f"the reference ({t[-1] - t[0]:.4g} s resampled every {dt:.3g} s)",
                         "give a reference with fewer, evenly spaced rows")
        n = int(np.floor((t[-1] - t[0]) / dt + SNAP)) + 1
        if n < 2:
            # (checked before the grid is stretched to cover the last row: a 10 s dt on a 1.7 s
            # reference would otherwise run 10 s)
            raise ParameterError(f"reference sample spacing dt = {dt:g} s is longer than the reference "
                                 f"({t[-1] - t[0]:g} s): give a dt that fits at least twice")
        if t[0] + dt * (n - 1) < t[-1] - SNAP * dt:
            n += 1      # the grid covers the last row (held past it by less than a step), never cuts it
        tu = t[0] + dt * np.arange(n)
        uniform = tu.size == t.size and np.allclose(tu, t, rtol=0, atol=SNAP * dt)
        notes = ()
        step = float(np.median(dts))
        if not uniform and np.median(np.abs(dts - step)) <= 0.1 * step and np.max(dts) > 10 * step:
            # an evenly sampled reference (a logger's jitter aside) with rows missing: the run
            # follows a straight line across the gap, a path the file does not hold
            gaps = np.flatnonzero(dts > 10 * step)
            g = int(gaps[np.argmax(dts[gaps])])
            notes = (f"the reference has {gaps.size} gap(s) longer than 10 of its {step:.3g} s steps, the longest "
                     f"{dts[g]:.4g} s from t = {t[g]:.6g} s: bridged by a straight line (rows missing?)",)

        def resample(a):
            return a.copy() if uniform else np.interp(tu, t, a)

        table = np.zeros((n, 8))
        table[:, 0] = resample(arrays["xp"])
        table[:, 1] = resample(arrays["xm"])
        for k, vname in enumerate(("vp", "vm")):
            v = arrays.get(vname)
            table[:, 2 + k] = resample(v) if v is not None else np.gradient(table[:, k], dt)
        for k, aname in enumerate(("ap", "am")):
            a = arrays.get(aname)
            table[:, 4 + k] = resample(a) if a is not None else np.gradient(table[:, 2 + k], dt)
        for k, wname in enumerate(("wh", "wt")):
            w = arrays.get(wname)
            if w is not None:
                table[:, 6 + k] = resample(w)
        return cls(float(t[0]), float(dt), table, notes)

    @classmethod
    def step(cls, rig, *, xp0, xm0, xp1=None, xm1=None, t_step=0.1, duration=2.0, dt=1e-3):
        """A step of the piston references at ``t_step`` from (xp0, xm0) to (xp1, xm1)."""
        from ._args import real
        from .budget import check_allocation
        dt = real(dt, "dt", "s", 0.0, None, open_lo=True)
        duration = real(duration, "duration", "s", 0.0, None, open_lo=True)
        t_step = real(t_step, "t_step", "s", 0.0, duration)
        xp0, xm0 = real(xp0, "xp0", "m"), real(xm0, "xm0", "m")
        xp1 = xp0 if xp1 is None else real(xp1, "xp1", "m")
        xm1 = xm0 if xm1 is None else real(xm1, "xm1", "m")
        if (xp1 != xp0 or xm1 != xm0) and not 0.0 < t_step <= duration - dt * (1 - 1e-9):
            # a run starts at rest where its reference starts: a step at the first sample
            # is a run at the target, one at the last a run that never sees it (the step
            # lands on the first sample at or after t_step: 0.0006 s on 1 ms samples at 1 ms)
            first = t_step <= 0.0
            raise ParameterError(f"t_step = {t_step:g} s: a step at the {'first' if first else 'last'} sample "
                                 f"{'starts the run at its target' if first else 'comes as the run ends'}, so "
                                 f"nothing steps: give t_step in (0, {duration - dt:g}] s (after the start, at the "
                                 "latest duration - dt)")
        check_allocation(duration / dt + 1, 10, f"a {duration:.4g} s step reference every {dt:g} s",
                         "shorten the run (--duration) or lengthen dt")
        t = np.arange(0.0, duration + 0.5 * dt, dt)
        xp = np.where(t < t_step, xp0, xp0 if xp1 is None else xp1)
        xm = np.where(t < t_step, xm0, xm0 if xm1 is None else xm1)
        zero = np.zeros_like(t)
        return cls.from_arrays(rig, t, xp, xm, zero, zero, zero, zero, dt=dt)

    @classmethod
    def point_to_point(cls, rig, pistons, durations, *, dwell=0.0, dt=1e-3):
        """Rest-to-rest moves through piston poses, each a quintic in time (zero
        velocity and acceleration at every pose), with an optional dwell at each.

        Parameters
        ----------
        pistons : sequence of (xp, xm) [m]
        durations : sequence of float [s], one per move (len(pistons) - 1)
        dwell : float [s], rest at each pose after arriving
        """
        from ._args import real, real_array
        pts = real_array(pistons, "pistons", "m")
        durs = real_array(durations, "durations", "s")
        dwell = real(dwell, "dwell", "s", 0.0)
        dt = real(dt, "dt", "s", 0.0, None, open_lo=True)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
            raise ParameterError("pistons must be at least two (xp, xm) poses")
        if durs.shape != (pts.shape[0] - 1,) or not np.all(np.isfinite(durs) & (durs > 0)):
            raise ParameterError(f"durations must be {pts.shape[0] - 1} positive numbers of seconds")
        segs = [(0.0, pts[0], pts[0])] if dwell > 0 else []
        for i, T in enumerate(durs):
            segs.append((T, pts[i], pts[i + 1]))
            if dwell > 0:
                segs.append((dwell, pts[i + 1], pts[i + 1]))
        total = sum(T for T, _, _ in segs)
        from .budget import check_allocation
        check_allocation(total / dt + 1, 14, f"a {total:.4g} s reference every {dt:g} s",
                         "shorten the durations or lengthen dt")
        t = np.arange(0.0, total + 0.5 * dt, dt)
        pos = np.empty((t.size, 2))
        vel = np.zeros((t.size, 2))
        acc = np.zeros((t.size, 2))
        start = 0.0
        pos[:] = pts[-1]
        for T, a, b in segs:
            if T <= 0:
                continue
            m = (t >= start - 1e-12) & (t <= start + T + 1e-12)
            u = (t[m] - start) / T
            s = u ** 3 * (10 - 15 * u + 6 * u * u)
            ds = 30 * u ** 2 * (1 - u) ** 2 / T
            dds = 60 * u * (1 - u) * (1 - 2 * u) / T ** 2
            pos[m] = a + np.outer(s, b - a)
            vel[m] = np.outer(ds, b - a)
            acc[m] = np.outer(dds, b - a)
            start += T
        return cls.from_arrays(rig, t, pos[:, 0], pos[:, 1], vel[:, 0], vel[:, 1], acc[:, 0],
                               acc[:, 1], dt=dt)

    def with_injection(self, wh=None, wt=None):
        """A copy with currents [A] (arrays on this grid) added before the valves."""
        table = self.table.copy()
        for k, w in enumerate((wh, wt)):
            if w is not None:
                w = np.asarray(w, float)
                if w.shape != (table.shape[0],) or not np.all(np.isfinite(w)):
                    raise ParameterError(f"injected current {'wh' if k == 0 else 'wt'} must be a finite "
                                         f"array of {table.shape[0]} samples")
                table[:, 6 + k] = w
        return Reference(self.t0, self.dt, table, self.notes)


#: how far a given rate may integrate from its own column, as a fraction of the larger of
#: the two movements, plus a floor (0.1 mm, or 0.1 mm/s): finite differences or a
#: logger's noise stay far inside; a unit or a column mixed up is off by orders
RATE_TOLERANCE = 0.05


def _moves(x) -> bool:
    """Whether a column changes in more than 1 % of its samples (and more than two):
    a motion, not a hold or a step."""
    d = np.abs(np.diff(x))
    tiny = 1e-9 * max(float(np.ptp(x)), 1e-12)
    return int(np.count_nonzero(d > tiny)) > max(2, 0.01 * d.size)


def _check_rate(t, x, v, xn, vn, unit) -> None:
    """ParameterError when the column `v` is not the rate of `x`: the trapezoidal integral
    of v against the change of x, over the whole reference."""
    moved = x - x[0]
    integ = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))))
    scale = max(float(np.ptp(x)), float(np.max(np.abs(integ))))
    gap = np.abs(integ - moved)
    k = int(np.argmax(gap))
    if gap[k] > RATE_TOLERANCE * scale + 1e-4:
        raise ParameterError(f"reference columns {xn} and {vn} disagree: integrated over t, {vn} changes {xn} by "
                             f"{integ[k]:.4g} {unit} by t = {t[k]:.6g} s, where {xn} changes by {moved[k]:.4g} {unit}: "
                             "check the columns' units (mm written as m? a time in ms?) and names")


def as_reference(rig, reference) -> Reference:
    """Turn a Reference, a planner trajectory (``.sample(rate)``) or a tuple
    ``(t, xp, xm)`` into a validated :class:`Reference`."""
    if isinstance(reference, Reference):
        return reference.validate(rig)
    if hasattr(reference, "sample"):
        s = reference.sample(1000.0)
        # the plan on its whole 1 ms grid: the plan ends at rest, and its last partial step
        # (under 1 ms, a motion below 1e-9 m) is no sample; learned corrections and their
        # plan digests are on this grid
        n = s["t"].size - (s["t"].size > 2 and s["t"][-1] - s["t"][-2] < 1e-3 * (1 - 1e-9))
        return Reference.from_arrays(rig, *(None if s.get(k) is None else s[k][:n]
                                            for k in ("t", "xp", "xm", "vp", "vm", "ap", "am")), dt=1e-3)
    if isinstance(reference, (tuple, list)) and len(reference) >= 3:
        return Reference.from_arrays(rig, *reference)
    raise ParameterTypeError(f"reference = {reference!r:.60} must be a Reference, a trajectory with .sample(rate), "
                             "or (t, xp, xm)")


def dig_like(rig, durations=(5.0, 12.0, 3.0, 16.0), dwell=1.0, points=DIG_LIKE_POINTS) -> Reference:
    """A dig-like cycle of rest-to-rest moves through ``points`` (40 s by default):
    a fixed benchmark and test reference that needs no planner."""
    from .kinematics import backward
    pistons = [backward(rig, x, y) for x, y in points]
    return Reference.point_to_point(rig, pistons, durations, dwell=dwell)
