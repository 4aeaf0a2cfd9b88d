"""The rig's parameters: typed, immutable, with units and provenance.

A :class:`Rig` is a tree of frozen dataclasses whose leaves are SI floats (or a
few strings with a fixed set of choices). Every leaf is declared once, here,
with its SI unit, the unit used at the edges (files, ``--set``, ``rig show``),
its allowed range and a description. The values themselves and their
provenance (seed section or "reconstructed" with the reasoning) live in the
TOML file ``data/default_rig.toml`` shipped with the package.

A user's rig file is read on top of the default rig: it may set any subset of
the known keys. Each value is either a table ``{ value = ..., unit = "...",
source = "..." }`` or a bare number in the field's edge unit (the unit ``digtwin rig
show`` lists). Overrides by dotted name in the Python API are SI when bare
(``{"tilt.valve.nominal_flow": 3.17e-4}``), or carry their unit (``"19 l/min"``, or
``{"value": 19, "unit": "l/min"}``); ``--set`` on the command line keeps the edge unit.
Unknown keys are errors that suggest the nearest known key.

Conventions (see docs/model.md):

* beam frame: x along the beam's centre line from pivot B towards the
  end-effector L, y perpendicular, positive upwards when the beam is level;
* pistons: ``xp`` (horizontal) and ``xm`` (tilt) are 0 fully retracted;
  ``x1 = x1_max - xp`` is the horizontal distance from B to the swivel A (4.16);
  ``x2 = tilt_length_retracted + xm`` is the pin-to-pin length |AC|.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from . import units
from .errors import DigtwinError, ParameterError, ParameterTypeError

__all__ = ["Rig", "Geometry", "Environment", "Masses", "Supply", "Cylinder", "Valve",
           "Friction", "Sensor", "Actuator", "Controller",
           "load_rig", "default_rig", "field_specs", "FieldSpec", "merge_overrides"]


def _p(si: str, edge: str, lo: float, hi: float, doc: str, *, lo_open: bool = False,
       hi_open: bool = False):
    """Declare a float parameter: SI unit, edge unit, range [lo, hi] (or open ends)."""
    return field(metadata=dict(si=si, edge=edge, lo=lo, hi=hi, lo_open=lo_open,
                               hi_open=hi_open, doc=doc, choices=None))


def _choice(choices: tuple[str, ...], doc: str):
    """Declare a string parameter with a fixed set of choices."""
    return field(metadata=dict(si=None, edge=None, lo=None, hi=None, lo_open=False,
                               hi_open=False, doc=doc, choices=choices))


# ---------------------------------------------------------------- groups
@dataclass(frozen=True)
class Geometry:
    """Lengths of the mechanism (figure 3.1 of the seed)."""

    beam_length: float = _p("m", "m", 0.0, 10.0, "l: pivot B to end-effector L along the beam", lo_open=True)
    tilt_pin_distance: float = _p("m", "m", 0.0, 10.0, "l1: B to tilt pin C, along the centre line", lo_open=True)
    tilt_pin_offset: float = _p("m", "m", 0.0, 1.0, "offset of C below the centre line (alpha = atan(offset/l1))")
    swivel_depth: float = _p("m", "m", 0.0, 10.0, "d: height of the guide line through B above the swivel A", lo_open=True)
    x1_max: float = _p("m", "m", 0.0, 10.0, "xmax: x1 = |horizontal A..B| with the horizontal piston retracted (4.16)", lo_open=True)
    tilt_length_retracted: float = _p("m", "m", 0.0, 10.0, "pin-to-pin length |AC| with the tilt piston retracted", lo_open=True)


@dataclass(frozen=True)
class Environment:
    """Site constants."""

    gravity: float = _p("m/s^2", "m/s^2", 0.0, 30.0, "gravitational acceleration g")


@dataclass(frozen=True)
class Masses:
    """Mass elements: the truss beam, the sledge on the guide, and the load (seed 3.3, App. A)."""

    beam_mass: float = _p("kg", "kg", 0.0, 1e5, "truss beam without load (the 13 steel elements)", lo_open=True)
    beam_cog_x: float = _p("m", "m", -10.0, 10.0, "beam centre of gravity from B, along the centre line")
    beam_cog_y: float = _p("m", "m", -10.0, 10.0, "beam centre of gravity from B, across the centre line (up)")
    beam_inertia: float = _p("kg*m^2", "kg*m^2", 0.0, 1e6, "beam moment of inertia about its own centre of gravity")
    inertia_convention: str = _choice(("physical", "thesis"),
                                      "'physical': J_B = m1 lm1^2 + J_cog; 'thesis': J_B = 2 m1 lm1^2 as App. A with (3.13)")
    sledge_mass: float = _p("kg", "kg", 0.0, 1e5, "m2: sledge on the linear guide, point B")
    load_mass: float = _p("kg", "kg", 0.0, 1e4, "load in the bucket (mass element 14)")
    load_x: float = _p("m", "m", -10.0, 10.0, "load position from B, along the centre line")
    load_y: float = _p("m", "m", -10.0, 10.0, "load position from B, across the centre line (up)")


@dataclass(frozen=True)
class Supply:
    """Hydraulic supply shared by both valves."""

    pressure: float = _p("Pa", "bar", 1e4, 1e8, "supply pressure Ps (from 0.1 bar: below it no valve is rated)")
    return_pressure: float = _p("Pa", "bar", 0.0, 1e8, "return (tank) pressure Pr, gauge")
    bulk_modulus: float = _p("Pa", "bar", 1e6, 1e11, "effective oil bulk modulus E")
    cavitation_pressure: float = _p("Pa", "bar", -1.01325e5, 0.0, "gauge pressure below which oil cannot be expanded (vapour/air release)")
    cavitation_knee: float = _p("Pa", "bar", 0.0, 1e7, "pressure span above cavitation_pressure over which expansion is choked", lo_open=True)


@dataclass(frozen=True)
class Cylinder:
    """A symmetric double-rod cylinder (2.17)."""

    area: float = _p("m^2", "cm^2", 0.0, 1.0, "piston (annulus) area A", lo_open=True)
    stroke: float = _p("m", "m", 0.0, 10.0, "full stroke S", lo_open=True)
    dead_volume_1: float = _p("m^3", "l", 0.0, 1.0, "dead volume of chamber 1 (the one that grows as x grows)")
    dead_volume_2: float = _p("m^3", "l", 0.0, 1.0, "dead volume of chamber 2")
    leakage: float = _p("m^3/(s*Pa)", "m^3/(s*Pa)", 0.0, 1e-8, "internal leakage coefficient Cip")
    cushion_length: float = _p("m", "m", 0.0, 1.0, "length of each end cushion; planners keep out of it")
    end_stop_stiffness: float = _p("N/m", "N/m", 0.0, 1e12, "stiffness of the end stops at 0 and the full stroke", lo_open=True)
    end_stop_damping: float = _p("s/m", "s/m", 0.0, 1e6, "Hunt-Crossley damping of the end stops: F = k d (1 + c dd/dt)")


@dataclass(frozen=True)
class Valve:
    """A servovalve: second-order spool dynamics (2.2) and orifice flow (2.10)."""

    nominal_flow: float = _p("m^3/s", "l/min", 0.0, 1.0, "qN: flow at full opening and the rated pressure drop (2.8)", lo_open=True)
    rated_pressure_drop: float = _p("Pa", "bar", 0.0, 1e8, "total valve pressure drop (two lands) at which qN is rated", lo_open=True)
    transition_pressure: float = _p("Pa", "bar", 0.0, 1e7, "port pressure drop below which the orifice law turns linear (regularisation)", lo_open=True)
    natural_frequency: float = _p("rad/s", "rad/s", 0.0, 1e5, "spool natural frequency wn", lo_open=True)
    damping: float = _p("-", "-", 0.0, 10.0, "spool damping ratio zeta", lo_open=True)
    rated_current: float = _p("A", "A", 0.0, 10.0, "current at full opening (spool normalised by it)", lo_open=True)
    amplifier_gain: float = _p("A/V", "A/V", 0.0, 10.0, "servo amplifier: controller volts to valve current", lo_open=True)


@dataclass(frozen=True)
class Friction:
    """Piston friction Ff = Cv v + sign(v) Fc (4.7), sign smoothed as (2/pi) atan(eps v) (C.1),
    or (``law = "lugre"``) the LuGre model with the same steady-state curve:
    F = sigma0 z + sigma1 dz/dt + Cv v, dz/dt = v - sigma0 |v| z / g(v),
    g(v) = Fc + Fs exp(-(v/vs)^2)."""

    coulomb: float = _p("N", "N", 0.0, 1e6, "Coulomb friction Fc")
    viscous: float = _p("N*s/m", "N*s/m", 0.0, 1e8, "viscous friction coefficient Cv")
    smoothing: float = _p("s/m", "s/m", 0.0, 1e8, "eps of the smooth sign (C.1)", lo_open=True)
    stribeck_force: float = _p("N", "N", 0.0, 1e6, "static friction in excess of Coulomb (0 = no Stribeck effect)")
    stribeck_velocity: float = _p("m/s", "mm/s", 0.0, 10.0, "Stribeck velocity: the excess decays as exp(-(v/vs)^2)", lo_open=True)
    law: str = _choice(("smooth", "lugre"),
                       "'smooth': the static law (C.1), which creeps under any force; 'lugre': the "
                       "LuGre bristle model with the same steady-state curve, which sticks until breakaway")
    bristle_stiffness: float = _p("N/m", "N/m", 0.0, 1e12, "LuGre sigma0: presliding stiffness of the bristles",
                                  lo_open=True)
    bristle_damping: float = _p("N*s/m", "N*s/m", 0.0, 1e9, "LuGre sigma1: damping of the bristles' deflection rate")


@dataclass(frozen=True)
class Sensor:
    """Position transducer scaling as seen by the controller."""

    position_gain: float = _p("V/m", "V/m", 0.0, 1e6, "volts per metre of piston travel", lo_open=True)


@dataclass(frozen=True)
class Actuator:
    """A valve-controlled cylinder with its sensor and friction."""

    cylinder: Cylinder
    valve: Valve
    friction: Friction
    sensor: Sensor

    @property
    def max_speed(self) -> float:
        """No-load piston speed at full opening, qN / A [m/s]."""
        return self.valve.nominal_flow / self.cylinder.area


@dataclass(frozen=True)
class Controller:
    """The seed's P position controllers (3.2, App. C.1.1)."""

    kp_horizontal: float = _p("V/V", "V/V", 0.0, 1e4, "P gain, horizontal axis (volts out per volt of position error)")
    kp_tilt: float = _p("V/V", "V/V", 0.0, 1e4, "P gain, tilt axis")
    sample_time: float = _p("s", "ms", 0.0, 1.0, "controller sample time (0 = continuous)")


