"""The trajectory generator: exact polynomial checks, the seed's method, the optimal
planner against TOPP-RA, straight lines, bad input."""

import json
from importlib import resources

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import digtwin
from digtwin.errors import ParameterError, PlanningError, UnreachableError
from digtwin.trajectory import PiecewisePoly, plan, task_from_setpoints
from digtwin.trajectory.thesis import time_map

DIG = str(resources.files("digtwin").joinpath("data/dig_task.toml"))


@pytest.fixture(scope="module")
def dig(rig):
    return digtwin.load_task(DIG, rig)


def dense_max(traj, order, rate=20000.0):
    t = np.linspace(traj.poly.breaks[0], traj.poly.breaks[-1], int(traj.duration * rate) + 1)
    return np.max(np.abs(traj.at_time(t, order)), axis=0)


def test_piecewise_extrema_are_exact():
    rng = np.random.default_rng(0)
    pp = PiecewisePoly(np.cumsum(np.r_[0, rng.uniform(0.2, 1.0, 6)]), rng.normal(size=(6, 8, 2)))
    # dense samples inside every piece, up to (not across) its right end: pieces need
    # not join continuously here
    sig = np.linspace(0.0, 1.0 - 1e-12, 50001)
    t = np.concatenate([a + sig * (b - a) for a, b in zip(pp.breaks[:-1], pp.breaks[1:])])
    for order in range(4):
        mx, tmx, mn, tmn = pp.extrema(order)
        v = pp(t, order)
        np.testing.assert_allclose(mx, v.max(axis=0), rtol=1e-7)
        np.testing.assert_allclose(mn, v.min(axis=0), rtol=1e-7)
        assert np.all(mx >= v.max(axis=0) - 1e-12 * np.abs(v).max())
    # the Bernstein enclosure contains the exact range of every piece
    for order in range(4):
        lo, hi = pp.bounds(order)
        mx, _, mn, _ = pp.extrema(order)
        eps = 1e-13 * np.maximum(np.abs(lo).max(axis=0), np.abs(hi).max(axis=0))    # rounding of the sums
        assert np.all(lo.min(axis=0) <= mn + eps) and np.all(hi.max(axis=0) >= mx - eps)
    # uniform time scaling: derivatives scale as 1/lambda^order
    s = pp.scaled(2.0)
    for order in range(4):
        np.testing.assert_allclose(s.max_abs(order)[0], pp.max_abs(order)[0] / 2.0 ** order, rtol=1e-12)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 31), m=st.integers(1, 60), deg=st.integers(0, 8), order=st.integers(0, 3),
       flat=st.booleans())
def test_extrema_by_branch_and_bound_are_every_piece_s(seed, m, deg, order, flat):
    """The extrema (a branch and bound on the pieces' Bernstein enclosures) against an independent brute force: numpy.roots on every piece and
    channel, the polynomial evaluated by numpy.polyval. Near-degenerate leading
    coefficients included (`flat`)."""
    rng = np.random.default_rng(seed)
    br = np.cumsum(np.r_[0.0, rng.uniform(0.01, 1.0, m)])
    c = rng.normal(size=(m, deg + 1, 2)) * rng.uniform(0.1, 10.0)
    if flat:
        c[:, -1] *= 1e-13
    pp = PiecewisePoly(br, c)
    mx, _, mn, _ = pp.extrema(order)
    best_hi, best_lo = np.full(2, -np.inf), np.full(2, np.inf)
    dt = np.diff(br)
    for i in range(m):
        for ch in range(2):
            p = np.polynomial.polynomial.Polynomial(c[i, :, ch]).deriv(order) if order <= deg else None
            vals = [0.0] if p is None else []
            if p is not None:
                cand = [0.0, 1.0]
                if p.degree() >= 2:
                    r = np.roots(p.deriv().coef[::-1])
                    cand += [x.real for x in r if abs(x.imag) < 1e-7 and 0 < x.real < 1]
                vals = [p(x) / dt[i] ** order for x in cand]
            best_hi[ch] = max(best_hi[ch], max(vals))
            best_lo[ch] = min(best_lo[ch], min(vals))
    scale = 1e-9 * (np.abs(best_hi) + np.abs(best_lo) + 1e-12)
    assert np.all(np.abs(mx - best_hi) <= scale) and np.all(np.abs(mn - best_lo) <= scale)


