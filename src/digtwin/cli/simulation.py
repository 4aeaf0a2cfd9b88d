"""The command line: simulate, linear, export fmu."""

from __future__ import annotations

from pathlib import Path


from .. import units
from ..errors import DigtwinError, ParameterError
from ._common import (_UsageError, _emit, _file_line, _pair, _progress_bar, _rig, _scalar, _sets, _write_summary)


def _reference_from_args(args, rig):
    from ..kinematics import start_pose
    from ..reference import Reference
    if args.reference and args.step:
        raise _UsageError("give either REFERENCE.csv or --step, not both")
    if args.reference:
        given = [o for o, v in (("--start", args.start), ("--to", args.to), ("--t-step", args.t_step),
                                ("--duration", args.duration)) if v is not None]
        if given:
            raise _UsageError(f"{', '.join(given)} shape(s) a --step; the reference {args.reference} sets its own "
                              "poses and times: leave them out")
        from ..io import read_record
        si = {"t": "s", "xp": "m", "xm": "m", "vp": "m/s", "vm": "m/s", "ap": "m/s^2", "am": "m/s^2"}
        unused = []
        conv = read_record(args.reference, si, required=("t", "xp", "xm"), what="reference", unused=unused)
        if unused:
            args._notes = [f"column(s) {', '.join(unused)} of {args.reference} not used (a reference uses "
                           f"{', '.join(si)})"]
        try:
            return Reference.from_arrays(rig, conv["t"], conv["xp"], conv["xm"], conv.get("vp"),
                                         conv.get("vm"), conv.get("ap"), conv.get("am"))
        except ParameterError as exc:
            msg = str(exc)
            if not msg.startswith("reference "):
                raise
            # the file named, as a reading error names it, and the line of a sample
            msg = msg[len("reference "):]
            raise ParameterError(f"reference {args.reference!r}: {msg}{_file_line(exc, args.reference)}") from None
    if not args.step:
        raise _UsageError("give a REFERENCE.csv (columns t, xp, xm) or --step")
    xp0, xm0 = start_pose(rig) if args.start is None else _pair(args.start, "start")
    xp1, xm1 = (xp0, xm0) if args.to is None else _pair(args.to, "to")
    strokes = (rig.horizontal.cylinder.stroke, rig.tilt.cylinder.stroke)
    for opt, pair in (("start", (xp0, xm0)), ("to", (xp1, xm1))):
        for v, name, stroke in zip(pair, ("xp", "xm"), strokes):
            if not 0.0 <= v <= stroke:
                raise _UsageError(f"--{opt}: {name} = {v:g} m is outside the stroke [0, {stroke:g}] m")
    if args.to is not None and abs(xp1 - xp0) <= 1e-9 and abs(xm1 - xm0) <= 1e-9:    # within a nanometre
        start = "--start" if args.start is not None else "the start pose (4.17), where the step starts"
        raise _UsageError(f"--to {args.to}: equals {start}, so the step goes nowhere: give another --to, or leave "
                          "--to out for a hold")
    duration = _scalar("3.0" if args.duration is None else args.duration, "s", "duration")
    t_step = _scalar("0.5" if args.t_step is None else args.t_step, "s", "t-step")
    if not duration >= 0.002:
        raise _UsageError(f"--duration = {args.duration!r} must be a time of at least 2 ms (two samples)")
    if (xp1, xm1) == (xp0, xm0) and args.t_step is None:
        t_step = min(t_step, duration)        # a hold: the default step time has nothing to time
    if not 0 <= t_step <= duration:
        shown = "0.5 (the default)" if args.t_step is None else repr(args.t_step)
        # (the step's own rule, checked next: after the start, at the latest a sample before the end)
        raise _UsageError(f"--t-step = {shown} must be a time in (0, {duration - 1e-3:g}] s (after the start, at "
                          f"the latest --duration = {duration:g} s less one 1 ms sample)")
    if (xp1, xm1) == (xp0, xm0) and args.t_step is not None:
        raise _UsageError(f"--t-step {args.t_step}: the step goes nowhere (--to is not given), so it has no time: "
                          "give --to XP,XM, or leave --t-step out for a hold")
    try:
        return Reference.step(rig, xp0=xp0, xm0=xm0, xp1=xp1, xm1=xm1, t_step=t_step, duration=duration)
    except ParameterError as exc:
        if not str(exc).startswith("t_step = "):
            raise
        # the step's own rule (no step at the first or last sample), named as the option
        shown = " (the default)" if args.t_step is None else ""
        rest = str(exc)[len('t_step'):].lstrip()
        if args.t_step is not None and rest.startswith("= ") and ": " in rest:
            rest = f"= {args.t_step!r}" + rest[rest.index(":"):]     # as given (2.9999999 is not 3)
        raise _UsageError(f"--t-step{shown} {rest}") from None


