"""The toolbox GUI: the editing session (what the window calls) and the window itself,
driven by synthetic mouse and key events on the Agg backend."""

import matplotlib
import pytest

import digtwin
from digtwin.errors import ParameterError, UnreachableError
from digtwin.gui import ToolboxGUI, ToolboxSession

matplotlib.use("Agg")


@pytest.fixture()
def session(rig):
    return ToolboxSession(rig)


def test_insert_lands_on_the_nearest_segment_and_replans(session):
    n = len(session.setpoints)
    d0 = session.trajectory.duration
    a, b = session.setpoints[2], session.setpoints[3]            # a segment along the ground
    i = session.insert(0.5 * (a.x + b.x), 0.5 * (a.y + b.y) - 0.005)
    assert i == 3 and len(session.setpoints) == n + 1
    assert not session.setpoints[i].static
    assert session.trajectory is not None and session.trajectory.duration != d0
    assert session.undo() and len(session.setpoints) == n
    assert session.trajectory.duration == pytest.approx(d0)


def test_bad_edits_are_refused_and_change_nothing(session):
    before = list(session.setpoints)
    with pytest.raises(UnreachableError, match="outside the workspace"):
        session.insert(0.0, 0.0)
    with pytest.raises(ParameterError, match="must stay static"):
        session.toggle_kind(0)
    with pytest.raises(ParameterError, match="no segment arrives"):
        session.toggle_path(0)
    with pytest.raises(UnreachableError):
        session.move(3, 2.0, 0.0)
    assert session.setpoints == before and not session.undo()


def test_delete_keeps_static_ends_and_at_least_two_setpoints(session):
    session.delete(0)
    assert session.setpoints[0].static and session.setpoints[-1].static
    while len(session.setpoints) > 2:
        session.delete(len(session.setpoints) - 1)
        assert session.setpoints[-1].static
    with pytest.raises(ParameterError, match="at least 2"):
        session.delete(0)


def test_a_task_that_does_not_plan_is_reported_not_raised(rig):
    """A straight line across the workspace's concave lower edge: the edit is taken, the
    plan fails, and the session says why (and which segment to change)."""
    from digtwin.trajectory import task_from_setpoints
    s = ToolboxSession(rig, task_from_setpoints(rig, [(0.74, -0.135, "static"), (1.04, -0.42, "static")]))
    assert s.trajectory is not None
    assert s.toggle_path(1) is False
    assert s.trajectory is None
    assert "straight line leaves the workspace" in s.message and "setpoints 1 and 2" in s.message
    assert s.toggle_path(1) is True and s.trajectory is not None


def test_saved_task_reads_back_and_plans_the_same(rig, session, tmp_path):
    session.insert(0.95, -0.15)
    session.toggle_kind(3)
    files = session.save(tmp_path)
    names = {f.name for f in files}
    assert {"task.toml", "trajectory.csv", "trajectory.mat", "path.png", "profiles.png", "plan.json"} <= names
    task = digtwin.load_task(tmp_path / "task.toml", rig)
    assert list(task.setpoints) == session.setpoints
    assert digtwin.plan(rig, task).duration == pytest.approx(session.trajectory.duration, rel=1e-9)


def _event(gui, name, x, y, button=1, key=None):
    from matplotlib.backend_bases import KeyEvent, MouseEvent
    px, py = gui.ax.transData.transform((x, y))
    if key is not None:
        ev = KeyEvent(name, gui.fig.canvas, key, px, py)
    else:
        ev = MouseEvent(name, gui.fig.canvas, px, py, button=button)
    gui.fig.canvas.callbacks.process(name, ev)


def test_window_edits_by_mouse_and_keys(rig, tmp_path):
    gui = ToolboxGUI(ToolboxSession(rig), tmp_path / "gui")
    gui.fig.canvas.draw()
    assert "l" not in matplotlib.rcParams["keymap.yscale"]        # our key, not the log scale's
    s = gui.s
    n = len(s.setpoints)
    _event(gui, "button_press_event", 0.95, -0.15)              # add
    assert len(s.setpoints) == n + 1
    i = s.nearest(0.95, -0.15, 1e-9)
    _event(gui, "button_press_event", 0.95, -0.15)              # drag it ...
    _event(gui, "motion_notify_event", 0.96, -0.16)
    _event(gui, "button_release_event", 0.96, -0.16)            # ... and drop
    assert (s.setpoints[i].x, s.setpoints[i].y) == pytest.approx((0.96, -0.16), abs=1e-6)
    depth = len(s._history)
    _event(gui, "button_press_event", 0.96, -0.16)              # a click on it without a move
    _event(gui, "button_release_event", 0.96, -0.16)
    assert len(s._history) == depth                             # is not an edit
    _event(gui, "key_press_event", 0.96, -0.16, key="k")        # dynamic -> static
    assert s.setpoints[i].static
    _event(gui, "key_press_event", 0.96, -0.16, key="l")        # arriving segment: a line
    assert s.setpoints[i].path == "line"
    _event(gui, "button_press_event", 0.96, -0.16, button=3)    # delete
    assert len(s.setpoints) == n
    _event(gui, "button_press_event", 1.10, -0.40)              # outside: refused, in red
    assert len(s.setpoints) == n and "outside the workspace" in gui.status.get_text().replace("\n", " ")
    assert gui.status.get_color() == "tab:red"
    d_opt = s.trajectory.duration
    gui.radio.set_active(1)                                     # the seed's planner: slower
    assert s.method == "thesis" and s.trajectory.duration > d_opt
    d_thesis = s.trajectory.duration
    gui.slider.set_val(0.7)                                     # headroom: every limit x 0.7
    assert s.limits.velocity == pytest.approx(0.7 * s._base_limits.velocity)
    assert s.trajectory.duration > d_thesis
    gui._on_simulate(None)
    assert "max error" in gui.status.get_text() and s.simulation is not None
    gui._on_save(None)
    assert (tmp_path / "gui" / "task.toml").exists() and "saved" in gui.status.get_text()
    saved = digtwin.load_task(tmp_path / "gui" / "task.toml", rig)
    assert saved.limits.jerk == pytest.approx(0.7 * s._base_limits.jerk)
    _event(gui, "key_press_event", 0.9, 0.0, key="u")           # undo the delete
    assert len(s.setpoints) == n + 1


