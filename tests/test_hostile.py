"""The reliability contract: hostile inputs, interruptions and impossible physics.

Every case either gives a correct result or a one-line error (exit 2 from the CLI, a
digtwin error naming the argument from the API); an interrupted or failing command
leaves its output folder holding the complete previous set or the complete new one;
a load the supply cannot hold sinks, and the run says so.
"""

from __future__ import annotations

import errno
import json
import math
import os
import random
import shutil
import re
import signal
import stat
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import digtwin
import digtwin.tasks  # noqa: F401 - the API cases below reach it as digtwin.tasks
from digtwin.cli import main
from digtwin.errors import DigtwinError, PhysicsWarning
from digtwin.outputset import MANIFEST, OutputSet, verify
from digtwin.reference import Reference

CLI = Path(sys.executable).parent / "digtwin"


def _run(argv, capsys):
    code = main(argv)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def _one_line_error(code, err):
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("digtwin: error: "), err
    assert "internal error" not in err and "Traceback" not in err


def _no_strays(parent: Path):
    """No staging folders, old sets or temporary files beside or inside the sets."""
    for p in parent.rglob("*"):
        assert ".staging-" not in p.name and ".old-" not in p.name and not p.name.endswith(".tmp"), p


def _finite_outputs(folder: Path):
    """No NaN or inf in any CSV or JSON of a set."""
    for p in folder.iterdir():
        if p.suffix == ".csv":
            text = p.read_text(encoding="utf-8").lower()
            assert "nan" not in text and "inf" not in text, p
        if p.suffix == ".json":
            assert "NaN" not in p.read_text(encoding="utf-8") and "Infinity" not in p.read_text(encoding="utf-8"), p


# ---------------------------------------------------------------- output sets
def test_an_output_set_is_complete_and_listed(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, _ = _run(["plan", "--out", "out/p"], capsys)
    assert code == 0 and "out/p/trajectory.csv" in out and ".staging" not in out
    v = verify("out/p")
    assert v["complete"], v["reason"]
    names = {e["name"] for e in v["files"]}
    assert {"trajectory.csv", "trajectory.json", "plan.json", "path.png"} <= names
    man = json.loads(Path("out/p/manifest.json").read_text())
    assert man["command"].startswith("digtwin plan") and len(man["run_id"]) == 12
    # a user's own file in the folder survives a new run, listed as foreign
    Path("out/p/notes.txt").write_text("mine")
    assert _run(["plan", "--method", "thesis", "--out", "out/p"], capsys)[0] == 0
    v = verify("out/p")
    assert v["complete"] and Path("out/p/notes.txt").read_text() == "mine"
    assert "notes.txt" in json.loads(Path("out/p/manifest.json").read_text())["foreign"]
    _no_strays(tmp_path)
    _finite_outputs(Path("out/p"))


def test_a_tampered_set_is_not_complete(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _run(["demo", "--out", "d"], capsys)[0] == 0
    Path("d/rig_summary.json").write_text("{}")
    assert not verify("d")["complete"] and "differs" in verify("d")["reason"]
    Path("d/manifest.json").unlink()
    assert not verify("d")["complete"]


def test_a_failure_half_way_leaves_the_old_set(tmp_path, capsys, monkeypatch):
    """A full disk while the third file is written: exit 2, one line naming the file
    (as it would be named in the set), the old set untouched, nothing staged left."""
    monkeypatch.chdir(tmp_path)
    assert _run(["plan", "--out", "out/p"], capsys)[0] == 0
    before = {p.name: p.read_bytes() for p in Path("out/p").iterdir()}
    import digtwin.io as dio
    real = dio.write_json

    def full(path, obj):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))
    monkeypatch.setattr(dio, "write_json", full)
    code, _, err = _run(["plan", "--method", "thesis", "--out", "out/p"], capsys)
    _one_line_error(code, err)
    assert "out/p/trajectory.json" in err and "No space left" in err and "left as it was" in err
    assert {p.name: p.read_bytes() for p in Path("out/p").iterdir()} == before
    monkeypatch.setattr(dio, "write_json", real)
    _no_strays(tmp_path)


def test_folders_that_must_not_be_replaced_are_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("f").write_text("x")
    Path("tree/sub").mkdir(parents=True)
    for out in (".", "..", "f", "tree", ""):
        code, _, err = _run(["demo", "--out", out], capsys)
        _one_line_error(code, err)
    assert Path("f").read_text() == "x" and Path("tree/sub").is_dir()


def test_external_files_land_with_the_set(tmp_path, capsys, monkeypatch):
    """identify --write-rig is staged with the set; an error before the end writes neither."""
    monkeypatch.chdir(tmp_path)
    code, out, _ = _run(["identify", "flow", "--actuator", "tilt", "--simulate", "--out", "i",
                         "--write-rig", "ident.toml"], capsys)
    assert code == 0 and "ident.toml" in out and ".digtwin-" not in out
    assert digtwin.load_rig("ident.toml").tilt.valve.nominal_flow > 0
    assert verify("i")["complete"] and "ident.toml" in json.loads(Path("i/manifest.json").read_text())["external"]
    # identify keeps the experiments of earlier runs in its folder
    assert _run(["identify", "flow", "--actuator", "horizontal", "--simulate", "--out", "i"], capsys)[0] == 0
    names = {e["name"] for e in verify("i")["files"]}
    assert {"identify_flow_tilt.json", "identify_flow_horizontal.json"} <= names
    _no_strays(tmp_path)


def _interrupt(cmd, delay, sig, cwd, again=None):
    p = subprocess.Popen([str(CLI), *cmd], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    p.send_signal(sig)
    if again is not None:                    # a second signal before the first is answered
        time.sleep(again[1])
        p.send_signal(again[0])
    out, err = p.communicate(timeout=120)
    return p.returncode, out, err


@pytest.mark.skipif(not CLI.exists(), reason="the digtwin command is not installed")
def test_interrupted_runs_leave_the_old_set_or_the_new_one(tmp_path):
    """SIGINT and SIGTERM at random moments of real runs (seeded): exit 130 / 143 with one
    line, or 0 when the run had finished; the folder always verifies, as the old run's
    set or the new one's; nothing staged is left behind."""
    rng = random.Random(10)
    env_cmds = [["plan", "--out", "out/x"], ["plan", "--method", "thesis", "--out", "out/x"]]
    assert subprocess.run([str(CLI), *env_cmds[0]], cwd=tmp_path, capture_output=True).returncode == 0
    t0 = time.perf_counter()
    assert subprocess.run([str(CLI), *env_cmds[1]], cwd=tmp_path, capture_output=True).returncode == 0
    span = time.perf_counter() - t0
    for k in range(10):
        old = json.loads((tmp_path / "out/x" / MANIFEST).read_text())["run_id"]
        sig = (signal.SIGINT, signal.SIGTERM)[k % 2]
        again = (rng.choice((signal.SIGINT, signal.SIGTERM)), rng.uniform(0.0, 0.005)) if k >= 6 else None
        code, out, err = _interrupt(env_cmds[k % 2], rng.uniform(0.05, 1.1) * span, sig, tmp_path, again)
        assert "Traceback" not in err, err
        if code == 0:
            assert err.strip() == "" or "interrupted" in err
        else:
            # two signals pending at once (both held back during the swap) are delivered in
            # signal-number order, SIGINT first: either may be the one answered
            sigs = {sig} if again is None else {sig, again[0]}
            assert code in {{signal.SIGINT: 130, signal.SIGTERM: 143}[s] for s in sigs}, (code, err)
            assert f"({'SIGINT' if code == 130 else 'SIGTERM'})" in err, err
            assert len(err.strip().splitlines()) == 1 and "interrupted" in err, err
        v = verify(tmp_path / "out/x")
        assert v["complete"], v["reason"]
        if code != 0 and "left as it was" in err:
            assert v["run_id"] == old
        _no_strays(tmp_path)


def test_a_signal_answered_during_the_swap_reports_the_new_set(tmp_path, capsys, monkeypatch):
    """A signal that reached the process just before the swap has its Python handler run
    inside the held-back block (the mask holds back only what is yet to come): it must
    not cut the swap short, and the line must say the folder holds the new set (it had
    said 'left as it was' over a folder holding the new one)."""
    import digtwin.cli as cli
    import digtwin.outputset as outputset
    out = tmp_path / "x"
    assert main(["plan", "--method", "thesis", "--out", str(out)]) == 0
    assert "--method thesis" in json.loads((out / MANIFEST).read_text())["command"]
    real = outputset._exchange

    def exchange_with_a_signal(a, b):
        cli._on_signal(signal.SIGINT, None)           # the handler, run mid-swap
        return real(a, b)

    monkeypatch.setattr(outputset, "_exchange", exchange_with_a_signal)
    capsys.readouterr()
    assert main(["plan", "--out", str(out)]) == 130
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [f"digtwin: interrupted (SIGINT): {out} holds the complete new set"], err
    assert verify(out)["complete"]
    assert "--method" not in json.loads((out / MANIFEST).read_text())["command"]      # the new set
    _no_strays(tmp_path)


# ---------------------------------------------------------------- impossible physics
def test_a_load_the_supply_cannot_hold_sinks_and_is_reported(capsys):
    """10 t in the bucket (the rig's upper bound): the tilt needs 20x what 70 bar gives.
    The chambers stay above the cavitation floor, the load sinks to the end stop, the
    run is reported, not passed off as tracking."""
    rig = digtwin.load_rig(overrides={"masses.load_mass": 1e4})
    ref = Reference.step(rig, xp0=0.02, xm0=0.142, duration=3.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = digtwin.simulate(rig, ref)
    assert any(issubclass(w.category, PhysicsWarning) for w in caught)
    pcav = rig.supply.cavitation_pressure
    for k in ("p1_h", "p2_h", "p1_t", "p2_t"):
        assert getattr(r, k).min() >= pcav - 1.0, k          # 1 Pa: the floor holds
    assert r.xm[-1] < 0.01, "the tilt sinks to its end stop"
    s = r.summary()
    assert s["tilt"]["max_error_mm"] > 100
    assert s["cavitation_s"]["p2_t"] > 0 and s["valve_saturated_fraction"]["tilt"] > 0.9
    assert any("cannot hold" in w and "tilt" in w for w in s["warnings"])
    assert any("tilt chamber 2 cavitated" in w for w in s["warnings"])
    code, out, _ = _run(["simulate", "--step", "--set", "masses.load_mass=1e4"], capsys)
    assert code == 0 and "warning: the supply cannot hold the load" in out and "cavitated" in out


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(load=st.floats(0.0, 1e4), xp=st.floats(0.0, 0.4), xm=st.floats(0.0, 0.284))
def test_holding_check_flags_exactly_the_forces_beyond_the_supply(load, xp, xm):
    from digtwin.statics import holding_check, holding_force, static_forces
    rig = digtwin.load_rig()
    try:
        f = static_forces(rig, xp, xm, load)
    except digtwin.UnreachableError:
        return
    # the seed's areas and supply: 10.7 cm^2 and 13.5 cm^2 at 70 bar hold at most 7490 N and
    # 9450 N without leakage; the leaks make it 4369 N and 6801 N (the open valve feeds them)
    tight = digtwin.load_rig(overrides={"horizontal.cylinder.leakage": 0, "tilt.cylinder.leakage": 0})
    assert holding_force(tight, "horizontal") == pytest.approx(10.7e-4 * 70e5, rel=1e-3)
    assert holding_force(tight, "tilt") == pytest.approx(13.5e-4 * 70e5, rel=1e-3)
    assert holding_force(rig, "horizontal") == pytest.approx(4369, rel=1e-3)
    assert holding_force(rig, "tilt") == pytest.approx(6801, rel=1e-3)
    msgs = holding_check(rig, xp, xm, load)
    for name, force in zip(("horizontal", "tilt"), f):
        flagged = any(f"the {name} cylinder" in m for m in msgs)
        assert flagged == (abs(force) > holding_force(rig, name))


def test_the_default_dig_is_clean_and_a_heavy_one_is_not(capsys):
    from digtwin.tasks import run_dig
    rig = digtwin.load_rig()
    s = run_dig(rig).summary
    assert s["warnings"] == [] and max(s["valve_saturated_fraction"].values()) < 0.1
    heavy = run_dig(digtwin.load_rig(overrides={"masses.load_mass": 1e3})).summary
    assert any(w.startswith("the supply cannot hold the load: at setpoint") for w in heavy["warnings"])


# ---------------------------------------------------------------- the cases of the issue
@pytest.mark.parametrize("argv, words", [
    (["statics", "--xp", "0.02", "--xm", "0.14", "--load", "1e30"], ["--load", "1e+30", "10000"]),
    (["simulate", "--step", "--t-step", "nan"], ["--t-step", "nan"]),
    (["simulate", "--step", "--duration", "1e9"], ["budget", "--duration"]),
    (["identify", "frf", "--actuator", "tilt", "--simulate", "--snr", "-20"], ["--snr", "-20"]),
    (["linear", "--actuator", "tilt", "--set", "tilt.cylinder.dead_volume_1=0", "--xm", "0"], ["dead_volume_1", "no oil"]),
    (["robustness", "--seed", "-1"], ["--seed", "-1"]),
    (["kinematics", "forward", "--xp", "0.1,0.2", "--xm", "0.1,0.2,0.3"], ["xp", "xm", "shape"]),
])
def test_silent_results_of_the_issue_are_errors(argv, words, capsys):
    code, _, err = _run(argv, capsys)
    _one_line_error(code, err)
    for w in words:
        assert w in err, err


def test_bad_files_are_named(tmp_path, capsys):
    bad = {"bin.toml": bytes(range(256)), "u16.toml": 'name = "x"\n'.encode("utf-16"),
           "name.toml": b"name = {a=1}\n"}
    for n, data in bad.items():
        (tmp_path / n).write_bytes(data)
        code, _, err = _run(["rig", "show", "--rig", str(tmp_path / n)], capsys)
        _one_line_error(code, err)
        assert n in err
    (tmp_path / "ref.csv").write_bytes("t [s],xp [m],xm [m]\n0,0.02,0.142\n".encode("utf-16"))
    code, _, err = _run(["simulate", str(tmp_path / "ref.csv")], capsys)
    _one_line_error(code, err)
    assert "ref.csv" in err and "UTF-8" in err
    (tmp_path / "short.csv").write_text("t [s],xp [m],xm [m]\n0,0.02,0.142\n3e-6,0.02,0.142\n")
    code, _, err = _run(["simulate", str(tmp_path / "short.csv")], capsys)
    _one_line_error(code, err)
    assert "shorter than one controller period" in err
    if hasattr(os, "mkfifo"):
        os.mkfifo(tmp_path / "fifo.toml")
        code, _, err = _run(["rig", "show", "--rig", str(tmp_path / "fifo.toml")], capsys)
        _one_line_error(code, err)
        assert "not a regular file" in err


def test_robustness_marks_failed_runs(tmp_path, monkeypatch):
    """A run that fails is a row with status 'failed' and its reason, with empty cells
    where its errors would be: never a NaN row."""
    import csv
    from digtwin.tasks import robustness as rb
    mod = sys.modules["digtwin.simulate"]
    real = mod.simulate_batch

    def flaky(*a, **k):                   # the third sampled rig's run fails
        out = real(*a, **k)
        out["data"][2, 0], out["data"][2, 2:] = 2, np.nan
        out["status"][2], out["reasons"][2] = "non-finite state", "simulation failed at t = 1.0 s (non-finite state)"
        return out
    monkeypatch.setattr(mod, "simulate_batch", flaky)
    res = rb.run_robustness(digtwin.load_rig(), runs=3, seed=1)
    cols, rows = res.rows()
    from digtwin.io import write_rows_csv
    write_rows_csv(tmp_path / "runs.csv", cols, rows)
    got = list(csv.DictReader(open(tmp_path / "runs.csv", encoding="utf-8")))
    assert [r["status"] for r in got] == ["ok", "ok", "failed"]
    assert "non-finite" in got[2]["reason"] and got[2]["max_error_p"] == ""
    assert "nan" not in (tmp_path / "runs.csv").read_text().lower()


# ---------------------------------------------------------------- the Python API
def test_api_numbers_are_si_and_round_trip():
    rig = digtwin.load_rig()
    assert digtwin.load_rig(overrides=rig.values()) == rig
    assert digtwin.load_rig(overrides={"supply.pressure": 7e6}).supply.pressure == 7e6
    assert digtwin.load_rig(overrides={"supply.pressure": "70 bar"}).supply.pressure == pytest.approx(7e6)
    assert digtwin.load_rig(overrides={"supply.pressure": np.float32(6e6)}).supply.pressure == pytest.approx(6e6)
    assert digtwin.load_rig(overrides={"masses.load_mass": np.int64(3)}).masses.load_mass == 3.0
    # the command line keeps the edge units of 'rig show'
    from digtwin.cli._common import _rig
    assert _rig(digtwin.cli.build_parser().parse_args(
        ["rig", "show", "--set", "supply.pressure=60"])).supply.pressure == pytest.approx(6e6)


@pytest.mark.parametrize("call, words", [
    (lambda r: digtwin.load_rig(3), ["path", "3"]),
    (lambda r: digtwin.load_rig(overrides=[1]), ["overrides", "mapping"]),
    (lambda r: digtwin.simulate(r, Reference.step(r, xp0=0.02, xm0=0.142, duration=0.5), rtol=0), ["rtol", "0"]),
    (lambda r: digtwin.plan(r, None), ["task", "None"]),
    (lambda r: digtwin.plan(None, None), ["rig", "None"]),
    (lambda r: digtwin.task_from_setpoints(r, [(0.75, 0.0, "static"), (0.9, -0.1, "static")],
                                           limits={"velocity": 1}), ["limits"]),
    (lambda r: digtwin.task_from_setpoints(r, [(0.75, None, "static"), (0.9, -0.1, "static")]), ["setpoint 1 y", "None"]),
    (lambda r: digtwin.dynamic_masses(r, 0.2, 0.142, -500), ["load_mass", "-500"]),
    (lambda r: digtwin.static_forces(r, 0.2, 0.142, float("nan")), ["load_mass", "nan"]),
    (lambda r: digtwin.forward(r, "a", 0.1), ["xp", "'a'"]),
    (lambda r: digtwin.forward(r, [0.1, 0.2], [0.1, 0.2, 0.1]), ["shape"]),
    (lambda r: Reference.step(r, xp0=0.02, xm0=0.142, t_step=float("nan")), ["t_step", "nan"]),
    (lambda r: Reference.step(r, xp0=0.02, xm0=0.142, duration=1e9), ["budget"]),
    (lambda r: digtwin.workspace("rig"), ["rig"]),
])
def test_api_bad_arguments_raise_digtwin_errors(call, words):
    rig = digtwin.load_rig()
    with pytest.raises(DigtwinError) as info:
        call(rig)
    assert isinstance(info.value, (ValueError, TypeError))
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


_VALUE = st.one_of(st.none(), st.booleans(), st.integers(-10 ** 12, 10 ** 12),
                   st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
                   st.lists(st.floats(-1, 1), max_size=3))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(["supply.pressure", "masses.load_mass", "tilt.valve.nominal_flow",
                             "horizontal.friction.law", "controller.sample_time", "geometry.beam_length"]),
       value=_VALUE)
def test_api_rig_overrides_either_load_or_say_why(name, value):
    try:
        r = digtwin.load_rig(overrides={name: value})
    except DigtwinError as exc:
        assert name in str(exc) or "start pose" in str(exc)
        return
    v = r.get(name)
    assert isinstance(v, str) or math.isfinite(v)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(xp=_VALUE, xm=_VALUE, load=st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)))
def test_api_statics_either_finite_or_a_digtwin_error(xp, xm, load):
    rig = digtwin.load_rig()
    try:
        f = digtwin.static_forces(rig, xp, xm, load)
    except DigtwinError:
        return
    assert np.all(np.isfinite(f))


# ---------------------------------------------------------------- generated CLI input
_TEXT = st.one_of(st.sampled_from(["nan", "inf", "-inf", "-1", "0", "1e308", "1e-308", "", " ", "1,2,3",
                                   "20 mm", "20 furlong", "0x10", "1e", "--", "\x00", "é", "3 bar",
                                   "0.02,0.1", "1e9", "-0"]),
                  st.text(max_size=6))
_OPTIONS = [
    (["kinematics", "forward", "--xm", "0.1", "--xp"], None),
    (["kinematics", "backward", "--y", "0", "--x"], None),
    (["statics", "--xp", "0.2", "--xm", "0.14", "--load"], None),
    (["rig", "show", "--set"], "supply.pressure="),
    (["rig", "show", "--set"], "masses.load_mass="),
    (["rig", "show", "--set"], "horizontal.friction.law="),
    (["linear", "--actuator", "tilt", "--xm"], None),
    (["simulate", "--step", "--duration", "0.05", "--t-step"], None),
    (["simulate", "--step", "--t-step", "0", "--duration"], None),
    (["simulate", "--step", "--duration", "0.05", "--sample-time"], None),
    (["simulate", "--step", "--duration", "0.05", "--to"], None),
    (["robustness", "--runs"], None),
    (["identify", "flow", "--actuator", "tilt", "--simulate", "--snr"], None),
]


@settings(max_examples=int(os.environ.get("DIGTWIN_HOSTILE_EXAMPLES", "80")), deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(k=st.integers(0, len(_OPTIONS) - 1), text=_TEXT)
def test_generated_cli_input_is_a_result_or_one_line(k, text, capsys, monkeypatch, tmp_path):
    argv, prefix = _OPTIONS[k]
    value = (prefix or "") + text
    if argv[0] == "robustness":               # keep it quick: a huge --runs is fine, but slow
        try:
            if int(text) >= 1:
                return
        except ValueError:
            pass
    if argv[0] == "simulate" and "--duration" == argv[-1]:
        try:
            if float(text.split()[0]) > 0.2:
                return
        except (ValueError, IndexError):
            pass
    code, out, err = _run([*argv, value], capsys)
    assert "internal error" not in err and "Traceback" not in err
    if code == 0:
        assert "nan" not in out.lower().replace("nan_", "") and " inf" not in out
    else:
        assert code == 2 and len(err.strip().splitlines()) == 1, err


# ---------------------------------------------------------------- a fresh hostile corpus's finds
def test_a_fresh_corpus_finds_one_line_answers(tmp_path, capsys):
    """Cases a fresh hostile tester found (written apart from the package): each is now
    one line naming what is wrong."""
    (tmp_path / "fake.mat").write_text("not MATLAB")
    (tmp_path / "deep.toml").write_text("x = " + "[" * 20000 + "]" * 20000 + "\n")
    import pyarrow as pa
    import pyarrow.parquet as pq
    pq.write_table(pa.table({"t": [[0.0], [1.0]], "xp": [0.02, 0.02], "xm": [0.142, 0.142]}), tmp_path / "list.parquet")
    lim = tmp_path / "fast.toml"
    lim.write_text('[limits.horizontal]\nvelocity = { value = 100, unit = "m/s" }\n[[setpoints]]\nx = 0.75\ny = 0.0\n'
                   'kind = "static"\n[[setpoints]]\nx = 0.8\ny = -0.1\nkind = "static"\n')
    jerk = tmp_path / "jerk.toml"
    jerk.write_text(lim.read_text().replace('velocity = { value = 100, unit = "m/s" }',
                                            'jerk = { value = 1e-6, unit = "m/s^3" }'))
    flow = tmp_path / "flow.csv"
    flow.write_text("t [s],x [m],dp [bar]\n" + "".join(f"{0.01 * i},{0.1 + 0.0005 * i},80\n" for i in range(200)))
    cases = [
        (["simulate", str(tmp_path / "fake.mat")], ["fake.mat", "MATLAB"]),
        (["rig", "show", "--rig", str(tmp_path / "deep.toml")], ["nests too deeply"]),
        (["simulate", str(tmp_path / "list.parquet")], ["list.parquet", "'t'", "not a column of numbers"]),
        (["plan", str(lim)], ["horizontal.velocity", "out of range"]),
        (["plan", str(jerk)], ["horizontal.jerk", "out of range"]),
        (["simulate", "--step", "--duration", "2", "--sample-time", "1e-9"], ["--sample-time", "1e-05"]),
        (["identify", "flow", "--actuator", "tilt", "--from-csv", str(flow)], ["80 bar", "supply"]),
        (["identify", "flow", "--actuator", "horizontal", "--simulate", "--set", "masses.load_mass=10000"],
         ["the supply cannot hold the load", "lower masses.load_mass"]),
        (["identify", "frf", "--actuator", "tilt", "--simulate", "--at", "0,0"], ["--at 0,0", "end stop"]),
    ]
    for argv, words in cases:
        code, _, err = _run(argv, capsys)
        _one_line_error(code, err)
        for w in words:
            assert w in err, (argv, err)
    # a 0.7 ms controller (no divisor of 1 ms) is recorded at its own rate: a run, not an error
    code, out, err = _run(["simulate", "--step", "--to", "0.03,0.142", "--duration", "0.3", "--t-step", "0.1",
                           "--sample-time", "0.0007"], capsys)
    assert code == 0 and "output samples" not in out, (out, err)
    code, out, _ = _run(["kinematics", "backward", "--x", "0.9", "--y=-0.2,-0.1,0"], capsys)
    assert code == 0 and out.count("L = (0.9000") == 3, "every point printed"
    code, out, _ = _run(["linear", "--actuator", "tilt", "--set", "masses.load_mass=5000", "--json"], capsys)
    assert code == 0 and any("cannot hold" in w for w in json.loads(out)["warnings"])


@pytest.mark.parametrize("call, words", [
    (lambda r, tr: r.get(None), ["name", "None"]),
    (lambda r, tr: digtwin.start_pose(None), ["rig", "None"]),
    (lambda r, tr: digtwin.load_rig(overrides={"masses.load_mass": 10 ** 400}), ["masses.load_mass", "too large"]),
    (lambda r, tr: digtwin.plan(r, digtwin.tasks.default_dig_task(r), bogus=1), ["bogus"]),
    (lambda r, tr: tr.at_time(np.nan), ["t = nan", "outside"]),
    (lambda r, tr: tr.at_time(1.0, 1.5), ["order"]),
    (lambda r, tr: digtwin.simulate(r, tr, soil="clay"), ["soil", "clay"]),
    (lambda r, tr: digtwin.simulate(r, tr, initial="start"), ["initial"]),
    (lambda r, tr: digtwin.forward(r, np.array([0.1 + 0.5j]), 0.1), ["complex"]),
    (lambda r, tr: digtwin.natural_frequency(digtwin.load_rig(overrides={"tilt.cylinder.dead_volume_1": 0}),
                                             "tilt", 0.2, 0.0), ["no oil"]),
])
def test_a_fresh_corpus_api_cases(call, words):
    rig = digtwin.load_rig()
    traj = digtwin.plan(rig, digtwin.tasks.default_dig_task(rig))
    with pytest.raises(DigtwinError) as info:
        call(rig, traj)
    for w in words:
        assert w in str(info.value), str(info.value)


def test_api_strings_carry_units_everywhere():
    rig = digtwin.load_rig()
    assert digtwin.forward(rig, "20 mm", "142 mm") == pytest.approx(digtwin.forward(rig, 0.02, 0.142))
    assert digtwin.static_forces(rig, 0.2, 0.142, "2 kg") == pytest.approx(digtwin.static_forces(rig, 0.2, 0.142, 2.0))
    task = digtwin.task_from_setpoints(rig, [{"x": "750 mm", "y": 0, "kind": "static"},
                                             {"x": 0.8, "y": "-100 mm", "kind": "static"}])
    assert task.setpoints[0].x == pytest.approx(0.75) and task.setpoints[1].y == pytest.approx(-0.1)


def test_identification_records_are_held_to_the_budget_and_a_wild_delay_is_named(tmp_path, capsys, monkeypatch):
    # a record that would not fit the budget once read: named with its size, before reading
    rec = tmp_path / "frf_tilt.csv"
    rows = np.column_stack([np.arange(4000) * 2e-3, np.zeros(4000), np.zeros(4000), np.zeros(4000)])
    np.savetxt(rec, rows, delimiter=",", header="t [s],w [A],u [A],y [m]", comments="")
    monkeypatch.setenv("DIGTWIN_MEMORY_BUDGET", "16 KiB")
    code, _, err = _run(["identify", "frf", "--actuator", "tilt", "--from-csv", str(rec)], capsys)
    _one_line_error(code, err)
    assert "frf_tilt.csv" in err and "DIGTWIN_MEMORY_BUDGET" in err
    from digtwin.identify.workflow import check_record
    with pytest.raises(DigtwinError, match="budget"):
        check_record("frf", {c: np.zeros(4000) for c in ("t", "w", "u", "y")})
    monkeypatch.delenv("DIGTWIN_MEMORY_BUDGET")
    # a declared loop delay of half a second: the fit cannot converge, said without a NaN
    code, _, err = _run(["identify", "frf", "--actuator", "tilt", "--simulate", "--delay", "0.5"], capsys)
    _one_line_error(code, err)
    assert "500 ms" in err and "nan" not in err.lower()


# ---------------------------------------------------------------- the second corpus's finds
def test_python_dash_m_holds_signals_from_its_first_instant(tmp_path):
    """`python -m digtwin` imports the package before its __main__: a signal while it
    imports is one line and exit 130 / 143 too (it was a traceback, or a bare -15).
    Before the interpreter has started runpy no package code runs at all ("Could not
    import runpy module"): the signals come after the interpreter's own start-up,
    measured in the same run (a loaded machine takes longer than 50 ms)."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import runpy"], check=True)
    bare = time.perf_counter() - t0
    for delay in (max(0.05, 2 * bare), max(0.2, 4 * bare)):
        for sig in (signal.SIGINT, signal.SIGTERM):
            p = subprocess.Popen([sys.executable, "-m", "digtwin", "plan", "--out", "out/x"], cwd=tmp_path,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            time.sleep(delay)
            p.send_signal(sig)
            _, err = p.communicate(timeout=120)
            if p.returncode == 0:
                continue                    # (a fast machine: the run had finished)
            assert p.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}[sig], (p.returncode, err)
            assert len(err.strip().splitlines()) == 1 and "interrupted" in err, err
            _no_strays(tmp_path)


def test_api_arguments_of_the_second_corpus_are_named(tmp_path):
    import digtwin.identify as I
    import digtwin.io as io
    import digtwin.linear as L
    import digtwin.outputset as O
    import digtwin.units as U
    from digtwin.control import FeedforwardController, make_controller
    from digtwin.tasks import default_dig_task, run_dig
    R = digtwin.load_rig()
    ref = Reference.step(R, xp0=0.02, xm0=0.142, xp1=0.1, xm1=0.2, t_step=0.1, duration=0.3)
    cases = [
        (lambda: digtwin.workspace(R, n=0), "n"), (lambda: digtwin.workspace(R, n=2.5), "n"),
        (lambda: digtwin.workspace(R, limits=(0.3, 0.1, 0, 0.2)), "limits"),
        (lambda: digtwin.workspace(R, limits=(0, 0.4)), "limits"),
        (lambda: digtwin.workspace(R).contains("a", 0.0), "x"),
        (lambda: digtwin.simulate(R, ref, output_rate=0.1), "output_rate"),
        (lambda: digtwin.simulate(R, ref, integrator="scipy", method="Magic"), "method"),
        (lambda: digtwin.simulate(R, ref, state_scale="x"), "state_scale"),
        (lambda: I.frf_experiment(R, "tilt", snr_db=np.nan), "snr_db"),
        (lambda: I.frf_experiment(R, "tilt", snr_db=-60), "snr_db"),
        (lambda: I.frf_experiment(R, "tilt", settle=-1), "settle"),
        (lambda: I.frf_experiment(R, "tilt", seed=-1), "seed"),
        (lambda: L.transfer_model(R, "tilt", velocity=np.nan), "velocity"),
        (lambda: L.transfer_model(R, "tilt", velocity=1e3), "velocity"),
        (lambda: L.linearise(R, xp="x"), "xp"), (lambda: L.linearise(None), "rig"),
        (lambda: digtwin.load_task(str(tmp_path / "t.toml"), rig="rig"), "rig"),
        (lambda: run_dig(None), "rig"), (lambda: default_dig_task("rig"), "rig"),
        (lambda: FeedforwardController(model="x"), "model"),
        (lambda: make_controller("p", bogus=1), "bogus"),
        (lambda: Reference.point_to_point(R, [(0.02,), (0.3, 0.2)], [1]), "pistons"),
        (lambda: I.identify_flow(R, {}, "tilt"), "column"), (lambda: I.identify_flow(R, None, "tilt"), "data"),
        (lambda: I.identify_frf(R, "frf.csv", "tilt"), "data"),
        (lambda: O.verify(None), "folder"), (lambda: io.read_columns(None), "path"),
        (lambda: U.to_si("70", "bar"), "value"), (lambda: U.to_si(70, None), "unit"),
        (lambda: U.parse_quantity(70), "text"),
    ]
    (tmp_path / "t.toml").write_text((Path(digtwin.__file__).parent / "data" / "dig_task.toml").read_text())
    for fn, word in cases:
        with pytest.raises(DigtwinError, match=word):
            fn()
    with pytest.raises(ValueError, match="finite"):
        U.parse_quantity("nan bar")
    with pytest.raises(ValueError, match="finite"):
        U.parse_quantity("1e999 bar")


def test_a_record_beyond_the_stroke_is_refused(tmp_path, capsys, monkeypatch):
    """A flow record 5 m out on a 0.284 m stroke (mm written as m) gave a flow gain with a
    zero-width interval; now refused, naming the column, its range and the stroke."""
    t = np.arange(0.0, 1.0, 1e-3)
    rows = np.column_stack([t, 5.0 + 0.1 * t, np.full(t.size, 1e5)])
    f = tmp_path / "flow.csv"
    np.savetxt(f, rows, delimiter=",", header="t [s],x [m],dp [Pa]", comments="")
    code, _, err = _run(["identify", "flow", "--actuator", "tilt", "--from-csv", str(f)], capsys)
    _one_line_error(code, err)
    assert "column x" in err and "284" in err and "stroke" in err
    monkeypatch.setenv("DIGTWIN_MEMORY_BUDGET", "2 GiB GiB")
    code, _, err = _run(["simulate", "--step", "--duration", "1"], capsys)
    _one_line_error(code, err)
    assert "DIGTWIN_MEMORY_BUDGET" in err


# ---------------------------------------------------------------- the third corpus's finds
def test_third_corpus_blends_plan_and_arguments_are_named(tmp_path, capsys):
    """A valid blended zigzag that the planner's own check refused (its timed trajectory
    left the blend by a hair) plans, within its blends; API and CLI arguments it found
    unchecked are named."""
    import sys as _sys
    import digtwin.identify as I
    import digtwin.linear as L
    import digtwin.trajectory as T
    from digtwin.tasks import default_dig_task, run_dig
    S = _sys.modules["digtwin.simulate"]
    R = digtwin.load_rig()
    task = digtwin.task_from_setpoints(R, [(0.80, 0.0, "static"), (0.82, -0.10, "dynamic", "line", 0.005),
                                           (0.84, -0.05, "dynamic", "line", 0.005), (0.86, -0.10, "static", "line")])
    tr = digtwin.plan(R, task)
    assert all(b["deviation_m"] <= 0.005 + 1e-9 for b in tr.info["blends"])
    ref = Reference.step(R, xp0=0.02, xm0=0.142, xp1=0.1, xm1=0.2, t_step=0.1, duration=0.2)
    cases = [(lambda: S.simulate_batch(R, ref), "rigs"), (lambda: S.simulate_batch([R], ref, chunk_s=np.nan), "chunk_s"),
             (lambda: S.simulate_batch([R], ref, initial=[1, 2, 3]), "initial"),
             (lambda: run_dig(R, progress=5), "progress"), (lambda: run_dig(R, planner="fast"), "planner"),
             (lambda: T.check_trajectory(tr, tol=float("nan")), "tol"), (lambda: T.task_to_dict(None), "task"),
             (lambda: L.linearise_along(R, None), "result"),
             (lambda: L.linearise_along(R, digtwin.simulate(R, ref), every=1e-12), "budget"),
             (lambda: L.transfer_model(R, "tilt", spool=float("nan")), "spool"),
             (lambda: I.velocity_runs(R, "tilt", speeds=[0.0]), "speeds"),
             (lambda: I.velocity_runs(R, "tilt", travel=5.0), "travel"),
             (lambda: I.breakaway_runs(R, "tilt", pairs=1, tau=0), "tau"),
             (lambda: I.frf_experiment(R, "tilt", duration=5, pose=(5, 5)), "pose"),
             (lambda: I.identify_friction(R, {"t": [], "x": [], "v_ref": [], "dp": []}, "tilt"), "samples")]
    for fn, word in cases:
        with pytest.raises(DigtwinError, match=word):
            fn()
    for argv, word in ((["simulate", "--step", "--to", "0.5,0.1"], "--to"),
                       (["simulate", "--step", "--sample-time", "9e-6"], "--sample-time"),
                       (["simulate", "--step", "--t-step", "0", "--duration", "1e-4"], "--duration"),
                       (["dig", "--sensor-noise", "--formulation", "thesis"], "--sensor-noise")):
        code, _, err = _run(argv, capsys)
        _one_line_error(code, err)
        assert word in err, err


def test_fourth_corpus_output_sets_records_and_sweeps(tmp_path, capsys, monkeypatch):
    """The fourth fresh corpus's finds: a symlinked --out folder keeps its link and gets
    the new set where it points; a .mat record's units as a struct, a CSV with a UTF-8
    byte-order mark; a sweep's conflicting options, its size and its hand-edited rows;
    a pose the supply cannot hold named by statics."""
    from scipy.io import savemat
    monkeypatch.chdir(tmp_path)
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    for _ in range(2):
        assert _run(["plan", "--method", "thesis", "--out", "link"], capsys)[0] == 0
    assert (tmp_path / "link").is_symlink() and verify(tmp_path / "real")["complete"]
    _no_strays(tmp_path)
    # a .mat record with its units as a struct, in bar: the same flow gain as in SI
    import digtwin.identify as I
    R = digtwin.load_rig()
    rec = I.full_opening_run(R, "tilt", seed=1)
    si = I.identify_flow(R, rec, "tilt")["nominal_flow_m3_s"]
    savemat(tmp_path / "f.mat", {"rec": {"t": rec["t"], "x": rec["x"], "dp": rec["dp"] / 1e5,
                                         "units": {"t": "s", "x": "m", "dp": "bar"}}})
    code, out, err = _run(["identify", "flow", "--actuator", "tilt", "--from", "f.mat", "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["nominal_flow_m3_s"] == pytest.approx(si, rel=1e-9)
    (tmp_path / "b.csv").write_bytes(b"\xef\xbb\xbft [s],xp [m],xm [m]\n0,0.02,0.142\n1,0.03,0.142\n")
    assert _run(["simulate", "b.csv", "--out", "sim"], capsys)[0] == 0
    for argv, word in ((["sweep", "--set", "masses.load_mass=0:4:2", "--set", "masses.load_mass=3"], "twice"),
                       (["sweep", "--lhs", "3", "--range", "masses.load_mass=0:1", "--range", "masses.load_mass=1:2"],
                        "twice"),
                       (["sweep", "--set", "masses.load_mass=0:4:100000000000"], "N ="),
                       (["sweep", "--set", "masses.load_mass=0:4:1000", "--set", "supply.pressure=60:80:1001"],
                        "grid has"),
                       (["statics", "--xp", "0.4000001", "--xm", "0.1"], "0.4000001"),
                       # a grid or a range past a parameter's range: refused before anything runs
                       (["sweep", "--set", "masses.load_mass=0:2e4:3"], "out of range"),
                       (["sweep", "--lhs", "3", "--range", "limits.tilt.velocity=0:0.1"], "above zero"),
                       # a virtual record's hold is its controller's (a measured record's 1 s hold:
                       # "Nyquist", in the twenty-fourth corpus's test)
                       (["identify", "frf", "--simulate", "--actuator", "tilt", "--hold", "1", "--out", "f"],
                        "--hold 1 with --simulate")):
        code, _, err = _run(argv, capsys)
        _one_line_error(code, err)
        assert word in err, err
    code, out, err = _run(["statics", "--xp", "0.2", "--xm", "0.1", "--load", "5000"], capsys)
    assert code == 0 and "supply cannot hold" in out, out
    # a sweep resumed on rows edited by hand computes them again
    import pyarrow.parquet as pq
    grid = ["sweep", "--set", "masses.load_mass=0:2:3", "--out", "sw"]
    assert _run(grid, capsys)[0] == 0
    table = pq.read_table(tmp_path / "sw" / "sweep.parquet")
    rows = table.to_pylist()
    rows[0]["max_error_p_m"] = float("nan")
    rows[1]["masses.load_mass"] = 1234.5
    import pyarrow as pa
    pq.write_table(pa.Table.from_pylist(rows, schema=table.schema), tmp_path / "sw" / "sweep.parquet")
    code, out, err = _run(grid, capsys)
    assert code == 0, err
    assert "2 row(s) of the earlier run" in out and "2 computed" in out, out
    fresh = pq.read_table(tmp_path / "sw" / "sweep.parquet").to_pylist()
    assert [r["masses.load_mass"] for r in fresh] == [0.0, 1.0, 2.0]
    assert all(math.isfinite(r["max_error_p_m"]) for r in fresh)
    pq.write_table(table.drop(["point"]), tmp_path / "sw" / "sweep.parquet")
    code, _, err = _run(grid, capsys)
    _one_line_error(code, err)
    assert "'point'" in err, err


def test_fourth_corpus_api_arguments_are_named(tmp_path):
    """The learning API, learned feedforwards, the FMU export, units and names the fourth
    corpus found unchecked: a digtwin error naming the argument, not a wrong answer or
    an error from inside."""
    from digtwin import learning as LN
    from digtwin import units
    from digtwin.control import FeedforwardController, LearnedFeedforward
    from digtwin.fmu import export_fmu, fmu_variable_name
    from digtwin.io import write_learned
    R = digtwin.load_rig()
    d = LN.design_ilc(R)
    u = np.zeros((200, 2))
    e = np.full((200, 2), 1e-3)
    nan_e = e.copy()
    nan_e[5, 0] = np.nan
    (tmp_path / "d.fmu").mkdir()
    cases = [(lambda: LN.design_ilc(None), "rig"), (lambda: LN.design_ilc(R, bound_fraction=-1), "bound_fraction"),
             (lambda: LN.design_ilc(R, max_cutoff_hz=-4), "max_cutoff_hz"),
             (lambda: LN.design_ilc(R, max_cutoff_hz=None), "max_cutoff_hz"),
             (lambda: LN.design_ilc(R, gamma="0.7x"), "gamma"),
             (lambda: LN.ilc_update(d, u, nan_e, 1e-3), "not finite"), (lambda: LN.ilc_update(d, u, e, 0), "dt"),
             (lambda: LN.ilc_update(None, u, e, 1e-3), "design"),
             (lambda: LN.ilc_update(d, u[:5], e[:5], 1e-3), "samples"),
             (lambda: LN.zero_phase_lowpass([1.0, np.nan] * 50, 2.0, 1000.0), "finite"),
             (lambda: LN.zero_phase_lowpass(np.ones(100), 2.0, 1000.0, order=0), "order"),
             (lambda: LN.zero_phase_lowpass("abc", 2.0, 1000.0), "x"),
             (lambda: LN.loop_response(R, "tilt", [1.0], flow_scale=0), "flow_scale"),
             (lambda: LN.loop_response(R, "tilt", [np.nan]), "w"),
             (lambda: LearnedFeedforward(None), "inner"),
             (lambda: LearnedFeedforward(FeedforwardController(), (0.0, 0.0, np.zeros((10, 2)))), "dt"),
             (lambda: LearnedFeedforward(FeedforwardController(), (0.0, 1e-3, np.zeros((100, 3)))), "shape"),
             (lambda: LearnedFeedforward(FeedforwardController(), (0.0, 1e-3)), "t0"),
             (lambda: write_learned(tmp_path / "l.json", (0.0, 1e-3, np.full((10, 2), np.nan))), "not finite"),
             (lambda: export_fmu(R, 42), "FMU file"), (lambda: export_fmu(R, tmp_path / "d.fmu"), "folder"),
             (lambda: fmu_variable_name(None), "name"),
             (lambda: digtwin.load_rig(overrides={"controller.sample_time": 9e-6}), "controller.sample_time"),
             (lambda: digtwin.task_from_setpoints(R, [(0.75, 0.0, "static"), (0.9, -0.1, "static")], name="n" * 10 ** 6),
              "name"),
             (lambda: units.to_si(1.0, "furlong"), "furlong")]
    from digtwin.trajectory.task import task_from_dict
    cases.append((lambda: task_from_dict(R, {"blend": {"value": float("nan"), "unit": "m"},
                                             "setpoints": [{"x": 0.75, "y": 0.0, "kind": "static"},
                                                           {"x": 0.9, "y": -0.1, "kind": "static"}]}),
                  "task blend"))
    for fn, word in cases:
        with pytest.raises(DigtwinError, match=word):
            fn()
    np.testing.assert_allclose(units.to_si([1, 2], "bar"), [1e5, 2e5])


def test_fifth_corpus_messages_budgets_and_sets(tmp_path, capsys, monkeypatch):
    """The fifth fresh corpus's finds (1127 cases): files and folders named in their
    errors, a path below a file refused as such, values that vanish or round below a
    bound, a cycle whose files would exceed the output budget refused before it runs, a
    sweep of out-of-range limits refused before it runs, and a sweep's folder with its
    rig.toml, task.toml and run.json like every other output set."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    (tmp_path / "t.toml").write_text('name = 5\n[[setpoints]]\nx = 0.75\ny = 0\nkind = "static"\n'
                                     '[[setpoints]]\nx = 1.0\ny = -0.05\nkind = "static"\n')
    (tmp_path / "r.toml").write_text("[supply]\npressure = [70]\n")
    (tmp_path / "D").mkdir()
    for argv, word in ((["rig", "show", "--rig", ""], "give a file name"),
                       (["rig", "show", "--rig", "r.toml"], "rig file 'r.toml'"),
                       (["plan", "--task", "t.toml"], "task name"),
                       (["rig", "show", "--set", "supply.pressure=1e-320"], "vanishing"),
                       (["workspace", "--out", "afile/sub"], "not a folder"),
                       (["identify", "frf", "--actuator", "tilt", "--simulate", "--write-spread", "afile/s.toml"],
                        "--write-spread"),
                       (["identify", "frf", "--actuator", "tilt", "--simulate", "--write-rig", "D"], "is a folder"),
                       (["identify", "frf", "--actuator", "tilt", "--simulate", "--snr", "1e6"], "--snr"),
                       (["kinematics", "backward", "--x", "0.9", "--y", "-inf"], "--y=VALUE"),
                       (["plan", "--format", "csv,", "--out", "p"], "--format"),
                       (["sweep", "--set", "limits.tilt.velocity=1e-12:1e-11:2", "--out", "sw0"], "sweep axis"),
                       (["dig", "--set", "horizontal.valve.nominal_flow=1 l/h", "--out", "slow"], "output budget")):
        code, _, err = _run(argv, capsys)
        _one_line_error(code, err)
        assert word in err, (argv, err)
    assert not (tmp_path / "slow").exists() and not (tmp_path / "sw0").exists()
    # 10 us, the documented shortest controller period, given in us
    code, out, err = _run(["rig", "show", "--set", "controller.sample_time=10 us", "--json"], capsys)
    assert code == 0, err
    code, out, err = _run(["sweep", "--set", "supply.pressure=60:80:2", "--out", "sw", "--json"], capsys)
    assert code == 0, err
    files = {Path(f).name for f in json.loads(out)["files"]}
    on_disk = {p.name for p in (tmp_path / "sw").iterdir()} - {"manifest.json"}
    assert {"rig.toml", "task.toml", "run.json"} <= files == on_disk
    assert json.loads((tmp_path / "sw" / "sweep.json").read_text())["files"]
    _no_strays(tmp_path)