def _cmd_simulate(args):
    from ..control import make_controller
    from ..io import export_series
    from ..plots import figure_simulation, save_figure
    from ..simulate import SERIES_UNITS, simulate
    rig = _rig(args)
    ref = _reference_from_args(args, rig)
    st = None
    if args.sample_time is not None and _sets(args, "controller.sample_time"):
        raise _UsageError("--sample-time and --set controller.sample_time both give the controller's period: give "
                          "one")
    if args.sample_time is not None:
        from ..control import MIN_SAMPLE_TIME
        st = _scalar(args.sample_time, "s", "sample-time")
        if not (st == 0.0 or MIN_SAMPLE_TIME * (1 - 1e-9) <= st <= 1.0):      # (10 us in us rounds below 1e-5)
            raise _UsageError(f"--sample-time = {args.sample_time!r} must be 0 (continuous) or a time in "
                              f"[{MIN_SAMPLE_TIME:g}, 1] s")
        # the rig file the run writes holds the period it ran at (--rig it to run it again)
        args._rig_obj = rig.with_overrides({"controller.sample_time": {"value": st, "unit": "s"}},
                                           source="--sample-time")
    ctl = make_controller(args.controller, sample_time=st)
    period = ctl.sample_time(rig)
    # the record (at the controller's rate) and, with --out, its files: the series computed,
    # their table, and a copy for each writer (CSV, Parquet, .mat) at once - about three
    # times the run's own record; both refused before the run, in the CLI's own terms
    from ..budget import check_allocation, check_output
    from ..simulate import record_columns
    rows = ref.duration * (1.0 / period if period > 0 else 1000.0) + 1
    what = f"the record of a {ref.duration:.4g} s run every {period if period > 0 else 1e-3:g} s"
    hint = "shorten the run (--duration, or the reference) or lengthen the controller's --sample-time"
    if args.out:
        check_output(rows, len(SERIES_UNITS), what, hint + ", or raise the budget")
    check_allocation(rows, (3 if args.out else 1) * record_columns(rig),
                     what + (" and its files" if args.out else ""),
                     hint + (" (or leave --out out for the summary alone)" if args.out else ""))
    bar, update = _progress_bar("simulate")
    try:
        # a sampled controller is recorded at its own rate: a faster one's errors between
        # the 1 ms samples are seen, a slower one (2 ms) has no samples between its own
        res = simulate(rig, ref, ctl, integrator=args.integrator, formulation=args.formulation,
                       output_rate=1.0 / period if period > 0 else 1000.0, progress=update)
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
            f"({_speed(s['duration_s'] / max(res.stats['wall_s'], 1e-12))} real time, {args.integrator})\n"
            f"max |error|: horizontal {s['horizontal']['max_error_mm']:.2f} mm "
            f"({s['horizontal']['max_error_pct_stroke']:.2f} % of stroke), tilt "
            f"{s['tilt']['max_error_mm']:.2f} mm ({s['tilt']['max_error_pct_stroke']:.2f} %)\n"
            f"energy drawn from the supply: {s['energy_supply_J']:.1f} J"
            + (" (less than none: the load drove oil back into the supply)" if s["energy_supply_J"] < 0 else ""))
    for w in s.get("warnings", []):
        text += f"\nwarning: {w}"
    if files:
        text += "\nwrote " + ", ".join(str(f) for f in files)
    summary["files"] = [str(f) for f in files]
    _emit(args, summary, text)