def test_time_map_boundary_conditions():
    k = time_map(4)
    d1 = np.polynomial.polynomial.polyder(k)
    d2 = np.polynomial.polynomial.polyder(d1)
    for tau, val in ((0.0, 0.0), (1.0, 4.0)):
        assert np.polynomial.polynomial.polyval(tau, k) == pytest.approx(val)
        assert np.polynomial.polynomial.polyval(tau, d1) == pytest.approx(0.0, abs=1e-12)
        assert np.polynomial.polynomial.polyval(tau, d2) == pytest.approx(0.0, abs=1e-12)
    tau = np.linspace(0, 1, 1001)
    assert np.all(np.diff(np.polynomial.polynomial.polyval(tau, k)) > 0)


def test_thesis_method(rig, dig):
    tr = plan(rig, dig, method="thesis")
    # the most critical utilisation ends at 1 (5.12)-(5.15)
    crit = max(max(d["utilisation"] ** (1 / o) for d in tr.utilisation[n].values())
               for n, o in (("velocity", 1), ("acceleration", 2), ("jerk", 3)))
    assert crit == pytest.approx(1.0, abs=1e-6)
    for hist in tr.info["iterations"]:
        assert abs(hist[-1]["factor"] - 1) < 1e-6
    # setpoints passed, static ends at rest
    np.testing.assert_allclose(tr.at_time(tr.setpoint_times), dig.pistons, atol=1e-9)
    static = [i for i, sp in enumerate(dig.setpoints) if sp.static]
    for order in (1, 2):
        assert np.max(np.abs(tr.at_time(tr.setpoint_times[static], order))) < 1e-9
    # an independent dense check of the limits
    for name, order in (("velocity", 1), ("acceleration", 2), ("jerk", 3)):
        assert np.all(dense_max(tr, order) <= getattr(dig.limits, name) * (1 + 1e-6))


def test_thesis_time_scaling_is_exact(rig, dig):
    """Halving the (active) velocity limit doubles every velocity-limited section."""
    slow = task_from_setpoints(rig, dig.setpoints, dig.limits.replace(velocity=dig.limits.velocity / 2,
                                                                      acceleration=dig.limits.acceleration * 10,
                                                                      jerk=dig.limits.jerk * 100))
    fast = task_from_setpoints(rig, dig.setpoints, dig.limits.replace(acceleration=dig.limits.acceleration * 10,
                                                                      jerk=dig.limits.jerk * 100))
    ts, tf = plan(rig, slow, method="thesis"), plan(rig, fast, method="thesis")
    assert ts.duration == pytest.approx(2 * tf.duration, rel=1e-9)
    assert tf.active["limit"] == "velocity"


def _random_task(rig, data, jerk_scale=1.0):
    from digtwin.trajectory.task import default_limits
    lim = default_limits(rig)
    n = data.draw(st.integers(3, 9), label="n")
    pts = []
    for i in range(n):
        u = data.draw(st.floats(0.1, 0.9), label=f"u{i}")
        v = data.draw(st.floats(0.1, 0.9), label=f"v{i}")
        xp = lim.position[0, 0] + u * (lim.position[0, 1] - lim.position[0, 0])
        xm = lim.position[1, 0] + v * (lim.position[1, 1] - lim.position[1, 0])
        pts.append(digtwin.forward(rig, xp, xm))
    kinds = ["static"] + [data.draw(st.sampled_from(["static", "dynamic"]), label=f"k{i}")
                          for i in range(1, n - 1)] + ["static"]
    dists = [np.hypot(pts[i][0] - pts[i - 1][0], pts[i][1] - pts[i - 1][1]) for i in range(1, n)]
    assume(min(dists) > 0.03)
    limits = lim.replace(jerk=lim.jerk * jerk_scale)
    return task_from_setpoints(rig, [(x, y, k) for (x, y), k in zip(pts, kinds)], limits)


