"""Self-contained HTML reports, every figure embedded: a dig run (this run's errors
beside the seed's tables 6.1 / 6.2) and an identification (the estimates with their
intervals)."""

from __future__ import annotations

import base64
import html
from pathlib import Path

__all__ = ["dig_report_html", "identify_report_html", "sweep_report_html", "provenance_html"]

_STYLE = """body { font-family: sans-serif; max-width: 1000px; margin: 2em auto; color: #222; }
table { border-collapse: collapse; margin: 1em 0; }
td, th { border: 1px solid #bbb; padding: 4px 8px; text-align: left; }
tr.this { background: #eef5ff; font-weight: bold; }
figure { margin: 1.5em 0; } img { max-width: 100%; } figcaption { color: #555; font-size: 90%; }"""


def _page(title: str, body: str) -> str:
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"\n<style>\n{_STYLE}\n</style></head><body>\n{body}\n</body></html>\n")


def _img(path: Path, caption: str) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return (f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def dig_report_html(summary: dict, figures: list[tuple[Path, str]]) -> str:
    """HTML text of the report; `figures` are (PNG path, caption) pairs."""
    tr = summary["tracking"]
    rows = []
    for name, vals in summary["seed_tables_6_1_6_2"].items():
        rows.append(f"<tr><td>seed: {html.escape(name)} (P control)</td>"
                    f"<td>{vals['horizontal'][0]:.0f} mm ({vals['horizontal'][1]:.0f} %)</td>"
                    f"<td>{vals['tilt'][0]:.0f} mm ({vals['tilt'][1]:.0f} %)</td><td></td><td></td></tr>")
    rows.append(f"<tr class='this'><td>this run: {html.escape(summary['planner'])} planner, "
                f"{html.escape(summary['controller']['name'])} controller, {html.escape(summary['formulation'])} model</td>"
                f"<td>{tr['horizontal']['max_error_mm']:.2f} mm ({tr['horizontal']['max_error_pct_stroke']:.2f} %)</td>"
                f"<td>{tr['tilt']['max_error_mm']:.2f} mm ({tr['tilt']['max_error_pct_stroke']:.2f} %)</td>"
                f"<td>{tr['horizontal']['rms_error_mm']:.2f} mm</td><td>{tr['tilt']['rms_error_mm']:.2f} mm</td></tr>")
    a = summary["active_constraint"]
    facts = [("cycle time", f"{summary['cycle_time_s']:.2f} s (sections "
                            + ", ".join(f"{d:.2f}" for d in summary["section_durations_s"]) + " s)"),
             ("active constraint", f"{a['piston']} {a['limit']} at t = {a['t']:.2f} s"),
             ("max end-effector error", f"{summary['max_end_effector_tracking_error_mm']:.2f} mm at the same time, "
                                        f"{summary['max_end_effector_path_deviation_mm']:.2f} mm from the path"),
             ("peak pressures", ", ".join(f"{k} {v:.1f} bar" for k, v in summary["peak_pressure_bar"].items())),
             ("energy drawn from the supply", f"{summary['energy_supply_J']:.0f} J"),
             ("bucket fill", f"{summary['bucket_fill_kg']:.2f} kg"),
             ("soil", html.escape(str(summary.get("soil") or "none"))),
             ("valve fully open", ", ".join(f"{k} {100 * v:.0f} %" for k, v in
                                            summary.get("valve_saturated_fraction", {}).items()) or "-"),
             ("cavitation", ", ".join(f"{k} {v:.3g} s" for k, v in summary.get("cavitation_s", {}).items()
                                      if v > 0) or "none")]
    blends = summary.get("blends") or []
    if blends:
        rounded = [b for b in blends if b["rounded"]]
        far = max(rounded, key=lambda b: b["deviation_m"] / b["tolerance_m"]) if rounded else None
        facts.append(("corner blends", f"{len(rounded)} of {len(blends)} rounded"
                      + (f", the nearest its bound setpoint {far['setpoint']}, passed {far['deviation_m'] * 1e3:.3g} "
                         f"mm from it (blend {far['tolerance_m'] * 1e3:.3g} mm)" if far else "")
                      + (f"; stopped at setpoint(s) {', '.join(str(s) for s in summary.get('stops_at_corners', []))}"
                         if summary.get("stops_at_corners") else "")))
    for n in summary.get("plan_notes") or []:
        facts.append(("plan note", html.escape(n)))
    fact_rows = "".join(f"<tr><th>{html.escape(k)}</th><td>{v}</td></tr>" for k, v in facts)
    figs = "".join(_img(p, c) for p, c in figures)
    warn = _warnings_html(summary)
    body = f"""<h1>Autonomous dig cycle: task {html.escape(summary['task'])}</h1>
<p>Planned by the trajectory generator, executed by the closed-loop numeric model of the
Kerkhof (2007) rig. Errors are max |reference - piston| (and % of the stroke; the seed's
percentages are as printed in its tables 6.1 / 6.2).</p>
<h2>Tracking errors against the seed</h2>
<table><tr><th></th><th>max |e| horizontal</th><th>max |e| tilt</th><th>RMS horizontal</th><th>RMS tilt</th></tr>
{''.join(rows)}</table>
<p>What the calibrated twin predicts with the seed's planner and P control: 34.2 mm / 5.8 mm
(the seed's numeric model, table 6.2: 36 / 10 mm; the rig, table 6.1: 18 / 14 mm). The rig's
horizontal 18 mm needs twice the model's loop gain, which the seed's analog-board calibration of
the horizontal transducer (0-10 V to &plusmn;10 V) would give: with
<code>--set horizontal.sensor.position_gain=25</code> the twin predicts 17.3 mm. The tilt's 14 mm
depends on the tilt speeds of a dig task the seed lost (App. G); see docs/model.md, "The
P-controlled dig task against both of the seed's tables".</p>
{warn}<h2>This run</h2><table>{fact_rows}</table>
<h2>Figures</h2>{figs}{provenance_html(summary.get("provenance"))}"""
    return _page("digtwin dig report", body)


def provenance_html(prov: dict | None) -> str:
    """The run's provenance as a table: command, rig (file, overrides), task, versions."""
    if not prov:
        return ""
    rig, task = prov.get("rig") or {}, prov.get("task") or {}
    rows = [("command", f"<code>{html.escape(prov.get('command', ''))}</code>"),
            ("run id", html.escape(str(prov.get("run_id")))),
            ("rig", html.escape(f"{rig.get('name', '-')}" + (f" from {rig['file']}" if rig.get("file") else "")
                                + (f", overrides {', '.join(rig['overrides'])}" if rig.get("overrides") else "")
                                + " (resolved: rig.toml)" if rig else "-")),
            ("task", html.escape(f"{task.get('name')} from {task.get('file')} (resolved: task.toml)" if task else "-")),
            ("digtwin", html.escape(f"{prov.get('version')} (git {prov.get('git') or 'not a checkout'})")),
            ("libraries", html.escape(f"Python {prov.get('python')}, NumPy {prov.get('numpy')}, SciPy "
                                      f"{prov.get('scipy')}, numba {prov.get('numba')}; {prov.get('platform')}"))]
    cells = "".join(f"<tr><th>{k}</th><td>{v}</td></tr>" for k, v in rows)
    return (f"<h2>Provenance</h2><table>{cells}</table><p>Run it again: <code>digtwin ... --rig rig.toml "
            "--task task.toml</code> from this folder's files; run.json has the times.</p>")


def _warnings_html(summary: dict) -> str:
    """What the machine could not do in this run (cavitation, a load the supply cannot
    hold, saturated valves), or nothing."""
    ws = summary.get("warnings") or []
    if not ws:
        return ""
    items = "".join(f"<li>{html.escape(w)}</li>" for w in ws)
    return f'<h2>Warnings</h2><ul style="color:#a00">{items}</ul>\n'



def identify_report_html(rows: list[dict], figures: list[tuple[Path, str]], notes: list[str],
                         provenance: dict | None = None) -> str:
    """HTML text of an identification report. `rows`: parameter, shown estimate and
    interval (edge units), model value and error (simulated records) as strings;
    `notes`: the estimators' summary lines."""
    model = any(r.get("model") for r in rows)
    head = "<tr><th>parameter</th><th>estimate</th><th>95 % interval</th>" + (
        "<th>model</th><th>error</th>" if model else "") + "</tr>"
    body_rows = "".join(
        f"<tr><td>{html.escape(r['parameter'])}</td><td>{html.escape(r['estimate'])}</td>"
        f"<td>{html.escape(r['interval'])}</td>"
        + (f"<td>{html.escape(r.get('model', ''))}</td><td>{html.escape(r.get('error', ''))}</td>" if model else "")
        + "</tr>" for r in rows)
    lines = "".join(f"<li>{html.escape(n)}</li>" for n in notes)
    figs = "".join(_img(p, c) for p, c in figures)
    body = f"""<h1>Identification of the rig (seed chapter 4)</h1>
<p>Closed-loop FRF and fit of (2.26) with the bulk modulus (4.6); friction from constant-speed
runs (4.13) and slow-ramp breakaway tests (4.8); flow gains from the maximum velocity (4.2).
The bulk modulus is the mean of the FRF estimates, the Coulomb friction the breakaway one, as in
the seed.</p>
<table>{head}{body_rows}</table>
<h2>Per experiment</h2><ul>{lines}</ul>
<h2>Figures</h2>{figs}{provenance_html(provenance)}"""
    return _page("digtwin identification report", body)


def sweep_report_html(summary: dict, rows: list[dict], params: list[str], figures) -> str:
    """HTML of a sweep: what was swept, how many points ran, the ten most accurate
    points and the figure."""
    ok = sorted((r for r in rows if r.get("status") == "ok"),
                key=lambda r: max(r["max_error_p_m"], r["max_error_m_m"]))[:10]
    head = "".join(f"<th>{html.escape(p)}</th>" for p in params)
    body = "".join("<tr>" + "".join(f"<td>{r[p]:.5g}</td>" for p in params)
                   + f"<td>{r['cycle_time_s']:.3f}</td><td>{r['max_error_p_m'] * 1e3:.4f}</td>"
                     f"<td>{r['max_error_m_m'] * 1e3:.4f}</td><td>{r['energy_J']:.0f}</td>"
                     f"<td>{html.escape(r.get('warning') or '')}</td></tr>" for r in ok)
    failed = [r for r in rows if r.get("status") != "ok"]
    fail = "".join(f"<li>point {r['point']}: {html.escape(r.get('reason', ''))}</li>" for r in failed[:20])
    figs = "".join(_img(p, c) for p, c in figures)
    page = f"""<h1>Design sweep: {html.escape(', '.join(params))}</h1>
<p>{summary['rows']} points ({summary['computed']} computed in this run, {summary['skipped']} taken from the
earlier run in this folder), {summary['failed']} failed; {html.escape(summary['planner'])} planner,
{html.escape(summary['controller'])} controller designed on each point's own rig. SI units.</p>
<h2>The most accurate points</h2>
<table><tr>{head}<th>cycle [s]</th><th>max |e| horizontal [mm]</th><th>max |e| tilt [mm]</th>
<th>energy [J]</th><th>warning</th></tr>{body}</table>
{'<h2>Failed points</h2><ul>' + fail + '</ul>' if failed else ''}
<h2>Figures</h2>{figs}{provenance_html(summary.get("provenance"))}"""
    return _page("digtwin sweep report", page)
