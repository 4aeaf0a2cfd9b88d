"""The command line: Helpers every command uses: the parser with one-line errors, option types and
quantities, the rig and the task from the options, printing, provenance."""

from __future__ import annotations

__all__ = ['_soil_variation', '_Formatter', '_Parser', '_UsageError', '_int_type', '_float_type', '_SEED', '_quantity', '_scalar', '_overrides', '_rig', '_provenance', '_run_id', '_command_line', '_write_summary', '_emit', '_print', '_write', '_staged', '_rig_options', '_progress_bar', '_pair', '_task', '_soil', '_task_options', '_cycle_options', '_sensor_noise', '_existing_toml']

import argparse
import errno
import os
import sys
from pathlib import Path

import numpy as np

from .. import units
from ..errors import DigtwinError


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Help that shows every option's default (where it is not already in its text)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS):
            return text
        return super()._get_help_string(action)


class _StoreOnce(argparse._StoreAction):
    """An option that takes one value: given twice, it is an error (argparse would keep
    the last without a word, and a --xp 0.02 ... --xp 0.2 would run on 0.2 unseen)."""

    def __call__(self, parser, namespace, values, option_string=None):
        seen = namespace.__dict__.setdefault("_given_once", set())
        if self.dest in seen:
            parser.error(f"argument {option_string}: given twice ({getattr(namespace, self.dest)!r} and "
                         f"{values!r}): give it once")
        seen.add(self.dest)
        super().__call__(parser, namespace, values, option_string)


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit code 2, defaults in the help, and every
    one-value option refused when given twice."""

    def __init__(self, *a, **k):
        k.setdefault("formatter_class", _Formatter)
        super().__init__(*a, **k)
        self.register("action", None, _StoreOnce)
        self.register("action", "store", _StoreOnce)

    def error(self, message):  # noqa: D401 - argparse API
        if message.endswith("expected one argument"):
            # argparse takes a value that starts with '-' (-inf, -0.1,-0.2, -1e3) for an option
            opt = message.split(":")[0].replace("argument ", "")
            message += (f" (a value that starts with '-' is written {opt.split('/')[-1]}=VALUE, "
                        f"e.g. {opt.split('/')[-1]}=-0.2)")
        sys.stderr.write(f"digtwin: error: {message}\n")
        raise SystemExit(2)


def _file_line(exc, path) -> str:
    """' (line N of the file)' after an error about one sample (`exc.sample`, from 0) of a
    CSV file the samples were read from; '' for any other error or file."""
    i = getattr(exc, "sample", None)
    if i is None or path is None or Path(path).suffix.lower() in (".mat", ".parquet", ".json"):
        return ""
    from ..io import csv_line
    k = csv_line(path, i)
    return "" if k is None else f" (line {k} of the file)"


class _UsageError(DigtwinError, ValueError):
    exit_code = 2


class _PipeClosed(_UsageError):
    """The reader of standard output went away before the result was all printed: exit
    141 (128 + SIGPIPE), as a command the signal ended, and one line saying so."""
    exit_code = 141


# ---------------------------------------------------------------- helpers
def _whole(text) -> int | None:
    """`text` as a whole number ('12', and '2.0' or '1e1' too), or None when it is none."""
    try:
        return int(text, 10)
    except (TypeError, ValueError):
        try:
            f = float(text)
        except (TypeError, ValueError):
            return None
        return int(f) if abs(f) < 2.0 ** 63 and f == int(f) else None       # (False for NaN and inf)


def _int_type(lo: int, hi: int | None = None, what: str = "a whole number"):
    """An argparse type: a whole number in [lo, hi], else a one-line usage error."""
    allowed = f"[{lo}, {'...' if hi is None else hi}]"

    def parse(text):
        v = _whole(text)
        if v is None:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what} (a whole number in {allowed})")
        if v < lo or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(f"{text!r} must be {what} in {allowed}")
        return v
    return parse


def _float_type(lo: float, hi: float, what: str, unit: str | None = None, open_lo: bool = False):
    """An argparse type: a number in [lo, hi] (or (lo, hi]); with `unit`, it may carry it
    or one that converts to it ('100 Hz', '20 %'; 'dB' for a ratio in dB)."""
    allowed = f"{'(' if open_lo else '['}{lo:g}, {hi:g}]" + (f" {unit}" if unit and unit != "-" else "")

    def parse(text):
        try:
            if unit == "dB" and isinstance(text, str) and text.strip().endswith("dB"):
                text = text.strip()[:-2]
            if unit is not None and unit != "dB":
                value, u = units.parse_quantity(text)
                if u is not None and not units.compatible(u, units.si_unit(unit)):
                    raise argparse.ArgumentTypeError(f"{text!r}: unit {u!r} does not convert to {unit} ({what} "
                                                     f"in {allowed})")
                v = float(units.to_si(value, u) / units.to_si(1.0, unit)) if u else float(value)
            else:
                v = float(text)
        except (TypeError, ValueError) as exc:
            why = f": {exc}" if unit not in (None, "dB") and "unknown unit" in str(exc) else ""
            raise argparse.ArgumentTypeError(f"{text!r} is not a number ({what} in {allowed}){why}") from None
        if not (np.isfinite(v) and lo <= v <= hi) or (open_lo and v == lo):
            raise argparse.ArgumentTypeError(f"{text!r} must be {what} in {allowed}")
        return v
    return parse


_SEED = _int_type(0, 2 ** 63 - 1, "a seed (a whole number >= 0)")


def _quantity(text: str, si: str, name: str) -> np.ndarray:
    """Parse ``0.02``, ``"20 mm"`` or a comma list ``0.02,0.1`` into SI floats."""
    out = []
    items = text.split(",")
    if len(items) > 1 and any(not i.strip() for i in items):
        raise _UsageError(f"--{name} = {text!r} has an empty element: give numbers separated by commas, "
                          f"e.g. 0.02,0.1 ({si} by default)")
    for item in items:
        try:
            value, unit = units.parse_quantity(item)
        except ValueError as exc:
            raise _UsageError(f"--{name} = {item.strip()!r} is not a number with an optional unit "
                              f"({si} by default): {exc}") from None
        unit = unit or si
        if not units.compatible(unit, si):
            raise _UsageError(f"--{name} = {item.strip()!r}: unit {unit!r} does not convert to {si}")
        si_value = units.to_si(value, unit)
        if not np.isfinite(si_value):
            raise _UsageError(f"--{name} = {item.strip()!r} is beyond any float in {si}")
        out.append(si_value)
    arr = np.asarray(out, float)
    return arr if arr.size > 1 else arr[0]


def _scalar(text: str, si: str, name: str) -> float:
    """One quantity (not a comma list) in SI."""
    v = np.atleast_1d(_quantity(text, si, name))
    if v.size != 1:
        raise _UsageError(f"--{name} = {text!r} must be one value, not a list")
    return float(v[0])


def _overrides(pairs) -> dict:
    out = {}
    for pair in pairs or ():
        if "=" not in pair:
            raise _UsageError(f"--set {pair!r} must be KEY=VALUE, e.g. tilt.valve.nominal_flow=19")
        key, value = pair.split("=", 1)
        if key.strip() in out:
            raise _UsageError(f"--set {key.strip()} is given twice ({out[key.strip()]['value']!r} and "
                              f"{value.strip()!r}): give it once")
        out[key.strip()] = _edge_table(key.strip(), value.strip())
    return out


def _edge_table(key: str, value: str) -> dict:
    """A --set value as an override table: a number without a unit in the field's edge
    unit (as `rig show` lists it), one with a unit or a choice as given."""
    from ..rig import _carries_unit, field_specs
    spec = field_specs().get(key)
    if spec is None or spec.choices is not None or _carries_unit(value):
        return {"value": value}                  # unknown keys and choices: load_rig says what it needs
    return {"value": value, "unit": spec.edge}


def _sets(args, key: str) -> bool:
    """Whether a --set of this command gives rig parameter `key` (an option that gives the
    same quantity is then refused: one of the two would win without a word)."""
    return any(p.split("=", 1)[0].strip() == key for p in getattr(args, "set", None) or ())


def _rig(args):
    from ..rig import load_rig
    rig = load_rig(getattr(args, "rig", None), _overrides(getattr(args, "set", None)))
    args._rig_obj = rig                     # for the output set's rig.toml
    return rig


def _provenance(args) -> dict:
    """What made this run: the command, the rig and its overrides, the task, the
    versions (summary.json and the reports show it; run.json adds the times)."""
    from ..provenance import environment
    rig = getattr(args, "_rig_obj", None)
    task = getattr(args, "_task_obj", None)
    out = {"command": _command_line(args), "run_id": _run_id(),
           "rig": None if rig is None else {"name": rig.name, "file": getattr(args, "rig", None),
                                            "overrides": list(getattr(args, "set", None) or []),
                                            "resolved": "rig.toml"},
           "task": None if task is None else {"name": task.name, "file": getattr(args, "_task_file", None),
                                              "resolved": "task.toml"},
           "seed": getattr(args, "seed", None)}
    out.update(environment())
    return out


def _run_id() -> str:
    from ..outputset import run_id
    return run_id()


def _command_line(args) -> str:
    import shlex
    argv = sys.argv[1:] if getattr(args, "_argv", None) is None else args._argv
    return " ".join(["digtwin", *(shlex.quote(a) for a in argv)])


def _write_summary(args, path, data):
    """summary.json (or plan.json, ...) with the run's provenance."""
    from ..io import write_json
    return write_json(path, {**data, "provenance": _provenance(args)})


