"""The command line: thin. It parses arguments, calls the public API, prints and
writes files. Bad input exits with code 2 and one line on stderr."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from . import units
from .errors import DigtwinError

__all__ = ["main"]


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Help that shows every option's default (where it is not already in its text)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS):
            return text
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit code 2, and defaults in the help."""

    def __init__(self, *a, **k):
        k.setdefault("formatter_class", _Formatter)
        super().__init__(*a, **k)

    def error(self, message):  # noqa: D401 - argparse API
        sys.stderr.write(f"digtwin: error: {message}\n")
        raise SystemExit(2)


class _UsageError(DigtwinError, ValueError):
    pass


# ---------------------------------------------------------------- helpers
def _int_type(lo: int, hi: int | None = None, what: str = "a whole number"):
    """An argparse type: a whole number in [lo, hi], else a one-line usage error."""
    def parse(text):
        try:
            v = int(text, 10)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if v < lo or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(f"{text!r} must be {what} in [{lo}, {'...' if hi is None else hi}]")
        return v
    return parse


def _float_type(lo: float, hi: float, what: str):
    def parse(text):
        try:
            v = float(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"{text!r} is not a number ({what})") from None
        if not (np.isfinite(v) and lo <= v <= hi):
            raise argparse.ArgumentTypeError(f"{text!r} must be {what} in [{lo:g}, {hi:g}]")
        return v
    return parse


_SEED = _int_type(0, 2 ** 63 - 1, "a seed (a whole number >= 0)")

def _quantity(text: str, si: str, name: str) -> np.ndarray:
    """Parse ``0.02``, ``"20 mm"`` or a comma list ``0.02,0.1`` into SI floats."""
    out = []
    for item in text.split(","):
        try:
            value, unit = units.parse_quantity(item)
        except ValueError as exc:
            raise _UsageError(f"--{name} = {item.strip()!r} is not a number with an optional unit "
                              f"({si} by default): {exc}") from None
        unit = unit or si
        if not units.compatible(unit, si):
            raise _UsageError(f"--{name} = {item.strip()!r}: unit {unit!r} does not convert to {si}")
        out.append(units.to_si(value, unit))
    arr = np.asarray(out, float)
    if not np.all(np.isfinite(arr)):
        raise _UsageError(f"--{name} = {text!r} is not finite")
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
        out[key.strip()] = {"value": value.strip()}       # a table: a bare number is in the edge unit
    return out


def _rig(args):
    from .rig import load_rig
    rig = load_rig(getattr(args, "rig", None), _overrides(getattr(args, "set", None)))
    args._rig_obj = rig                     # for the output set's rig.toml
    return rig


def _provenance(args) -> dict:
    """What made this run: the command, the rig and its overrides, the task, the
    versions (summary.json and the reports show it; run.json adds the times)."""
    from .provenance import environment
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
    from .outputset import run_id
    return run_id()


def _command_line(args) -> str:
    import shlex
    argv = sys.argv[1:] if getattr(args, "_argv", None) is None else args._argv
    return " ".join(["digtwin", *(shlex.quote(a) for a in argv)])


def _write_summary(args, path, data):
    """summary.json (or plan.json, ...) with the run's provenance."""
    from .io import write_json
    return write_json(path, {**data, "provenance": _provenance(args)})


def _emit(args, data: dict, text: str) -> None:
    """Print the command's result; with an output set open, held until the set is in
    place, its staged paths shown as where the files end up."""
    if getattr(args, "_oset", None) is not None:
        args._pending = (data, text)
        return
    _print(args, data, text)


def _print(args, data, text, oset=None) -> None:
    from .io import dumps_json
    out = dumps_json(data) if getattr(args, "json", False) else text.rstrip() + "\n"
    if oset is not None:
        for staged, final in oset.renames():
            out = out.replace(str(staged), str(final))
    sys.stdout.write(out)


def _staged(args, path) -> Path:
    """Where to write a file outside --out (--write-rig, --learned) so that it lands with the set."""
    oset = getattr(args, "_oset", None)
    return Path(path) if oset is None else oset.external(path)


def _rig_options(p):
    p.add_argument("--rig", metavar="FILE", help="rig TOML file read on top of the default rig")
    p.add_argument("--set", metavar="KEY=VALUE", action="append",
                   help="override one rig value by dotted name (edge unit, or 'VALUE UNIT'); repeatable")
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")


# ---------------------------------------------------------------- rig summary
def rig_summary(rig) -> dict:
    """Derived figures of a rig: start pose, static forces, masses, speeds, frequencies."""
    from .kinematics import forward, start_pose
    from .plant.mechanics import body
    from .statics import (dynamic_masses, max_speeds, natural_frequency, static_forces,
                          thesis_dynamic_masses)
    from .workspace import workspace
    xp0, xm0 = start_pose(rig)
    x, y = forward(rig, xp0, xm0)
    fh, ft = static_forces(rig, xp0, xm0)
    b = body(rig)
    xpc, xmc = rig.horizontal.cylinder.stroke / 2, rig.tilt.cylinder.stroke / 2
    Mp, Mm = dynamic_masses(rig, xpc, xmc)
    Mp_t, Mm_t = thesis_dynamic_masses(rig)
    vh, vt = max_speeds(rig)
    ws = workspace(rig)
    xmin, xmax, ymin, ymax = ws.bounds()
    return {
        "name": rig.name,
        "start_pose": {"xp_m": xp0, "xm_m": xm0, "x_m": x, "y_m": y},
        "static_forces_at_start_N": {"horizontal": fh, "tilt": ft},
        "centre_of_gravity_m": {"x": b.cog_x, "y": b.cog_y, "mass_kg": b.mass},
        "dynamic_masses_at_mid_stroke_kg": {"horizontal": Mp, "tilt": Mm},
        "thesis_dynamic_masses_kg": {"horizontal": Mp_t, "tilt": Mm_t},
        "natural_frequency_at_mid_stroke_rad_s": {
            "horizontal": natural_frequency(rig, "horizontal", xpc, xmc),
            "tilt": natural_frequency(rig, "tilt", xpc, xmc)},
        "linearised_modes_at_mid_stroke": _modes(rig, xpc, xmc),
        "max_speed_m_s": {"horizontal": vh, "tilt": vt},
        "workspace": {"area_m2": ws.area, "x_range_m": [xmin, xmax], "y_range_m": [ymin, ymax]},
    }


def _modes(rig, xp, xm) -> dict:
    """The coupled linearisation's modes (seals at rest in presliding) per actuator."""
    from .linear import linearise
    try:
        lin = linearise(rig, xp, xm)
        return {a: {"w0_rad_s": lin.mode(a)["w0"], "damping": lin.mode(a)["damping"]} for a in ("horizontal", "tilt")}
    except DigtwinError:
        return {}


def _summary_text(s: dict) -> str:
    sp = s["start_pose"]
    f = s["static_forces_at_start_N"]
    dm = s["dynamic_masses_at_mid_stroke_kg"]
    tm = s["thesis_dynamic_masses_kg"]
    wn = s["natural_frequency_at_mid_stroke_rad_s"]
    v = s["max_speed_m_s"]
    w = s["workspace"]
    cg = s["centre_of_gravity_m"]
    return "\n".join([
        f"rig: {s['name']}",
        f"  start pose (4.17): xp = {sp['xp_m'] / units.MM:.1f} mm, xm = {sp['xm_m'] / units.MM:.1f} mm"
        f" -> L = ({sp['x_m']:.4f}, {sp['y_m']:.4f}) m",
        f"  static forces there: horizontal {f['horizontal']:.1f} N, tilt {f['tilt']:.1f} N (seed 4.3.3: F_C = 1135 N)",
        f"  beam + load: m1 = {cg['mass_kg']:.2f} kg, centre of gravity ({cg['x']:.3f}, {cg['y']:.3f}) m from B",
        f"  dynamic masses at mid-stroke: horizontal {dm['horizontal']:.1f} kg, tilt {dm['tilt']:.1f} kg"
        f" (thesis convention: {tm['horizontal']:.1f} kg, {tm['tilt']:.1f} kg; seed Mp = 185.4 kg)",
        f"  hydraulic natural frequency at mid-stroke (oil and mass): horizontal {wn['horizontal']:.0f} rad/s,"
        f" tilt {wn['tilt']:.0f} rad/s",
        *([f"  linearised at mid-stroke (coupled, seals in presliding): horizontal "
           f"{s['linearised_modes_at_mid_stroke']['horizontal']['w0_rad_s']:.0f} rad/s, beta "
           f"{s['linearised_modes_at_mid_stroke']['horizontal']['damping']:.3f}; tilt "
           f"{s['linearised_modes_at_mid_stroke']['tilt']['w0_rad_s']:.0f} rad/s, beta "
           f"{s['linearised_modes_at_mid_stroke']['tilt']['damping']:.3f}"] if s.get("linearised_modes_at_mid_stroke") else []),
        f"  no-load max speed qN/A: horizontal {v['horizontal']:.4f} m/s, tilt {v['tilt']:.4f} m/s",
        f"  workspace: {w['area_m2']:.4f} m^2, x in [{w['x_range_m'][0]:.3f}, {w['x_range_m'][1]:.3f}] m,"
        f" y in [{w['y_range_m'][0]:.3f}, {w['y_range_m'][1]:.3f}] m",
    ])