def test_fifth_corpus_api(tmp_path):
    """Masked arrays are refused (their hidden values were used), a SciPy tolerance
    below what SciPy takes is an error (its warning had reached the caller), and a
    JSON file of long sample lists is compact (it took minutes for an hour of samples)
    but reads back the same."""
    import warnings
    from digtwin.io import dumps_json
    R = digtwin.load_rig()
    with pytest.raises(digtwin.ParameterError, match="masked"):
        digtwin.forward(R, np.ma.masked_array([0.1, 0.2], [0, 1]), [0.1, 0.1])
    ref = Reference.step(R, xp0=0.02, xm0=0.142, xp1=0.1, t_step=0.01, duration=0.05)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(digtwin.ParameterError, match="SciPy"):
            digtwin.simulate(R, ref, integrator="scipy", rtol=1e-15)
    long = {"summary": {"a": 1.5}, "samples": {"t": np.linspace(0, 1, 20001), "n": np.arange(20001)}}
    text = dumps_json(long)
    assert text.count("\n") == 1
    back = json.loads(text)
    assert back["samples"]["t"] == long["samples"]["t"].tolist() and back["samples"]["n"][-1] == 20000
    assert dumps_json({"a": [1.0, float("nan")]}).count("\n") > 2 and json.loads(dumps_json([np.nan])) == [None]


def test_sixth_corpus_finds(capsys):
    """The sixth corpus: --sample-time '10 us' (the documented shortest period) was
    refused by rounding; 998 dynamic setpoints on a circle planned on one grid interval
    a segment came out 6213 s (the jerk between the grid points unseen until the exact
    check): with at least MIN_GRID_PER_SEGMENT a segment, about 27 s."""
    code, out, err = _run(["simulate", "--step", "--to", "0.2,0.15", "--t-step", "0.01", "--duration", "0.05",
                           "--sample-time", "10 us"], capsys)
    assert code == 0, err
    from digtwin.trajectory import optimal
    from digtwin.trajectory.task import task_from_setpoints
    R = digtwin.load_rig()
    th = np.linspace(0.0, 2 * np.pi, 998)
    sps = ([(0.75, 0.0, "static")] + [(0.90 + 0.08 * np.cos(a), -0.08 + 0.08 * np.sin(a), "dynamic") for a in th]
           + [(0.75, 0.0, "static")])
    traj = digtwin.plan(R, task_from_setpoints(R, sps))
    assert optimal.MIN_GRID_PER_SEGMENT * 999 > optimal.MAX_GRID_PER_PIECE          # the floor is what acts here
    # the circle is 0.50 m of end-effector path: at the horizontal piston's 47 mm/s
    # limit and a few times that in the tilt, tens of seconds, not hours
    assert traj.duration < 40.0
    # a blend with no corner to round is said to be unused (it was silently ignored)
    t = task_from_setpoints(R, [(0.75, 0.0, "static"), (0.85, -0.1, "dynamic", "spline", 0.005),
                                (0.95, 0.0, "static")])
    notes = digtwin.plan(R, t).info.get("notes", [])
    assert any("setpoint(s) 2 rounds no corner" in n for n in notes), notes


def test_left_alone_lines_mended(capsys):
    """What the fifth corpus's note left alone: an empty element of a comma list is named
    with the whole text; a finite value beyond any float in SI (1e308 bar) is reported in
    the unit it was given, not as 'inf'; a virtual experiment under a load the supply
    cannot hold says so, instead of blaming its own record ("column u is constant")."""
    code, out, err = _run(["statics", "--xp", ",,,", "--xm", "0.1"], capsys)
    assert code == 2 and "--xp = ',,,' has an empty element" in err
    code, out, err = _run(["simulate", "--step", "--set", "supply.pressure=1e308"], capsys)
    assert code == 2 and "1e+308 bar" in err and "inf" not in err
    with pytest.raises(digtwin.ParameterError, match="beyond any float"):
        digtwin.load_rig(overrides={"supply.pressure": "1e308 bar"})
    from digtwin.identify.experiments import breakaway_runs, frf_experiment
    heavy = digtwin.load_rig(overrides={"masses.load_mass": 1e4})
    for run in (frf_experiment, breakaway_runs):
        with pytest.raises(digtwin.ParameterError, match="cannot hold the load.*lower masses.load_mass"):
            run(heavy, "tilt")
    code, out, err = _run(["identify", "frf", "--simulate", "--actuator", "tilt", "--set", "masses.load_mass=1e4"],
                          capsys)
    assert code == 2 and "the frf experiment on the tilt actuator: the supply cannot hold the load" in err


def test_seventh_corpus_finds(capsys, tmp_path):
    """The seventh corpus (430 cases, no traceback, hang, warning or mixed folder): values
    just past a limit read inside it when rounded; messages without their file, option
    or value; options accepted and ignored (a one-point axis from START to STOP, --seed
    on a grid, --ros2-rate without ros2, step options beside a reference file, an option
    given twice); plan silent about a velocity the valve cannot give; linear at an end
    stop; and the horizontal's hydraulic mode lost where the two modes couple."""
    def err_of(argv):
        code, _, err = _run(argv, capsys)
        _one_line_error(code, err)
        return err
    # a value past a limit reads past it
    assert "= 1000.00001 bar is out of range: allowed [0.1, 1000] bar" in err_of(
        ["rig", "show", "--set", "supply.pressure=1000.00001"])
    # (a bare number in the API is SI: shown as given, in Pa, the range in Pa and in bar)
    with pytest.raises(digtwin.ParameterError, match=r"= 9999\.999 Pa is out of range: allowed \[10000, 1e\+08\] Pa "
                                                     r"\(\[0\.1, 1000\] bar\)"):
        digtwin.load_rig(overrides={"supply.pressure": 9999.999})
    lim = tmp_path / "v.toml"
    lim.write_text('[limits.horizontal]\nvelocity = 4.7352024922119\n[[setpoints]]\nx = 0.75\ny = 0.0\n'
                   'kind = "static"\n[[setpoints]]\nx = 0.9\ny = -0.1\nkind = "static"\n')
    e = err_of(["plan", str(lim)])
    shown, hi = re.search(r"velocity = ([0-9.e+-]+) m/s is out of range \[[0-9.e+-]+, ([0-9.e+-]+)\]", e).groups()
    assert float(shown) > float(hi), e
    # the value as given, the file, the option
    assert "= '2 m^3/min' is not a number" in err_of(["rig", "show", "--set", "tilt.valve.nominal_flow=2 m^3/min"])
    assert "horizontal.cylinder.stroke = 8 m" in err_of(["statics", "--xp", "0.1", "--xm", "0.1", "--set",
                                                         "horizontal.cylinder.stroke=8"])
    rec = tmp_path / "two.csv"
    rec.write_text("t [s],w [A],u [A],y [m]\n0,0.01,0.02,0.1\n0.001,0.01,0.02,0.1\n")
    assert f"--from-csv {rec}: record: column t has 2 samples: a record needs at least 64" in err_of(
        ["identify", "frf", "--actuator", "horizontal", "--from-csv", str(rec)])
    sp = tmp_path / "sp.toml"
    sp.write_text('[spred]\n"supply.bulk_modulus" = { rel_sd = 0.05 }\n')
    assert f"--spread {sp}" in err_of(["robustness", "--runs", "3", "--spread", str(sp), "--out", str(tmp_path / "r")])
    sp.write_text('[spread]\n"supply.bulk_modulus" = { rel_sd = 0.05, sorce = "x" }\n')
    assert "'sorce'" in err_of(["robustness", "--runs", "3", "--spread", str(sp), "--out", str(tmp_path / "r")])
    assert "LO = 2 kg must be below HI = 2 kg" in err_of(["sweep", "--lhs", "3", "--range", "masses.load_mass=2 kg:2 kg",
                                                          "--out", str(tmp_path / "s")])
    # nothing accepted and ignored
    assert "N = 1 point cannot reach" in err_of(["sweep", "--set", "masses.load_mass=0:4:1", "--out", str(tmp_path / "s")])
    assert "START equals STOP" in err_of(["sweep", "--set", "masses.load_mass=2:2:3", "--out", str(tmp_path / "s")])
    assert "--seed 9 seeds the Latin hypercube" in err_of(["sweep", "--set", "masses.load_mass=0:4:2", "--seed", "9",
                                                           "--out", str(tmp_path / "s")])
    assert "--seed 3 seeds the simulated sensor noise" in err_of(["identify", "frf", "--actuator", "horizontal",
                                                                  "--from-csv", str(rec), "--seed", "3"])
    assert "add ros2 to --format" in err_of(["plan", "--ros2-rate", "50", "--out", str(tmp_path / "p")])
    code, _, _ = _run(["plan", "--out", str(tmp_path / "p")], capsys)
    assert code == 0
    assert "--duration shape(s) a --step" in err_of(["simulate", str(tmp_path / "p" / "trajectory.csv"),
                                                     "--duration", "0.5"])
    assert "argument --xp: given twice" in err_of(["kinematics", "forward", "--xp", "0.02", "--xm", "0.142",
                                                   "--xp", "0.2"])
    assert "--set masses.load_mass is given twice" in err_of(["statics", "--xp", "0.2", "--xm", "0.1", "--set",
                                                              "masses.load_mass=0", "--set", "masses.load_mass=5"])
    # units and whole numbers where a quantity is asked for
    code, _, err = _run(["dig", "--cycles", "2.0", "--soil", "fee", "--soil-variation", "20 %", "--out",
                         str(tmp_path / "d")], capsys)
    assert code == 0, err
    assert "(0, 200] dB" in err_of(["identify", "frf", "--actuator", "tilt", "--simulate", "--snr", "0 dB"])
    # plan warns as dig does
    fast = tmp_path / "fast.toml"
    fast.write_text(lim.read_text().replace("4.7352024922119", '{value = 0.1, unit = "m/s"}'))
    code, out, _ = _run(["plan", str(fast)], capsys)
    assert code == 0 and "warning: the task's horizontal velocity limit 0.1 m/s is above" in out
    # linear: refused at either end stop, and the horizontal mode found where the modes couple
    for xp in ("0", "0.4"):
        assert "end stop" in err_of(["linear", "--actuator", "horizontal", "--xp", xp, "--xm", "0.142"])
    from digtwin.linear import linearise, transfer_model
    R = digtwin.load_rig()
    for xp in (0.3, 0.397):
        m = linearise(R, xp, 0.142).mode("horizontal")
        assert m["assigned"] and m["share"]["horizontal"] > 0.3
        # the coupled mode lies within 10 % of the decoupled (2.26) value
        assert abs(m["w0"] / transfer_model(R, "horizontal", xp, 0.142).w0 - 1) < 0.1
    # the API: a wrong kind of argument is a TypeError naming it
    from digtwin.tasks import default_dig_task
    tr = digtwin.plan(R, default_dig_task(R))
    with pytest.raises(TypeError, match="controller = 'feedforward'"):
        digtwin.simulate(R, tr, "feedforward")


def test_bench_quick_applies_to_every_benchmark():
    """--quick was ignored by bench identify, learn and sweep: every benchmark has its
    shorter form, and each names only arguments the benchmark takes."""
    import inspect
    from digtwin.bench import BENCHMARKS
    from digtwin.cli.bench import _QUICK
    assert set(_QUICK) == set(BENCHMARKS)
    for name, kwargs in _QUICK.items():
        assert kwargs and set(kwargs) <= set(inspect.signature(BENCHMARKS[name]).parameters), name


def test_eighth_corpus_finds(capsys, tmp_path):
    """The eighth corpus (425 cases, no traceback, hang, warning or mixed folder): a
    learned file of another task applied (and overwritten) without a word; output_rate
    dropping the run's last stride and its summary silent about the decimation; and
    inputs accepted and ignored or misnamed (--load beside --set masses.load_mass, tables
    beside [spread], unused record columns, end_time, ILC over one cycle, a unit the
    API's own unit refused, an unknown unit called 'does not convert', a warning's two
    numbers rounded alike)."""
    def err_of(argv):
        code, _, err = _run(argv, capsys)
        _one_line_error(code, err)
        return err
    from digtwin.control import FeedforwardController
    from digtwin.tasks.cycles import run_cycles
    from digtwin.trajectory.task import task_from_setpoints
    R = digtwin.load_rig()
    short = task_from_setpoints(R, [(0.75, 0.0, "static"), (0.80, -0.22, "static")])
    # a 14.35 s cycle's correction is not a 1.75 s move's
    with pytest.raises(digtwin.ParameterError, match="fits only the plan it was learned on"):
        run_cycles(R, short, controller="ilc", cycles=2, learned=(0.0, 1e-3, np.zeros((14347, 2))))
    learned = tmp_path / "L.json"
    from digtwin.io import read_learned, write_learned
    write_learned(learned, (0.0, 1e-3, np.zeros((100, 2))), {"task": "dig"})
    with pytest.raises(digtwin.ParameterError, match="learned on the task 'dig', not on 't'"):
        read_learned(learned, task="t")
    # the whole run recorded, its summary saying at what rate it saw the errors
    traj = digtwin.plan(R, short)
    s = digtwin.simulate(R, traj, FeedforwardController(), output_rate="10 Hz")
    full = digtwin.simulate(R, traj, FeedforwardController())
    assert round(full.t[-1] * 10) != full.t[-1] * 10          # the stride does not divide the run
    assert s.t[-1] == full.t[-1] and "10 Hz output samples" in s.summary()["note"]
    np.testing.assert_allclose(s.states[-1], full.states[-1], rtol=1e-9, atol=1e-12)
    assert "note" not in full.summary()
    # nothing given is ignored
    assert "--load and --set masses.load_mass" in err_of(["statics", "--xp", "0.2", "--xm", "0.142", "--load", "2",
                                                          "--set", "masses.load_mass=3"])
    sp = tmp_path / "sp.toml"
    sp.write_text('[spread]\n"supply.pressure" = { rel_sd = 0.05 }\n[other]\nx = 1\n')
    assert "'other' beside the [spread] table" in err_of(["robustness", "--runs", "2", "--spread", str(sp),
                                                          "--out", str(tmp_path / "r")])
    assert "names csv twice" in err_of(["plan", "--out", str(tmp_path / "p"), "--format", "csv,csv"])
    assert "learns from one cycle to the next" in err_of(["dig", "--controller", "ilc", "--out", str(tmp_path / "i")])
    ref = tmp_path / "ref.csv"
    ref.write_text("t [s],xp [m],xm [m],foo [m]\n0,0.02,0.142,1\n1,0.03,0.142,1\n")
    code, out, err = _run(["simulate", str(ref)], capsys)
    assert code == 0 and "note: column(s) foo of" in out, err
    t = tmp_path / "t.toml"
    t.write_text('name = "t"\nend_time = 1000\n[[setpoints]]\nx = 0.75\ny = 0.0\nkind = "static"\n'
                 '[[setpoints]]\nx = 0.80\ny = -0.22\nkind = "static"\n')
    code, out, err = _run(["plan", str(t), "--method", "thesis"], capsys)
    assert code == 0 and "the same from any guess" in out, err
    # units: the unknown named as such; a warning's two numbers read apart
    t.write_text(t.read_text().replace("end_time = 1000\n", '[limits.horizontal]\nvelocity = { value = 3, unit = "m/min" }\n'))
    assert "unknown unit 'm/min'" in err_of(["plan", str(t)])
    qa = R.horizontal.max_speed
    t.write_text(t.read_text().replace('{ value = 3, unit = "m/min" }', repr(qa * (1 + 1e-9))))
    code, out, err = _run(["plan", str(t)], capsys)
    shown, valve = re.search(r"velocity limit ([0-9.e+-]+) m/s is above what the horizontal valve delivers "
                             r"\(([0-9.e+-]+) m/s", out).groups()
    assert float(shown) > float(valve), out


def test_ninth_corpus_finds(tmp_path):
    """The ninth corpus (250 cases, 89 interruptions; no traceback, hang or mixed folder):
    a learned file of another plan (the seed's planner, a bigger valve) or with its dt_s
    edited applied at the wrong moments; its columns unread; a decimated summary not
    among the warnings; and the linear models and the batch kernel silent about a load
    the supply cannot hold."""
    from digtwin.control import FeedforwardController
    from digtwin.io import read_learned, write_learned
    from digtwin.linear import linearise, transfer_model
    from digtwin.simulate import simulate_batch
    from digtwin.tasks import default_dig_task
    from digtwin.tasks.cycles import run_cycles
    R = digtwin.load_rig()
    task = default_dig_task(R)
    n = int(round(digtwin.plan(R, task).duration / 1e-3))           # the optimal plan's samples
    for dt in (1e-3 * 27.69 / 14.35, 2e-3):                          # the seed's planner's timing; dt_s edited
        with pytest.raises(digtwin.ParameterError, match="fits only the plan it was learned on"):
            run_cycles(R, task, controller="ilc", cycles=2, learned=(0.0, dt, np.zeros((n, 2))))
    f = tmp_path / "L.json"
    write_learned(f, (0.0, 1e-3, np.zeros((10, 2))))
    tree = json.loads(f.read_text())
    tree["columns"] = tree["columns"][::-1]
    f.write_text(json.dumps(tree))
    with pytest.raises(digtwin.ParameterError, match="has the columns"):
        read_learned(f)
    traj = digtwin.plan(R, task)
    s = digtwin.simulate(R, traj, FeedforwardController(), output_rate=2.0).summary()
    assert any("2 Hz output samples" in w for w in s["warnings"])
    heavy = digtwin.load_rig(overrides={"masses.load_mass": 1e4})
    with pytest.warns(digtwin.errors.PhysicsWarning, match="cannot hold"):
        linearise(heavy)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        transfer_model(heavy, "tilt")
    assert any(issubclass(w.category, digtwin.errors.PhysicsWarning) and "not positive" in str(w.message) for w in seen)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                 # the default rig: no warning at all
        linearise(R)
        b = simulate_batch([R, heavy], traj, FeedforwardController())
    assert b["warnings"][0] == [] and any("cavitation floor" in w for w in b["warnings"][1])


def test_tenth_corpus_finds(tmp_path, capsys):
    """The tenth corpus (415 cases, 155 interruptions; no hang or mixed folder): one
    traceback (SIGINT while SciPy initialised an extension module came out as an
    ImportError), and silent-wrong answers: a --write-rig / --learned file named like a
    file of the --out set lost; a learned file with t0_s shifted, or one row longer,
    applied; hand-edited sweep rows resumed; two records joined end to end identified;
    reference columns whose units contradict their rates run; a timing edited in a
    trajectory.json or a .mat's ref unread; linearise_along, PlantStepper and the FMU
    silent about a load the supply cannot hold, or about a run of another rig."""
    from digtwin.control import FeedforwardController
    from digtwin.fmu import export_fmu
    from digtwin.identify.workflow import check_record
    from digtwin.io import read_record
    from digtwin.linear import linearise_along
    from digtwin.simulate import PlantStepper
    from digtwin.tasks import default_dig_task
    from digtwin.tasks.cycles import run_cycles
    from digtwin.tasks.robustness import run_robustness
    R = digtwin.load_rig()
    # a file named into the folder by an option joins the set, unless the set writes that name
    target = tmp_path / "X"
    with pytest.raises(digtwin.ParameterError, match="--write-rig .*writes a rig.toml of its own"):
        with OutputSet(target, command="t") as s:
            (s.dir / "rig.toml").write_text("a = 1\n")
            s.external(target / "rig.toml", "--write-rig").write_text("b = 2\n")
    assert not target.exists()
    _no_strays(tmp_path)
    with OutputSet(target, command="t") as s:
        (s.dir / "rig.toml").write_text("a = 1\n")
        staged = s.external(target / "est.toml", "--write-rig")
        staged.write_text("b = 2\n")
        assert s.shown(staged) == target / "est.toml"
    assert (target / "est.toml").read_text() == "b = 2\n" and verify(target)
    assert not (target / ".inside").exists()
    # a learned correction on another sample grid than the plan's
    task = default_dig_task(R)
    n = int(round(digtwin.plan(R, task).duration / 1e-3))
    for t0, rows in ((3.0, n), (-1.0, n), (0.0, n + 1), (0.0, n - 1)):
        with pytest.raises(digtwin.ParameterError, match="fits only the plan it was learned on"):
            run_cycles(R, task, controller="ilc", cycles=1, learned=(t0, 1e-3, np.zeros((rows, 2))))
    # a resumed sweep keeps only rows whose digest matches
    from digtwin.cli.sweep import _digest, _reusable
    from digtwin.tasks.sweep import METRICS
    cols = ["point", "masses.load_mass", *METRICS, "status", "reason", "warning", "digest"]
    row = {"point": 0, "masses.load_mass": 1.0, **{m: 5e-5 for m in METRICS}, "status": "ok", "reason": "",
           "warning": ""}
    row["digest"] = _digest(row, cols, "k")
    kept, bad = _reusable([dict(row)], [{"masses.load_mass": 1.0}], ["masses.load_mass"], "f", cols, "k")
    assert 0 in kept and bad == 0
    for edit in ({"max_error_p_m": -1.0}, {"status": "bogus"}):
        kept, bad = _reusable([{**row, **edit}], [{"masses.load_mass": 1.0}], ["masses.load_mass"], "f", cols, "k")
        assert not kept and bad == 1
    # two runs joined end to end: the position jumps back in one sample
    t = np.arange(2000) * 1e-3
    x = np.tile(np.linspace(0.02, 0.19, 1000), 2)
    with pytest.raises(digtwin.ParameterError, match="jumps by 170 mm in one sample"):
        check_record("flow", {"t": t, "x": x, "dp": np.full(2000, 1e6)}, rig=R, actuator="tilt")
    # an FRF record whose u and w are swapped: u - w against e has the loop's gain's wrong sign
    rng = np.random.default_rng(1)
    w, e = rng.normal(0, 1e-3, 2000), rng.normal(0, 1e-3, 2000)
    frf = {"t": t, "w": w, "u": w + 1.8 * e, "y": 0.14 + e, "e": e}
    check_record("frf", frf, rig=R, actuator="tilt")
    with pytest.raises(digtwin.ParameterError, match="u and w swapped"):
        check_record("frf", {**frf, "u": frf["w"], "w": frf["u"]}, rig=R, actuator="tilt")
    # rates that contradict their positions: a unit written wrong
    traj = digtwin.plan(R, task)
    smp = traj.sample(1000.0)
    for scale_x, scale_t in ((1e-3, 1.0), (1.0, 1e3)):
        with pytest.raises(digtwin.ParameterError, match="disagree"):
            Reference.from_arrays(R, smp["t"] * scale_t, smp["xp"] * scale_x, smp["xm"], smp["vp"], smp["vm"])
    Reference.step(R, xp0=0.1, xm0=0.1, xp1=0.2)            # a step's zero rates are not checked
    # a trajectory.json's timing edited in one place; a .mat's two references at odds
    code, _, err = _run(["plan", "--out", str(tmp_path / "p"), "--format", "json,mat"], capsys)
    assert code == 0, err
    tree = json.loads((tmp_path / "p" / "trajectory.json").read_text())
    tree["rate_Hz"] = 500
    (tmp_path / "r.json").write_text(json.dumps(tree))
    with pytest.raises(digtwin.ParameterError, match="rate_Hz = 500"):
        read_record(tmp_path / "r.json", {"t": "s", "xp": "m", "xm": "m"}, required=("t", "xp", "xm"))
    import scipy.io
    mat = scipy.io.loadmat(tmp_path / "p" / "trajectory.mat")
    mat["ref"][:, 1] = 0.1
    scipy.io.savemat(tmp_path / "r.mat", {k: v for k, v in mat.items() if not k.startswith("__")})
    with pytest.raises(digtwin.ParameterError, match="'ref' matrix"):
        read_record(tmp_path / "r.mat", {"t": "s", "xp": "m", "xm": "m"}, required=("t", "xp", "xm"))
    # linearise_along: another rig's run refused; a run the rig could not hold warned of
    short = digtwin.task_from_setpoints(R, [(0.75, 0.0, "static"), (0.80, -0.22, "static")])
    heavy = digtwin.load_rig(overrides={"masses.load_mass": 1e4})
    res = digtwin.simulate(heavy, digtwin.plan(R, short), FeedforwardController())
    with pytest.raises(digtwin.ParameterError, match="run of another rig"):
        linearise_along(R, res)
    with pytest.raises(digtwin.ParameterError, match="not both"):
        linearise_along(heavy, res, times=[0.5], every=0.1)
    with pytest.raises(digtwin.ParameterError, match="times = 99 s is not within"):
        linearise_along(heavy, res, times=[99.0])
    with pytest.warns(PhysicsWarning, match="could not hold"):
        assert len(linearise_along(heavy, res, times=["500 ms"])) == 1
    # PlantStepper: units in strings, references within the strokes, a load it cannot hold
    p = PlantStepper(R, initial=("20 mm", "142 mm"))
    p.step("1 ms", "10 mA", 0)
    with pytest.raises(digtwin.ParameterError, match="outside its stroke"):
        PlantStepper(R, inputs="references").step(1e-3, 0.5, 0.142)
    with pytest.warns(PhysicsWarning, match="cannot hold"):
        PlantStepper(heavy)
    (tmp_path / "afile").write_text("")
    with pytest.raises(digtwin.ParameterError, match="not a folder"):
        export_fmu(R, tmp_path / "afile" / "x.fmu")
    # robustness: a sampled rig that cannot be built is a failed run, not the command's end
    r = run_robustness(R, short, spreads={"geometry.swivel_depth": (0.9, "test")}, runs=8)
    assert r.summary["failures"] and all("sampled rig is not valid" in f["error"] for f in r.summary["failures"])
    # the launcher holds signals as the package imports (an extension module's init turns
    # a KeyboardInterrupt into an ImportError)
    probe = ("import builtins, signal, digtwin_launch\n"
             "orig = builtins.__import__\n"
             "def imp(name, *a, **k):\n"
             "    if name == 'digtwin.cli':\n"
             "        print(signal.getsignal(signal.SIGINT).__name__, signal.getsignal(signal.SIGTERM).__name__)\n"
             "        raise SystemExit(0)\n"
             "    return orig(name, *a, **k)\n"
             "builtins.__import__ = imp\n"
             "digtwin_launch.main()\n")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120).stdout
    assert out.split() == ["_die_starting", "_die_starting"], out