@settings(max_examples=25, deadline=None)
@given(st.data())
def test_optimal_planner_on_random_tasks(rig, data):
    task = _random_task(rig, data)
    try:
        th = plan(rig, task, method="thesis")
    except PlanningError as exc:
        assume("overshoots" not in str(exc))     # not a valid task: its spline leaves the limits
        raise
    op = plan(rig, task, method="optimal")
    for name, order in (("velocity", 1), ("acceleration", 2), ("jerk", 3)):
        assert np.all(dense_max(op, order, 5000.0) <= getattr(task.limits, name) * (1 + 1e-6)), name
    np.testing.assert_allclose(op.at_time(op.setpoint_times), task.pistons, atol=1e-6)
    assert op.duration <= th.duration * (1 + 1e-9)


@settings(max_examples=10, deadline=None)
@given(st.data())
def test_optimal_planner_matches_toppra_without_jerk(rig, data):
    from digtwin.bench import toppra_duration
    task = _random_task(rig, data, jerk_scale=1e4)
    try:
        op = plan(rig, task, method="optimal")
    except PlanningError as exc:
        assume("overshoots" not in str(exc))
        raise
    d_tp, _ = toppra_duration(rig, task)
    assert op.duration <= d_tp * 1.02


def test_dig_task_optimal_beats_the_thesis_by_40_percent(rig, dig):
    th = plan(rig, dig, method="thesis")
    op = plan(rig, dig, method="optimal")
    assert op.duration <= 0.6 * th.duration


def test_straight_lines_in_cartesian_space(rig):
    task = task_from_setpoints(rig, [(0.80, -0.10, "static"), (0.95, -0.22, "dynamic", "line"),
                                     (1.05, -0.05, "static", "line")])
    tr = plan(rig, task, method="optimal")
    s = tr.sample(500.0)
    P = np.column_stack([s["x"], s["y"]])
    for a, b, (t0, t1) in ((0, 1, (0, tr.setpoint_times[1])), (1, 2, (tr.setpoint_times[1], tr.duration))):
        A = np.array([task.setpoints[a].x, task.setpoints[a].y])
        B = np.array([task.setpoints[b].x, task.setpoints[b].y])
        m = (s["t"] >= t0) & (s["t"] <= t1)
        d = B - A
        r = P[m] - A
        dist = np.abs(d[0] * r[:, 1] - d[1] * r[:, 0]) / np.linalg.norm(d)
        assert dist.max() < 1e-6
    with pytest.raises(ParameterError, match="spline"):
        plan(rig, task, method="thesis")


def test_planned_trajectory_runs_in_closed_loop(rig, dig):
    tr = plan(rig, dig, method="optimal")
    res = digtwin.simulate(rig, tr)
    assert res.t[-1] == pytest.approx(tr.duration, abs=2e-3)
    assert res.summary()["horizontal"]["max_error_mm"] < 60


@pytest.mark.parametrize("setpoints, err, words", [
    ([(0.75, 0.0, "static"), (2.0, 0.0, "static")], UnreachableError, ["setpoint 2", "x=2"]),
    ([(0.75, 0.0, "static")], ParameterError, ["at least 2"]),
    ([(0.75, 0.0, "static"), (0.75, 0.0, "static")], ParameterError, ["identical", "setpoints 1 and 2"]),
    ([(0.75, 0.0, "dynamic"), (0.9, -0.1, "static")], ParameterError, ["setpoint 1", "static"]),
    ([(0.75, 0.0, "static"), (0.9, -0.1, "dynamic")], ParameterError, ["setpoint 2", "static"]),
    ([(0.75, 0.0, "static"), (0.9, -0.1, "fast")], ParameterError, ["kind"]),
])
def test_bad_tasks(rig, setpoints, err, words):
    with pytest.raises(err) as info:
        task_from_setpoints(rig, setpoints)
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


@pytest.mark.parametrize("field, value", [("velocity", 0.0), ("jerk", -1.0), ("acceleration", np.nan)])
def test_bad_limits(rig, field, value):
    from digtwin.trajectory.task import default_limits
    lim = default_limits(rig)
    arr = getattr(lim, field).copy()
    arr[1] = value
    with pytest.raises(ParameterError, match=f"tilt.{field}"):
        task_from_setpoints(rig, [(0.75, 0.0, "static"), (0.9, -0.1, "static")], lim.replace(**{field: arr}))


