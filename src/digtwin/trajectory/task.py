"""Tasks: setpoints in Cartesian space and the pistons' limits (seed 5.2.1).

A task is a list of setpoints - each static (zero speed) or dynamic (passed
without stopping), the first and last static - and, per piston, the position
limits (geometric constraints) and the velocity, acceleration and jerk limits
(dynamic constraints). A section runs from one static setpoint to the next.

The file form (TOML, read by :func:`digtwin.load_task`)::

    name = "dig"
    [limits.horizontal]          # any subset; the rest default from the rig
    velocity = { value = 0.04, unit = "m/s" }
    jerk = 2.0                   # bare numbers in SI
    [[setpoints]]
    x = 0.75                     # m (or { value = 750, unit = "mm" })
    y = 0.0
    kind = "static"              # or "dynamic"
    path = "spline"              # the segment arriving here: "spline" or "line"
    blend = "5 mm"               # optional, dynamic setpoints: a corner may be rounded
                                 # within 5 mm (or blend = ... at the top for all of them)
    [soil]                       # optional: the ground and the soil (digtwin.plant.soil)
    ground = -0.20               # m
    density = 1600               # kg/m^3
    cohesion = { value = 5, unit = "kPa" }
    friction_angle = 30          # bare angles in degrees (below 2, give the unit)
    width = 0.10                 # m, the bucket

Default limits (reconstructed; the seed's App. G.1.1 values are lost): positions
within the stroke less the end cushions and a 3 mm margin; velocity 80 % of the
no-load speed qN/A (margin for the load pressure, sqrt(1 - Pl/Ps) ~ 0.94 at the
tilt's static load, and for the P controller's headroom); acceleration the
velocity limit reached in 0.25 s; jerk the acceleration limit reached in 0.1 s,
three periods of the lowest hydraulic mode (~200 rad/s), so that the ramps do
not excite it.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .. import units
from ..units import show_outside
from ..errors import ParameterError, UnreachableError
from ..statics import supply_speed_factor

__all__ = ["Setpoint", "Limits", "Task", "default_limits", "task_from_dict", "task_from_setpoints", "task_to_dict",
           "setpoint_number", "VELOCITY_MARGIN", "RISE_TIME", "JERK_RISE_TIME", "POSITION_MARGIN"]

#: fraction of the no-load speed qN/A used as the default velocity limit
VELOCITY_MARGIN = 0.8
#: time to reach the velocity limit at the default acceleration limit [s]
RISE_TIME = 0.25
#: time to reach the acceleration limit at the default jerk limit [s]: three periods of the
#: lowest hydraulic mode (about 200 rad/s, 31 ms), so the ramps do not excite it
JERK_RISE_TIME = 0.1
#: margin inside the cushions of the default position limits [m]
POSITION_MARGIN = 0.003

_AXES = ("horizontal", "tilt")
_LIMIT_UNITS = {"min": "m", "max": "m", "velocity": "m/s", "acceleration": "m/s^2", "jerk": "m/s^3"}


def setpoint_number(i: int) -> int:
    """A setpoint's number in messages: counted from 1, as a user counts the
    ``[[setpoints]]`` of a task file (``task.setpoints[i]`` is setpoint ``i + 1``)."""
    return int(i) + 1


@dataclass(frozen=True)
class Setpoint:
    """A Cartesian setpoint of the end-effector L [m]; ``static`` (zero speed) or dynamic;
    ``path`` of the segment arriving here: "spline" (joint-space cubic spline, the seed's)
    or "line" (straight in Cartesian space)."""

    x: float
    y: float
    static: bool = False
    path: str = "spline"
    #: how far [m] the path may pass from a dynamic setpoint where two straight lines
    #: meet at an angle: the corner is rounded within it and passed at speed (0: the
    #: corner is passed at rest, exactly)
    blend: float = 0.0


@dataclass(frozen=True)
class Limits:
    """Per-piston limits (index 0 horizontal, 1 tilt), SI: ``position`` (2, 2) rows
    (min, max) [m]; ``velocity`` [m/s], ``acceleration`` [m/s^2], ``jerk`` [m/s^3]."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    def replace(self, **kwargs) -> "Limits":
        """A copy with some fields replaced (arrays)."""
        d = {"position": self.position, "velocity": self.velocity, "acceleration": self.acceleration,
             "jerk": self.jerk}
        d.update({k: np.asarray(v, float) for k, v in kwargs.items()})
        return Limits(**d)

    def as_dict(self) -> dict:
        """Nested dict, SI, for JSON."""
        return {a: {"min": float(self.position[k, 0]), "max": float(self.position[k, 1]),
                    "velocity": float(self.velocity[k]), "acceleration": float(self.acceleration[k]),
                    "jerk": float(self.jerk[k])} for k, a in enumerate(_AXES)}


@dataclass(frozen=True)
class Task:
    """Setpoints and limits, validated against a rig (see :func:`task_from_dict`).

    ``pistons`` (n, 2): the setpoints in joint space by backward kinematics [m].
    """

    name: str
    setpoints: tuple
    limits: Limits
    pistons: np.ndarray = field(repr=False)
    end_time: float | None = None
    soil: object = None

    @property
    def sections(self) -> list[tuple[int, int]]:
        """(first, last) setpoint index of each section (static to static)."""
        idx = [i for i, sp in enumerate(self.setpoints) if sp.static]
        return list(zip(idx[:-1], idx[1:]))


def default_limits(rig) -> Limits:
    """The default limits derived from the rig (see the module docstring)."""
    pos = np.empty((2, 2))
    vel = np.empty(2)
    for k, a in enumerate(_AXES):
        act = rig.actuator(a)
        c = act.cylinder.cushion_length + POSITION_MARGIN
        pos[k] = (c, act.cylinder.stroke - c)
        vel[k] = VELOCITY_MARGIN * act.max_speed
    acc = vel / RISE_TIME
    return Limits(pos, vel, acc, acc / JERK_RISE_TIME)


def _number(value, si: str, where: str, bare: str | None = None, bare_min: float = 0.0) -> float:
    """A task value in SI: a number, a string with an optional unit, or a table {value,
    unit}. Without a unit in any of these forms it is in `bare` (default `si`); one
    below `bare_min` in size must then carry its unit (it is more likely another unit's)."""
    written = value
    unit = None
    if isinstance(value, Mapping):
        extra = sorted(set(value) - {"value", "unit"})
        if extra:
            raise ParameterError(f"task {where} has the unknown key(s) {', '.join(map(repr, extra))}: "
                                 f"it is a number or {{ value = ..., unit = \"...\" }}")
        if "value" not in value:
            raise ParameterError(f"task {where} lacks 'value': it is a number or {{ value = ..., unit = \"...\" }}")
        unit = value.get("unit")
        value = value["value"]
    if isinstance(value, str):
        text = value
        try:
            value, unit2 = units.parse_quantity(value)
        except ValueError as exc:
            raise ParameterError(f"task {where} = {value!r} is not a number: {exc}") from None
        if unit2 and unit and units.normalise(unit) != units.normalise(unit2):
            raise ParameterError(f"task {where}: value {text!r} carries the unit {unit2!r} and 'unit' says "
                                 f"{unit!r}: give the unit once")
        unit = unit2 or unit
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"task {where} = {value!r} has the wrong type: must be a number in {si}")
    unit = (unit or "").strip() or None
    if unit is None and bare is not None:
        if np.isfinite(value) and 0 < abs(value) < bare_min:
            raise ParameterError(
                f"task {where} = {written!r} has no unit, so it reads in {bare} ({float(value)!r} {bare}), too small "
                f"for it: if radians are meant give \"{float(value)!r} rad\" ({math.degrees(value):.4g} deg), if "
                f"{bare} \"{float(value)!r} {bare}\" (values below {bare_min:g} without a unit carry their unit)")
        unit = bare
    unit = unit or si
    if not units.known(unit):
        raise ParameterError(f"task {where}: unknown unit {unit!r}; known units: " + ", ".join(sorted(units.UNITS)))
    if not units.compatible(unit, si):
        raise ParameterError(f"task {where}: unit {unit!r} does not convert to {si}")
    return float(units.to_si(float(value), unit))