def test_eleventh_corpus_finds(tmp_path, capsys):
    """The eleventh corpus (125 cases, 99 interruptions; no hang, no traceback of
    digtwin's, no mixed folder): a velocity column of zeros taken beside moving
    positions; flow-gain intervals that missed the model's own value (0 of 6 seeds);
    a learned file applied to another plan of the same task and duration (its setpoints
    reversed); FRF currents 100 times the rated current taken; and lines: Dask's log on
    an interrupt, a quoted CSV header, a TOML byte-order mark, a ROS 2 YAML read as CSV,
    mm/s^2 unknown, a merged --write-rig silent about what it kept, records in .mat or
    Parquet unread in an `identify all` folder."""
    from digtwin.cli.identify import _record_in
    from digtwin.identify.workflow import check_record, identify_record, run_experiment
    from digtwin.tasks import default_dig_task
    from digtwin.tasks.cycles import plan_digest, run_cycles
    R = digtwin.load_rig()
    traj = digtwin.plan(R, default_dig_task(R))
    smp = traj.sample(1000.0)
    with pytest.raises(digtwin.ParameterError, match="disagree"):
        Reference.from_arrays(R, smp["t"], smp["xp"], smp["xm"], np.zeros_like(smp["t"]), smp["vm"])
    # the model's own flow record: its interval holds the model's value, seed after seed
    for seed in range(3):
        e = identify_record(R, "flow", "horizontal", run_experiment(R, "flow", "horizontal", seed=seed),
                            simulated=True).estimates[0]
        assert e.ci[0] <= e.model <= e.ci[1], e
    # a learned correction on the same grid but another path
    ref = digtwin.reference.as_reference(R, traj)
    n = ref.table.shape[0]
    with pytest.raises(digtwin.ParameterError, match="learned on another plan"):
        run_cycles(R, default_dig_task(R), controller="ilc", cycles=1, learned=(0.0, 1e-3, np.zeros((n, 2))),
                   learned_plan="0" * 64)
    # the fingerprint tells the plans apart that the grid does not: the same task planned
    # again gives the same one, its setpoints reversed (the same 1.75 s) another
    short = digtwin.task_from_setpoints(R, [(0.75, 0.0, "static"), (0.80, -0.22, "static")])
    back = digtwin.task_from_setpoints(R, [(0.80, -0.22, "static"), (0.75, 0.0, "static")])
    fwd, again, rev = (digtwin.reference.as_reference(R, digtwin.plan(R, k)) for k in (short, short, back))
    assert plan_digest(fwd) == plan_digest(again)
    assert fwd.table.shape == rev.table.shape and plan_digest(fwd) != plan_digest(rev)
    # currents in mA headed A
    t = np.arange(2000) * 1e-3
    rng = np.random.default_rng(2)
    w, e = rng.normal(0, 1e-3, 2000), rng.normal(0, 1e-3, 2000)
    frf = {"t": t, "w": w * 1e3, "u": (w + 1.8 * e) * 1e3, "y": 0.14 + e, "e": e}
    with pytest.raises(digtwin.ParameterError, match="times the tilt valve's rated"):
        check_record("frf", frf, rig=R, actuator="tilt")
    # files as users edit them
    assert digtwin.units.to_si(1000.0, "mm/s^2") == 1.0 and digtwin.units.to_si(1.0, "mm/s^3") == 1e-3
    q = tmp_path / "q.csv"
    q.write_text('"t [s]","xp [m]","xm [m]"\n0,0.02,0.142\n1,0.03,0.142\n')
    code, out, err = _run(["simulate", str(q)], capsys)
    assert code == 0, err
    b = tmp_path / "bom.toml"
    b.write_bytes(b"\xef\xbb\xbf[supply]\npressure = 60\n")
    assert digtwin.load_rig(b).supply.pressure == pytest.approx(60e5)
    code, _, err = _run(["simulate", str(tmp_path / "trajectory_ros2.yaml")], capsys)
    _one_line_error(code, err)
    assert "YAML file, not a table of columns" in err
    (tmp_path / "flow_tilt.csv").write_text("")
    assert _record_in(tmp_path, "flow_tilt").name == "flow_tilt.csv"
    (tmp_path / "flow_tilt.parquet").write_text("")
    with pytest.raises(Exception, match="holds the record flow_tilt twice"):
        _record_in(tmp_path, "flow_tilt")
    assert _record_in(tmp_path, "frf_tilt").name == "frf_tilt.csv"
    # left alone by the note, then mended: the valve's speed at a low supply warned of
    # before the run; the virtual FRF at another controller rate recorded at that rate
    from digtwin.tasks.dig import setpoint_holding_check
    low = digtwin.load_rig(overrides={"supply.pressure": "22 bar"})
    assert any("scaled by the root of the 22 bar supply" in w for w in setpoint_holding_check(low, default_dig_task(low)))
    assert not any("velocity limit" in w for w in setpoint_holding_check(R, default_dig_task(R)))
    fast = digtwin.load_rig(overrides={"controller.sample_time": "0.5 ms"})
    rec = run_experiment(fast, "frf", "tilt", seed=0)
    assert np.allclose(np.diff(rec["t"]), 5e-4)
    identify_record(fast, "frf", "tilt", rec, simulated=True)          # coherent: it fits


def test_twelfth_corpus_finds(tmp_path, capsys):
    """The twelfth corpus (165 cases, 32 interruptions; no traceback, hang or mixed
    folder): `rig show`'s no-load speed blind to the supply and the valve's rated drop
    (43 % high at a 140 bar rating); `plan --format mat` writing csv and json too; a
    reference faster than the valve simulated without a word; robustness saying "too few
    runs" when nothing varied."""
    R = digtwin.load_rig()
    code, out, err = _run(["plan", "--format", "mat", "--out", str(tmp_path / "p")], capsys)
    assert code == 0, err
    assert sorted(p.suffix for p in (tmp_path / "p").glob("trajectory*")) == [".mat"]
    t = np.arange(0.0, 3.0, 1e-3)
    xp = 0.02 + 0.1 * np.clip(t - 0.5, 0.0, 2.0)
    vp = np.where((t > 0.5) & (t < 2.5), 0.1, 0.0)
    with pytest.warns(PhysicsWarning, match="more than its valve delivers"):
        digtwin.simulate(R, (t, xp, np.full_like(t, 0.142), vp, np.zeros_like(t)))
    sp = tmp_path / "sp.toml"
    sp.write_text('[spread]\n"supply.return_pressure" = { rel_sd = 0.1 }\n')
    code, out, err = _run(["robustness", "--runs", "20", "--spread", str(sp), "--out", str(tmp_path / "r")], capsys)
    assert code == 0 and "nothing varies" in out, (out, err)


def test_thirteenth_corpus_finds(tmp_path, capsys):
    """The thirteenth corpus (275 cases, 32 interruptions; no traceback or hang): robustness
    spreads on what the runs cannot vary (the controller's settings, the plan-only
    cushion length) giving every run the nominal result (a sensor gain, amplifier gain or
    rated current is now varied as a calibration error: test_robustness); a single experiment into an
    `identify all` folder keeping that run's combined summary of the record it replaced;
    `linear` refusing an overdamped mode; a misspelt reference column dropped; learned
    files with an impossible cycle count; the cycle count of a continued learning. (The
    combined bulk modulus's interval: test_identify.)"""
    sp = tmp_path / "sp.toml"
    for key in ("controller.sample_time", "controller.kp_tilt", "tilt.cylinder.cushion_length"):
        sp.write_text(f'[spread]\n"supply.bulk_modulus" = 0.1\n"{key}" = 0.2\n')
        code, out, err = _run(["robustness", "--runs", "3", "--spread", str(sp), "--out", str(tmp_path / "r")], capsys)
        assert code == 2 and f"{key} does not enter the simulated plant" in err and "digtwin sweep" in err, err
        assert err.count("\n") == 1 and not (tmp_path / "r").exists()
    from digtwin.tasks.robustness import run_robustness
    with pytest.raises(digtwin.ParameterError, match="controller.kp_horizontal does not enter"):
        run_robustness(digtwin.load_rig(), spreads={"controller.kp_horizontal": (0.1, "")}, runs=2)
    # a single experiment into an identify-all folder: the combined files of the record it
    # replaced go, the rest stays; and the other way round
    d = tmp_path / "id"
    d.mkdir()
    for name in ("identify_all.json", "report.html", "frf_horizontal.csv", "identify_flow_tilt.json"):
        (d / name).write_text("{}\n")
    (d / "manifest.json").write_text(json.dumps({"format": "digtwin output set", "version": 1, "run_id": "x",
                                                 "command": "digtwin identify all --simulate", "files": [
        {"name": n, "size": 3, "sha256": ""} for n in ("identify_all.json", "report.html", "frf_horizontal.csv")],
        "foreign": [], "external": []}))
    code, out, err = _run(["identify", "flow", "--actuator", "tilt", "--simulate", "--out", str(d)], capsys)
    assert code == 0, err
    assert "removed identify_all.json, report.html" in out
    names = {p.name for p in d.iterdir()}
    assert "identify_all.json" not in names and "report.html" not in names and "frf_horizontal.csv" in names
    assert "identify_flow_tilt.json" in names
    from digtwin.outputset import verify
    assert verify(d)["complete"], verify(d)
    # an overdamped tilt mode (a 150 kg load the supply holds): an answer, not an error
    code, out, err = _run(["linear", "--actuator", "tilt", "--set", "masses.load_mass=150", "--json"], capsys)
    assert code == 0, err
    d150 = json.loads(out)
    assert d150["beta"] > 1 and d150["linearised_w0_rad_s"] is None and not d150["warnings"]
    # a misspelt optional column is refused, not dropped
    ref = tmp_path / "ref.csv"
    ref.write_text("t [s],xp [m],xm [m],Vp [m/s]\n0,0.1,0.1,0\n0.001,0.1,0.1,5\n0.002,0.1,0.1,5\n")
    code, out, err = _run(["simulate", str(ref)], capsys)
    assert code == 2 and "'Vp' is not known; did you mean 'vp'?" in err, err
    # learned files: an impossible cycle count is refused
    from digtwin.io import read_learned, write_learned
    lf = tmp_path / "l.json"
    write_learned(lf, (0.0, 1e-3, np.zeros((3, 2))), {"cycles": -3})
    with pytest.raises(digtwin.ParameterError, match="cycles = -3 must be a whole number in \\[1"):
        read_learned(lf)
    write_learned(lf, (0.0, 1e-3, np.zeros((3, 2))), {"plan_sha256": "abc"})
    with pytest.raises(digtwin.ParameterError, match="plan_sha256 = 'abc' must be the 64 hex digits"):
        read_learned(lf)
    # the thesis planner's sections all end at a limit: its active constraint is the
    # first section's, whatever first guess of the end time the task gives
    import tomllib
    from importlib import resources
    from digtwin.trajectory.task import task_from_dict
    R = digtwin.load_rig()
    tree = tomllib.loads(resources.files("digtwin").joinpath("data/dig_task.toml").read_text())
    act = [digtwin.plan(R, task_from_dict(R, {**tree, "end_time": {"value": T, "unit": "s"}}, "x"),
                        method="thesis").active for T in (10.0, 40.0)]
    assert act[0] == act[1] and act[0]["t"] < 2.0, act


def test_fourteenth_corpus_finds(tmp_path, capsys):
    """The fourteenth corpus (225 cases, 30 interruptions; no traceback, hang or mixed
    folder): a step at t = 0 run as no step; --sample-time beside --set
    controller.sample_time, and a rig file that did not hold the period run; --at against
    the record's own positions; FRF currents in A headed [mA]; records in ms headed [s];
    the toolbox session's indices, units and tolerances; Parquet "t [ms]" names; a
    transposed .mat ref; robustness ILC over one cycle."""
    code, out, err = _run(["simulate", "--step", "--to", "0.1,0.142", "--t-step", "0"], capsys)
    assert code == 2 and "--t-step" in err and "nothing steps" in err, err
    with pytest.raises(digtwin.ParameterError, match="t_step = 2 s: a step at the last sample"):
        digtwin.Reference.step(digtwin.load_rig(), xp0=0.02, xm0=0.142, xp1=0.1, t_step=2.0, duration=2.0)
    code, out, err = _run(["simulate", "--step", "--to", "0.1,0.142", "--set", "controller.sample_time=0.5ms",
                           "--sample-time", "1ms"], capsys)
    assert code == 2 and "give one" in err, err
    code, out, err = _run(["simulate", "--step", "--to", "0.03,0.142", "--duration", "0.3", "--t-step", "0.1",
                           "--sample-time", "0.5ms", "--out", str(tmp_path / "s")], capsys)
    assert code == 0, err
    assert digtwin.load_rig(tmp_path / "s" / "rig.toml").controller.sample_time == pytest.approx(5e-4)
    # an FRF record: --at against its own positions; its currents in A headed [mA]
    d = tmp_path / "id"
    assert _run(["identify", "frf", "--actuator", "tilt", "--simulate", "--out", str(d)], capsys)[0] == 0
    code, out, err = _run(["identify", "frf", "--actuator", "tilt", "--from", str(d / "frf_tilt.csv"),
                           "--at", "0.202,0.02"], capsys)
    assert code == 2 and "but the record's own y holds it at" in err, err
    lines = (d / "frf_tilt.csv").read_text().splitlines()
    (tmp_path / "ma.csv").write_text("\n".join([lines[0].replace("[A]", "[mA]")] + lines[1:]) + "\n")
    code, out, err = _run(["identify", "frf", "--actuator", "tilt", "--from", str(tmp_path / "ma.csv")], capsys)
    assert code == 2 and "times the tilt valve's no-load speed" in err, err
    # a record in ms headed [s]
    from digtwin.identify.workflow import check_record
    t = np.arange(0.0, 4000.0, 2.0)
    with pytest.raises(digtwin.ParameterError, match="column t steps 2 s a sample"):
        check_record("flow", {"t": t, "x": np.linspace(0.01, 0.2, t.size), "dp": np.zeros_like(t)})
    # the toolbox session
    from digtwin.gui import ToolboxSession
    s = ToolboxSession(digtwin.load_rig())
    for bad, words in ((lambda: s.delete(100), "setpoint index i = 100 is out of range"),
                       (lambda: s.delete(-1), "setpoint index i = -1"),
                       (lambda: s.move(1.5, 0.9, -0.1), "must be a whole number"),
                       (lambda: s.nearest(0.9, -0.1, -1), "tol = -1 m is out of range"),
                       (lambda: s.set_limit_scale("150 %"), "limit scale = 1.5")):
        with pytest.raises(digtwin.DigtwinError, match=words):
            bad()
    assert s.set_limit_scale("80 %") and s.limit_scale == pytest.approx(0.8)
    sp = s.setpoints[1]
    assert s.move(1, f"{sp.x * 1e3} mm", f"{sp.y} m") and s.setpoints[1].x == pytest.approx(sp.x)
    # Parquet names with units; a transposed .mat ref
    import pyarrow as pa
    import pyarrow.parquet as pq
    import scipy.io
    tt = np.arange(0.0, 500.0, 1.0)
    pq.write_table(pa.table({"t [ms]": tt, "xp [mm]": np.full_like(tt, 20.0), "xm [mm]": np.full_like(tt, 142.0)}),
                   tmp_path / "r.parquet")
    from digtwin.io import read_record
    r = read_record(tmp_path / "r.parquet", {"t": "s", "xp": "m", "xm": "m"}, required=("t", "xp", "xm"))
    assert r["t"][-1] == pytest.approx(0.499) and r["xp"][0] == pytest.approx(0.02)
    scipy.io.savemat(tmp_path / "rT.mat", {"ref": np.vstack([tt / 1e3, np.full_like(tt, 0.02), np.full_like(tt, 0.142)])})
    code, out, err = _run(["simulate", str(tmp_path / "rT.mat")], capsys)
    assert code == 2 and "ref (3, 500)" in err and "n x 3" in err, err
    code, out, err = _run(["robustness", "--controller", "ilc", "--runs", "3"], capsys)
    assert code == 2 and "cycles = 2 or more" in err, err


def test_a_record_of_the_other_actuator_is_warned_of(tmp_path, capsys):
    """The records carry no actuator's name: the tilt's flow record read as the
    horizontal's gives a qN 3.7 times the rig's, and says that it may be another
    actuator's; the record read as its own does not."""
    d = tmp_path / "f"
    assert _run(["identify", "flow", "--actuator", "tilt", "--simulate", "--out", str(d)], capsys)[0] == 0
    code, out, err = _run(["identify", "flow", "--actuator", "horizontal", "--from", str(d / "flow_tilt.csv")], capsys)
    assert code == 0 and "the record of another actuator" in out and "3.69 times the rig file's 3.8 l/min" in out, out
    code, out, err = _run(["identify", "flow", "--actuator", "tilt", "--from", str(d / "flow_tilt.csv")], capsys)
    assert code == 0 and "another actuator" not in out, out


def test_fifteenth_corpus_finds(tmp_path, capsys, monkeypatch):
    """The fifteenth corpus (230 checks, 30 interruptions; no traceback, hang or silent
    wrong number): identify results kept beside a rig.toml of another rig; a learned dig
    run its folder could not run again (the run replaced the learned file it started
    from); a bad DIGTWIN_MEMORY_BUDGET accepted by commands that allocate little."""
    d = tmp_path / "idm"
    assert _run(["identify", "flow", "--actuator", "tilt", "--simulate", "--set", "tilt.valve.nominal_flow=25",
                 "--out", str(d)], capsys)[0] == 0
    code, out, err = _run(["identify", "breakaway", "--actuator", "tilt", "--simulate", "--out", str(d)], capsys)
    assert code == 2 and "holds identify results made with another rig (tilt.valve.nominal_flow = 25 l/min" in err
    assert _run(["identify", "breakaway", "--actuator", "tilt", "--simulate", "--rig", str(d / "rig.toml"),
                 "--out", str(d)], capsys)[0] == 0
    # the learned state a dig run started from is in its set, and runs the same cycle again
    L = tmp_path / "L.json"
    first = []
    for k in (1, 2):
        code, out, err = _run(["dig", "--controller", "ilc", "--cycles", "2", "--learned", str(L),
                               "--out", str(tmp_path / f"c{k}")], capsys)
        assert code == 0, err
        first.append(next(line for line in out.splitlines() if "cycle   1" in line))
    c2 = tmp_path / "c2"
    start = json.loads((c2 / "summary.json").read_text())["learned_start"]
    assert start["file"] == "learned_start.json" and (c2 / "learned_start.json").is_file()
    again = tmp_path / "again.json"
    again.write_bytes((c2 / "learned_start.json").read_bytes())
    code, out, err = _run(["dig", "--controller", "ilc", "--cycles", "2", "--rig", str(c2 / "rig.toml"), "--task",
                           str(c2 / "task.toml"), "--learned", str(again), "--out", str(tmp_path / "c3")], capsys)
    assert code == 0 and next(line for line in out.splitlines() if "cycle   1" in line) == first[1], (out, first)
    assert json.loads(L.read_text())["cycles"] == 4          # two runs of two cycles
    for bad in ("abc", "0", "nan"):
        monkeypatch.setenv("DIGTWIN_MEMORY_BUDGET", bad)
        code, out, err = _run(["linear", "--actuator", "tilt"], capsys)
        assert code == 2 and "DIGTWIN_MEMORY_BUDGET" in err and err.count("\n") == 1, err


def test_sixteenth_corpus_finds(tmp_path, capsys):
    """The sixteenth corpus (265 cases, 22 interruptions; no traceback, hang, mixed folder
    or NaN): --t-step on a step that goes nowhere; a blend where it rounds no corner; a
    zero rel_sd called "not enough spread"; a robustness folder without its spread; a
    number below any float read as 0; a rounding residue printed as -0.0000."""
    code, out, err = _run(["simulate", "--step", "--t-step", "1"], capsys)
    assert code == 2 and "the step goes nowhere" in err, err
    assert _run(["simulate", "--step", "--duration", "0.1"], capsys)[0] == 0            # a hold, as before
    import tomllib
    from importlib import resources
    from digtwin.trajectory.task import task_from_dict
    R = digtwin.load_rig()
    tree = tomllib.loads(resources.files("digtwin").joinpath("data/dig_task.toml").read_text())
    # (a blend where it rounds no corner stays a note of the plan: task files write every
    # dynamic setpoint's blend, the task-wide default's too, and must read back)
    k = next(i for i, sp in enumerate(tree["setpoints"]) if sp["kind"] == "dynamic" and sp.get("path", "spline") == "spline")
    bad = {**tree, "setpoints": [dict(sp, blend=0.05) if i == k else sp for i, sp in enumerate(tree["setpoints"])]}
    assert any("rounds no corner and is not used" in n for n in digtwin.plan(R, task_from_dict(R, bad, "x")).info["notes"])
    sp = tmp_path / "sp.toml"
    sp.write_text('[spread]\n"supply.bulk_modulus" = 0\n"tilt.valve.nominal_flow" = { rel_sd = 0.1, source = "s" }\n')
    code, out, err = _run(["robustness", "--runs", "4", "--spread", str(sp), "--out", str(tmp_path / "r")], capsys)
    assert code == 0 and "rel_sd is 0, so nothing moves them): supply.bulk_modulus" in out, out
    again = tomllib.loads((tmp_path / "r" / "spread.toml").read_text())["spread"]
    assert again == {"supply.bulk_modulus": {"rel_sd": 0.0}, "tilt.valve.nominal_flow": {"rel_sd": 0.1, "source": "s"}}
    code, out2, err = _run(["robustness", "--runs", "4", "--spread", str(tmp_path / "r" / "spread.toml")], capsys)
    assert out2.splitlines()[1:3] == out.splitlines()[1:3]          # the folder's spread runs the same rigs
    code, out, err = _run(["rig", "show", "--set", "supply.pressure=1e-400"], capsys)
    assert code == 2 and "below any float" in err, err
    code, out, err = _run(["kinematics", "forward", "--xp", "0.02", "--xm", "0.142"], capsys)
    assert code == 0 and "-0.0" not in out, out


def test_seventeenth_corpus_finds(tmp_path, capsys):
    """The seventeenth corpus (190 cases, 11 interruptions; no traceback, hang or mixed
    folder): a sweep's folder held the nominal rig's default limits in its task.toml, so
    run again from it every point kept them (a 7.6 l/min valve's point at 14.35 s, not
    7.82 s); now it holds the task as given."""
    import pyarrow.parquet as pq
    a, b = tmp_path / "a", tmp_path / "b"
    assert _run(["sweep", "--set", "horizontal.valve.nominal_flow=3.8:7.6:2", "--out", str(a)], capsys)[0] == 0
    assert _run(["sweep", "--set", "horizontal.valve.nominal_flow=3.8:7.6:2", "--rig", str(a / "rig.toml"),
                 "--task", str(a / "task.toml"), "--out", str(b)], capsys)[0] == 0
    ra, rb = (pq.read_table(d / "sweep.parquet").to_pydict() for d in (a, b))
    assert ra["cycle_time_s"] == rb["cycle_time_s"] and ra["max_error_p_m"] == rb["max_error_p_m"]
    assert ra["cycle_time_s"][1] < 0.6 * ra["cycle_time_s"][0]          # the bigger valve's own, faster plan


def test_eighteenth_corpus_finds(tmp_path, capsys):
    """The eighteenth corpus: a robustness run of several cycles dropped every run's
    physics warnings (and `dig --cycles` never had them); a valve rated above the
    controller's belief (or an amplifier weaker than it) left the drive at its current
    limit for most of the run with the valve half open and no warning; a record with an
    epoch's time stamps (1.7e12 ms, exact 1 ms steps) was refused as not uniform; a
    resumed learning whose last cycle did worse wrote that correction back; the record of
    a run with sensor noise held the noise-shifted reference and its error, against the
    summary's true one; the supply's holding force quoted the supply pressure, not the
    drop it was computed from."""
    from digtwin.control import DesignedFor, FeedforwardController
    from digtwin.identify.frf import _check_record
    from digtwin.identify.workflow import check_record
    from digtwin.tasks.cycles import SensorNoise, run_cycles
    from digtwin.tasks.dig import default_dig_task
    from digtwin.tasks.robustness import run_robustness
    rig = digtwin.load_rig()
    # cycles: what each cycle showed, said once for a run of cycles that showed the same
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicsWarning)     # said in the result, checked here
        r = run_robustness(rig, spreads={"horizontal.valve.nominal_flow": (0.4, "")}, runs=3, seed=3, cycles=2)
    assert r.factors[1, 0] < 0.5          # this seed's second rig: a valve of a third the flow
    assert any(w.startswith("cycles 1-2 (the numbers of cycle 2): ") and "horizontal valve saturated (fully open)"
               in w for w in r.held[1])
    assert any("runs had a chamber cavitate" in w for w in r.summary["warnings"])
    # the drive at its limit, the valve short of fully open
    over = rig.with_overrides({"horizontal.valve.rated_current": 2.26 * rig.horizontal.valve.rated_current})
    plan = digtwin.plan(rig, default_dig_task(rig))
    s = digtwin.simulate(over, plan, DesignedFor(FeedforwardController(), rig)).summary()
    assert s["horizontal"]["max_error_mm"] > 50 and s["valve_saturated_fraction"]["horizontal"] > 0.5
    assert any("horizontal valve drive saturated" in w and "opens the valve only 44 %" in w for w in s["warnings"])
    own = digtwin.simulate(rig, plan, DesignedFor(FeedforwardController(), rig)).summary()
    assert own["valve_saturated_fraction"]["horizontal"] == 0.0 and not own["warnings"]
    # an epoch's time stamps: read as what they are
    n = 6000
    t = np.round((1.7e9 + 1e-3 * np.arange(n)) * 1e3) * 1e-3          # ms since 1970, to s
    assert np.ptp(np.diff(t)) > 1e-7
    rec = check_record("flow", {"t": t, "x": np.linspace(0.05, 0.15, n), "dp": np.full(n, 1e5)})
    assert rec["t"][0] == 0.0 and np.ptp(np.diff(rec["t"])) < 1e-15
    assert _check_record(t, {"x": t * 0}, 1.0) == pytest.approx(1000.0, rel=1e-7)
    single = (1e-3 * np.arange(n)).astype(np.float32).astype(float)       # a single-precision logger's
    np.testing.assert_array_equal(check_record("flow", {**rec, "t": single})["t"], rec["t"])
    with pytest.raises(digtwin.ParameterError, match="single-precision time resolves at 106 s: log the time in"):
        check_record("flow", {**rec, "t": (100.0 + 1e-3 * np.arange(n)).astype(np.float32).astype(float)})
    # a resumed learning: its last cycle held to the others
    first = run_cycles(rig, cycles=3, sensor_noise=None)
    again = run_cycles(rig, cycles=2, sensor_noise=None, learned=first.learned)
    assert again.cycles[1]["horizontal"]["max_error_mm"] > 1.3 * again.cycles[0]["horizontal"]["max_error_mm"]
    assert again.cycles[-1]["learning"] == "taken back"
    assert any("cycle 2: the error grew" in w and "taken back" in w for w in again.warnings)
    np.testing.assert_array_equal(again.learned[2], first.learned[2])     # the one it started from
    # sensor noise: the record against the plan
    noisy = run_cycles(rig, controller="feedforward", cycles=1, sensor_noise=SensorNoise(std=(2e-5, 2e-5)))
    sim = noisy.simulation
    assert np.max(np.abs(sim.error_p)) / 1e-3 == pytest.approx(noisy.cycles[0]["horizontal"]["max_error_mm"])
    from digtwin.reference import as_reference
    np.testing.assert_allclose(sim.xp_ref, as_reference(rig, noisy.trajectory).at(sim.t)[:, 0], rtol=0, atol=1e-12)
    # the holding force's pressure
    code, out, err = _run(["statics", "--xp", "0.2", "--xm", "0.142", "--set", "supply.return_pressure=69"], capsys)
    # (the leak takes most of the 1 bar: 0.842 bar of it holds the piston, see holding_pressure)
    assert code == 0 and ("at most 90 N (0.842 bar over 10.70 cm^2 of the 1 bar (the 70 bar supply less the 69 bar "
                          "return)") in out + err


def test_eighteenth_corpus_finds_more(tmp_path, capsys):
    """The eighteenth corpus, further: run_robustness, run_cycles and DesignedFor took
    bad spreads, seeds, cycle counts and arguments to a deep TypeError or ran them (a
    negative rel_sd recorded, cycles = -3 run as one); a controller slower than 1 kHz
    (a legal 2 ms) ran in no command, the advice naming an option the CLI lacks;
    --learned and --write-rig through a symbolic link replaced the link and left the
    file it points to as it was; a flow record's dp in bar headed [Pa] gave the flow gain
    18 % low with a tight interval."""
    from digtwin.control import DesignedFor, PController
    from digtwin.tasks.cycles import run_cycles
    from digtwin.tasks.robustness import run_robustness
    rig = digtwin.load_rig()
    sd = {"tilt.sensor.position_gain": (0.05, "")}
    for kw, words in ((dict(spreads={"tilt.sensor.position_gain": (0.05,)}), "must be (rel_sd, source)"),
                      (dict(spreads="x"), "spreads = 'x' must be a mapping"),
                      (dict(spreads={"tilt.sensor.position_gain": -0.05}), "rel_sd = -0.05 must be a number in [0, 1]"),
                      (dict(spreads={"tilt.sensor.position_gain": float("nan")}), "rel_sd = nan must be a number"),
                      (dict(spreads=sd, seed=-1), "seed = -1 is out of range"),
                      (dict(spreads=sd, seed="a"), "seed = 'a' must be a whole number"),
                      (dict(spreads=sd, cycles=-3), "cycles = -3 is out of range [1, 1000]"),
                      (dict(spreads=sd, cycles=2.0), "cycles = 2.0 must be a whole number"),
                      (dict(spreads=sd, sensor_noise=True), "sensor_noise = True must be a")):
        with pytest.raises(DigtwinError, match=re.escape(words)):
            run_robustness(rig, runs=2, **kw)
    with pytest.raises(DigtwinError, match="seed = 'x' must be a whole number"):
        run_cycles(rig, cycles=2, seed="x")
    for args, words in (((PController(), "rig"), "design = 'rig' must be a digtwin Rig"),
                        ((None, rig), "inner = None must be a digtwin.control.Controller")):
        with pytest.raises(DigtwinError, match=re.escape(words)):
            DesignedFor(*args)
    # a 2 ms controller: recorded at its own 500 Hz where one run is made, refused (saying
    # why) where the cycles compare with the plan's 1 ms samples
    code, out, err = _run(["simulate", "--step", "--to", "0.05,0.12", "--duration", "1", "--sample-time", "0.002",
                           "--out", str(tmp_path / "s"), "--json"], capsys)
    assert code == 0, err
    s = json.loads(out)
    assert s["settings"]["output_rate_Hz"] == 500.0 and s["settings"]["sample_time_s"] == 0.002
    code, out, err = _run(["dig", "--set", "controller.sample_time=2", "--cycles", "2", "--controller", "ilc",
                           "--out", str(tmp_path / "d")], capsys)
    assert code == 2 and "does not divide the plan's 0.001 s samples" in err and err.count("\n") == 1
    # through a symbolic link: the file it points to gets the new content, the link stays
    (tmp_path / "real").mkdir()
    (tmp_path / "real" / "rig.toml").write_text("[masses]\nload_mass = 1.0\n")
    link = tmp_path / "rig_link.toml"
    link.symlink_to(tmp_path / "real" / "rig.toml")
    from digtwin.identify.experiments import full_opening_run
    rec = full_opening_run(rig, "tilt")
    csv = tmp_path / "flow.csv"
    np.savetxt(csv, np.column_stack([rec["t"], rec["x"], rec["dp"]]), delimiter=",", comments="",
               header="t [s],x [m],dp [Pa]")
    code, out, err = _run(["identify", "flow", "--actuator", "tilt", "--from-csv", str(csv), "--write-rig",
                           str(link)], capsys)
    assert code == 0, err
    assert link.is_symlink() and "nominal_flow" in (tmp_path / "real" / "rig.toml").read_text()
    assert "load_mass = 1.0" in (tmp_path / "real" / "rig.toml").read_text()
    # dp in bar headed [Pa]: refused, the tilt carries the beam at every pose
    bad = tmp_path / "flow_bar.csv"
    np.savetxt(bad, np.column_stack([rec["t"], rec["x"], rec["dp"] / 1e5]), delimiter=",", comments="",
               header="t [s],x [m],dp [Pa]")
    code, out, err = _run(["identify", "flow", "--actuator", "tilt", "--from-csv", str(bad)], capsys)
    assert code == 2 and "a pressure in bar headed [Pa]?" in err and err.count("\n") == 1


def test_eighteenth_corpus_finds_last(tmp_path, capsys):
    """The eighteenth corpus, last: a reference file with a second of rows missing was
    bridged by a straight line without a word; a learned file written after a re-plan fit
    a plan the next session would never make (refused as another task's); `dig --cycles`
    had no cavitation, above-supply or saturation in its summary; an FRF hint blamed the
    record's sample time for a --hold given."""
    rig = digtwin.load_rig()
    t = np.arange(0.0, 3.0, 1e-3)
    keep = (t < 1.0) | (t >= 2.0)
    xp = 0.05 + 0.05 * np.sin(t)
    ref = Reference.from_arrays(rig, t[keep], xp[keep], np.full(keep.sum(), 0.14))
    assert len(ref.notes) == 1 and "longest 1.001 s from t = 0.999 s: bridged by a straight line" in ref.notes[0]
    assert not Reference.from_arrays(rig, t, xp, np.full(t.size, 0.14)).notes
    assert not Reference.from_arrays(rig, [0.0, 1.0, 5.0], [0.05, 0.06, 0.07], [0.14] * 3).notes   # knots
    with pytest.warns(PhysicsWarning, match="bridged by a straight line"):
        sim = digtwin.simulate(rig, ref)
    assert any("bridged by a straight line" in w for w in sim.summary()["warnings"])
    # a learned file of a re-planned plan: the next session plans with its limits
    task = tmp_path / "fast.toml"
    task.write_text('name = "fast"\n[limits.horizontal]\nvelocity = 0.07\n'
                    '[[setpoints]]\nx = 0.75\ny = 0.0\nkind = "static"\n'
                    '[[setpoints]]\nx = 0.90\ny = -0.15\nkind = "dynamic"\n'
                    '[[setpoints]]\nx = 1.0\ny = -0.05\nkind = "static"\n')
    learned = tmp_path / "L.json"
    for k, n in enumerate((3, 2)):
        code, out, err = _run(["dig", "--task", str(task), "--controller", "ilc", "--cycles", str(n), "--learned",
                               str(learned), "--out", str(tmp_path / f"d{k}"), "--json"], capsys)
        assert code == 0, err
        s = json.loads(out)
        if k == 0:
            assert s["per_cycle"][0]["replanned"] and "replanned_limits" in json.loads(learned.read_text())
            # the physics of the last cycle, as one cycle's summary has them; each cycle's in per_cycle
            assert set(s["valve_saturated_fraction"]) == {"horizontal", "tilt"} and "cavitation_s" in s
            assert any("horizontal valve saturated (fully open)" in w for w in s["per_cycle"][0]["warnings"])
            first = s["per_cycle"][-1]
        else:
            assert s["per_cycle"][0]["cycle_time_s"] == pytest.approx(first["cycle_time_s"])
            assert s["per_cycle"][0]["horizontal"]["max_error_mm"] < 0.1
    # --hold given: the hint for an unexplained fit names the hold declared, not the record's
    from digtwin.identify.frf import TransferFunctionFit
    declared = TransferFunctionFit(600.0, 0.7, 2e-3, 0.01, hold_given=True)._unexplained_hints()[0]
    taken = TransferFunctionFit(600.0, 0.7, 1e-3, 0.01)._unexplained_hints()[0]
    assert declared.startswith("the declared hold of 2 ms (--hold)") and "taken from its sample time" not in declared
    assert "the hold is taken from its sample time" in taken


