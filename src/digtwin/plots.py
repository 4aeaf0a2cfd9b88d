"""Figures. matplotlib is imported lazily, inside each function, with the Agg
backend unless one is already chosen; the numerical core never imports this."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .units import MM

__all__ = ["figure_workspace", "save_figure"]


#: set by :func:`keep_backend` (the GUI): figures then use the interactive backend chosen
_KEEP_BACKEND = False


def keep_backend() -> None:
    """Stop :func:`_plt` from switching to Agg: switching backends closes every open
    window, the GUI's too."""
    global _KEEP_BACKEND
    _KEEP_BACKEND = True


def import_matplotlib():
    """``import matplotlib``, with the environment's backend choice checked: matplotlib
    reads MPLBACKEND when it is imported and a value it does not know fails the import
    with its own words, which name no variable."""
    import os
    try:
        import matplotlib
    except ValueError as exc:
        if "backend" not in str(exc) or "MPLBACKEND" not in os.environ:
            raise
        from .errors import ParameterError
        known = str(exc).split("supported values are", 1)[-1].strip(" []").replace("'", "")
        raise ParameterError(f"environment variable MPLBACKEND = {os.environ['MPLBACKEND']!r} is not a matplotlib "
                             f"backend (allowed: {known}): unset it or give one of those") from None
    return matplotlib


def _plt():
    matplotlib = import_matplotlib()
    if (not _KEEP_BACKEND and matplotlib.get_backend().lower() not in ("agg", "svg", "pdf")
            and not matplotlib.is_interactive()):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    plt.rcParams.update({"figure.dpi": 110, "savefig.dpi": 200, "font.size": 9,
                         "axes.grid": True, "grid.alpha": 0.3})
    return plt


def save_figure(fig, stem: str | Path, formats=("png", "svg")) -> list[Path]:
    """Save `fig` as ``stem.png`` and ``stem.svg`` (atomically) and close it. The files
    are the same bytes for the same figure (reproducible runs): no date in their metadata,
    and the SVG's element ids salted with a fixed string, not a random one."""
    import matplotlib
    from .io import atomic_write
    stem = Path(stem)
    out = []
    undated = {"svg": {"Date": None}, "pdf": {"CreationDate": None}}
    for fmt in formats:
        path = stem.with_suffix("." + fmt)
        with matplotlib.rc_context({"svg.hashsalt": "digtwin"}):
            atomic_write(path, lambda tmp, fmt=fmt: fig.savefig(tmp, format=fmt, bbox_inches="tight",
                                                                metadata=undated.get(fmt)))
        out.append(path)
    _plt().close(fig)
    return out


def draw_rig(ax, pose, rig, *, color="k", label_points=True):
    """Draw the mechanism at a :class:`~digtwin.kinematics.Pose` (scalar) in metres."""
    A, B, C, L = (np.asarray(p, float) for p in (pose.A, pose.B, pose.C, pose.L))
    # guide line, and the horizontal actuator: barrel fixed to the frame, rod to B
    x_rod_end = -rig.geometry.x1_max  # B with the piston retracted
    stroke = rig.horizontal.cylinder.stroke
    ax.plot([x_rod_end - stroke - 0.1, 0.35], [0, 0], color="0.6", lw=1, ls="--", zorder=1)
    ax.plot([x_rod_end - stroke - 0.1, x_rod_end - 0.05], [0, 0], color="tab:blue", lw=7,
            solid_capstyle="butt", zorder=2, label="horizontal actuator")
    ax.plot([x_rod_end - 0.05, B[0]], [0, 0], color="tab:blue", lw=2.5, zorder=2)
    # truss beam: B - C - L triangle and the centre line
    ax.fill([B[0], C[0], L[0]], [B[1], C[1], L[1]], color="0.85", zorder=2)
    ax.plot([B[0], L[0]], [B[1], L[1]], color=color, lw=2, zorder=3, label="truss beam")
    ax.plot([B[0], C[0], L[0]], [B[1], C[1], L[1]], color=color, lw=0.8, zorder=3)
    # tilt actuator A - C
    ax.plot([A[0], C[0]], [A[1], C[1]], color="tab:orange", lw=4, zorder=4, label="tilt actuator")
    ax.plot(*A, marker="^", ms=10, color="k", zorder=5)
    for name, P in (("A", A), ("B", B), ("C", C), ("L", L)):
        ax.plot(*P, "o", ms=5, color="k", mfc="w", zorder=6)
        if label_points:
            ax.annotate(name, P, xytext=(5, 5), textcoords="offset points", fontweight="bold")


