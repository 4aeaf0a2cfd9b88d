"""The command line: identify: one experiment or all of them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import units
from ..errors import DigtwinError, ParameterError
from ..identify.frf import MAX_DELAY
from ._common import (_UsageError, _emit, _existing_toml, _file_line, _pair, _progress_bar, _provenance, _rig, _scalar, _staged, _write_summary)


def _ad_text(ad) -> str:
    """The Anderson-Darling result for a summary line (SciPy interpolates its p-value in
    tables from 1 % to 15 %, so it reads 'p >= 0.15' above them)."""
    if not ad:
        return ""
    p = "p >= 0.15" if ad["p_value"] >= 0.15 else f"p = {ad['p_value']:.3f}"
    return f"; Anderson-Darling {p} ({'normal' if ad['normal'] else 'not normal'})"


def _identify_record(args, rig, kind, act, source):
    """A record: the virtual experiment (source None) or a file's columns in SI."""
    from ..identify import COLUMNS
    from ..identify.workflow import OPTIONAL_COLUMNS, run_experiment
    from ..io import read_record
    if source is None:
        at = None if getattr(args, "at", None) is None else _pair(args.at, "at")
        if at is None:
            return run_experiment(rig, kind, act, snr_db=args.snr, seed=args.seed)
        from ..kinematics import check_strokes
        check_strokes(rig, *at, f"--at {args.at}")
        try:
            return run_experiment(rig, kind, act, snr_db=args.snr, seed=args.seed, pose=at)
        except ParameterError as exc:
            raise ParameterError(f"--at {args.at}: {exc}") from None
    need = [c for c in COLUMNS[kind] if c not in OPTIONAL_COLUMNS[kind]]
    unused = []
    data = read_record(source, COLUMNS[kind], required=need, what=f"{kind} record", unused=unused)
    if unused:
        args._notes = getattr(args, "_notes", []) + [
            f"column(s) {', '.join(unused)} of {source} not used (a {kind} record uses {', '.join(COLUMNS[kind])})"]
    return data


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
        if delay != "estimate" and not 0 <= delay <= MAX_DELAY:
            raise _UsageError(f"--delay = {args.delay!r} must be a time in [0, {MAX_DELAY:g}] s (a loop's delay is "
                              "some ms) or 'estimate'")
    hold = None
    if args.hold is not None:
        hold = _scalar(args.hold, "s", "hold")
        if not hold > 0:
            raise _UsageError(f"--hold = {args.hold!r} must be a time > 0 s")
    # with --simulate, --at is where the virtual experiment runs: the estimate takes the
    # pose the record was held at (off the reference by the error that holds the load)
    at = None if args.at is None or args.simulate else _pair(args.at, "at")
    return {"delay": delay, "fit_valve": bool(args.fit_valve), "hold": hold, "at": at}


def _estimate_text(r, rig) -> str:
    """The summary lines of one experiment's result."""
    res, act = r.result, r.actuator
    if r.kind == "frf":
        fit, caveat = res["fit"], r.estimates[0].caveat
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
            text += (f"\n  the model's own (its linearisation at this pose through the same fit): w0 = "
                     f"{r.model['w0_rad_s']:.2f} rad/s, beta = {r.model['beta']:.4f}, "
                     f"E = {r.model['bulk_modulus_Pa'] / 1e9:.4f} GPa")
            outside = [f"{name} {100 * (own / est - 1):+.2g} %" for name, own, est, ci in
                       (("w0", r.model["w0_rad_s"], fit.w0_, fit.w0_ci_), ("beta", r.model["beta"], fit.beta_,
                                                                         fit.beta_ci_),
                        ("E", r.model["bulk_modulus_Pa"], res["bulk_modulus_Pa"], res["bulk_modulus_ci_Pa"]))
                       if not ci[0] <= own <= ci[1]]
            if outside and caveat:
                text += f"\n  note: the model's own lies outside the 95 % interval ({', '.join(outside)})"
            elif outside:
                text += (f"\n  note: the model's own lies outside the 95 % interval ({', '.join(outside)}): the "
                         "interval is the record's noise only, not the error of a one-mode fit to the nonlinear "
                         "model's record (see the warnings)")
        if caveat:
            from ..kinematics import start_pose
            there = ",".join(f"{float(v) * 1e3:.0f}mm" for v in start_pose(rig))
            coupled = res["max_coupling"] > 0.05          # the caveat then advises the start pose
            text += f"\n  note: bulk modulus: {caveat}" + (f" (run it there: --at {there})" if r.model and coupled
                                                          else "")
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
        from ..rig import field_specs
        specs = field_specs()
        text += "\n  the model's own: " + ", ".join(
            f"{e.parameter.split('.')[-1]} {units.from_si(e.model, specs[e.parameter].edge):.6g} "
            f"{specs[e.parameter].edge}" for e in r.estimates)
    if r.kind != "frf":                   # (the FRF's caveat is said above, with its advice)
        for e in r.estimates:
            if e.caveat:
                text += f"\n  note: {e.parameter}: {e.caveat}"
    for w in r.warnings:
        text += f"\n  warning: {w}"
    return text