def test_nineteenth_corpus_finds(tmp_path, capsys):
    """The nineteenth corpus: a learned file's re-planned limits were taken unchecked
    (1e300 m/s, true); a loop of symbolic links as --learned or --write-rig ended in an
    internal error; a reference's gap went without a note where the logger's stamps
    jitter; the GUI session took a task that is no Task, and an unknown method."""
    from digtwin.gui import ToolboxSession
    from digtwin.tasks.cycles import _with_limits
    from digtwin.tasks.dig import default_dig_task
    rig = digtwin.load_rig()
    task = default_dig_task(rig)
    ok = {"velocity": [0.04, 0.1], "acceleration": [0.1, 0.5], "jerk": [1.0, 5.0]}
    assert _with_limits(task, ok, rig).limits.velocity.tolist() == [0.04, 0.1]
    for bad, words in (({**ok, "velocity": [1e300, 1e300]}, "limit horizontal.velocity = 1e+300 m/s is out of range"),
                       ({**ok, "velocity": [True, True]}, "velocity = [True, True] must be two positive numbers"),
                       ({**ok, "jerk": ["1", "1"]}, "jerk = ['1', '1'] must be two positive numbers"),
                       ({"velocity": [1, 1]}, "must hold velocity, acceleration and jerk")):
        with pytest.raises(digtwin.ParameterError, match=re.escape(words)):
            _with_limits(task, bad, rig)
    a, b = tmp_path / "loopA", tmp_path / "loopB"
    b.symlink_to(a)
    a.symlink_to(b)
    code, out, err = _run(["dig", "--controller", "ilc", "--cycles", "2", "--learned", str(a),
                           "--out", str(tmp_path / "d")], capsys)
    assert code == 2 and f"--learned {a} is a loop of symbolic links" in err and err.count("\n") == 1
    assert not (tmp_path / "d").exists()
    t = np.arange(0.0, 3.0, 1e-3)
    keep = (t < 1.0) | (t >= 1.4)
    tt = t[keep].copy()
    tt[1:-1] += np.random.default_rng(1).uniform(-2e-5, 2e-5, tt.size - 2)     # a logger's 2 % jitter
    ref = Reference.from_arrays(rig, tt, 0.05 + 0.05 * np.sin(tt), np.full(tt.size, 0.14))
    assert len(ref.notes) == 1 and "the longest 0.401 s" in ref.notes[0]
    with pytest.raises(digtwin.errors.ParameterTypeError, match="task = 'dig' must be a digtwin Task"):
        ToolboxSession(rig, task="dig")
    with pytest.raises(digtwin.ParameterError, match="method = 'bogus' is not known"):
        ToolboxSession(rig, method="bogus")


def test_nineteenth_corpus_finds_periods():
    """The nineteenth corpus, controller periods: robustness of several cycles at a 2 ms
    period failed every run (the CLI's summary line then an internal error) where the
    cycles refuse it once; a sweep over controller.sample_time ran each chunk at its
    first point's period (the 3 ms row held the 1 ms row's error); a period that does not
    divide the run rounded its end (0.501 s beside t_end 0.5, or short of it); the FMU's
    stepper took a step of a billion periods, and with the controller inside started off
    its loop's equilibrium (2.35 mm from simulate); the friction, flow and breakaway
    experiments ran at a 2 ms controller's rate (a breakaway of 7.4 N for 16.2 N); a
    slow controller's record said nothing of its sparse samples."""
    import tomllib
    from importlib import resources
    from digtwin.control import FeedforwardController
    from digtwin.simulate import simulate_batch
    from digtwin.tasks.robustness import run_robustness
    from digtwin.tasks.sweep import run_chunk
    rig = digtwin.load_rig()
    slow = rig.with_overrides({"controller.sample_time": "2 ms"})
    with pytest.raises(digtwin.ParameterError, match="does not divide the plan's 0.001 s samples"):
        run_robustness(slow, spreads={"supply.bulk_modulus": 0.05}, runs=2, cycles=2)
    tree = tomllib.loads(resources.files("digtwin").joinpath("data/dig_task.toml").read_text())
    rows = run_chunk(rig, tree, [(0, {"controller.sample_time": 1e-3}), (1, {"controller.sample_time": 3e-3})])
    three = rig.with_overrides({"controller.sample_time": "3 ms"})
    alone = digtwin.simulate(three, digtwin.plan(three, digtwin.trajectory.task.task_from_dict(three, tree)),
                             FeedforwardController())
    assert rows[1]["max_error_p_m"] == pytest.approx(np.max(np.abs(alone.error_p)), rel=1e-6)
    assert rows[1]["max_error_p_m"] > 1.5 * rows[0]["max_error_p_m"]
    traj = digtwin.plan(rig, digtwin.trajectory.task.task_from_dict(rig, tree))
    with pytest.raises(digtwin.ParameterError, match=r"rigs\[1\]'s controller runs every 0.003 s"):
        simulate_batch([rig, three], traj, FeedforwardController())
    # a run whose period does not divide it ends at the first sample at or after its end, and says so
    ref = Reference.step(rig, xp0=0.02, xm0=0.142, xp1=0.05, xm1=0.142, t_step=0.1, duration=0.5)
    r = digtwin.simulate(three, ref, FeedforwardController())
    s = r.summary()
    assert s["duration_s"] == pytest.approx(0.501) and r.settings["t_end_s"] == pytest.approx(0.501)
    assert any("the run ends at 0.501 s" in w for w in s["warnings"])
    assert "at the controller's own 333.333 Hz samples" in s["note"]
    # the co-simulation stepper: a step of a billion periods refused; the loop's equilibrium at the start
    from digtwin.simulate import PlantStepper
    with pytest.raises(digtwin.ParameterError, match="controller periods of 0.001 s, over the 2e"):
        PlantStepper(rig, inputs="references").step(1e6, 0.02, 0.142)
    st = PlantStepper(rig, inputs="references")
    held = digtwin.simulate(rig, Reference.step(rig, xp0=0.02, xm0=0.142, duration=0.2))
    assert st.outputs()["xm"] == pytest.approx(held.xm[0], abs=1e-12) and 0.142 - held.xm[0] > 2e-3
    # the virtual experiments that log at 1 kHz refuse a period that does not divide it
    from digtwin.identify.experiments import breakaway_runs
    with pytest.raises(digtwin.ParameterError, match="virtual breakaway experiment logs at 1 kHz"):
        breakaway_runs(slow, "tilt")


def test_twentieth_corpus_finds(tmp_path, capsys):
    """The twentieth stop's finds: a horizontal flow record's dp in bar headed [Pa] (its
    static load passes through zero, so the tilt's check could not tell) gave the flow
    gain 5.2 % high with a 0.05 % interval."""
    from digtwin.identify.experiments import full_opening_run
    rig = digtwin.load_rig()
    rec = full_opening_run(rig, "horizontal")
    for scale, ok in ((1.0, True), (1e-3, False), (1e-5, False)):       # Pa, kPa headed Pa, bar headed Pa
        csv = tmp_path / f"flow_{scale:g}.csv"
        np.savetxt(csv, np.column_stack([rec["t"], rec["x"], rec["dp"] * scale]), delimiter=",", comments="",
                   header="t [s],x [m],dp [Pa]")
        code, out, err = _run(["identify", "flow", "--actuator", "horizontal", "--from-csv", str(csv)], capsys)
        if ok:
            assert code == 0, err
        else:
            assert code == 2 and "the horizontal seals alone need 0.43 bar to move" in err, err
            assert "a pressure in bar or kPa headed [Pa]?" in err and err.count("\n") == 1


def test_twentieth_corpus_finds_references():
    """The twentieth corpus: a reference's rows past its last whole median step were cut
    (a final move at 2.9 s of rows 0, 1, 2 s never ran), and uneven knots were resampled
    at their median step, passing between them (a 50 mm knot at 1.5 s of rows 0, 1, 1.5,
    3 s became 30 mm)."""
    rig = digtwin.load_rig()
    r = Reference.from_arrays(rig, [0, 1, 2, 2.9], [0.02, 0.02, 0.02, 0.05], [0.142] * 4)
    assert r.duration == pytest.approx(2.9) and r.at(np.array([2.9]))[0, 0] == pytest.approx(0.05)
    r = Reference.from_arrays(rig, [0, 1, 1.5, 3], [0.02, 0.02, 0.05, 0.02], [0.142] * 4)
    assert r.at(np.array([1.5]))[0, 0] == pytest.approx(0.05) and r.dt == rig.controller.sample_time
    cont = rig.with_overrides({"controller.sample_time": 0.0})          # continuous: a 1 ms grid
    assert Reference.from_arrays(cont, [0, 1, 1.5, 3], [0.02, 0.02, 0.05, 0.02], [0.142] * 4).dt == 1e-3
    # even rows keep their own step; a last row off the grid is covered, held less than a step
    r = Reference.from_arrays(rig, [0, 1, 2, 3], [0.02, 0.03, 0.04, 0.05], [0.142] * 4)
    assert r.dt == 1.0 and r.duration == 3.0
    t = np.append(np.arange(0.0, 1.0, 1e-3), 1.0005)
    r = Reference.from_arrays(rig, t, np.linspace(0.02, 0.05, t.size), np.full(t.size, 0.142))
    assert r.duration == pytest.approx(1.0005, abs=1e-3) and r.at(np.array([r.duration]))[0, 0] == pytest.approx(0.05)


def test_twentieth_corpus_finds_side_files(tmp_path, capsys, monkeypatch):
    """The twentieth corpus, files beside a set: a side file (--learned, --write-rig) that
    could not be replaced at the swap left the new set swapped in, the side file old, and
    the line saying "left as it was"; a full disk under a side file sent the user to
    --out; a learned file without its plan_sha256 was taken by another path of the same
    task and length."""
    import digtwin.cli as cli
    from digtwin.outputset import OutputSet as OS

    def old_set(name):
        with OS(tmp_path / name, command="old") as s:
            (s.dir / "a.txt").write_text("old\n")
        return json.loads((tmp_path / name / MANIFEST).read_text())["run_id"]

    # the second side file cannot be replaced (a folder stands in its way): the first is put
    # back, the folder keeps its old set, nothing is left beside them
    old_set("X")
    (tmp_path / "one.toml").write_text("old one\n")
    (tmp_path / "two").mkdir()
    (tmp_path / "two" / "keep").write_text("x")
    with pytest.raises(OSError):
        with OS(tmp_path / "X", command="new") as s:
            (s.dir / "a.txt").write_text("new\n")
            s.external(tmp_path / "one.toml", "--write-rig").write_text("new one\n")
            s.external(tmp_path / "fresh.toml", "--write-spread").write_text("fresh\n")
            s.external(tmp_path / "two", "--learned").write_text("new two\n")
    assert (tmp_path / "X" / "a.txt").read_text() == "old\n" and verify(tmp_path / "X")["complete"]
    assert (tmp_path / "one.toml").read_text() == "old one\n" and not (tmp_path / "fresh.toml").exists()
    _no_strays(tmp_path)
    # the folder cannot be swapped in: the side files replaced before it are put back
    monkeypatch.setattr(OS, "_swap_in", lambda self: (_ for _ in ()).throw(OSError(errno.EXDEV, "cross-device", "X")))
    with pytest.raises(OSError):
        with OS(tmp_path / "X", command="new") as s:
            (s.dir / "a.txt").write_text("new\n")
            s.external(tmp_path / "one.toml", "--write-rig").write_text("new one\n")
    monkeypatch.undo()
    assert (tmp_path / "X" / "a.txt").read_text() == "old\n" and (tmp_path / "one.toml").read_text() == "old one\n"
    _no_strays(tmp_path)
    # a full disk under a side file: the line names that file and its option
    small = tmp_path / "small"
    small.mkdir()
    monkeypatch.setattr(cli, "_free_bytes", lambda p: 0.0 if small in Path(p).parents else 1e12)
    s = OS(tmp_path / "Y", command="t").__enter__()
    s.external(small / "est.toml", "--write-rig")
    line = cli._os_error(OSError(errno.ENOSPC, "No space left on device"))
    s.abort()
    assert line.startswith(f"{small / 'est.toml'}: No space left on device") and "give --write-rig on another" in line
    monkeypatch.undo()
    # a learned file without its plan's fingerprint is refused, naming the key
    learned = tmp_path / "L.json"
    code, out, err = _run(["dig", "--controller", "ilc", "--cycles", "2", "--learned", str(learned),
                           "--out", str(tmp_path / "d")], capsys)
    assert code == 0, err
    tree = json.loads(learned.read_text())
    tree.pop("plan_sha256")
    (tmp_path / "nosha.json").write_text(json.dumps(tree))
    code, out, err = _run(["dig", "--controller", "ilc", "--cycles", "2", "--learned", str(tmp_path / "nosha.json"),
                           "--out", str(tmp_path / "d2")], capsys)
    assert code == 2 and "holds no plan_sha256" in err and err.count("\n") == 1
    assert not (tmp_path / "d2").exists()


def test_twentieth_corpus_finds_slow_periods():
    """The twentieth corpus, slow controllers: a legal 1 s period failed every dig (a step
    budget of 1000 per period, where the plant takes about one step per millisecond at
    any period); the batch kernel (sweep, robustness) ran round(duration / Ts) periods,
    stopping short of the plan's end without a word where simulate runs to the first
    sample after it; a robustness rig drawn with a stroke the plan leaves ended the whole
    run in a line about a setpoint."""
    from digtwin.control import FeedforwardController
    from digtwin.simulate import BATCH_COLUMNS, simulate_batch, step_budget
    from digtwin.tasks import default_dig_task
    from digtwin.tasks.robustness import run_robustness
    assert step_budget(10, 1e-3) == 10_000 and step_budget(10, 1.0) == 10_000_000
    rig = digtwin.load_rig(overrides={"controller.sample_time": "1 s"})
    traj = digtwin.plan(rig, default_dig_task(rig))
    r = digtwin.simulate(rig, traj, FeedforwardController())
    assert r.t[-1] == pytest.approx(np.ceil(traj.duration)) and np.all(np.isfinite(r.xp))
    slow = digtwin.load_rig(overrides={"controller.sample_time": "130 ms"})
    alone = digtwin.simulate(slow, traj, FeedforwardController())
    b = simulate_batch([slow], traj, FeedforwardController())
    row = dict(zip(BATCH_COLUMNS, b["data"][0]))
    assert row["t_end"] == pytest.approx(alone.t[-1]) and row["t_end"] > traj.duration
    s = alone.summary()
    assert row["energy_supply"] == pytest.approx(s["energy_supply_J"], rel=1e-4)
    assert any("the run ends at 14.43 s" in w for w in b["warnings"][0])
    res = run_robustness(digtwin.load_rig(), spreads={"tilt.cylinder.stroke": 1.0}, runs=8)
    fails = res.summary["failures"]
    bad = [f for f in fails if "beyond this rig's tilt.cylinder.stroke" in f["error"]]
    assert bad and len(fails) == len(bad) and np.isfinite(res.errors).sum() == 2 * (8 - len(bad))


def test_twentieth_corpus_finds_records(tmp_path, capsys):
    """The twentieth corpus, records: a tilt flow record with dp logged as p2 - p1 gave the
    flow gain 33 % low, where the beam's weight fixes the load's sign."""
    from digtwin.identify.experiments import full_opening_run
    rig = digtwin.load_rig()
    rec = full_opening_run(rig, "tilt")
    csv = tmp_path / "flow_neg.csv"
    np.savetxt(csv, np.column_stack([rec["t"], rec["x"], -rec["dp"]]), delimiter=",", comments="",
               header="t [s],x [m],dp [Pa]")
    code, out, err = _run(["identify", "flow", "--actuator", "tilt", "--from-csv", str(csv)], capsys)
    assert code == 2 and "dp logged as p2 - p1?" in err and err.count("\n") == 1, err


def test_twentieth_corpus_finds_breakaway_without_x_other():
    """The twentieth corpus: a breakaway record without its optional x_other gave Fc 4 %
    high with an interval 40 half-widths from the truth, without a word (the gravity
    load's change over the ramps not removed). No load is still subtracted (a one-axis
    bench has none, tests/test_foreign_records.py), but the interval now covers the rig
    file's mechanism with the other actuator anywhere over its stroke, and a note says so."""
    from digtwin.identify.experiments import breakaway_runs
    from digtwin.identify.workflow import identify_record
    rig = digtwin.load_rig()
    for a in ("tilt", "horizontal"):
        d = dict(breakaway_runs(rig, a))
        d.pop("x_other")
        r = identify_record(rig, "breakaway", a, d, simulated=True)
        e = r.estimates[0]
        assert e.ci[0] <= e.model <= e.ci[1] and abs(e.value / e.model - 1) < 0.05
        assert any("the record has no x_other" in w for w in r.warnings)


def test_twentieth_corpus_finds_designs():
    """The twentieth corpus: a pressure-feedback controller given its own sample time
    (--sample-time 0.05) ran the 1 ms design's gains and reported its margins (GM 6 dB,
    PM 45 deg) for a loop whose margins at 50 ms are negative; the GUI's limit scale
    printed its unit "1" after value and range ("= 0 1 is out of range (0, 1] 1")."""
    from digtwin.control import PressureFeedbackController
    from digtwin.feedback import loop_margins
    from digtwin.gui import ToolboxSession
    rig = digtwin.load_rig()
    slow = rig.with_overrides({"controller.sample_time": "50 ms"})
    a, b = PressureFeedbackController(sample_time=0.05).describe(rig), PressureFeedbackController().describe(slow)
    assert a["kp_V_per_V"] == b["kp_V_per_V"] and a["margins"] == b["margins"]
    act = slow.tilt
    told = a["margins"]["tilt"]
    check = loop_margins(slow, "tilt", a["kp_V_per_V"][1] * act.sensor.position_gain * act.valve.amplifier_gain,
                         a["kpl_A_per_Pa"][1])
    assert told == check and told["gain_margin_dB"] >= 6.0 - 1e-6 and told["phase_margin_deg"] >= 45 - 1e-6
    s = ToolboxSession(rig)
    with pytest.raises(digtwin.ParameterError, match=re.escape("limit scale = 1.2 ('120 %') is out of range (0, 1]")):
        s.set_limit_scale("120 %")
    with pytest.raises(digtwin.ParameterError, match=re.escape("limit scale = 0 is out of range (0, 1]")):
        s.set_limit_scale(0)


def test_twentieth_corpus_finds_arguments(tmp_path, capsys):
    """The twentieth corpus, arguments: --learned X/learned_start.json --out X wrote the
    state a run ended with under the set's name for the one it started from; --cycles
    said [1, 10000] and refused 1001 with another range; a continuous controller or a
    period below 10 us in robustness and sweep became rows that all failed (or a line
    naming simulate_batch); NumPy counts refused; learned_limits without learned, and a
    replan of "no", taken silently; a --write-rig file that does not load went unnamed."""
    from digtwin.tasks.cycles import run_cycles
    from digtwin.tasks.robustness import run_robustness
    code, out, err = _run(["dig", "--controller", "ilc", "--cycles", "2", "--learned",
                           str(tmp_path / "DX" / "learned_start.json"), "--out", str(tmp_path / "DX")], capsys)
    assert code == 2 and "keeps the learned state a run starts from as learned_start.json" in err
    assert not (tmp_path / "DX").exists()
    code, out, err = _run(["dig", "--cycles", "1001", "--out", str(tmp_path / "c")], capsys)
    assert code == 2 and "--cycles" in err and "[1, 1000]" in err and err.count("\n") == 1
    for argv, words in ((["robustness", "--runs", "2", "--set", "controller.sample_time=0"],
                         "controller.sample_time = 0 (continuous): sweeps and robustness run a sampled controller"),
                        (["sweep", "--set", "controller.sample_time=0", "--set", "masses.load_mass=0:1:2"],
                         "the rig's controller.sample_time = 0 (continuous)"),
                        (["sweep", "--set", "controller.sample_time=0.0005:0.003:3"],
                         "sweep axis controller.sample_time: controller.sample_time = 0.0005 ms must be at least")):
        code, out, err = _run([*argv, "--out", str(tmp_path / "s")], capsys)
        assert code == 2 and words in err and err.count("\n") == 1, err
        assert not (tmp_path / "s").exists()
    rig = digtwin.load_rig()
    res = run_robustness(rig, spreads={"supply.bulk_modulus": 0.05}, runs=np.int64(2))
    assert np.all(np.isfinite(res.errors))
    with pytest.raises(digtwin.ParameterError, match="learned_limits are the limits a learned correction"):
        run_cycles(rig, controller="ilc", cycles=np.int64(2), sensor_noise=None,
                   learned_limits={"velocity": [0.01, 0.05], "acceleration": [0.1, 0.1], "jerk": [1, 1]})
    with pytest.raises(digtwin.errors.ParameterTypeError, match="replan = 'no' must be True or False"):
        run_cycles(rig, controller="ilc", cycles=2, sensor_noise=None, replan="no")
    bad = tmp_path / "bad.toml"
    bad.write_text("[controler]\nx = 1\n")
    code, out, err = _run(["identify", "breakaway", "--actuator", "tilt", "--simulate", "--write-rig", str(bad)], capsys)
    assert code == 2 and f"--write-rig {bad}: the rig file it merges the estimates into does not load" in err
    assert bad.read_text() == "[controler]\nx = 1\n"


def test_twenty_first_corpus_finds(tmp_path, capsys):
    """The twenty-first corpus: a learned file's dt_s edited by a hair was refused with
    two grids that printed alike and without the file's name; an edited replanned_limits
    was reported as learned_limits, a key the file does not have."""
    learned = tmp_path / "L.json"
    code, out, err = _run(["dig", "--controller", "ilc", "--cycles", "2", "--learned", str(learned),
                           "--out", str(tmp_path / "d")], capsys)
    assert code == 0, err
    for key, value, words in (("dt_s", 0.0010000001, "every dt_s = 0.0010000001 s, and this cycle's plan 14347 from 0 s "
                                                     "every 0.001 s"),
                              ("replanned_limits", "x", "replanned_limits = 'x' must hold velocity")):
        tree = json.loads(learned.read_text())
        tree[key] = value
        edited = tmp_path / f"ed_{key}.json"
        edited.write_text(json.dumps(tree))
        code, out, err = _run(["dig", "--controller", "ilc", "--cycles", "2", "--learned", str(edited),
                               "--out", str(tmp_path / "e")], capsys)
        assert code == 2 and f"--learned {edited}: " in err and words in err and err.count("\n") == 1, err


def test_twenty_first_corpus_finds_epoch_csv(tmp_path, capsys):
    """The twenty-first corpus: simulate of an epoch-stamped reference (t0 = 1.7e9 s) wrote
    simulation.csv with ten digits, its 1 ms samples merged into whole seconds."""
    t = 1.7e9 + np.arange(0.0, 0.5, 1e-3)
    ref = tmp_path / "ref.csv"
    np.savetxt(ref, np.column_stack([t, 0.02 + 0.01 * (t - t[0]), np.full(t.size, 0.142)]), delimiter=",",
               header="t [s],xp [m],xm [m]", comments="", fmt="%.17g")
    code, out, err = _run(["simulate", str(ref), "--out", str(tmp_path / "o")], capsys)
    assert code == 0, err
    back = np.loadtxt(tmp_path / "o" / "simulation.csv", delimiter=",", skiprows=1)[:, 0]
    assert np.all(np.diff(back) > 0) and np.allclose(np.diff(back), 1e-3, atol=1e-6)


def test_twenty_first_corpus_finds_api(tmp_path):
    """The twenty-first corpus, API: run_cycles' unknown controller listed every choice
    but 'ilc', its default; a learned_plan of 123 or 'zz' was ignored without learned and
    reported as another plan with it; ToolboxSession.save named --out for its out_dir."""
    from digtwin.gui import ToolboxSession
    from digtwin.tasks.cycles import run_cycles
    rig = digtwin.load_rig()
    with pytest.raises(digtwin.ParameterError, match="controller = 'ILC' is not known: choose one of 'ilc', 'p'"):
        run_cycles(rig, cycles=2, controller="ILC")
    with pytest.raises(digtwin.ParameterError, match="learned_plan is the fingerprint .* it goes with learned"):
        run_cycles(rig, cycles=2, learned_plan="zz")
    with pytest.raises(digtwin.ParameterError, match="learned_plan = 123 must be the 64 hex digits"):
        run_cycles(rig, cycles=2, learned=(0.0, 1e-3, np.zeros((4, 2))), learned_plan=123)
    (tmp_path / "afile").write_text("x")
    with pytest.raises(digtwin.ParameterError, match="out_dir = .*afile' is a file, not a folder"):
        ToolboxSession(rig).save(tmp_path / "afile")


def test_twenty_first_corpus_finds_sweep_resume():
    """The twenty-first corpus: a sweep resumed under a larger memory budget kept the rows
    that had failed on the smaller one."""
    from digtwin.cli.sweep import _digest, _reusable
    from digtwin.tasks.sweep import METRICS
    cols = ["point", "masses.load_mass", *METRICS, "status", "reason", "warning", "digest"]
    rows = []
    for i, why in enumerate(("over the memory budget of 100 KiB (DIGTWIN_MEMORY_BUDGET)", "simulation failed")):
        r = {"point": i, "masses.load_mass": float(i), **{m: None for m in METRICS}, "status": "failed",
             "reason": why, "warning": ""}
        r["digest"] = _digest(r, cols, "k")
        rows.append(r)
    kept, bad = _reusable(rows, [{"masses.load_mass": 0.0}, {"masses.load_mass": 1.0}], ["masses.load_mass"], "f",
                          cols, "k")
    assert list(kept) == [1] and bad == 0


def test_twenty_first_corpus_finds_burst_with_knots():
    """The twenty-first corpus: a 10 us burst among three knots over 600 s (1003 rows) was
    resampled at the burst's step over the whole span and refused as 4.47 GiB; now at the
    controller's period. A jittered logger keeps its own step."""
    rig = digtwin.load_rig()
    t = np.concatenate([np.arange(0, 0.01, 1e-5), [10, 100, 600]])
    r = Reference.from_arrays(rig, t, np.where(t < 50, 0.02, 0.03), np.full(t.size, 0.142))
    assert r.dt == rig.controller.sample_time and r.at(np.array([600.0]))[0, 0] == pytest.approx(0.03)
    t = np.arange(0, 2, 5e-4)
    t[1:-1] += np.random.default_rng(0).uniform(-1e-5, 1e-5, t.size - 2)
    assert Reference.from_arrays(rig, t, 0.02 + 0.01 * t, np.full(t.size, 0.142)).dt == pytest.approx(5e-4, rel=1e-2)


def test_twenty_first_corpus_finds_single_precision_references():
    """The twenty-first corpus: a reference's single-precision stamps (1.7 as 1.70000005 s)
    ran one controller period past its end, and an evenly sampled float32 logger's 10 ms
    file was taken as uneven (resampled at 1 ms, 1.701 s); stamps within a thousandth of a
    step of an even grid are now that grid, as a record's are."""
    rig = digtwin.load_rig()
    t = (np.arange(171) * 0.01).astype(np.float32).astype(float)
    r = Reference.from_arrays(rig, t, 0.02 + 0.01 * t, np.full(t.size, 0.142))
    assert r.dt == 0.01 and r.table.shape[0] == 171 and r.duration == pytest.approx(1.7, abs=1e-12)
    r = Reference.from_arrays(rig, [0, 0.5, 1.0, float(np.float32(1.7))], [0.02, 0.02, 0.05, 0.05],
                              [0.142, 0.142, 0.15, 0.15])
    assert r.duration == pytest.approx(1.7, abs=1e-12)
    s = digtwin.simulate(rig, r).summary()
    assert s["duration_s"] == pytest.approx(1.7) and not any("the run ends at" in w for w in s["warnings"])


def test_twenty_first_corpus_finds_task_units(tmp_path, capsys):
    """The twenty-first corpus: a task value carrying its own unit beside a 'unit' key that
    says another ("40 mm/s" with unit = "cm/s", or "bar") dropped the key silently, where a
    rig file refuses the same."""
    import tomllib
    from importlib import resources
    import tomli_w
    tree = tomllib.loads(resources.files("digtwin").joinpath("data/dig_task.toml").read_text())
    tree.setdefault("limits", {}).setdefault("horizontal", {})["velocity"] = {"value": "40 mm/s", "unit": "cm/s"}
    f = tmp_path / "t.toml"
    f.write_text(tomli_w.dumps(tree))
    code, out, err = _run(["plan", "--task", str(f), "--out", str(tmp_path / "p")], capsys)
    assert code == 2 and "value '40 mm/s' carries the unit 'mm/s' and 'unit' says 'cm/s'" in err, err
    tree["limits"]["horizontal"]["velocity"] = {"value": "40 mm/s", "unit": "mm/s"}        # the same unit twice: fine
    f.write_text(tomli_w.dumps(tree))
    code, out, err = _run(["plan", "--task", str(f), "--out", str(tmp_path / "p")], capsys)
    assert code == 0, err


def test_twenty_first_corpus_finds_dt_longer_than_reference():
    """The twenty-first corpus: `Reference.from_arrays(..., dt=10)` on a 1.7 s reference was
    stretched to cover its last row and ran 10 s; a dt longer than the reference is refused
    before the grid is stretched."""
    rig = digtwin.load_rig()
    t = np.arange(171) * 0.01
    with pytest.raises(digtwin.ParameterError, match="dt = 10 s is longer than the reference"):
        Reference.from_arrays(rig, t, 0.02 + 0.01 * t, np.full(t.size, 0.142), dt=10.0)
    r = Reference.from_arrays(rig, t, 0.02 + 0.01 * t, np.full(t.size, 0.142), dt=1.0)
    assert r.duration == pytest.approx(2.0)        # two steps cover 1.7 s: held 0.3 s past it


def test_twenty_first_corpus_finds_typed_times(tmp_path, capsys):
    """The twenty-first corpus: typed time columns lost their unit (a timedelta64[ms] array in
    the API, a Parquet duration[ms] column in the CLI, read as their counts of ms: a 1.7 s
    reference ran 1700 s). They are read in seconds; a timestamp as seconds since the epoch."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    from digtwin import io
    rig = digtwin.load_rig()
    ms = np.arange(171) * 10
    x = 0.02 + 1e-5 * ms
    r = Reference.from_arrays(rig, ms.astype("timedelta64[ms]"), x, np.full(ms.size, 0.142))
    assert r.duration == pytest.approx(1.7) and r.dt == pytest.approx(0.01)
    stamps = np.datetime64("2026-12-24T10:00:00", "ms") + ms.astype("timedelta64[ms]")
    r = Reference.from_arrays(rig, stamps, x, np.full(ms.size, 0.142))
    assert r.duration == pytest.approx(1.7, abs=1e-6) and r.t0 == pytest.approx(1798106400.0, abs=1e-6)   # date -d 2026-12-24T10:00Z +%s
    with pytest.raises(digtwin.ParameterError, match="xp .* is a time"):
        Reference.from_arrays(rig, ms * 1e-3, ms.astype("timedelta64[ms]"), np.full(ms.size, 0.142))
    for typ, name in ((pa.duration("ms"), "d"), (pa.timestamp("us"), "ts"), (pa.duration("ms"), "t [ms]")):
        t = pa.array(ms.astype("timedelta64[ms]")) if typ == pa.duration("ms") else pa.array(stamps).cast(typ)
        f = tmp_path / f"{name[:2].strip()}.parquet"
        pq.write_table(pa.table({name: t, "xp": x, "xm": np.full(ms.size, 0.142)}), f)
        cols = io.read_columns(f)
        base = name.split("[")[0].strip()
        assert cols["_units"][base] == "s" and cols[base][-1] - cols[base][0] == pytest.approx(1.7, abs=1e-6)
    f = tmp_path / "ref.parquet"
    pq.write_table(pa.table({"t": pa.array(ms.astype("timedelta64[ms]")), "xp": x, "xm": np.full(ms.size, 0.142)}), f)
    code, out, err = _run(["simulate", str(f), "--out", str(tmp_path / "s")], capsys)
    assert code == 0, err
    assert json.loads((tmp_path / "s" / "summary.json").read_text())["summary"]["duration_s"] == pytest.approx(1.7)
    bad = tmp_path / "bad.parquet"
    pq.write_table(pa.table({"t [mm]": pa.array(ms.astype("timedelta64[ms]")), "xp": x,
                             "xm": np.full(ms.size, 0.142)}), bad)
    code, out, err = _run(["simulate", str(bad)], capsys)
    assert code == 2 and "duration[ms] column (a time)" in err and "'mm'" in err, err


def test_twenty_second_corpus_finds_side_files_on_the_set(tmp_path, capsys, monkeypatch):
    """The twenty-second corpus: a side file naming the --out folder itself (`--write-rig I3
    --out I3`, `--learned LL --out LL`) exited 0 with the set's records and figures lost and
    the file left as a staging folder beside it; one naming the set's manifest.json
    overwrote it (or was overwritten). Both are refused, nothing written."""
    monkeypatch.chdir(tmp_path)
    cases = [(["identify", "breakaway", "--actuator", "tilt", "--simulate", "--out", "I3", "--write-rig", "I3"],
              "--write-rig = 'I3' is the --out folder itself"),
             (["identify", "breakaway", "--actuator", "tilt", "--simulate", "--out", "X", "--write-spread",
               "X/manifest.json"], "writes a manifest.json of its own"),
             (["dig", "--controller", "ilc", "--cycles", "2", "--learned", "LL", "--out", "LL"],
              "--learned = 'LL' is the --out folder itself"),
             (["identify", "breakaway", "--actuator", "tilt", "--simulate", "--out", "P/sub", "--write-rig", "P"],
              "--write-rig = 'P' is a folder above the --out folder 'P/sub'")]
    for argv, msg in cases:
        code, out, err = _run(argv, capsys)
        _one_line_error(code, err)
        assert msg in err, err
    assert sorted(os.listdir(tmp_path)) == []


def test_twenty_second_corpus_finds_reference_file_named(tmp_path, capsys):
    """The twenty-second corpus: a reference file's time column not increasing (a repeated
    stamp) was refused without naming the file, as its other rows' errors are."""
    f = tmp_path / "duprow.csv"
    f.write_text("t [s],xp [m],xm [m]\n0,0.02,0.142\n1,0.02,0.142\n1,0.03,0.142\n2,0.03,0.142\n")
    code, out, err = _run(["simulate", str(f)], capsys)
    _one_line_error(code, err)
    assert "duprow.csv': time column is not increasing at sample 3: t = 1 then 1 s (line 4 of the file)" in err, err


def test_twenty_second_corpus_finds_thesis_records(tmp_path, capsys):
    """The twenty-second corpus: a thesis-formulation run wrote its load pressure as chamber
    1's (at -4.5 bar, under the cavitation floor) and zeros as chamber 2's. Its record holds
    pl_h, pl_t, and asking it for a chamber pressure says why there is none."""
    rig = digtwin.load_rig()
    ref = Reference.step(rig, xp0=0.2, xm0=0.142, xp1=0.21, xm1=0.15, t_step=0.1, duration=0.5)
    r = digtwin.simulate(rig, ref, formulation="thesis")
    names, data = r.table()
    assert "pl_h" in names and "pl_t" in names and not any(n[:2] in ("p1", "p2") for n in names)
    s = r.summary()
    assert s["peak_pressure_bar"]["load_t"] == pytest.approx(float(np.max(r.pl_t)) / 1e5)
    with pytest.raises(AttributeError, match="one load pressure per actuator"):
        r.p1_h
    r2 = digtwin.simulate(rig, ref)
    assert "p1_h" in r2.table()[0] and "pl_h" not in r2.table()[0]
    code, out, err = _run(["simulate", "--step", "--to", "0.21,0.15", "--duration", "0.5", "--t-step", "0.1", "--formulation", "thesis",
                           "--out", str(tmp_path / "th")], capsys)
    assert code == 0, err
    head = (tmp_path / "th" / "simulation.csv").read_text().splitlines()[0]
    assert "pl_h [Pa]" in head and "p1_h" not in head and "p2_t" not in head