# ---------------------------------------------------------------- commands
def _cmd_rig_show(args):
    rig = _rig(args)
    rows = rig.table()
    if args.json:
        _emit(args, {"name": rig.name, "parameters": rows, "derived": rig_summary(rig)}, "")
        return
    lines = [f"{rig.name}", f"{'parameter':38s} {'value':>12s} {'unit':10s} source"]
    for r in rows:
        val = r["value"] if isinstance(r["value"], str) else f"{r['value']:.6g}"
        lines.append(f"{r['name']:38s} {val:>12s} {r['unit']:10s} {r['source']}")
    lines += ["", _summary_text(rig_summary(rig))]
    _emit(args, {}, "\n".join(lines))


def _cmd_forward(args):
    from .kinematics import forward_pose
    rig = _rig(args)
    xp = _quantity(args.xp, "m", "xp")
    xm = _quantity(args.xm, "m", "xm")
    p = forward_pose(rig, xp, xm)
    data = {"xp_m": p.xp, "xm_m": p.xm, "x_m": p.x, "y_m": p.y, "beam_angle_rad": p.beam_angle,
            "psi_rad": p.psi, "phi_rad": p.phi}
    text = "\n".join(
        f"xp = {a / units.MM:8.2f} mm, xm = {b / units.MM:8.2f} mm -> L = ({x:.4f}, {y:.4f}) m, "
        f"beam {ba / units.DEG:+.2f} deg above horizontal, tilt actuator {ph / units.DEG:+.2f} deg from vertical"
        for a, b, x, y, ba, ph in zip(*(np.atleast_1d(v) for v in (p.xp, p.xm, p.x, p.y, p.beam_angle, p.phi))))
    _emit(args, data, text)


def _cmd_backward(args):
    from .kinematics import backward
    rig = _rig(args)
    x = _quantity(args.x, "m", "x")
    y = _quantity(args.y, "m", "y")
    xp, xm = backward(rig, x, y)
    data = {"x_m": x, "y_m": y, "xp_m": xp, "xm_m": xm}
    text = "\n".join(f"L = ({a:.4f}, {b:.4f}) m -> xp = {c / units.MM:.3f} mm, xm = {d / units.MM:.3f} mm"
                     for a, b, c, d in zip(*(np.atleast_1d(v) for v in (x, y, xp, xm))))
    _emit(args, data, text)


def _cmd_statics(args):
    from .statics import dynamic_masses, natural_frequency, static_forces
    rig = _rig(args)
    xp = _quantity(args.xp, "m", "xp")
    xm = _quantity(args.xm, "m", "xm")
    load = None if args.load is None else _scalar(args.load, "kg", "load")
    if load is not None:
        from .rig import field_specs
        spec = field_specs()["masses.load_mass"]
        if not spec.lo <= load <= spec.hi:
            raise _UsageError(f"--load = {load:g} kg is out of range [{spec.lo:g}, {spec.hi:g}] kg "
                              "(the range of masses.load_mass)")
    fh, ft = static_forces(rig, xp, xm, load)
    Mp, Mm = dynamic_masses(rig, xp, xm, load)
    data = {"xp_m": xp, "xm_m": xm, "load_kg": rig.masses.load_mass if load is None else load,
            "force_horizontal_N": fh, "force_tilt_N": ft,
            "pressure_difference_horizontal_bar": units.from_si(fh / rig.horizontal.cylinder.area, "bar"),
            "pressure_difference_tilt_bar": units.from_si(ft / rig.tilt.cylinder.area, "bar"),
            "dynamic_mass_horizontal_kg": Mp, "dynamic_mass_tilt_kg": Mm,
            "natural_frequency_horizontal_rad_s": natural_frequency(rig, "horizontal", xp, xm, load),
            "natural_frequency_tilt_rad_s": natural_frequency(rig, "tilt", xp, xm, load)}
    text = "\n".join(
        f"xp = {a / units.MM:.2f} mm, xm = {b / units.MM:.2f} mm: F_horizontal = {c:.1f} N "
        f"({units.from_si(c / rig.horizontal.cylinder.area, 'bar'):.2f} bar), F_tilt = {d:.1f} N "
        f"({units.from_si(d / rig.tilt.cylinder.area, 'bar'):.2f} bar); dynamic masses {e:.1f} kg, {f:.1f} kg"
        for a, b, c, d, e, f in zip(*(np.atleast_1d(v) for v in (xp, xm, fh, ft, Mp, Mm))))
    _emit(args, data, text)


def _write_workspace(rig, out: Path) -> dict:
    from .kinematics import forward_pose, start_pose
    from .plots import figure_workspace, save_figure
    from .workspace import workspace
    ws = workspace(rig)
    pose = forward_pose(rig, *start_pose(rig))
    files = save_figure(figure_workspace(rig, ws, pose), out / "workspace")
    return {"area_m2": ws.area, "bounds_m": ws.bounds(), "files": [str(f) for f in files]}


def _cmd_workspace(args):
    rig = _rig(args)
    info = _write_workspace(rig, Path(args.out))
    b = info["bounds_m"]
    _emit(args, info, f"workspace of {rig.name}: {info['area_m2']:.4f} m^2, x in [{b[0]:.3f}, {b[1]:.3f}] m, "
                      f"y in [{b[2]:.3f}, {b[3]:.3f}] m\nwrote " + ", ".join(info["files"]))


def _cmd_demo(args):
    from .io import write_json
    rig = _rig(args)
    out = Path(args.out)
    summary = rig_summary(rig)
    info = _write_workspace(rig, out)
    _write_summary(args, out / "rig_summary.json", summary)
    _emit(args, {"summary": summary, "workspace": info},
          _summary_text(summary) + "\nwrote " + ", ".join(info["files"] + [str(out / "rig_summary.json")]))


def _progress_bar(desc: str):
    """A tqdm bar on stderr that appears only for runs longer than a second."""
    from tqdm import tqdm
    bar = tqdm(total=100, desc=desc, unit="%", delay=1.0, leave=False, file=sys.stderr,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}")

    def update(fraction):
        bar.update(int(100 * fraction) - bar.n)
    return bar, update


def _reference_from_args(args, rig):
    from .kinematics import start_pose
    from .reference import Reference
    if args.reference and args.step:
        raise _UsageError("give either REFERENCE.csv or --step, not both")
    if args.reference:
        from .io import read_record
        si = {"t": "s", "xp": "m", "xm": "m", "vp": "m/s", "vm": "m/s", "ap": "m/s^2", "am": "m/s^2"}
        conv = read_record(args.reference, si, required=("t", "xp", "xm"), what="reference")
        return Reference.from_arrays(rig, conv["t"], conv["xp"], conv["xm"], conv.get("vp"),
                                     conv.get("vm"), conv.get("ap"), conv.get("am"))
    if not args.step:
        raise _UsageError("give a REFERENCE.csv (columns t, xp, xm) or --step")
    xp0, xm0 = start_pose(rig) if args.start is None else _pair(args.start, "start")
    xp1, xm1 = (xp0, xm0) if args.to is None else _pair(args.to, "to")
    duration = _scalar(args.duration, "s", "duration")
    t_step = _scalar(args.t_step, "s", "t-step")
    if not duration > 0:
        raise _UsageError(f"--duration = {args.duration!r} must be a time > 0 s")
    if not 0 <= t_step <= duration:
        raise _UsageError(f"--t-step = {args.t_step!r} must be a time in [0, --duration = {duration:g}] s")
    return Reference.step(rig, xp0=xp0, xm0=xm0, xp1=xp1, xm1=xm1, t_step=t_step, duration=duration)


def _pair(text, name):
    v = np.atleast_1d(_quantity(text, "m", name))
    if v.size != 2:
        raise _UsageError(f"--{name} = {text!r} must be two positions XP,XM")
    return float(v[0]), float(v[1])