def figure_workspace(rig, ws, pose, *, setpoints=None, title=None):
    """The rig drawn at `pose` over its workspace `ws` (figure 3.6 of the seed)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.0, 4.6))
    b = ws.boundary
    ax.fill(b[:, 0], b[:, 1], color="tab:green", alpha=0.15, zorder=0,
            label=f"workspace ({ws.area:.3f} m$^2$)")
    styles = {"I": "xp max", "II": "xm max", "III": "xp min", "IV": "xm min"}
    centre = b.mean(axis=0)
    for name, seg in ws.segments.items():
        ax.plot(seg[:, 0], seg[:, 1], lw=1.2, color="tab:green")
        mid = seg[len(seg) // 2]
        away = (mid - centre) / np.linalg.norm(mid - centre)
        ax.annotate(f"{name}: {styles[name]}", mid, fontsize=7, color="darkgreen",
                    xytext=tuple(18 * away), textcoords="offset points",
                    ha="left" if away[0] > 0.3 else ("right" if away[0] < -0.3 else "center"),
                    va="center")
    draw_rig(ax, pose, rig)
    if setpoints is not None:
        sp = np.asarray(setpoints, float)
        ax.plot(sp[:, 0], sp[:, 1], "s", color="tab:red", ms=5, label="setpoints", zorder=7)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title or f"{rig.name}\npose xp = {float(pose.xp) / MM:.1f} mm, "
                 f"xm = {float(pose.xm) / MM:.1f} mm")
    ax.legend(loc="lower left", fontsize=7, framealpha=0.9)
    return fig


def figure_simulation(result):
    """Piston positions against their references and the tracking errors (as the
    seed's figures 6.2/6.4), chamber pressures and actuator forces."""
    from .units import BAR
    plt = _plt()
    s = result.series
    t = s["t"]
    fig, axes = plt.subplots(3, 2, figsize=(9.0, 7.5), sharex=True)
    for k, (name, x, xr, e) in enumerate((("horizontal", "xp", "xp_ref", "error_p"),
                                          ("tilt", "xm", "xm_ref", "error_m"))):
        ax = axes[0, k]
        ax.plot(t, s[xr] / MM, color="0.5", lw=1.5, ls="--", label="reference")
        ax.plot(t, s[x] / MM, color="tab:blue", lw=1.0, label="simulated")
        ax.set_ylabel(f"{x} [mm]")
        ax.set_title(f"{name} actuator")
        ax.legend(fontsize=7)
        ax = axes[1, k]
        ax.plot(t, s[e] / MM, color="tab:red", lw=1.0)
        ax.set_ylabel(f"error {x} [mm]")
        ax = axes[2, k]
        suffix = "h" if k == 0 else "t"
        if result.settings.get("formulation") == "thesis":
            ax.plot(t, s[f"pl_{suffix}"] / BAR, lw=1.0, label="load pressure Pl")
        else:
            ax.plot(t, s[f"p1_{suffix}"] / BAR, lw=1.0, label="p1")
            ax.plot(t, s[f"p2_{suffix}"] / BAR, lw=1.0, label="p2")
        ax.set_ylabel("pressure [bar]")
        ax.set_xlabel("t [s]")
        ax2 = ax.twinx()
        ax2.plot(t, s[f"force_hyd_{suffix}"], color="k", lw=0.6, alpha=0.5, label="hydraulic force")
        ax2.set_ylabel("force [N]")
        ax2.grid(False)
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"closed loop: {result.settings.get('controller', {}).get('name', '')} controller, "
                 f"{result.settings.get('formulation')} model", fontsize=10)
    fig.tight_layout()
    return fig