@pytest.mark.parametrize("text, words", [
    ('[[setpoints]]\nx = 0.75\ny = 0\nkind = "static"\n[[setpoints]]\nx = 0.9\ny = -0.1\nkind = "static"\nspeed = 2\n',
     ["unknown task key", "speed"]),
    ('nme = "x"\n', ["unknown task key", "name"]),
    ('[limits.horizontal]\nvelocty = 0.1\n', ["velocity"]),
    ('[limits.boom]\nvelocity = 0.1\n', ["boom"]),
    ('[limits.tilt]\njerk = "fast"\n', ["jerk", "not a number"]),
    ('[[setpoints]]\nx = 0.75\nkind = "static"\n', ["lacks 'y'"]),
    ('x = [', ["not valid TOML"]),
])
def test_bad_task_files(rig, tmp_path, text, words):
    f = tmp_path / "task.toml"
    f.write_text(text)
    with pytest.raises(ParameterError) as info:
        digtwin.load_task(f, rig)
    for w in words:
        assert w in str(info.value), (w, str(info.value))


def test_task_file_units_and_limits(rig, tmp_path):
    f = tmp_path / "task.toml"
    f.write_text('[limits.horizontal]\nvelocity = { value = 30, unit = "mm/s" }\n'
                 '[[setpoints]]\nx = { value = 750, unit = "mm" }\ny = 0\nkind = "static"\n'
                 '[[setpoints]]\nx = 0.9\ny = -0.1\nkind = "static"\n')
    task = digtwin.load_task(f, rig)
    assert task.limits.velocity[0] == pytest.approx(0.03)
    assert task.setpoints[0].x == pytest.approx(0.75)