def _cmd_simulate(args):
    from .control import make_controller
    from .io import export_series, write_json
    from .plots import figure_simulation, save_figure
    from .simulate import SERIES_UNITS, simulate
    rig = _rig(args)
    ref = _reference_from_args(args, rig)
    ctl = make_controller(args.controller, sample_time=None if args.sample_time is None
                          else _scalar(args.sample_time, "s", "sample-time"))
    bar, update = _progress_bar("simulate")
    try:
        res = simulate(rig, ref, ctl, integrator=args.integrator, formulation=args.formulation,
                       progress=update)
    finally:
        bar.close()
    summary = {"summary": res.summary(), "settings": res.settings, "stats": res.stats}
    files = []
    if args.out:
        out = Path(args.out)
        names, data = res.table()
        files += export_series(out, "simulation", names, data, SERIES_UNITS)
        files += save_figure(figure_simulation(res), out / "simulation")
        files.append(_write_summary(args, out / "summary.json", summary))
    s = summary["summary"]
    text = (f"simulated {s['duration_s']:.3f} s in {res.stats['wall_s'] * 1e3:.1f} ms "
            f"({s['duration_s'] / max(res.stats['wall_s'], 1e-12):.0f}x real time, {args.integrator})\n"
            f"max |error|: horizontal {s['horizontal']['max_error_mm']:.2f} mm "
            f"({s['horizontal']['max_error_pct_stroke']:.2f} % of stroke), tilt "
            f"{s['tilt']['max_error_mm']:.2f} mm ({s['tilt']['max_error_pct_stroke']:.2f} %)\n"
            f"energy drawn from the supply: {s['energy_supply_J']:.1f} J")
    for w in s.get("warnings", []):
        text += f"\nwarning: {w}"
    if files:
        text += "\nwrote " + ", ".join(str(f) for f in files)
    summary["files"] = [str(f) for f in files]
    _emit(args, summary, text)


def _cmd_linear(args):
    from .io import write_json
    from .linear import linearise, transfer_model
    from .plots import figure_bode, save_figure
    rig = _rig(args)
    xp = rig.horizontal.cylinder.stroke / 2 if args.xp is None else _scalar(args.xp, "m", "xp")
    xm = rig.tilt.cylinder.stroke / 2 if args.xm is None else _scalar(args.xm, "m", "xm")
    tm = transfer_model(rig, args.actuator, xp, xm)
    lin = linearise(rig, xp, xm)
    mode = lin.mode(args.actuator)
    data = {"actuator": args.actuator, "xp_m": xp, "xm_m": xm,
            "c3_m_per_s": tm.c3, "c4_s2": tm.c4, "c5_s": tm.c5, "c0": tm.c0, "c6_Pa_s": tm.c6,
            "w0_rad_s": tm.w0, "beta": tm.beta, "pole_rad_s": tm.pole, "regime": tm.regime,
            "seal_stiffness_N_m": tm.K, "kq_m3_s": tm.kq, "kc_m3_s_Pa": tm.kc,
            "friction_slope_N_s_m": tm.B, "dynamic_mass_kg": tm.M, "effective_volume_m3": tm.Ve,
            "linearised_w0_rad_s": mode["w0"], "linearised_damping": mode["damping"],
            "transfer_functions": tm.coefficients(),
            "state_space": {**lin.as_dict(), "states": "x1 [m], psi [rad], dx1 [m/s], dpsi [rad/s], p1_h, p2_h, "
                                                      "p1_t, p2_t [Pa] (and the seals' bristles z_h, z_t [m])"}}
    text = (f"{args.actuator} actuator at xp = {xp / units.MM:.1f} mm, xm = {xm / units.MM:.1f} mm:\n"
            f"  x/xv = c3 / (c4 s^3 + c5 s^2 + s + c0): c3 = {tm.c3:.4g} m/s, c4 = {tm.c4:.4g} s^2, "
            f"c5 = {tm.c5:.4g} s, c0 = {tm.c0:.4g} ((2.26) with the seals in presliding; c0 = 0 sliding)\n"
            f"  Pl/xv: c6 = {tm.c6:.4g} Pa s\n"
            f"  w0 = {tm.w0:.1f} rad/s, beta = {tm.beta:.3f}, slow pole {tm.pole:.2f} rad/s "
            f"(dynamic mass {tm.M:.1f} kg, seal stiffness {tm.K:.3g} N/m)\n"
            f"  numerical linearisation of the nonlinear model: w0 = {mode['w0']:.1f} rad/s, "
            f"damping {mode['damping']:.3f}")
    if args.out:
        out = Path(args.out)
        files = save_figure(figure_bode([tm], lin, title=f"{args.actuator} actuator, xp = "
                                                           f"{xp / units.MM:.0f} mm, xm = {xm / units.MM:.0f} mm"),
                            out / f"bode_{args.actuator}")
        files.append(_write_summary(args, out / f"linear_{args.actuator}.json", data))
        data["files"] = [str(f) for f in files]
        text += "\nwrote " + ", ".join(data["files"])
    _emit(args, data, text)


def _cmd_bench(args):
    from .bench import BENCHMARKS
    from .io import write_json
    names = list(BENCHMARKS) if args.name == "all" else [args.name]
    results = {}
    for name in names:
        kwargs = {}
        if name == "sim" and args.quick:
            kwargs = {"repeats": 3, "scipy_seconds": 4.0}
        results[name] = BENCHMARKS[name](progress=lambda m: sys.stderr.write(f"bench {name}: {m}\n"),
                                         **kwargs)
        path = write_json(Path(args.out) / f"{name}.json", results[name])
        results[name]["file"] = str(path)
    lines = []
    for name, r in results.items():
        if name == "sim":
            c, sc = r["compiled"], r["scipy"]
            lines += [f"sim: 40 s dig-like run at {r['run']['controller_rate_Hz']:.0f} Hz, {r['run']['integrator']}",
                      f"  compiled: {c['wall_s_median'] * 1e3:.1f} ms -> {c['realtime_factor_median']:.0f}x real time "
                      f"(best {c['realtime_factor_best']:.0f}x; kernel alone {c['kernel_realtime_factor_median']:.0f}x)",
                      f"  scipy reference: {sc['realtime_factor']:.2f}x real time over {sc['simulated_s']:.0f} s; "
                      f"compiled / scipy = {r['ratio_compiled_over_scipy']:.0f}",
                      f"  max piston difference compiled vs scipy: {r['max_piston_difference_m'] * 1e3:.2e} mm",
                      f"  compile: {r['compile']['first_run_empty_cache_s']:.1f} s from an empty cache, "
                      f"{r['compile']['first_run_with_cache_s']:.2f} s with the cache",
                      f"  memory: {r['memory']['peak_traced_MB']:.1f} MB peak",
                      f"  wrote {r['file']}"]
        if name == "plan":
            lines += ["plan: the dig task, default limits",
                      f"  thesis {r['thesis']['duration_s']:.2f} s, optimal {r['optimal']['duration_s']:.2f} s "
                      f"({100 * r['optimal_shorter_than_thesis']:.1f} % shorter)",
                      f"  TOPP-RA (velocity + acceleration only) {r['toppra']['duration_s']:.2f} s; optimal is "
                      f"{100 * r['optimal_longer_than_toppra']:.2f} % longer while holding the jerk limit, "
                      f"{100 * r['optimal_nojerk_longer_than_toppra']:.1f} % with a jerk limit that cannot bind",
                      f"  compute: optimal {r['optimal']['compute_s_median'] * 1e3:.1f} ms, thesis "
                      f"{r['thesis']['compute_s_median'] * 1e3:.1f} ms, TOPP-RA "
                      f"{r['toppra']['compute_s_median'] * 1e3:.1f} ms (optimal / TOPP-RA "
                      f"{r['compute_ratio_optimal_over_toppra']:.1f})",
                      f"  wrote {r['file']}"]
        if name == "identify":
            lines += ["identify: closed-loop FRF of the tilt actuator, 60 s at 1 kHz, 20 dB",
                      f"  estimate + fit: {r['estimate_and_fit_s_median'] * 1e3:.1f} ms; the virtual experiment "
                      f"(two 60 s closed-loop runs): {r['experiment_s_median']:.2f} s "
                      f"({r['experiment_realtime_factor']:.0f}x real time)",
                      f"  breakaway tests (16 ramps, {r['breakaway']['record_s']:.0f} s, LuGre plant): "
                      f"{r['breakaway']['experiment_s_median']:.2f} s "
                      f"({r['breakaway']['experiment_realtime_factor']:.0f}x real time); estimate "
                      f"{r['breakaway']['estimate_s_median'] * 1e3:.1f} ms",
                      f"  wrote {r['file']}"]
        if name == "learn":
            lines += [f"learn: the dig cycle ({r['cycle_s']:.2f} s, {r['samples']} samples per axis)",
                      f"  ILC update {r['ilc_update_s_median'] * 1e3:.1f} ms against the cycle's simulation "
                      f"{r['simulation_s_median'] * 1e3:.1f} ms: {r['ilc_update_per_simulation']:.2f} of it",
                      f"  online adaptation adds {100 * r['adaptation_overhead_per_simulation']:.0f} % to the simulation "
                      f"({r['adaptive_simulation_s_median'] * 1e3:.1f} ms); ILC design "
                      f"{r['design_s_median'] * 1e3:.1f} ms, once per session",
                      f"  wrote {r['file']}"]
    _emit(args, results, "\n".join(lines))


