"""The command line: thin. ``main`` parses the arguments, opens the command's output
set, runs the command (one module per command family: geometry, simulation, planning,
dig, identify, bench; each parses its options, calls the public API, writes and
prints), and turns every failure or interruption into one line and an exit code."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from digtwin_early import ENDING, exit_code, signal_name

from .._files import shown_path as _shown
from ..errors import DigtwinError
from ._common import _command_line, _print, _provenance, _write
from .geometry import rig_summary
from .parser import build_parser

__all__ = ["main", "build_parser", "rig_summary"]


class _Terminated(BaseException):
    """SIGTERM (or another signal of ENDING but SIGINT), raised where the process is (so
    every staged file is cleaned up)."""

    def __init__(self, signum=None):
        import signal
        self.signum = signal.SIGTERM if signum is None else signum
        super().__init__(self.signum)


def _on_sigterm(signum, frame):
    raise _Terminated(signum)


def _ours_to_replace(handler) -> bool:
    """Whether main may install its SIGTERM handler over `handler`: the default, its own,
    or the launcher's (which covers the imports before main runs)."""
    import signal
    return handler in (signal.SIG_DFL, None, _on_sigterm) or getattr(handler, "__module__", "") == "digtwin_launch"


#: commands whose --out folder keeps the old set's files the new run does not rewrite
_ACCUMULATING = ("bench", "identify")


def _open_output_set(args):
    """The command's output set: its --out folder (staged, swapped in at the end) and the
    files it writes elsewhere; None for a command that writes nothing."""
    from ..outputset import OutputSet, check_output_file, check_output_folder
    # gui saves its own sets; sweep saves its rows as they come (an interrupted sweep resumes)
    out = getattr(args, "out", None) if args.command not in ("gui", "sweep") else None
    external = [getattr(args, o, None) for o in ("write_rig", "write_spread", "learned")]
    for o, f in zip(("--write-rig", "--write-spread", "--learned"), external):
        if f is not None:
            check_output_file(f, o)
    if out is None and not any(external):
        return None
    if out is not None:
        check_output_folder(out)
    oset = OutputSet(out, command=_command_line(args), keep=args.command in _ACCUMULATING).__enter__()
    for name in ("rig", "task", "task_option", "reference", "from_csv", "spread"):
        oset.keep_input(getattr(args, name, None) if isinstance(getattr(args, name, None), str) else None)
    if out is not None:
        args.out = str(oset.dir)
    return oset


def _interrupted(sig_name: str, code: int, note: str = "") -> int:
    from ..outputset import OutputSet
    s = OutputSet.current
    where = note
    if note and not (s is not None and s.committed):     # a command's own note, unless its set is in
        s = None
    if s is not None and s.target is not None:
        where = f": {_outcome(s)}"
    elif s is not None and s._external:
        where = ": " + ", ".join(_shown(f) for _, f in s._external) + (" written" if s.committed else " left as they were")
    elif not where:           # before the command opened its output set (or it writes none)
        where = ": nothing written"
    _say(f"digtwin: interrupted ({sig_name}){where}")
    return code


#: signals received during this command (a handler may be interrupted inside a finalizer,
#: where Python swallows its exception: the record keeps it)
_PENDING: list = []


def _on_signal(signum, frame):
    """Record the signal, hold back any further one (a second Ctrl-C must not cut the
    clean-up short; main releases them when it is done) and raise."""
    import signal

    # not imported here: the signal may land while digtwin.outputset is itself being
    # imported (half initialised, without `holding` yet); then no set is being swapped
    outputset = sys.modules.get("digtwin.outputset")
    holding = getattr(outputset, "holding", None)
    first = not _PENDING
    _PENDING.append(signum)
    _hold_signals()
    if holding is not None and holding():   # a set is being swapped in: answered once it is (check_interrupt)
        return
    if first:                 # a second signal, delivered before the first was answered, is only noted
        raise KeyboardInterrupt() if signum == signal.SIGINT else _Terminated(signum)


def _record_only(signum, frame):
    _PENDING.append(signum)


def check_interrupt() -> None:
    """Raise the interruption a finalizer swallowed (called at the safe points: progress
    updates, before an output set is committed)."""
    import signal
    if _PENDING:
        raise KeyboardInterrupt() if _PENDING[0] == signal.SIGINT else _Terminated(_PENDING[0])