def _emit(args, data: dict, text: str) -> None:
    """Print the command's result; with an output set open, held until the set is in
    place, its staged paths shown as where the files end up. Notes the command gathered
    on its inputs (`args._notes`: a file's columns it did not use) go with it."""
    notes = getattr(args, "_notes", None)
    if notes and isinstance(data, dict):
        text = text.rstrip() + "".join(f"\n  note: {n}" for n in notes)
        data.setdefault("notes", []).extend(notes)
    if getattr(args, "_oset", None) is not None:
        args._pending = (data, text)
        return
    _print(args, data, text)


def _print(args, data, text, oset=None) -> None:
    from ..io import dumps_json
    as_json = getattr(args, "json", False)
    out = dumps_json(data) if as_json else text.rstrip() + "\n"
    if oset is not None:
        import json
        from .._files import shown_path
        for staged, final in oset.renames():
            if as_json:                  # as the JSON text holds them (a newline escaped)
                out = out.replace(json.dumps(str(staged))[1:-1], json.dumps(str(final))[1:-1])
            else:                        # a name with a newline or a terminal's escape, escaped: one line
                out = out.replace(str(staged), shown_path(final))
    if sys.stdout is None or getattr(sys.stdout, "closed", False):
        raise _UsageError("standard output is closed: there is nowhere to print the result")
    try:
        _write(sys.stdout, out)
        sys.stdout.flush()
    except OSError as exc:       # a full device, a pipe that closed: not the output folder's disk
        if exc.errno == errno.EPIPE:
            # the reader closed its end (| head, or a consumer that died): what it did not
            # read is lost, so not a success; the interpreter's own flush at exit, into
            # the same closed pipe, would add a traceback: stdout goes to /dev/null
            try:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, sys.stdout.fileno())
                os.close(devnull)
            except (OSError, ValueError, AttributeError):
                pass
            raise _PipeClosed("standard output: the reader closed the pipe (Broken pipe) before the result was "
                              "all printed") from None
        raise _UsageError(f"standard output: {exc.strerror or exc}: the result could not be printed") from None