def _cmd_linear(args):
    from ..linear import linearise, transfer_model
    from ..plots import figure_bode, save_figure
    rig = _rig(args)
    xp = rig.horizontal.cylinder.stroke / 2 if args.xp is None else _scalar(args.xp, "m", "xp")
    xm = rig.tilt.cylinder.stroke / 2 if args.xm is None else _scalar(args.xm, "m", "xm")
    tm = transfer_model(rig, args.actuator, xp, xm)
    lin = linearise(rig, xp, xm)
    try:
        mode = lin.mode(args.actuator)
    except DigtwinError:
        # its hydraulic poles are real: a heavy load's friction and leakage damp the mode
        # past critical (the transfer model's beta says by how much); an answer, not an error
        mode = {"w0": None, "damping": None}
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
            f"  w0 = {tm.w0:.1f} rad/s, beta = {tm.beta:.3f}, real pole {tm.pole:.2f} rad/s"
            + (" (faster than the pair here: the pair is no longer the oil column's mode)" if tm.pole > tm.w0 else "")
            + " "
            f"(dynamic mass {tm.M:.1f} kg, seal stiffness {tm.K:.3g} N/m)\n"
            + (f"  numerical linearisation of the nonlinear model: w0 = {mode['w0']:.1f} rad/s, "
               f"damping {mode['damping']:.3f}" if mode["w0"] is not None else
               f"  numerical linearisation of the nonlinear model: no oscillatory {args.actuator} mode (its poles "
               "are real: overdamped at this operating point)"))
    if mode["w0"] is not None and (abs(mode["w0"] / tm.w0 - 1) > 0.01 or abs(mode["damping"] / tm.beta - 1) > 0.05):
        from ..kinematics import start_pose
        s0 = start_pose(rig)
        text += (f"\n  the two differ here ({100 * (mode['w0'] / tm.w0 - 1):+.2g} % in w0, "
                 f"{100 * (mode['damping'] / tm.beta - 1):+.2g} % in damping): (2.26) takes this actuator alone with "
                 "its dynamic mass, the linearisation both actuators and the mass matrix's coupling (at the start "
                 f"pose, xp = {s0[0] / units.MM:.0f} mm, xm = {s0[1] / units.MM:.0f} mm, they decouple)")
    from ..statics import holding_check
    warn = holding_check(rig, xp, xm)
    if tm.c3 <= 0:
        warn.append(f"the flow gain there is not positive (c3 = {tm.c3:.4g} m/s): the valve cannot move the "
                    "piston against this load; the linear model describes no working actuator")
    data["warnings"] = warn
    for w in warn:
        text += f"\n  warning: {w}"
    if args.out:
        out = Path(args.out)
        files = save_figure(figure_bode([tm], lin, title=f"{args.actuator} actuator, xp = "
                                                           f"{xp / units.MM:.0f} mm, xm = {xm / units.MM:.0f} mm"),
                            out / f"bode_{args.actuator}")
        files.append(_write_summary(args, out / f"linear_{args.actuator}.json", data))
        data["files"] = [str(f) for f in files]
        text += "\nwrote " + ", ".join(data["files"])
    _emit(args, data, text)


def _speed(factor: float) -> str:
    """A real-time factor as "336x" (or "0.0003x" for a run slower than real time)."""
    return f"{factor:.0f}x" if factor >= 10 else f"{factor:.2g}x"


def _cmd_export_fmu(args):
    from ..fmu import export_fmu, start_warnings
    rig = _rig(args)
    path = export_fmu(rig, Path(args.out) / "rig.fmu", inputs=args.inputs)
    names = "i_h, i_t [A]" if args.inputs == "currents" else "xp_ref, xm_ref [m]"
    warn = start_warnings(rig)
    _emit(args, {"fmu": str(path), "inputs": args.inputs, "warnings": warn},
          f"FMI 2.0 co-simulation FMU of {rig.name}: inputs {names}; outputs xp, xm, vp, vm, p1_h, p2_h, p1_t, "
          f"p2_t, x_L, y_L (SI); every rig parameter a parameter\nwrote {path}"
          + "".join(f"\n  warning: {w}" for w in warn))