def test_twenty_second_corpus_finds_reference_arrays(tmp_path, capsys):
    """The twenty-second corpus: float32 1 kHz stamps in the API ran one sample long (the
    median of their rounded steps, 0.99998713 ms, was taken for the step: 1.001 s for
    1.0 s); an (n, 1) time column was "1001 samples: at least 2 are needed"; a Parquet null
    was reported as a nan the file does not hold."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    rig = digtwin.load_rig()
    for T in (1.0, 2.5, 14.347):
        t = np.arange(0, T + 5e-4, 1e-3).astype(np.float32)
        r = digtwin.simulate(rig, (t, np.full(t.size, 0.02), np.full(t.size, 0.142)))
        assert r.summary()["duration_s"] == pytest.approx(T, abs=1e-9) and r.t.size == t.size
    t = np.arange(0, 1.0005, 0.001)
    with pytest.raises(digtwin.ParameterError, match=r"shape \(1001, 1\): give a 1-D array"):
        digtwin.simulate(rig, (t[:, None], np.full(t.size, 0.02), np.full(t.size, 0.142)))
    f = tmp_path / "null.parquet"
    pq.write_table(pa.table({"t": [0.0, 1.0, 2.0], "xp": [0.02, None, 0.02], "xm": [0.142] * 3}), f)
    code, out, err = _run(["simulate", str(f)], capsys)
    _one_line_error(code, err)
    assert "column 'xp' has 1 null value(s), the first at sample 2" in err, err


def test_twenty_second_corpus_finds_an_old_set_that_stays(tmp_path, capsys, monkeypatch):
    """The twenty-second corpus: an old set that cannot be removed after the swap (a file
    made immutable) stayed beside the folder as a hidden staging folder, without a word.
    The command still succeeds (the folder holds the new set) and says what is left."""
    import digtwin.outputset as outputset
    monkeypatch.chdir(tmp_path)
    assert main(["linear", "--actuator", "tilt", "--out", "IM"]) == 0
    capsys.readouterr()
    real = shutil.rmtree

    def stuck(path, ignore_errors=False, onerror=None):
        if onerror is not None:
            onerror(os.unlink, str(Path(path) / "rig.toml"), (PermissionError, PermissionError(1, "Operation not "
                                                                                               "permitted"), None))
            return
        return real(path, ignore_errors=ignore_errors)

    monkeypatch.setattr(outputset.shutil, "rmtree", stuck)
    code, out, err = _run(["linear", "--actuator", "horizontal", "--out", "IM"], capsys)
    monkeypatch.setattr(outputset.shutil, "rmtree", real)
    assert code == 0 and verify(tmp_path / "IM")["complete"]
    left = [p for p in tmp_path.iterdir() if p.name.startswith(".IM.")]
    assert len(left) == 1 and f"it is left as {left[0].name}" in err and "Operation not permitted" in err, err
    assert len(err.strip().splitlines()) == 1


def test_twenty_second_corpus_finds_simulate_budgets(tmp_path, capsys, monkeypatch):
    """The twenty-second corpus: `simulate --out` of a 44 s run at 10 us passed the 2 GiB
    memory check (the record alone, 1.97 GiB) and peaked at 6.3 GB writing 2.1 GB of files;
    DIGTWIN_OUTPUT_BUDGET did not apply to simulate. Both are checked before the run, the
    record's files counted as a copy per writer."""
    monkeypatch.chdir(tmp_path)
    code, out, err = _run(["simulate", "--step", "--duration", "44", "--sample-time", "10us", "--out", "big"], capsys)
    _one_line_error(code, err)
    assert "DIGTWIN_OUTPUT_BUDGET" in err and "--sample-time" in err, err
    monkeypatch.setenv("DIGTWIN_OUTPUT_BUDGET", "100 GiB")
    code, out, err = _run(["simulate", "--step", "--duration", "44", "--sample-time", "10us", "--out", "big"], capsys)
    _one_line_error(code, err)
    assert "and its files" in err and "DIGTWIN_MEMORY_BUDGET" in err, err
    monkeypatch.setenv("DIGTWIN_OUTPUT_BUDGET", "10 KiB")
    code, out, err = _run(["simulate", "--step", "--duration", "1", "--out", "ob"], capsys)
    _one_line_error(code, err)
    assert "1001 samples" in err and not (tmp_path / "ob").exists()
    assert _run(["simulate", "--step", "--duration", "1"], capsys)[0] == 0       # no files: no output budget


def test_twenty_second_corpus_finds_step_times(tmp_path, capsys):
    """The twenty-second corpus: `--t-step 2.9999999` was echoed as '3 s'; `--t-step 0.0006`
    was refused as a step at the first sample, though (as 1.0006 lands at 1.001) it lands
    on the second; a step lands on the first sample at or after t_step."""
    code, out, err = _run(["simulate", "--step", "--to", "0.1,0.15", "--duration", "3", "--t-step=2.9999999"], capsys)
    _one_line_error(code, err)
    assert "--t-step = '2.9999999'" in err and "last sample" in err, err
    rig = digtwin.load_rig()
    r = Reference.step(rig, xp0=0.02, xm0=0.142, xp1=0.1, t_step=0.0006, duration=0.01)
    assert r.table[0, 0] == 0.02 and r.table[1, 0] == 0.1
    with pytest.raises(digtwin.ParameterError, match=r"t_step = 0 s: a step at the first sample"):
        Reference.step(rig, xp0=0.02, xm0=0.142, xp1=0.1, t_step=0.0, duration=0.01)