def _unknown(key: str, allowed, where: str, inside: str = ""):
    near = difflib.get_close_matches(key, list(allowed), n=1, cutoff=0.5)
    hint = f"; did you mean {near[0]!r}?" if near else f"; allowed: {', '.join(allowed)}"
    return ParameterError(f"unknown task key {where}{key!r}{inside}{hint}")


def task_from_setpoints(rig, setpoints, limits: Limits | None = None, name: str = "task",
                        end_time: float | None = None) -> Task:
    """Build and validate a task from ``[(x, y, "static"|"dynamic"[, "spline"|"line"[,
    blend]]), ...]``, mappings with those keys, or Setpoint objects (blend [m]: see
    :class:`Setpoint`)."""
    from .._args import real, require_rig
    require_rig(rig)
    if limits is not None and not isinstance(limits, Limits):
        from ..errors import ParameterTypeError
        raise ParameterTypeError(f"limits = {limits!r:.60} must be a digtwin Limits (e.g. default_limits(rig) with "
                             "dataclasses.replace) or None; in a task file they are a [limits] table")
    if isinstance(setpoints, (str, bytes)) or not hasattr(setpoints, "__iter__"):
        from ..errors import ParameterTypeError
        raise ParameterTypeError(f"setpoints = {setpoints!r:.60} must be a list of (x, y, kind[, path])")
    if not isinstance(name, str):
        raise ParameterError(f"name = {name!r:.60} must be a string")
    sps = []
    for i, sp in enumerate(setpoints):
        if isinstance(sp, Setpoint):
            sps.append(sp)
            continue
        if isinstance(sp, Mapping):             # {"x": ..., "y": ..., "kind": ..., "path": ...}, as in a task file
            extra = set(sp) - {"x", "y", "kind", "path", "blend"}
            if extra or not {"x", "y", "kind"} <= set(sp):
                raise ParameterError(f"setpoint {setpoint_number(i)} = {sp!r:.60} must have x, y, kind (and path, blend): "
                                     + (f"unknown {sorted(extra)[0]!r}" if extra else "x, y or kind missing"))
            sp = (sp["x"], sp["y"], sp["kind"], sp.get("path", "spline"), sp.get("blend", 0.0))
        if isinstance(sp, (str, bytes)) or not hasattr(sp, "__len__") or not 3 <= len(sp) <= 5:
            raise ParameterError(f"setpoint {setpoint_number(i)} = {sp!r:.60} must be (x, y, kind[, path[, blend]])")
        kind = sp[2]
        if kind not in ("static", "dynamic"):
            raise ParameterError(f"setpoint {setpoint_number(i)} kind = {kind!r} must be 'static' or 'dynamic'")
        path = sp[3] if len(sp) > 3 else "spline"
        if path not in ("spline", "line"):
            raise ParameterError(f"setpoint {setpoint_number(i)} path = {path!r} must be 'spline' or 'line'")
        blend = real(sp[4], f"setpoint {setpoint_number(i)} blend", "m", 0.0, MAX_BLEND) if len(sp) > 4 else 0.0
        sps.append(Setpoint(real(sp[0], f"setpoint {setpoint_number(i)} x", "m"), real(sp[1], f"setpoint {setpoint_number(i)} y", "m"),
                            kind == "static", path, blend))
    if end_time is not None:
        end_time = real(end_time, "end_time", "s", 0.0, None, open_lo=True)
    return _validate(rig, tuple(sps), limits or default_limits(rig), name, end_time)


