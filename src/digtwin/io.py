"""Files in and out. Every write is atomic: to a temporary file in the target
folder, then renamed, so an interrupted run leaves no half-written file."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ._files import check_regular_file

_UMASK = os.umask(0)
os.umask(_UMASK)

__all__ = ["load_task", "export_trajectory", "atomic_write", "write_text", "write_json", "to_jsonable", "write_toml", "write_csv", "write_rows_csv",
           "write_mat", "write_parquet", "read_csv_columns", "read_columns", "read_record",
           "check_regular_file", "export_series", "write_learned", "read_learned", "write_ros2_trajectory",
           "write_rows_parquet", "read_rows_parquet"]


def _one_line(exc) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def atomic_write(path: str | Path, writer: Callable[[str], None]) -> Path:
    """Call ``writer(tmp_path)`` to produce the file, then rename it to `path` (a
    symbolic link's target: the link stays)."""
    from .outputset import side_name, through_link
    path = through_link(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + side_name(path.name) + ".", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        writer(tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_text(path: str | Path, text: str) -> Path:
    """Write a text file atomically (UTF-8)."""
    def w(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
    return atomic_write(path, w)


def to_jsonable(obj: Any) -> Any:
    """NumPy scalars and arrays to Python numbers and lists; non-finite floats to None;
    -0.0 to 0.0 (a sign of zero is no information to a reader of the file)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "iub":
            return obj.tolist()
        if obj.dtype.kind == "f" and np.all(np.isfinite(obj)):
            return (obj + 0.0).tolist()          # Python numbers already, in one C call; + 0.0: no -0.0
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f + 0.0 if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def _long(obj, n: int = 10000) -> bool:
    """Whether `obj` holds a list longer than `n` (samples, not a summary)."""
    if isinstance(obj, dict):
        return any(_long(v, n) for v in obj.values())
    if isinstance(obj, list):
        return len(obj) > n or any(isinstance(v, (dict, list)) and _long(v, n) for v in obj[:100])
    return False


def dumps_json(obj: Any) -> str:
    """JSON text of `obj` (see :func:`to_jsonable`), indented; a file of long sample
    lists without indentation (one number a line made it three times the size, and only
    the encoder without indentation is compiled: an hour of samples took minutes)."""
    tree = to_jsonable(obj)
    if _long(tree):
        return json.dumps(tree, allow_nan=False, separators=(",", ":")) + "\n"
    return json.dumps(tree, indent=2, allow_nan=False) + "\n"


def write_json(path: str | Path, obj: Any) -> Path:
    """Write `obj` as JSON atomically."""
    return write_text(path, dumps_json(obj))


def write_toml(path: str | Path, tree: dict) -> Path:
    """Write a nested dict as TOML atomically."""
    import tomli_w
    return write_text(path, tomli_w.dumps(to_jsonable(tree)))


def write_csv(path: str | Path, names, data, units=None) -> Path:
    """Write columns as CSV atomically. The header names each column with its unit
    in brackets (``xp [m]``) when `units` maps names to units."""
    header = ",".join(f"{n} [{units[n]}]" if units and n in units else n for n in names)

    arr = np.asarray(data, float) + 0.0          # -0.0 written as 0
    fmt = "%.10g"
    if arr.ndim == 2 and arr.shape[0] > 1:
        # ten digits, unless they would merge a time column's neighbouring samples (a time
        # counted from an epoch's 1.7e9 s in 1 ms steps): then all seventeen
        big = np.max(np.abs(arr), axis=0)
        step = np.abs(np.diff(arr, axis=0))
        step = np.min(np.where(step > 0, step, np.inf), axis=0)
        fmt = ["%.17g" if str(n) in ("t", "time") and np.isfinite(st) and st < 1e-8 * b else "%.10g"
               for n, st, b in zip(names, step, big)]

    def w(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:      # a handle: savetxt's own open needs the working folder
            np.savetxt(fh, arr, delimiter=",", header=header, comments="", fmt=fmt)
    return atomic_write(path, w)


def write_rows_csv(path: str | Path, names, rows, units=None) -> Path:
    """Write rows of mixed cells (numbers, text, None as an empty cell) as CSV
    atomically, the header as :func:`write_csv` writes it; non-finite numbers are refused."""
    import csv
    header = [f"{n} [{units[n]}]" if units and n in units else n for n in names]

    def cell(v):
        if v is None:
            return ""
        if isinstance(v, (float, np.floating)):
            if not math.isfinite(v):
                raise ValueError(f"{path}: a non-finite number would be written")
            return f"{float(v) + 0.0:.10g}"
        return v

    def w(tmp):
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            out = csv.writer(fh)
            out.writerow(header)
            for r in rows:
                out.writerow([cell(v) for v in r])
    return atomic_write(path, w)


def write_mat(path: str | Path, variables: dict) -> Path:
    """Write a MATLAB .mat file (v5) atomically. Its 116-byte header text says who made
    it instead of when (SciPy writes the time): the same variables are the same bytes."""
    from scipy.io import savemat

    def w(tmp):
        with open(tmp, "w+b") as fh:
            savemat(fh, variables, do_compression=True, oned_as="column")
            fh.seek(0)
            fh.write(_MAT_HEADER)
    return atomic_write(path, w)


#: the descriptive text of a v5 MAT-file's header (116 bytes, space-padded)
_MAT_HEADER = b"MATLAB 5.0 MAT-file, Platform: posix, Created by: digtwin".ljust(116)


def write_parquet(path: str | Path, names, data, units=None) -> Path:
    """Write columns as Parquet atomically; units go into the column metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    data = np.asarray(data, float)
    fields = [pa.field(n, pa.float64(), metadata={"unit": units.get(n, "")} if units else None)
              for n in names]
    table = pa.Table.from_arrays([pa.array(data[:, i]) for i in range(len(names))],
                                 schema=pa.schema(fields))
    return atomic_write(path, lambda tmp: pq.write_table(table, tmp))


def _csv_lines(path) -> tuple[str, list[tuple[int, str]]]:
    """A CSV file's header and its data lines ``[(line number from 1, text), ...]``: a line
    that holds nothing but blanks or a ``#`` comment (a logger's preamble or notes) is
    neither, before the header or after it; the one rule the reader, its errors and
    :func:`csv_line` count by. The header's own ``#`` comment is dropped."""
    with open(path, encoding="utf-8-sig") as fh:
        lines = [(k, line) for k, line in enumerate(fh, 1) if line.split("#", 1)[0].strip()]
    if not lines:
        return "", []
    return lines[0][1].split("#", 1)[0], lines[1:]


def _first_bad_row(lines, names) -> str:
    """Where a CSV file's data lines stop being rows of numbers (its line, sample and column)."""
    import csv
    for i, (line, text) in enumerate(lines):
        row = next(csv.reader([text.split("#", 1)[0]]))
        if len(row) != len(names):
            return f"line {line} (sample {i + 1}) has {len(row)} cells, the header names {len(names)} columns"
        for name, cell in zip(names, row):
            try:
                float(cell)
            except ValueError:
                return f"line {line} (sample {i + 1}), column {name!r}: {cell.strip()!r} is not a number"
    return ""


def read_csv_columns(path: str | Path) -> dict:
    """Read a CSV with a header row into ``{name: array}``; a ``[unit]`` suffix of a
    header is stripped (the unit is returned under ``"_units"``)."""
    import warnings
    from .errors import ParameterError
    path = check_regular_file(path, "CSV file")
    try:                                                  # a byte-order mark (Excel's UTF-8 CSV) skipped
        header, lines = _csv_lines(path)
    except OSError as exc:
        raise ParameterError(f"CSV file {str(path)!r} cannot be read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ParameterError(f"CSV file {str(path)!r} is not UTF-8 text (binary, or UTF-16?): "
                             "save it as UTF-8 CSV") from None
    names, units = [], {}
    for raw in header.strip().split(","):
        raw = raw.strip()
        if len(raw) >= 2 and raw[0] == raw[-1] and raw[0] in "\"'":
            raw = raw[1:-1].strip()            # a quoted header cell ("t [s]"), as spreadsheets write them
        if "[" in raw and raw.endswith("]"):
            n, u = raw[:-1].split("[", 1)
            names.append(n.strip())
            units[n.strip()] = u.strip()
        else:
            names.append(raw)
    trailing = len(names) - len("\t".join(names).rstrip("\t").split("\t")) if any(names) else 0
    if trailing and all(names[:-trailing]):
        # empty cells after the last name (a spreadsheet's trailing comma): no columns of their own
        names = names[:-trailing]
    if not names or not all(names):
        raise ParameterError(f"CSV file {str(path)!r} has no header row of column names"
                             + (f" (cell {names.index('') + 1} of its first line is empty)" if any(names) else ""))
    seen = set()
    for n in names:
        if n in seen:
            raise ParameterError(f"CSV file {str(path)!r}: column {n!r} appears twice in the header")
        seen.add(n)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")          # an empty file is reported below
            # a quoted number ("0.05", as spreadsheets may write them) is a number
            data = np.loadtxt([text for _, text in lines], delimiter=",", ndmin=2, quotechar='"',
                              usecols=range(len(names)) if trailing else None)
    except ValueError as exc:
        raise ParameterError(f"CSV file {str(path)!r}: {_first_bad_row(lines, names) or str(exc).split(';')[0]}") from None
    if trailing:
        # the unnamed cells must be empty: a number there is a column without a name
        for k, line in lines:
            extra = line.split("#", 1)[0].rstrip("\r\n").split(",")[len(names):]
            if any(c.strip() for c in extra):
                raise ParameterError(f"CSV file {str(path)!r}: line {k} has a value ({extra[0].strip() or '...'}) "
                                     f"after its {len(names)} named columns, whose header cell is empty: name "
                                     "the column or drop the value")
    if data.size == 0:
        raise ParameterError(f"CSV file {str(path)!r} has a header but no rows of numbers")
    if data.shape[1] != len(names):
        raise ParameterError(f"CSV file {str(path)!r} has {data.shape[1]} columns but "
                             f"{len(names)} names in its header")
    out = {n: data[:, i] for i, n in enumerate(names)}
    out["_units"] = units
    return out


def csv_line(path, index: int) -> int | None:
    """The line of a CSV file (from 1) that holds its sample `index` (from 0) as
    :func:`read_csv_columns` reads it (blank and ``#`` comment lines skipped); None where
    the file says otherwise."""
    try:
        _, lines = _csv_lines(path)
    except (OSError, UnicodeDecodeError):
        return None
    return lines[index][0] if 0 <= index < len(lines) else None


def _check_file_budget(path, kind: str, text: bool) -> None:
    """Refuse a table file whose numbers would not fit the memory budget once read: a
    text file holds at most one number per 4 bytes of its size in practice (``1.5,``),
    a binary one one per 8 (doubles); read and converted, each takes 8 bytes, twice."""
    from .budget import check_allocation
    try:
        size = os.stat(path).st_size
    except OSError:
        return                      # the reader says why it cannot open it
    check_allocation(2.0 * size / (4.0 if text else 8.0), 1, f"{kind} {str(path)!r} ({size / 2 ** 20:.4g} MiB)",
                     "split the record, or raise DIGTWIN_MEMORY_BUDGET")


def read_columns(path: str | Path) -> dict:
    """Read a table of named columns from CSV (see :func:`read_csv_columns`), MATLAB
    ``.mat`` or Parquet, by the file's suffix: ``{name: array, "_units": {name: unit}}``.

    A ``.mat`` file may hold the columns as variables of equal length (as MATLAB or
    ControlDesk write them), or as the fields of one struct (as digtwin writes them,
    with its ``columns`` and ``units``); a ``ref`` matrix ``[t xp xm]`` (digtwin's
    trajectory export, a Simulink From Workspace block's) gives t, xp, xm. Parquet
    units come from the column metadata.
    """
    from ._files import as_path
    from .errors import ParameterError
    suffix = as_path(path, "path").suffix.lower()
    kind = {".mat": ".mat file", ".parquet": "Parquet file", ".json": "JSON file"}.get(suffix, "CSV file")
    if suffix in (".yaml", ".yml", ".toml", ".html", ".png", ".svg", ".fmu"):
        raise ParameterError(f"{str(path)!r} is a {suffix[1:].upper()} file, not a table of columns: give a CSV, "
                             "JSON (digtwin's), .mat or Parquet file (a ROS 2 trajectory is written, not read)")
    check_regular_file(path, kind)
    _check_file_budget(path, kind, text=suffix not in (".mat", ".parquet"))
    if suffix == ".mat":
        from scipy.io import loadmat
        try:
            raw = loadmat(path, squeeze_me=True, struct_as_record=False)
        except Exception as exc:          # noqa: BLE001 - scipy raises its own MatReadError, TypeError, ...
            raise ParameterError(f".mat file {str(path)!r} cannot be read as MATLAB data: {_one_line(exc)}") from None
        raw = {k: v for k, v in raw.items() if not k.startswith("__")}
        for k, v in raw.items():
            if np.iscomplexobj(v):
                raise ParameterError(f".mat file {str(path)!r}: variable {k!r} is complex; a record is real numbers")
        # (a 'units' struct describes the columns: it is not a struct of them)
        structs = [v for k, v in raw.items() if hasattr(v, "_fieldnames") and k != "units"]
        if len(structs) == 1 and not any(isinstance(v, np.ndarray) and v.ndim == 1 and v.dtype.kind == "f"
                                         for v in raw.values()):
            st = structs[0]
            raw = {f: getattr(st, f) for f in st._fieldnames}
        out, units = {}, {}
        names = raw.get("columns")
        unit_list = raw.get("units")
        if hasattr(unit_list, "_fieldnames"):               # a struct: units.t = 's', units.dp = 'bar'
            units = {f: str(getattr(unit_list, f)) for f in unit_list._fieldnames if str(getattr(unit_list, f))}
        elif names is not None and unit_list is not None:   # digtwin's: the units beside the columns
            units = {str(n): str(u) for n, u in zip(np.atleast_1d(names), np.atleast_1d(unit_list)) if str(u)}
        elif unit_list is not None:
            raise ParameterError(f".mat file {str(path)!r}: its 'units' is neither a struct of column name -> "
                                 "unit nor a list of units beside a 'columns' list of names; the units would "
                                 "be lost")
        skipped = {}                 # variables that are not column vectors, and why (named if one is needed)
        for k, v in raw.items():
            if k == "ref" and isinstance(v, np.ndarray) and v.shape == (3,):
                skipped[k] = "a single row"      # squeezed from 1 x 3: one sample
            elif isinstance(v, np.ndarray) and v.ndim == 1 and v.dtype.kind in "fiu" and v.size > 1:
                out[k] = v.astype(float)
            elif k not in ("columns", "units"):
                a = np.asarray(v) if not hasattr(v, "_fieldnames") else None
                skipped[k] = ("a struct" if a is None else "text" if a.dtype.kind in "USO" and a.size
                              else "one number" if a.size == 1 else "empty" if a.size == 0
                              else f"a {a.ndim}-D array {a.shape}" if a.ndim != 1 else f"of type {a.dtype}")
        ref = raw.get("ref")
        if isinstance(ref, np.ndarray) and ref.ndim == 2 and ref.shape[1] == 3:
            for i, n in enumerate(("t", "xp", "xm")):
                col = ref[:, i].astype(float)
                if n in out and not (out[n].shape == col.shape and np.array_equal(out[n], col)):
                    raise ParameterError(f".mat file {str(path)!r} holds a 'ref' matrix (t, xp, xm) and a column "
                                         f"{n} that differs from its column {i + 1}: keep one of the two")
                out.setdefault(n, col)
        if not out:
            shapes = ", ".join(f"{k} {v.shape}" for k, v in raw.items() if isinstance(v, np.ndarray))
            raise ParameterError(f".mat file {str(path)!r} has no numeric column vectors"
                                 + (f" (it holds {shapes}; a ref matrix is n x 3, [t xp xm], one row a sample)"
                                    if shapes else ""))
        sizes = {v.size for v in out.values()}
        if len(sizes) > 1:
            raise ParameterError(f".mat file {str(path)!r} has columns of different lengths "
                                 f"({', '.join(f'{k}: {v.size}' for k, v in out.items())})")
        out["_units"] = units
        out["_skipped"] = {k: why for k, why in skipped.items() if k not in out}
        return out
    if suffix == ".parquet":
        import pyarrow.parquet as pq
        try:
            table = pq.read_table(path)
        except (OSError, ValueError) as exc:
            raise ParameterError(f"Parquet file {str(path)!r} cannot be read: {exc}") from None
        import pyarrow as pa
        from .units import typed_seconds
        out, typed = {}, set()
        for n in table.column_names:
            col = table.column(n)
            if col.null_count:
                import pyarrow.compute as pc
                first = int(pc.index(pc.is_null(col), True).as_py())
                raise ParameterError(f"Parquet file {str(path)!r}: column {n!r} has {col.null_count} null value(s), "
                                     f"the first at sample {first + 1}: a record's samples are numbers "
                                     "(drop or fill the rows)")
            try:
                if pa.types.is_duration(col.type) or pa.types.is_timestamp(col.type):
                    # a typed time: its ticks (ms, us) are not seconds; a timestamp's zone is UTC's
                    out[n] = typed_seconds(col.to_numpy(zero_copy_only=False))
                    typed.add(n)
                    continue
                out[n] = np.asarray(col.to_numpy(zero_copy_only=False), dtype=float)
            except (TypeError, ValueError, ArithmeticError):
                raise ParameterError(f"Parquet file {str(path)!r}: column {n!r} is not a column of numbers "
                                     f"(its type is {table.schema.field(n).type})") from None
        units = {}
        for f in table.schema:
            meta = f.metadata or {}
            u = meta.get(b"unit", b"").decode()
            if f.name in typed:
                _typed_unit(path, f.name, f.type, u)
                units[f.name] = "s"
            elif u:
                units[f.name] = u
        for n in list(out):                  # a "t [ms]" name, as a CSV header has it (pandas writes them so)
            name = n.strip()
            if "[" in name and name.endswith("]"):
                base, u = (part.strip() for part in name[:-1].split("[", 1))
                if base in out:
                    raise ParameterError(f"Parquet file {str(path)!r}: columns {base!r} and {n!r} name one column "
                                         "twice")
                if n in typed:
                    _typed_unit(path, n, table.schema.field(n).type, u)
                    u = "s"
                elif n in units and units[n] != u:
                    raise ParameterError(f"Parquet file {str(path)!r}: column {n!r} has the unit {units[n]!r} in "
                                         f"its metadata and {u!r} in its name: keep one")
                out[base] = out.pop(n)
                units.pop(n, None)
                units[base] = u
        out["_units"] = units
        return out
    if suffix == ".json":
        return _read_json_columns(path)
    return read_csv_columns(path)


def _typed_unit(path, name, typ, unit) -> None:
    """A duration or timestamp column carries its own time unit (read into seconds); a unit
    its name or metadata gives beside it must be a time, which the type's ticks then override."""
    from . import units as u_
    from .errors import ParameterError
    if unit and not (u_.known(unit) and u_.compatible(unit, "s")):
        raise ParameterError(f"Parquet file {str(path)!r}: column {name!r} is a {typ} column (a time) but "
                             f"its unit is given as {unit!r}: a time column is in seconds or another time unit")


def _read_json_columns(path) -> dict:
    """The columns of digtwin's own JSON export (``{"samples": {name: [...]}, "units":
    {name: unit}}``, as trajectory.json holds them)."""
    from .errors import ParameterError
    try:
        tree = json.loads(Path(path).read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ParameterError(f"JSON file {str(path)!r} is not UTF-8 text") from None
    except ValueError as exc:
        raise ParameterError(f"JSON file {str(path)!r} is not valid JSON: {exc}") from None
    except RecursionError:
        raise ParameterError(f"JSON file {str(path)!r} nests too deeply to be read") from None
    samples = tree.get("samples") if isinstance(tree, dict) else None
    if not isinstance(samples, dict) or not samples:
        raise ParameterError(f"JSON file {str(path)!r} has no 'samples' table of columns (as digtwin's "
                             "trajectory.json has)")
    out = {}
    for name, col in samples.items():
        if not isinstance(col, list) or any(v is None or isinstance(v, (bool, str, dict, list)) for v in col):
            raise ParameterError(f"JSON file {str(path)!r}: samples.{name} must be a list of numbers")
        out[name] = np.asarray(col, float)
    units = tree.get("units", {})
    out["_units"] = {k: v for k, v in units.items() if isinstance(v, str)} if isinstance(units, dict) else {}
    _check_json_timing(path, tree, out)
    return out


def _check_json_timing(path, tree: dict, cols: dict) -> None:
    """What a trajectory.json says of its own timing (``rate_Hz``, ``summary.duration_s``)
    must be what its t column holds: a file edited in one place and not the other is refused."""
    from .errors import ParameterError
    t = cols.get("t")
    if t is None or t.size < 3 or cols["_units"].get("t", "s") != "s" or not np.all(np.isfinite(t)):
        return
    rate = tree.get("rate_Hz")
    if isinstance(rate, (int, float)) and not isinstance(rate, bool):
        step = float(np.median(np.diff(t)))
        if not (rate > 0 and abs(step * rate - 1.0) <= 1e-6):
            raise ParameterError(f"JSON file {str(path)!r}: rate_Hz = {rate!r}, but its t column is sampled every "
                                 f"{step:.6g} s ({1.0 / step:.6g} Hz) (edited?): the two must agree")
    summ = tree.get("summary")
    dur = summ.get("duration_s") if isinstance(summ, dict) else None
    if isinstance(dur, (int, float)) and not isinstance(dur, bool):
        span = float(t[-1] - t[0])
        if abs(dur - span) > 1e-6 * max(1.0, span):
            raise ParameterError(f"JSON file {str(path)!r}: summary.duration_s = {dur!r}, but its t column spans "
                                 f"{span:.6g} s (edited?): the two must agree")


#: the points per second a ROS 2 trajectory may have [Hz] (the CLI's --ros2-rate too)
ROS2_RATE = (1.0, 10000.0)


def write_ros2_trajectory(path: str | Path, traj, rate: float = 100.0,
                          joint_names=("horizontal_piston", "tilt_piston")) -> Path:
    """The trajectory as a ROS 2 ``trajectory_msgs/msg/JointTrajectory`` in YAML (what
    ``ros2 topic pub --once /arm/joint_trajectory trajectory_msgs/msg/JointTrajectory
    "$(cat trajectory_ros2.yaml)"`` sends): two prismatic joints, positions [m],
    velocities [m/s], accelerations [m/s^2], every 1/rate s and at the end."""
    import re
    from ._args import real
    from .errors import ParameterError
    from .outputset import check_output_file
    _require_trajectory(traj)
    check_output_file(path, "path")
    names = tuple(joint_names) if isinstance(joint_names, (tuple, list)) else None
    if names is None or len(names) != 2 or not all(isinstance(n, str) for n in names):
        raise ParameterError(f"joint_names = {joint_names!r:.60} must be two names (the horizontal and the tilt "
                             "piston's joints)")
    for n in names:
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", n):
            raise ParameterError(f"joint_names: {n!r:.60} is not a ROS name (letters, digits and '_', not starting "
                                 "with a digit)")
    if names[0] == names[1]:
        raise ParameterError(f"joint_names = {names!r}: the two joints need two names")
    rate = real(rate, "rate", "Hz", ROS2_RATE[0], ROS2_RATE[1])
    s = traj.sample(rate)
    lines = ["header:", "  stamp: {sec: 0, nanosec: 0}", "  frame_id: ''",
             "joint_names: [" + ", ".join(f"'{n}'" for n in names) + "]", "points:"]
    for i in range(s["t"].size):
        t = float(s["t"][i] - s["t"][0])
        sec = int(np.floor(t))
        nsec = min(int(round((t - sec) * 1e9)), 999_999_999)
        lines += [f"- positions: [{s['xp'][i]:.9g}, {s['xm'][i]:.9g}]",
                  f"  velocities: [{s['vp'][i]:.9g}, {s['vm'][i]:.9g}]",
                  f"  accelerations: [{s['ap'][i]:.9g}, {s['am'][i]:.9g}]",
                  "  effort: []",
                  f"  time_from_start: {{sec: {sec}, nanosec: {nsec}}}"]
    return write_text(path, "\n".join(lines) + "\n")


def read_record(path: str | Path, columns, *, required=(), what: str = "record", unused: list | None = None) -> dict:
    """Read a record (CSV with ``name [unit]`` headers, MATLAB ``.mat`` or Parquet; see
    :func:`read_columns`) and return the `columns` it has, in SI: ``{name: array}``.

    `columns` maps each known column to its SI unit. Every column's unit comes from the
    file (the CSV header's brackets, the .mat ``units``, Parquet metadata) in any unit
    :mod:`digtwin.units` knows that converts to that SI unit (``t [ms]``, ``dp [bar]``,
    ``x [mm]``, ``w [mA]``); a column without a unit is SI. The one place records are
    converted: every reader of the package comes here.

    Raises ParameterError naming the file and the column: a `required` column missing,
    an unknown unit, a unit of the wrong kind.
    """
    from collections.abc import Mapping
    from . import units
    from .errors import ParameterError, ParameterTypeError
    if not isinstance(columns, Mapping) or not all(isinstance(k, str) and isinstance(v, str)
                                                   for k, v in columns.items()):
        raise ParameterTypeError(f"columns = {columns!r:.60} must map each column name to its SI unit, "
                                 "e.g. {'t': 's', 'x': 'm'}")
    raw = read_columns(path)
    file_units = raw.pop("_units")
    skipped = raw.pop("_skipped", {})
    missing = [c for c in required if c not in raw]
    if missing:
        c = missing[0]
        why = (f" (its variable {c!r} is {skipped[c]}, not a column of numbers)" if c in skipped else
               f" (its 'ref' matrix is {skipped['ref']}, not n x 3 [t xp xm], a row a sample)"
               if "ref" in skipped and c in ("t", "xp", "xm") else "")
        raise ParameterError(f"{what} {str(path)!r} lacks the column {c!r}{why}; it needs "
                             + ", ".join(f"{c} [{columns[c]}]" for c in required))
    def _plain(name):
        return "".join(ch for ch in name.lower() if ch.isalnum())
    for c in raw:                    # a known column misspelt would be dropped: refused instead
        near = [k for k in columns if k not in raw and k != c and _plain(k) == _plain(c)]
        if c not in columns and near:
            raise ParameterError(f"{what} {str(path)!r}: column {c!r} is not known; did you mean {near[0]!r}? "
                                 f"(a {what} has the columns {', '.join(columns)}; names are case-sensitive)")
    if unused is not None:           # the caller says which of the file's columns it did not use
        unused += [c for c in raw if c not in columns]
    out = {}
    for name, si in columns.items():
        if name not in raw:
            continue
        unit = file_units.get(name)
        if unit is None:
            out[name] = np.asarray(raw[name], float)
            continue
        if not units.known(unit):
            raise ParameterError(f"{what} {str(path)!r}: column {name} has the unknown unit {unit!r}; "
                                 f"use {si} or a unit that converts to it (e.g. "
                                 f"{', '.join(_EXAMPLE_UNITS.get(si, (si,)))})")
        if not units.compatible(unit, si):
            raise ParameterError(f"{what} {str(path)!r}: column {name} has the unit {unit!r}, which does not "
                                 f"convert to {si}")
        out[name] = np.asarray(units.to_si(np.asarray(raw[name], float), unit), float)
    return out


#: units a record column is often written in, for error messages
_EXAMPLE_UNITS = {"s": ("s", "ms"), "m": ("m", "mm"), "Pa": ("Pa", "bar", "psi"), "A": ("A", "mA"),
                  "m/s": ("m/s", "mm/s"), "m/s^2": ("m/s^2",)}


def export_series(out_dir: str | Path, stem: str, names, data, units) -> list[Path]:
    """Write the same table as CSV, Parquet and .mat (a struct of columns plus the
    matrix itself) into `out_dir`; returns the paths."""
    out_dir = Path(out_dir)
    paths = [write_csv(out_dir / f"{stem}.csv", names, data, units),
             write_parquet(out_dir / f"{stem}.parquet", names, data, units)]
    data = np.asarray(data, float)
    mat = {n: data[:, i] for i, n in enumerate(names)}
    mat["columns"] = np.array(names, dtype=object)
    mat["units"] = np.array([units.get(n, "") for n in names], dtype=object)
    paths.append(write_mat(out_dir / f"{stem}.mat", {stem: mat}))
    return paths


#: the columns of a learned feedforward file, in order
_LEARNED_COLUMNS = ["current_horizontal_A", "current_tilt_A"]


def write_learned(path: str | Path, correction, meta: dict | None = None) -> Path:
    """A learned feedforward ``(t0, dt, (n, 2) A)`` as JSON (atomically); refused unless
    :func:`read_learned` would read it back."""
    from ._args import learned_correction
    t0, dt, table = learned_correction(correction)
    return write_json(path, {"format": "digtwin learned feedforward", "t0_s": float(t0), "dt_s": float(dt),
                             "columns": _LEARNED_COLUMNS,
                             "current_A": table.tolist(), **(meta or {})})


#: the most cycles a learned file may say it was learned over (a cycle a minute for
#: two thousand years; more is an edit)
LEARNED_CYCLES_MAX = 10 ** 9


def read_learned(path: str | Path, task: str | None = None, meta: dict | None = None):
    """``(t0, dt, (n, 2) A)`` from a file :func:`write_learned` wrote; ParameterError if
    it is not one, or (`task`: a task's name) if it was learned on another task. `meta`,
    a dict, receives the file's other entries (rig, task, plan_sha256, ...)."""
    from .errors import ParameterError
    path = check_regular_file(path, "learned file")
    try:
        tree = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ParameterError(f"learned file {str(path)!r} is not JSON: {exc}") from None
    except RecursionError:
        raise ParameterError(f"learned file {str(path)!r} nests too deeply to be read (not a digtwin "
                             "learned feedforward)") from None
    if not isinstance(tree, dict) or tree.get("format") != "digtwin learned feedforward":
        raise ParameterError(f"learned file {str(path)!r} is not a digtwin learned feedforward "
                             "(written by 'digtwin dig --controller ilc --learned FILE')")
    if tree.get("columns", _LEARNED_COLUMNS) != _LEARNED_COLUMNS:
        raise ParameterError(f"learned file {str(path)!r} has the columns {tree['columns']!r}: a learned feedforward "
                             f"has {_LEARNED_COLUMNS!r}, in that order")
    if task is not None and "task" in tree and tree["task"] != task:
        raise ParameterError(f"learned file {str(path)!r} was learned on the task {tree['task']!r}, not on "
                             f"{task!r}: give another file (or none, to learn afresh)")
    from ._args import learned_correction
    cyc = tree.get("cycles", 1)
    if isinstance(cyc, bool) or not isinstance(cyc, int) or not 1 <= cyc <= LEARNED_CYCLES_MAX:
        raise ParameterError(f"learned file {str(path)!r}: cycles = {cyc!r:.40} must be a whole number in [1, "
                             f"{LEARNED_CYCLES_MAX:g}] (the cycles it was learned over; edited?)")
    for key in ("rig", "task"):
        if key in tree and not isinstance(tree[key], str):
            raise ParameterError(f"learned file {str(path)!r}: {key} = {tree[key]!r:.40} must be a name (text)")
    sha = tree.get("plan_sha256")
    if sha is not None and not (isinstance(sha, str) and len(sha) == 64 and all(c in "0123456789abcdef" for c in sha)):
        raise ParameterError(f"learned file {str(path)!r}: plan_sha256 = {sha!r:.40} must be the 64 hex digits of "
                             "the plan's fingerprint (edited?)")
    if meta is not None:
        meta.update({k: v for k, v in tree.items() if k not in ("format", "t0_s", "dt_s", "columns", "current_A")})
    cur = tree.get("current_A")
    if not isinstance(cur, list):
        raise ParameterError(f"learned file {str(path)!r}: current_A = {json.dumps(cur)[:40]} must be a list of "
                             "[horizontal, tilt] currents [A], one per sample")
    for i, row in enumerate(cur):
        if not (isinstance(row, list) and len(row) == 2
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row)):
            raise ParameterError(f"learned file {str(path)!r}: current_A row {i} = {json.dumps(row)[:40]} must be "
                                 "[horizontal, tilt], two numbers [A] (edited?)")
    for key in ("t0_s", "dt_s"):
        v = tree.get(key)
        if key in tree and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise ParameterError(f"learned file {str(path)!r}: {key} = {json.dumps(v)[:40]} must be a number [s]")
    try:
        t0, dt = float(tree["t0_s"]), float(tree["dt_s"])
        table = np.asarray(cur, float)
    except (KeyError, TypeError, ValueError) as exc:
        raise ParameterError(f"learned file {str(path)!r}: {exc}") from None
    return learned_correction((t0, dt, table), f"learned file {str(path)!r}")


def load_task(path: str | Path, rig=None):
    """Read a task file (TOML) and validate it against `rig` (default: the default rig).

    Raises ParameterError (unreadable file, bad TOML, unknown key, bad value) or
    UnreachableError (a setpoint outside the workspace)."""
    from .errors import DigtwinError
    from .rig import _in_file, _read_toml, load_rig
    from .trajectory.task import task_from_dict
    tree = _read_toml(path, "task file")
    rig = rig if rig is not None else load_rig()
    try:
        return task_from_dict(rig, tree, Path(path).stem)
    except DigtwinError as exc:
        raise _in_file(exc, "task file", path) from None


TRAJECTORY_UNITS = {"t": "s", "xp": "m", "xm": "m", "vp": "m/s", "vm": "m/s", "ap": "m/s^2",
                    "am": "m/s^2", "jp": "m/s^3", "jm": "m/s^3", "x": "m", "y": "m"}


#: the formats export_trajectory writes
TRAJECTORY_FORMATS = ("csv", "json", "mat")


def _out_dir(out_dir: Path) -> Path:
    """A folder to write into: not a file, not below a file, reachable."""
    from ._files import refuse_relative_without_working_folder
    from .errors import ParameterError
    from .outputset import check_parents
    refuse_relative_without_working_folder(out_dir, f"out_dir = {str(out_dir)!r}")
    if out_dir.exists() and not out_dir.is_dir():
        raise ParameterError(f"out_dir = {str(out_dir)!r} is a file, not a folder")
    check_parents(out_dir, out_dir, "out_dir")
    return out_dir


def _file_stem(stem) -> str:
    """`stem`, the name of files without their suffix: a plain name in the folder (no
    separator, not hidden or empty, no NUL, at most 200 bytes)."""
    from .errors import ParameterError, ParameterTypeError
    if not isinstance(stem, str):
        raise ParameterTypeError(f"stem = {stem!r:.60} must be a file name without its suffix (a string)")
    bad = ("is empty" if not stem.strip() else "holds a folder separator" if ("/" in stem or os.sep in stem)
           else "starts with '.' (a hidden file)" if stem.startswith(".") else "holds a NUL character" if "\0" in stem
           else "is longer than 200 bytes" if len(stem.encode("utf-8", "surrogateescape")) > 200 else "")
    if bad:
        raise ParameterError(f"stem = {stem!r:.60} {bad}: give a plain file name (e.g. 'trajectory')")
    return stem


def _require_trajectory(traj) -> None:
    from .errors import ParameterTypeError
    from .trajectory import Trajectory
    if not isinstance(traj, Trajectory):
        raise ParameterTypeError(f"traj = {traj!r:.60} must be a digtwin Trajectory (from digtwin.plan)")


def _trajectory_formats(formats) -> tuple:
    """`formats` checked: one or more distinct names of TRAJECTORY_FORMATS (a single
    name may be given as a string)."""
    from .errors import ParameterError, ParameterTypeError
    allowed = ", ".join(repr(f) for f in TRAJECTORY_FORMATS)
    if isinstance(formats, str):
        formats = (formats,)
    try:
        given = tuple(formats)
    except TypeError:
        raise ParameterTypeError(f"formats = {formats!r:.60} must be a collection of format names ({allowed})") from None
    if not given:
        raise ParameterError(f"formats = {given!r} is empty: give one or more of {allowed}")
    for f in given:
        if f not in TRAJECTORY_FORMATS:
            extra = ("; a ROS 2 message is written by digtwin.io.write_ros2_trajectory" if f == "ros2" else "")
            raise ParameterError(f"formats = {given!r:.80}: {f!r:.40} is not a trajectory format (allowed: "
                                 f"{allowed}, lower case){extra}")
    if len(set(given)) != len(given):
        twice = sorted({f for f in given if given.count(f) > 1})
        raise ParameterError(f"formats = {given!r:.80} names {', '.join(map(repr, twice))} twice: give each once")
    return given


def export_trajectory(traj, out_dir: str | Path, rate: float = 1000.0, stem: str = "trajectory",
                      formats=("csv", "json", "mat")) -> list[Path]:
    """Write a planned trajectory as CSV, JSON (summary + samples) and .mat (a
    ``[t xp xm]`` matrix ``ref`` for dSPACE/Simulink plus every column), or those of
    them in `formats` (a collection of those names; a ROS 2 message is
    :func:`write_ros2_trajectory`'s)."""
    from ._files import as_path
    _require_trajectory(traj)
    out_dir = _out_dir(as_path(out_dir, "out_dir"))
    formats = _trajectory_formats(formats)
    _file_stem(stem)
    s = traj.sample(rate)
    names = list(TRAJECTORY_UNITS)
    paths = []
    if "csv" in formats:
        paths.append(write_csv(out_dir / f"{stem}.csv", names, np.column_stack([s[n] for n in names]),
                               TRAJECTORY_UNITS))
    if "json" in formats:
        paths.append(write_json(out_dir / f"{stem}.json", {"summary": traj.summary(), "rate_Hz": rate,
                                                           "units": TRAJECTORY_UNITS,
                                                           "samples": {n: s[n] for n in names}}))
    if "mat" in formats:
        mat = {n: s[n] for n in names}
        mat["ref"] = np.column_stack([s["t"], s["xp"], s["xm"]])
        paths.append(write_mat(out_dir / f"{stem}.mat", mat))
    return paths


def write_rows_parquet(path: str | Path, rows: list[dict], columns: list[str], metadata: dict | None = None,
                       units: dict | None = None) -> Path:
    """Rows (dicts) as one Parquet file, atomically: text columns as strings, the others
    as float64 (None -> null, never NaN; ``point`` as int64); `metadata` (JSON) in the
    file's key-value metadata under "digtwin", each column's unit in its field metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    text = {"status", "reason", "warning", "digest"}
    arrays, fields = [], []
    for c in columns:
        vals = [r.get(c) for r in rows]
        if c in text:
            typ = pa.string()
            vals = ["" if v is None else str(v) for v in vals]
        elif c == "point":
            typ = pa.int64()
        else:
            typ = pa.float64()
            vals = [None if v is None or not math.isfinite(float(v)) else float(v) for v in vals]
        arrays.append(pa.array(vals, type=typ))
        meta = {"unit": units[c]} if units and c in units else None
        fields.append(pa.field(c, typ, metadata=meta))
    schema = pa.schema(fields, metadata={"digtwin": json.dumps(metadata or {})})
    table = pa.Table.from_arrays(arrays, schema=schema)
    return atomic_write(path, lambda tmp: pq.write_table(table, tmp))


def read_rows_parquet(path: str | Path) -> tuple[list[dict], dict]:
    """The rows and the "digtwin" metadata of a file :func:`write_rows_parquet` wrote."""
    import pyarrow.parquet as pq
    from .errors import ParameterError
    check_regular_file(path, "Parquet file")
    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as exc:
        raise ParameterError(f"Parquet file {str(path)!r} cannot be read: {exc}") from None
    meta = json.loads((table.schema.metadata or {}).get(b"digtwin", b"{}").decode() or "{}")
    return table.to_pylist(), meta