def test_twenty_second_corpus_finds_table_shapes(tmp_path, capsys):
    """The twenty-second corpus: a .mat holding a ref matrix and a 'units' struct was "no
    numeric column vectors" (the units struct was taken for a struct of columns); a CSV
    whose lines end in a comma was "no header row of column names". Both read; a value
    under an empty header cell is refused by its line."""
    from scipy.io import savemat
    t = np.arange(0, 1.0005, 0.001)
    savemat(tmp_path / "refmm.mat", {"ref": np.column_stack([t * 1e3, np.full(t.size, 20.0), np.full(t.size, 142.0)]),
                                     "units": {"t": "ms", "xp": "mm", "xm": "mm"}})
    code, out, err = _run(["simulate", str(tmp_path / "refmm.mat"), "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["summary"]["duration_s"] == pytest.approx(1.0)
    f = tmp_path / "trail.csv"
    f.write_text("t [s],xp [m],xm [m],\n" + "".join(f"{x:.3f},0.02,0.142,\n" for x in t))
    code, out, err = _run(["simulate", str(f), "--json"], capsys)
    assert code == 0 and json.loads(out)["summary"]["duration_s"] == pytest.approx(1.0), err
    f.write_text("t,xp,xm,\n0,0.02,0.142,\n1,0.02,0.142,5\n")
    code, out, err = _run(["simulate", str(f)], capsys)
    _one_line_error(code, err)
    assert "line 3 has a value (5) after its 3 named columns" in err, err


def test_twenty_third_corpus_finds_learned_files(tmp_path, capsys, monkeypatch):
    """The twenty-third corpus: a learned file edited to 0.5 A (11 times the valve's rated
    current; the law gives at most half of it) was applied, and the cycle re-planned
    slower blaming the valve; a ragged row gave NumPy's "inhomogeneous shape"; a `true`
    or a "0.001" string was taken as a current. Each is refused by its value and row."""
    monkeypatch.chdir(tmp_path)
    assert main(["dig", "--controller", "ilc", "--cycles", "2", "--learned", "L.json", "--out", "a"]) == 0
    capsys.readouterr()
    good = json.loads((tmp_path / "L.json").read_text())
    edits = [(lambda j: [r.__setitem__(0, 0.5) for r in j["current_A"][1000:1010]],
              "horizontal current reaches 500 mA (sample 1000), beyond the 22.5 mA"),
             (lambda j: j["current_A"].__setitem__(5, [0.0]), "current_A row 5 = [0.0] must be [horizontal, tilt]"),
             (lambda j: j["current_A"][7].__setitem__(1, True), "current_A row 7"),
             (lambda j: j["current_A"][7].__setitem__(1, "0.001"), "current_A row 7")]
    for edit, msg in edits:
        j = json.loads(json.dumps(good))
        edit(j)
        (tmp_path / "E.json").write_text(json.dumps(j))
        code, out, err = _run(["dig", "--controller", "ilc", "--cycles", "2", "--learned", "E.json", "--out", "b"],
                              capsys)
        _one_line_error(code, err)
        assert msg in err and not (tmp_path / "b").exists(), err
        assert json.loads((tmp_path / "E.json").read_text()) == j          # the file left as it was


def test_twenty_third_corpus_finds_gui_provenance(tmp_path, capsys):
    """The twenty-third corpus: the toolbox's Save folder held a plan for a rig recorded
    nowhere (no rig.toml, no run.json), so its task planned on the default rig saturated
    the valve. It holds both; `plan --rig F/rig.toml F/task.toml` makes the same plan."""
    from digtwin.gui import ToolboxSession
    rig = digtwin.load_rig(overrides={"horizontal.valve.nominal_flow": "7.6 l/min"})
    s = ToolboxSession(rig)
    s.save(tmp_path / "g")
    names = {p.name for p in (tmp_path / "g").iterdir()}
    assert {"rig.toml", "run.json", "task.toml", MANIFEST} <= names and verify(tmp_path / "g")["complete"]
    assert digtwin.load_rig(tmp_path / "g" / "rig.toml").horizontal.valve.nominal_flow == pytest.approx(
        rig.horizontal.valve.nominal_flow)
    code, out, err = _run(["plan", str(tmp_path / "g" / "task.toml"), "--rig", str(tmp_path / "g" / "rig.toml"),
                           "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["duration_s"] == pytest.approx(s.trajectory.duration, rel=1e-9)


def test_twenty_third_corpus_finds_session_and_bench(tmp_path, capsys):
    """The twenty-third corpus: `ToolboxSession.set_limit_scale(1e-9)` kept a scale no task
    may hold, and save() then failed naming a limit never set; `bench` printed raw
    fractions (0.3333333333333333) as progress and its folder had no run.json."""
    from digtwin.gui import ToolboxSession
    s = ToolboxSession(digtwin.load_rig())
    with pytest.raises(digtwin.ParameterError, match=r"limit scale = 1e-09: limit horizontal.velocity"):
        s.set_limit_scale(1e-9)
    assert s.limit_scale == 1.0 and s.save(tmp_path / "g")
    code, out, err = _run(["bench", "learn", "--quick", "--out", str(tmp_path / "b")], capsys)
    assert code == 0, err
    assert "bench learn: 33 % done" in err and "0.333" not in err, err
    assert (tmp_path / "b" / "run.json").is_file() and verify(tmp_path / "b")["complete"]


def test_twenty_third_corpus_finds_learned_on_another_rig(tmp_path, capsys, monkeypatch):
    """The twenty-third corpus: a learned file from a rig with 300 N seals, used on the
    default rig, planned the cycle with that rig's re-planned limits (14.76 s for 14.35 s)
    and said nothing. The file holds the rig it was learned on; another rig, and the
    re-planned limits, are said."""
    monkeypatch.chdir(tmp_path)
    assert main(["dig", "--controller", "ilc", "--cycles", "2", "--set", "horizontal.friction.coulomb=300",
                 "--learned", "L.json", "--out", "a"]) == 0
    capsys.readouterr()
    assert json.loads((tmp_path / "L.json").read_text())["rig_values"]["horizontal.friction.coulomb"] == 300.0
    shutil.copyfile(tmp_path / "L.json", tmp_path / "L300.json")
    code, out, err = _run(["dig", "--controller", "ilc", "--cycles", "1", "--learned", "L.json", "--out", "b"], capsys)
    assert code == 0, err
    assert "learned on another rig (horizontal.friction.coulomb = 300 N there, 46 N here" in out, out
    code, out, err = _run(["dig", "--controller", "ilc", "--cycles", "1", "--set", "horizontal.friction.coulomb=300",
                           "--learned", "L300.json", "--out", "c"], capsys)
    assert code == 0 and "another rig" not in out, err


def test_twenty_third_corpus_finds_friction_records_in_bar(tmp_path, capsys):
    """The twenty-third corpus: friction and breakaway records whose dp was bar headed [Pa]
    were refused as negative friction ("the pressure difference or the speeds may have the
    wrong sign"), sending the user to the signs; a flow record's same slip was named."""
    import csv
    for kind, act in (("friction", "tilt"), ("breakaway", "horizontal")):
        assert main(["identify", kind, "--actuator", act, "--simulate", "--out", str(tmp_path / "id")]) == 0
        capsys.readouterr()
        rows = list(csv.reader(open(tmp_path / "id" / f"{kind}_{act}.csv")))
        a = np.array(rows[1:], float)
        a[:, rows[0].index("dp [Pa]")] /= 1e5
        f = tmp_path / f"{kind}_{act}_bar.csv"
        f.write_text(",".join(rows[0]) + "\n" + "\n".join(",".join(f"{v:.10g}" for v in r) for r in a) + "\n")
        code, out, err = _run(["identify", kind, "--actuator", act, "--from-csv", str(f)], capsys)
        _one_line_error(code, err)
        assert f"the {kind} record of the {act} actuator has |dp| at most" in err and "bar or kPa headed [Pa]" in err


def test_twenty_third_corpus_finds_designs_bound_by_the_p_gain(tmp_path, capsys):
    """The twenty-third corpus: the pressure-feedback design searched Cp only up to 200 times
    the seed's P loop's, so a small controller.kp_tilt capped it without a word (kp = 0:
    Cp 0.0002 A/m, the tilt 174 mm off, margins 105 dB / 180 deg reported as fine). The
    design no longer depends on kp; ILC with no loop gain names it."""
    from digtwin.feedback import design_feedback
    d = design_feedback(digtwin.load_rig(overrides={"controller.kp_tilt": 0.0}))
    assert d.cp[1] == pytest.approx(19.7796, rel=1e-4)          # the default rig's design (kp_tilt 10)
    assert d.margins[1]["gain_margin_dB"] >= 6.0 - 1e-6 and d.margins[1]["phase_margin_deg"] >= 45.0 - 1e-6
    assert d.margins[1]["gain_margin_dB"] < 7.0 or d.margins[1]["phase_margin_deg"] < 46.0     # at a margin
    code, out, err = _run(["dig", "--controller", "ilc", "--cycles", "2", "--set", "controller.kp_tilt=0", "--out",
                           str(tmp_path / "x")], capsys)
    _one_line_error(code, err)
    assert "position loop has no gain" in err and "controller.kp_tilt = 0" in err, err


def test_twenty_fourth_corpus_finds_robustness_nominal_of_cycles(tmp_path):
    """The twenty-fourth corpus: `robustness --controller ilc --cycles 2` with nothing varied
    showed a 'nominal' of 0.05 mm, one feedforward cycle's, beside rigs (all the nominal
    one) at 0.018 mm after learning. The nominal rig now runs as the sampled ones do."""
    from digtwin.tasks.robustness import run_robustness
    rig = digtwin.load_rig()
    r = run_robustness(rig, runs=2, controller="ilc", cycles=2, spreads={"supply.bulk_modulus": {"rel_sd": 0.0}})
    s = r.summary
    for k, a in enumerate(("horizontal", "tilt")):
        assert s["nominal"][a]["max_error_mm"] == pytest.approx(r.errors[0, k] * 1e3, rel=1e-6)


def test_twenty_fourth_corpus_finds_setpoints_counted_two_ways(tmp_path, capsys):
    """The twenty-fourth corpus: setpoints were counted from 0 in the task's messages (the
    unreachable error, the blend note, plan.json) and from 1 in the holding warning, so
    'setpoint 1' meant two different setpoints in one run; a straight line out of the
    workspace was named by its internal sample ('point 5'). All count from 1, as a user
    counts [[setpoints]]; the line is named by the setpoints it joins."""
    from importlib import resources
    text = (resources.files("digtwin") / "data" / "dig_task.toml").read_text()
    task = tmp_path / "un.toml"
    task.write_text(text.replace("y = -0.12", "y = -0.9", 1))     # the second setpoint
    code, out, err = _run(["plan", str(task)], capsys)
    _one_line_error(code, err)
    assert "setpoint 2 (x=0.78, y=-0.9) m is outside the workspace" in err, err
    blend = tmp_path / "bl.toml"
    blend.write_text(text.replace('kind = "dynamic"', 'kind = "dynamic"\nblend = "5 mm"'))
    code, out, err = _run(["plan", str(blend), "--set", "supply.return_pressure=69", "--out", str(tmp_path / "p")],
                          capsys)
    assert code == 0
    from digtwin.io import load_task
    dynamic = [i + 1 for i, sp in enumerate(load_task(blend, digtwin.load_rig()).setpoints) if not sp.static]
    assert f"the blend of setpoint(s) {', '.join(map(str, dynamic))} rounds no corner" in out, out
    # the holding warning names the first setpoint the horizontal cannot hold, counted from 1
    assert "at setpoint 3 (0.800, -0.220) m the horizontal cylinder" in out, out
    line = tmp_path / "line.toml"
    line.write_text('name = "line"\n[[setpoints]]\nx = 0.7225\ny = -0.2276\nkind = "static"\n[[setpoints]]\n'
                    'x = 0.7242\ny = 0.2163\nkind = "static"\npath = "line"\n')
    code, out, err = _run(["plan", str(line)], capsys)
    _one_line_error(code, err)
    assert "the straight line from setpoint 1 to setpoint 2 leaves the workspace at (x=0.72" in err, err
    code, out, err = _run(["kinematics", "forward", "--xp", "20,30 mm", "--xm", "0.1"], capsys)
    _one_line_error(code, err)
    assert "pistons at index 0 (xp=20" in err, err


def test_twenty_fourth_corpus_finds_a_radian_soil_angle_read_in_degrees():
    """The twenty-fourth corpus: a task dict's friction_angle = 0.5236 (30 deg in radians)
    was read as 0.52 deg, the file's bare-angle convention, and passed the (0, 60] deg
    check. A bare angle below 2 now asks for its unit; with it, or as degrees, it reads."""
    import tomllib
    from importlib import resources
    from digtwin.errors import ParameterError
    from digtwin.trajectory.task import task_from_dict
    rig = digtwin.load_rig()
    tree = tomllib.loads((resources.files("digtwin") / "data" / "dig_task.toml").read_text())
    for value, rad in ((30, math.radians(30)), ("0.5236 rad", 0.5236), (2, math.radians(2)), ("1 deg", math.radians(1))):
        tree["soil"]["friction_angle"] = value
        assert task_from_dict(rig, tree).soil.friction_angle == pytest.approx(rad, rel=1e-12)
    tree["soil"]["friction_angle"] = 0.5236
    with pytest.raises(ParameterError, match=r'soil.friction_angle = 0.5236 has no unit.*"0.5236 rad" \(30 deg\)'):
        task_from_dict(rig, tree)


def test_twenty_fourth_corpus_finds_three_model_w0_and_a_hold_taken_silently(capsys):
    """The twenty-fourth corpus: `identify frf --simulate --hold "2 ms"` fitted a 1 ms virtual
    record with a 2 ms hold without a word (E 7 % off); at one pose the package gave three
    'model' w0 (2.26, the numerical linearisation, identify's model's own) and identify's
    interval excluded its model's own, unexplained. The hold is refused with --simulate;
    each w0 says what it is, and a model's own outside the interval is said to be the fit's
    structural error, not noise."""
    code, out, err = _run(["identify", "frf", "--simulate", "--actuator", "horizontal", "--hold", "2 ms"], capsys)
    _one_line_error(code, err)
    assert "--hold 2 ms with --simulate" in err and '--set "controller.sample_time=2 ms"' in err, err
    # a controller that holds its output 1 s cannot drive a 600 rad/s response (a measured record)
    from digtwin.errors import ParameterError
    from digtwin.identify import identify_frf
    from digtwin.identify.workflow import run_experiment
    rig = digtwin.load_rig()
    rec = run_experiment(rig, "frf", "tilt")
    with pytest.raises(ParameterError, match="Nyquist"):
        identify_frf(rig, rec["data"] if "data" in rec else rec, "tilt", hold=1.0)
    from digtwin.identify.workflow import identify_record      # the API's refusal is the CLI's rule
    with pytest.raises(ParameterError, match=r"hold 2 ms with a simulated record: its controller held for 1 ms"):
        identify_record(rig, "frf", "tilt", rec["data"] if "data" in rec else rec, simulated=True, hold=2e-3)
    code, out, err = _run(["linear", "--actuator", "horizontal", "--xp", "0.202", "--xm", "0.14"], capsys)
    assert code == 0 and "the two differ here" in out and "the mass matrix's coupling" in out, out
    code, out, err = _run(["linear", "--actuator", "horizontal", "--xp", "0.02", "--xm", "0.142"], capsys)
    assert code == 0 and "the two differ" not in out, out          # decoupled at the start pose
    code, out, err = _run(["identify", "frf", "--simulate", "--actuator", "horizontal"], capsys)
    assert code == 0 and "the model's own (its linearisation at this pose through the same fit)" in out
    assert "note: the model's own lies outside the 95 % interval (w0 +0.4" in out, out


def test_a_unitless_table_override_is_refused_not_read_in_bar():
    """Left from the twenty-second corpus: `load_rig(overrides={"supply.pressure": {"value":
    70}})` was 70 bar (a rig file's unitless table is in the edge unit) while a bare 70 is
    70 Pa (the API's SI): one API, two readings of one number. A unitless numeric table is
    refused; with its unit, or bare, it reads; a choice field needs none."""
    from digtwin.errors import ParameterError
    with pytest.raises(ParameterError, match=r"supply.pressure = \{'value': 70\} is a table without a unit.*'bar'"):
        digtwin.load_rig(overrides={"supply.pressure": {"value": 70}})
    for raw in ({"value": 70, "unit": "bar"}, {"value": "70 bar", "source": "gauge"}, 7e6, "70 bar"):
        assert digtwin.load_rig(overrides={"supply.pressure": raw}).supply.pressure == pytest.approx(7e6)
    assert digtwin.load_rig(overrides={"horizontal.friction.law": {"value": "lugre"}}).horizontal.friction.law == "lugre"
    r = digtwin.load_rig()
    assert digtwin.load_rig(overrides=r.values()).values() == r.values()


def test_twenty_fifth_corpus_finds_boolean_arrays_read_as_metres():
    """The twenty-fifth corpus: a bool scalar was refused, but [False], np.array(True) and a
    bool reference column were read as 0 m / 1 m (simulate ran on xp = 0 m without a word);
    an out-of-stroke element of a 2-D array raised a bare TypeError. Booleans anywhere are
    refused by name; a 2-D element is named by its index tuple."""
    from digtwin.errors import ParameterTypeError, UnreachableError
    rig = digtwin.load_rig()
    for v in ([False], np.array(True), [True, 0.5], [[0.1], [True]], np.zeros(3, bool)):
        with pytest.raises(ParameterTypeError, match=r"xp = .* holds booleans \(True/False\): it must be numbers \[m\]"):
            digtwin.forward(rig, v, 0.142)
    t = np.arange(0.0, 1.0, 1e-3)
    with pytest.raises(ParameterTypeError, match="reference column xp .* holds booleans"):
        digtwin.simulate(rig, (t, np.zeros_like(t, bool), np.full_like(t, 0.142)))
    with pytest.raises(UnreachableError, match=r"pistons at index \(1, 0\) \(xp=0.5, xm=0.142\) m"):
        digtwin.forward(rig, [[0.1], [0.5]], 0.142)
    with pytest.raises(UnreachableError, match=r"point at index \(1, 0\) \(x=2, y=0\) m is outside"):
        digtwin.backward(rig, [[0.8], [2.0]], [[0.0], [0.0]])
    x, y = digtwin.forward(rig, [[0.1], [0.2]], 0.142)                 # 2-D in, 2-D out
    assert np.shape(x) == (2, 1) and float(x[1, 0]) == pytest.approx(digtwin.forward(rig, 0.2, 0.142)[0])


def test_twenty_fifth_corpus_finds_more_workers_than_the_machine_runs(tmp_path, capsys):
    """The twenty-fifth corpus: `sweep --workers 200` on 2 cores ended after 85 s in
    "internal error: KilledWorker" with dozens of Dask lines (each worker got 1/200 of the
    memory, below the 216 MiB one takes), and --workers 1000 ran for minutes, 9 GB and
    growing. A local cluster is refused beyond 4 workers a core and the memory at 300 MiB
    a worker, before anything starts."""
    from digtwin.errors import ParameterError
    from digtwin.tasks.sweep import WORKERS_PER_CORE, local_cluster, max_local_workers
    most, why = max_local_workers()
    cores = len(os.sched_getaffinity(0))
    assert 1 <= most <= WORKERS_PER_CORE * cores
    code, out, err = _run(["sweep", "--set", "tilt.valve.nominal_flow=15:19:2", "--workers", str(most + 1),
                           "--out", str(tmp_path / "s")], capsys)
    _one_line_error(code, err)
    assert f"--workers {most + 1}: this machine runs at most {most} local workers ({why})" in err, err
    assert not (tmp_path / "s").exists()
    with pytest.raises(ParameterError, match=f"workers = {most + 1}: a local cluster here runs 1 to {most}"):
        local_cluster(most + 1)


def test_twenty_fifth_corpus_finds_a_delay_advised_on_a_delay_free_record(capsys):
    """The twenty-fifth corpus: `identify frf --simulate --actuator tilt` (a record without
    delay, at a coupled pose) advised --delay estimate because a 0.68 ms delay lowered
    chi2_red from 527 to 463; taking the advice moved w0 from 315 to 364 rad/s and E to
    1.18 GPa against the 0.835 the record was made with. A delay or a fitted valve is
    advised only when it explains the record (chi2_red <= 2) or halves its misfit; a smaller
    drop is said not to be the cause. A true delay is still named (tests/test_foreign_records.py)."""
    code, out, err = _run(["identify", "frf", "--simulate", "--actuator", "tilt"], capsys)
    assert code == 0
    assert "--delay estimate" not in out and "--fit-valve):" not in out, out
    assert "lower chi2_red only to 463 / 454: not the cause" in out, out


def test_twenty_fifth_corpus_finds_long_out_names(tmp_path, capsys, monkeypatch):
    """The twenty-fifth corpus: --out names of 235 to 255 characters (legal on Linux) failed
    with "NAME: File name too long", from the staging folder's name beside them; a part
    longer than 255 left the empty parent the run had made. Side names keep at most 200
    bytes of the name (and a hash of it); a part too long is refused up front."""
    from digtwin.outputset import SIDE_NAME_MAX, side_name
    monkeypatch.chdir(tmp_path)
    for n in (235, 250, 255):
        name = "g" * n
        for _ in range(2):                                       # made, then replaced
            code, out, err = _run(["plan", "--out", name], capsys)
            assert code == 0, err
            assert verify(tmp_path / name)["complete"]
        assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []
        assert side_name(name) == (name if n <= SIDE_NAME_MAX else side_name(name)) and len(side_name(name)) <= 200
    assert side_name("a" * 300) != side_name("a" * 301)
    code, out, err = _run(["plan", "--out", "np2/" + "b" * 256 + "/c"], capsys)
    _one_line_error(code, err)
    assert "is 256 bytes long, more than a name may have here (255)" in err and "--out" in err, err
    assert not (tmp_path / "np2").exists()


def test_twenty_fifth_corpus_finds_a_bad_mplbackend_unnamed(tmp_path):
    """The twenty-fifth corpus: MPLBACKEND=nonsense gave matplotlib's "Key backend: 'nonsense'
    is not a valid value for backend ...", which names no variable. It names MPLBACKEND."""
    env = {**os.environ, "MPLBACKEND": "nonsense"}
    r = subprocess.run([sys.executable, "-m", "digtwin", "workspace", "--out", str(tmp_path / "w")], env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "environment variable MPLBACKEND = 'nonsense' is not a matplotlib backend (allowed: " in r.stderr
    assert not (tmp_path / "w").exists()


def test_twenty_fifth_corpus_finds_task_values_ignored(tmp_path, capsys):
    """The twenty-fifth corpus: path = "line" on the first setpoint (no segment arrives
    there) was accepted without a word, and description = { a = 1 } too, while name = 3 was
    refused. The first is said not to be used; a description must be text."""
    head = '[[setpoints]]\nx = 0.75\ny = 0\nkind = "static"\n'
    tail = '[[setpoints]]\nx = 0.9\ny = -0.1\nkind = "static"\n'
    first = tmp_path / "first.toml"
    first.write_text(head + 'path = "line"\n' + tail)
    code, out, err = _run(["plan", str(first)], capsys)
    assert code == 0 and "setpoint 1 starts the task: its path = 'line'" in out and "it is not used" in out, out
    desc = tmp_path / "desc.toml"
    desc.write_text("description = { a = 1 }\n" + head + tail)
    code, out, err = _run(["plan", str(desc)], capsys)
    _one_line_error(code, err)
    assert "task description = {'a': 1} must be a string" in err, err
    desc.write_text('description = "a short move"\n' + head + tail)
    code, out, err = _run(["plan", str(desc)], capsys)
    assert code == 0 and "not used" not in out


def test_a_huge_integer_is_shown_by_its_size(capsys):
    """Left from the twenty-second corpus: 10**400 was shown cut to its first 40 digits, a
    number that is not too large, in the very message that called it too large. A long
    integer is shown by its digits' count, a long string by its length."""
    from digtwin.errors import ParameterError
    with pytest.raises(ParameterError, match=r"supply.pressure = 100000000000\.\.\. \(an integer of 401 digits\) "
                                             r"is too large"):
        digtwin.load_rig(overrides={"supply.pressure": 10 ** 400})
    code, out, err = _run(["rig", "show", "--set", f"supply.pressure={10 ** 400}"], capsys)
    _one_line_error(code, err)
    assert "(401 characters) is not a number (with an optional unit): it is not finite" in err and len(err) < 300, err


def test_twenty_sixth_corpus_finds_unitless_forms_read_two_ways():
    """The twenty-sixth corpus: the unitless-table refusal let {"value": "1"} and {"value": 2,
    "unit": ""} through (read in the edge unit, ms, while a bare "1" is 1 s); a soil angle
    written "0.5236" or { value = 0.9 } was read in radians while a bare one is degrees, and
    "30" was refused speaking of 1719 deg; task values refused NumPy scalars; run_cycles
    raised AttributeError / ValueError for a soil name or a malformed learned correction."""
    import tomllib
    from importlib import resources
    from digtwin.errors import ParameterError, ParameterTypeError
    from digtwin.tasks.cycles import run_cycles
    from digtwin.trajectory.task import task_from_dict
    for raw in ({"value": "1"}, {"value": 2, "unit": ""}, {"value": "70"}):
        with pytest.raises(ParameterError, match="is a table without a unit"):
            digtwin.load_rig(overrides={"controller.sample_time": raw})
    assert digtwin.load_rig(overrides={"supply.pressure": {"value": "70 bar"}}).supply.pressure == pytest.approx(7e6)
    rig = digtwin.load_rig()
    tree = tomllib.loads((resources.files("digtwin") / "data" / "dig_task.toml").read_text())
    for value in ("30", {"value": 30}, {"value": 30, "unit": ""}, 30, np.int64(30), "0.5236 rad"):
        tree["soil"]["friction_angle"] = value
        assert task_from_dict(rig, tree).soil.friction_angle == pytest.approx(math.radians(30), rel=1e-4)
    for value in ("0.5236", {"value": 0.9}, 0.9):
        tree["soil"]["friction_angle"] = value
        with pytest.raises(ParameterError, match="has no unit, so it reads in deg"):
            task_from_dict(rig, tree)
    t = task_from_dict(rig, {"setpoints": [{"x": 0.75, "y": 0.0, "kind": "static"},
                                           {"x": np.float32(0.95), "y": -0.22, "kind": "static"}]})
    assert t.setpoints[1].x == pytest.approx(0.95, rel=1e-6)
    for kw in ({"soil": "fee"}, {"soil": 1}, {"learned": "nofile.json"}, {"learned": (1, 2, 3)},
               {"learned": np.zeros((3, 2))}):
        with pytest.raises(ParameterTypeError, match="soil = |learned = "):
            run_cycles(rig, cycles=2, **kw)


def test_twenty_sixth_corpus_a_deleted_working_folder_is_named(tmp_path):
    """The twenty-sixth corpus, F6: with the working folder deleted under the shell, every
    writing command failed with a bare "No such file or directory" (the output checks asked
    for the working folder, and numpy's savetxt resolved its file name against it). A path
    relative to the gone folder is refused by name; an absolute one is written as usual."""
    gone = tmp_path / "gone"
    gone.mkdir()
    code = ("import os, sys; os.makedirs(sys.argv[1], exist_ok=True); os.chdir(sys.argv[1]); os.rmdir(sys.argv[1]); "
            "from digtwin.cli import main; sys.exit(main(sys.argv[2:]))")

    def run(*argv):
        return subprocess.run([sys.executable, "-c", code, str(gone), *argv], capture_output=True, text=True,
                              timeout=300)
    for argv, what in ((["workspace", "--out", "w"], "--out = 'w'"), (["rig", "show", "--rig", "r.toml"], "rig file 'r.toml'"),
                       (["export", "fmu", "--out", "a.fmu"], "--out = 'a.fmu'")):
        r = run(*argv)
        _one_line_error(r.returncode, r.stderr)
        assert f"{what} is relative to the working folder, but the working folder no longer exists" in r.stderr, r.stderr
    r = run("plan", "--out", str(tmp_path / "abs"))
    assert r.returncode == 0, r.stderr
    assert verify(tmp_path / "abs")["complete"], r.stdout
    data = np.loadtxt(tmp_path / "abs" / "trajectory.csv", delimiter=",", skiprows=1)
    assert data.shape[0] > 100 and np.all(np.isfinite(data))


def test_twenty_sixth_corpus_robustness_budget_variation_and_currents(capsys):
    """The twenty-sixth corpus, F9: run_robustness ignored soil_variation on a run of one
    cycle (the CLI refuses it); `robustness --runs 1000000` had no memory budget (it passed
    5.5 GB); PlantStepper (and so the currents FMU) clipped 1000 A to the rated current
    silently, where the record readers refuse 3 x the rated current as mA written as A."""
    from digtwin.errors import ParameterError
    from digtwin.simulate import PlantStepper
    from digtwin.tasks.robustness import RUN_BYTES, run_robustness
    rig = digtwin.load_rig()
    with pytest.raises(ParameterError, match=r"soil_variation = 0\.3 varies the soil from one cycle to the next"):
        run_robustness(rig, runs=2, soil_variation=0.3)
    code, out, err = _run(["robustness", "--runs", "1000000"], capsys)
    _one_line_error(code, err)
    # 1e6 runs at 8 KiB and a cycle's 24 bytes each: 7.65 GiB over the 2 GiB budget; the
    # largest count that fits is named
    most = 2 * 1024 ** 3 // (RUN_BYTES + 24)
    assert f"runs = 1000000 (--runs; 1 cycle each) keeps about 7.65 GiB in memory" in err, err
    assert f"give at most {most} runs" in err, err
    code, out, err = _run(["robustness", "--runs", "100000", "--cycles", "1000", "--controller", "ilc"], capsys)
    _one_line_error(code, err)
    assert f"give at most {2 * 1024 ** 3 // (RUN_BYTES + 24 * 1000)} runs" in err, err
    st = PlantStepper(rig)
    rated = rig.horizontal.valve.rated_current
    st.step(1e-3, 2.5 * rated, 0.0)               # limited to the rated current, as documented
    v_limited = st.outputs()["vp"]
    st2 = PlantStepper(rig)
    st2.step(1e-3, rated, 0.0)
    assert v_limited == pytest.approx(st2.outputs()["vp"], rel=1e-9) and v_limited > 0
    for u in (1000.0, -3.5 * rated):
        with pytest.raises(ParameterError, match=r"u1 = .* A is .* times the horizontal valve's rated 45 mA"):
            st.step(1e-3, u, 0.0)


def test_twenty_sixth_corpus_no_thread_outlives_a_run(tmp_path, capsys, monkeypatch):
    """The twenty-sixth corpus, F5: once in about 76 SIGTERMs during `dig --controller ilc
    --cycles 4`, the interpreter aborted at shutdown ("Fatal Python error: PyThreadState_Get
    ... finalizing"): a daemon thread still alive then (tqdm's monitor, the only Python
    thread a run started) can do that. A run leaves no Python thread behind."""
    import threading
    monkeypatch.chdir(tmp_path)
    before = set(threading.enumerate())
    code, out, err = _run(["robustness", "--runs", "3", "--out", "r"], capsys)
    assert code == 0, err
    left = [t.name for t in threading.enumerate() if t not in before and t.is_alive()]
    assert left == [], left


def test_twenty_seventh_corpus_friction_records_beyond_the_supply_are_refused():
    """The twenty-seventh corpus, F1: identify friction and breakaway took a record whose
    |dp| the supply cannot give (its own record on a rig of 1 bar supply; its dp x 1000,
    Pa headed kPa, wrote a Coulomb friction of 46 kN where the cylinder pushes 7.5 kN at
    most), while identify flow refused one. A |dp| beyond Ps - Pr over more than a
    twentieth of the record is refused by name; the record as it is still fits."""
    from digtwin.errors import ParameterError
    from digtwin.identify.workflow import identify_record, run_experiment
    rig = digtwin.load_rig()
    low = digtwin.load_rig(overrides={"supply.pressure": "1 bar"})
    for kind, act in (("friction", "horizontal"), ("breakaway", "tilt")):
        rec = run_experiment(rig, kind, act)
        data = {k: v for k, v in rec.items() if k != "meta"}
        r = identify_record(rig, kind, act, data)
        assert r.estimates[0].value == pytest.approx(rig.actuator(act).friction.coulomb, rel=0.05)
        with pytest.raises(ParameterError, match=rf"the {kind} record of the {act} actuator has \|dp\| above .* "
                                                 r"beyond what the supply gives \(.* = 1 bar\)"):
            identify_record(low, kind, act, data)
        with pytest.raises(ParameterError, match="beyond what the supply gives .* = 70 bar"):
            identify_record(rig, kind, act, {**data, "dp": data["dp"] * 1000})


def test_twenty_seventh_corpus_export_trajectory_names_its_formats(tmp_path):
    """The twenty-seventh corpus, F2: the API's export_trajectory wrote nothing for an
    unknown format (("xlsx",), ("CSV", "Mat"), ("ros2",), ()) and raised nothing; a
    repeated one passed (the CLI refuses both). Each is refused by name."""
    from digtwin.errors import ParameterError, ParameterTypeError
    from digtwin.io import export_trajectory, write_ros2_trajectory
    from digtwin.tasks.dig import default_dig_task
    rig = digtwin.load_rig()
    traj = digtwin.plan(rig, default_dig_task(rig))
    for formats, words in ((("xlsx",), "'xlsx' is not a trajectory format"), (("CSV", "Mat"), "'CSV' is not"),
                           (("ros2",), "write_ros2_trajectory"), ((), "is empty"), (("csv", "csv"), "'csv' twice")):
        with pytest.raises(ParameterError, match=re.escape(words)):
            export_trajectory(traj, tmp_path, formats=formats)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ParameterTypeError, match="formats = 5"):
        export_trajectory(traj, tmp_path, formats=5)
    with pytest.raises(ParameterTypeError, match="traj = 'x' must be a digtwin Trajectory"):
        export_trajectory("x", tmp_path)
    with pytest.raises(ParameterError, match="joint_names"):
        write_ros2_trajectory(tmp_path / "r.yaml", traj, joint_names=("a",))
    (p,) = export_trajectory(traj, tmp_path, formats="mat")
    assert p.name == "trajectory.mat"
    assert [q.name for q in export_trajectory(traj, tmp_path, formats={"json", "csv"})] == ["trajectory.csv",
                                                                                           "trajectory.json"]


def test_twenty_seventh_corpus_an_input_inside_the_folder_stays(tmp_path, capsys, monkeypatch):
    """The twenty-seventh corpus, F3: `simulate X/trajectory.csv --out X` deleted its own
    input (the plan's set was replaced), while run.json named it. A file the run reads
    from the folder it replaces is kept in the new set, listed in its manifest; one the
    new set rewrites (task.toml of `plan X/task.toml --out X`) is the new one."""
    monkeypatch.chdir(tmp_path)
    assert _run(["plan", "--out", "pp"], capsys)[0] == 0
    before = (tmp_path / "pp" / "trajectory.csv").read_bytes()
    code, out, err = _run(["simulate", "pp/trajectory.csv", "--out", "pp"], capsys)
    assert code == 0, err
    v = verify(tmp_path / "pp")
    assert v["complete"], v
    names = [f["name"] for f in v["files"]]
    assert "trajectory.csv" in names and "simulation.csv" in names and "trajectory.json" not in names, names
    assert (tmp_path / "pp" / "trajectory.csv").read_bytes() == before
    _no_strays(tmp_path)
    # run again from what the set holds: the same result
    first = (tmp_path / "pp" / "simulation.csv").read_bytes()
    assert _run(["simulate", "pp/trajectory.csv", "--out", "pp"], capsys)[0] == 0
    assert (tmp_path / "pp" / "simulation.csv").read_bytes() == first
    assert _run(["plan", "--out", "p2"], capsys)[0] == 0
    assert _run(["plan", "p2/task.toml", "--out", "p2"], capsys)[0] == 0 and verify(tmp_path / "p2")["complete"]


def test_twenty_seventh_corpus_spread_files_take_dotted_and_nested_keys():
    """The twenty-seventh corpus, F4: a spread file written as TOML writes rig files
    (horizontal.valve.nominal_flow = 0.5 unquoted, or [spread.masses]) was refused with a
    suggestion of another parameter. Both forms read as the quoted key does."""
    import tomllib
    from digtwin.errors import ParameterError
    from digtwin.tasks.robustness import parse_spreads
    quoted = parse_spreads(tomllib.loads('[spread]\n"horizontal.valve.nominal_flow" = 0.5\n"masses.beam_mass" = '
                                         '{ rel_sd = 0.03, source = "s" }\n'))
    dotted = parse_spreads(tomllib.loads('[spread]\nhorizontal.valve.nominal_flow = 0.5\n'
                                         'masses.beam_mass = { rel_sd = 0.03, source = "s" }\n'))
    nested = parse_spreads(tomllib.loads('[spread.horizontal.valve]\nnominal_flow = 0.5\n'
                                         '[spread.masses.beam_mass]\nrel_sd = 0.03\nsource = "s"\n'))
    assert quoted == dotted == nested == {"horizontal.valve.nominal_flow": (0.5, ""), "masses.beam_mass": (0.03, "s")}
    with pytest.raises(ParameterError, match="unknown rig parameter 'masses.load_mas'; did you mean 'masses.load_mass'"):
        parse_spreads(tomllib.loads("[spread.masses]\nload_mas = 0.5\n"))


def test_twenty_seventh_corpus_an_interruption_before_the_set_opens_says_nothing_written(tmp_path, capsys,
                                                                                          monkeypatch):
    """The twenty-seventh corpus, F5: a SIGINT during `export fmu --out X` after the
    launcher handed over but before the output set was opened printed a bare
    "digtwin: interrupted (SIGINT)"; it says that nothing was written."""
    import digtwin.budget

    def interrupted():
        raise KeyboardInterrupt
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(digtwin.budget, "memory_budget", interrupted)
    code, out, err = _run(["export", "fmu", "--out", "sgf"], capsys)
    assert code == 130 and err == "digtwin: interrupted (SIGINT): nothing written\n", err
    assert not (tmp_path / "sgf").exists()
    _no_strays(tmp_path)


def test_twenty_seventh_corpus_a_step_to_its_start_is_refused(capsys):
    """The twenty-seventh corpus, F6: `simulate --step --to` equal to the start (given, or
    the start pose) ran with exit 0, where --t-step 0 is refused because nothing steps.
    It is refused; leaving --to out is the hold it was."""
    for argv, words in ((["--start", "0.1,0.1", "--to", "0.1,0.1"], "equals --start"),
                        (["--to", "0.02,0.142"], "equals the start pose (4.17)"),
                        (["--to", "20 mm,142 mm"], "equals the start pose (4.17)")):
        code, out, err = _run(["simulate", "--step", "--duration", "0.2", *argv], capsys)
        _one_line_error(code, err)
        assert words in err and "leave --to out for a hold" in err, err
    code, out, err = _run(["simulate", "--step", "--duration", "0.2"], capsys)
    assert code == 0 and "simulated 0.200 s" in out, out + err


def test_twenty_eighth_corpus_plant_stepper_steps_are_budgeted():
    """The twenty-eighth corpus, F1 and F9: PlantStepper.step(1e9, ...) with the currents
    (a continuous drive) ran for days (h = 1e4 s took 4.9 s) without a check; a current
    just past 3 x the rated one was said to be "3 times" it, and 1e308 A overflowed into a
    warning and "inf times"."""
    from digtwin.errors import ParameterError
    from digtwin.simulate import PlantStepper
    rig = digtwin.load_rig()
    st = PlantStepper(rig)
    with pytest.raises(ParameterError, match=r"step size h = 1e\+09 s is over the 200000 s a step may take"):
        st.step(1e9, 0.0, 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ParameterError, match=r"u1 = 1e\+308 A is far beyond the horizontal valve's rated 45 mA"):
            st.step(1e-3, 1e308, 0.0)
        with pytest.raises(ParameterError, match=r"u1 = 0\.1351 A is 3\.002 times the horizontal valve's rated"):
            st.step(1e-3, 0.1351, 0.0)
    st.step(1e-3, 0.0, 0.0)                      # the stepper goes on after a refused step
    assert st.t == pytest.approx(1e-3)


def test_twenty_eighth_corpus_a_parameter_given_two_ways_is_refused(tmp_path):
    """The twenty-eighth corpus, F3: TOML holds "supply.pressure" (quoted) and
    supply.pressure (dotted, or [supply] pressure) as two keys; a rig or spread file giving
    both lost one value without a word (the later won). Refused, naming the parameter."""
    import tomllib
    from digtwin.errors import ParameterError
    from digtwin.tasks.robustness import parse_spreads
    rig_file = tmp_path / "rg1.toml"
    rig_file.write_text('"supply.pressure" = 50\n[supply]\npressure = 90\n')
    with pytest.raises(ParameterError, match=r"rig parameter supply\.pressure is given twice"):
        digtwin.load_rig(rig_file)
    with pytest.raises(ParameterError, match=r"uncertainty: supply\.pressure is given twice"):
        parse_spreads(tomllib.loads('[spread]\n"supply.pressure" = 0.05\nsupply.pressure = 0.07\n'))
    rig_file.write_text('[supply]\npressure = 90\n')
    assert digtwin.load_rig(rig_file).supply.pressure == pytest.approx(9e6)


def test_twenty_eighth_corpus_a_few_samples_past_what_the_rig_can_hold_are_refused():
    """The twenty-eighth corpus, F4: a breakaway record with every 50th dp sample at 80 bar
    (2 %, below the twentieth the supply rule allowed) fitted Fc = 41 N for the model's
    16.2 N. A sample beyond what the rig can hold across a piston (Ps less the cavitation
    floor, with the sensors' 2 %: 72.3 bar here) is refused, naming the count and the first."""
    from digtwin.errors import ParameterError
    from digtwin.identify.workflow import identify_record, run_experiment
    rig = digtwin.load_rig()
    rec = run_experiment(rig, "breakaway", "tilt")
    data = {k: v for k, v in rec.items() if k != "meta"}
    dp = np.array(data["dp"], float)
    dp[::50] = 8e6
    with pytest.raises(ParameterError, match=rf"has {dp[::50].size} sample\(s\) of \|dp\| up to 80 bar .* \(72\.32 bar "):
        identify_record(rig, "breakaway", "tilt", {**data, "dp": dp})
    dp[::50] = -7.5e6
    with pytest.raises(ParameterError, match="up to 75 bar"):
        identify_record(rig, "breakaway", "tilt", {**data, "dp": dp})


def test_twenty_eighth_corpus_trajectory_files_are_named_and_stay_in_their_folder(tmp_path, capsys, monkeypatch):
    """The twenty-eighth corpus, F2, F7, F8, F9: write_ros2_trajectory wrote joint names
    unquoted ("a, b" became three joints, "null" None) and took duplicates and a rate the
    CLI refuses; export_trajectory's stem "../x" wrote outside its folder, "" hidden files,
    a long one or a NUL raised OSError / ValueError, and a file as out_dir FileExistsError;
    export_fmu in a deleted working folder raised FileNotFoundError; a budget below two runs
    advised "give at most 0 runs"."""
    import yaml
    from digtwin.errors import ParameterError
    from digtwin.fmu import export_fmu
    from digtwin.io import export_trajectory, write_ros2_trajectory
    from digtwin.tasks.dig import default_dig_task
    rig = digtwin.load_rig()
    traj = digtwin.plan(rig, default_dig_task(rig))
    for names, words in ((("a, b", "c"), "'a, b' is not a ROS name"), (("a", "a"), "two joints need two names"),
                         (("1x", "y"), "'1x' is not a ROS name")):
        with pytest.raises(ParameterError, match=re.escape(words)):
            write_ros2_trajectory(tmp_path / "j.yaml", traj, joint_names=names)
    with pytest.raises(ParameterError, match=r"rate = 0\.1 Hz is out of range \[1, 10000\] Hz"):
        write_ros2_trajectory(tmp_path / "j.yaml", traj, rate=0.1)
    with pytest.raises(ParameterError, match="is a folder, not a file"):
        write_ros2_trajectory(tmp_path, traj)
    p = write_ros2_trajectory(tmp_path / "j.yaml", traj, joint_names=("null", "true"))
    msg = yaml.safe_load(p.read_text())
    assert msg["joint_names"] == ["null", "true"] and len(msg["points"][0]["positions"]) == 2
    (tmp_path / "ex").mkdir()
    for stem, words in (("../x", "folder separator"), ("", "is empty"), (".h", "hidden"), ("n\0", "NUL"),
                        ("t" * 300, "longer than 200 bytes"), ("a/b", "folder separator")):
        with pytest.raises(ParameterError, match=re.escape(words)):
            export_trajectory(traj, tmp_path / "ex", stem=stem)
    assert list((tmp_path / "ex").iterdir()) == [] and not (tmp_path / "x.csv").exists()
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ParameterError, match="is a file, not a folder"):
        export_trajectory(traj, tmp_path / "afile")
    gone = tmp_path / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()
    with pytest.raises(ParameterError, match="the working folder no longer exists"):
        export_fmu(rig, "x.fmu")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DIGTWIN_MEMORY_BUDGET", "12 KiB")
    code, out, err = _run(["robustness", "--runs", "3"], capsys)
    _one_line_error(code, err)
    assert "the budget holds 1 run, fewer than the 2 a Monte Carlo needs" in err, err


def test_twenty_eighth_corpus_a_numba_variable_it_cannot_read_is_one_line():
    """The twenty-eighth corpus, F5: NUMBA_NUM_THREADS=abc put numba's RuntimeWarning and
    a nine-line traceback on the terminal and ran on numba's default. Both ways of starting
    the command refuse it in one line, exit 2."""
    env = {**os.environ, "NUMBA_NUM_THREADS": "abc"}
    for cmd in ([str(CLI)], [sys.executable, "-m", "digtwin"]):
        r = subprocess.run([*cmd, "kinematics", "forward", "--xp", "0.2", "--xm", "0.142"], capture_output=True,
                           text=True, env=env, timeout=300)
        _one_line_error(r.returncode, r.stderr)
        assert "environment variable NUMBA_NUM_THREADS = 'abc' is not a value numba can read" in r.stderr, r.stderr
        assert r.stdout == ""


def test_twenty_eighth_corpus_figures_are_reproducible(tmp_path, capsys, monkeypatch):
    """The twenty-eighth corpus, F6: the same run twice gave SVGs that differ in their
    date and in every clip-path id (matplotlib salts them at random). The same figure is
    now the same bytes, PNG and SVG, and so are the .mat files (SciPy had dated their header)."""
    monkeypatch.chdir(tmp_path)
    for out in ("a", "b"):
        assert _run(["plan", "--out", out], capsys)[0] == 0
    for name in ("path.svg", "path.png", "profiles.svg", "profiles.png", "trajectory.csv", "trajectory.mat"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    # the JSON's summary holds the planner's compute time, a measurement of the machine
    ja, jb = (json.loads((tmp_path / o / "trajectory.json").read_text()) for o in ("a", "b"))
    assert ja["summary"].pop("compute_time_s") > 0 and jb["summary"].pop("compute_time_s") > 0
    assert ja == jb
    assert b"<dc:date>" not in (tmp_path / "a" / "path.svg").read_bytes()
    # SciPy's .mat header holds the time it was written (to the second): digtwin's says who wrote it
    from scipy.io import loadmat
    assert loadmat(tmp_path / "a" / "trajectory.mat")["__header__"].startswith(b"MATLAB 5.0 MAT-file")
    for out in ("s1", "s2"):
        assert _run(["simulate", "--step", "--to", "0.05,0.142", "--duration", "0.3", "--t-step", "0.1", "--out",
                     out], capsys)[0] == 0
    for name in ("simulation.csv", "simulation.mat", "simulation.parquet", "simulation.svg", "rig.toml"):
        assert (tmp_path / "s1" / name).read_bytes() == (tmp_path / "s2" / name).read_bytes(), name


def test_twenty_eighth_corpus_mat_variables_that_cannot_be_columns_are_named(tmp_path, capsys, monkeypatch):
    """The twenty-eighth corpus, F9: a .mat whose xp is text or one number, or whose ref
    is a single row, was said to lack the column, as if it were not there at all."""
    from scipy.io import savemat
    monkeypatch.chdir(tmp_path)
    t = np.arange(0.0, 1.0, 1e-3)
    savemat("text.mat", {"t": t, "xp": "abc", "xm": np.full_like(t, 0.142)})
    savemat("one.mat", {"t": t, "xp": 0.02, "xm": np.full_like(t, 0.142)})
    savemat("row.mat", {"ref": np.array([[0.0, 0.02, 0.142]])})
    for name, words in (("text.mat", "its variable 'xp' is text, not a column of numbers"),
                        ("one.mat", "its variable 'xp' is one number"),
                        ("row.mat", "it holds ref (3,); a ref matrix is n x 3")):
        code, out, err = _run(["simulate", name], capsys)
        _one_line_error(code, err)
        assert words in err, err


def test_twenty_ninth_corpus_shutdown_complaints_stay_off_the_terminal():
    """The twenty-ninth corpus, F1: a SIGINT while `sweep --workers 2` started its cluster
    gave the one line, then 29 lines of Dask's atexit callback (close_clusters:
    AssertionError Status.init). Once the command has answered, what the interpreter's
    shutdown reports is not shown: here an atexit callback that raises, as Dask's did."""
    code = ("import atexit, sys\n"
            "def bad():\n    raise AssertionError('Status.init')\n"
            "atexit.register(bad)\n"
            "import digtwin_launch\n"
            "sys.argv = ['digtwin', 'kinematics', 'forward', '--xp', '0.2', '--xm', '0.142']\n"
            "raise SystemExit(digtwin_launch.main())\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stderr == "" and "L = (0.9293, -0.0462) m" in r.stdout, r.stderr


def test_twenty_ninth_corpus_a_wrapping_delay_and_the_sweep_api(tmp_path):
    """The twenty-ninth corpus, F2-F4: `identify frf --delay 1` fitted (chi2_red 154059),
    exited 0 and wrote E = 0.48 GPa into the rig file; lhs_points(..., 10**9) ran without a
    limit (10**7 points took 2.6 GB); grid_points took no unit strings and read True as 1,
    lhs_points ignored a range's third element, run_chunk raised an unpacking ValueError
    for a list of points, run_sweep's done / on_rows TypeErrors, sweep_key took any planner."""
    from digtwin.errors import ParameterError, ParameterTypeError
    from digtwin.identify import identify_frf
    from digtwin.identify.workflow import run_experiment
    from digtwin.tasks.sweep import MAX_POINTS, grid_points, lhs_points, run_chunk, run_sweep, sweep_key
    rig = digtwin.load_rig()
    rec = run_experiment(rig, "frf", "tilt")
    with pytest.raises(ParameterError, match=r"delay = 1 s turns the phase by .* turns over the record's fitted band"):
        identify_frf(rig, rec, "tilt", delay=1.0)
    assert MAX_POINTS == 10 ** 6
    with pytest.raises(ParameterError, match=r"lhs n = 1000000000 is out of range \[1, 1000000\]"):
        lhs_points({"masses.load_mass": (0, 4)}, 10 ** 9)
    with pytest.raises(ParameterError, match="must be a pair"):
        lhs_points({"masses.load_mass": (0, 4, 5)}, 3)
    pts = lhs_points({"masses.load_mass": ("0 kg", "4 kg")}, 4)
    assert sorted(int(p["masses.load_mass"]) for p in pts) == [0, 1, 2, 3]      # one in each stratum
    assert grid_points({"masses.load_mass": ["2 kg", 3]}) == [{"masses.load_mass": 2.0}, {"masses.load_mass": 3.0}]
    with pytest.raises(ParameterTypeError, match="holds booleans"):
        grid_points({"masses.load_mass": [True]})
    with pytest.raises(ParameterError, match="more than a sweep takes"):
        grid_points({"masses.load_mass": np.linspace(0, 4, 1001), "masses.beam_mass": np.linspace(100, 110, 1001)})
    with pytest.raises(ParameterTypeError, match=r"points = .* must be a list of \(index"):
        run_chunk(rig, {}, [{"masses.load_mass": 0.0}])
    for kw, words in ((dict(done=5), "done = 5"), (dict(on_rows=3), "on_rows = 3")):
        with pytest.raises(ParameterTypeError, match=words):
            run_sweep(rig, {}, [{"masses.load_mass": 0.0}], **kw)
    with pytest.raises(ParameterError, match="planner = 'bogus'"):
        sweep_key(rig, {}, [], "bogus", "feedforward")


def test_twenty_ninth_corpus_a_soil_variation_needs_a_soil():
    """The twenty-ninth corpus, F8: run_cycles(rig, cycles=2, soil_variation=0.5) without
    a soil gave the default numbers exactly (the variation ignored; the CLI refuses it),
    the API allowed up to 1 where the CLI allows 0.9, and sample_rigs took failed='x'."""
    from digtwin.errors import ParameterError, ParameterTypeError
    from digtwin.tasks.cycles import SOIL_VARIATION_MAX, run_cycles
    from digtwin.tasks.robustness import default_spreads, run_robustness, sample_rigs
    rig = digtwin.load_rig()
    with pytest.raises(ParameterError, match=r"soil_variation = 0\.5 varies the soil .* but soil is None"):
        run_cycles(rig, cycles=2, soil_variation=0.5)
    with pytest.raises(ParameterError, match="but soil is None"):
        run_robustness(rig, runs=2, cycles=2, soil_variation=0.5)
    from digtwin.plant.soil import Soil
    assert SOIL_VARIATION_MAX == 0.9
    with pytest.raises(ParameterError, match=r"soil_variation = 0\.95 is out of range \[0, 0\.9\]"):
        run_cycles(rig, cycles=2, soil=Soil.default(), soil_variation=0.95)
    with pytest.raises(ParameterTypeError, match="failed = 'x' must be a list"):
        sample_rigs(rig, default_spreads(), 2, failed="x")


def test_twenty_ninth_corpus_result_and_task_arguments_are_named():
    """The twenty-ninth corpus, F5-F7, F9: SimulationResult.against(None / "x") and
    .table("xp") / table(["bogus"]) raised AttributeError / KeyError; run_dig(controller=None)
    and run_dig(trajectory="x") AttributeError; SensorNoise(std=(-1, 0)) numpy's "scale < 0",
    (1e-6,) IndexError and NaN an error about the reference; run_cycles(design="x") named rig;
    Reference(0, "1 ms", table) a numpy TypeError. Each is a digtwin error naming it."""
    from digtwin.errors import ParameterError, ParameterTypeError
    from digtwin.tasks.cycles import SensorNoise, run_cycles
    from digtwin.tasks.dig import run_dig
    rig = digtwin.load_rig()
    ref = Reference.step(rig, xp0=0.02, xm0=0.142, xp1=0.03, t_step=0.05, duration=0.1)
    res = digtwin.simulate(rig, ref)
    for bad in (None, "x", res):
        with pytest.raises(ParameterTypeError, match="must be a digtwin.reference.Reference"):
            res.against(bad)
    assert np.allclose(res.against(ref).error_p, res.error_p)
    with pytest.raises(ParameterTypeError, match="must be a list of series names"):
        res.table("xp")
    with pytest.raises(ParameterError, match="'bogus' is not a series of this run"):
        res.table(["bogus"])
    names, arr = res.table(["t", "xp"])
    assert arr.shape == (res.t.size, 2)
    with pytest.raises(ParameterTypeError, match="controller = None"):
        run_dig(rig, controller=None)
    with pytest.raises(ParameterTypeError, match="trajectory = 'x'"):
        run_dig(rig, trajectory="x")
    for std in ((-1, 0), (1e-6,), (float("nan"), 0)):
        with pytest.raises((ParameterError, ParameterTypeError), match="SensorNoise std"):
            SensorNoise(std=std)
    with pytest.raises(ParameterTypeError, match="design = 'x'"):
        run_cycles(rig, cycles=2, design="x")
    r = Reference(0.0, "1 ms", np.zeros((5, 8)))
    assert r.dt == pytest.approx(1e-3)
    with pytest.raises(ParameterTypeError, match=r"Reference table = an array of shape \(5, 3\)"):
        Reference(0.0, 1e-3, np.zeros((5, 3)))


def test_twenty_ninth_corpus_a_plan_of_days_and_a_learned_file_of_1e30_cycles(tmp_path, capsys):
    """The twenty-ninth corpus, F10 and F12: a valve of 1e-9 l/min failed inside the
    planner ("optimal trajectory misses setpoint 9 by 5.41e-06 m"), one of 1e-6 l/min
    planned a cycle of 584 days; a learned file saying cycles = 10**30 was taken (and
    written back + 2). A task that takes more than a day at its velocity limits is refused
    before planning, naming them; a learned file's cycles are held to 1e9."""
    from digtwin.errors import ParameterError
    from digtwin.trajectory.plan import MAX_PLAN_DURATION
    for flow in ("1e-9", "1e-6"):
        code, out, err = _run(["plan", "--set", f"horizontal.valve.nominal_flow={flow}"], capsys)
        _one_line_error(code, err)
        assert "at its velocity limits (horizontal" in err and "more than a plan may (86400 s, a day)" in err, err
    assert MAX_PLAN_DURATION == 86400.0
    from digtwin.io import read_learned
    f = tmp_path / "l.json"
    from digtwin.io import _LEARNED_COLUMNS
    tree = {"format": "digtwin learned feedforward", "t0_s": 0.0, "dt_s": 1e-3, "columns": _LEARNED_COLUMNS,
            "current_A": [[0.0, 0.0], [0.0, 0.0]], "cycles": 10 ** 30}
    f.write_text(json.dumps(tree))
    with pytest.raises(ParameterError, match=r"cycles = 1000000000000000000000000000000 must be a whole number in \[1, "
                                             r"1e\+09\]"):
        read_learned(f)
    f.write_text(json.dumps({**tree, "cycles": 12}))
    read_learned(f)


def test_thirtieth_corpus_a_manifest_that_is_not_digtwins_is_not_complete(tmp_path, capsys, monkeypatch):
    """The thirtieth corpus, F1 and F2: verify() raised TypeError / KeyError on a manifest
    whose files were names, lacked a size, or whose foreign list was a number (and the
    next run in that folder failed as an internal error), and said complete of a manifest
    listing '../other/plan.json' or an absolute path, an empty list of files, one file
    twice, version 99, or a listed file replaced by a symbolic link to the same bytes.
    Each is incomplete, with the reason; the next run keeps every file of such a folder."""
    monkeypatch.chdir(tmp_path)
    assert _run(["plan", "--out", "p"], capsys)[0] == 0
    good = json.loads(Path("p/manifest.json").read_text())
    first = good["files"][0]
    elsewhere = {**first, "name": str((tmp_path / "p" / first["name"]).resolve())}
    cases = {
        "files are names": {**good, "files": [e["name"] for e in good["files"]]},
        "no size": {**good, "files": [{k: v for k, v in first.items() if k != "size"}, *good["files"][1:]]},
        "null name": {**good, "files": [{**first, "name": None}, *good["files"][1:]]},
        "foreign a number": {**good, "foreign": 5},
        "an element 3": {**good, "files": [3, *good["files"]]},
        "outside": {**good, "files": [*good["files"], {**first, "name": "../p/" + first["name"]}]},
        "absolute": {**good, "files": [*good["files"], elsewhere]},
        "all foreign": {**good, "files": [], "foreign": [e["name"] for e in good["files"]]},
        "twice": {**good, "files": [*good["files"], first]},
        "version 99": {**good, "version": 99},
        "no run id": {k: v for k, v in good.items() if k != "run_id"},
        "a size true": {**good, "files": [{**first, "size": True}, *good["files"][1:]]},
    }
    for what, tree in cases.items():
        shutil.rmtree("t", ignore_errors=True)
        shutil.copytree("p", "t")
        Path("t/manifest.json").write_text(json.dumps(tree))
        v = verify("t")
        assert not v["complete"] and "not one digtwin writes" in v["reason"], (what, v)
        # the next run in that folder: a clean set, the files it does not write kept
        code, _, err = _run(["plan", "--method", "thesis", "--out", "t"], capsys)
        assert code == 0, (what, err)
        assert verify("t")["complete"], what
    shutil.rmtree("t")
    shutil.copytree("p", "t")
    (tmp_path / "same.csv").write_bytes(Path("t/trajectory.csv").read_bytes())
    Path("t/trajectory.csv").unlink()
    Path("t/trajectory.csv").symlink_to(tmp_path / "same.csv")
    v = verify("t")
    assert not v["complete"] and "symbolic link" in v["reason"], v
    assert verify("p")["complete"]


def test_thirtieth_corpus_a_users_hidden_file_and_links_are_kept(tmp_path, capsys, monkeypatch):
    """The thirtieth corpus, F3: a user's .notes.tmp and a symbolic link to a folder in --out
    were deleted without a word (every .*.tmp was taken for an older run's temporary file,
    and a link to a folder was skipped as a folder). Both are carried into the new set as
    foreign, a link staying a link (to a folder, a file, or nothing); a temporary file of
    digtwin's own writers is still dropped."""
    monkeypatch.chdir(tmp_path)
    Path("fo").mkdir()
    Path("fo/.notes.tmp").write_text("mine")
    Path("fo/notes.txt").write_text("mine too")
    Path("realdir").mkdir()
    Path("realfile.txt").write_text("target")
    Path("fo/dirlink").symlink_to(tmp_path / "realdir")
    Path("fo/dangling").symlink_to(tmp_path / "nonexistent")
    Path("fo/link.txt").symlink_to(tmp_path / "realfile.txt")
    gone = subprocess.Popen(["true"])
    gone.wait()                                       # a process that is gone: its staged file is a leftover
    Path(f"fo/.ident.toml.digtwin-{gone.pid}-0123abcd.tmp").write_text("a run cut short")
    Path("fo/.thesis.20241225.tmp").write_text("a user's backup")       # looks like mkstemp's: kept
    for _ in range(2):
        code, _, err = _run(["workspace", "--out", "fo"], capsys)
        assert code == 0, err
        assert Path("fo/.notes.tmp").read_text() == "mine" and Path("fo/notes.txt").read_text() == "mine too"
        for link, to in (("dirlink", "realdir"), ("dangling", "nonexistent"), ("link.txt", "realfile.txt")):
            assert Path("fo", link).is_symlink() and os.readlink(Path("fo", link)) == str(tmp_path / to), link
        assert not Path(f"fo/.ident.toml.digtwin-{gone.pid}-0123abcd.tmp").exists()
        assert Path("fo/.thesis.20241225.tmp").read_text() == "a user's backup"
        v = verify("fo")
        assert v["complete"], v["reason"]
        foreign = set(json.loads(Path("fo/manifest.json").read_text())["foreign"])
        assert {".notes.tmp", ".thesis.20241225.tmp", "notes.txt", "dirlink", "dangling", "link.txt"} <= foreign
    assert Path("realdir").is_dir() and Path("realfile.txt").read_text() == "target"


def test_thirtieth_corpus_a_result_that_cannot_be_printed_after_the_set_is_in(tmp_path, capsys, monkeypatch):
    """The thirtieth corpus, F4 and F7: stdout closed or full after the set was swapped in
    said '(out left as it was)' (and blamed --out's disk for a full stdout), although the
    folder held the complete new set; a name stderr's encoding cannot hold failed the run
    with an 'ascii' codec error; a newline in --out split the one line in two. Now: the set
    is said to be in, stdout is named, names are escaped."""
    import io as _io
    monkeypatch.chdir(tmp_path)

    class Full(_io.StringIO):
        def flush(self):
            raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(sys, "stdout", Full())
    code = main(["plan", "--out", "full_out"])
    err = capsys.readouterr().err
    _one_line_error(code, err)
    assert "standard output: No space left on device" in err and "(full_out holds the complete new set)" in err, err
    assert "--out" not in err and verify("full_out")["complete"]
    closed = _io.StringIO()
    closed.close()
    monkeypatch.setattr(sys, "stdout", closed)
    code = main(["plan", "--out", "cl_out"])
    err = capsys.readouterr().err
    _one_line_error(code, err)
    assert "standard output is closed" in err and "(cl_out holds the complete new set)" in err, err
    monkeypatch.undo()
    monkeypatch.chdir(tmp_path)
    code, out, err = _run(["workspace", "--out", "nl\nname", "--set", "supply.pressure=-1"], capsys)
    _one_line_error(code, err)
    assert "(nothing written to 'nl\\nname')" in err, err
    if CLI.exists():
        env = {**os.environ, "LC_ALL": "C", "PYTHONIOENCODING": "ascii"}
        p = subprocess.run([str(CLI), "workspace", "--out", "env_ascii_\u00fc"], cwd=tmp_path, env=env,
                           capture_output=True, text=True, encoding="ascii", errors="strict")
        assert p.returncode == 0 and "env_ascii_\\xfc/workspace.png" in p.stdout and p.stderr == "", p.stderr
        assert verify(tmp_path / "env_ascii_\u00fc")["complete"]


@pytest.mark.skipif(not CLI.exists(), reason="the digtwin command is not installed")
def test_thirtieth_corpus_a_closed_terminal_is_an_interruption(tmp_path):
    """The thirtieth corpus, F8: SIGHUP (a closed terminal or SSH session), SIGQUIT, SIGUSR1
    and SIGALRM ended a run by the signal's default (exit -1 ...), with nothing said and the
    staging folder left beside --out. Each is now an interruption like SIGTERM: one line,
    exit 128 + the signal's number, the folder left as it was, nothing staged left."""
    rng = random.Random(30)
    (tmp_path / "sd").mkdir()
    for sig in (signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1, signal.SIGALRM):
        code, _, err = _interrupt(["dig", "--out", "sd/dig"], rng.uniform(2.5, 4.0), sig, tmp_path)
        name = signal.Signals(sig).name
        assert code == 128 + sig, (name, code, err)
        # (sd/dig was not there: nothing written to it, the one wording of errors and
        # interruptions; the thirty-fourth corpus found 'left as it was' said of it)
        # (or before the command opened its set, on a loaded machine: nothing written)
        assert err.strip() in (f"digtwin: interrupted ({name}): nothing written to sd/dig",
                               f"digtwin: interrupted ({name}): nothing written",
                               f"digtwin: interrupted ({name}) while starting: nothing written"), err
        assert os.listdir(tmp_path / "sd") == [], name


def test_thirtieth_corpus_a_leaking_cylinder_holds_less_than_the_supply_pushes():
    """The thirtieth corpus, F5: the holding check took A (Ps - Pr) for what a cylinder can
    hold, but the tilt's leak (3.32e-11 m^3/(s Pa), 10 l/min at 52 bar) is more than its
    fully open valve feeds at a 9 bar drop: 300 kg sank to the end stop with the valve
    saturated, and neither simulate, linear, dig nor a sweep's row said it cannot hold.
    The limit is now the load pressure where the leak equals what the open land passes,
    Cip Pl = K f((Ps - Pr - Pl) / 2); checked against the dynamic model, which must hold a
    load 1 % below it at rest and sink with the valve saturated 1 % above it, and against
    the equation itself over random leaks, supplies and valves (hypothesis, below)."""
    from digtwin.statics import holding_check, holding_force, holding_pressure, static_forces
    rig = digtwin.load_rig()
    cap = holding_force(rig, "tilt")
    f0, f1 = static_forces(rig, 0.02, 0.142, 0.0)[1], static_forces(rig, 0.02, 0.142, 100.0)[1]
    speeds = {}
    for frac in (0.99, 1.01):
        m = (frac * cap - f0) / (f1 - f0) * 100.0
        heavy = digtwin.load_rig(overrides={"masses.load_mass": m})
        assert bool(holding_check(heavy, 0.02, 0.142)) == (frac > 1.0), frac
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = digtwin.simulate(heavy, Reference.step(heavy, xp0=0.02, xm0=0.142, duration=4.0))
        k = r.t >= r.t[-1] - 0.5
        speeds[frac] = (np.polyfit(r.t[k], r.xm[k], 1)[0], r.summary()["valve_saturated_fraction"]["tilt"])
    assert abs(speeds[0.99][0]) < 1e-5 and speeds[0.99][1] == 0.0, speeds     # held: at rest, valve not full
    assert speeds[1.01][0] < -1e-3 and speeds[1.01][1] > 0.5, speeds           # sinks, valve full open
    # the warning says what it is, and linear says its operating point cannot be held
    line = holding_check(digtwin.load_rig(overrides={"masses.load_mass": 300}), 0.02, 0.142)[0]
    assert "6801 N (50.4 bar over 13.50 cm^2 of the 70 bar supply: beyond it the piston's leak" in line, line
    from digtwin.linear import transfer_model
    with pytest.warns(PhysicsWarning, match="operating point the rig cannot hold"):
        transfer_model(digtwin.load_rig(overrides={"masses.load_mass": 300}), "tilt", 0.02, 0.142)
    assert holding_pressure(rig, "tilt") == pytest.approx(50.374e5, rel=1e-4)


@settings(max_examples=40, deadline=None)
@given(leak=st.floats(1e-13, 1e-9), ps=st.floats(20e5, 300e5), qn=st.floats(2e-5, 2e-3), dp0=st.floats(1e3, 5e5))
def test_holding_pressure_solves_the_leak_balance(leak, ps, qn, dp0):
    """The holding pressure is where the leak equals what the open land passes (a plain
    NumPy bisection here, against the package's root), and in (0, Ps]."""
    from digtwin.plant.params import port_coefficient
    from digtwin.statics import holding_pressure
    rig = digtwin.load_rig(overrides={"tilt.cylinder.leakage": leak, "supply.pressure": ps,
                                      "tilt.valve.nominal_flow": qn, "tilt.valve.transition_pressure": dp0})
    k = port_coefficient(rig.tilt.valve)
    lo, hi = 0.0, ps
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        drop = max(0.5 * (ps - mid), 1.0)
        if leak * mid > k * drop / np.sqrt(np.sqrt(drop * drop + dp0 * dp0)):
            hi = mid
        else:
            lo = mid
    assert 0.0 < holding_pressure(rig, "tilt") <= ps
    assert holding_pressure(rig, "tilt") == pytest.approx(0.5 * (lo + hi), rel=1e-5, abs=1.0)


def test_thirtieth_corpus_contradicting_options_dangling_links_and_small_things(tmp_path, capsys, monkeypatch):
    """The thirtieth corpus, F6, F9, F10: `sweep --workers 1000 --scheduler URL` ran on the
    scheduler's workers, --workers ignored (and unchecked); a dangling symbolic link as --out
    made its whole chain of folders (one to /nonexistent/dir made it at the root), as
    --write-rig's is refused; forward(rig, nan, 0.1) said nan 'is outside its stroke'; a
    Decimal was refused in load_rig's overrides (a Fraction taken); statics printed
    F_horizontal = -0.0 N and an override of -0.0 stayed -0.0."""
    from decimal import Decimal
    from fractions import Fraction
    monkeypatch.chdir(tmp_path)
    code, _, err = _run(["sweep", "--set", "supply.pressure=60:80:2", "--workers", "1000", "--scheduler",
                         "tcp://127.0.0.1:8799", "--out", "swk"], capsys)
    _one_line_error(code, err)
    assert "--workers 1000" in err and "--scheduler tcp://127.0.0.1:8799" in err and not Path("swk").exists()
    Path("dl").symlink_to(tmp_path / "miss" / "a" / "b")
    code, _, err = _run(["workspace", "--out", "dl"], capsys)
    _one_line_error(code, err)
    assert "--out = 'dl' is a symbolic link to" in err and "whose folder does not exist" in err, err
    assert not (tmp_path / "miss").exists()
    (tmp_path / "miss" / "a").mkdir(parents=True)            # its folder exists: the set goes there
    assert _run(["workspace", "--out", "dl"], capsys)[0] == 0
    assert Path("dl").is_symlink() and verify(tmp_path / "miss" / "a" / "b")["complete"]
    rig = digtwin.load_rig()
    with pytest.raises(digtwin.UnreachableError, match="xp = nan m is not finite"):
        digtwin.forward(rig, float("nan"), 0.1)
    assert digtwin.load_rig(overrides={"supply.pressure": Decimal("7e6")}).supply.pressure == 7e6
    assert digtwin.load_rig(overrides={"supply.pressure": Fraction(7_000_000)}).supply.pressure == 7e6
    with pytest.raises(DigtwinError, match="supply.pressure = nan is not finite"):
        digtwin.load_rig(overrides={"supply.pressure": Decimal("NaN")})
    zero = digtwin.load_rig(overrides={"tilt.cylinder.leakage": -0.0}).tilt.cylinder.leakage
    assert zero == 0.0 and math.copysign(1.0, zero) == 1.0
    code, out, _ = _run(["statics", "--xp", "0.02", "--xm", "0.142"], capsys)
    assert code == 0 and "F_horizontal = 0.0 N (0.00 bar)" in out and "-0.0" not in out, out
    code, out, _ = _run(["statics", "--xp", "0.02", "--xm", "0.142", "--json"], capsys)
    assert json.loads(out)["force_horizontal_N"] == 0.0 and "-0.0" not in out


def test_verify_tells_a_complete_set_on_the_command_line(tmp_path, capsys, monkeypatch):
    """`digtwin verify FOLDER` (the thirtieth corpus looked for it): exit 0 for a complete
    set, 1 with the reason for one that is not, 2 with one line for a folder that is not."""
    monkeypatch.chdir(tmp_path)
    assert _run(["workspace", "--out", "w"], capsys)[0] == 0
    code, out, err = _run(["verify", "w"], capsys)
    assert code == 0 and out.startswith("w: complete (") and err == ""
    Path("w/extra.txt").write_text("x")
    code, out, err = _run(["verify", "w"], capsys)
    assert code == 1 and "w: not complete: w holds files the manifest does not list: extra.txt" in out, out
    code, out, _ = _run(["verify", "w", "--json"], capsys)
    assert code == 1 and json.loads(out)["complete"] is False
    Path("w/extra.txt").unlink()
    assert _run(["verify", "w", "--json"], capsys)[0] == 0
    for bad, why in (("nothere", "does not exist"), ("w/manifest.json", "is not a folder")):
        code, _, err = _run(["verify", bad], capsys)
        _one_line_error(code, err)
        assert f"FOLDER = {bad!r} {why}" in err


def test_thirty_first_corpus_a_manifest_that_is_a_fifo_or_a_device_is_not_opened(tmp_path, capsys, monkeypatch):
    """The thirty-first corpus, F1, F2, F9: a FIFO named manifest.json in --out hung the run
    inside the held-back commit (no signal could end it; SIGKILL left the staging folder),
    and verify() hung on it too; a manifest linked to /dev/zero was read until MemoryError;
    verify('') checked the working folder and verify('x\\0y') said 'cannot be read as JSON'.
    Only a regular file of at most MANIFEST_MAX bytes is opened now, without following a
    link; the API refuses an empty path and a NUL by name, and says of a missing folder
    that it does not exist (as the command does)."""
    from digtwin.errors import ParameterError
    from digtwin.outputset import MANIFEST_MAX
    monkeypatch.chdir(tmp_path)
    Path("ff/X").mkdir(parents=True)
    os.mkfifo("ff/X/manifest.json")
    v = verify("ff/X")                                     # returns: it did not open the FIFO
    assert not v["complete"] and "not a regular file (a FIFO" in v["reason"], v
    code, _, err = _run(["workspace", "--out", "ff/X"], capsys)
    assert code == 0, err
    assert verify("ff/X")["complete"] and os.listdir("ff") == ["X"]
    Path("vf/Z").mkdir(parents=True)
    Path("vf/Z/manifest.json").symlink_to("/dev/zero")
    v = verify("vf/Z")
    assert not v["complete"] and "symbolic link" in v["reason"], v
    Path("big").mkdir()
    with open("big/manifest.json", "wb") as fh:            # a sparse file beyond the limit
        fh.truncate(MANIFEST_MAX + 1)
    assert "more than a manifest is" in verify("big")["reason"]
    for bad, words in (("", "is empty"), ("o\0x", "holds a NUL character")):
        with pytest.raises(ParameterError, match=f"folder = {re.escape(repr(bad))} {words}"):
            verify(bad)
    assert verify("nothere")["reason"] == "nothere does not exist"
    Path("afile").write_text("x")
    assert verify("afile")["reason"] == "afile is not a folder"


def test_thirty_first_corpus_a_users_temporary_looking_files_are_kept(tmp_path, capsys, monkeypatch):
    """The thirty-first corpus, F3: .thesis.20241225.tmp, '.my notes.backup_1.tmp' and
    .vimrc.swp_0001.tmp in --out were deleted (every .NAME.<8 characters>.tmp was taken for
    a temporary file of digtwin's, which writes none into a set's folder). Kept now, as
    foreign; only a staged file of a digtwin process that is gone is dropped."""
    monkeypatch.chdir(tmp_path)
    assert _run(["workspace", "--out", "X"], capsys)[0] == 0
    mine = [".thesis.20241225.tmp", ".my notes.backup_1.tmp", ".vimrc.swp_0001.tmp",
            f".r.toml.digtwin-{os.getpid()}-0123abcd.tmp"]      # this process is alive: not a leftover
    for name in mine:
        Path("X", name).write_text(name)
    assert _run(["workspace", "--out", "X"], capsys)[0] == 0
    assert all(Path("X", n).read_text() == n for n in mine) and verify("X")["complete"]


def test_thirty_first_corpus_the_thesis_formulation_takes_the_return_pressure(capsys):
    """The thirty-first corpus, F4: the seed's load flow (2.10) divided Pl by Ps, though its
    qN is scaled to the drop Ps - Pr: with a 15 bar return the thesis formulation held a
    load the two-chamber model (and the holding check) says sinks. Both now sink, the valve
    full open, 1 % above the holding limit and hold at rest 1 % below it; with Pr = 0 the
    law is the seed's, unchanged."""
    from digtwin.statics import holding_force, static_forces
    ov = {"supply.return_pressure": 15e5}
    rig = digtwin.load_rig(overrides=ov)
    cap = holding_force(rig, "tilt")
    f0, f1 = static_forces(rig, 0.02, 0.142, 0.0)[1], static_forces(rig, 0.02, 0.142, 100.0)[1]
    for frac in (0.99, 1.01):
        heavy = digtwin.load_rig(overrides={**ov, "masses.load_mass": (frac * cap - f0) / (f1 - f0) * 100.0})
        for form in ("two-chamber", "thesis"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = digtwin.simulate(heavy, Reference.step(heavy, xp0=0.02, xm0=0.142, duration=4.0),
                                     formulation=form)
            k = r.t >= r.t[-1] - 0.5
            v, sat = np.polyfit(r.t[k], r.xm[k], 1)[0], r.summary()["valve_saturated_fraction"]["tilt"]
            if frac < 1.0:
                assert abs(v) < 1e-5 and sat == 0.0, (form, v, sat)
            else:
                assert v < -1e-3 and sat > 0.5, (form, v, sat)


def test_thirty_first_corpus_names_counts_and_signs_in_what_is_printed(tmp_path, capsys, monkeypatch):
    """The thirty-first corpus, F5, F6, F8: 'wrote ...' and verify printed an --out holding a
    newline and a terminal's escape raw (two lines, a colour code); the holding warning
    over a reference of 4001 rows said '(2000 of 2000 poses)', the count of its sample;
    linear's JSON held -0.0 (the bristle states) and simulation.csv a vp of -0."""
    monkeypatch.chdir(tmp_path)
    name = "T\x1b[31m\nq"
    code, out, err = _run(["simulate", "--step", "--duration", "0.3", "--out", name], capsys)
    assert code == 0 and "\x1b" not in out and "wrote 'T\\x1b[31m\\nq'/simulation.csv" in out, out
    code, out, err = _run(["verify", name], capsys)
    assert code == 0 and out.count("\n") == 1 and out.startswith("'T\\x1b[31m\\nq': complete"), out
    code, out, err = _run(["simulate", "--step", "--duration", "0.3", "--out", name, "--json"], capsys)
    assert code == 0 and json.loads(out)["files"][0] == name + "/simulation.csv"
    code, out, err = _run(["simulate", "--step", "--duration", "4", "--set", "masses.load_mass=300"], capsys)
    assert code == 0 and "(2000 of 2000 rows of the reference checked, evenly spread over its 4001)" in out, out
    code, out, err = _run(["linear", "--actuator", "horizontal", "--json"], capsys)
    assert code == 0 and "-0.0" not in out and json.loads(out)
    code, out, err = _run(["simulate", "--step", "--to", "0.1,0.1", "--duration", "1", "--out", "s"], capsys)
    assert code == 0
    rows = Path("s/simulation.csv").read_text().splitlines()
    assert not any(c in ("-0", "-0.0") or c.startswith("-0e") for c in rows[1].split(",")), rows[1]


def test_thirty_second_corpus_a_plan_whose_acceleration_steps_says_so(tmp_path, capsys, monkeypatch):
    """The thirty-second corpus, F2: 300 dynamic setpoints on a 0.1 m circle, joined by lines
    with 5 mm blends, planned with its acceleration stepping by up to 0.0099 m/s^2 at 19 of
    its 16831 piece joins (5 times what a 1 ms sample allows at the jerk limit), while the
    utilisation said jerk 100 %. check_trajectory now measures the steps between pieces
    (PiecewisePoly.jumps, checked here against evaluation just either side of each join)
    and says so in the plan's notes, naming the place (refusing such plans refused half of
    ordinary blended tasks, the thirty-third corpus found); the dig task's plans have none."""
    n = 300
    pts = [(0.75, 0.0, "static")] + [(0.9 + 0.1 * math.cos(2 * math.pi * i / n), -0.1 + 0.1 * math.sin(
        2 * math.pi * i / n), "dynamic", "line", "5 mm") for i in range(n)] + [(0.75, 0.0, "static", "line")]
    text = 'name = "many"\n'
    for x, y, k, *r in pts:
        text += f'[[setpoints]]\nx = {x!r}\ny = {y!r}\nkind = "{k}"\n'
        if r:
            text += f'path = "{r[0]}"\n'
        if len(r) > 1:
            text += f'blend = "{r[1]}"\n'
    (tmp_path / "many.toml").write_text(text)
    rig = digtwin.load_rig()
    task = digtwin.load_task(tmp_path / "many.toml", rig)
    # the cause: the lines' joint-space paths were cubic Hermite pieces, C1 in k (q''
    # stepped at every knot); as C2 splines the plan's acceleration is continuous
    tr = digtwin.plan(rig, task)
    assert not any(n.startswith("the plan's") for n in tr.info.get("notes", [])), tr.info["notes"]
    assert np.max(tr.poly.jumps(2) / np.asarray(task.limits.jerk)) < 1e-3 * 1e-3
    # the guard, with the former path (the Hermite pieces as they were) put back
    from digtwin.trajectory import path as path_module

    def hermite(run):
        return (np.concatenate([run[0][0][:1]] + [br[1:] for br, _ in run]),
                np.concatenate([c for _, c in run]))
    monkeypatch.setattr(path_module, "_c2_run", hermite)
    tr = digtwin.plan(rig, task)
    assert any(re.match(r"the plan's horizontal acceleration steps by 0\.009\d+ m/s\^2 at t = ", n)
               for n in tr.info["notes"]), tr.info["notes"]
    monkeypatch.undo()
    for method in ("optimal", "thesis"):
        tr = digtwin.plan(rig, digtwin.load_task(Path(digtwin.__file__).parent / "data" / "dig_task.toml", rig), method)
        p = tr.poly
        b = p.breaks[1:-1]
        lo, hi = p.derivatives(b - 1e-9, [2])[0], p.derivatives(b + 1e-9, [2])[0]
        step = p.jumps(2)
        assert step.shape == (b.size, 2)
        np.testing.assert_allclose(step, np.abs(hi - lo), atol=1e-6)
        assert np.all(step <= np.asarray(tr.task.limits.jerk) * 1e-3)


def test_thirty_second_corpus_two_estimates_of_coulomb_friction_that_disagree(tmp_path, capsys, monkeypatch):
    """The thirty-second corpus, F3: identify all took the breakaway tests' Fc = 46.01 N
    [45.97, 46.05] over constant-speed runs' 30.01 N [30.00, 30.02] without a word, and
    wrote that narrow interval on. The breakaway value is kept, its interval widened to
    cover both, and a note says so (as the bulk modulus's two FRF estimates are)."""
    monkeypatch.chdir(tmp_path)
    for argv in (["friction", "--set", "horizontal.friction.coulomb=30N", "--out", "fr"], ["breakaway", "--out", "br"]):
        assert _run(["identify", argv[0], "--actuator", "horizontal", "--simulate", *argv[1:]], capsys)[0] == 0
    Path("rec").mkdir()
    shutil.copy("fr/friction_horizontal.csv", "rec")
    shutil.copy("br/breakaway_horizontal.csv", "rec")
    code, out, err = _run(["identify", "all", "--actuator", "horizontal", "--from", "rec", "--json"], capsys)
    assert code == 0, err
    res = json.loads(out)
    fc = next(e for e in res["estimates"] if e["parameter"] == "horizontal.friction.coulomb")
    assert fc["estimate"] == pytest.approx(46.0, abs=0.1)
    assert fc["ci95"][0] < 30.05 and fc["ci95"][1] > 46.0 and "widened to cover" in fc["source"]
    assert any("beyond their intervals: the breakaway value is kept" in w for w in res["warnings"]), res["warnings"]
    # the spread written from it covers both estimates at 95 % (the thirty-third corpus, F2: a
    # symmetric rel_sd from the interval's width, around 46 N, had left 30 N outside)
    code, out, err = _run(["identify", "all", "--actuator", "horizontal", "--from", "rec", "--write-spread",
                           "s.toml"], capsys)
    assert code == 0, err
    import tomllib
    rel = tomllib.loads(Path("s.toml").read_text())["spread"]["horizontal.friction.coulomb"]["rel_sd"]
    v = fc["estimate"]
    assert v * math.exp(-1.96 * rel) <= fc["ci95"][0] + 1e-9 and v * math.exp(1.96 * rel) >= fc["ci95"][1] - 1e-9


def test_thirty_second_corpus_a_replanned_cycle_says_how_many_cycles_learn(tmp_path, capsys, monkeypatch):
    """The thirty-second corpus, F4: dig --cycles 2 --controller ilc at 50 bar re-planned
    cycle 1 (its valve saturated) and then said 'give --cycles 2 or more' of --cycles 2;
    it says that cycle 1 was re-planned and that --cycles 3 learns."""
    monkeypatch.chdir(tmp_path)
    code, out, err = _run(["dig", "--cycles", "2", "--controller", "ilc", "--learned", "new.json", "--set",
                           "supply.pressure=50bar", "--out", "o"], capsys)
    assert code == 0, err
    assert "nothing was learned to write to new.json (cycle 1 was re-planned" in out and "(--cycles 3 or more)" in out, out
    assert not Path("new.json").exists()



def test_thirty_third_corpus_small_things(tmp_path, capsys, monkeypatch):
    """The thirty-third corpus, F3 and F5: holding_force(None, 'tilt') raised AttributeError;
    verify said a listed file replaced by a FIFO or a folder 'is missing'."""
    from digtwin.errors import ParameterTypeError
    from digtwin.statics import holding_force, holding_pressure
    for f in (holding_force, holding_pressure):
        with pytest.raises(ParameterTypeError, match="rig = None"):
            f(None, "tilt")
    monkeypatch.chdir(tmp_path)
    assert _run(["workspace", "--out", "w"], capsys)[0] == 0
    Path("w/rig.toml").unlink()
    os.mkfifo("w/rig.toml")
    assert verify("w")["reason"].endswith("w/rig.toml is not a regular file (a FIFO, a device or a folder)")


def test_thirty_third_corpus_a_planning_refusal_names_the_task_file(tmp_path, capsys, monkeypatch):
    """The thirty-third corpus, F6: `plan r31.toml` refused with the time and setpoints but
    not the file; the one line names the task file first."""
    monkeypatch.chdir(tmp_path)
    pts = ((0.7712, 0.2307, "static"), (0.8524, -0.0229, "dynamic"), (0.7318, -0.0702, "dynamic"),
           (0.8410, -0.2093, "static"))
    Path("close.toml").write_text('name = "close"\n' + "".join(
        f'[[setpoints]]\nx = {x}\ny = {y}\nkind = "{k}"\n' for x, y, k in pts))
    for cmd in (["plan", "close.toml"], ["dig", "--task", "close.toml"]):
        code, out, err = _run(cmd, capsys)
        assert code == 2 and err.count("\n") == 1, err
        assert err.startswith("digtwin: error: task file 'close.toml': the path takes the horizontal piston to"), err


_BLEND_RIG = []


def _blend_rig():
    if not _BLEND_RIG:
        _BLEND_RIG.append(digtwin.load_rig())
    return _BLEND_RIG[0]


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.data())
def test_blended_lines_are_c2_and_on_their_lines(data):
    """Lines joined by blends are one C2 spline in k: q'' is continuous at every knot but the
    corners (the planner's acceleration steps came from C1 Hermite pieces), and the path
    keeps within 0.5 um of each straight line outside the blends, measured through the
    forward kinematics (not the backward kinematics the path was made from)."""
    from digtwin.kinematics import forward
    from digtwin.trajectory.path import section_path
    rig = _blend_rig()
    m = data.draw(st.integers(2, 6), label="segments")
    pts = [(0.8, -0.05)]
    for i in range(m):                      # a walk of steps 3-12 cm, inside the workspace mostly
        r, a = data.draw(st.floats(0.03, 0.12), label=f"r{i}"), data.draw(st.floats(0, 2 * np.pi), label=f"a{i}")
        pts.append((min(max(pts[-1][0] + r * np.cos(a), 0.68), 0.92), min(max(pts[-1][1] + r * np.sin(a), -0.2), 0.1)))
    blend = data.draw(st.sampled_from([0.001, 0.005, 0.02]), label="blend")
    P = np.array(pts)
    assume(np.min(np.hypot(*np.diff(P, axis=0).T)) > 0.02)
    try:
        task = digtwin.task_from_setpoints(rig, [(x, y, "static" if i in (0, m) else "dynamic", "line",
                                                  0.0 if i in (0, m) else blend) for i, (x, y) in enumerate(pts)])
        sp = section_path(rig, P, task.pistons, ["line"] * m, [s.blend for s in task.setpoints])
    except digtwin.UnreachableError:
        assume(False)
    inner = sp.poly.breaks[1:-1]
    inner = inner[np.min(np.abs(inner[:, None] - np.array(sp.corners, float)[None, :]), axis=1) > 1e-9] \
        if sp.corners else inner
    d2 = np.abs(sp.poly(inner + 1e-9, 2) - sp.poly(inner - 1e-9, 2))
    assert np.max(d2, initial=0.0) < 1e-5 * max(1.0, float(np.max(np.abs(sp.poly(inner, 2)), initial=0.0)))
    k = np.linspace(0.0, m, 400 * m)
    on_line = np.ones(k.size, bool)
    for _, (_, _, k_in, k_out) in sp.blends.items():
        on_line &= ~((k > k_in) & (k < k_out))
    q = sp.poly(k)
    x, y = forward(rig, q[:, 0], q[:, 1])
    seg = np.minimum(k.astype(int), m - 1)
    u = np.diff(P, axis=0)[seg]
    u /= np.hypot(u[:, 0], u[:, 1])[:, None]
    off = np.abs((x - P[seg, 0]) * u[:, 1] - (y - P[seg, 1]) * u[:, 0])
    assert np.max(off[on_line]) < 0.5e-6


def test_thirty_fourth_corpus_output_sets_do_not_nest(tmp_path, capsys, monkeypatch):
    """The thirty-fourth corpus, F1: --out s1/sub inside a complete set s1 was written, and
    left s1 'not complete' and impossible to write again (its message calling the set sub
    'not part of a digtwin output set'). A set inside another is refused; a folder holding
    sets of their own is said to."""
    monkeypatch.chdir(tmp_path)
    assert _run(["workspace", "--out", "s1"], capsys)[0] == 0
    code, out, err = _run(["workspace", "--out", "s1/sub"], capsys)
    _one_line_error(code, err)
    assert "--out = 's1/sub' is inside the output set" in err and "give a folder outside it" in err, err
    assert not Path("s1/sub").exists() and verify("s1")["complete"]
    Path("s2").mkdir()
    assert _run(["workspace", "--out", "s2/a"], capsys)[0] == 0
    code, out, err = _run(["workspace", "--out", "s2"], capsys)
    _one_line_error(code, err)
    assert "holds folders (a) (output sets of their own are not part of this one's)" in err, err
    # a manifest.json digtwin did not write does not make its folder a set
    Path("mine").mkdir()
    Path("mine/manifest.json").write_text('{"name": "my project"}')
    assert _run(["workspace", "--out", "mine/w"], capsys)[0] == 0


def test_thirty_fourth_corpus_manifests_and_nesting(tmp_path, capsys, monkeypatch):
    """The thirty-fourth corpus, F2, F4, F5: a rig file nested 5000 deep said 'an input nests
    too deeply' without naming it, and verify of a manifest so nested exited 2 without
    its answer; verify took "version": true or 1.0 and a key given twice for complete;
    verify "" checked the working folder."""
    monkeypatch.chdir(tmp_path)
    Path("deep.toml").write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    code, out, err = _run(["statics", "--xp", "0.1", "--xm", "0.1", "--rig", "deep.toml"], capsys)
    _one_line_error(code, err)
    assert "rig file 'deep.toml' nests too deeply to be read" in err, err
    assert _run(["workspace", "--out", "w"], capsys)[0] == 0
    good = Path("w/manifest.json").read_text()
    for text, why in ((good.replace('"version": 1', '"version": true'), "its version True is not 1"),
                      (good.replace('"version": 1', '"version": 1.0'), "its version 1.0 is not 1"),
                      (good.replace('"version": 1', '"version": 1, "version": 1'), "the key 'version' twice"),
                      ("[" * 100000 + "]" * 100000, "it nests too deeply to be read")):
        Path("w/manifest.json").write_text(text)
        code, out, err = _run(["verify", "w", "--json"], capsys)
        assert code == 1 and why in json.loads(out)["reason"], (why, out, err)
    code, out, err = _run(["verify", ""], capsys)
    _one_line_error(code, err)
    assert "FOLDER = '': give a folder name" in err


def test_thirty_fourth_corpus_a_bad_sample_is_named_by_its_line(tmp_path, capsys, monkeypatch):
    """The thirty-fourth corpus, F3: record errors counted rows from 0 ('not finite at row
    100') while the CSV reader names file lines ('line 51'): a sample is counted from 1
    and, read from a CSV file, its line named (blank and comment lines skipped as the
    reader skips them)."""
    monkeypatch.chdir(tmp_path)
    assert _run(["identify", "friction", "--actuator", "tilt", "--simulate", "--out", "fr"], capsys)[0] == 0
    lines = Path("fr/friction_tilt.csv").read_text().splitlines()
    lines[101] = ",".join(lines[101].split(",")[:-1] + ["nan"])
    lines.insert(50, "# a comment the logger wrote")
    lines.insert(60, "")
    Path("r.csv").write_text("\n".join(lines) + "\n")
    code, out, err = _run(["identify", "friction", "--actuator", "tilt", "--from-csv", "r.csv"], capsys)
    _one_line_error(code, err)
    assert "column dp is not finite at sample 101 (line 104 of the file)" in err, err
    assert Path("r.csv").read_text().splitlines()[103].endswith(",nan")


def test_thirty_fourth_corpus_no_broadcasting_of_poses(tmp_path):
    """The thirty-fourth corpus, F6: xp of shape (3, 1) beside xm of shape (2,) was spread to
    6 poses (an n x 1 column beside an n-long one: n^2 plausible wrong poses), although the
    message for (3,) and (2,) said they must have one shape. One shape, or one a single
    number, and nothing else, in every function that takes a pose."""
    rig = digtwin.load_rig()
    col, row = np.full((3, 1), 0.1), np.full(2, 0.1)
    for f in (digtwin.forward, digtwin.static_forces, digtwin.dynamic_masses, digtwin.jacobian,
              digtwin.inverse_jacobian):
        with pytest.raises(digtwin.ParameterError, match=r"shape \(3, 1\)\) and xm \(shape \(2,\)\) must have"):
            f(rig, col, row)
        # a single number spread over the other's samples: each the same as the pose alone
        many, one = f(rig, 0.1, np.full(3, 0.12)), f(rig, 0.1, 0.12)
        for a, b in (zip(many, one) if isinstance(many, tuple) else [(many, one)]):
            a, b = np.asarray(a), np.asarray(b)
            assert a.shape[0] == 3 and np.allclose(a, np.broadcast_to(b, a.shape)), f.__name__
    with pytest.raises(digtwin.ParameterError, match="must have the same shape"):
        digtwin.backward(rig, np.full((3, 1), 0.8), np.full(2, -0.1))
    ws = digtwin.workspace(rig)
    with pytest.raises(digtwin.ParameterError, match="must have the same shape"):
        ws.contains(np.full((3, 1), 0.8), np.full(2, -0.1))
    assert ws.contains(np.full(3, 0.8), -0.1).shape == (3,)


def test_thirty_fourth_corpus_setpoints_closer_than_a_micrometre_say_how_close():
    """The thirty-fourth corpus (an observation): setpoints 10 nm apart were 'identical
    (x=0.75, y=0) m', both shown with the same digits; the distance and the bound are said."""
    rig = digtwin.load_rig()
    with pytest.raises(digtwin.ParameterError, match=r"setpoints 1 and 2 are 1e-08 m apart, closer than 1 um"):
        digtwin.task_from_setpoints(rig, [(0.75, 0.0, "static"), (0.75 + 1e-8, 0.0, "static"), (0.8, -0.1, "static")])
    with pytest.raises(digtwin.ParameterError, match=r"setpoints 1 and 2 are identical"):
        digtwin.task_from_setpoints(rig, [(0.75, 0.0, "static"), (0.75, 0.0, "static"), (0.8, -0.1, "static")])


def test_thirty_fourth_corpus_a_vanishing_value_is_shown_in_the_unit_given(capsys):
    """The thirty-fourth corpus (an observation): --set supply.pressure=1e-300 bar was
    refused as '1e-295 Pa is a vanishing number', in a unit the user had not given."""
    code, out, err = _run(["rig", "show", "--set", "supply.pressure=1e-300 bar"], capsys)
    _one_line_error(code, err)
    assert "supply.pressure = 1e-300 bar is a vanishing number (1e-295 Pa, below 1e-200 in SI)" in err, err


def test_thirty_fifth_corpus_a_signal_while_the_output_module_is_imported(monkeypatch):
    """The thirty-fifth corpus, F7: a signal that landed while digtwin.outputset was being
    imported (about 1 s into a run) ran the handler, whose `from ..outputset import
    holding` met the half-initialised module: an ImportError traceback, exit 1. The
    handler looks the module up without importing it (no set can be swapping then)."""
    import types

    import digtwin.cli as cli
    monkeypatch.setitem(sys.modules, "digtwin.outputset", types.ModuleType("digtwin.outputset"))
    cli._PENDING.clear()
    try:
        with pytest.raises(cli._Terminated):
            cli._on_signal(signal.SIGHUP, None)
        assert cli._PENDING == [signal.SIGHUP]
    finally:
        cli._PENDING.clear()
        cli._release_signals({})


def test_thirty_fifth_corpus_csv_lines_counted_by_one_rule(tmp_path, capsys, monkeypatch):
    """The thirty-fifth corpus, F2, F3: with a '#' comment line numpy skipped it but the
    error's line finder did not, and blamed the comment ('line 12 ... is not a number')
    for a bad cell on line 104; a line of a tab was not skipped at all ('the number of
    columns changed from 3 to 1 at row 2'). One rule now: a line of blanks or a comment
    holds no sample, in the reader, its errors and a sample's line."""
    monkeypatch.chdir(tmp_path)
    rows = ["t [s],xp [m],xm [m]"] + [f"{i * 0.01:.2f},0.02,0.142" for i in range(300)]
    r = list(rows)
    r.insert(11, "# logger restarted here, gain=2,3")
    r.insert(20, "   ")
    r.insert(30, "\t")
    row103, r[103] = r[103], "1,0.02,abc"
    Path("bad.csv").write_text("\n".join(r) + "\n")
    code, out, err = _run(["simulate", "bad.csv"], capsys)
    _one_line_error(code, err)
    assert "CSV file 'bad.csv': line 104 (sample 100), column 'xm': 'abc' is not a number" in err, err
    r[103] = row103 + " # a note, with a comma"
    kept, r[150] = r[150], "nan,0.02,0.142"
    Path("nan.csv").write_text("\r\n".join(r) + "\r\n")
    code, out, err = _run(["simulate", "nan.csv"], capsys)
    _one_line_error(code, err)
    assert "(line 151 of the file)" in err, err
    r[150] = kept.replace(",0.02,", ",0.021,")
    Path("ok.csv").write_text("\r\n".join(r) + "\r\n")
    assert _run(["simulate", "ok.csv", "--out", "o"], capsys)[0] == 0


def test_thirty_fifth_corpus_task_refusals_name_the_file_and_tiny_blends(tmp_path, capsys, monkeypatch):
    """The thirty-fifth corpus, F1, F12: a straight line leaving the workspace and a line
    given to the thesis method were refused without the task file; a blend of 1e-300 m
    said 'point at index 0 (x=nan, y=nan) m is not finite' and one of 1e-16 m gave SciPy's
    'x must be strictly increasing' (a bare ValueError in the API). A blend below 1 um is
    refused by name; a planner's refusal of the task names its file."""
    monkeypatch.chdir(tmp_path)
    Path("bow.toml").write_text('name = "bow"\n[[setpoints]]\nx = 0.716\ny = -0.245\nkind = "static"\n'
                                '[[setpoints]]\nx = 0.716\ny = 0.24\nkind = "static"\npath = "line"\n')
    for argv, words in ((["plan", "bow.toml"], "task file 'bow.toml': the straight line from setpoint 1"),
                        (["plan", "bow.toml", "--method", "thesis"], "task file 'bow.toml': method 'thesis' builds"),
                        (["dig", "--task", "bow.toml"], "task file 'bow.toml': the straight line")):
        code, out, err = _run(argv, capsys)
        _one_line_error(code, err)
        assert words in err, err
    rig = digtwin.load_rig()
    for b in (1e-300, 5e-324, 1e-16, 1e-7):
        with pytest.raises(digtwin.ParameterError, match="blend = .* m is below 1e-06 m, too small a corner"):
            digtwin.task_from_setpoints(rig, [(0.8, 0.0, "static"), (0.8, -0.2, "dynamic", "line", b),
                                              (1.0, -0.2, "static", "line")])
    tr = digtwin.plan(rig, digtwin.task_from_setpoints(rig, [(0.8, 0.0, "static"), (0.8, -0.2, "dynamic", "line", 1e-6),
                                                             (1.0, -0.2, "static", "line")]))
    assert np.all(np.isfinite(tr.poly.coeffs))


def test_thirty_fifth_corpus_a_users_manifest_and_files_into_other_sets(tmp_path, capsys, monkeypatch):
    """The thirty-fifth corpus, F4, F5, F9: a user's own manifest.json in --out was replaced
    without a word; --write-rig / --write-spread into another set (its folder, or a
    subfolder made there) left that set not complete, and one named the set's own
    rig.toml replaced it. A manifest.json digtwin did not write is refused as --out's; a
    file into another set is refused; one into this run's --out still joins its set."""
    monkeypatch.chdir(tmp_path)
    Path("um").mkdir()
    Path("um/manifest.json").write_text('{"mine": true}')
    code, out, err = _run(["plan", "--out", "um"], capsys)
    _one_line_error(code, err)
    assert "holds a manifest.json digtwin did not write (it is not a digtwin manifest)" in err, err
    assert Path("um/manifest.json").read_text() == '{"mine": true}'
    assert _run(["plan", "--out", "pl"], capsys)[0] == 0
    for option, target in (("--write-rig", "pl/myrig.toml"), ("--write-spread", "pl/sub/spread.toml"),
                           ("--write-rig", "pl/rig.toml")):
        code, out, err = _run(["identify", "flow", "--actuator", "tilt", "--simulate", option, target], capsys)
        _one_line_error(code, err)
        assert f"{option} = '{target}' is inside the output set" in err, err
        assert ("copy it out first: cp pl/rig.toml rig.toml" in err) == (target == "pl/rig.toml"), err
    assert verify("pl")["complete"] and not Path("pl/sub").exists()
    assert _run(["identify", "flow", "--actuator", "tilt", "--simulate", "--out", "pl",
                 "--write-rig", "pl/myrig.toml"], capsys)[0] == 0
    assert verify("pl")["complete"] and "myrig.toml" in {e["name"] for e in verify("pl")["files"]}


def test_thirty_fifth_corpus_a_folder_renamed_during_the_run(tmp_path):
    """The thirty-fifth corpus, F6: `dig --out ren/d1` with ren renamed during the run left
    its 19 MB staging folder in the renamed folder and made an empty ren again. The set
    finds its staging folder through its handle, wherever it went, and removes it; a
    folder made again under the old name by a write after the rename goes too."""
    (tmp_path / "ren").mkdir()
    s = OutputSet(tmp_path / "ren" / "d1", command="test").__enter__()
    (s.dir / "big.csv").write_text("1\n" * 1000)
    (tmp_path / "ren").rename(tmp_path / "moved")
    (tmp_path / "ren").mkdir()                 # a write's mkdir(parents=True) after the rename
    s.dir.mkdir()
    assert s.parent_moved()
    s.__exit__(OSError, OSError("gone"), None)
    assert sorted(os.listdir(tmp_path)) == ["moved"] and os.listdir(tmp_path / "moved") == []


def test_thirty_fifth_corpus_small_things(tmp_path, capsys, monkeypatch):
    """The thirty-fifth corpus, F8, F10, F11: verify called complete a manifest with an empty
    run id or a key digtwin does not write; `identify all --from FOLDER` without records
    did not name the folder; dig left a blended task's corners out of summary.json and
    the report (plan.json had them)."""
    monkeypatch.chdir(tmp_path)
    assert _run(["workspace", "--out", "w"], capsys)[0] == 0
    good = json.loads(Path("w/manifest.json").read_text())
    for tree, why in (({**good, "run_id": ""}, "its run id '' is not one digtwin gives"),
                      ({**good, "extra": [[1]]}, "it holds 'extra', a key digtwin does not write")):
        Path("w/manifest.json").write_text(json.dumps(tree))
        assert why in verify("w")["reason"], verify("w")
    Path("empty").mkdir()
    code, out, err = _run(["identify", "all", "--from", "empty"], capsys)
    _one_line_error(code, err)
    assert "identify all --from 'empty': it holds no records" in err, err
    Path("L.toml").write_text('name = "L"\nblend = "20 mm"\n[[setpoints]]\nx = 0.8\ny = 0.0\nkind = "static"\n'
                              '[[setpoints]]\nx = 0.8\ny = -0.2\nkind = "dynamic"\npath = "line"\n'
                              '[[setpoints]]\nx = 1.0\ny = -0.2\nkind = "static"\npath = "line"\n')
    assert _run(["dig", "--task", "L.toml", "--out", "d"], capsys)[0] == 0
    s = json.loads(Path("d/summary.json").read_text())
    (b,) = s["blends"]
    assert b["setpoint"] == 2 and b["rounded"] and b["deviation_m"] <= 0.02 and s["stops_at_corners"] == []
    assert "corner blends</th><td>1 of 1 rounded, the nearest its bound setpoint 2" in Path("d/report.html").read_text()


def test_thirty_sixth_corpus_csv_preambles_quotes_and_damaged_sets(tmp_path, capsys, monkeypatch):
    """The thirty-sixth corpus: a logger's '#' preamble before the header was taken for the
    header (F4); a quoted number gave numpy's own message and 0-based row (F5); a
    manifest entry with a key digtwin does not write was shown as a truncated dict (F3);
    --out inside a set whose manifest is damaged was taken for an ordinary folder (F2);
    a folder the user made again under a moved parent's name was removed (F7)."""
    monkeypatch.chdir(tmp_path)
    rows = [f"{i * 0.01:.2f},0.02,0.142" for i in range(300)]
    Path("pre.csv").write_text("# logger v1\n\n# t,xp,xm\nt [s],xp [m],xm [m] # header note\n" + "\n".join(rows) + "\n")
    r = list(rows)
    r[50] = '"0.50",0.02,0.142'
    r[60] = "0.60,nan,0.142"
    Path("q.csv").write_text("\ufeff# first\nt [s],xp [m],xm [m]\n" + "\n".join(r) + "\n")
    assert _run(["simulate", "pre.csv", "--out", "o"], capsys)[0] == 0
    code, out, err = _run(["simulate", "q.csv"], capsys)
    _one_line_error(code, err)
    assert "column xp = nan is not finite at sample 61 (t = 0.6 s) (line 63 of the file)" in err, err
    r[50] = '"abc",0.02,0.142'
    Path("a.csv").write_text("t [s],xp [m],xm [m]\n" + "\n".join(r) + "\n")
    code, out, err = _run(["simulate", "a.csv"], capsys)
    assert "line 52 (sample 51), column 't': 'abc' is not a number" in err, err
    assert _run(["workspace", "--out", "w"], capsys)[0] == 0
    tree = json.loads(Path("w/manifest.json").read_text())
    tree["files"][0]["mode"] = 420
    Path("w/manifest.json").write_text(json.dumps(tree))
    assert verify("w")["reason"].endswith("its entry for 'rig.toml' holds 'mode', a key digtwin does not write")
    code, out, err = _run(["workspace", "--out", "w/sub"], capsys)
    _one_line_error(code, err)
    assert "is inside the output set" in err, err
    # the parent renamed, and made again by the user (no write of the run's there): kept
    (tmp_path / "par").mkdir()
    s = OutputSet(tmp_path / "par" / "x", command="test").__enter__()
    (tmp_path / "par").rename(tmp_path / "par2")
    (tmp_path / "par").mkdir()
    s.__exit__(OSError, OSError("gone"), None)
    assert (tmp_path / "par").is_dir() and os.listdir(tmp_path / "par2") == []


def test_thirty_sixth_corpus_a_sweeps_task_errors_name_the_file(tmp_path, capsys, monkeypatch):
    """The thirty-sixth corpus, F6: sweep refused a task's tiny blend or a setpoint outside the
    workspace without naming the task file, as plan, dig and robustness name it."""
    monkeypatch.chdir(tmp_path)
    Path("u.toml").write_text('name = "u"\n[[setpoints]]\nx = 0.75\ny = 0\nkind = "static"\n'
                              '[[setpoints]]\nx = 3.0\ny = -0.05\nkind = "static"\n')
    code, out, err = _run(["sweep", "--task", "u.toml", "--set", "masses.load_mass=0:1:2", "--out", "sw"], capsys)
    _one_line_error(code, err)
    assert "task file 'u.toml': setpoint 2 (x=3, y=-0.05) m is outside the workspace" in err, err


def test_thirty_sixth_corpus_dotdot_through_a_link_a_damaged_resume_file_and_none(tmp_path, capsys, monkeypatch):
    """The thirty-sixth corpus, F8, F9 and an observation: --out up/../psub with up a link
    failed naming a staging path the user never gave (the lexical and the physical
    parent mixed); a damaged resume file of a sweep blocked every later sweep with
    pyarrow's text; setpoints None and method None were ValueErrors only."""
    monkeypatch.chdir(tmp_path)
    Path("out/deep/er").mkdir(parents=True)
    assert _run(["workspace", "--out", "out/p1"], capsys)[0] == 0
    Path("out/deep/er/up2").symlink_to("../../p1")
    assert _run(["plan", "--out", "out/deep/er/up2/../psub", "--format", "csv"], capsys)[0] == 0
    assert verify("out/psub")["complete"] and verify("out/p1")["complete"]
    assert _run(["sweep", "--set", "masses.load_mass=0:4:2", "--out", "sw"], capsys)[0] == 0
    Path(".sw.sweep-rows.parquet").write_text("garbage\n")
    code, out, err = _run(["sweep", "--set", "masses.load_mass=0:4:2", "--out", "sw"], capsys)
    _one_line_error(code, err)
    assert ".sw.sweep-rows.parquet (the rows of an earlier sweep, kept to resume it) is not a Parquet file" in err, err
    rig = digtwin.load_rig()
    with pytest.raises(TypeError, match="setpoints = None"):
        digtwin.task_from_setpoints(rig, None)
    with pytest.raises(TypeError, match="method = None"):
        digtwin.plan(rig, digtwin.default_dig_task(rig) if hasattr(digtwin, "default_dig_task") else
                     digtwin.load_task(Path(digtwin.__file__).parent / "data" / "dig_task.toml", rig), method=None)


def test_thirty_seventh_corpus_a_virtual_record_too_noisy_is_said_so(capsys):
    """The thirty-seventh corpus, F1 (in part) and F3: a simulated FRF at --snr 0.5 failed
    blaming 'the mass, the pose and the seals' (the rig's own, in a virtual run); a
    breakaway estimate 0.27 times the rig's at --snr 1 advised checking the file's name
    (there is none). Both now name the record's noise."""
    code, out, err = _run(["identify", "frf", "--simulate", "--actuator", "horizontal", "--snr", "0.5"], capsys)
    _one_line_error(code, err)
    assert "(the virtual record was made at --snr 0.5 dB: at that noise the estimate fails; raise --snr)" in err, err
    # the estimator no longer fails at --snr 1 (see the next test): made to, by scaling its result
    import digtwin.identify as ident
    real = ident.estimate_breakaway

    def far(*a, **k):
        r = dict(real(*a, **k))
        r["coulomb_N"] *= 0.27
        r["coulomb_ci_N"] = [0.26 * r["coulomb_N"] / 0.27, 0.28 * r["coulomb_N"] / 0.27]
        return r
    ident.estimate_breakaway = far
    try:
        code, out, err = _run(["identify", "breakaway", "--simulate", "--actuator", "tilt", "--snr", "1"], capsys)
    finally:
        ident.estimate_breakaway = real
    assert code == 0 and "from a record simulated on that very rig: the estimate does not hold" in out, out
    assert "check the file's name" not in out


def test_thirty_seventh_corpus_breakaway_holds_at_low_snr():
    """The thirty-seventh corpus, F1: the breakaway estimate fell off a cliff below 10 dB
    (tilt at 6 dB 9.4 N, at 3 dB 5.7 N against the rig's 16.2 N, 0 of 12 intervals
    covering): its sliding band was placed on a differentiated, noisy speed, which at
    that noise passed the band's edge while the piston still stuck. The band is placed
    by a hinge fitted to the position (:func:`_slide_onset`). On the package's own
    experiment at 3 dB the rig's value lies inside the intervals and the estimate within
    5 % of it (on the independent simulator's records at 6 dB: tests/test_coverage.py);
    a ramp of noise alone does not count as a slide, an exact hinge is found exactly."""
    from digtwin.identify import breakaway_runs, estimate_breakaway, identify_breakaway
    from digtwin.identify.estimators import _SLIDE_F, _slide_onset
    rig = digtwin.load_rig()
    for act, truth in (("tilt", 16.2), ("horizontal", 46.0)):
        got = [identify_breakaway(rig, breakaway_runs(rig, act, snr_db=3, seed=s), act) for s in range(4)]
        assert all(g["coulomb_ci_N"][0] <= truth <= g["coulomb_ci_N"][1] for g in got), (act, got)
        assert abs(np.median([g["coulomb_N"] for g in got]) / truth - 1) < 0.05
    # noise alone, on a rising command: no slide
    rng = np.random.default_rng(7)
    t = np.arange(6000) * 1e-3
    i = 1e-3 * np.exp((t - 6.0) / 0.5)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (i[1:] + i[:-1]) * 1e-3)])
    assert max(_slide_onset(t, 0.1 + rng.normal(0, 1e-4, t.size), cum, 220)[3] for _ in range(50)) < _SLIDE_F
    # and an exact hinge is found where it is
    x = 0.1 + np.where(t >= t[2500], 2e-3 * (t - t[2500]) + 3.0 * (cum - cum[2500]), 0.0)
    k, alpha, beta, F = _slide_onset(t, x, cum, 220)
    assert k == 2500 and alpha == pytest.approx(2e-3, rel=1e-6) and beta == pytest.approx(3.0, rel=1e-6)
    with pytest.raises(DigtwinError, match="usable ramp pairs"):
        sign = np.where((t % 2.0) < 1.0, 1.0, -1.0)
        estimate_breakaway(np.arange(12000) * 1e-3, 0.1 + rng.normal(0, 1e-4, 12000),
                           np.concatenate([[0.0], np.tile(sign, 2)[1:]]) * 1e-3, np.full(12000, 1e5), area=1e-3)


def test_thirty_seventh_corpus_frf_interval_says_what_it_holds(capsys):
    """The thirty-seventh corpus, F2: the FRF's bulk-modulus interval is the record's noise
    only; at the seed's centre pose (the actuators coupled, the fit not explaining the
    record) the rig's 0.835 GPa lay outside it in every run, and the JSON said nothing.
    The estimate carries what its interval holds and leaves out (JSON, text, the
    uncertainty file); the virtual FRF can be run at the start pose (--at), where the two
    decouple and the estimate comes within 0.2 %."""
    code, out, err = _run(["identify", "frf", "--simulate", "--actuator", "tilt", "--json"], capsys)
    assert code == 0, err
    e = json.loads(out)["estimates"][0]
    assert e["parameter"] == "supply.bulk_modulus" and not e["ci95"][0] <= 0.835e9 <= e["ci95"][1]
    assert e["ci95_holds"] == "the record's noise"
    assert "leaves out the fit's model error" in e["ci95_caveat"] and "couples" in e["ci95_caveat"]
    assert "start pose (xp = 20 mm, xm = 142 mm)" in e["ci95_caveat"]
    code, out, err = _run(["identify", "frf", "--simulate", "--actuator", "tilt", "--at", "20mm,142mm", "--json"],
                          capsys)
    assert code == 0, err
    s = json.loads(out)
    assert s["pose_m"] == pytest.approx([0.02, 0.142], abs=3e-3)      # where it was held
    e = s["estimates"][0]
    assert abs(e["estimate"] / 0.835e9 - 1) < 2e-3 and "start pose" not in e.get("ci95_caveat", "")
    code, out, err = _run(["identify", "frf", "--simulate", "--actuator", "tilt", "--at", "20mm,1142mm"], capsys)
    _one_line_error(code, err)
    assert "--at 20mm,1142mm" in err and "outside its stroke" in err
    code, out, err = _run(["identify", "friction", "--simulate", "--actuator", "tilt", "--at", "20mm,142mm"], capsys)
    _one_line_error(code, err)
    assert "--at applies to the FRF" in err
    # the API: the caveat reaches the uncertainty file's source; another experiment's pose is refused
    from digtwin.identify.workflow import identify_record, run_experiment
    rig = digtwin.load_rig()
    r = identify_record(rig, "frf", "tilt", run_experiment(rig, "frf", "tilt", seed=2), simulated=True)
    assert "leaves out the fit's model error" in r.spread_entries()["supply.bulk_modulus"]["source"]
    with pytest.raises(DigtwinError, match="runs at the start pose"):
        run_experiment(rig, "flow", "tilt", pose=(0.02, 0.142))


def test_thirty_eighth_corpus_numba_without_a_cache_folder(tmp_path, monkeypatch):
    """The thirty-eighth corpus, F1: run by a user who can write neither the package's
    __pycache__ nor a HOME (a service account of a shared install), numba refused to
    declare a cached kernel and every command, --help and `import digtwin` too, ended in
    a traceback ("cannot cache function ...: no locator available"). The kernels then go
    to this user's private folder under the temporary directory, one nobody else can
    write (numba's cache files are pickles); a folder of that name that is not this
    user's own, or that others can write, is passed over for a new one."""
    from numba.core import config

    from digtwin._numba_cache import ensure_cache_dir
    ro = tmp_path / "pkg"
    (ro / "sub").mkdir(parents=True)
    (ro / "__init__.py").write_text("")
    (ro / "sub" / "__init__.py").write_text("")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(config, "CACHE_DIR", "")
    import digtwin._numba_cache as nc
    # the package's folders and the user's cache cannot be written (as for a user other than root)
    monkeypatch.setattr(nc, "_writable", lambda folder, real=nc._writable: False if (
        str(folder).startswith(str(ro)) or "nonexistent" in str(folder)) else real(folder))
    monkeypatch.setattr(nc, "_user_cache_dir", lambda: Path("/nonexistent/.cache/numba"))
    got = ensure_cache_dir(ro)
    assert got == str(tmp / f"digtwin-numba-{os.getuid()}") and config.CACHE_DIR == got
    assert os.environ["NUMBA_CACHE_DIR"] == got
    assert stat.S_IMODE(os.lstat(got).st_mode) == 0o700
    # kept once set (a worker process of a sweep inherits it)
    assert ensure_cache_dir(ro) is None
    # a folder of that name others can write is not used
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setattr(config, "CACHE_DIR", "")
    os.chmod(got, 0o777)
    other = ensure_cache_dir(ro)
    assert other != got and Path(other).parent == tmp and stat.S_IMODE(os.lstat(other).st_mode) == 0o700
    # a writable package tree: numba's own choice stands
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setattr(config, "CACHE_DIR", "")
    monkeypatch.setattr(nc, "_writable", lambda folder: True)
    assert ensure_cache_dir(ro) is None and config.CACHE_DIR == ""


@pytest.mark.skipif(not (hasattr(os, "getuid") and os.getuid() == 0 and shutil.which("setpriv")),
                    reason="needs root and setpriv to run as another user")
def test_thirty_eighth_corpus_another_user_runs_digtwin():
    """F1 end to end: `nobody`, HOME not existing, runs --help and statics (which
    compiles kernels), caching them in its private folder."""
    import digtwin as pkg
    src = Path(pkg.__file__).resolve().parents[1]
    probe = subprocess.run(["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", "test", "-r",
                            str(src / "digtwin" / "__init__.py")], capture_output=True)
    if probe.returncode != 0:
        pytest.skip("the package's files cannot be read by another user here")
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CACHE")}
    tmp_path = Path(tempfile.mkdtemp(prefix="digtwin-other-user-"))     # one `nobody` can reach
    os.chmod(tmp_path, 0o777)
    env.update(HOME="/nonexistent", TMPDIR=str(tmp_path), PYTHONPATH=str(src))
    try:
        for argv in (["--help"], ["statics", "--xp", "0.2", "--xm", "0.142"]):
            p = subprocess.run(["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", sys.executable, "-m",
                                "digtwin", *argv], capture_output=True, text=True, env=env, cwd=str(tmp_path),
                               timeout=600)
            assert p.returncode == 0 and "Traceback" not in p.stderr, (argv, p.stderr[-2000:])
        cache = tmp_path / "digtwin-numba-65534"
        assert cache.is_dir() and os.lstat(cache).st_uid == 65534 and any(cache.iterdir())
    finally:
        shutil.rmtree(tmp_path, ignore_errors=True)


def test_thirty_eighth_corpus_a_closed_pipe_is_not_a_success(tmp_path):
    """F2: with stdout a pipe whose reader went away (`| true`, a consumer that died),
    the write failed with EPIPE and the command exited 0 without a word: the result was
    never delivered. Now one line naming standard output and exit 141 (128 + SIGPIPE,
    as a command the signal ended), and no traceback from the interpreter's own flush;
    an output set, swapped in before the print, is said to hold the complete new set."""
    for argv, out in ((["statics", "--xp", "0.2", "--xm", "0.142"], None),
                      (["plan", "--json", "--out", str(tmp_path / "p")], tmp_path / "p")):
        r, w = os.pipe()
        os.close(r)                       # the reader is gone before the command writes
        p = subprocess.run([sys.executable, "-m", "digtwin", *argv], stdout=w, stderr=subprocess.PIPE, text=True,
                           cwd=str(tmp_path), timeout=600)
        os.close(w)
        lines = p.stderr.strip().splitlines()
        assert p.returncode == 141 and len(lines) == 1, p.stderr
        assert lines[0].startswith("digtwin: error: standard output: the reader closed the pipe"), lines
        if out is not None:
            assert "holds the complete new set" in lines[0] and verify(out)["complete"]


def test_thirty_eighth_corpus_out_of_range_shown_as_given(capsys):
    """F3: a value just past a limit was shown after a round trip through SI
    (1000.0000000000002 bar as 1000.0000000000003 bar; a value in Pa shown in bar).
    It is shown with the digits and in the unit it was given in."""
    code, out, err = _run(["rig", "show", "--set", "supply.pressure=1000.0000000000002 bar"], capsys)
    _one_line_error(code, err)
    assert "supply.pressure = 1000.0000000000002 bar is out of range: allowed [0.1, 1000] bar" in err, err
    code, out, err = _run(["rig", "show", "--set", "supply.pressure=100000000.00000003 Pa"], capsys)
    _one_line_error(code, err)
    assert "= 100000000.00000003 Pa is out of range: allowed [10000, 100000000] Pa ([0.1, 1000] bar)" in err, err
    with pytest.raises(DigtwinError, match=r"= 0\.05 bar is out of range: allowed \[0\.1, 1000\] bar"):
        digtwin.load_rig(overrides={"supply.pressure": "0.05 bar"})
    with pytest.raises(DigtwinError, match=r"= 5000 Pa is out of range: allowed \[10000, 1e\+08\] Pa"):
        digtwin.load_rig(overrides={"supply.pressure": 5000.0})


def test_virtual_frf_held_in_an_end_stop_is_refused(capsys):
    """Corpus 39 (seen while it ran): `identify frf --simulate --at 0.399,0.142` gave the
    horizontal's bulk modulus 9.74 GPa for the rig's 0.835 GPa, its interval 0.06 % wide:
    the P loop holds a loaded piston off its reference by the error that holds the load
    (1 mm there), so the piston rested on its end stop and the FRF measured the stop's
    contact; and the estimate took the pose asked for, not the one held. The experiment
    is refused naming where the piston was held and how far inside to go; the estimate
    takes the record's own pose."""
    from digtwin.identify import frf_experiment
    rig = digtwin.load_rig()
    with pytest.raises(DigtwinError, match=r"holds the horizontal piston at 400\.0\d\d mm.*in its end stop"):
        frf_experiment(rig, "horizontal", pose=(0.399, 0.142))
    code, out, err = _run(["identify", "frf", "--simulate", "--actuator", "horizontal", "--at", "0.399,0.142"],
                          capsys)
    _one_line_error(code, err)
    assert err.startswith("digtwin: error: --at 0.399,0.142: pose: the P loop holds") and "inside the stroke" in err
    code, out, err = _run(["identify", "frf", "--simulate", "--actuator", "horizontal", "--at", "0.39,0.142",
                           "--json"], capsys)
    assert code == 0, err
    s = json.loads(out)
    held = frf_experiment(rig, "horizontal", pose=(0.39, 0.142))["y"].mean()
    assert s["pose_m"][0] == pytest.approx(held, abs=2e-4) and abs(held - 0.39) > 3e-3


def test_thirty_ninth_corpus_a_dropped_sample_is_not_single_precision():
    """Corpus 39 (seen while it ran): a long record (1290 s at 1 kHz) with nine dropped
    samples was blamed on single-precision time stamps (its stamps 0.9 ms off an even
    grid, within what a single resolves at 1290 s); its steps of 2 ms are not rounding:
    the line names the first such step (F8: it named the largest, a later one)."""
    from digtwin.identify.frf import _check_record
    from digtwin.identify.workflow import check_record
    n = 1_290_000
    t = 1e-3 * np.arange(n)
    t[129_000:] += 1e-3 * (1 + np.arange(n - 129_000) // 129_000).clip(max=9)    # nine dropped samples
    t[900_000:] += 5e-3                                 # a larger gap later: the first is named
    rec = {"t": t, "x": np.linspace(0.05, 0.15, n), "dp": np.full(n, 1e5)}
    checked = check_record("flow", rec)          # the columns pass; the estimators' own check names the step
    with pytest.raises(digtwin.ParameterError, match=r"not uniform at sample 129001: step 0\.002 s"):
        _check_record(checked["t"], {"x": checked["x"]}, 1.0)
    # a single-precision logger's stamps are still said to be such
    with pytest.raises(digtwin.ParameterError, match="single-precision time resolves at 1290 s"):
        check_record("flow", {**rec, "t": (1e-3 * np.arange(n)).astype(np.float32).astype(float)})


@pytest.mark.parametrize("edit, words", [
    (lambda m: m.update(external=[5]), "not a list of paths"),
    (lambda m: m.update(external="abc"), "not a list of paths"),
    (lambda m: m.update(external=None), "not a list of paths"),
    (lambda m: m.update(external=[{"name": "/etc/passwd"}]), "not a list of paths"),
    (lambda m: m.update(external=["a.toml", "a.toml"]), "'a.toml' outside the folder twice"),
    (lambda m: m.pop("external"), "lacks 'external'"),
    (lambda m: m.pop("foreign"), "lacks 'foreign'"),
    (lambda m: m.pop("command"), "lacks 'command'"),
    (lambda m: m.update(command=12), "its command 12 is not a command line"),
    (lambda m: m.update(created=[1, {}]), "not one digtwin writes (ISO 8601)"),
    (lambda m: m.update(created="yesterday"), "not one digtwin writes (ISO 8601)"),
])
def test_thirty_ninth_corpus_verify_checks_every_key(tmp_path, capsys, edit, words):
    """Corpus 39, F6: verify said complete for manifests digtwin never writes: the keys
    external, foreign, command and created were not checked (a list of numbers, a key
    left out, a path twice, a time that is none)."""
    assert main(["workspace", "--out", str(tmp_path / "ws")]) == 0
    capsys.readouterr()
    m = json.loads((tmp_path / "ws" / MANIFEST).read_text())
    edit(m)
    (tmp_path / "ws" / MANIFEST).write_text(json.dumps(m))
    v = verify(tmp_path / "ws")
    assert not v["complete"] and words in v["reason"], v


def test_thirty_ninth_corpus_hold_refusal_advises_what_the_rig_allows(capsys):
    """Corpus 39, F9: the refusal of --hold with --simulate advised a --set that is itself
    refused (1e-06 ms, 10000 ms) and showed a value given in seconds in ms. The hold is
    shown as given; the way to simulate it only when the rig allows that period."""
    for hold, words in (("1e-9", "the rig cannot simulate that period (rig parameter controller.sample_time = "
                                 "1e-06 ms must be 0 (continuous) or at least 0.01 ms"),
                        ("10", "the rig cannot simulate that period (rig parameter controller.sample_time = "
                               "10000 ms is out of range"),
                        ("2 ms", 'to simulate one of 2 ms, --set "controller.sample_time=2 ms"')):
        code, out, err = _run(["identify", "frf", "--simulate", "--actuator", "tilt", "--hold", hold], capsys)
        _one_line_error(code, err)
        assert f"--hold {hold} with --simulate" in err and words in err, err


def test_thirty_ninth_corpus_estimators_check_their_arguments():
    """Corpus 39, F5: the public estimators took a negative, zero or NaN area, mass,
    supply or leakage and returned NaN or nonsense (area=nan made LAPACK print to the
    terminal); other bad arguments raised NumPy's errors. Each is a digtwin error naming
    the argument; a string may carry a unit."""
    from digtwin.identify import (breakaway_runs, estimate_breakaway, estimate_flow_gain, estimate_friction,
                                  full_opening_run, velocity_runs)
    rig = digtwin.load_rig()
    A = rig.tilt.cylinder.area
    d = breakaway_runs(rig, "tilt", pairs=2)
    b = (d["t"], d["x"], d["i"], d["dp"])
    f = velocity_runs(rig, "tilt")
    fr = (f["t"], f["x"], f["v_ref"], f["dp"])
    g = full_opening_run(rig, "tilt")
    fl = (g["t"], g["x"], g["dp"])
    cases = [
        (lambda: estimate_breakaway(*b, area=-1.0), "area = -1 m^2 is out of range"),
        (lambda: estimate_breakaway(*b, area=0.0), "area = 0 m^2 is out of range"),
        (lambda: estimate_breakaway(*b, area=float("nan")), "area = nan m^2 is not finite"),
        (lambda: estimate_breakaway(*b, area=A, window=float("nan")), "window = nan s is not finite"),
        (lambda: estimate_breakaway(*b, area=A, window=-1.0), "window = -1 s is out of range"),
        (lambda: estimate_breakaway(*b, area=A, mass=-5.0), "mass = -5 kg is out of range"),
        (lambda: estimate_breakaway(*b, area=A, static_force=np.zeros(5)), "static_force has shape (5,)"),
        (lambda: estimate_breakaway(*b, area=A, band=3), "band = 3 must be two fractions"),
        (lambda: estimate_friction(*fr, area=float("nan")), "area = nan m^2 is not finite"),
        (lambda: estimate_friction(*fr, area=A, smoothing=-1.0), "smoothing = -1 s/m is out of range"),
        (lambda: estimate_flow_gain(*fl, area=A, supply=float("nan")), "supply = nan Pa is not finite"),
        (lambda: estimate_flow_gain(*fl, area=A, supply=-7e6), "supply = -7e+06 Pa is out of range"),
        (lambda: estimate_flow_gain(*fl, area=-A, supply=7e6), "area = -0.00135 m^2 is out of range"),
        (lambda: estimate_flow_gain(*fl, area=A, supply=7e6, leakage=float("nan")), "leakage = nan"),
        (lambda: estimate_flow_gain(*fl, area=A, supply=7e6, return_pressure=8e6), "must be below supply"),
        (lambda: estimate_flow_gain(*fl, area=A, supply=7e6, window=(1.0,)), "window = (1.0,) must be (t0, t1)"),
    ]
    for call, words in cases:
        with pytest.raises(DigtwinError) as info:
            call()
        assert words in str(info.value), (words, str(info.value))
    # a unit in a string: the same estimate as the SI number
    assert estimate_breakaway(*b, area=f"{A * 1e4} cm^2")["coulomb_N"] == pytest.approx(
        estimate_breakaway(*b, area=A)["coulomb_N"], rel=1e-12)


def test_thirty_ninth_corpus_loaded_experiments_stay_within_the_valve():
    """Corpus 39, F3: with a 200 kg load (which the supply holds) the virtual breakaway
    test gave 38.9 N for the rig's 16.2 N and the friction runs 29.4 N and 846 N s/m, exit
    0: the breakaway ramps rose from the 26 mA hold current past the valve's rated 45 mA
    (the record logging a command the valve did not get), the constant-speed runs asked
    70 % of the no-load speed, which the loaded valve cannot give. The ramps stay within
    the rated current, the default speeds within what the valve gives under the load, and
    a run whose valve saturated is refused saying so."""
    from digtwin.identify import velocity_runs
    from digtwin.identify.workflow import identify_record, run_experiment
    rig = digtwin.load_rig(overrides={"masses.load_mass": 200.0})
    for kind in ("breakaway", "friction"):
        r = identify_record(rig, kind, "tilt", run_experiment(rig, kind, "tilt", seed=1), simulated=True)
        for e in r.estimates:
            assert e.ci[0] <= e.model <= e.ci[1], (kind, e)
    heavy = digtwin.load_rig(overrides={"masses.load_mass": 280.0})
    with pytest.raises(DigtwinError, match="which leaves the ramps no room"):
        run_experiment(heavy, "breakaway", "tilt")
    with pytest.raises(DigtwinError, match=r"its valve was fully open .* of the run, so the piston could not hold"):
        velocity_runs(digtwin.load_rig(overrides={"masses.load_mass": 250.0}), "tilt", speeds=[0.12], repeats=1)


def test_thirty_ninth_corpus_breakaway_interval_holds_the_method_and_the_resolution():
    """Corpus 39, F1 and F4: at a high SNR the breakaway interval (the pairs' scatter)
    shrank below the estimator's own bias (+0.1 % on the model's tilt: 16.2157
    [16.2157, 16.2158] at 100 dB for 16.2 N); positions quantised in 0.1 mm steps shifted
    a built record's 30 N by 0.15 to 0.2 N, outside its interval every time. The interval
    holds the method's own error (0.2 %, twice its largest bias on noise-free records) and
    the most the positions' resolution can shift the estimate (the fit's weights times
    half a step), and says so. The record is built here (its own friction, mass and
    noise), not by the package."""
    from digtwin.identify import breakaway_runs, estimate_breakaway
    from digtwin.identify.workflow import identify_record
    rig = digtwin.load_rig()
    r = identify_record(rig, "breakaway", "tilt", breakaway_runs(rig, "tilt", snr_db=100, seed=1), simulated=True)
    e = r.estimates[0]
    assert e.ci[0] <= 16.2 <= e.ci[1] and "method's own error (0.2 %)" in e.holds

    def built(seed, quantum=None, fc=30.0, area=13.5e-4, cv=945.0, mass=188.6):
        rng = np.random.default_rng(seed)
        t, x, i, dp, pos, now = [], [], [], [], 0.142, 0.0
        for _ in range(8):
            for s in (1.0, -1.0):
                nb, ns = 1000 + int(fc / area / 5e3 * 1000), 500
                k = np.arange(nb)
                v = 2e-3 * np.arange(ns) / ns
                xs = pos + s * np.cumsum(v) / 1000
                t.append(now + np.arange(nb + ns) / 1000)
                x.append(np.concatenate([np.full(nb, pos), xs]))
                i.append(np.concatenate([4.23e-3 + s * 1e-4 * k / nb, 4.23e-3 + s * 1e-4 * (1 + np.arange(ns) / ns)]))
                dp.append(np.concatenate([8.4e5 + s * 5e3 * k / 1000,
                                          8.4e5 + s * (fc + cv * v + mass * 2e-3 / 0.5) / area]))
                pos, now = xs[-1], t[-1][-1] + 1e-3
        t, x, i, dp = (np.concatenate(a) for a in (t, x, i, dp))
        x = x + rng.normal(0, 5e-6, x.size)
        if quantum:
            x = np.round(x / quantum) * quantum
        return t, x, i, dp + rng.normal(0, 300, dp.size)
    for seed in range(3):
        q = estimate_breakaway(*built(seed, 1e-4), area=13.5e-4, mass=188.6)
        assert q["coulomb_ci_N"][0] <= 30.0 <= q["coulomb_ci_N"][1], q["coulomb_ci_N"]
        assert q["quantum_m"] == pytest.approx(1e-4) and any("quantised in steps of 0.1 mm" in w for w in q["warnings"])
        plain = estimate_breakaway(*built(seed), area=13.5e-4, mass=188.6)
        assert plain["quantum_m"] == 0.0 and plain["quantisation_shift_N"] == 0.0


def test_fortieth_corpus_identification_on_changed_rigs(capsys):
    """Corpus 40: F1, a leakier tilt's constant-speed runs (default speeds cut to what
    the valve gives less the leak, 8 to 57 mm/s) took a smoothed sign and gave Fc 20.6 N
    for 16.2: the speeds are the seed's fractions of the no-load speed the loaded valve
    gives (now within 5 %, not 27 %); F2, a breakaway test on a rig with Stribeck
    friction measures the breakaway force, not the Coulomb level (69 N for 46): said so,
    and identify all keeps the constant-speed runs' value; F5, `linear` called a real
    pole 29 times faster than w0 "slow"."""
    from digtwin.identify.workflow import identify_record, run_experiment
    leaky = digtwin.load_rig(overrides={"tilt.cylinder.leakage": 7e-11})
    r = identify_record(leaky, "friction", "tilt", run_experiment(leaky, "friction", "tilt", snr_db=None),
                        simulated=True)
    fc = next(e for e in r.estimates if e.parameter.endswith("coulomb"))
    assert abs(fc.value / 16.2 - 1) < 0.05, fc
    strib = digtwin.load_rig(overrides={"horizontal.friction.stribeck_force": 20.0})
    b = identify_record(strib, "breakaway", "horizontal", run_experiment(strib, "breakaway", "horizontal"),
                        simulated=True).estimates[0]
    assert "Stribeck (static) friction of 20 N" in b.caveat and b.as_dict()["ci95_caveat"] == b.caveat
    code, out, err = _run(["linear", "--actuator", "tilt", "--set", "masses.load_mass=250"], capsys)
    assert code == 0 and "slow pole" not in out and "real pole 480" in out and "faster than the pair here" in out, out


def test_fortieth_corpus_flow_gain_under_load(capsys):
    """Corpus 40, F3 and F4: the flow gain's interval (widened by 5e-4 of qN for its law's
    own error) missed the rig's value on a loaded or leakier tilt (+0.13 % at 150 kg,
    -0.064 % at 2.3 times the leak); the law's own error is now 3e-3, twice the largest
    bias on noise-free records. With 250 kg (which the supply holds) the estimate was
    1 % of the truth, blamed on the noise: the piston, its valve closed for the first
    0.1 s, sank faster than the loaded valve then lifted it, and the estimate took the
    sinking for the valve's speed. The run starts on the current that holds the load
    (250 kg: 19.00 l/min for 19); a run still not of the valve is refused saying so."""
    from digtwin.identify.workflow import identify_record, run_experiment
    for ov in ({"masses.load_mass": 150.0}, {"tilt.cylinder.leakage": 7e-11}):
        rig = digtwin.load_rig(overrides=ov)
        e = identify_record(rig, "flow", "tilt", run_experiment(rig, "flow", "tilt", seed=1), simulated=True).estimates[0]
        assert e.ci[0] <= e.model <= e.ci[1], (ov, e)
    heavy = digtwin.load_rig(overrides={"masses.load_mass": 250.0})
    e = identify_record(heavy, "flow", "tilt", run_experiment(heavy, "flow", "tilt"), simulated=True).estimates[0]
    assert e.ci[0] <= e.model <= e.ci[1], e
    import digtwin.identify.experiments as ex
    real = ex._loaded_speed
    ex._loaded_speed = lambda *a: (real(*a)[0], 10 * real(*a)[1])       # as if the valve gave ten times more
    try:
        code, out, err = _run(["identify", "flow", "--actuator", "tilt", "--simulate", "--set",
                               "masses.load_mass=250"], capsys)
    finally:
        ex._loaded_speed = real
    _one_line_error(code, err)
    assert "the run is of the load and the leak, not of the valve" in err, err