def task_from_dict(rig, tree: Mapping[str, Any], where: str = "task") -> Task:
    """Build and validate a task from the parsed TOML tree (see the module docstring).

    The tree is the file's form, with the file's conventions also when built in Python:
    bare lengths, speeds and times are SI, bare soil angles are degrees (as soils are
    quoted; below 2 the unit must be given, "0.52 rad"), a value may be ``"5 mm"`` or
    ``{"value": 5, "unit": "mm"}``."""
    from .._args import require_rig
    require_rig(rig)
    if not isinstance(tree, Mapping):
        raise ParameterError(f"task = {tree!r:.60} must be a table (a parsed task file)")
    tree = dict(tree)
    allowed = ("name", "description", "setpoints", "limits", "end_time", "soil", "blend")
    for key in tree:
        if key not in allowed:
            raise _unknown(key, allowed, "")
    lim = default_limits(rig)
    fields = {"position": lim.position.copy(), "velocity": lim.velocity.copy(),
              "acceleration": lim.acceleration.copy(), "jerk": lim.jerk.copy()}
    limits_tree = tree.get("limits", {})
    if not isinstance(limits_tree, Mapping):
        raise ParameterError("task [limits] must be a table with [limits.horizontal] and [limits.tilt]")
    for axis, entries in limits_tree.items():
        if axis not in _AXES:
            raise _unknown(axis, _AXES, "limits.")
        if not isinstance(entries, Mapping):
            raise ParameterError(f"task [limits.{axis}] must be a table")
        k = _AXES.index(axis)
        for key, val in entries.items():
            if key not in _LIMIT_UNITS:
                raise _unknown(key, tuple(_LIMIT_UNITS), f"limits.{axis}.")
            v = _number(val, _LIMIT_UNITS[key], f"limits.{axis}.{key}")
            if key == "min":
                fields["position"][k, 0] = v
            elif key == "max":
                fields["position"][k, 1] = v
            else:
                fields[key][k] = v
    default_blend = _number(tree["blend"], "m", "blend") if "blend" in tree else 0.0
    if not (np.isfinite(default_blend) and 0.0 <= default_blend <= MAX_BLEND):
        raise ParameterError(f"task blend = {default_blend!r} m must be a distance in [0, {MAX_BLEND:g}] m "
                             "(how far the path may round the corners at its dynamic setpoints)")
    if 0.0 < default_blend < MIN_BLEND:
        raise ParameterError(f"task blend = {default_blend:g} m is below {MIN_BLEND:g} m, too small a corner to "
                             "round: give 0 (corners are stopped at) or 1 um or more")
    raw = tree.get("setpoints")
    if not isinstance(raw, list):
        raise ParameterError("task needs a list of [[setpoints]] with x, y and kind")
    sps = []
    for i, sp in enumerate(raw):
        if not isinstance(sp, Mapping):
            raise ParameterError(f"setpoint {setpoint_number(i)} must be a table with x, y, kind")
        for key in sp:
            if key not in ("x", "y", "kind", "path", "blend"):
                raise _unknown(key, ("x", "y", "kind", "path", "blend"), "", f" in setpoint {setpoint_number(i)}")
        for key in ("x", "y", "kind"):
            if key not in sp:
                raise ParameterError(f"setpoint {setpoint_number(i)} lacks {key!r}")
        kind = sp["kind"]
        if kind not in ("static", "dynamic"):
            raise ParameterError(f"setpoint {setpoint_number(i)} kind = {kind!r} must be 'static' or 'dynamic'")
        if "blend" in sp:
            blend = _number(sp["blend"], "m", f"setpoint {setpoint_number(i)} blend")
        else:
            blend = 0.0 if kind == "static" else default_blend
        sps.append(Setpoint(_number(sp["x"], "m", f"setpoint {setpoint_number(i)} x"),
                            _number(sp["y"], "m", f"setpoint {setpoint_number(i)} y"), kind == "static",
                            sp.get("path", "spline"), blend))
    end_time = tree.get("end_time")
    if end_time is not None:
        end_time = _number(end_time, "s", "end_time")
    soil = _soil(tree["soil"]) if "soil" in tree else None
    if "description" in tree and not isinstance(tree["description"], str):
        from ..errors import ParameterTypeError
        raise ParameterTypeError(f"task description = {tree['description']!r:.60} must be a string (text for "
                                 "people, beside the name)")
    name = tree.get("name", where)
    if not isinstance(name, str):
        from ..errors import ParameterTypeError
        raise ParameterTypeError(f"task name = {name!r:.60} must be a string (it titles figures and reports)")
    task = _validate(rig, tuple(sps), Limits(**fields), name, end_time)
    return Task(task.name, task.setpoints, task.limits, task.pistons, task.end_time, soil)