def _ad_text(ad) -> str:
    """The Anderson-Darling result for a summary line (SciPy interpolates its p-value in
    tables from 1 % to 15 %, so it reads 'p >= 0.15' above them)."""
    if not ad:
        return ""
    p = "p >= 0.15" if ad["p_value"] >= 0.15 else f"p = {ad['p_value']:.3f}"
    return f"; Anderson-Darling {p} ({'normal' if ad['normal'] else 'not normal'})"


def _existing_toml(path: Path, what: str) -> dict:
    """The TOML tree of `path` to merge new entries into ({} if there is no such file)."""
    from .rig import _read_toml
    return _read_toml(path, what) if path.exists() else {}


def _identify_record(args, rig, kind, act, source):
    """A record: the virtual experiment (source None) or a file's columns in SI."""
    from .identify import COLUMNS
    from .identify.workflow import OPTIONAL_COLUMNS, run_experiment
    from .io import read_record
    if source is None:
        return run_experiment(rig, kind, act, snr_db=args.snr, seed=args.seed)
    need = [c for c in COLUMNS[kind] if c not in OPTIONAL_COLUMNS[kind]]
    return read_record(source, COLUMNS[kind], required=need, what=f"{kind} record")


def _frf_options(args, kind):
    """--delay, --fit-valve, --hold, --at for an FRF record (refused for the others)."""
    given = [o for o, v in (("--delay", args.delay), ("--fit-valve", args.fit_valve), ("--hold", args.hold),
                            ("--at", args.at)) if v not in (None, False)]
    if kind != "frf":
        if given:
            raise _UsageError(f"{given[0]} applies to the FRF, not to a {kind} record")
        return {}
    delay = None
    if args.delay is not None:
        delay = "estimate" if args.delay.strip() == "estimate" else _scalar(args.delay, "s", "delay")
        if delay != "estimate" and delay < 0:
            raise _UsageError(f"--delay = {args.delay!r} must be a time >= 0 s or 'estimate'")
    hold = None
    if args.hold is not None:
        hold = _scalar(args.hold, "s", "hold")
        if not hold > 0:
            raise _UsageError(f"--hold = {args.hold!r} must be a time > 0 s")
    at = None if args.at is None else _pair(args.at, "at")
    return {"delay": delay, "fit_valve": bool(args.fit_valve), "hold": hold, "at": at}


def _estimate_text(r) -> str:
    """The summary lines of one experiment's result."""
    res, act = r.result, r.actuator
    if r.kind == "frf":
        fit = res["fit"]
        text = (f"{act} FRF: w0 = {fit.w0_:.2f} rad/s [{fit.w0_ci_[0]:.2f}, {fit.w0_ci_[1]:.2f}], "
                f"beta = {fit.beta_:.4f} [{fit.beta_ci_[0]:.4f}, {fit.beta_ci_[1]:.4f}], c3 = {fit.c3_:.4g} m/s, "
                f"c4 = {fit.c4_:.4g} s^2, c5 = {fit.c5_:.4g} s (95 %)")
        if fit.delay_ > 0 or fit.delay_ci_ is not None:
            text += f"; delay {fit.delay_ * 1e3:.2f} ms"
        if fit.fit_valve:
            text += f"; valve wn {fit.valve_wn_:.0f} rad/s"
        text += (f"\n  bulk modulus {res['bulk_modulus_Pa'] / 1e9:.4f} GPa [{res['bulk_modulus_ci_Pa'][0] / 1e9:.4f}, "
                 f"{res['bulk_modulus_ci_Pa'][1] / 1e9:.4f}] at xp = {res['pose_m'][0] * 1e3:.0f} mm, "
                 f"xm = {res['pose_m'][1] * 1e3:.0f} mm; chi2_red {fit.chi2_red_:.2f}")
        if r.model:
            text += (f"\n  the model's own: w0 = {r.model['w0_rad_s']:.2f} rad/s, beta = {r.model['beta']:.4f}, "
                     f"E = {r.model['bulk_modulus_Pa'] / 1e9:.4f} GPa")
    elif r.kind == "friction":
        text = (f"{act} friction: Fc = {res['coulomb_N']:.2f} N [{res['coulomb_ci_N'][0]:.2f}, "
                f"{res['coulomb_ci_N'][1]:.2f}], Cv = {res['viscous_N_s_m']:.1f} N s/m "
                f"[{res['viscous_ci_N_s_m'][0]:.1f}, {res['viscous_ci_N_s_m'][1]:.1f}] (95 %)")
        text += _ad_text(res.get("anderson_darling"))
    elif r.kind == "breakaway":
        text = (f"{act} breakaway: Fc = {res['coulomb_N']:.2f} N [{res['coulomb_ci_N'][0]:.2f}, "
                f"{res['coulomb_ci_N'][1]:.2f}] (95 %) from {len(res['pairs'])} ramp pairs")
        text += _ad_text(res.get("anderson_darling"))
    else:
        q = res["nominal_flow_m3_s"]
        text = (f"{act} flow gain: qN = {units.from_si(q, 'l/min'):.3f} l/min "
                f"[{units.from_si(res['nominal_flow_ci_m3_s'][0], 'l/min'):.3f}, "
                f"{units.from_si(res['nominal_flow_ci_m3_s'][1], 'l/min'):.3f}] (95 %), max speed "
                f"{res['max_velocity_m_s'] * 1e3:.1f} mm/s at {units.from_si(res['load_pressure_Pa'], 'bar'):.2f} bar")
    if r.kind != "frf" and r.model:
        from .rig import field_specs
        specs = field_specs()
        text += "\n  the model's own: " + ", ".join(
            f"{e.parameter.split('.')[-1]} {units.from_si(e.model, specs[e.parameter].edge):.6g} "
            f"{specs[e.parameter].edge}" for e in r.estimates)
    for w in r.warnings:
        text += f"\n  warning: {w}"
    return text


def _identify_figures(rig, r, out: Path) -> list:
    from . import identify as idf
    from .plots import figure_breakaway, figure_frf, figure_friction, save_figure
    act = r.actuator
    if r.kind == "frf":
        return save_figure(figure_frf(r.result["frf"], r.result["fit"],
                                      idf.physical_response(rig, act, tuple(r.result["pose_m"]),
                                                            hold=r.result["hold_s"]),
                                      title=f"{act} actuator, closed-loop FRF"), out / f"frf_{act}")
    if r.kind == "friction":
        return save_figure(figure_friction(r.result, title=f"{act} actuator friction"), out / f"friction_{act}")
    if r.kind == "breakaway":
        return save_figure(figure_breakaway(r.record, r.result, rig.actuator(act).cylinder.area,
                                            title=f"{act} actuator, breakaway tests"), out / f"breakaway_{act}")
    return []


def _write_record(out: Path, kind: str, act: str, data: dict) -> Path:
    from .identify import COLUMNS
    from .io import write_csv
    cols = [c for c in COLUMNS[kind] if c in data]
    return write_csv(out / f"{kind}_{act}.csv", cols, np.column_stack([data[c] for c in cols]),
                     COLUMNS[kind])


def _write_identified(args, overrides, spreads):
    """--write-rig and --write-spread: merge the estimates into the files; (files, text)."""
    from .io import write_toml
    from .rig import merge_overrides
    files, text = [], ""
    if args.write_rig:
        path = Path(args.write_rig)
        tree = merge_overrides(_existing_toml(path, "rig file"), overrides, where=str(path))
        files.append(write_toml(_staged(args, path), tree))
        text += f"\n  wrote the estimates to {path} (use: digtwin dig --rig {path})"
    if args.write_spread:
        from .tasks.robustness import parse_spreads
        path = Path(args.write_spread)
        tree = _existing_toml(path, "uncertainty file")
        tree.setdefault("spread", {}).update(spreads)
        parse_spreads(tree)                 # it must load: checked before it is written
        files.append(write_toml(_staged(args, path), tree))
        text += f"\n  wrote the estimates' uncertainty to {path} (use: digtwin robustness --spread {path})"
    return files, text


