"""A graphical editor for the trajectory toolbox (the seed's recommendation for
further work: a GUI for the trajectory generator).

Two layers:

* :class:`ToolboxSession` holds an editable task (setpoints, limits, planner) and
  plans it through the public API on every edit; it knows nothing of windows and
  is what the tests drive.
* :class:`ToolboxGUI` draws a session in a matplotlib figure: the workspace with
  the setpoints and the planned path on the left, the pistons' position,
  velocity, acceleration and jerk against their limits on the right, and a few
  buttons. Mouse and keys:

  ======================  ==================================================
  left click (empty)      add a dynamic setpoint, on the nearest segment
  left drag (a setpoint)  move it (re-planned on release)
  right click             delete the setpoint
  ``k``                   static <-> dynamic (the setpoint under the mouse)
  ``l``                   the segment arriving there: spline <-> straight line
  ``u``                   undo
  ======================  ==================================================

  Buttons: the planner (optimal / thesis), a slider that scales the velocity,
  acceleration and jerk limits (headroom for a weaker rig), *Simulate* (the closed loop with the
  feedforward controller; the executed path is drawn over the planned one),
  *Undo*, *Save* (the task as TOML, the trajectory as CSV / .mat / JSON, the
  figures, into the output folder).

``digtwin gui`` opens it; it needs a display and an interactive matplotlib
backend (Tk ships with most Pythons).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import DigtwinError, ParameterError, UnreachableError
from .trajectory import Setpoint, Task, plan, task_from_setpoints
from .trajectory.task import setpoint_number
from .workspace import workspace

__all__ = ["ToolboxSession", "ToolboxGUI", "run_gui"]


def _segment_distance(p, a, b) -> float:
    """Distance from point p to the segment a-b (2-D)."""
    ab = b - a
    t = 0.0 if not ab.any() else float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.hypot(*(a + t * ab - p)))


class ToolboxSession:
    """An editable task, planned on every edit.

    ``setpoints`` (list of :class:`~digtwin.trajectory.Setpoint`), ``method``
    ("optimal" or "thesis"), ``trajectory`` (the last successful plan of the current
    setpoints, or None) and ``message`` (its summary, or why it failed). Edits that
    would make the task invalid (a setpoint outside the workspace, fewer than two
    setpoints, a dynamic end point) raise :class:`ParameterError` /
    :class:`UnreachableError` and change nothing.
    """

    def __init__(self, rig, task: Task | None = None, method: str = "optimal"):
        from ._args import require_rig
        from .errors import ParameterTypeError
        from .trajectory import PLANNERS
        require_rig(rig)
        if method not in PLANNERS:
            raise ParameterError(f"method = {method!r} is not known: choose one of "
                                 + ", ".join(repr(k) for k in PLANNERS))
        if task is None:
            from .tasks.dig import default_dig_task
            task = default_dig_task(rig)
        if not isinstance(task, Task):
            raise ParameterTypeError(f"task = {task!r:.60} must be a digtwin Task (digtwin.load_task(rig, file), "
                                     "or None for the dig task)")
        self.rig = rig
        self.name = task.name
        self.limits = task.limits
        self.soil = task.soil
        self.end_time = task.end_time
        self.setpoints = list(task.setpoints)
        self.method = method
        self._base_limits = task.limits
        self.limit_scale = 1.0
        lo, hi = task.limits.position[:, 0], task.limits.position[:, 1]
        self.workspace = workspace(rig, (lo[0], hi[0], lo[1], hi[1]))
        self.trajectory = None
        self.simulation = None
        self.message = ""
        self._history: list[list[Setpoint]] = []
        self.replan()

    # ---------------------------------------------------------------- the task
    def task(self) -> Task:
        """The current setpoints as a validated task."""
        t = task_from_setpoints(self.rig, self.setpoints, self.limits, self.name, self.end_time)
        return Task(t.name, t.setpoints, t.limits, t.pistons, t.end_time, self.soil)

    def replan(self, task: Task | None = None) -> bool:
        """Plan the current task (`task`, if the caller has just built it); False (and the
        reason in ``message``) if it fails."""
        self.simulation = None
        try:
            traj = plan(self.rig, self.task() if task is None else task, method=self.method)
        except DigtwinError as exc:
            self.trajectory = None
            self.message = str(exc)
            return False
        self.trajectory = traj
        a = traj.active
        self.message = (f"{self.method}: {traj.duration:.2f} s, {len(self.setpoints)} setpoints; active "
                        f"constraint {a['piston']} {a['limit']} at t = {a['t']:.2f} s; planned in "
                        f"{traj.compute_time_s * 1e3:.0f} ms")
        return True

    def set_method(self, method: str) -> bool:
        from .trajectory import PLANNERS
        if method not in PLANNERS:
            raise ParameterError(f"method = {method!r} is not known: choose one of "
                                 + ", ".join(repr(k) for k in PLANNERS))
        self.method = method
        return self.replan()

    def set_limit_scale(self, scale: float) -> bool:
        """The task's velocity, acceleration and jerk limits times `scale` (0 < scale <= 1:
        headroom for a rig that is weaker than its data sheet, see ``digtwin robustness``)."""
        from ._args import real
        scale = real(scale, "limit scale", "1", 0.0, 1.0, open_lo=True)      # 0.8 or "80 %"
        b = self._base_limits
        old = self.limit_scale, self.limits
        self.limit_scale = float(scale)
        self.limits = b.replace(velocity=b.velocity * scale, acceleration=b.acceleration * scale,
                                jerk=b.jerk * scale)
        try:                        # limits a task file may not hold (1e-9 of the rig's) change nothing
            from .trajectory import task_to_dict
            from .trajectory.task import task_from_dict
            task_from_dict(self.rig, task_to_dict(self.task()), "limit scale")
        except ParameterError as exc:
            self.limit_scale, self.limits = old
            raise ParameterError(f"limit scale = {scale:g}: {exc}") from None
        return self.replan()

    # ---------------------------------------------------------------- edits
    def nearest(self, x: float, y: float, tol: float) -> int | None:
        """Index of the setpoint nearest to (x, y) within `tol` [m], or None."""
        from ._args import real
        x, y = self._xy(x, y)
        tol = real(tol, "tol", "m", 0.0)
        d = [np.hypot(sp.x - x, sp.y - y) for sp in self.setpoints]
        i = int(np.argmin(d))
        return i if d[i] <= tol else None

    def _xy(self, x, y) -> tuple[float, float]:
        """A point's coordinates [m] (numbers, or strings with a unit: "0.9 m")."""
        from ._args import real
        return real(x, "x", "m"), real(y, "y", "m")

    def _index(self, i, what: str = "setpoint") -> int:
        """A setpoint's index, 0 to len - 1 (not negative: the ends are named by number)."""
        from ._args import whole
        return whole(i, f"{what} index i", 0, len(self.setpoints) - 1)

    def _reachable(self, x: float, y: float) -> None:
        if not bool(self.workspace.contains(x, y)):
            raise UnreachableError(f"(x={x:.4f}, y={y:.4f}) m is outside the workspace within the "
                                   "task's piston limits")

    def _edit(self, new: list[Setpoint]) -> bool:
        old, self.setpoints = self.setpoints, new
        try:
            task = self.task()                  # refuses a bad edit
        except DigtwinError:
            self.setpoints = old
            raise
        self._history.append(old)
        return self.replan(task)

    def insert(self, x: float, y: float) -> int:
        """Add a dynamic setpoint at (x, y) on the segment it is nearest to; its index."""
        x, y = self._xy(x, y)
        self._reachable(x, y)
        p = np.array([x, y])
        pts = [np.array([sp.x, sp.y]) for sp in self.setpoints]
        seg = int(np.argmin([_segment_distance(p, pts[i], pts[i + 1]) for i in range(len(pts) - 1)]))
        new = list(self.setpoints)
        new.insert(seg + 1, Setpoint(float(x), float(y), False, "spline"))
        self._edit(new)
        return seg + 1

    def move(self, i: int, x: float, y: float) -> bool:
        """Move setpoint i to (x, y)."""
        i = self._index(i)
        x, y = self._xy(x, y)
        self._reachable(x, y)
        sp = self.setpoints[i]
        new = list(self.setpoints)
        new[i] = Setpoint(float(x), float(y), sp.static, sp.path, sp.blend)
        return self._edit(new)

    def delete(self, i: int) -> bool:
        """Remove setpoint i (at least two stay; the new ends become static)."""
        i = self._index(i)
        if len(self.setpoints) <= 2:
            raise ParameterError("a task needs at least 2 setpoints: none can be deleted")
        new = [sp for k, sp in enumerate(self.setpoints) if k != i]
        for k in (0, -1):
            s = new[k]
            # static: no blend; the first: no segment arrives there
            new[k] = Setpoint(s.x, s.y, True, "spline" if k == 0 else s.path)
        return self._edit(new)

    def toggle_kind(self, i: int) -> bool:
        """Static <-> dynamic; the first and last setpoints stay static."""
        i = self._index(i)
        if i in (0, len(self.setpoints) - 1):
            raise ParameterError(f"setpoint {setpoint_number(i)} (index {i}) is an end of the task: it must stay static")
        sp = self.setpoints[i]
        new = list(self.setpoints)
        new[i] = Setpoint(sp.x, sp.y, not sp.static, sp.path, 0.0 if not sp.static else sp.blend)
        return self._edit(new)

    def toggle_path(self, i: int) -> bool:
        """The segment arriving at setpoint i: spline <-> straight line."""
        i = self._index(i)
        if i == 0:
            raise ParameterError("setpoint 1 (index 0) starts the task: no segment arrives there")
        sp = self.setpoints[i]
        new = list(self.setpoints)
        new[i] = Setpoint(sp.x, sp.y, sp.static, "line" if sp.path == "spline" else "spline", sp.blend)
        return self._edit(new)

    def undo(self) -> bool:
        """Back to the setpoints before the last edit; False if there is none."""
        if not self._history:
            return False
        self.setpoints = self._history.pop()
        self.replan()
        return True

    # ---------------------------------------------------------------- results
    def simulate(self, controller: str = "feedforward") -> dict:
        """Run the planned trajectory in closed loop; the maximum errors [m]."""
        from .control import make_controller
        from .simulate import simulate
        if self.trajectory is None:
            raise ParameterError(f"nothing to simulate: the task does not plan ({self.message})")
        sim = simulate(self.rig, self.trajectory, make_controller(controller))
        self.simulation = sim
        return {"horizontal": float(np.max(np.abs(sim.error_p))), "tilt": float(np.max(np.abs(sim.error_m)))}

    def save(self, out_dir) -> list[Path]:
        """Write the task (``task.toml``: ``digtwin plan task.toml`` plans it) and, if it
        plans, the trajectory (CSV, .mat, JSON) and its figures into `out_dir`, as one
        output set (:mod:`digtwin.outputset`: the folder is replaced whole, or not at all)."""
        from .io import export_trajectory, write_json, write_toml
        from .outputset import OutputSet
        from .plots import figure_plan_path, figure_plan_profiles, save_figure
        from .trajectory import task_to_dict
        from .outputset import run_id
        from .provenance import environment
        with OutputSet(out_dir, command="digtwin gui: Save", option="out_dir") as oset:
            out = oset.dir
            files = [write_toml(out / "task.toml", task_to_dict(self.task()))]
            # the rig the plan was made for (its limits fit it alone): --rig it to plan it again
            files.append(write_toml(out / "rig.toml", self.rig.to_toml_dict()))
            files.append(write_json(out / "run.json", {
                "command": "digtwin gui: Save", "run_id": run_id(),
                "rig": {"name": self.rig.name, "resolved": "rig.toml"},
                "task": {"name": self.task().name, "resolved": "task.toml"},
                "planner": self.method, **environment()}))
            if self.trajectory is not None:
                files += export_trajectory(self.trajectory, out)
                files += save_figure(figure_plan_path(self.rig, self.trajectory, self.workspace), out / "path")
                files += save_figure(figure_plan_profiles(self.trajectory), out / "profiles")
                files.append(write_json(out / "plan.json", self.trajectory.summary()))
        return [oset.shown(f) for f in files]


