"""The command line: rig show, kinematics, statics, workspace, demo."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import units
from ..derived import rig_summary
from ._common import (_UsageError, _emit, _quantity, _rig, _scalar, _sets, _write_summary)


# ---------------------------------------------------------------- rig summary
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
        f" -> L = ({_nz(sp['x_m'], 4):.4f}, {_nz(sp['y_m'], 4):.4f}) m",
        f"  static forces there: horizontal {_nz(f['horizontal'], 1):.1f} N, tilt {_nz(f['tilt'], 1):.1f} N "
        "(seed 4.3.3: F_C = 1135 N)",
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
        f"  no-load max speed at this supply (qN/A x sqrt((Ps - Pr)/dp_rated)): horizontal {v['horizontal']:.4f} m/s, tilt {v['tilt']:.4f} m/s",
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


def _nz(v: float, digits: int) -> float:
    """`v` as shown at `digits` decimals, with a rounding residue's sign dropped (no -0.0000)."""
    return float(round(float(v), digits)) + 0.0


def _cmd_forward(args):
    from ..kinematics import forward_pose
    rig = _rig(args)
    xp = _quantity(args.xp, "m", "xp")
    xm = _quantity(args.xm, "m", "xm")
    p = forward_pose(rig, xp, xm)
    data = {"xp_m": p.xp, "xm_m": p.xm, "x_m": p.x, "y_m": p.y, "beam_angle_rad": p.beam_angle,
            "psi_rad": p.psi, "phi_rad": p.phi}
    text = "\n".join(
        f"xp = {a / units.MM:8.2f} mm, xm = {b / units.MM:8.2f} mm -> L = ({_nz(x, 4):.4f}, {_nz(y, 4):.4f}) m, "
        f"beam {_nz(ba / units.DEG, 2):+.2f} deg above horizontal, tilt actuator {_nz(ph / units.DEG, 2):+.2f} deg "
        "from vertical"
        for a, b, x, y, ba, ph in zip(*np.broadcast_arrays(*(np.atleast_1d(v) for v in (p.xp, p.xm, p.x, p.y,
                                                                                           p.beam_angle, p.phi)))))
    _emit(args, data, text)


def _cmd_backward(args):
    from ..kinematics import backward
    rig = _rig(args)
    x = _quantity(args.x, "m", "x")
    y = _quantity(args.y, "m", "y")
    xp, xm = backward(rig, x, y)
    data = {"x_m": x, "y_m": y, "xp_m": xp, "xm_m": xm}
    text = "\n".join(f"L = ({a:.4f}, {b:.4f}) m -> xp = {c / units.MM:.3f} mm, xm = {d / units.MM:.3f} mm"
                     for a, b, c, d in zip(*np.broadcast_arrays(*(np.atleast_1d(v) for v in (x, y, xp, xm)))))
    _emit(args, data, text)


def _cmd_statics(args):
    from ..statics import dynamic_masses, natural_frequency, static_forces
    rig = _rig(args)
    xp = _quantity(args.xp, "m", "xp")
    xm = _quantity(args.xm, "m", "xm")
    load = None if args.load is None else _scalar(args.load, "kg", "load")
    if load is not None and _sets(args, "masses.load_mass"):
        raise _UsageError("--load and --set masses.load_mass both give the load: give one")
    if load is not None:
        from ..rig import field_specs
        spec = field_specs()["masses.load_mass"]
        if not spec.lo <= load <= spec.hi:
            raise _UsageError(f"--load = {load:g} kg is out of range [{spec.lo:g}, {spec.hi:g}] kg "
                              "(the range of masses.load_mass)")
    fh, ft = static_forces(rig, xp, xm, load)
    Mp, Mm = dynamic_masses(rig, xp, xm, load)
    from ..statics import holding_check
    held = holding_check(rig, xp, xm, load)
    data = {"xp_m": xp, "xm_m": xm, "load_kg": rig.masses.load_mass if load is None else load,
            "force_horizontal_N": fh, "force_tilt_N": ft,
            "pressure_difference_horizontal_bar": units.from_si(fh / rig.horizontal.cylinder.area, "bar"),
            "pressure_difference_tilt_bar": units.from_si(ft / rig.tilt.cylinder.area, "bar"),
            "dynamic_mass_horizontal_kg": Mp, "dynamic_mass_tilt_kg": Mm,
            "natural_frequency_horizontal_rad_s": natural_frequency(rig, "horizontal", xp, xm, load),
            "natural_frequency_tilt_rad_s": natural_frequency(rig, "tilt", xp, xm, load),
            "warnings": held}
    text = "\n".join(
        f"xp = {a / units.MM:.2f} mm, xm = {b / units.MM:.2f} mm: F_horizontal = {c:.1f} N "
        f"({units.from_si(c / rig.horizontal.cylinder.area, 'bar'):.2f} bar), F_tilt = {d:.1f} N "
        f"({units.from_si(d / rig.tilt.cylinder.area, 'bar'):.2f} bar); dynamic masses {e:.1f} kg, {f:.1f} kg"
        for a, b, c, d, e, f in zip(*np.broadcast_arrays(*(np.atleast_1d(v) for v in (xp, xm, fh, ft, Mp, Mm)))))
    text += "".join(f"\n  warning: {w}" for w in held)
    _emit(args, data, text)


def _write_workspace(rig, out: Path) -> dict:
    from ..kinematics import forward_pose, start_pose
    from ..plots import figure_workspace, save_figure
    from ..workspace import workspace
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
    rig = _rig(args)
    out = Path(args.out)
    summary = rig_summary(rig)
    info = _write_workspace(rig, out)
    _write_summary(args, out / "rig_summary.json", summary)
    _emit(args, {"summary": summary, "workspace": info},
          _summary_text(summary) + "\nwrote " + ", ".join(info["files"] + [str(out / "rig_summary.json")]))
