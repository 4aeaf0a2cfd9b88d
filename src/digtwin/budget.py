"""The memory budget of arrays that grow with a run's length x its sample rate
(simulation records, references, sampled trajectories): checked before they are
allocated, so a run of 1e9 s is a clear error, not a MemoryError.

The budget is 2 GiB by default; ``DIGTWIN_MEMORY_BUDGET`` (bytes, or e.g. "8 GiB") in
the environment changes it. The files a command writes get a budget of their own,
1 GiB by default (``DIGTWIN_OUTPUT_BUDGET``): a dig cycle of an hour at 1 kHz would
write about 5 GB of CSV, JSON and .mat, and take many minutes to.
"""

from __future__ import annotations

import math
import os

from .errors import ParameterError

__all__ = ["memory_budget", "check_allocation", "check_memory", "output_budget", "check_output"]

_DEFAULT = 2 * 1024 ** 3
_UNITS = {"b": 1, "kib": 1024, "mib": 1024 ** 2, "gib": 1024 ** 3, "tib": 1024 ** 4,
          "kb": 1e3, "mb": 1e6, "gb": 1e9, "tb": 1e12}


def _budget(var: str, default: float) -> float:
    text = os.environ.get(var, "").strip()
    if not text:
        return float(default)
    parts = text.replace(",", "").split()
    if len(parts) > 2:
        raise ParameterError(f"{var} = {text!r} is not a size (e.g. 4294967296 or '4 GiB')")
    try:
        value = float(parts[0])
        factor = _UNITS[parts[1].lower()] if len(parts) > 1 else 1
    except (ValueError, KeyError, IndexError):
        raise ParameterError(f"{var} = {text!r} is not a size (e.g. 4294967296 or '4 GiB')") from None
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(f"{var} = {text!r} must be a positive, finite size (e.g. 4294967296 or '4 GiB')")
    return value * factor


def memory_budget() -> float:
    """The budget [bytes]: DIGTWIN_MEMORY_BUDGET, or 2 GiB."""
    return _budget("DIGTWIN_MEMORY_BUDGET", _DEFAULT)


def output_budget() -> float:
    """The budget of a command's files [bytes]: DIGTWIN_OUTPUT_BUDGET, or 1 GiB."""
    return _budget("DIGTWIN_OUTPUT_BUDGET", 1024 ** 3)


#: bytes a sampled number takes in the files (CSV ~17 with its comma, JSON ~20, .mat 8)
BYTES_PER_NUMBER = 45.0


def check_output(rows: float, columns: int, what: str, fix: str) -> None:
    """Refuse, before the work, a set of files of `rows` x `columns` samples (in CSV,
    JSON and .mat) over the output budget; the message names `what`, the estimate,
    the budget and `fix`."""
    budget = output_budget()
    nbytes = float(rows) * columns * BYTES_PER_NUMBER
    if not math.isfinite(nbytes) or nbytes > budget:
        raise ParameterError(f"{what} would write {rows:.4g} samples x {columns} columns, about {_size(nbytes)} of "
                             f"CSV, JSON and .mat, over the output budget of {_size(budget)} "
                             f"(DIGTWIN_OUTPUT_BUDGET): {fix}")


def _size(nbytes: float) -> str:
    for unit, f in (("TiB", 1024 ** 4), ("GiB", 1024 ** 3), ("MiB", 1024 ** 2)):
        if nbytes >= f:
            return f"{nbytes / f:.3g} {unit}"
    return f"{nbytes / 1024:.3g} KiB"


def check_allocation(rows: float, columns: int, what: str, fix: str) -> None:
    """Refuse `rows` x `columns` float64 when it exceeds the budget (or is not finite):
    the message names `what`, the size, the budget, and `fix` (what to change)."""
    budget = memory_budget()
    if not math.isfinite(rows):
        raise ParameterError(f"{what} would need an unbounded number of samples: {fix}")
    nbytes = float(rows) * columns * 8.0
    if nbytes > budget:
        raise ParameterError(f"{what} needs {rows:.4g} samples x {columns} columns = {_size(nbytes)}, over the "
                             f"memory budget of {_size(budget)} (DIGTWIN_MEMORY_BUDGET): {fix}")


def check_memory(nbytes: float, what: str, fix: str) -> None:
    """Refuse work that keeps about `nbytes` in memory (an estimate from its counts, such
    as a Monte Carlo's runs) beyond the budget: the message names `what`, the estimate,
    the budget and `fix`."""
    budget = memory_budget()
    if not math.isfinite(nbytes) or nbytes > budget:
        raise ParameterError(f"{what} keeps about {_size(nbytes)} in memory, over the memory budget of "
                             f"{_size(budget)} (DIGTWIN_MEMORY_BUDGET): {fix}")
