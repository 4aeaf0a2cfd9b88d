"""The command line: thin. ``main`` parses the arguments, opens the command's output
set, runs the command (one module per command family: geometry, simulation, planning,
dig, identify, bench; each parses its options, calls the public API, writes and
prints), and turns every failure or interruption into one line and an exit code."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import DigtwinError
from ._common import _command_line, _print, _provenance
from .geometry import rig_summary
from .parser import build_parser

__all__ = ["main", "build_parser", "rig_summary"]


try:
    from digtwin_launch import Terminated as _Terminated, on_sigterm as _on_sigterm
except ImportError:            # pragma: no cover - the package without its launcher
    class _Terminated(BaseException):
        """SIGTERM, raised where the process is (so every staged file is cleaned up)."""

    def _on_sigterm(signum, frame):
        raise _Terminated()


#: commands whose --out folder keeps the old set's files the new run does not rewrite
_ACCUMULATING = ("bench", "identify")


def _open_output_set(args):
    """The command's output set: its --out folder (staged, swapped in at the end) and the
    files it writes elsewhere; None for a command that writes nothing."""
    from ..outputset import OutputSet, check_output_folder
    # gui saves its own sets; sweep saves its rows as they come (an interrupted sweep resumes)
    out = getattr(args, "out", None) if args.command not in ("gui", "sweep") else None
    external = [getattr(args, o, None) for o in ("write_rig", "write_spread", "learned")]
    if out is None and not any(external):
        return None
    if out is not None:
        check_output_folder(out)
    oset = OutputSet(out, command=_command_line(args), keep=args.command in _ACCUMULATING).__enter__()
    if out is not None:
        args.out = str(oset.dir)
    return oset


def _interrupted(sig_name: str, code: int, note: str = "") -> int:
    from ..outputset import OutputSet
    s = OutputSet.current
    where = note
    if note:
        s = None
    if s is not None and s.target is not None:
        where = f": {s.target} " + ("holds the complete new set" if s.committed else "left as it was")
    elif s is not None and s._external:
        where = ": " + ", ".join(str(f) for _, f in s._external) + (" written" if s.committed else " left as they were")
    sys.stderr.write(f"digtwin: interrupted ({sig_name}){where}\n")
    return code


def main(argv=None) -> int:
    """Entry point of the ``digtwin`` command."""
    import signal
    import warnings
    warnings.simplefilter("ignore")           # answers are lines of their own, never stray warnings
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if signal.getsignal(signal.SIGTERM) in (
        signal.SIG_DFL, None, _on_sigterm) else None
    from ..outputset import OutputSet
    OutputSet.current = None
    oset = None
    args = None
    started = _now()
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:          # --help, --version, or a usage error (already printed)
            return exc.code if isinstance(exc.code, int) else 2
        args._argv = None if argv is None else list(argv)
        args._oset = None
        oset = _open_output_set(args)
        args._oset = oset
        args.func(args)
        if oset is not None:
            if oset.dir is not None and args.command != "bench":
                _write_provenance(args, oset.dir, started)
            args._oset = None
            oset.__exit__(None, None, None)
            pending = getattr(args, "_pending", None)
            if pending is not None:
                _print(args, *pending, oset=oset)
    except KeyboardInterrupt:
        _abort(oset)
        return _interrupted("SIGINT", 130, getattr(args, "_interrupt_note", "") if args is not None else "")
    except _Terminated:
        _abort(oset)
        return _interrupted("SIGTERM", 143, getattr(args, "_interrupt_note", "") if args is not None else "")
    except (DigtwinError, ValueError) as exc:
        _abort(oset)
        sys.stderr.write(f"digtwin: error: {_one_line(exc)}{_left(oset)}\n")
        return 2
    except OSError as exc:
        _abort(oset)
        sys.stderr.write(f"digtwin: error: {_os_error(exc)}{_left(oset)}\n")
        return 2
    except MemoryError:
        _abort(oset)
        sys.stderr.write(f"digtwin: error: out of memory{_left(oset)}; shorten the run or lower its rate\n")
        return 2
    except Exception as exc:            # a bug: still one line, and nothing half-written
        _abort(oset)
        sys.stderr.write(f"digtwin: internal error: {type(exc).__name__}: {_one_line(exc)}{_left(oset)}; "
                         "please report it with the command line\n")
        return 2
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return 0


def _now():
    import datetime
    import time
    return datetime.datetime.now(datetime.timezone.utc), time.perf_counter()


def _write_provenance(args, folder: Path, started) -> None:
    """rig.toml (the fully resolved rig: --rig it to run it again), task.toml and
    run.json (the command, versions, seeds, start and end times, wall time)."""
    from ..io import write_json, write_toml
    rig = getattr(args, "_rig_obj", None)
    if rig is not None:
        write_toml(folder / "rig.toml", rig.to_toml_dict())
    task = getattr(args, "_task_obj", None)
    if task is not None:
        from ..trajectory import task_to_dict
        write_toml(folder / "task.toml", task_to_dict(task))
    end = _now()
    run = _provenance(args)
    run.update({"started": started[0].isoformat(timespec="milliseconds"),
                "ended": end[0].isoformat(timespec="milliseconds"), "wall_s": end[1] - started[1]})
    write_json(folder / "run.json", run)


def _abort(oset) -> None:
    from ..outputset import OutputSet
    s = oset if oset is not None else OutputSet.current     # one cut short while it was being opened
    if s is not None and not s.committed:
        s.abort()


def _left(oset) -> str:
    if oset is None or oset.target is None:
        return ""
    return f" ({oset.target} left as it was)" if oset.target.exists() else f" (nothing written to {oset.target})"


def _one_line(exc) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _os_error(exc: OSError) -> str:
    """An OSError as one line naming the file and what went wrong."""
    import errno
    what = exc.strerror or str(exc)
    name = exc.filename
    from ..outputset import OutputSet
    s = OutputSet.current
    if name is not None and s is not None:
        for staged, final in s.renames():
            name = str(name).replace(str(staged), str(final))
    hint = {errno.ENOSPC: ": free space on that disk, or give --out on another one",
            errno.EACCES: ": no permission; choose a folder you can write",
            errno.EROFS: ": the file system is read-only; choose another folder",
            errno.EDQUOT: ": the disk quota is used up"}.get(exc.errno, "")
    return f"{name}: {what}{hint}" if name is not None else f"{what}{hint}"