def _identify_figures(rig, r, out: Path) -> list:
    from .. import identify as idf
    from ..plots import figure_breakaway, figure_frf, figure_friction, save_figure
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
    from ..identify import COLUMNS
    from ..io import write_csv
    cols = [c for c in COLUMNS[kind] if c in data]
    return write_csv(out / f"{kind}_{act}.csv", cols, np.column_stack([data[c] for c in cols]),
                     COLUMNS[kind])


#: the formats of a record in an `identify all --from` folder
RECORD_SUFFIXES = (".csv", ".mat", ".parquet")


def _record_in(folder: Path, stem: str) -> Path:
    """The record `stem` in the folder, in whichever format it is (the .csv path when
    there is none); two of one record in different formats are refused."""
    found = [folder / f"{stem}{x}" for x in RECORD_SUFFIXES if (folder / f"{stem}{x}").exists()]
    if len(found) > 1:
        raise _UsageError(f"--from {str(folder)!r} holds the record {stem} twice ({', '.join(p.name for p in found)}): "
                          "keep one")
    return found[0] if found else folder / f"{stem}.csv"


def _dotted(tree: dict, prefix: str = "") -> list:
    """The dotted names of a rig file's values (a leaf, or a {value, unit} table)."""
    out = []
    for k, v in tree.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict) and "value" not in v:
            out += _dotted(v, name + ".")
        else:
            out.append(name)
    return out


def _kept_note(kept: list) -> str:
    """What a merged file keeps from before that this run did not estimate."""
    if not kept:
        return ""
    shown = ", ".join(kept[:6]) + (f" and {len(kept) - 6} more" if len(kept) > 6 else "")
    return (f"\n    merged into the file, which keeps {len(kept)} earlier value(s) this run did not estimate: {shown} "
            "(give a new file for this run's alone)")


def _write_identified(args, overrides, spreads):
    """--write-rig and --write-spread: merge the estimates into the files; (files, text)."""
    from ..errors import DigtwinError
    from ..io import write_toml
    from ..rig import merge_overrides
    files, text = [], ""
    if args.write_rig:
        path = Path(args.write_rig)
        old = _existing_toml(path, "rig file")
        kept = sorted(k for k in _dotted(old) if k not in overrides)
        try:
            tree = merge_overrides(old, overrides, where=str(path))
        except DigtwinError as exc:
            raise _UsageError(f"--write-rig {path}: the rig file it merges the estimates into does not load: "
                              f"{' '.join(str(exc).split())} (fix the file, or give a new one)") from None
        files.append(write_toml(_staged(args, path, "--write-rig"), tree))
        text += f"\n  wrote the estimates to {path} (use: digtwin dig --rig {path})" + _kept_note(kept)
    if args.write_spread:
        from ..tasks.robustness import parse_spreads
        path = Path(args.write_spread)
        tree = _existing_toml(path, "uncertainty file")
        kept = sorted(k for k in tree.get("spread", {}) if k not in spreads)
        tree.setdefault("spread", {}).update(spreads)
        try:
            parse_spreads(tree)                 # it must load: checked before it is written
        except DigtwinError as exc:
            raise _UsageError(f"--write-spread {path}: the uncertainty file it merges the intervals into does not "
                              f"load: {' '.join(str(exc).split())} (fix the file, or give a new one)") from None
        files.append(write_toml(_staged(args, path, "--write-spread"), tree))
        text += (f"\n  wrote the estimates' uncertainty to {path} (use: digtwin robustness --spread {path})"
                 + _kept_note(kept))
    return files, text


