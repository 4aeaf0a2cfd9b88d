"""The ``digtwin`` command's first code: it holds SIGINT, SIGTERM (and the other signals
of digtwin_early.ENDING, SIGHUP, ...) to one line and exit 130 / 143 (128 + the signal's
number) from the first instant, before the package (NumPy, numba, ...) is even
imported, then hands over to :func:`digtwin.cli.main`. A module of its own, outside the
package, because importing anything inside ``digtwin`` imports the whole API first."""

import signal
import sys

from digtwin_early import ENDING, _die_starting, exit_code, signal_name


class Terminated(BaseException):
    """SIGTERM (or another signal of ENDING but SIGINT), raised where the process is, so
    that every staged file is cleaned up."""

    def __init__(self, signum=signal.SIGTERM):
        super().__init__(signum)
        self.signum = signum


_SEEN = []


def on_signal(signum, frame):
    """A signal of ENDING before the command's own handlers take over (or after they are
    put back): the first raises, a second (of either kind) is only noted, so that it
    cannot replace the first's answer (a SIGTERM's 143 turned into 130 by a Ctrl-C 1 ms
    later), nor can one that comes after the command answered a signal itself."""
    cli = sys.modules.get("digtwin.cli")
    if not _SEEN and not getattr(cli, "_PENDING", None):      # (the command answered one already)
        _SEEN.append(signum)
        raise KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def main() -> int:
    # while the package imports, nothing is written and a signal ends the process at
    # once: raised as an exception inside an extension module's initialisation it would
    # come out as an ImportError (SciPy's pocketfft turns a KeyboardInterrupt into one)
    own = {}
    for s in ENDING:
        h = signal.getsignal(s)
        if h in (signal.SIG_DFL, signal.default_int_handler, _die_starting):
            own[s] = h
            signal.signal(s, _die_starting)
    import digtwin_early
    digtwin_early.capture_env_warnings()
    try:
        from digtwin.cli import main as cli_main
    except KeyboardInterrupt:      # pragma: no cover - a handler installed by someone else
        sys.stderr.write("digtwin: interrupted (SIGINT) while starting: nothing written\n")
        return 130
    except Exception as exc:       # noqa: BLE001 - the package would not import: still one line
        why = " ".join(str(exc).split())[:300]
        sys.stderr.write(f"digtwin: internal error while starting: {type(exc).__name__}: {why}; nothing written; "
                         "please report it with the command line\n")
        return 2
    if digtwin_early.ENV_REFUSED:  # numba would have gone on with its default, without a word
        name, value = digtwin_early.ENV_REFUSED[0]
        sys.stderr.write(f"digtwin: error: environment variable {name} = {value!r} is not a value numba can read "
                         "(it would fall back to its default): unset it or give a valid one\n")
        return 2
    for s in own:
        signal.signal(s, on_signal)
    stage = "as it ended"
    try:
        code = cli_main()
        _quiet()
        return code
    except KeyboardInterrupt:
        _quiet()
        sys.stderr.write(f"digtwin: interrupted (SIGINT) {stage}\n")
        return 130
    except Terminated as t:
        _quiet()
        sys.stderr.write(f"digtwin: interrupted ({signal_name(t.signum)}) {stage}\n")
        return exit_code(t.signum)


def _quiet() -> None:
    """The run is over: a signal from now on cannot change what it wrote, and what the
    interpreter's shutdown finds to complain of (an atexit callback of a library cut short,
    Dask's close_clusters on a cluster interrupted while it started) is not the answer:
    the command's one line has been written."""
    for s in ENDING:
        signal.signal(s, signal.SIG_IGN)
    sys.unraisablehook = lambda unraisable: None


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