def task_to_dict(task: Task) -> dict:
    """The task as a TOML tree that :func:`task_from_dict` reads back to the same task
    (every number with its unit)."""
    if not isinstance(task, Task):
        from ..errors import ParameterTypeError
        raise ParameterTypeError(f"task = {task!r:.60} must be a digtwin Task (from digtwin.load_task)")
    tree: dict[str, Any] = {"name": task.name}
    if task.end_time is not None:
        tree["end_time"] = {"value": float(task.end_time), "unit": "s"}
    lim = task.limits
    tree["limits"] = {a: {"min": {"value": float(lim.position[k, 0]), "unit": "m"},
                          "max": {"value": float(lim.position[k, 1]), "unit": "m"},
                          "velocity": {"value": float(lim.velocity[k]), "unit": "m/s"},
                          "acceleration": {"value": float(lim.acceleration[k]), "unit": "m/s^2"},
                          "jerk": {"value": float(lim.jerk[k]), "unit": "m/s^3"}}
                      for k, a in enumerate(_AXES)}
    if task.soil is not None:
        tree["soil"] = {key: {"value": float(getattr(task.soil, name)), "unit": si}
                        for key, (name, si) in _SOIL_KEYS.items()}
    tree["setpoints"] = [{"x": {"value": float(sp.x), "unit": "m"}, "y": {"value": float(sp.y), "unit": "m"},
                          "kind": "static" if sp.static else "dynamic", "path": sp.path,
                          **({"blend": {"value": float(sp.blend), "unit": "m"}} if sp.blend else {})}
                         for sp in task.setpoints]
    return tree