def figure_bode(models, linearisation=None, w=None, title=""):
    """Bode magnitude and phase of the transfer functions (2.26) (TransferModel list)
    and, if given, of the numerical linearisation's matching diagonal entries."""
    plt = _plt()
    w = np.logspace(0, 3.5, 400) if w is None else w
    fig, (am, ap) = plt.subplots(2, 1, figsize=(6.5, 5.5), sharex=True)
    for m in models:
        H = m.frequency_response(w)
        am.semilogx(w, 20 * np.log10(np.abs(H)), lw=1.5, label=f"(2.26) {m.actuator}: w0 = {m.w0:.0f} rad/s, "
                                                             f"beta = {m.beta:.3f}")
        ap.semilogx(w, np.degrees(np.unwrap(np.angle(H))), lw=1.5)
        if linearisation is not None:
            k = 0 if m.actuator == "horizontal" else 1
            Hl = linearisation.frequency_response(w)[:, k, k]
            am.semilogx(w, 20 * np.log10(np.abs(Hl)), "--", lw=1.0, color="k", label=f"linearised model, {m.actuator}")
            ap.semilogx(w, np.degrees(np.unwrap(np.angle(Hl))), "--", lw=1.0, color="k")
    am.set_ylabel("|x / xv| [dB re 1 m per unit spool]")
    ap.set_ylabel("phase [deg]")
    ap.set_xlabel("angular frequency [rad/s]")
    am.legend(fontsize=7)
    am.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def draw_workspace_and_setpoints(ax, ws, setpoints, *, ms=6):
    """The workspace `ws` shaded and the setpoints numbered (static squares, dynamic
    circles; "(i) L" where a straight-line segment arrives) into `ax`."""
    b = ws.boundary
    ax.fill(b[:, 0], b[:, 1], color="tab:green", alpha=0.12, label="workspace")
    ax.plot(b[:, 0], b[:, 1], color="tab:green", lw=0.8)
    labels = {}
    for i, sp in enumerate(setpoints):
        ax.plot(sp.x, sp.y, "s" if sp.static else "o", color="tab:red" if sp.static else "tab:orange",
                ms=ms, zorder=5)
        key = (round(sp.x, 6), round(sp.y, 6))
        labels.setdefault(key, []).append(f"({i}){' L' if sp.path == 'line' else ''}")
    for (x, y), names in labels.items():         # coincident setpoints share one label
        ax.annotate("=".join(names), (x, y), xytext=(4, 4), textcoords="offset points", fontsize=8)
    ax.plot([], [], "s", color="tab:red", label="static setpoint")
    ax.plot([], [], "o", color="tab:orange", label="dynamic setpoint")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def figure_plan_path(rig, traj, ws=None):
    """The planned end-effector path over the workspace with the setpoints (seed 5.4)."""
    from .workspace import workspace
    plt = _plt()
    ws = workspace(rig) if ws is None else ws
    s = traj.sample(200.0)
    fig, ax = plt.subplots(figsize=(6.5, 4.8))
    draw_workspace_and_setpoints(ax, ws, traj.task.setpoints)
    ax.plot(s["x"], s["y"], color="tab:blue", lw=1.5, label=f"path ({traj.method}, {traj.duration:.2f} s)")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(f"task {traj.task.name}: end-effector path", fontsize=9)
    return fig


def figure_plan_profiles(traj):
    """Piston position, velocity, acceleration and jerk with their limits, the active
    constraint marked (seed 5.5-5.6)."""
    plt = _plt()
    fig, axes = plt.subplots(4, 2, figsize=(9.0, 8.5), sharex=True)
    draw_plan_profiles(axes, traj)
    fig.suptitle(f"task {traj.task.name}, {traj.method} planner: {traj.duration:.2f} s", fontsize=10)
    fig.tight_layout()
    return fig