def _check_identify_args(args):
    if bool(args.simulate) == bool(args.from_csv):
        raise _UsageError("give either --simulate or --from-csv FILE")
    if args.snr is not None:
        if not args.simulate:
            raise _UsageError("--snr sets the simulated sensor noise: it goes with --simulate")
        if not (np.isfinite(args.snr) and args.snr > 0):
            raise _UsageError(f"--snr = {args.snr!r} dB must be > 0 (the signal-to-noise ratio of the "
                              "simulated sensors; leave it out for the experiment's default)")


def _cmd_identify(args):
    from .identify.workflow import identify_record
    from .io import write_json
    rig = _rig(args)
    _check_identify_args(args)
    out = Path(args.out) if args.out else None
    if args.experiment == "all":
        return _identify_all(args, rig, out)
    kind, act = args.experiment, args.actuator
    if act is None:
        raise _UsageError(f"identify {kind} needs --actuator horizontal|tilt")
    opts = _frf_options(args, kind)
    data = _identify_record(args, rig, kind, act, None if args.simulate else args.from_csv)
    r = identify_record(rig, kind, act, data, simulated=bool(args.simulate), **opts)
    text = _estimate_text(r)
    files = []
    if out is not None:
        if args.simulate:
            files.append(_write_record(out, kind, act, data))
        files += _identify_figures(rig, r, out)
    more, note = _write_identified(args, r.to_overrides(), r.spread_entries())
    files += more
    text += note
    summary = r.summary()
    if out is not None:
        files.append(_write_summary(args, out / f"identify_{kind}_{act}.json", summary))
    if files:
        text += "\nwrote " + ", ".join(str(f) for f in files)
    summary["files"] = [str(f) for f in files]
    _emit(args, summary, text)


def _identify_all(args, rig, out):
    """Every experiment on the actuators (chapter 4 in one go), see
    :func:`digtwin.identify.workflow.identify_all`."""
    from .identify.workflow import KINDS, identify_all
    from .io import write_json
    for o, v in (("--delay", args.delay), ("--fit-valve", args.fit_valve), ("--hold", args.hold), ("--at", args.at)):
        if v not in (None, False):
            raise _UsageError(f"{o} applies to one FRF record: use 'identify frf'")
    acts = [args.actuator] if args.actuator else ["horizontal", "tilt"]
    folder = None if args.simulate else Path(args.from_csv)
    if folder is not None and not folder.is_dir():
        raise _UsageError(f"identify all --from {str(folder)!r}: give the folder holding "
                          "{frf,friction,breakaway,flow}_{horizontal,tilt}.csv (as --out writes them)")
    records, files, lines = {}, [], []
    bar, update = _progress_bar("identify all")
    try:
        todo = [(act, kind) for act in acts for kind in KINDS]
        for n, (act, kind) in enumerate(todo):
            src = None if folder is None else folder / f"{kind}_{act}.csv"
            if src is not None and not src.exists():
                lines.append(f"{act} {kind}: no record {src.name}, skipped")
                continue
            records[(kind, act)] = _identify_record(args, rig, kind, act, src)
            update(0.8 * (n + 1) / len(todo))
        res = identify_all(rig, records, simulated=bool(args.simulate))
        update(1.0)
    finally:
        bar.close()
    for key, r in res.results.items():
        lines.append(_estimate_text(r))
        if out is not None:
            if args.simulate:
                files.append(_write_record(out, r.kind, r.actuator, r.record))
            files += _identify_figures(rig, r, out)
    more, note = _write_identified(args, res.to_overrides(), res.spread_entries())
    files += more
    summary = res.summary()
    if out is not None:
        files.append(_write_summary(args, out / "identify_all.json", summary))
    head = "identified (95 % intervals)" + (", against the model's own values:" if args.simulate else ":")
    rows = [head]
    from .rig import field_specs
    specs = field_specs()
    shown = []
    for r in res.table():
        unit = "GPa" if r["parameter"] == "supply.bulk_modulus" else specs[r["parameter"]].edge
        e, lo, hi = (units.from_si(v, unit) for v in (r["estimate"], *r["ci95"]))
        extra = (f"   model {units.from_si(r['model'], unit):.5g}, {r['error_pct']:+.2f} %"
                 if r.get("error_pct") is not None else "")
        rows.append(f"  {r['parameter']:30s} {e:9.5g} {unit:7s} [{lo:.5g}, {hi:.5g}]{extra}")
        shown.append({"parameter": r["parameter"], "estimate": f"{e:.5g} {unit}", "interval": f"[{lo:.5g}, {hi:.5g}]",
                      **({"model": f"{units.from_si(r['model'], unit):.5g}", "error": f"{r['error_pct']:+.2f} %"}
                         if r.get("error_pct") is not None else {})})
    if out is not None:
        from .io import write_text
        from .report import identify_report_html
        figs = [(Path(f), Path(f).stem.replace("_", ", ")) for f in files if str(f).endswith(".png")]
        files.append(write_text(out / "report.html", identify_report_html(shown, figs, lines, _provenance(args))))
    text = "\n".join(lines + rows) + note
    if files:
        text += "\nwrote " + ", ".join(str(f) for f in files)
    summary["files"] = [str(f) for f in files]
    _emit(args, summary, text)


def _task(args, rig):
    from importlib import resources
    from .io import load_task
    given = getattr(args, "task_option", None)
    if given is not None:
        if args.task is not None:
            raise _UsageError(f"give the task once: {args.task!r} or --task {given!r}")
        args.task = given
    path = args.task or str(resources.files("digtwin").joinpath("data/dig_task.toml"))
    task = load_task(path, rig)
    args._task_obj, args._task_file = task, args.task or "(the shipped dig task)"
    return task


_FORMATS = ("csv", "json", "mat", "ros2")


def _formats(text: str) -> set:
    got = {f.strip() for f in text.split(",") if f.strip()}
    bad = sorted(got - set(_FORMATS))
    if bad or not got:
        raise _UsageError(f"--format = {text!r}: choose from {', '.join(_FORMATS)} (a comma list)")
    return got


def _cmd_plan(args):
    from .io import export_trajectory, write_json
    from .plots import figure_plan_path, figure_plan_profiles, save_figure
    from .trajectory import plan
    rig = _rig(args)
    task = _task(args, rig)
    traj = plan(rig, task, method=args.method)
    summary = traj.summary()
    formats = _formats(args.format)
    if args.out:
        out = Path(args.out)
        files = []
        if formats & {"csv", "json", "mat"}:
            files += [f for f in export_trajectory(traj, out) if f.suffix[1:] in formats]
        if "ros2" in formats:
            from .io import write_ros2_trajectory
            files.append(write_ros2_trajectory(out / "trajectory_ros2.yaml", traj, rate=args.ros2_rate))
        files += save_figure(figure_plan_path(rig, traj), out / "path")
        files += save_figure(figure_plan_profiles(traj), out / "profiles")
        files.append(_write_summary(args, out / "plan.json", summary))
        summary["files"] = [str(f) for f in files]
    a = traj.active
    text = (f"task {task.name}, method {args.method}: {traj.duration:.3f} s "
            f"(sections {', '.join(f'{d:.2f}' for d in summary['section_durations_s'])} s), "
            f"active constraint: {a['piston']} {a['limit']} at t = {a['t']:.2f} s, "
            f"computed in {traj.compute_time_s * 1e3:.1f} ms")
    for name in ("velocity", "acceleration", "jerk"):
        u = traj.utilisation[name]
        text += (f"\n  {name}: horizontal {100 * u['horizontal']['utilisation']:.1f} %, "
                 f"tilt {100 * u['tilt']['utilisation']:.1f} % of the limit")
    if args.out:
        text += "\nwrote " + ", ".join(summary["files"])
    _emit(args, summary, text)


def _soil(args, task):
    """--soil: None, or the task's [soil] (the default soil if the task has none)."""
    if args.soil == "none":
        return None
    from .plant.soil import Soil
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