def _write(stream, text: str) -> None:
    """Write `text`, a character the stream's encoding cannot hold (a folder named 'ü'
    under LC_ALL=C) written as its escape."""
    try:
        stream.write(text)
    except UnicodeEncodeError:
        enc = getattr(stream, "encoding", None) or "ascii"
        stream.write(text.encode(enc, "backslashreplace").decode(enc))


def _staged(args, path, option: str | None = None) -> Path:
    """Where to write a file outside --out (--write-rig, --learned) so that it lands with the set."""
    oset = getattr(args, "_oset", None)
    return Path(path) if oset is None else oset.external(path, option)


def _rig_options(p):
    p.add_argument("--rig", metavar="FILE", help="rig TOML file read on top of the default rig")
    p.add_argument("--set", metavar="KEY=VALUE", action="append",
                   help="override one rig value by dotted name (edge unit, or 'VALUE UNIT'); repeatable")
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")


def _progress_bar(desc: str):
    """A tqdm bar on stderr, for runs longer than a second and only on a terminal (a log
    or a pipe gets the one-line answer alone); each update is also a point where an
    interruption a finalizer swallowed is raised again."""
    from tqdm import tqdm
    from . import check_interrupt
    tty = getattr(sys.stderr, "isatty", lambda: False)()
    # no monitor thread: a daemon thread alive at interpreter shutdown (a run ended by a
    # signal) can abort the process ("PyThreadState_Get ... finalizing"); the bar is
    # updated often enough without it
    tqdm.monitor_interval = 0
    bar = tqdm(total=100, desc=desc, unit="%", delay=1.0, leave=False, file=sys.stderr, disable=not tty,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}")

    def update(fraction):
        check_interrupt()
        if not bar.disable:
            bar.update(int(100 * fraction) - bar.n)
    return bar, update


