"""The first thing ``python -m digtwin`` runs: runpy imports the package
(``digtwin/__init__``, NumPy, numba, ...) before ``digtwin/__main__``, so the package
calls :func:`early` first thing when it is run that way, and a signal while it imports
is one line and exit 130 / 143 (128 + the signal's number). A module of its own, importing nothing of digtwin, below
both the package and the ``digtwin`` command's launcher (:mod:`digtwin_launch`)."""

import os
import signal
import sys


#: the signals that end a command as an interruption (one line, its output set left as it
#: was, exit 128 + the signal's number): Ctrl-C, kill, a closed terminal or SSH session
#: (SIGHUP), Ctrl-\\ (SIGQUIT) and the other signals whose default is to end the process
#: that a user or a scheduler sends
ENDING = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT", "SIGUSR1", "SIGUSR2",
                                            "SIGALRM") if hasattr(signal, n))


def signal_name(signum) -> str:
    """"SIGTERM" for 15."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def exit_code(signum) -> int:
    """The shell's exit code of a command ended by `signum`: 130 for SIGINT, 143 for SIGTERM."""
    return 128 + int(signum)


def _die_starting(signum, frame):      # pragma: no cover - exercised in subprocesses
    """A signal while ``python -m digtwin`` is still importing the package, before
    :func:`main` runs: nothing has been written, so the process ends here, in one line."""
    try:
        sys.stderr.write(f"digtwin: interrupted ({signal_name(signum)}) while starting: nothing written\n")
        sys.stderr.flush()
    finally:
        os._exit(exit_code(signum))


def early() -> None:
    """Called first thing by the package when it is imported by ``python -m digtwin``
    (runpy imports ``digtwin/__init__`` before ``__main__``): hold the signals from then."""
    for s in ENDING:
        if signal.getsignal(s) in (signal.SIG_DFL, signal.default_int_handler):
            signal.signal(s, _die_starting)
    capture_env_warnings()


#: (variable, value) of the NUMBA_* environment variables numba could not read while the
#: package imported: numba warns (a RuntimeWarning holding a traceback) and goes on with
#: its default; the command refuses them in one line instead
ENV_REFUSED = []
#: numba's words for such a variable (matched only when a warning is shown: this module
#: imports nothing before the signal handlers are in)
_NUMBA_ENV = r"Environment variable '(NUMBA_\w+)' is defined but its associated value '(.*?)' could not be parsed"


def capture_env_warnings() -> None:
    """From now on, numba's warnings about an environment variable it cannot read are
    noted in ENV_REFUSED instead of printed (each other warning as before)."""
    import warnings
    shown = warnings.showwarning
    if getattr(shown, "_digtwin_env", False):
        return

    def showwarning(message, category, filename, lineno, file=None, line=None):
        import re
        m = re.search(_NUMBA_ENV, str(message), re.S)
        if m:
            ENV_REFUSED.append((m.group(1), m.group(2)))
            return
        shown(message, category, filename, lineno, file, line)
    showwarning._digtwin_env = True
    warnings.showwarning = showwarning