def _cmd_robustness(args):
    from .io import write_json, write_rows_csv
    from .plots import figure_robustness, save_figure
    from .rig import _read_toml
    from .tasks.robustness import parse_spreads, run_robustness
    rig = _rig(args)
    task = _task(args, rig)
    spreads = parse_spreads(_read_toml(args.spread, "uncertainty file")) if args.spread else None
    soil = _soil(args, task)
    bar, update = _progress_bar("robustness")
    try:
        res = run_robustness(rig, task, spreads=spreads, runs=args.runs, seed=args.seed, planner=args.planner,
                             controller=args.controller, soil=soil, cycles=args.cycles,
                             sensor_noise=_sensor_noise(args), soil_variation=args.soil_variation,
                             progress=update)
    finally:
        bar.close()
    s = res.summary
    files = []
    if args.out:
        out = Path(args.out)
        cols, rows = res.rows()
        files.append(write_rows_csv(out / "runs.csv", cols, rows, {c: ("m" if c.startswith(("max", "rms")) else "-")
                                                                   for c in cols if c not in ("status", "reason")}))
        files += save_figure(figure_robustness(res), out / "robustness")
        if s.get("per_cycle"):
            from .plots import figure_robustness_cycles
            files += save_figure(figure_robustness_cycles(s), out / "robustness_cycles")
        files.append(_write_summary(args, out / "robustness.json", s))
        s["files"] = [str(f) for f in files]
    lines = [f"robustness of task {s['task']} ({s['planner']} planner, {s['controller']['name']} controller "
             f"designed on the nominal rig), {s['runs']} rigs, seed {s['seed']}:"]
    for a in ("horizontal", "tilt"):
        m = {k: ("-" if v is None else f"{v:.2f}") for k, v in s["max_error"][a].items()}
        lines.append(f"  {a}: max |error| nominal {s['nominal'][a]['max_error_mm']:.2f} mm; over the rigs median "
                     f"{m['median_mm']} mm, 95 % {m['p95_mm']} mm, worst {m['max_mm']} mm")
    for pc in s.get("per_cycle", []):
        m = pc["max_error"]
        ct = pc["cycle_time_s"]
        span = f", up to {ct['max']:.2f} s" if ct["max"] > ct["median"] + 0.005 else ""
        lines.append(f"  cycle {pc['cycle']:3d} ({ct['median']:.2f} s{span}): horizontal 95 % "
                     f"{m['horizontal']['p95_mm']:.3f} mm, worst {m['horizontal']['max_mm']:.3f} mm; tilt 95 % "
                     f"{m['tilt']['p95_mm']:.3f} mm, worst {m['tilt']['max_mm']:.3f} mm")
    if s.get("per_cycle"):
        lines.append(f"  runs with a later cycle worse than the first: {len(s['runs_with_a_cycle_worse_than_the_first'])}"
                     + (f" ({len(s['runs_with_a_cycle_worse_than_the_first_by_more_than_the_sensor_step'])} by more than"
                        " the sensor's step)" if args.sensor_noise else ""))
    known = [e for e in s["sensitivity"] if any(e[a]["index"] is not None for a in ("horizontal", "tilt"))]
    if not known:
        lines.append("  what drives it: too few runs to tell (20 or more are needed)")
    else:
        lines.append("  what drives it (share of the max error's spread each parameter explains, "
                     "horizontal / tilt):")
    for e in known[:4]:
        idx = [e[a]["index"] for a in ("horizontal", "tilt")]
        lines.append(f"    {e['parameter']:36s} " + " / ".join("  -  " if r is None else f"{r:.2f}" for r in idx))
    if s["failures"]:
        lines.append(f"  {len(s['failures'])} runs failed numerically (see robustness.json)")
    if files:
        lines.append("wrote " + ", ".join(str(f) for f in files))
    _emit(args, s, "\n".join(lines))


def _dig_cycles(args, rig, task, soil):
    """dig --cycles N: the cycle repeated on the rig, each cycle's errors, the learning."""
    from .io import export_series, export_trajectory, read_learned, write_json, write_learned
    from .plots import figure_cycles, figure_simulation, save_figure
    from .simulate import SERIES_UNITS
    from .tasks.cycles import run_cycles
    if args.learned and args.controller != "ilc":
        raise _UsageError("--learned goes with --controller ilc")
    if args.formulation != "two-chamber":
        raise _UsageError("--cycles runs the two-chamber model")
    learned = None
    if args.learned and Path(args.learned).exists():
        learned = read_learned(args.learned)
    bar, update = _progress_bar("dig cycles")
    try:
        res = run_cycles(rig, task, controller=args.controller, cycles=args.cycles, planner=args.planner, soil=soil,
                         soil_variation=args.soil_variation, sensor_noise=_sensor_noise(args), learned=learned,
                         progress=update)
    finally:
        bar.close()
    out = Path(args.out)
    files = export_trajectory(res.trajectory, out)
    names, data = res.simulation.table()
    files += export_series(out, "simulation", names, data, SERIES_UNITS)
    files += save_figure(figure_cycles(res.cycles, title=f"{args.controller} controller, {args.cycles} cycles"),
                         out / "cycles")
    files += save_figure(figure_simulation(res.simulation), out / "pistons")
    summary = {"task": task.name, "planner": args.planner, "controller": {"name": args.controller},
               "cycles": args.cycles, "per_cycle": res.cycles, "warnings": res.warnings,
               "ilc_design": None if res.design is None else res.design.as_dict(),
               "cycle_time_s": res.cycles[-1]["cycle_time_s"],
               "tracking": {a: res.cycles[-1][a] for a in ("horizontal", "tilt")}}
    if args.learned and res.learned is not None:
        files.append(write_learned(_staged(args, args.learned), res.learned, {"rig": rig.name, "task": task.name,
                                                               "cycles": args.cycles}))
    files.append(_write_summary(args, out / "summary.json", summary))
    lines = [f"dig cycles ({args.planner} planner, {args.controller} controller{', soil' if soil else ''}"
             f"{', sensor noise' if args.sensor_noise else ''}):"]
    for c in res.cycles:
        lines.append(f"  cycle {c['cycle']:3d}: {c['cycle_time_s']:.2f} s, max |error| horizontal "
                     f"{c['horizontal']['max_error_mm']:.3f} mm, tilt {c['tilt']['max_error_mm']:.3f} mm "
                     f"(rms {c['horizontal']['rms_error_mm']:.3f} / {c['tilt']['rms_error_mm']:.3f} mm)"
                     + (" re-planned" if c["replanned"] else ""))
    for w in res.warnings:
        lines.append(f"  note: {w}")
    lines.append("wrote " + ", ".join(str(f) for f in files))
    summary["files"] = [str(f) for f in files]
    _emit(args, summary, "\n".join(lines))


def _cmd_export_fmu(args):
    from .fmu import export_fmu
    rig = _rig(args)
    path = export_fmu(rig, Path(args.out) / "rig.fmu", inputs=args.inputs)
    names = "i_h, i_t [A]" if args.inputs == "currents" else "xp_ref, xm_ref [m]"
    _emit(args, {"fmu": str(path), "inputs": args.inputs},
          f"FMI 2.0 co-simulation FMU of {rig.name}: inputs {names}; outputs xp, xm, vp, vm, p1_h, p2_h, p1_t, "
          f"p2_t, x_L, y_L (SI); every rig parameter a parameter\nwrote {path}")


def _cmd_gui(args):
    from .gui import run_gui
    rig = _rig(args)
    run_gui(rig, _task(args, rig), method=args.method, out_dir=args.out)
    _emit(args, {"closed": True}, "digtwin gui: closed")