def draw_plan_profiles(axes, traj):
    """Draw the profiles of :func:`figure_plan_profiles` into a 4 x 2 array of axes
    (rows position, velocity, acceleration, jerk; columns horizontal, tilt)."""
    s = traj.sample(1000.0)
    lim = traj.task.limits
    rows = (("x", "position [mm]", lim.position, 1e3), ("v", "velocity [mm/s]", lim.velocity, 1e3),
            ("a", "acceleration [mm/s$^2$]", lim.acceleration, 1e3), ("j", "jerk [mm/s$^3$]", lim.jerk, 1e3))
    keys = {"x": ("xp", "xm"), "v": ("vp", "vm"), "a": ("ap", "am"), "j": ("jp", "jm")}
    names = {"x": None, "v": "velocity", "a": "acceleration", "j": "jerk"}
    for c, axis in enumerate(("horizontal", "tilt")):
        for r, (key, label, limit, sc) in enumerate(rows):
            ax = axes[r, c]
            ax.plot(s["t"], s[keys[key][c]] * sc, lw=1.0, color="tab:blue")
            if key == "x":
                for v in limit[c]:
                    ax.axhline(v * sc, color="tab:red", lw=0.8, ls="--")
            else:
                for v in (-limit[c], limit[c]):
                    ax.axhline(v * sc, color="tab:red", lw=0.8, ls="--")
                u = traj.utilisation[names[key]][axis]
                ax.set_title(f"{axis} {names[key]}: {100 * u['utilisation']:.1f} % of limit", fontsize=8)
                if traj.active["limit"] == names[key] and traj.active["piston"] == axis:
                    ax.plot(u["t"], np.sign(traj.at_time([u["t"]], r)[0, c]) * u["max"] * sc, "*",
                            color="tab:red", ms=12, label="active constraint")
                    ax.legend(fontsize=7)
            for ts in traj.setpoint_times:
                ax.axvline(ts, color="0.8", lw=0.6, zorder=0)
            ax.set_ylabel(label, fontsize=8)
        axes[-1, c].set_xlabel("t [s]")


def figure_dig_path(rig, traj, sim, ws=None, ground=None):
    """Generated against executed end-effector path over the workspace (seed 6.1/6.3)."""
    from .workspace import workspace
    plt = _plt()
    ws = workspace(rig) if ws is None else ws
    s = traj.sample(200.0)
    fig, ax = plt.subplots(figsize=(6.5, 4.8))
    draw_workspace_and_setpoints(ax, ws, traj.task.setpoints)
    b = ws.boundary
    if ground is not None:
        ax.axhline(ground, color="saddlebrown", lw=1.2, ls="-", label="ground")
        ax.fill_between([b[:, 0].min() - 0.05, b[:, 0].max() + 0.05], ground, b[:, 1].min() - 0.05,
                        color="saddlebrown", alpha=0.12)
    ax.plot(s["x"], s["y"], color="0.4", lw=2.0, ls="--", label="generated")
    ax.plot(sim.x_L, sim.y_L, color="tab:blue", lw=1.0, label="executed")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title("end-effector path: generated and executed", fontsize=9)
    return fig


def figure_soil(sim):
    """Soil force on the bucket and the load in it over time."""
    plt = _plt()
    s = sim.series
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.0, 4.5), sharex=True)
    a1.plot(s["t"], s["soil_fx"], label="horizontal")
    a1.plot(s["t"], s["soil_fy"], label="vertical")
    a1.set_ylabel("soil force on L [N]")
    a1.legend(fontsize=7)
    a2.plot(s["t"], s["load_mass"], color="saddlebrown")
    a2.set_ylabel("bucket load [kg]")
    a2.set_xlabel("t [s]")
    fig.tight_layout()
    return fig


