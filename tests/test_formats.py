"""Exports for the tools users have: a ROS 2 JointTrajectory, digtwin's own JSON as a
simulation reference."""

import json
from pathlib import Path

import numpy as np
import pytest

import digtwin
from digtwin.cli import main

yaml = pytest.importorskip("yaml")


def test_ros2_joint_trajectory_parses_back(tmp_path, capsys):
    assert main(["plan", "--format", "ros2", "--ros2-rate", "50", "--out", str(tmp_path / "p")]) == 0
    capsys.readouterr()
    msg = yaml.safe_load((tmp_path / "p" / "trajectory_ros2.yaml").read_text())
    assert set(msg) == {"header", "joint_names", "points"}
    assert msg["joint_names"] == ["horizontal_piston", "tilt_piston"]
    pts = msg["points"]
    t = np.array([p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in pts])
    assert np.all(np.diff(t) > 0) and np.diff(t)[:-1] == pytest.approx(0.02, abs=1e-9)
    rig = digtwin.load_rig()
    traj = digtwin.plan(rig, digtwin.load_task(tmp_path / "p" / "task.toml", rig))
    assert t[-1] == pytest.approx(traj.duration, abs=1e-9)
    x = traj.at_time(t, 0)
    v = traj.at_time(t, 1)
    a = traj.at_time(t, 2)
    for k, p in enumerate(pts):
        assert p["positions"] == pytest.approx(list(x[k]), abs=1e-9)
        assert p["velocities"] == pytest.approx(list(v[k]), abs=1e-9)
        assert p["accelerations"] == pytest.approx(list(a[k]), abs=1e-7)
        assert p["effort"] == []
    assert not (tmp_path / "p" / "trajectory.csv").exists(), "only the formats asked for"


def test_the_trajectory_json_is_a_reference(tmp_path, capsys):
    """digtwin simulate reads its own trajectory.json, to the same run as its CSV."""
    assert main(["plan", "--out", str(tmp_path / "p")]) == 0
    capsys.readouterr()
    runs = []
    for f in ("trajectory.json", "trajectory.csv"):
        assert main(["simulate", str(tmp_path / "p" / f), "--json"]) == 0
        runs.append(json.loads(capsys.readouterr().out)["summary"])
    assert runs[0]["tilt"]["max_error_mm"] == pytest.approx(runs[1]["tilt"]["max_error_mm"], rel=1e-6)
    (tmp_path / "bad.json").write_text('{"samples": {"t": [0, "a"]}}')
    assert main(["simulate", str(tmp_path / "bad.json")]) == 2
    assert "samples.t" in capsys.readouterr().err