def _cmd_dig(args):
    from .io import export_series, export_trajectory, write_json, write_text
    from .plots import figure_dig_path, figure_plan_profiles, figure_simulation, figure_soil, save_figure
    from .report import dig_report_html
    from .simulate import SERIES_UNITS
    from .tasks import run_dig
    rig = _rig(args)
    task = _task(args, rig)
    soil = _soil(args, task)
    if args.cycles != 1 or args.controller == "ilc" or args.learned or args.sensor_noise:
        return _dig_cycles(args, rig, task, soil)
    bar, update = _progress_bar("dig")
    try:
        res = run_dig(rig, task, planner=args.planner, controller=args.controller,
                      formulation=args.formulation, soil=soil, progress=update)
    finally:
        bar.close()
    out = Path(args.out)
    files = export_trajectory(res.trajectory, out)
    names, data = res.simulation.table()
    files += export_series(out, "simulation", names, data, SERIES_UNITS)
    figs = [(save_figure(figure_dig_path(rig, res.trajectory, res.simulation,
                                         ground=None if soil is None else soil.ground), out / "path")[0],
             "End-effector path over the workspace: generated (dashed) and executed (seed figures 6.1/6.3)."),
            (save_figure(figure_simulation(res.simulation), out / "pistons")[0],
             "Piston positions against their references, tracking errors, chamber pressures and "
             "hydraulic forces (seed figures 6.2/6.4)."),
            (save_figure(figure_plan_profiles(res.trajectory), out / "profiles")[0],
             "Planned piston position, velocity, acceleration and jerk with their limits (seed 5.5/5.6).")]
    if soil is not None:
        figs.append((save_figure(figure_soil(res.simulation), out / "soil")[0],
                     "Soil force on the bucket and the load in it."))
    files += [f for f, _ in figs]
    files.append(write_text(out / "report.html", dig_report_html({**res.summary, "provenance": _provenance(args)}, figs)))
    files.append(_write_summary(args, out / "summary.json", res.summary))
    s = res.summary
    tr = s["tracking"]
    text = (f"dig cycle ({s['planner']} planner, {s['controller']['name']} controller, {s['formulation']} model"
            f"{', soil' if soil is not None else ''}): {s['cycle_time_s']:.2f} s\n"
            f"  max |error|: horizontal {tr['horizontal']['max_error_mm']:.2f} mm "
            f"({tr['horizontal']['max_error_pct_stroke']:.2f} % of stroke), tilt {tr['tilt']['max_error_mm']:.2f} mm "
            f"({tr['tilt']['max_error_pct_stroke']:.2f} %); seed (P control): model 36 mm / 10 mm, rig 18 mm / 14 mm\n"
            f"  end-effector: {s['max_end_effector_tracking_error_mm']:.2f} mm max; energy from the supply "
            f"{s['energy_supply_J']:.0f} J; bucket fill {s['bucket_fill_kg']:.2f} kg\n"
            f"  report: {out / 'report.html'}")
    for w in s.get("warnings", []):
        text += f"\n  warning: {w}"
    s = dict(s, files=[str(f) for f in files])
    _emit(args, s, text)


def _cycle_options(p):
    p.add_argument("--cycles", type=_int_type(1, 10000, "a number of cycles"), default=1, help="dig cycles in a row on the same rig (default 1)")
    p.add_argument("--sensor-noise", action="store_true",
                   help="position sensors with noise (5 um rms) and 16-bit quantisation, in the loop")
    p.add_argument("--soil-variation", type=_float_type(0.0, 0.9, "a relative variation"), default=0.2,
                   help="with soil and --cycles: the cycle-to-cycle variation of its cohesion and density "
                        "(default 0.2: +-20 %%)")


