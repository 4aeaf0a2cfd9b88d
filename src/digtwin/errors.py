"""Exceptions of digtwin.

All subclass builtins, so ``except ValueError`` catches bad input of any kind.
Messages are one line and name the field, the value and what is allowed.
"""

from __future__ import annotations

__all__ = ["PhysicsWarning", "DigtwinError", "ParameterError", "ParameterTypeError", "UnreachableError", "SimulationError", "PlanningError"]


class DigtwinError(Exception):
    """Base class of every error digtwin raises on purpose."""


class ParameterError(DigtwinError, ValueError):
    """A parameter (rig, task, option) is missing, unknown, of the wrong type or out of range."""


class ParameterTypeError(ParameterError, TypeError):
    """An argument of the wrong kind (None, text where a number belongs, not a Rig): both a
    ParameterError (a ValueError) and a TypeError."""


class UnreachableError(DigtwinError, ValueError):
    """A point lies outside the workspace, or piston positions lie outside their strokes."""


class SimulationError(DigtwinError, RuntimeError):
    """A numerical failure during simulation; the message carries the time and the state."""


class PlanningError(DigtwinError, ValueError):
    """A planned trajectory breaks a limit; the message says which, where, and what to try."""


def sample_error(text: str, index) -> ParameterError:
    """A ParameterError about one sample of a record or reference, `index` counting from 0:
    `text` names it where it holds ``{sample}`` ("sample 101", counting from 1, as a
    spreadsheet's rows and a logger's sample numbers do); the error keeps ``sample`` (from
    0), so an edge that read the samples from a file can name the file's line."""
    err = ParameterError(text.replace("{sample}", f"sample {int(index) + 1}"))
    err.sample = int(index)
    return err


class PhysicsWarning(UserWarning):
    """The run asks for what the machine cannot do (a load the supply cannot hold); the
    result models it (the load sinks) and its summary says so."""