#: task-file keys of [soil] -> (Soil field, SI unit)
_SOIL_KEYS = {"ground": ("ground", "m"), "density": ("density", "kg/m^3"), "cohesion": ("cohesion", "Pa"),
              "friction_angle": ("friction_angle", "rad"), "tool_friction_angle": ("tool_friction_angle", "rad"),
              "rake_angle": ("rake_angle", "rad"), "width": ("width", "m"), "capacity": ("capacity", "kg")}


#: a bare angle in a task's [soil] is in degrees; below this many, its unit must be given
#: (0.52 is more likely 30 deg in radians than half a degree)
BARE_ANGLE_MIN = 2.0


def _soil(tree):
    from ..plant.soil import Soil
    if not isinstance(tree, Mapping):
        raise ParameterError("task [soil] must be a table")
    kwargs = {}
    for key, val in tree.items():
        if key not in _SOIL_KEYS:
            raise _unknown(key, tuple(_SOIL_KEYS), "soil.")
        name, si = _SOIL_KEYS[key]
        if si == "rad":
            # angles without a unit (bare, "30", { value = 30 }) in degrees, as a soil's
            # are quoted; one below BARE_ANGLE_MIN is more likely radians: its unit is asked
            kwargs[name] = _number(val, si, f"soil.{key}", bare="deg", bare_min=BARE_ANGLE_MIN)
        else:
            kwargs[name] = _number(val, si, f"soil.{key}")
    return Soil(**kwargs).validate()


#: the largest corner blend a setpoint may allow [m]
MAX_BLEND = 0.5
#: the smallest [m] (but 0, no blend): the rounded path's knots, a 1/12 of the cut-back
#: apart in the path parameter, must be distinct numbers (at 1e-16 m they were not, and
#: below 1e-30 m the curve's tangent was 0/0); a micrometre is below any rig's tracking
MIN_BLEND = 1e-6

#: the span of task limits a plan accepts, as factors of the rig's default limits: a
#: velocity up to 100 times (the valves give 1.25 times it), acceleration and jerk far
#: beyond (1e4, 1e6 times: "a limit that cannot bind" is a use)
LIMIT_SPAN = {"velocity": (1e-3, 1e2), "acceleration": (1e-3, 1e4), "jerk": (1e-3, 1e6)}