def _sensor_noise(args):
    from .tasks.cycles import SensorNoise
    return SensorNoise() if args.sensor_noise else None


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    p = _Parser(prog="digtwin", description="Digital twin and motion planner for electro-hydraulic "
                                             "excavator arms (after Kerkhof 2007). SI units; lengths "
                                             "may be given as '20 mm'.")
    p.add_argument("--version", action="version", version=f"digtwin {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    rig = sub.add_parser("rig", help="the rig's parameters")
    rsub = rig.add_subparsers(dest="rig_command", required=True, parser_class=_Parser)
    show = rsub.add_parser("show", help="parameter table with units and provenance")
    _rig_options(show)
    show.set_defaults(func=_cmd_rig_show)

    kin = sub.add_parser("kinematics", help="forward and backward kinematics")
    ksub = kin.add_subparsers(dest="kin_command", required=True, parser_class=_Parser)
    fw = ksub.add_parser("forward", help="piston positions -> end-effector L")
    fw.add_argument("--xp", required=True, help="horizontal piston position [m], e.g. 0.02 or '20 mm' or a comma list")
    fw.add_argument("--xm", required=True, help="tilt piston position [m]")
    _rig_options(fw)
    fw.set_defaults(func=_cmd_forward)
    bw = ksub.add_parser("backward", help="end-effector L -> piston positions")
    bw.add_argument("--x", required=True, help="end-effector x [m]")
    bw.add_argument("--y", required=True, help="end-effector y [m]")
    _rig_options(bw)
    bw.set_defaults(func=_cmd_backward)

    st = sub.add_parser("statics", help="static piston forces and dynamic masses at a pose")
    st.add_argument("--xp", required=True, help="horizontal piston position [m]")
    st.add_argument("--xm", required=True, help="tilt piston position [m]")
    st.add_argument("--load", help="load mass in the bucket [kg] (default: the rig's)")
    _rig_options(st)
    st.set_defaults(func=_cmd_statics)

    ws = sub.add_parser("workspace", help="draw the workspace and the rig (PNG and SVG)")
    ws.add_argument("--out", default="out/workspace", help="output folder")
    _rig_options(ws)
    ws.set_defaults(func=_cmd_workspace)

    sim = sub.add_parser("simulate", help="closed-loop simulation of a piston reference")
    sim.add_argument("reference", nargs="?", help="CSV, .mat or Parquet with columns t [s], xp [m], xm [m] "
                                                  "(optional vp, vm, ap, am; CSV units in [brackets]); "
                                                  "a .mat 'ref' matrix [t xp xm] works too")
    sim.add_argument("--step", action="store_true", help="a step of the piston references instead")
    sim.add_argument("--start", metavar="XP,XM", help="step: initial pistons [m] (default the start pose)")
    sim.add_argument("--to", metavar="XP,XM", help="step: final pistons [m]")
    sim.add_argument("--t-step", default="0.5", help="step: time of the step [s] (default 0.5)")
    sim.add_argument("--duration", default="3.0", help="step: length of the run [s] (default 3)")
    sim.add_argument("--integrator", choices=("compiled", "scipy"), default="compiled",
                     help="compiled: the numba kernel (fast); scipy: solve_ivp Radau at rtol 1e-9 (the reference)")
    sim.add_argument("--formulation", choices=("two-chamber", "thesis"), default="two-chamber",
                     help="two-chamber: both chamber pressures, cavitation; thesis: the seed's load pressure (2.19)")
    sim.add_argument("--controller", choices=("p", "feedforward", "pressure-feedback", "adaptive"), default="p",
                     help="p: the seed's position loop; feedforward: the model's flow law inverted plus the P loop; "
                          "pressure-feedback: P plus load-pressure feedback designed on the linear model; adaptive: "
                          "feedforward with online flow-gain and leak estimates (default p)")
    sim.add_argument("--sample-time", help="controller sample time [s] (0 = continuous; default the rig's)")
    sim.add_argument("--out", help="folder for simulation.csv/.parquet/.mat, summary.json and figures")
    _rig_options(sim)
    sim.set_defaults(func=_cmd_simulate)

    lin = sub.add_parser("linear", help="transfer functions (2.26), (2.32) and a Bode figure")
    lin.add_argument("--actuator", choices=("horizontal", "tilt"), required=True, help="which actuator")
    lin.add_argument("--xp", help="horizontal piston [m] (default mid-stroke)")
    lin.add_argument("--xm", help="tilt piston [m] (default mid-stroke)")
    lin.add_argument("--out", help="folder for the Bode figure and the coefficients")
    _rig_options(lin)
    lin.set_defaults(func=_cmd_linear)

    pl = sub.add_parser("plan", help="plan a trajectory for a task file (default: the dig task)")
    _task_options(pl, "task TOML file (default: the shipped dig task)",
                  "folder for trajectory.csv/.json/.mat, plan.json and figures", None)
    pl.add_argument("--format", default="csv,json,mat",
                    help="trajectory files to write with --out, a comma list of csv, json, mat, ros2 (a ROS 2 "
                         "trajectory_msgs/JointTrajectory in YAML) (default csv,json,mat)")
    pl.add_argument("--ros2-rate", type=_float_type(1.0, 10000.0, "a rate in Hz"), default=100.0,
                    help="ros2: points per second of the JointTrajectory (default 100)")
    pl.set_defaults(func=_cmd_plan)

    rb = sub.add_parser("robustness", help="Monte Carlo: the task on rigs drawn from the parameters' "
                        "uncertainty, the error distribution and what drives it")
    rb.add_argument("--task", help="task TOML file (default: the shipped dig task)")
    rb.add_argument("--runs", type=_int_type(1, 1000000, "a number of runs"), default=100,
                    help="number of sampled rigs (default 100)")
    rb.add_argument("--seed", type=_SEED, default=0, help="seed of the sampling (default 0)")
    rb.add_argument("--spread", metavar="FILE", help="uncertainty TOML ([spread] name = rel_sd); default "
                    "the shipped one (data/uncertainty.toml)")
    rb.add_argument("--planner", choices=("optimal", "thesis"), default="optimal",
                    help="optimal: minimum time under the limits; thesis: the seed's generator")
    rb.add_argument("--controller", choices=("feedforward", "p", "pressure-feedback", "adaptive", "ilc"),
                    default="feedforward", help="controller: feedforward (default), p (the seed's), pressure-feedback, adaptive (feedforward with "
                         "online flow-gain estimates), ilc (adaptive, then learning across --cycles)")
    _cycle_options(rb)
    rb.add_argument("--soil", choices=("none", "fee"), default="none",
                    help="none: digging in air; fee: the Fundamental Earthmoving Equation with the task's [soil]")
    rb.add_argument("--out", help="folder for runs.csv, robustness.json and the figure")
    _rig_options(rb)
    rb.set_defaults(func=_cmd_robustness)

    gu = sub.add_parser("gui", help="the trajectory toolbox in a window: edit setpoints, plan, simulate, save")
    _task_options(gu, "task TOML file to start from (default: the shipped dig task)",
                  "folder the Save button writes to", "out/gui")
    gu.set_defaults(func=_cmd_gui)

    dg = sub.add_parser("dig", help="the autonomous dig cycle end to end: plan, simulate, report")
    dg.add_argument("--out", default="out/dig", help="output folder")
    dg.add_argument("--task", help="task TOML file (default: the shipped dig task)")
    dg.add_argument("--planner", choices=("optimal", "thesis"), default="optimal",
                    help="optimal: minimum time under the limits; thesis: the seed's generator")
    dg.add_argument("--controller", choices=("feedforward", "p", "pressure-feedback", "adaptive", "ilc"),
                    default="feedforward", help="controller: feedforward (default), p (the seed's), pressure-feedback, adaptive (feedforward with "
                         "online flow-gain estimates), ilc (adaptive, then learning across --cycles)")
    _cycle_options(dg)
    dg.add_argument("--learned", metavar="FILE", help="ilc: start from the learned feedforward in FILE (if it "
                    "exists) and write what was learned back to it")
    dg.add_argument("--formulation", choices=("two-chamber", "thesis"), default="two-chamber",
                    help="two-chamber: both chamber pressures, cavitation; thesis: the seed's load pressure (2.19)")
    dg.add_argument("--soil", choices=("none", "fee"), default="none",
                    help="soil-tool interaction: none, or the Fundamental Earthmoving Equation with "
                         "the task's [soil] (default soil if the task has none)")
    _rig_options(dg)
    dg.set_defaults(func=_cmd_dig)

    ide = sub.add_parser("identify", help="identification: closed-loop FRF and fit, friction (constant "
                         "speed or breakaway), flow gain")
    ide.add_argument("experiment", choices=("frf", "friction", "breakaway", "flow", "all"),
                     help="one experiment, or all of them (both actuators unless --actuator)")
    ide.add_argument("--actuator", choices=("horizontal", "tilt"),
                     help="which actuator (identify all: both when left out)")
    ide.add_argument("--simulate", action="store_true", help="run the virtual experiment on the model")
    ide.add_argument("--from-csv", "--from", dest="from_csv", metavar="FILE",
                     help="a measured record: CSV (a header 'name [unit]', any unit digtwin knows: t [ms], "
                          "x [mm], dp [bar]...), MATLAB .mat or Parquet. Columns: frf t, w, u, y (e, x_other "
                          "optional); friction t, x, v_ref, dp (x_other); breakaway t, x, i, dp (x_other); "
                          "flow t, x, dp. For 'all' a folder of {experiment}_{actuator}.csv")
    ide.add_argument("--delay", metavar="SECONDS|estimate",
                     help="FRF: a pure delay in the loop (computation, logger), declared ('2 ms') or "
                          "'estimate'd by the fit")
    ide.add_argument("--fit-valve", action="store_true",
                     help="FRF: fit the servovalve's natural frequency instead of taking the rig file's")
    ide.add_argument("--hold", metavar="SECONDS",
                     help="FRF: the controller's hold time (default: the record's own sample time)")
    ide.add_argument("--at", metavar="XP,XM",
                     help="FRF: the pose the record was taken at [m] (default: from its y and x_other)")
    ide.add_argument("--snr", type=float, default=None,
                     help="simulated sensor noise: signal-to-noise ratio, dB > 0 (default per experiment: "
                          "FRF 40, friction, breakaway and flow 40)")
    ide.add_argument("--seed", type=_SEED, default=0, help="seed of the simulated noise (default 0)")
    ide.add_argument("--out", help="folder for the record, the results and the figures")
    ide.add_argument("--write-rig", metavar="FILE", help="write the estimates into a rig TOML override file")
    ide.add_argument("--write-spread", metavar="FILE", help="write the estimates' 95 %% intervals as relative "
                     "standard deviations into an uncertainty file for 'digtwin robustness'")
    _rig_options(ide)
    ide.set_defaults(func=_cmd_identify)

    bench = sub.add_parser("bench", help="benchmarks (ratios against a baseline in the same run)")
    bench.add_argument("name", choices=("sim", "plan", "identify", "learn", "all"),
                       help="sim: the closed loop against SciPy; plan: the planners against TOPP-RA; identify: "
                            "FRF and friction estimation; learn: ILC and adaptation per cycle; all")
    bench.add_argument("--out", default="out/bench", help="folder for the JSON results")
    bench.add_argument("--quick", action="store_true", help="fewer repeats, a shorter SciPy run")
    bench.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    bench.set_defaults(func=_cmd_bench)

    ex = sub.add_parser("export", help="the rig for other tools: an FMI 2.0 co-simulation FMU")
    exs = ex.add_subparsers(dest="export_command", required=True, parser_class=_Parser)
    fm = exs.add_parser("fmu", help="an FMI 2.0 co-simulation FMU of the rig (for Simulink, Dymola, "
                        "OpenModelica, FMPy...): inputs the valve currents or the piston references")
    fm.add_argument("--inputs", choices=("currents", "references"), default="currents",
                    help="currents: the two valve currents [A] drive the plant; references: piston references [m] "
                         "with the rig's P controller inside")
    fm.add_argument("--out", default="out/fmu", help="output folder (rig.fmu, rig.toml, ...)")
    _rig_options(fm)
    fm.set_defaults(func=_cmd_export_fmu)

    demo = sub.add_parser("demo", help="the rig at a glance: its summary and the workspace figure "
                          "(make demo runs 'digtwin dig')")
    demo.add_argument("--out", default="out/rig", help="output folder")
    _rig_options(demo)
    demo.set_defaults(func=_cmd_demo)
    return p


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
    from .outputset import OutputSet, check_output_folder
    out = getattr(args, "out", None) if args.command != "gui" else None
    external = [getattr(args, o, None) for o in ("write_rig", "write_spread", "learned")]
    if out is None and not any(external):
        return None
    if out is not None:
        check_output_folder(out)
    oset = OutputSet(out, command=_command_line(args), keep=args.command in _ACCUMULATING).__enter__()
    if out is not None:
        args.out = str(oset.dir)
    return oset


def _interrupted(sig_name: str, code: int) -> int:
    from .outputset import OutputSet
    s = OutputSet.current
    where = ""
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
    from .outputset import OutputSet
    OutputSet.current = None
    oset = None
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
        return _interrupted("SIGINT", 130)
    except _Terminated:
        _abort(oset)
        return _interrupted("SIGTERM", 143)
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
    from .io import write_json, write_toml
    rig = getattr(args, "_rig_obj", None)
    if rig is not None:
        write_toml(folder / "rig.toml", rig.to_toml_dict())
    task = getattr(args, "_task_obj", None)
    if task is not None:
        from .trajectory import task_to_dict
        write_toml(folder / "task.toml", task_to_dict(task))
    end = _now()
    run = _provenance(args)
    run.update({"started": started[0].isoformat(timespec="milliseconds"),
                "ended": end[0].isoformat(timespec="milliseconds"), "wall_s": end[1] - started[1]})
    write_json(folder / "run.json", run)


def _abort(oset) -> None:
    from .outputset import OutputSet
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
    from .outputset import OutputSet
    s = OutputSet.current
    if name is not None and s is not None:
        for staged, final in s.renames():
            name = str(name).replace(str(staged), str(final))
    hint = {errno.ENOSPC: ": free space on that disk, or give --out on another one",
            errno.EACCES: ": no permission; choose a folder you can write",
            errno.EROFS: ": the file system is read-only; choose another folder",
            errno.EDQUOT: ": the disk quota is used up"}.get(exc.errno, "")
    return f"{name}: {what}{hint}" if name is not None else f"{what}{hint}"


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