def _pair(text, name):
    v = np.atleast_1d(_quantity(text, "m", name))
    if v.size != 2:
        raise _UsageError(f"--{name} = {text!r} must be two positions XP,XM")
    return float(v[0]), float(v[1])


def _difference(rig, other, k: str) -> str:
    """"k = X there, Y here": parameter `k` of `other` and of `rig`, in the unit 'rig show' lists."""
    from ..rig import field_specs
    specs = field_specs()
    v, w = rig.values().get(k), other.values().get(k)
    edge = specs[k].edge if k in specs else ""
    show = (lambda x: f"{units.from_si(x, edge):.6g} {edge}") if edge and isinstance(v, float) else repr
    return f"{k} = {show(w)} there, {show(v)} here"


def _existing_toml(path: Path, what: str) -> dict:
    """The TOML tree of `path` to merge new entries into ({} if there is no such file)."""
    from ..rig import _read_toml
    return _read_toml(path, what) if path.exists() else {}


def _task(args, rig):
    from importlib import resources
    from ..io import load_task
    given = getattr(args, "task_option", None)
    if given is not None:
        if args.task is not None:
            raise _UsageError(f"give the task once: {args.task!r} or --task {given!r}")
        args.task = given
    path = args.task or str(resources.files("digtwin").joinpath("data/dig_task.toml"))
    task = load_task(path, rig)
    args._task_obj, args._task_file = task, args.task or "(the shipped dig task)"
    return task


def _soil(args, task):
    """--soil: None, or the task's [soil] (the default soil if the task has none)."""
    if args.soil == "none":
        return None
    from ..plant.soil import Soil
    return task.soil if task.soil is not None else Soil.default()


def _task_options(p, task_help: str, out_help: str, out_default):
    """A task file, the planner and an output folder (plan, gui), and the rig options."""
    p.add_argument("task", nargs="?", help=task_help)
    p.add_argument("--task", dest="task_option", metavar="FILE", help="the task file, as an option (as dig takes it)")
    p.add_argument("--method", choices=("thesis", "optimal"), default="optimal",
                   help="optimal: minimum time under velocity, acceleration and jerk limits; thesis: the seed's "
                        "generator (a quintic time map per section)")
    p.add_argument("--out", default=out_default, help=out_help)
    _rig_options(p)


def _cycle_options(p):
    p.add_argument("--cycles", type=_int_type(1, 1000, "a number of cycles"), default=1, help="dig cycles in a row on the same rig (default 1)")
    p.add_argument("--sensor-noise", action="store_true",
                   help="position sensors with noise (5 um rms) and 16-bit quantisation, in the loop")
    from ..tasks.cycles import SOIL_VARIATION_MAX
    p.add_argument("--soil-variation", type=_float_type(0.0, SOIL_VARIATION_MAX, "a relative variation", "-"),
                   default=None,
                   help="with soil and --cycles: the cycle-to-cycle variation of its cohesion and density "
                        "(default 0.2: +-20 %%)")


def _soil_variation(args, default=0.2):
    """--soil-variation (`default` when not given), refused where nothing varies from cycle to cycle."""
    if args.soil_variation is None:
        return default
    if args.cycles < 2 or args.soil == "none":
        raise _UsageError(f"--soil-variation {args.soil_variation:g} varies the soil from one cycle to the next: it "
                          "goes with --cycles N (N >= 2) and --soil fee")
    return args.soil_variation


def _sensor_noise(args):
    from ..tasks.cycles import SensorNoise
    return SensorNoise() if args.sensor_noise else None