class ToolboxGUI:
    """The matplotlib window over a :class:`ToolboxSession` (see the module docstring).
    Built on any backend; :func:`run_gui` shows it."""

    PICK_TOL = 0.02    # m: how near a click must be to grab a setpoint
    KEYS = ("k", "l", "L", "u")

    def __init__(self, session: ToolboxSession, out_dir="out/gui"):
        import matplotlib.pyplot as plt
        from matplotlib.widgets import Button, RadioButtons
        self.s = session
        self.out_dir = Path(out_dir)
        # matplotlib's default keys k, l and L switch an axis to a log scale: here they edit
        for name in [k for k in plt.rcParams if k.startswith("keymap.")]:
            plt.rcParams[name] = [key for key in plt.rcParams[name] if key not in self.KEYS]
        self.fig = plt.figure(figsize=(15.0, 8.5))
        gs = self.fig.add_gridspec(4, 3, width_ratios=(1.7, 1, 1), left=0.05, right=0.98, top=0.93,
                                   bottom=0.16, wspace=0.35, hspace=0.45)
        self.ax = self.fig.add_subplot(gs[:, 0])
        first = self.fig.add_subplot(gs[0, 1])
        self.prof = np.array([[first if (r, c) == (0, 0) else
                               self.fig.add_subplot(gs[r, 1 + c], sharex=first) for c in range(2)]
                              for r in range(4)])
        self.status = self.fig.text(0.05, 0.03, "", fontsize=9)
        self.fig.text(0.05, 0.965, "click: add  |  drag: move  |  right click: delete  |  k: static/dynamic"
                      "  |  l: line/spline  |  u: undo", fontsize=8, color="0.35")
        self.radio = RadioButtons(self.fig.add_axes((0.05, 0.055, 0.08, 0.07)), ("optimal", "thesis"),
                                  active=0 if session.method == "optimal" else 1)
        self.radio.on_clicked(self._on_method)
        from matplotlib.widgets import Slider
        self.slider = Slider(self.fig.add_axes((0.50, 0.075, 0.12, 0.025)), "limits x", 0.3, 1.0,
                             valinit=session.limit_scale, valstep=0.05)
        self.slider.on_changed(lambda v: self._act(self.s.set_limit_scale, float(v)))
        self.buttons = {}
        for k, (name, cb) in enumerate((("Simulate", self._on_simulate), ("Undo", self._on_undo),
                                        ("Save", self._on_save))):
            b = Button(self.fig.add_axes((0.16 + 0.09 * k, 0.07, 0.08, 0.04)), name)
            b.on_clicked(cb)
            self.buttons[name] = b
        self._drag = None
        self._drag_artist = None
        for ev, cb in (("button_press_event", self._on_press), ("motion_notify_event", self._on_motion),
                       ("button_release_event", self._on_release), ("key_press_event", self._on_key)):
            self.fig.canvas.mpl_connect(ev, cb)
        # matplotlib holds callbacks weakly: the figure (alive while its window is open)
        # holds the toolbox, and with it the widgets and every bound method
        self.fig._digtwin_toolbox = self
        self._title()
        self.redraw()

    def _title(self):
        manager = getattr(self.fig.canvas, "manager", None)
        if manager is not None:
            manager.set_window_title(f"digtwin trajectory toolbox: task {self.s.name} ({self.s.method} planner)")

    # ---------------------------------------------------------------- drawing
    def redraw(self, note: str | None = None, error: bool | None = None):
        from .plots import draw_plan_profiles, draw_workspace_and_setpoints
        s, ax = self.s, self.ax
        ax.clear()
        draw_workspace_and_setpoints(ax, s.workspace, s.setpoints, ms=8)
        pts = np.array([[sp.x, sp.y] for sp in s.setpoints])
        ax.plot(pts[:, 0], pts[:, 1], ":", color="0.6", lw=0.8)
        if s.trajectory is not None:
            smp = s.trajectory.sample(200.0)
            ax.plot(smp["x"], smp["y"], color="tab:blue", lw=1.5, label=f"planned ({s.trajectory.duration:.2f} s)")
        if s.simulation is not None:
            ax.plot(s.simulation.x_L, s.simulation.y_L, color="tab:purple", lw=1.0, ls="--", label="executed")
        x0, x1, y0, y1 = s.workspace.bounds()
        pad = 0.05 * max(x1 - x0, y1 - y0)
        ax.set_xlim(x0 - pad, x1 + pad)
        ax.set_ylim(y0 - pad, y1 + pad)
        ax.legend(fontsize=7, loc="upper right")
        ax.set_title(f"task {s.name}: end-effector path", fontsize=9)
        for a in self.prof.ravel():
            a.clear()
        if s.trajectory is not None:
            draw_plan_profiles(self.prof, s.trajectory)
        failed = s.trajectory is None
        import textwrap
        self.status.set_text(textwrap.fill(note if note is not None else s.message, 190))
        self.status.set_color("tab:red" if (error if error is not None else failed) else "k")
        self.fig.canvas.draw_idle()

    # ---------------------------------------------------------------- events
    def _act(self, fn, *args):
        """Run an edit; a refused edit is reported in the status line, not raised."""
        try:
            fn(*args)
        except DigtwinError as exc:
            self.redraw(note=str(exc), error=True)
            return
        self.redraw()

    def _on_press(self, ev):
        if ev.inaxes is not self.ax or ev.xdata is None:
            return
        if getattr(getattr(self.fig.canvas, "toolbar", None), "mode", ""):
            return                  # the toolbar is panning or zooming
        i = self.s.nearest(ev.xdata, ev.ydata, self.PICK_TOL)
        if ev.button == 3:
            if i is not None:
                self._act(self.s.delete, i)
            return
        if ev.button != 1:
            return
        if i is None:
            self._act(self.s.insert, ev.xdata, ev.ydata)
        else:
            self._drag = i
            sp = self.s.setpoints[i]
            (self._drag_artist,) = self.ax.plot([sp.x], [sp.y], "x", color="k", ms=10, zorder=6)

    def _on_motion(self, ev):
        if self._drag is None or ev.inaxes is not self.ax or ev.xdata is None:
            return
        self._drag_artist.set_data([ev.xdata], [ev.ydata])
        inside = bool(self.s.workspace.contains(ev.xdata, ev.ydata))
        self._drag_artist.set_color("k" if inside else "tab:red")
        self.fig.canvas.draw_idle()

    def _on_release(self, ev):
        if self._drag is None:
            return
        i, self._drag = self._drag, None
        sp = self.s.setpoints[i]
        if ev.inaxes is self.ax and ev.xdata is not None and np.hypot(ev.xdata - sp.x, ev.ydata - sp.y) > 1e-4:
            self._act(self.s.move, i, ev.xdata, ev.ydata)
        else:                       # released outside, or a click without a move: nothing to do
            self.redraw()

    def _on_key(self, ev):
        if ev.key == "u":
            self._on_undo(None)
            return
        if ev.key not in ("k", "l") or ev.inaxes is not self.ax or ev.xdata is None:
            return
        i = self.s.nearest(ev.xdata, ev.ydata, self.PICK_TOL)
        if i is not None:
            self._act(self.s.toggle_kind if ev.key == "k" else self.s.toggle_path, i)

    def _on_method(self, label):
        self._act(self.s.set_method, label)
        self._title()

    def _on_undo(self, _):
        if not self.s.undo():
            self.redraw(note="nothing to undo", error=False)
            return
        self.redraw()

    def _on_simulate(self, _):
        try:
            err = self.s.simulate()
        except DigtwinError as exc:
            self.redraw(note=str(exc), error=True)
            return
        self.redraw(note=f"{self.s.message}  |  closed loop (feedforward): max error horizontal "
                         f"{err['horizontal'] * 1e3:.2f} mm, tilt {err['tilt'] * 1e3:.2f} mm")

    def _on_save(self, _):
        try:
            files = self.s.save(self.out_dir)
        except (DigtwinError, OSError) as exc:
            self.redraw(note=f"not saved: {exc}", error=True)
            return
        self.redraw(note=f"saved {len(files)} files to {self.out_dir}/ (plan the task again: digtwin plan "
                         f"{self.out_dir / 'task.toml'})", error=False)


