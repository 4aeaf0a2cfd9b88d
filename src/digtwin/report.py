"""The self-contained HTML report of a dig run: every figure embedded, this run's
errors beside the seed's tables 6.1 / 6.2."""

from __future__ import annotations

import base64
import html
from pathlib import Path

__all__ = ["dig_report_html"]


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
             ("soil", html.escape(str(summary.get("soil") or "none")))]
    fact_rows = "".join(f"<tr><th>{html.escape(k)}</th><td>{v}</td></tr>" for k, v in facts)
    figs = "".join(_img(p, c) for p, c in figures)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>digtwin dig report</title>
<style>
body {{ font-family: sans-serif; max-width: 1000px; margin: 2em auto; color: #222; }}
table {{ border-collapse: collapse; margin: 1em 0; }}
td, th {{ border: 1px solid #bbb; padding: 4px 8px; text-align: left; }}
tr.this {{ background: #eef5ff; font-weight: bold; }}
figure {{ margin: 1.5em 0; }} img {{ max-width: 100%; }} figcaption {{ color: #555; font-size: 90%; }}
</style></head><body>
<h1>Autonomous dig cycle: task {html.escape(summary['task'])}</h1>
<p>Planned by the trajectory generator, executed by the closed-loop numeric model of the
Kerkhof (2007) rig. Errors are max |reference - piston| (and % of the stroke; the seed's
percentages are as printed in its tables 6.1 / 6.2).</p>
<h2>Tracking errors against the seed</h2>
<table><tr><th></th><th>max |e| horizontal</th><th>max |e| tilt</th><th>RMS horizontal</th><th>RMS tilt</th></tr>
{''.join(rows)}</table>
<h2>This run</h2><table>{fact_rows}</table>
<h2>Figures</h2>{figs}
</body></html>
"""