def figure_frf(frf, fit=None, physical=None, title=""):
    """Bode magnitude and phase of a measured FRF with its 95 % band, the fitted and the
    physical transfer functions, and the coherence."""
    plt = _plt()
    fig, (am, ap, ac) = plt.subplots(3, 1, figsize=(6.5, 7.5), sharex=True,
                                     gridspec_kw={"height_ratios": [3, 2, 1]})
    w, H = frf.w, frf.H
    good = np.isfinite(H) & (np.abs(H) > 0) & (w > 0)
    # the 95 % band where the estimate means something: coherence >= 0.5 and a relative
    # standard deviation below 1 (the band is then within +-17 dB); elsewhere it explodes
    rel = np.asarray(frf.rel_std, float)
    coherent = good & (frf.coherence >= 0.5) & np.isfinite(rel) & (rel < 1.0)
    db = np.full(w.shape, np.nan)
    db[good] = 20 * np.log10(np.abs(H[good]))
    half = np.where(coherent, 20 / np.log(10) * 1.96 * np.where(coherent, rel, 0.0), np.nan)
    am.fill_between(w, db - half, db + half, where=coherent, color="tab:blue", alpha=0.2,
                    label="95 % band (coherence >= 0.5)")
    am.semilogx(w[good], db[good], ".", ms=3, color="0.65", label="measured, incoherent")
    am.semilogx(w[coherent], db[coherent], ".", ms=3, color="tab:blue", label="measured (G_wy / G_wu)")
    ap.semilogx(w[coherent], np.degrees(np.unwrap(np.angle(H[coherent]))), ".", ms=3, color="tab:blue")
    ref = [db[coherent] if coherent.any() else db[good]]
    for model, style, label in ((fit, "-", "fitted (2.26)"), (physical, "--", "physical")):
        if model is None:
            continue
        Hm = model.frequency_response(w[good])
        mdb = 20 * np.log10(np.abs(Hm))
        am.semilogx(w[good], mdb, style, color="k", lw=1.2, label=label)
        ap.semilogx(w[good], np.degrees(np.unwrap(np.angle(Hm))), style, color="k", lw=1.2)
        ref.append(mdb)
    vals = np.concatenate([r[np.isfinite(r)] for r in ref])
    if vals.size:                            # axes set by the data, not by the band's tails
        am.set_ylim(vals.min() - 5, vals.max() + 5)
    ac.semilogx(w, frf.coherence, color="tab:green")
    ac.axhline(0.9, color="tab:red", ls=":", lw=0.8)
    am.set_ylabel("|x / i| [dB re 1 m/A]")
    ap.set_ylabel("phase [deg]")
    ac.set_ylabel("coherence")
    ac.set_xlabel("angular frequency [rad/s]")
    ac.set_ylim(0, 1.05)
    am.legend(fontsize=7)
    am.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def figure_friction(result, title=""):
    """Friction force against velocity with the fitted Coulomb + viscous law."""
    plt = _plt()
    v = np.asarray(result["points"]["v"])
    f = np.asarray(result["points"]["force"])
    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    ax.plot(v * 1e3, f, "o", label="measured (half the force difference of the two directions)")
    vv = np.linspace(0, v.max() * 1.1, 100)
    ax.plot(vv * 1e3, result["coulomb_N"] + result["viscous_N_s_m"] * vv, "k-",
            label=f"Fc = {result['coulomb_N']:.1f} N, Cv = {result['viscous_N_s_m']:.0f} N s/m")
    ax.set_xlabel("piston speed [mm/s]")
    ax.set_ylabel("friction force [N]")
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    return fig