def _unraisable(hook):
    """sys.unraisablehook that keeps an interruption raised in a finalizer off stderr (it is
    in _PENDING and raised again at the next safe point)."""
    def quiet(info):
        if isinstance(info.exc_value, (KeyboardInterrupt, _Terminated)) or (
                info.exc_type is not None and issubclass(info.exc_type, (KeyboardInterrupt, _Terminated))):
            return
        hook(info)
    return quiet


def main(argv=None) -> int:
    """Entry point of the ``digtwin`` command."""
    import signal
    import warnings
    warnings.simplefilter("ignore")           # answers are lines of their own, never stray warnings
    _PENDING.clear()
    handlers = {}
    for sig in ENDING:
        default = signal.default_int_handler if sig == signal.SIGINT else None
        h = signal.getsignal(sig)
        if _ours_to_replace(h) or h is default or h is _on_signal:
            handlers[sig] = signal.signal(sig, _on_signal)
    hook = sys.unraisablehook
    sys.unraisablehook = _unraisable(hook)
    oset = None
    args = None
    started = _now()
    try:
        try:
            from ..outputset import OutputSet      # (a signal may land while it is imported)
            OutputSet.current = None
            parser = build_parser()
            try:
                args = parser.parse_args(argv)
            except SystemExit as exc:          # --help, --version, or a usage error (already printed)
                return exc.code if isinstance(exc.code, int) else 2
            args._argv = None if argv is None else list(argv)
            args._oset = None
            from ..budget import memory_budget, output_budget
            memory_budget(), output_budget()       # a bad DIGTWIN_*_BUDGET is refused by every command
            oset = _open_output_set(args)
            args._oset = oset
            args.func(args)
            check_interrupt()
            if oset is not None:
                if oset.dir is not None:
                    _write_provenance(args, oset.dir, started)
                check_interrupt()
                args._oset = None
                oset.__exit__(None, None, None)
                for folder, why in oset.leftover:
                    _say(f"digtwin: warning: {oset.target} holds the complete new set, but the old one could not "
                         f"be removed ({why}): it is left as {folder}; remove it by hand")
                check_interrupt()             # a signal during the swap: the new set is whole, and said so
                pending = getattr(args, "_pending", None)
                if pending is not None:
                    _print(args, *pending, oset=oset)
            return 0
        except BaseException as exc:        # no signal may cut the clean-up short
            _hold_signals()
            return _failed(exc, oset, args)
    finally:
        _release_signals(handlers)
        sys.unraisablehook = hook


def _hold_signals() -> None:
    import signal
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_BLOCK, set(ENDING))


def _release_signals(handlers) -> None:
    """Unblock, with every handler only recording (a signal held back is answered already),
    then put the earlier handlers back."""
    import signal
    for sig in handlers:
        signal.signal(sig, _record_only)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, set(ENDING))
    for sig, h in handlers.items():
        signal.signal(sig, h if h is not None else signal.SIG_DFL)


def _failed(exc, oset, args) -> int:
    """The one line and the exit code of a command that did not finish; its output set
    removed (the folder left as it was)."""
    note = getattr(args, "_interrupt_note", "") if args is not None else ""
    if isinstance(exc, KeyboardInterrupt):
        _abort(oset)
        return _interrupted("SIGINT", 130, note)
    if isinstance(exc, _Terminated):
        _abort(oset)
        return _interrupted(signal_name(exc.signum), exit_code(exc.signum), note)
    if isinstance(exc, SystemExit):
        _abort(oset)
        return exc.code if isinstance(exc.code, int) else 2
    _abort(oset)
    if _PENDING:                              # the failure came from an interruption
        return _interrupted(signal_name(_PENDING[0]), exit_code(_PENDING[0]), note)
    if isinstance(exc, (DigtwinError, ValueError)):
        line = f"digtwin: error: {_task_named(exc, args)}{_one_line(exc)}{_left(oset)}"
        if getattr(exc, "exit_code", 2) != 2:          # a closed pipe: 141, as SIGPIPE would end it
            _say(line)
            return exc.exit_code
    elif isinstance(exc, OSError) and oset is not None and oset.target is not None and oset.parent_moved():
        line = (f"digtwin: error: {_shown(oset.target.parent)}, the folder of {oset.option} {_shown(oset.target)}, "
                f"was moved or removed during the run, and the set could not be written there{_left(oset)}")
    elif isinstance(exc, OSError):
        line = f"digtwin: error: {_os_error(exc)}{_left(oset)}"
    elif isinstance(exc, MemoryError):
        line = f"digtwin: error: out of memory{_left(oset)}; shorten the run or lower its rate"
    elif isinstance(exc, RecursionError):
        line = f"digtwin: error: an input nests too deeply to be read{_left(oset)}"
    else:                                     # a bug: still one line, and nothing half-written
        line = (f"digtwin: internal error: {type(exc).__name__}: {_one_line(exc)}{_left(oset)}; "
                "please report it with the command line")
    _say(line)
    return 2