def _check_identify_args(args):
    if bool(args.simulate) == bool(args.from_csv):
        raise _UsageError("give either --simulate or --from-csv FILE")
    for o, v in (("--write-rig", args.write_rig), ("--write-spread", args.write_spread)):
        if v is not None and not v.strip():
            raise _UsageError(f"{o} = {v!r}: give a file name")
    if args.write_rig and args.write_spread and Path(args.write_rig).resolve() == Path(args.write_spread).resolve():
        raise _UsageError(f"--write-rig and --write-spread name the same file {args.write_rig!r}: a rig file and an "
                          "uncertainty file are two files")
    from ..outputset import OutputSet
    if OutputSet.current is not None:           # the set's own places refused before any work
        for o, v in (("--write-rig", args.write_rig), ("--write-spread", args.write_spread)):
            if v is not None:
                OutputSet.current.check_external(v, o)
    if args.seed is not None and not args.simulate:
        raise _UsageError(f"--seed {args.seed} seeds the simulated sensor noise: it goes with --simulate (a measured "
                          "record has its own noise)")
    if args.simulate and args.seed is None:
        args.seed = 0                       # the default, recorded in run.json
    if args.snr is not None:
        if not args.simulate:
            raise _UsageError("--snr sets the simulated sensor noise: it goes with --simulate")
        if not (np.isfinite(args.snr) and 0 < args.snr <= 200):
            raise _UsageError(f"--snr = {args.snr!r} dB must be in (0, 200] dB (the signal-to-noise ratio of the "
                              "simulated sensors; leave it out for the experiment's default)")


def _dropped_note(names: list, why: str) -> str:
    """Leave `names` of the folder's old set out of the new one (identify keeps the files
    it does not rewrite, but not these, which describe ones it did) and say so."""
    from ..outputset import OutputSet
    oset = OutputSet.current
    gone = oset.drop(names) if oset is not None else []
    return f"\n  removed {', '.join(gone)} ({why})" if gone else ""


def _check_same_rig(args, rig) -> None:
    """Refuse to add results to a folder of identify results made with another rig: the
    folder keeps the files a run does not rewrite, but its rig.toml is the new run's, and
    the kept ones would be results of a rig the folder no longer names. A run of every
    experiment on both actuators replaces them all."""
    from ..outputset import OutputSet
    from ..rig import load_rig
    oset = OutputSet.current
    target = getattr(oset, "target", None)
    if target is None or not (target / "rig.toml").is_file() or (args.experiment == "all" and args.actuator is None):
        return
    kept = [p.name for p in target.iterdir() if p.suffix in (".csv", ".json") and p.name not in ("run.json",
                                                                                                  "manifest.json")]
    if not kept:
        return
    try:
        old = load_rig(target / "rig.toml")
    except (DigtwinError, OSError):
        return                                  # not a rig file of ours: nothing to compare with
    k = rig.first_difference(old, rtol=1e-12)   # (the file holds edge units: a rounding apart is the same)
    if k is not None:
        from ._common import _difference
        raise _UsageError(f"--out {target} holds identify results made with another rig ({_difference(rig, old, k)}"
                              f"): the kept results would not match the folder's new "
                              f"rig.toml; give another folder, or --rig {target / 'rig.toml'}")


def _cmd_identify(args):
    from ..identify.workflow import check_simulated_hold, identify_record
    rig = _rig(args)
    _check_identify_args(args)
    _check_same_rig(args, rig)
    out = Path(args.out) if args.out else None
    if args.experiment == "all":
        return _identify_all(args, rig, out)
    kind, act = args.experiment, args.actuator
    if act is None:
        raise _UsageError(f"identify {kind} needs --actuator horizontal|tilt")
    opts = _frf_options(args, kind)
    if args.simulate:                 # before the virtual experiment's 10 s
        check_simulated_hold(rig, opts.get("hold"), "--hold", "--simulate (a virtual record)",
                             '--set "controller.sample_time={ms} ms"', shown=args.hold)
    data = _identify_record(args, rig, kind, act, None if args.simulate else args.from_csv)
    try:
        r = identify_record(rig, kind, act, data, simulated=bool(args.simulate), **opts)
    except ParameterError as exc:
        if args.simulate and args.snr is not None:   # the rig is the record's own: the noise is what is odd
            raise ParameterError(f"{exc} (the virtual record was made at --snr {args.snr:g} dB: at that noise "
                                 "the estimate fails; raise --snr)") from None
        if args.simulate:
            raise
        raise ParameterError(f"--from-csv {args.from_csv}: {exc}{_file_line(exc, args.from_csv)}") from None
    text = _estimate_text(r, rig)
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
        # an earlier `identify all` there combined the record and figures this run replaced
        text += _dropped_note(["identify_all.json", "report.html"], "an earlier identify all's, which combined "
                              f"the {kind} {act} record this run replaced")
    if files:
        text += "\nwrote " + ", ".join(str(f) for f in files)
    summary["files"] = [str(f) for f in files]
    _emit(args, summary, text)


