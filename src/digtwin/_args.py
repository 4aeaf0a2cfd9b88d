"""Checks of the public API's arguments: a bad argument raises a digtwin error that
names the argument, its value and what is allowed, before it reaches the numerics."""

from __future__ import annotations

import numpy as np

from .errors import ParameterError, ParameterTypeError

__all__ = ["require_rig", "real_array", "real", "load_mass"]


def require_rig(rig, name: str = "rig"):
    """`rig` must be a :class:`digtwin.rig.Rig` (from :func:`digtwin.load_rig`)."""
    from .rig import Rig
    if not isinstance(rig, Rig):
        raise ParameterTypeError(f"{name} = {_show(rig)} must be a digtwin Rig (from digtwin.load_rig())")
    return rig


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def real_array(value, name: str, unit: str) -> np.ndarray:
    """`value` as a float array: a number, a NumPy scalar or an array-like of numbers
    (not None, text or bools)."""
    if value is None or isinstance(value, (str, bytes, bool, np.bool_)):
        raise ParameterTypeError(f"{name} = {_show(value)} must be a number or an array of numbers [{unit}]")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterTypeError(f"{name} = {_show(value)} must be a number or an array of numbers [{unit}]") from None
    if arr.dtype.kind != "f":
        raise ParameterTypeError(f"{name} = {_show(value)} must be a number or an array of numbers [{unit}]")
    return arr


def real(value, name: str, unit: str, lo: float | None = None, hi: float | None = None,
         open_lo: bool = False) -> float:
    """`value` as one finite float within [lo, hi] (or (lo, hi] with `open_lo`)."""
    arr = real_array(value, name, unit)
    if arr.ndim != 0 and arr.size != 1:
        raise ParameterError(f"{name} = {_show(value)} must be one number [{unit}]")
    v = float(arr.reshape(()))
    if not np.isfinite(v):
        raise ParameterError(f"{name} = {v!r} {unit} is not finite")
    if (lo is not None and (v < lo or (open_lo and v == lo))) or (hi is not None and v > hi):
        left = "(" if open_lo else "["
        rng = f"{left}{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
        raise ParameterError(f"{name} = {v:g} {unit} is out of range {rng} {unit}")
    return v


def load_mass(rig, value) -> float:
    """A load mass in the bucket [kg]: None (the rig's), or finite within the rig
    parameter ``masses.load_mass``'s range."""
    if value is None:
        return rig.masses.load_mass
    from .rig import field_specs
    spec = field_specs()["masses.load_mass"]
    return real(value, "load_mass", "kg", spec.lo, spec.hi)