def _task_named(exc, args) -> str:
    """'task FILE: ' before a planner's refusal (a PlanningError, or any error the planner
    raised of the task: a line leaving the workspace, a path the method cannot build), so
    the one line names the file the plan came from (the planner knows setpoints, not files)."""
    from ..errors import PlanningError
    task_file = getattr(args, "_task_file", None) if args is not None else None
    if not (isinstance(exc, PlanningError) or getattr(exc, "of_task", False)) or task_file is None:
        return ""
    if task_file.startswith("("):               # "(the shipped dig task)"
        return f"{task_file[1:-1]}: "
    return f"task file {str(task_file)!r}: "        # as a reading error names it


def _say(line: str) -> None:
    try:
        _write(sys.stderr, line + "\n")
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):
        pass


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
    if getattr(args, "_task_tree", None) is not None:
        # the task as given (a sweep's points take their default limits from their own rigs:
        # the nominal rig's, written out, would hold every point to them when run again)
        write_toml(folder / "task.toml", args._task_tree)
    elif task is not None:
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


def _outcome(oset) -> str:
    """What a command cut short left of its output folder, the one wording of an error's
    and an interruption's line."""
    if oset.committed:                        # a failure after the set was swapped in (printing it)
        return f"{_shown(oset.target)} holds the complete new set"
    return (f"{_shown(oset.target)} left as it was" if os.path.lexists(oset.target)
            else f"nothing written to {_shown(oset.target)}")


def _left(oset) -> str:
    if oset is None or oset.target is None:
        return ""
    return f" ({_outcome(oset)})"


def _one_line(exc) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _free_bytes(path) -> float:
    """Free bytes on the disk of `path` (its nearest existing folder); inf if unknown."""
    import os
    p = Path(path)
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        st = os.statvfs(p if p.is_dir() else p.parent)
    except (OSError, AttributeError):
        return float("inf")
    return float(st.f_bavail * st.f_frsize)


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
            if Path(name).parent == staged.parent and staged.name.removesuffix(".tmp") in Path(name).name:
                name = str(final)             # a temporary file of the staged one (or the old one aside)
    if name is not None and ".staging-" in str(name):
        name = str(name).split(".staging-")[0].rstrip(".") or name
    option = "--out"
    if s is not None:
        places = s.places()
        if name is None and exc.errno == errno.ENOSPC:
            # a write that names no file: the disk that is full is the one to name
            full = [(p, o) for p, o in places if _free_bytes(p) < 1 << 20]
            if full:
                name = str(full[0][0])
        for p, o in places:
            if name is not None and o and (Path(name) == Path(p) or Path(p) in Path(name).parents):
                option = o
    hint = {errno.ENOSPC: f": free space on that disk, or give {option} on another one",
            errno.EACCES: ": no permission; choose a folder you can write",
            errno.EROFS: ": the file system is read-only; choose another folder",
            errno.EDQUOT: ": the disk quota is used up"}.get(exc.errno, "")
    if name is None and exc.errno == errno.ENOENT:
        from .._files import WORKING_FOLDER_GONE, working_folder
        if working_folder() is None:          # a path made relative to a folder that is gone
            return WORKING_FOLDER_GONE
    return f"{name}: {what}{hint}" if name is not None else f"{what}{hint}"

