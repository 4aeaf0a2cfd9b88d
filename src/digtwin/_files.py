"""Checks on the files digtwin is asked to read, below every reader (rig, task, record)."""

from __future__ import annotations

import os
from pathlib import Path

from .errors import ParameterError

__all__ = ["check_regular_file", "working_folder", "refuse_relative_without_working_folder", "WORKING_FOLDER_GONE"]


def as_path(path, what: str) -> Path:
    """`path` (a string or a path) as a Path; ParameterTypeError naming `what` otherwise."""
    import os
    if isinstance(path, bool) or not isinstance(path, (str, os.PathLike)):
        from .errors import ParameterTypeError
        raise ParameterTypeError(f"{what} = {path!r:.60} must be a path (a string or a pathlib.Path)")
    return Path(path)


def shown_path(path) -> str:
    """A path in a message of one line: as it is, or quoted with escapes when it holds a
    character that is not printable (a newline, a terminal's escape, a byte that is not UTF-8)."""
    s = str(path)
    return s if s.isprintable() else repr(s)


#: what to say when the working folder is gone (a shell left in a folder deleted under it)
WORKING_FOLDER_GONE = ("the working folder no longer exists (it was deleted or moved while this shell was in "
                       "it): cd into a folder that exists")


def working_folder():
    """The working folder, resolved; None if it no longer exists."""
    try:
        return Path(os.getcwd()).resolve()
    except (FileNotFoundError, PermissionError):
        return None


def refuse_relative_without_working_folder(path, shown: str) -> None:
    """A relative `path` (named `shown` in the message) while the working folder is gone
    cannot be resolved: refused, saying so."""
    if not Path(path).is_absolute() and working_folder() is None:
        raise ParameterError(f"{shown} is relative to the working folder, but {WORKING_FOLDER_GONE}, or give an "
                             "absolute path")


def check_regular_file(path: str | Path, what: str) -> Path:
    """`path` as a Path if it names a regular file; ParameterError otherwise (missing, a
    folder, a FIFO, a device: reading those would fail or hang)."""
    import stat
    as_path(path, what)
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        refuse_relative_without_working_folder(path, f"{what} {str(path)!r}")
        raise ParameterError(f"{what} {str(path)!r} does not exist") from None
    except OSError as exc:
        raise ParameterError(f"{what} {str(path)!r} cannot be read: {exc.strerror}") from None
    if stat.S_ISDIR(mode):
        raise ParameterError(f"{what} {str(path)!r} is a folder, not a file")
    if not stat.S_ISREG(mode):
        raise ParameterError(f"{what} {str(path)!r} is not a regular file (a pipe, socket or device): "
                             "give a file")
    return path