def _validate(rig, sps: tuple, lim: Limits, name: str, end_time) -> Task:
    from ..kinematics import backward
    from ..rig import MAX_NAME_LENGTH
    if not isinstance(name, str):
        raise ParameterError(f"task name = {name!r:.60} must be a string")
    if len(name) > MAX_NAME_LENGTH:
        raise ParameterError(f"task name of {len(name)} characters ({name[:20]!r}...) is too long: at most "
                             f"{MAX_NAME_LENGTH} (it titles figures and reports)")
    if len(sps) < 2:
        raise ParameterError(f"task has {len(sps)} setpoint(s): at least 2 are needed")
    if not sps[0].static or not sps[-1].static:
        which = 0 if not sps[0].static else len(sps) - 1
        raise ParameterError(f"setpoint {setpoint_number(which)} is dynamic: the first and last setpoints must be static")
    if not isinstance(lim, Limits):
        raise ParameterError(f"limits = {lim!r:.60} must be a digtwin Limits")
    for name_, shape in (("position", (2, 2)), ("velocity", (2,)), ("acceleration", (2,)), ("jerk", (2,))):
        try:
            arr = np.asarray(getattr(lim, name_), dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"limits.{name_} = {getattr(lim, name_)!r:.60} must be numbers, shape {shape} "
                                 "(horizontal, tilt)") from None
        if arr.shape != shape:
            raise ParameterError(f"limits.{name_} has shape {arr.shape}: it must be {shape} (horizontal, tilt)")
    lim = Limits(*(np.asarray(getattr(lim, f), dtype=float).copy()
                   for f in ("position", "velocity", "acceleration", "jerk")))
    base = default_limits(rig)
    units = {"velocity": "m/s", "acceleration": "m/s^2", "jerk": "m/s^3"}
    for k, a in enumerate(_AXES):
        for name_, arr in (("velocity", lim.velocity), ("acceleration", lim.acceleration), ("jerk", lim.jerk)):
            v = float(arr[k])
            if not (np.isfinite(v) and v > 0):
                raise ParameterError(f"limit {a}.{name_} = {v!r} must be a finite number > 0")
            # a plan is made for this rig: limits a thousand times off its own are a typo or a unit
            ref = float(getattr(base, name_)[k])
            span = LIMIT_SPAN[name_]
            lo_ok, hi_ok = span[0] * ref, span[1] * ref
            if not lo_ok <= v <= hi_ok:
                vs, los, his = show_outside(v, lo_ok, hi_ok, 3)
                raise ParameterError(f"limit {a}.{name_} = {vs} {units[name_]} is out of range [{los}, "
                                     f"{his}] {units[name_]} ({span[0]:g} to {span[1]:g} times "
                                     f"this rig's default {ref:.3g}: the {a} valve delivers "
                                     f"{rig.actuator(a).max_speed * supply_speed_factor(rig, a):.3g} m/s at most "
                                     "at this supply)")
        lo, hi = (float(v) for v in lim.position[k])
        stroke = rig.actuator(a).cylinder.stroke
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi <= stroke):
            raise ParameterError(f"limit {a}.min/max = ({lo!r}, {hi!r}) m must satisfy 0 <= min < max <= "
                                 f"{stroke:g} m (the stroke)")
    pistons = np.empty((len(sps), 2))
    for i, sp in enumerate(sps):
        if sp.path not in ("spline", "line"):
            raise ParameterError(f"setpoint {setpoint_number(i)} path = {sp.path!r} must be 'spline' or 'line'")
        if not (np.isfinite(sp.x) and np.isfinite(sp.y)):
            raise ParameterError(f"setpoint {setpoint_number(i)} (x={sp.x}, y={sp.y}) m is not finite")
        b = sp.blend
        if isinstance(b, bool) or not isinstance(b, (int, float, np.floating, np.integer)) or not (
                np.isfinite(b) and 0.0 <= b <= MAX_BLEND):
            raise ParameterError(f"setpoint {setpoint_number(i)} blend = {b!r} m must be a distance in [0, {MAX_BLEND:g}] m "
                                 "(how far the path may round a corner there)")
        if sp.static and b > 0:
            raise ParameterError(f"setpoint {setpoint_number(i)} is static (passed at rest, exactly): it takes no blend = {b:g} m")
        if 0.0 < b < MIN_BLEND:
            raise ParameterError(f"setpoint {setpoint_number(i)} blend = {b:g} m is below {MIN_BLEND:g} m, too small a "
                                 "corner to round: give 0 (the corner is stopped at) or 1 um or more")
        try:
            pistons[i] = backward(rig, sp.x, sp.y)
        except UnreachableError as exc:
            raise UnreachableError(f"setpoint {setpoint_number(i)} (x={sp.x:.6g}, y={sp.y:.6g}) m is outside the workspace: "
                                   f"{str(exc).split(': ', 1)[-1]}") from None
        for k, a in enumerate(_AXES):
            lo, hi = lim.position[k]
            if not lo - 1e-12 <= pistons[i, k] <= hi + 1e-12:
                ps, los, his = show_outside(float(pistons[i, k]), float(lo), float(hi))
                raise UnreachableError(
                    f"setpoint {setpoint_number(i)} (x={sp.x:.6g}, y={sp.y:.6g}) m needs {a} piston "
                    f"{ps} m, outside its limits [{los}, {his}] m")
        gap = float(np.hypot(sp.x - sps[i - 1].x, sp.y - sps[i - 1].y)) if i > 0 else np.inf
        if gap < 1e-6:
            what = "are identical" if gap == 0 else f"are {gap:.3g} m apart, closer than 1 um (one point)"
            raise ParameterError(f"setpoints {setpoint_number(i - 1)} and {setpoint_number(i)} {what} "
                                 f"(x={sp.x:.6g}, y={sp.y:.6g}) m: remove one")
    if end_time is not None and not (np.isfinite(end_time) and end_time > 0):
        raise ParameterError(f"task end_time = {end_time!r} s must be > 0")
    return Task(name, sps, lim, pistons, end_time)