class _native_stderr_silenced:
    """File descriptor 2 sent to /dev/null for the block: what GUI libraries print from C
    ("XDG_RUNTIME_DIR is invalid ...") while a backend is tried must not reach the
    terminal beside digtwin's own one line."""

    def __enter__(self):
        import os
        import sys
        try:
            sys.stderr.flush()
            self._saved = os.dup(2)
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, 2)
            os.close(null)
        except OSError:
            self._saved = None
        return self

    def __exit__(self, *exc):
        import os
        if self._saved is not None:
            os.dup2(self._saved, 2)
            os.close(self._saved)
        return False


#: interactive backends tried in turn when the default one is not
_BACKENDS = ("TkAgg", "QtAgg", "MacOSX", "GTK4Agg", "GTK3Agg", "WXAgg")


def run_gui(rig, task: Task | None = None, method: str = "optimal", out_dir="out/gui") -> None:
    """Open the toolbox window and block until it is closed.

    Raises ParameterError when no interactive matplotlib backend can start (no display).
    """
    from . import plots
    matplotlib = plots.import_matplotlib()
    errors = []
    with _native_stderr_silenced():       # Qt, Tk and GTK write their complaints to fd 2 themselves
        for name in _BACKENDS:
            try:
                matplotlib.use(name, force=True)
                import matplotlib.pyplot as plt
                plt.figure().clf()
                plt.close("all")
                break
            except Exception as exc:          # noqa: BLE001 - any backend failure means: try the next
                errors.append(f"{name}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
    if len(errors) == len(_BACKENDS):
        raise ParameterError("digtwin gui needs a display and an interactive matplotlib backend; none "
                             "started (" + "; ".join(errors[:2]) + "); on a desktop without Tk, "
                             "'.venv/bin/pip install PyQt6' gives one")
    plots.keep_backend()
    ToolboxGUI(ToolboxSession(rig, task, method), out_dir)
    plt.show()
