"""Unit conversion, in one place.

Everything inside digtwin is SI (m, kg, s, N, Pa, m^3/s, rad). Units other
than SI appear only at the edges (TOML files, the CLI, figures, reports), and
every conversion between them goes through this module.

Each unit is known by a string and maps to a factor and the SI unit it
converts to: ``value_si = value * factor``. Two units are compatible when they
map to the same SI unit.
"""

from __future__ import annotations

import functools
import math
import re

__all__ = ["UNITS", "to_si", "from_si", "compatible", "parse_quantity", "normalise", "known",
           "show_outside", "si_unit", "base_exponents", "BAR", "LPM", "MM", "DEG"]

#: Common factors, for code at the edges (plots, reports) that wants them by name.
BAR = 1e5            # Pa per bar
LPM = 1e-3 / 60.0    # m^3/s per l/min
MM = 1e-3            # m per mm
DEG = math.pi / 180  # rad per degree

#: unit string -> (factor to SI, SI unit string)
UNITS: dict[str, tuple[float, str]] = {
    # dimensionless
    "-": (1.0, "-"),
    "%": (0.01, "-"),
    # length
    "m": (1.0, "m"),
    "cm": (1e-2, "m"),
    "mm": (MM, "m"),
    "um": (1e-6, "m"),
    "in": (0.0254, "m"),
    "ft": (0.3048, "m"),
    # area
    "m^2": (1.0, "m^2"),
    "cm^2": (1e-4, "m^2"),
    "mm^2": (1e-6, "m^2"),
    "in^2": (0.0254 ** 2, "m^2"),
    # volume
    "m^3": (1.0, "m^3"),
    "l": (1e-3, "m^3"),
    "cm^3": (1e-6, "m^3"),
    "ml": (1e-6, "m^3"),
    "in^3": (0.0254 ** 3, "m^3"),
    "gal": (3.785411784e-3, "m^3"),
    # mass, inertia
    "kg": (1.0, "kg"),
    "g": (1e-3, "kg"),
    "kg*m^2": (1.0, "kg*m^2"),
    # time, frequency
    "s": (1.0, "s"),
    "ms": (1e-3, "s"),
    "us": (1e-6, "s"),
    "min": (60.0, "s"),
    "rad/s": (1.0, "rad/s"),
    "Hz": (2.0 * math.pi, "rad/s"),
    "kHz": (2.0 * math.pi * 1e3, "rad/s"),
    # angle
    "rad": (1.0, "rad"),
    "deg": (DEG, "rad"),
    # kinematics
    "m/s": (1.0, "m/s"),
    "mm/s": (MM, "m/s"),
    "cm/s": (1e-2, "m/s"),
    "m/s^2": (1.0, "m/s^2"),
    "mm/s^2": (MM, "m/s^2"),
    "m/s^3": (1.0, "m/s^3"),
    "mm/s^3": (MM, "m/s^3"),
    # force, pressure
    "N": (1.0, "N"),
    "kN": (1e3, "N"),
    "lbf": (4.4482216152605, "N"),
    "N*s/m": (1.0, "N*s/m"),
    "s/m": (1.0, "s/m"),
    "N/m": (1.0, "N/m"),
    "kN/mm": (1e6, "N/m"),
    "Pa": (1.0, "Pa"),
    "kPa": (1e3, "Pa"),
    "MPa": (1e6, "Pa"),
    "GPa": (1e9, "Pa"),
    "bar": (BAR, "Pa"),
    "mbar": (1e2, "Pa"),
    "psi": (6894.757293168361, "Pa"),
    # flow, leakage
    "m^3/s": (1.0, "m^3/s"),
    "l/min": (LPM, "m^3/s"),
    "l/s": (1e-3, "m^3/s"),
    "cm^3/s": (1e-6, "m^3/s"),
    "l/h": (1e-3 / 3600.0, "m^3/s"),
    "gal/min": (3.785411784e-3 / 60.0, "m^3/s"),
    "m^3/(s*Pa)": (1.0, "m^3/(s*Pa)"),
    "(l/min)/bar": (LPM / BAR, "m^3/(s*Pa)"),
    # electrical chain of the controller
    "V": (1.0, "V"),
    "V/m": (1.0, "V/m"),
    "V/mm": (1e3, "V/m"),
    "V/V": (1.0, "V/V"),
    "A": (1.0, "A"),
    "mA": (1e-3, "A"),
    "uA": (1e-6, "A"),
    "A/V": (1.0, "A/V"),
    "mA/V": (1e-3, "A/V"),
    # soil
    "kg/m^3": (1.0, "kg/m^3"),
    "N/m^3": (1.0, "N/m^3"),
}