_GROUPS: dict[str, type] = {
    "geometry": Geometry, "environment": Environment, "masses": Masses, "supply": Supply,
    "controller": Controller,
}
_ACTUATOR_PARTS: dict[str, type] = {
    "cylinder": Cylinder, "valve": Valve, "friction": Friction, "sensor": Sensor,
}
ACTUATORS = ("horizontal", "tilt")


@dataclass(frozen=True)
class FieldSpec:
    """The declaration of one rig parameter."""

    name: str           #: dotted name, e.g. "tilt.valve.nominal_flow"
    si: str | None      #: SI unit (None for a choice)
    edge: str | None    #: unit at the edges: files, --set, rig show
    lo: float | None
    hi: float | None
    lo_open: bool
    hi_open: bool
    doc: str
    choices: tuple[str, ...] | None

    def allowed(self, lo: str | None = None, hi: str | None = None, unit: str | None = None) -> str:
        """What values are allowed, in edge units (or `unit`), for error messages (`lo`,
        `hi`: the ends as already shown)."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        unit = self.edge if unit is None else unit
        lo = f"{units.from_si(self.lo, unit):g}" if lo is None else lo
        hi = f"{units.from_si(self.hi, unit):g}" if hi is None else hi
        return f"{'(' if self.lo_open else '['}{lo}, {hi}{')' if self.hi_open else ']'} {unit}"

    def check(self, value, given: tuple[float, str] | None = None) -> None:
        """Raise ParameterError unless `value` (SI) is allowed; `given`, the number and unit
        it was given as, shows it so when it is outside the range (with the user's digits,
        not those of a round trip through SI)."""
        if self.choices is not None:
            if value not in self.choices:
                raise ParameterError(f"rig parameter {self.name} = {value!r} is not allowed: "
                                     f"must be {self.allowed()}")
            return
        if not math.isfinite(value):
            raise ParameterError(f"rig parameter {self.name} = {value} is not finite: "
                                 f"must be a number in {self.allowed()}")
        if value != 0.0 and abs(value) < 1e-200:
            si = f"{value:g} {self.si}, " if self.edge != self.si else ""
            raise ParameterError(f"rig parameter {self.name} = {units.from_si(value, self.edge):g} {self.edge} is a "
                                 f"vanishing number ({si}below 1e-200 in SI), no physical value: must be a number "
                                 f"in {self.allowed()}")
        bad_lo = value <= self.lo if self.lo_open else value < self.lo
        bad_hi = value >= self.hi if self.hi_open else value > self.hi
        if bad_lo or bad_hi:
            if given is not None:
                g, unit = given
                lo_u, hi_u = float(units.from_si(self.lo, unit)), float(units.from_si(self.hi, unit))
                past = ((g <= lo_u if self.lo_open else g < lo_u) if bad_lo else
                        (g >= hi_u if self.hi_open else g > hi_u))
                if past:                                   # it reads outside in the unit given too
                    shown, lo, hi = units.show_outside(g, lo_u, hi_u)
                    where = self.allowed(lo, hi, unit)
                    if units.normalise(unit) != self.edge:
                        where += f" ({self.allowed()})"
                    raise ParameterError(f"rig parameter {self.name} = {shown} {unit} is out of range: "
                                         f"allowed {where}")
            shown, lo, hi = units.show_outside(units.from_si(value, self.edge), units.from_si(self.lo, self.edge),
                                               units.from_si(self.hi, self.edge))
            raise ParameterError(f"rig parameter {self.name} = {shown} {self.edge} is out of "
                                 f"range: allowed {self.allowed(lo, hi)}")


def _specs_of(cls, prefix: str) -> list[FieldSpec]:
    out = []
    for f in dataclasses.fields(cls):
        md = f.metadata
        out.append(FieldSpec(prefix + f.name, md["si"], md["edge"], md["lo"], md["hi"],
                             md["lo_open"], md["hi_open"], md["doc"], md["choices"]))
    return out


def field_specs() -> dict[str, FieldSpec]:
    """All rig parameters by dotted name, in file order."""
    specs: list[FieldSpec] = []
    for gname, cls in _GROUPS.items():
        if gname == "controller":
            for a in ACTUATORS:
                for pname, pcls in _ACTUATOR_PARTS.items():
                    specs += _specs_of(pcls, f"{a}.{pname}.")
        specs += _specs_of(cls, gname + ".")
    return {s.name: s for s in specs}


_SPECS = field_specs()
#: each parameter's attribute path (what Rig.values walks, without re-splitting names)
_PATHS = {n: tuple(n.split(".")) for n in _SPECS}


@dataclass(frozen=True)
class Rig:
    """The whole rig. All floats are SI. Build it with :func:`load_rig`.

    ``sources`` maps each dotted parameter name to its provenance.
    """

    name: str
    geometry: Geometry
    environment: Environment
    masses: Masses
    supply: Supply
    horizontal: Actuator
    tilt: Actuator
    controller: Controller
    sources: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False)

    #: what digtwin._args.require_rig looks for
    _digtwin_rig = True

    @staticmethod
    def allowed_range(name: str) -> tuple:
        """The range ``(lo, hi)`` [SI] a parameter may take (None: open)."""
        spec = _spec(name)
        return spec.lo, spec.hi

    # -- pickling (to other processes and machines): the read-only sources as a dict
    def __getstate__(self):
        state = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        state["sources"] = dict(self.sources)
        return state

    def __setstate__(self, state):
        for k, v in state.items():
            object.__setattr__(self, k, MappingProxyType(dict(v)) if k == "sources" else v)

    # -- access by dotted name
    def get(self, name: str):
        """The SI value of the parameter `name` (dotted)."""
        _spec(name)
        obj: Any = self
        for part in name.split("."):
            obj = getattr(obj, part)
        return obj

    def actuator(self, which: str) -> Actuator:
        """``rig.actuator("horizontal")`` or ``rig.actuator("tilt")``."""
        if which not in ACTUATORS:
            raise ParameterError(f"actuator = {which!r} is not known: must be one of "
                                 + ", ".join(repr(a) for a in ACTUATORS))
        return getattr(self, which)

    def values(self) -> dict[str, Any]:
        """All parameters as ``{dotted name: SI value}``."""
        out = {}
        for n, path in _PATHS.items():
            obj: Any = self
            for part in path:
                obj = getattr(obj, part)
            out[n] = obj
        return out

    def first_difference(self, other: "Rig", rtol: float = 0.0) -> str | None:
        """The first parameter (by dotted name) whose value differs from `other`'s beyond
        `rtol` (relative; 0: exactly), or None where the two rigs hold the same values."""
        mine, theirs = self.values(), other.values()
        for k in sorted(set(mine) | set(theirs)):
            a, b = mine.get(k), theirs.get(k)
            if a == b or (isinstance(a, float) and isinstance(b, float) and abs(a - b) <= rtol * max(abs(a), abs(b))):
                continue
            return k
        return None

    def with_overrides(self, overrides: Mapping[str, Any], source: str = "override") -> "Rig":
        """A new rig with some values replaced; see :func:`load_rig` for the value forms
        (a bare number is SI: ``rig.with_overrides(rig.values())`` is the same rig)."""
        if not isinstance(overrides, Mapping):
            raise ParameterTypeError(f"overrides = {overrides!r:.60} must be a mapping {{dotted name: value}}, "
                                 "e.g. {'supply.pressure': 7e6}")
        flat = self.values()
        sources = dict(self.sources)
        for key, raw in overrides.items():
            if not isinstance(key, str):
                raise ParameterTypeError(f"overrides: key {key!r} must be a dotted parameter name (a string)")
            spec = _spec(key)
            if (isinstance(raw, Mapping) and spec.choices is None and not str(raw.get("unit") or "").strip()
                    and not _carries_unit(raw.get("value"))):
                # a rig file's table without a unit is in the edge unit, a bare number here
                # SI: which one a unitless table meant cannot be told, so it is asked
                raise ParameterError(
                    f"overrides: {key} = {raw!r:.60} is a table without a unit: give it one "
                    f"({{'value': ..., 'unit': {spec.edge!r}}}) or the bare SI number (in {spec.si}); in the API a "
                    f"bare number is SI, in a rig file a table's number without a unit is in {spec.edge}")
            flat[key] = _convert(spec, raw, where="override", bare=spec.si)
            sources[key] = _source_of(raw, source)
        # the others are this rig's, checked when it was built
        return _build(self.name, flat, sources, only=overrides.keys())

    def table(self) -> list[dict[str, Any]]:
        """Rows for a parameter table: name, value in edge unit, unit, SI value, description, source."""
        rows = []
        for name, spec in _SPECS.items():
            v = self.get(name)
            shown = v if spec.choices is not None else units.from_si(v, spec.edge)
            rows.append(dict(name=name, value=shown, unit=spec.edge or "", si_value=v,
                             si_unit=spec.si or "", description=spec.doc,
                             source=self.sources.get(name, "")))
        return rows

    def to_toml_dict(self) -> dict[str, Any]:
        """The rig as a nested dict in the file format (edge units, with sources)."""
        out: dict[str, Any] = {"name": self.name}
        for row in self.table():
            node = out
            *path, leaf = row["name"].split(".")
            for part in path:
                node = node.setdefault(part, {})
            entry: dict[str, Any] = {"value": row["value"]}
            if row["unit"]:
                entry["unit"] = row["unit"]
            if row["source"]:
                entry["source"] = row["source"]
            node[leaf] = entry
        return out


# ---------------------------------------------------------------- loading
def _spec(name: str) -> FieldSpec:
    if not isinstance(name, str):
        raise ParameterTypeError(f"rig parameter name {name!r:.60} must be a dotted name (a string), e.g. "
                                 "'tilt.valve.nominal_flow'")
    try:
        return _SPECS[name]
    except KeyError:
        near = difflib.get_close_matches(name, list(_SPECS), n=1, cutoff=0.5)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise ParameterError(f"unknown rig parameter {name!r}{hint}") from None


def _source_of(raw, default: str) -> str:
    if isinstance(raw, Mapping) and "source" in raw:
        return str(raw["source"])
    return default


def _carries_unit(value) -> bool:
    """Whether a table's value is a string with its own unit ("70 bar")."""
    if not isinstance(value, str):
        return False
    try:
        return bool(units.parse_quantity(value)[1])
    except ValueError:
        return True                            # not a number: _convert says so


