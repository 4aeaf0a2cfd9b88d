"""Checks of the public API's arguments: a bad argument raises a digtwin error that
names the argument, its value and what is allowed, before it reaches the numerics."""

from __future__ import annotations

import numpy as np

from .errors import ParameterError, ParameterTypeError

__all__ = ["require_rig", "real_array", "real", "load_mass", "whole", "learned_correction", "divides"]


def divides(period: float, interval: float) -> bool:
    """Whether `interval` is a whole number of `period`s (to 1e-9 of one), a period of 0
    (a continuous controller) dividing every interval."""
    if period <= 0:
        return True
    q = interval / period
    return abs(q - round(q)) <= 1e-9 * q


def whole(value, name: str, lo: int, hi: int | None = None) -> int:
    """A whole number in [lo, hi] (not a bool, not a float)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ParameterTypeError(f"{name} = {_show(value)} must be a whole number")
    v = int(value)
    if v < lo or (hi is not None and v > hi):
        raise ParameterError(f"{name} = {v} is out of range [{lo}, {'...' if hi is None else hi}]")
    return v


def require_rig(rig, name: str = "rig"):
    """`rig` must be a :class:`digtwin.rig.Rig` (from :func:`digtwin.load_rig`): known by
    the mark the class carries, so that this module (below rig.py) imports nothing above it."""
    if not getattr(type(rig), "_digtwin_rig", False):
        raise ParameterTypeError(f"{name} = {_show(rig)} must be a digtwin Rig (from digtwin.load_rig())")
    return rig


def _show(value) -> str:
    """`value` for a message: its repr, or a long one cut, with its length said where
    the cut would hide its size (an integer of 401 digits is not its first 57)."""
    text = repr(value)
    if len(text) <= 60:
        return text
    if isinstance(value, int) and not isinstance(value, bool):
        return f"{text[:12]}... (an integer of {len(text.lstrip('-'))} digits)"
    if isinstance(value, str):
        return f"{text[:40]}...' ({len(value)} characters)"
    return text[:57] + "..."


def real_array(value, name: str, unit: str) -> np.ndarray:
    """`value` as a float array [SI]: a number, a NumPy scalar, an array-like of numbers,
    or a string with a unit ("20 mm"; without one it is `unit`, SI). Not None, bools or
    complex numbers, nor masked arrays (their hidden values would be used)."""
    if np.ma.isMaskedArray(value):
        raise ParameterTypeError(f"{name} is a masked array: fill or drop the masked values first "
                                 "(np.ma.filled, or .compressed())")
    if isinstance(value, str):
        from . import units
        try:
            v, u = units.parse_quantity(value)
        except ValueError as exc:
            raise ParameterTypeError(f"{name} = {_show(value)} is not a number with an optional unit: {exc}") from None
        if u is not None and not units.compatible(u, units.si_unit(unit) if units.known(unit) else unit):
            raise ParameterError(f"{name} = {_show(value)}: unit {u!r} does not convert to {unit}")
        # in the argument's own unit (SI, or a named one such as Hz)
        si = np.asarray(units.to_si(v, u) / units.to_si(1.0, unit) if u and units.known(unit) else v, dtype=float)
        if not np.isfinite(si):
            raise ParameterError(f"{name} = {_show(value)} is beyond any float in {unit}")
        return si
    if value is None or isinstance(value, (bytes, bool, np.bool_)):
        raise ParameterTypeError(f"{name} = {_show(value)} must be a number or an array of numbers [{unit}]")
    if isinstance(value, (list, tuple)) and any(isinstance(v, str) for v in value):
        # a short list of quantities, each with its own unit: ("20 mm", "142 mm")
        return np.array([real_array(v, f"{name}[{k}]", unit) for k, v in enumerate(value)], dtype=float)
    try:
        complex_ = np.iscomplexobj(value)
    except (TypeError, ValueError):          # ragged: np.asarray below says so
        complex_ = False
    if complex_:
        raise ParameterTypeError(f"{name} = {_show(value)} is complex: it must be real [{unit}]")
    if isinstance(value, (list, tuple)) and value and isinstance(value[0], (np.timedelta64, np.datetime64)):
        value = np.asarray(value)
    kind = getattr(getattr(value, "dtype", None), "kind", None)
    if kind == "b" or _holds_bools(value):
        # True is 1 to NumPy: a column of flags read as 1 m and 0 m would run without a word
        raise ParameterTypeError(f"{name} = {_show(value)} holds booleans (True/False): it must be numbers [{unit}]")
    if kind in ("m", "M"):
        # a typed time (timedelta64[ms], datetime64): its count of ticks is not seconds
        if unit != "s":
            raise ParameterTypeError(f"{name} = {_show(value)} is a time ({value.dtype}): it must be numbers [{unit}]")
        from .units import typed_seconds
        return np.asarray(typed_seconds(value), dtype=float)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ParameterTypeError(f"{name} = {_show(value)} must be a number or an array of numbers [{unit}]") from None
    if arr.dtype.kind != "f":
        raise ParameterTypeError(f"{name} = {_show(value)} must be a number or an array of numbers [{unit}]")
    return arr


def _holds_bools(value) -> bool:
    """Whether a (nested) list or tuple holds a bool, or a bool array, anywhere."""
    if not isinstance(value, (list, tuple)):
        return False
    try:
        items = np.asarray(value, dtype=object).ravel()
    except (TypeError, ValueError):          # ragged: the float conversion says so
        return False
    return any(isinstance(v, (bool, np.bool_)) or (isinstance(v, np.ndarray) and v.dtype.kind == "b")
               for v in items)


def _plain_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def real(value, name: str, unit: str, lo: float | None = None, hi: float | None = None,
         open_lo: bool = False) -> float:
    """`value` as one finite float within [lo, hi] (or (lo, hi] with `open_lo`)."""
    arr = real_array(value, name, unit)
    if arr.ndim != 0 and arr.size != 1:
        raise ParameterError(f"{name} = {_show(value)} must be one number [{unit}]")
    v = float(arr.reshape(()))
    u = "" if unit in ("", "-", "1") else f" {unit}"            # a dimensionless number shown bare
    given = f" ({value.strip()!r})" if isinstance(value, str) and not _plain_number(value) else ""
    if not np.isfinite(v):
        raise ParameterError(f"{name} = {v!r}{u}{given} is not finite")
    if (lo is not None and (v < lo or (open_lo and v == lo))) or (hi is not None and v > hi):
        from .units import show_outside
        vs, los, his = show_outside(v, lo, hi)
        raise ParameterError(f"{name} = {vs}{u}{given} is out of range {'(' if open_lo else '['}{los}, {his}"
                             f"{')' if hi is None else ']'}{u}")
    return v


def learned_correction(value, name: str = "correction"):
    """A learned feedforward ``(t0, dt, table)``: t0 [s] within 1000 s of the cycle's
    start, dt [s] in [1e-5, 1], `table` (n >= 2, 2) finite currents [A] of at most 1 A
    (no servovalve takes more); returned as ``(float, float, array)``."""
    if not isinstance(value, (tuple, list)) or len(value) != 3:
        raise ParameterError(f"{name} = {_show(value)} must be (t0 [s], dt [s], currents (n, 2) [A])")
    t0 = real(value[0], f"{name} t0", "s", -1e3, 1e3)
    dt = real(value[1], f"{name} dt", "s", 1e-5, 1.0)
    table = real_array(value[2], f"{name} currents", "A")
    if table.ndim != 2 or table.shape[1] != 2 or table.shape[0] < 2:
        raise ParameterError(f"{name} currents have the shape {table.shape}: they must be (n >= 2, 2), one "
                             "column per actuator")
    if not np.all(np.isfinite(table)):
        raise ParameterError(f"{name} currents hold {int(np.sum(~np.isfinite(table)))} values that are not finite")
    if np.max(np.abs(table)) > 1.0:
        raise ParameterError(f"{name}: a learned current of {np.max(np.abs(table)):.3g} A is beyond any "
                             "servovalve's (at most 1 A)")
    return t0, dt, table


def load_mass(rig, value) -> float:
    """A load mass in the bucket [kg]: None (the rig's), or finite within the rig
    parameter ``masses.load_mass``'s range."""
    if value is None:
        return rig.masses.load_mass
    lo, hi = rig.allowed_range("masses.load_mass")
    return real(value, "load_mass", "kg", lo, hi)