def figure_breakaway(data, result, area, title=""):
    """Breakaway tests: the measured piston force (A dp) with each ramp's breakaway
    force, the piston travel, and the Coulomb friction of each ramp pair with the mean
    and its 95 % interval."""
    plt = _plt()
    t = np.asarray(data["t"])
    f = area * np.asarray(data["dp"])
    x = np.asarray(data["x"])
    fig, axd = plt.subplot_mosaic([["f", "p"], ["x", "p"]], figsize=(9.0, 4.6),
                                  gridspec_kw={"width_ratios": [2.2, 1], "height_ratios": [1.6, 1]})
    ax, xa, bx = axd["f"], axd["x"], axd["p"]
    ax.plot(t, f, lw=0.5, color="0.55", label="A dp (measured)")
    first = True
    for p in result["pairs"]:
        for tt, fb in zip(p["t_slide_s"], p["breakaway_N"]):
            ax.plot([tt - 1.5, tt + 1.5], [fb, fb], "C3-", lw=1.5,
                    label="breakaway force (sliding extrapolated to rest)" if first else None)
            first = False
    ax.set_ylabel("piston force [N]")
    ax.legend(fontsize=7, loc="lower left")
    ax.tick_params(labelbottom=False)
    xa.sharex(ax)
    xa.plot(t, (x - x[0]) * 1e3, "C0-", lw=0.5)
    xa.set_xlabel("time [s]")
    xa.set_ylabel("travel [mm]")
    vals = [p["coulomb_N"] for p in result["pairs"]]
    k = np.arange(1, len(vals) + 1)
    lo, hi = result["coulomb_ci_N"]
    bx.axhspan(lo, hi, color="C3", alpha=0.2, label="95 % interval of the mean")
    bx.axhline(result["coulomb_N"], color="C3", lw=1, label=f"Fc = {result['coulomb_N']:.2f} N")
    bx.plot(k, vals, "ko", ms=4, label="ramp pairs")
    span = max(max(vals) - min(vals), hi - lo)
    bx.set_ylim(min(min(vals), lo) - 0.4 * span, max(max(vals), hi) + 0.9 * span)
    bx.set_xlabel("ramp pair")
    bx.set_ylabel("Coulomb friction [N]")
    bx.legend(fontsize=7, loc="upper center")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def figure_robustness(res, top: int = 8):
    """Monte Carlo robustness: the distribution of each axis's max tracking error over
    the sampled rigs (the nominal rig's marked), and the parameters that drive it (the
    share of each error's spread they explain; "up"/"down" where Spearman's rho shows
    a clear direction)."""
    plt = _plt()
    s = res.summary
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10.0, 4.2), gridspec_kw={"width_ratios": [1, 1.2]})
    for k, (axis, color) in enumerate((("horizontal", "tab:blue"), ("tilt", "tab:orange"))):
        e = res.errors[:, k][np.isfinite(res.errors[:, k])] / MM
        if e.size:
            bins = np.logspace(np.log10(max(e.min(), 1e-3)), np.log10(e.max() * 1.01 + 1e-9), 25)
            ax.hist(e, bins=bins, color=color, alpha=0.55, label=f"{axis} (95 %: {np.percentile(e, 95):.2f} mm)")
        ax.axvline(s["nominal"][axis]["max_error_mm"], color=color, ls="--", lw=1.0)
    ax.set_xscale("log")
    ax.set_xlabel("max |tracking error| [mm] (dashed: the nominal rig)")
    ax.set_ylabel("rigs")
    ax.legend(fontsize=7)
    ax.set_title(f"{s['runs']} rigs, {s['controller']['name']} controller designed on the nominal one", fontsize=8)
    sens = s["sensitivity"][:top][::-1]
    y = np.arange(len(sens))
    for k, (axis, color) in enumerate((("horizontal", "tab:blue"), ("tilt", "tab:orange"))):
        idx = [e[axis]["index"] or 0.0 for e in sens]
        yy = y + (0.2 if k == 0 else -0.2)
        bx.barh(yy, idx, height=0.38, color=color, label=axis)
        for yi, v, e in zip(yy, idx, sens):       # the direction, where the dependence is monotonic
            rho = e[axis]["rho"]
            if rho is not None and abs(rho) > 0.3 and v > 0.05:
                bx.text(v + 0.01, yi, "up" if rho > 0 else "down", va="center", fontsize=6, color=color)
    bx.set_yticks(y, [e["parameter"] for e in sens], fontsize=7)
    bx.set_xlim(0, 1)
    bx.set_xlabel("share of the max error's spread explained (correlation ratio of ranks)")
    bx.legend(fontsize=7, loc="lower right")
    bx.set_title("what drives the error", fontsize=8)
    fig.tight_layout()
    return fig


