"""Design sweeps: the points, the rows against single runs, resuming, Dask (a local
cluster, a scheduler and workers as processes, a worker killed mid-sweep), an
interrupted sweep."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import digtwin
from digtwin.cli import main
from digtwin.io import read_rows_parquet
from digtwin.tasks.sweep import grid_points, lhs_points, run_chunk

CLI = Path(sys.executable).parent / "digtwin"
GRID = ["--set", "tilt.valve.nominal_flow=15:25:3", "--set", "masses.load_mass=0:4:2"]


def test_grid_and_latin_hypercube():
    pts = grid_points({"supply.pressure": [5e6, 6e6], "masses.load_mass": [0.0, 1.0, 2.0]})
    assert len(pts) == 6 and pts[0] == {"supply.pressure": 5e6, "masses.load_mass": 0.0}
    assert [p["masses.load_mass"] for p in pts[:3]] == [0.0, 1.0, 2.0]
    n = 40
    lhs = lhs_points({"supply.pressure": (5e6, 9e6), "limits.tilt.velocity": (0.05, 0.2)}, n, seed=4)
    for name, (lo, hi) in (("supply.pressure", (5e6, 9e6)), ("limits.tilt.velocity", (0.05, 0.2))):
        x = np.array([p[name] for p in lhs])
        strata = np.floor((x - lo) / (hi - lo) * n).astype(int)
        assert sorted(strata) == list(range(n)), "one point in each stratum"
    assert lhs == lhs_points({"supply.pressure": (5e6, 9e6), "limits.tilt.velocity": (0.05, 0.2)}, n, seed=4)
    with pytest.raises(digtwin.ParameterError):
        grid_points({"tilt.valve.nominal_flo": [1.0]})


def test_rows_are_the_single_runs_and_failures_are_rows():
    """A point's row is what planning and simulating that point alone gives; a point
    that cannot be planned is a row with its reason and no numbers."""
    import tomllib
    from importlib import resources
    from digtwin.control import FeedforwardController
    rig = digtwin.load_rig()
    tree = tomllib.loads(resources.files("digtwin").joinpath("data/dig_task.toml").read_text())
    pts = [(0, {"tilt.valve.nominal_flow": 25e-3 / 60, "masses.load_mass": 2.0}),
           (1, {"limits.horizontal.velocity": -1.0}),
           (2, {"limits.tilt.velocity": 0.05})]
    rows = run_chunk(rig, tree, pts)
    point = digtwin.load_rig(overrides={"tilt.valve.nominal_flow": "25 l/min", "masses.load_mass": 2.0})
    task = digtwin.trajectory.task.task_from_dict(point, tree)
    traj = digtwin.plan(point, task)
    sim = digtwin.simulate(point, traj, FeedforwardController())
    assert rows[0]["status"] == "ok" and rows[0]["cycle_time_s"] == traj.duration
    assert abs(rows[0]["max_error_m_m"] - np.max(np.abs(sim.error_m))) < 1e-12
    assert rows[0]["energy_J"] == pytest.approx(sim.energy_supply[-1] - sim.energy_supply[0], rel=1e-9)
    assert rows[1]["status"] == "failed" and "velocity" in rows[1]["reason"] and rows[1]["max_error_p_m"] is None
    assert rows[2]["status"] == "ok" and rows[2]["cycle_time_s"] > rows[0]["cycle_time_s"], "slower limit, slower plan"


def test_sweep_cli_writes_resumes_and_refuses_another_sweep(tmp_path, capsys):
    out = str(tmp_path / "s")
    assert main(["sweep", *GRID, "--out", out, "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["rows"] == 6 and s["computed"] == 6 and s["skipped"] == 0
    rows, meta = read_rows_parquet(tmp_path / "s" / "sweep.parquet")
    assert [r["point"] for r in rows] == list(range(6)) and all(r["status"] == "ok" for r in rows)
    assert meta["parameters"] == ["tilt.valve.nominal_flow", "masses.load_mass"]
    assert rows[-1]["tilt.valve.nominal_flow"] == pytest.approx(25e-3 / 60)      # l/min at the edge, SI inside
    assert main(["sweep", *GRID, "--out", out]) == 0
    assert "0 computed, 6 skipped" in capsys.readouterr().out
    assert main(["sweep", "--set", "masses.load_mass=0:1:2", "--out", out]) == 2
    assert "another sweep" in capsys.readouterr().err
    for f in ("sweep.png", "report.html", "sweep.json", "manifest.json"):
        assert (tmp_path / "s" / f).exists()
    from digtwin.outputset import verify
    assert verify(tmp_path / "s")["complete"]


def _serial(tmp_path, capsys, *extra):
    """The serial rows, from a process of their own (as the workers are)."""
    r = subprocess.run([str(CLI), "sweep", *GRID, *extra, "--out", str(tmp_path / "serial")], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return read_rows_parquet(tmp_path / "serial" / "sweep.parquet")[0]


def _same(a, b):
    assert [r["point"] for r in a] == [r["point"] for r in b]
    for x, y in zip(a, b):
        assert x["status"] == y["status"] == "ok"
        for k in ("max_error_p_m", "max_error_m_m", "rms_error_m_m", "cycle_time_s"):
            assert abs(x[k] - y[k]) <= 1e-12, k


def test_a_local_cluster_gives_the_serial_rows(tmp_path, capsys):
    pytest.importorskip("distributed")
    serial = _serial(tmp_path, capsys)
    assert main(["sweep", *GRID, "--workers", "2", "--chunk", "2", "--out", str(tmp_path / "dask")]) == 0
    capsys.readouterr()
    _same(read_rows_parquet(tmp_path / "dask" / "sweep.parquet")[0], serial)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(cmd, env=None):
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                            start_new_session=True)


def _wait_workers(address, n, timeout=60):
    from distributed import Client
    with Client(address, timeout=timeout) as c:
        c.wait_for_workers(n, timeout=timeout)


@pytest.mark.skipif(not CLI.exists(), reason="the digtwin command is not installed")
def test_a_scheduler_and_workers_as_processes_survive_a_killed_worker(tmp_path, capsys):
    """dask scheduler and two dask workers on 127.0.0.1 as processes: the sweep sent with
    --scheduler gives the serial rows; with one worker killed mid-sweep its chunks run
    again on the other, nothing lost or doubled."""
    pytest.importorskip("distributed")
    serial = _serial(tmp_path, capsys)
    bindir = Path(sys.executable).parent
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    procs = [_start([str(bindir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                     "--no-dashboard"], env)]
    try:
        time.sleep(1.0)
        workers = [_start([str(bindir / "dask"), "worker", address, "--nthreads", "1", "--nworkers", "1",
                           "--no-dashboard", "--no-nanny"], env) for _ in range(2)]
        procs += workers
        _wait_workers(address, 2)
        assert main(["sweep", *GRID, "--scheduler", address, "--chunk", "1", "--out", str(tmp_path / "remote")]) == 0
        capsys.readouterr()
        _same(read_rows_parquet(tmp_path / "remote" / "sweep.parquet")[0], serial)
        # a bigger sweep, and one worker killed while it runs
        big = ["--set", "tilt.valve.nominal_flow=12:30:30", "--set", "masses.load_mass=0:4:2"]
        p = subprocess.Popen([str(CLI), "sweep", *big, "--scheduler", address, "--chunk", "1", "--out",
                              str(tmp_path / "killed")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        partial = tmp_path / ".killed.sweep-rows.parquet"
        t0 = time.perf_counter()
        while not partial.exists() and time.perf_counter() - t0 < 120:      # the first rows are in
            time.sleep(0.05)
        os.killpg(workers[0].pid, signal.SIGKILL)
        killed_with = len(read_rows_parquet(partial)[0])
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        rows = read_rows_parquet(tmp_path / "killed" / "sweep.parquet")[0]
        assert not partial.exists(), "the rows of the sweep under way go once the set is in place"
        assert killed_with < 60, "the worker died mid-sweep"
        assert [r["point"] for r in rows] == list(range(60)) and all(r["status"] == "ok" for r in rows)
        r = subprocess.run([str(CLI), "sweep", *big, "--out", str(tmp_path / "killed_serial")], capture_output=True,
                           text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        _same(rows, read_rows_parquet(tmp_path / "killed_serial" / "sweep.parquet")[0])
    finally:
        for q in procs:
            try:
                os.killpg(q.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


@pytest.mark.skipif(not CLI.exists(), reason="the digtwin command is not installed")
def test_an_interrupted_sweep_keeps_its_complete_rows_and_resumes(tmp_path):
    cmd = [str(CLI), "sweep", "--set", "tilt.valve.nominal_flow=12:30:40", "--set", "masses.load_mass=0:3:2",
           "--chunk", "4", "--out", str(tmp_path / "s")]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    partial = tmp_path / ".s.sweep-rows.parquet"
    t0 = time.perf_counter()
    while not partial.exists() and time.perf_counter() - t0 < 120:
        time.sleep(0.2)
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    if p.returncode == 0:
        pytest.skip("the sweep finished before the interrupt")
    assert p.returncode == 130 and len(err.strip().splitlines()) == 1 and "resume" in err, err
    assert "Traceback" not in err
    assert not (tmp_path / "s").exists(), "the folder is left as it was (there was none): no half set"
    rows, _ = read_rows_parquet(partial)
    assert 0 < len(rows) < 80 and len({r["point"] for r in rows}) == len(rows)
    assert all(r["status"] == "ok" and r["max_error_m_m"] is not None for r in rows), "no partial row"
    done = len(rows)
    r2 = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r2.returncode == 0, r2.stderr
    assert f"{80 - done} computed, {done} skipped" in r2.stdout
    assert len(read_rows_parquet(tmp_path / "s" / "sweep.parquet")[0]) == 80 and not partial.exists()
    from digtwin.outputset import verify
    assert verify(tmp_path / "s")["complete"]