def test_gui_without_a_display_is_a_clear_error(monkeypatch, capsys):
    from digtwin import gui
    from digtwin.cli import main
    monkeypatch.setattr(gui, "_BACKENDS", ("no_such_backend",))
    assert main(["gui"]) == 2
    err = capsys.readouterr().err
    assert "needs a display" in err and "Traceback" not in err


def test_limit_scale_is_checked(session):
    with pytest.raises(ParameterError, match="limit scale"):
        session.set_limit_scale(1.5)


def test_the_window_survives_garbage_collection(rig, tmp_path):
    """No reference to the toolbox but its figure (as when run_gui shows it): after a
    forced collection between actions the mouse, the radio buttons and the Save and
    Simulate buttons still act."""
    import gc
    import weakref
    from matplotlib.backend_bases import MouseEvent
    gui = ToolboxGUI(ToolboxSession(rig), tmp_path / "gui")
    fig, s, alive = gui.fig, gui.s, weakref.ref(gui)
    title = fig.canvas.manager.get_window_title()
    assert "digtwin" in title and "task dig" in title
    del gui
    gc.collect()
    assert alive() is not None, "the figure keeps the toolbox alive"

    def click(ax, x=0.5, y=0.5):
        px, py = ax.transAxes.transform((x, y))
        for name in ("button_press_event", "button_release_event"):
            gc.collect()
            fig.canvas.callbacks.process(name, MouseEvent(name, fig.canvas, px, py, button=1))

    n = len(s.setpoints)
    tb = alive()
    px, py = tb.ax.transData.transform((0.95, -0.15))
    gc.collect()
    fig.canvas.callbacks.process("button_press_event", MouseEvent("button_press_event", fig.canvas, px, py, button=1))
    assert len(s.setpoints) == n + 1
    click(tb.radio.ax, 0.3, 0.25)                      # the second label: the seed's planner
    assert s.method == "thesis" and "thesis" in fig.canvas.manager.get_window_title()
    click(tb.buttons["Simulate"].ax)
    assert s.simulation is not None
    click(tb.buttons["Save"].ax)
    assert (tmp_path / "gui" / "task.toml").exists()


XVFB_SCRIPT = r'''
import gc, sys
import matplotlib
matplotlib.use("TkAgg")
import matplotlib.pyplot as plt
from matplotlib.backend_bases import MouseEvent
import digtwin
from digtwin.gui import ToolboxGUI, ToolboxSession
ToolboxGUI(ToolboxSession(digtwin.load_rig()), sys.argv[1])       # no reference kept, as run_gui
fig = plt.gcf()
fig.canvas.draw()
gc.collect()
tb = fig._digtwin_toolbox
n = len(tb.s.setpoints)
px, py = tb.ax.transData.transform((0.95, -0.15))
fig.canvas.callbacks.process("button_press_event", MouseEvent("button_press_event", fig.canvas, px, py, button=1))
gc.collect()
for name in ("button_press_event", "button_release_event"):
    bx, by = tb.buttons["Save"].ax.transAxes.transform((0.5, 0.5))
    fig.canvas.callbacks.process(name, MouseEvent(name, fig.canvas, bx, by, button=1))
    gc.collect()
fig.canvas.flush_events()
print(len(tb.s.setpoints) - n, fig.canvas.manager.get_window_title())
plt.close("all")
'''


def test_the_real_window_under_a_virtual_display(tmp_path):
    """The Tk window itself (TkAgg) on an Xvfb display: an edit and Save after forced
    collections. Skipped where Xvfb is not installed."""
    import os
    import shutil
    import subprocess
    import sys
    import time
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("Xvfb is not installed")
    display = ":97"
    server = subprocess.Popen([xvfb, display, "-screen", "0", "1600x1000x24"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.0)
        env = dict(os.environ, DISPLAY=display, MPLBACKEND="TkAgg")
        r = subprocess.run([sys.executable, "-c", XVFB_SCRIPT, str(tmp_path / "gui")], env=env,
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        added, title = r.stdout.strip().split(" ", 1)
        assert added == "1" and "digtwin" in title
        assert (tmp_path / "gui" / "task.toml").exists()
    finally:
        server.kill()