def figure_cycles(per_cycle, title: str = ""):
    """Max and RMS tracking error of each actuator against the cycle (log scale), from
    ``per_cycle`` entries (cycle, horizontal/tilt max_error_mm, rms_error_mm)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    c = [e["cycle"] for e in per_cycle]
    for axis, color in (("horizontal", "tab:blue"), ("tilt", "tab:orange")):
        ax.semilogy(c, [e[axis]["max_error_mm"] for e in per_cycle], "o-", color=color, label=f"{axis}, max")
        ax.semilogy(c, [e[axis]["rms_error_mm"] for e in per_cycle], "s--", color=color, alpha=0.6, ms=4,
                    label=f"{axis}, RMS")
    ax.set_xlabel("cycle")
    ax.set_ylabel("tracking error [mm]")
    ax.set_xticks(c)
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def figure_robustness_cycles(summary):
    """The percentiles of the max tracking error over the sampled rigs against the cycle."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    pc = summary["per_cycle"]
    c = [e["cycle"] for e in pc]
    for axis, color in (("horizontal", "tab:blue"), ("tilt", "tab:orange")):
        for key, style, lab in (("median_mm", ":", "median"), ("p95_mm", "-", "95 %"), ("max_mm", "--", "worst")):
            ax.semilogy(c, [e["max_error"][axis][key] or np.nan for e in pc], style, marker="o", ms=3, color=color,
                        label=f"{axis}, {lab}")
    ax.axhline(1.0, color="k", lw=0.6, alpha=0.5)
    ax.set_xlabel("cycle")
    ax.set_ylabel("max |tracking error| over the rigs [mm]")
    ax.set_xticks(c)
    ax.legend(fontsize=6, ncol=2, handlelength=3.5)
    ax.set_title(f"{summary['runs']} rigs, {summary['controller']['name']} controller", fontsize=9)
    fig.tight_layout()
    return fig


def figure_sweep(rows, params, title=""):
    """A sweep's results: the Pareto front of cycle time against max tracking error
    (colour: energy from the supply), and each parameter's effect on the error and the
    cycle time. `rows`: the sweep's row dicts (SI); failed rows are left out."""
    plt = _plt()
    ok = [r for r in rows if r.get("status") == "ok"]
    fig = plt.figure(figsize=(11.0, 4.2 + 2.2 * ((len(params) + 1) // 2)))
    gs = fig.add_gridspec(1 + (len(params) + 1) // 2, 2)
    ax = fig.add_subplot(gs[0, 0])
    if ok:
        ct = np.array([r["cycle_time_s"] for r in ok])
        err = np.array([max(r["max_error_p_m"], r["max_error_m_m"]) for r in ok]) * 1e3
        en = np.array([r["energy_J"] for r in ok])
        sc = ax.scatter(ct, err, c=en, cmap="viridis", s=14)
        fig.colorbar(sc, ax=ax, label="energy from the supply [J]")
        order = np.lexsort((err, ct))
        front, best = [], np.inf
        for i in order:                      # non-dominated: no point both faster and more accurate
            if err[i] < best:
                front.append(i)
                best = err[i]
        ax.plot(ct[front], err[front], "r-", lw=1.2, label="Pareto front")
        ax.set_yscale("log")
        ax.legend(fontsize=7)
    ax.set_xlabel("cycle time [s]")
    ax.set_ylabel("max |tracking error| [mm]")
    ax.set_title(f"{title}: {len(ok)} of {len(rows)} points ran", fontsize=9)
    ax2 = fig.add_subplot(gs[0, 1])
    if ok:
        ax2.scatter(ct, en, s=12, color="tab:orange")
    ax2.set_xlabel("cycle time [s]")
    ax2.set_ylabel("energy from the supply [J]")
    for k, p in enumerate(params):
        a = fig.add_subplot(gs[1 + k // 2, k % 2])
        if ok:
            x = np.array([r[p] for r in ok])
            a.plot(x, np.array([r["max_error_p_m"] for r in ok]) * 1e3, "o", ms=3, label="horizontal")
            a.plot(x, np.array([r["max_error_m_m"] for r in ok]) * 1e3, "s", ms=3, label="tilt")
            a.set_yscale("log")
            b = a.twinx()
            b.plot(x, [r["cycle_time_s"] for r in ok], "k.", ms=3)
            b.set_ylabel("cycle time [s]", fontsize=8)
            a.legend(fontsize=6, loc="upper left")
        a.set_xlabel(f"{p} [SI]", fontsize=8)
        a.set_ylabel("max |error| [mm]", fontsize=8)
    fig.tight_layout()
    return fig