_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?inf|nan)\s*(.*?)\s*$",
                       re.IGNORECASE)


#: the usual other spellings of the units above
_ALIASES = {"L": "l", "lpm": "l/min", "L/min": "l/min", "L/s": "l/s", "sec": "s", "msec": "ms",
            "µs": "us", "μs": "us", "µm": "um", "μm": "um", "µA": "uA", "μA": "uA", "micron": "um",
            "cc/s": "cm^3/s", "ccm": "cm^3", "cm3": "cm^3", "m3": "m^3", "m2": "m^2", "cm2": "cm^2",
            "mm2": "mm^2", "m3/s": "m^3/s", "Ns/m": "N*s/m", "kgm^2": "kg*m^2", "kg m^2": "kg*m^2",
            "rad/sec": "rad/s", "cc": "cm^3", "mL": "ml", "gpm": "gal/min", "GPM": "gal/min",
            "in2": "in^2", "in3": "in^3", "degree": "deg", "degrees": "deg", "°": "deg", "1": "-", "": "-"}


def normalise(unit: str) -> str:
    """The canonical spelling of `unit`: spaces and middle dots between factors as ``*``,
    ``²``/``³`` as ``^2``/``^3``, litres as ``l`` (``"N s/m"``, ``"N·s/m"`` -> ``"N*s/m"``;
    ``"L/min"`` -> ``"l/min"``)."""
    if not isinstance(unit, str):
        from .errors import ParameterTypeError
        raise ParameterTypeError(f"unit = {unit!r:.40} must be a string such as 'bar' or 'mm'")
    return _normalise(unit)


@functools.lru_cache(maxsize=1024)
def _normalise(unit: str) -> str:
    """:func:`normalise` of a string (cached: a sweep converts the same few units for
    every point)."""
    u = unit.strip()
    u = u.replace("²", "^2").replace("³", "^3").replace("·", "*").replace("⋅", "*")
    u = re.sub(r"\s*\*\s*", "*", u)
    u = re.sub(r"(?<=[A-Za-z0-9)])\s+(?=[A-Za-z(])", "*", u)
    u = re.sub(r"\s+", "", u)
    if u in UNITS:
        return u
    if u in _ALIASES:
        return _ALIASES[u]
    if u.replace("*", " ") in _ALIASES:
        return _ALIASES[u.replace("*", " ")]
    # litres with a capital L: L/min, mL
    v = re.sub(r"(?<![A-Za-z])L(?![A-Za-z])", "l", u)
    return _ALIASES.get(v, v)


def _lookup(unit: str) -> tuple[float, str]:
    try:
        return UNITS[normalise(unit)]
    except KeyError:
        from .errors import ParameterError
        raise ParameterError(f"unknown unit {unit!r}; known units: "
                         + ", ".join(sorted(UNITS))) from None


def known(unit: str) -> bool:
    """Whether `unit` (in any spelling :func:`normalise` accepts) is known."""
    return normalise(unit) in UNITS


def si_unit(unit: str) -> str:
    """The SI unit that `unit` converts to ('Hz' -> its SI spelling, 'l/min' -> 'm^3/s')."""
    return _lookup(unit)[1]


#: SI units digtwin writes, as powers of the SI base units (and rad, as FMI counts it)
_BASE = {"-": {}, "m": {"m": 1}, "kg": {"kg": 1}, "s": {"s": 1}, "A": {"A": 1}, "rad": {"rad": 1},
         "N": {"kg": 1, "m": 1, "s": -2}, "Pa": {"kg": 1, "m": -1, "s": -2}, "V": {"kg": 1, "m": 2, "s": -3, "A": -1}}


def base_exponents(unit: str) -> dict[str, int]:
    """An SI unit string as powers of the base units, none zero: ``"m^3/(s*Pa)"`` ->
    ``{"m": 4, "s": 1, "kg": -1}``; ``"V/V"`` and ``"-"`` -> ``{}`` (for FMI's BaseUnit)."""
    from .errors import ParameterError
    text = normalise(unit)
    num, _, den = text.partition("/")
    out: dict[str, int] = {}
    for part, sign in ((num, 1), (den, -1)):
        part = part.strip().removeprefix("(").removesuffix(")")
        for factor in filter(None, part.split("*")):
            sym, _, power = factor.partition("^")
            if sym not in _BASE or (power and not power.isdigit()) or "/" in den:
                raise ParameterError(f"unit = {unit!r} is not a product of the SI units {sorted(_BASE)}")
            for base, n in _BASE[sym].items():
                out[base] = out.get(base, 0) + sign * n * int(power or 1)
    return {b: n for b, n in out.items() if n}