def test_plan_cli_outputs(tmp_path, capsys):
    from digtwin.cli import main
    from scipy.io import loadmat
    assert main(["plan", "--out", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["duration_s"] > 0 and "utilisation" in out and out["compute_time_s"] > 0
    ref = loadmat(tmp_path / "trajectory.mat")["ref"]
    assert ref.shape[1] == 3 and ref[-1, 0] == pytest.approx(out["duration_s"], abs=1e-3)
    j = json.loads((tmp_path / "trajectory.json").read_text())
    np.testing.assert_allclose(j["samples"]["xp"], ref[:, 1])
    assert (tmp_path / "profiles.png").exists() and (tmp_path / "path.png").exists()


def test_plan_cli_bad_task(tmp_path, capsys):
    from digtwin.cli import main
    f = tmp_path / "t.toml"
    f.write_text('[[setpoints]]\nx = 0.75\ny = 0\nkind = "static"\n[[setpoints]]\nx = 3\ny = 0\nkind = "static"\n')
    assert main(["plan", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "setpoint 2 (x=3" in err


@settings(max_examples=25, deadline=None)
@given(st.data())
def test_task_file_round_trip(rig, data):
    """task_to_dict writes what task_from_dict reads back to the same task (setpoints,
    kinds, paths, limits, end time), through TOML text."""
    import tomllib
    import tomli_w
    from digtwin.trajectory import Task, task_from_dict, task_to_dict
    task = _random_task(rig, data)
    paths = [data.draw(st.sampled_from(["spline", "line"]), label=f"p{i}") for i in range(len(task.setpoints))]
    blend = [0.0 if sp.static else data.draw(st.sampled_from([0.0, 0.005, 0.0123]), label=f"b{i}")
             for i, sp in enumerate(task.setpoints)]
    sps = [type(sp)(sp.x, sp.y, sp.static, p, b) for sp, p, b in zip(task.setpoints, paths, blend)]
    end = data.draw(st.one_of(st.none(), st.floats(1.0, 100.0)), label="end")
    task = Task(task.name, tuple(sps), task.limits.replace(velocity=task.limits.velocity * 0.7),
                task.pistons, end)
    back = task_from_dict(rig, tomllib.loads(tomli_w.dumps(task_to_dict(task))))
    assert back.setpoints == task.setpoints and back.end_time == task.end_time
    for f in ("position", "velocity", "acceleration", "jerk"):
        np.testing.assert_array_equal(getattr(back.limits, f), getattr(task.limits, f))


def test_task_file_round_trip_keeps_the_soil(rig):
    import tomllib
    import tomli_w
    from digtwin.tasks.dig import default_dig_task
    from digtwin.trajectory import task_from_dict, task_to_dict
    task = default_dig_task(rig)
    back = task_from_dict(rig, tomllib.loads(tomli_w.dumps(task_to_dict(task))))
    assert back.soil == task.soil and back.setpoints == task.setpoints


# ---------------------------------------------------------------- corners and blends
def _corner_task(rig, angle_deg, l1, l2, blend, start=(0.80, -0.05)):
    """Two straight lines meeting at a dynamic setpoint, turning by angle_deg."""
    a = np.array(start)
    u1 = np.array([1.0, 0.0])
    th = np.radians(angle_deg)
    u2 = np.array([np.cos(th), -np.sin(th)])
    c = a + l1 * u1
    b = c + l2 * u2
    return task_from_setpoints(rig, [(a[0], a[1], "static"), (c[0], c[1], "dynamic", "line", blend),
                                     (b[0], b[1], "static", "line")])


def _min_distance(traj, i, rate=10000.0):
    """An independent check of a blend: the end-effector sampled at 10 kHz by the
    trajectory's own sample() (forward kinematics), its least distance to setpoint i."""
    s = traj.sample(rate)
    sp = traj.task.setpoints[i]
    return float(np.min(np.hypot(s["x"] - sp.x, s["y"] - sp.y)))


def test_two_lines_at_an_angle_are_a_corner_passed_at_rest(rig):
    """The bug of issue 14: a joint between two straight lines was not a corner. Now it
    is one (passed at rest, exactly), and a collinear joint is not."""
    from digtwin.trajectory.path import section_path
    task = _corner_task(rig, 90.0, 0.2, 0.15, 0.0)
    tr = plan(rig, task)
    assert tr.info["stops_at_corners"] == [2] and tr.info["blends"] == []
    v = tr.at_time([tr.setpoint_times[1]], 1)[0]
    assert np.max(np.abs(v)) < 1e-9
    pts = np.array([[0.8, -0.05], [0.9, -0.05], [1.0, -0.05]])
    pis = np.array(digtwin.backward(rig, pts[:, 0], pts[:, 1])).T
    assert section_path(rig, pts, pis, ["line", "line"]).corners == ()


def test_a_blended_corner_stays_within_its_tolerance_and_is_smooth(rig):
    from digtwin.trajectory.path import section_path
    # 20 mm: at 10 mm the rounded right angle (5.508 s) is slower than stopping there
    # (5.465 s, each leg a double-S), so the planner stops, as it must
    task = _corner_task(rig, 90.0, 0.2, 0.2, 0.02)
    pts = np.array([[sp.x, sp.y] for sp in task.setpoints])
    path = section_path(rig, pts, task.pistons, ["line", "line"], [0.0, 0.02, 0.0])
    assert path.corners == ()
    tol, dev, k_in, k_out = path.blends[1]
    from digtwin.trajectory.path import BLEND_MARGIN
    assert tol == 0.02 and dev == pytest.approx(BLEND_MARGIN * 0.02, rel=1e-9)
    # C1 in k where the curve meets the lines (as the lines' own Hermite pieces are)
    for k in (k_in, k_out):
        for order in (0, 1):
            lo, hi = path.poly(np.array([k - 1e-9, k + 1e-9]), order)
            assert np.allclose(lo, hi, rtol=1e-6, atol=1e-8), (k, order)
    tr = plan(rig, task)
    (b,) = tr.info["blends"]
    assert b["rounded"] and b["deviation_m"] <= 0.02 + 1e-9
    d = _min_distance(tr, 1)
    assert 0.0194 <= d <= 0.02 + 1e-9                    # rounded, and by no more than allowed
    assert tr.info["stops_at_corners"] == []
    assert np.max(np.abs(tr.at_time([b["t_s"]], 1))) > 1e-3        # passed at speed
    stop = plan(rig, _corner_task(rig, 90.0, 0.2, 0.2, 0.0))
    assert tr.duration < stop.duration


@settings(max_examples=15, deadline=None)
@given(angle=st.floats(10.0, 160.0), l1=st.floats(0.06, 0.2), l2=st.floats(0.06, 0.18),
       blend=st.sampled_from([0.0005, 0.002, 0.005, 0.02, 0.05]))
def test_blends_on_random_corners(rig, angle, l1, l2, blend):
    """Random corners: every limit holds (checked at 10 kHz, apart from the planner's own
    exact check), the path passes the corner within its blend, and never slower than
    stopping there."""
    try:
        task = _corner_task(rig, angle, l1, l2, blend)
        stop = plan(rig, _corner_task(rig, angle, l1, l2, 0.0))
    except (UnreachableError, PlanningError) as exc:
        assume(False)                       # outside the workspace or the piston limits
        raise exc
    tr = plan(rig, task)
    for name, order in (("velocity", 1), ("acceleration", 2), ("jerk", 3)):
        assert np.all(dense_max(tr, order, 10000.0) <= getattr(task.limits, name) * (1 + 1e-6)), name
    assert _min_distance(tr, 1) <= blend + 1e-9
    assert tr.duration <= stop.duration * (1 + 1e-12)


def test_blend_in_task_files(rig, tmp_path):
    text = """
blend = "4 mm"
[[setpoints]]
x = 0.80
y = -0.05
kind = "static"
[[setpoints]]
x = 1.00
y = -0.05
kind = "dynamic"
path = "line"
[[setpoints]]
x = 1.00
y = -0.20
kind = "dynamic"
path = "line"
blend = { value = 12, unit = "mm" }
[[setpoints]]
x = 0.85
y = -0.20
kind = "static"
path = "line"
"""
    f = tmp_path / "t.toml"
    f.write_text(text)
    task = digtwin.load_task(str(f), rig)
    assert [sp.blend for sp in task.setpoints] == [0.0, 0.004, 0.012, 0.0]
    tr = plan(rig, task)
    assert [b["setpoint"] for b in tr.info["blends"]] == [2, 3] and [b["index"] for b in tr.info["blends"]] == [1, 2]
    assert all(b["deviation_m"] <= task.setpoints[b["index"]].blend + 1e-9 for b in tr.info["blends"])
    f.write_text(text.replace('kind = "static"\npath = "line"', 'kind = "static"\npath = "line"\nblend = 0.01'))
    with pytest.raises(ParameterError, match="static.*blend"):
        digtwin.load_task(str(f), rig)
    f.write_text(text.replace('"4 mm"', '"-4 mm"'))
    with pytest.raises(ParameterError, match="blend"):
        digtwin.load_task(str(f), rig)


def test_the_compiled_extrema_are_the_roots_extrema_on_a_planned_trajectory(rig):
    """The planner's verification (compiled branch and bound on Bernstein enclosures)
    against the independent path (companion-matrix roots of the next derivative) on the
    dig task's 1600 pieces of degree 9, every order: the same values to 1e-12."""
    from digtwin.tasks.dig import default_dig_task
    traj = digtwin.plan(rig, default_dig_task(rig))
    for order in range(4):
        a, b = traj.poly.extrema(order), traj.poly.extrema_by_roots(order)
        scale = np.max(np.abs(b[0])) + np.max(np.abs(b[2]))
        assert np.max(np.abs(a[0] - b[0])) <= 1e-12 * scale and np.max(np.abs(a[2] - b[2])) <= 1e-12 * scale


def test_fifty_setpoints_on_an_ellipse_plan_on_a_bounded_grid_near_toppra(rig, monkeypatch):
    """One rest-to-rest piece of 49 spline segments: the grid stops at
    MAX_GRID_PER_PIECE intervals (it was 4900, planned 5x slower and 1 % longer); the
    plan holds every limit (checked exactly) and is within 4 % of TOPP-RA's velocity +
    acceleration optimum, which has no jerk limit to meet."""
    pytest.importorskip("toppra")
    from digtwin.bench import ellipse_task, toppra_duration
    from digtwin.trajectory import optimal
    task = ellipse_task(rig)
    traj = digtwin.plan(rig, task)
    d_tp, _ = toppra_duration(rig, task)
    assert d_tp < traj.duration < 1.04 * d_tp
    # on 100 intervals a segment (4900, no cap) the plan is no shorter (7.64 s against 7.56 s)
    monkeypatch.setattr(optimal, "MAX_GRID_PER_PIECE", 10 ** 6)
    assert digtwin.plan(rig, task).duration >= traj.duration