def _identify_all(args, rig, out):
    """Every experiment on the actuators (chapter 4 in one go), see
    :func:`digtwin.identify.workflow.identify_all`."""
    from ..identify.workflow import KINDS, identify_all
    for o, v in (("--delay", args.delay), ("--fit-valve", args.fit_valve), ("--hold", args.hold), ("--at", args.at)):
        if v not in (None, False):
            raise _UsageError(f"{o} applies to one FRF record: use 'identify frf'")
    acts = [args.actuator] if args.actuator else ["horizontal", "tilt"]
    folder = None if args.simulate else Path(args.from_csv)
    if folder is not None and not folder.is_dir():
        from .._files import refuse_relative_without_working_folder
        refuse_relative_without_working_folder(folder, f"identify all --from {str(folder)!r}")
        raise _UsageError(f"identify all --from {str(folder)!r}: give the folder holding "
                          "{frf,friction,breakaway,flow}_{horizontal,tilt}.csv (as --out writes them; "
                          ".mat and .parquet records too)")
    records, files, lines = {}, [], []
    bar, update = _progress_bar("identify all")
    try:
        todo = [(act, kind) for act in acts for kind in KINDS]
        for n, (act, kind) in enumerate(todo):
            src = None if folder is None else _record_in(folder, f"{kind}_{act}")
            if src is not None and not src.exists():
                lines.append(f"{act} {kind}: no record {src.name}, skipped")
                continue
            records[(kind, act)] = _identify_record(args, rig, kind, act, src)
            update(0.8 * (n + 1) / len(todo))
        if not records:
            raise _UsageError(f"identify all --from {str(folder)!r}: it holds no records (give the folder that holds "
                              "{frf,friction,breakaway,flow}_{horizontal,tilt}.csv, as --out writes them; .mat and "
                              ".parquet records too)")
        try:
            res = identify_all(rig, records, simulated=bool(args.simulate))
        except ParameterError as exc:
            if folder is None or not hasattr(exc, "record"):
                raise
            kind, act = exc.record
            src = _record_in(folder, f'{kind}_{act}')
            raise ParameterError(f"--from {src}: {exc}{_file_line(exc, src)}") from None
        update(1.0)
    finally:
        bar.close()
    for key, r in res.results.items():
        lines.append(_estimate_text(r, rig))
        if out is not None:
            if args.simulate:
                files.append(_write_record(out, r.kind, r.actuator, r.record))
            files += _identify_figures(rig, r, out)
    more, note = _write_identified(args, res.to_overrides(), res.spread_entries())
    files += more
    summary = res.summary()
    if out is not None:
        files.append(_write_summary(args, out / "identify_all.json", summary))
        # an earlier single experiment's summary there describes a record this run replaced
        note += _dropped_note([f"identify_{r.kind}_{r.actuator}.json" for r in res.results.values()],
                              "earlier single experiments' summaries, of records this run replaced")
    head = "identified (95 % intervals)" + (", against the model's own values:" if args.simulate else ":")
    rows = [head]
    from ..rig import field_specs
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
    rows += [f"  warning: {w}" for w in res.notes]
    if out is not None:
        from ..io import write_text
        from ..report import identify_report_html
        figs = [(Path(f), Path(f).stem.replace("_", ", ")) for f in files if str(f).endswith(".png")]
        files.append(write_text(out / "report.html", identify_report_html(shown, figs, lines + [
            f"warning: {w}" for w in res.notes], _provenance(args))))
    text = "\n".join(lines + rows) + note
    if files:
        text += "\nwrote " + ", ".join(str(f) for f in files)
    summary["files"] = [str(f) for f in files]
    _emit(args, summary, text)
