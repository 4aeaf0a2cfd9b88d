"""Compiled-kernel variants without a second copy of their source.

A numba kernel resolves the functions it calls from its module's globals when it
is compiled, and inlines them. :func:`variant` makes a new kernel from the same
Python code with some of those names bound to other functions (a plant with
LuGre friction instead of the smooth law, say), compiled and cached on its own
under its own name. The default kernel keeps no trace of the variant: no runtime
branch, no extra code for the compiler to weigh, and the variant is compiled
only when something uses it.
"""

from __future__ import annotations

import types

from numba import njit

__all__ = ["variant"]


def variant(kernel, name: str, **bindings):
    """A numba dispatcher compiled from ``kernel``'s Python function with the globals in
    `bindings` replaced, its own `name` (which names its cache files) and the same
    options (fast-math, inlining), cached. With ``NUMBA_DISABLE_JIT=1`` the kernels
    are plain functions and so is the variant."""
    f = getattr(kernel, "py_func", kernel)
    missing = [k for k in bindings if k not in f.__code__.co_names]
    if missing:
        raise ValueError(f"variant {name}: {kernel.__name__} does not use {', '.join(missing)}")
    g = dict(f.__globals__)
    g.update(bindings)
    new = types.FunctionType(f.__code__, g, name, f.__defaults__, f.__closure__)
    new.__qualname__ = name
    new.__module__ = f.__module__
    new.__doc__ = f.__doc__
    opts = {k: v for k, v in getattr(kernel, "targetoptions", {}).items() if k != "nopython"}
    return njit(cache=True, **opts)(new)