def _is_number(value) -> bool:
    """A real number: int, float, Fraction, Decimal or a NumPy scalar (not a bool)."""
    import decimal
    import numbers
    import numpy as np
    return (isinstance(value, (numbers.Real, decimal.Decimal)) and not isinstance(value, (bool, np.bool_))) or (
        isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf")


def _convert(spec: FieldSpec, raw, where: str, bare: str | None = None):
    """Turn a file or override value into SI, checking its type and unit (and its range,
    to say a value outside it as given: its other checks come with the rig's).

    A bare number (or a string without a unit) is in `bare` (None: the field's edge
    unit, as rig files and ``--set`` give them; the Python API passes the SI unit); a
    table ``{value, unit}`` without a unit is in the edge unit."""
    unit = None
    value = raw
    if _is_number(raw) or isinstance(raw, str):
        unit = bare
    if isinstance(raw, Mapping):
        extra = set(raw) - {"value", "unit", "source"}
        if extra:
            raise ParameterError(f"rig parameter {spec.name} in {where}: unknown entry "
                                 f"{sorted(extra)[0]!r}; allowed: value, unit, source")
        if "value" not in raw:
            raise ParameterError(f"rig parameter {spec.name} in {where}: missing 'value'")
        value = raw["value"]
        unit = raw.get("unit")
        if unit is not None and not isinstance(unit, str):
            raise ParameterError(f"rig parameter {spec.name} in {where}: unit = {unit!r} must be a string, "
                                 f"e.g. {spec.edge!r}")
    if spec.choices is not None:
        if not isinstance(value, str):
            raise ParameterError(f"rig parameter {spec.name} = {value!r} has the wrong type: "
                                 f"must be {spec.allowed()}")
        return value
    if isinstance(value, str):
        try:
            value, unit_in = units.parse_quantity(value)
        except ValueError as exc:
            from ._args import _show
            why = str(exc).replace(repr(value), "it") if len(repr(value)) > 60 else str(exc)
            raise ParameterError(f"rig parameter {spec.name} = {_show(value)} is not a number"
                                 f" (with an optional unit): {why}") from None
        if unit_in and isinstance(raw, Mapping) and raw.get("unit") and units.normalise(raw["unit"]) != units.normalise(unit_in):
            raise ParameterError(f"rig parameter {spec.name} in {where}: value {raw['value']!r} carries the unit "
                                 f"{unit_in!r} and 'unit' says {raw['unit']!r}: give the unit once")
        unit = unit_in or unit
    if not _is_number(value):
        raise ParameterTypeError(f"rig parameter {spec.name} = {value!r:.60} has the wrong type "
                             f"{type(value).__name__}: must be a number in {unit or bare or spec.edge} (here) or a "
                             "string with its unit")
    unit = unit or spec.edge
    if not units.known(unit):
        raise ParameterError(f"rig parameter {spec.name}: unknown unit {unit!r}; "
                             f"use {spec.edge} or a compatible unit")
    if not units.compatible(unit, spec.si):
        raise ParameterError(f"rig parameter {spec.name}: unit {unit!r} does not convert to "
                             f"{spec.si}; use {spec.edge}")
    try:
        given = float(value)
        si = float(units.to_si(given, unit))
    except OverflowError:
        from ._args import _show
        raise ParameterError(f"rig parameter {spec.name} = {_show(value)} is too large to be a number") from None
    if math.isfinite(given) and not math.isfinite(si):
        # finite as given, beyond a float in SI (1e308 bar): say so in the user's unit
        raise ParameterError(f"rig parameter {spec.name} = {float(value):g} {unit} is out of range "
                             f"(beyond any float in {spec.si}): allowed {spec.allowed()}")
    if math.isfinite(si):      # out of range: said in the unit and with the digits given
        spec.check(si, given=(given, unit))
    return si + 0.0            # -0.0 is 0


def flatten_tree(tree: Mapping[str, Any], leaf, what: str, prefix: str = "") -> dict[str, Any]:
    """`tree` by dotted names, down to the entries ``leaf(name, value)`` says are ones.
    TOML holds "supply.pressure" (a quoted key) and supply.pressure (a dotted key, a
    table) as two keys: one name given both ways is refused (`what` names its kind), not
    one of its values dropped. Rig files and spread files read their tables so."""
    flat = {}
    for key, val in tree.items():
        name = prefix + key
        sub = {name: val} if leaf(name, val) else flatten_tree(val, leaf, what, name + ".")
        for n in sub:
            if n in flat:
                raise ParameterError(f"{what} {n} is given twice (as a quoted key \"{n}\" and in a table or as a "
                                     "dotted key): give it once")
        flat.update(sub)
    return flat


def _flatten(tree: Mapping[str, Any]) -> dict[str, Any]:
    return flatten_tree(tree, lambda name, val: not isinstance(val, Mapping) or "value" in val or name in _SPECS,
                        "rig parameter")


def _build(name: str, flat: Mapping[str, Any], sources: Mapping[str, str], only=None) -> Rig:
    """The rig of `flat` (SI), each value checked against its range (`only`: just those
    names, the rest known good), then the parameters against each other."""
    missing = [n for n in _SPECS if n not in flat]
    if missing:
        raise ParameterError(f"rig parameter {missing[0]!r} is missing")
    for n in (_SPECS if only is None else only):
        _SPECS[n].check(flat[n])

    def group(cls, prefix):
        return cls(**{f.name: flat[prefix + f.name] for f in dataclasses.fields(cls)})

    acts = {a: Actuator(**{p: group(c, f"{a}.{p}.") for p, c in _ACTUATOR_PARTS.items()})
            for a in ACTUATORS}
    rig = Rig(name=name, **{g: group(c, g + ".") for g, c in _GROUPS.items()}, **acts,
              sources=MappingProxyType(dict(sources)))
    _check_consistency(rig, only)
    return rig


#: the shortest controller period a rig may declare [s] (0: continuous; the same bound
#: as the controllers', digtwin.control.MIN_SAMPLE_TIME)
_MIN_SAMPLE_TIME = 1e-5
#: the longest name a rig or a task may carry (it titles figures and reports)
MAX_NAME_LENGTH = 200


def _check_consistency(rig: Rig, only=None) -> None:
    """Checks that involve several parameters (`only`: the names that changed from a rig
    that passed them; the mechanism is assembled again only when its geometry or a
    stroke is among them: a sweep of loads and pressures skips the kinematics)."""
    st = rig.controller.sample_time
    if 0.0 < st < _MIN_SAMPLE_TIME * (1 - 1e-9):          # (10 us given in us rounds below 1e-5)
        raise ParameterError(f"rig parameter controller.sample_time = {st * 1e3:g} ms must be 0 (continuous) or at "
                             f"least {_MIN_SAMPLE_TIME * 1e3:g} ms (a {1 / _MIN_SAMPLE_TIME / 1e3:g} kHz controller)")
    if len(rig.name) > MAX_NAME_LENGTH:
        raise ParameterError(f"rig name of {len(rig.name)} characters ({rig.name[:20]!r}...) is too long: at most "
                             f"{MAX_NAME_LENGTH} (it titles figures and reports)")
    g = rig.geometry
    if g.tilt_pin_distance >= g.beam_length:
        raise ParameterError(f"rig parameter geometry.tilt_pin_distance = {g.tilt_pin_distance:g} m "
                             f"must be shorter than geometry.beam_length = {g.beam_length:g} m")
    if rig.supply.return_pressure >= rig.supply.pressure:
        raise ParameterError(f"rig parameter supply.return_pressure = "
                             f"{units.from_si(rig.supply.return_pressure, 'bar'):g} bar must be below "
                             f"supply.pressure = {units.from_si(rig.supply.pressure, 'bar'):g} bar")
    for a in ACTUATORS:
        cyl = rig.actuator(a).cylinder
        if 2 * cyl.cushion_length >= cyl.stroke:
            raise ParameterError(f"rig parameter {a}.cylinder.cushion_length = {cyl.cushion_length:g} m "
                                 f"must be less than half of {a}.cylinder.stroke = {cyl.stroke:g} m")
        fr = rig.actuator(a).friction
        if fr.law == "lugre" and fr.coulomb <= 0.0:
            raise ParameterError(f"rig parameter {a}.friction.coulomb = {fr.coulomb:g} N must be above 0 N "
                                 f"with {a}.friction.law = 'lugre' (the bristles' steady deflection is Fc / sigma0)")
    if only is not None and not any(n.startswith("geometry.") or n.endswith(".cylinder.stroke") for n in only):
        return
    from .errors import UnreachableError
    from .kinematics import configuration, start_pose  # geometry check needs the kinematics
    start_pose(rig)
    sp, sm = rig.horizontal.cylinder.stroke, rig.tilt.cylinder.stroke
    try:
        configuration(rig, sp / 2, sm / 2)
    except UnreachableError as exc:
        why = str(exc).split("cannot be assembled: ", 1)[-1]
        raise ParameterError(f"rig parameters horizontal.cylinder.stroke = {sp:g} m and tilt.cylinder.stroke = "
                             f"{sm:g} m do not fit the geometry: at mid-stroke (the pose of the rig's summary, "
                             f"the FRF and the linear model) the mechanism cannot be assembled ({why}); "
                             f"geometry.x1_max = {rig.geometry.x1_max:g} m") from None


def _read_toml(path: Path | str, what: str) -> dict[str, Any]:
    from ._files import check_regular_file
    if not isinstance(path, (str, Path)):
        raise ParameterError(f"{what} = {path!r} must be a path (str or pathlib.Path)")
    if str(path).strip() == "":
        raise ParameterError(f"{what} = {str(path)!r}: give a file name")
    check_regular_file(path, what)
    try:
        with open(path, "rb") as fh:
            data = fh.read()
        return tomllib.loads(data.decode("utf-8-sig"))       # a byte-order mark (Windows editors) skipped
    except UnicodeDecodeError:
        raise ParameterError(f"{what} {str(path)!r} is not UTF-8 text (binary, or UTF-16?): TOML "
                             "files are UTF-8") from None
    except FileNotFoundError:
        raise ParameterError(f"{what} {str(path)!r} does not exist") from None
    except OSError as exc:
        raise ParameterError(f"{what} {str(path)!r} cannot be read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{what} {str(path)!r} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ParameterError(f"{what} {str(path)!r} nests too deeply to be read (arrays or tables past "
                             "Python's recursion limit): digtwin's TOML files are a few tables deep") from None


def _from_tree(tree: Mapping[str, Any], where: str, base: Rig | None) -> Rig:
    tree = dict(tree)
    name = tree.pop("name", None)
    if name is not None and not isinstance(name, str):
        raise ParameterError(f"rig file {where}: name = {name!r} must be a string (the rig's name)")
    desc = tree.pop("description", None)
    if desc is not None and not isinstance(desc, str):
        raise ParameterError(f"rig file {where}: description = {desc!r} must be a string")
    flat_in = _flatten(tree)
    flat = base.values() if base is not None else {}
    sources = dict(base.sources) if base is not None else {}
    for key, raw in flat_in.items():
        spec = _spec(key)
        flat[key] = _convert(spec, raw, where)
        sources[key] = _source_of(raw, f"user file {where}")
    return _build(str(name) if name is not None else (base.name if base else "rig"), flat, sources)


def merge_overrides(tree: Mapping[str, Any], overrides: Mapping[str, Any], where: str = "rig file") -> dict:
    """A rig file's tree with `overrides` ``{dotted name: value or {value, unit, source}}``
    merged in, checked: the result must load (on top of the default rig), so a bad
    merge raises ParameterError before anything is written."""
    import copy
    out = copy.deepcopy(dict(tree))
    for key, val in overrides.items():
        _spec(key)
        node = out
        *parts, leaf = key.split(".")
        for p in parts:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise ParameterError(f"{where}: {p!r} is a value, not a table, so {key} cannot go under it")
            node = nxt
        node[leaf] = dict(val) if isinstance(val, Mapping) else val
    _from_tree(out, where, default_rig())
    return out


_DEFAULT: Rig | None = None


def default_rig() -> Rig:
    """The seed's lab rig (``data/default_rig.toml``), loaded once."""
    global _DEFAULT
    if _DEFAULT is None:
        text = resources.files("digtwin").joinpath("data/default_rig.toml").read_bytes()
        _DEFAULT = _from_tree(tomllib.loads(text.decode()), "default_rig.toml", None)
    return _DEFAULT


def _in_file(exc, kind: str, path):
    """`exc` again (its class), its message prefixed with the file it is about."""
    msg = str(exc)
    return exc if msg.startswith(kind) else type(exc)(f"{kind} {str(path)!r}: {msg}")


def load_rig(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> Rig:
    """Load a rig.

    Parameters
    ----------
    path : str or Path, optional
        A TOML rig file, read on top of the default rig (it may set any subset
        of the known keys). None: the default rig, the seed's lab rig.
    overrides : dict, optional
        ``{dotted name: value}``. A value is a number in SI units (Pa, m^3/s, ...;
        NumPy scalars too, so ``load_rig(overrides=rig.values())`` reproduces `rig`),
        a string with a unit (``"19 l/min"``, ``"70 bar"``; without one it is SI), or a
        table ``{"value": ..., "unit": ..., "source": ...}`` (its number needs its unit
        here: a rig file's unitless table is in the edge unit, a bare number here SI, so
        a unitless table is refused rather than guessed).

    Returns
    -------
    Rig

    Raises
    ------
    ParameterError
        Unknown key (with the nearest known one), wrong type, unknown or
        incompatible unit, value out of range, inconsistent values, or a start
        pose that cannot be reached.
    """
    rig = default_rig()
    if path is not None and not isinstance(path, (str, Path)) or isinstance(path, bool):
        raise ParameterTypeError(f"path = {path!r:.60} must be a rig file's path (str or pathlib.Path) or None")
    if path is not None:
        tree = _read_toml(path, "rig file")
        try:
            rig = _from_tree(tree, str(path), rig)
        except DigtwinError as exc:
            raise _in_file(exc, "rig file", path) from None
    if overrides:
        rig = rig.with_overrides(overrides)
    return rig
