"""The first thing ``python -m digtwin`` runs: runpy imports the package
(``digtwin/__init__``, NumPy, numba, ...) before ``digtwin/__main__``, so the package
calls :func:`early` first thing when it is run that way, and a signal while it imports
is one line and exit 130 / 143. A module of its own, importing nothing of digtwin, below
both the package and the ``digtwin`` command's launcher (:mod:`digtwin_launch`)."""

import os
import signal
import sys


def _die_starting(signum, frame):      # pragma: no cover - exercised in subprocesses
    """A signal while ``python -m digtwin`` is still importing the package, before
    :func:`main` runs: nothing has been written, so the process ends here, in one line."""
    name = "SIGINT" if signum == signal.SIGINT else "SIGTERM"
    try:
        sys.stderr.write(f"digtwin: interrupted ({name}) while starting: nothing written\n")
        sys.stderr.flush()
    finally:
        os._exit(130 if signum == signal.SIGINT else 143)


def early() -> None:
    """Called first thing by the package when it is imported by ``python -m digtwin``
    (runpy imports ``digtwin/__init__`` before ``__main__``): hold the signals from then."""
    for s in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(s) in (signal.SIG_DFL, signal.default_int_handler):
            signal.signal(s, _die_starting)