def compatible(unit: str, si_unit: str) -> bool:
    """True when `unit` converts to `si_unit`."""
    return _lookup(unit)[1] == si_unit


def _numeric(value):
    if value is None or isinstance(value, (str, bytes, bool)):
        from .errors import ParameterTypeError
        raise ParameterTypeError(f"value = {value!r:.40} must be a number or an array of numbers")
    if isinstance(value, (list, tuple)):
        import numpy as np
        from .errors import ParameterTypeError
        try:
            return np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ParameterTypeError(f"value = {value!r:.40} must be a number or an array of numbers") from None
    return value


def to_si(value, unit: str):
    """Convert `value` (float or array) given in `unit` to SI."""
    return _numeric(value) * _lookup(unit)[0]


def from_si(value, unit: str):
    """Convert `value` (float or array) in SI to `unit`."""
    return _numeric(value) / _lookup(unit)[0]


def parse_quantity(text: str) -> tuple[float, str | None]:
    """Parse ``"19"`` or ``"19 l/min"`` into ``(19.0, None)`` or ``(19.0, "l/min")``.

    Raises ValueError when the number does not parse, is not finite, or the unit is
    unknown (TypeError, as ParameterTypeError, when `text` is not a string).
    """
    if not isinstance(text, str):
        from .errors import ParameterTypeError
        raise ParameterTypeError(f"text = {text!r:.40} must be a string such as '70 bar'")
    from .errors import ParameterError
    m = _QUANTITY.match(text)
    if m is None:
        raise ParameterError(f"{text.strip()!r} does not start with a number")
    value = float(m.group(1))
    if not math.isfinite(value):
        raise ParameterError(f"{m.group(1).strip()!r} is not finite")
    if value == 0.0 and any(c in "123456789" for c in m.group(1).lower().split("e")[0]):
        raise ParameterError(f"{m.group(1).strip()!r} is below any float (it would be read as 0)")
    unit = m.group(2).strip()
    if not unit:
        return value, None
    _lookup(unit)
    return value, unit


def show_outside(value: float, lo: float | None, hi: float | None, digits: int = 6) -> tuple[str, str, str]:
    """``(value, lo, hi)`` as text, all at the fewest significant digits (`digits` or more)
    at which the value, outside [lo, hi], also reads outside it: 1000.00001 against
    1000 is "1000.00001", not "1000" (None: an open end, shown as "-inf" / "inf")."""
    def fmt(x, p):
        if x is None:
            return "-inf" if x is lo else "inf"
        s, r = f"{x:.{p}g}", repr(float(x))
        return r if len(r) < len(s) else s          # 0.1, not 0.10000000000000001
    if not ((lo is not None and value < lo) or (hi is not None and value > hi)):
        return fmt(value, digits), fmt(lo, digits), fmt(hi, digits)      # on an open end
    for p in range(digits, 18):
        v, a, b = fmt(value, p), fmt(lo, p), fmt(hi, p)
        if (lo is not None and value < lo and float(v) < float(a)) or (hi is not None and value > hi
                                                                        and float(v) > float(b)):
            return v, a, b
    return fmt(value, 17), fmt(lo, 17), fmt(hi, 17)



def typed_seconds(values):
    """A typed time array (NumPy ``timedelta64`` / ``datetime64`` of any resolution, as
    pandas and Parquet's duration and timestamp columns give them) in seconds as floats:
    a duration as its length, a timestamp since the Unix epoch. ``None`` for an array of
    any other type. (Read as plain numbers, a ``timedelta64[ms]`` column is its count of
    milliseconds: a 1.7 s reference would run 1700 s.)"""
    import numpy as np
    a = np.asarray(values)
    if a.dtype.kind == "m":
        return a / np.timedelta64(1, "s")          # NaT -> nan
    if a.dtype.kind == "M":
        return (a - np.datetime64(0, "s")) / np.timedelta64(1, "s")
    return None
