"""The command line: results, --json everywhere, exit code 2 with one line on bad input."""

import json
import subprocess
import sys

import pytest

from digtwin.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def run_exit(capsys, *argv):
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def test_rig_show_json_has_units_and_sources(capsys):
    code, out, err = run(capsys, "rig", "show", "--json")
    assert code == 0
    data = json.loads(out)
    rows = {r["name"]: r for r in data["parameters"]}
    assert rows["tilt.valve.nominal_flow"]["value"] == pytest.approx(19.0)
    assert rows["tilt.valve.nominal_flow"]["unit"] == "l/min"
    assert rows["supply.pressure"]["unit"] == "bar"
    assert all(r["source"] for r in rows.values())
    assert data["derived"]["static_forces_at_start_N"]["tilt"] == pytest.approx(1135, rel=0.02)


def test_rig_show_with_set(capsys):
    code, out, _ = run(capsys, "rig", "show", "--json", "--set", "tilt.valve.nominal_flow=38")
    rows = {r["name"]: r for r in json.loads(out)["parameters"]}
    assert rows["tilt.valve.nominal_flow"]["value"] == pytest.approx(38.0)
    assert rows["tilt.valve.nominal_flow"]["source"] == "override"


def test_forward_and_backward(capsys):
    code, out, _ = run(capsys, "kinematics", "forward", "--xp", "20 mm", "--xm", "0.142", "--json")
    assert code == 0
    d = json.loads(out)
    assert d["x_m"] == pytest.approx(0.75, abs=1e-3) and d["y_m"] == pytest.approx(0.0, abs=1e-3)
    code, out, _ = run(capsys, "kinematics", "backward", "--x", "0.75,0.9", "--y", "0,-0.1", "--json")
    d = json.loads(out)
    assert d["xp_m"][0] == pytest.approx(0.02, abs=1e-9)
    assert len(d["xm_m"]) == 2
    code, out, _ = run(capsys, "kinematics", "forward", "--xp", "0.02", "--xm", "0.142")
    assert "L = (0.7500" in out


def test_statics_json(capsys):
    code, out, _ = run(capsys, "statics", "--xp", "0.02", "--xm", "0.142", "--json")
    d = json.loads(out)
    assert d["force_tilt_N"] == pytest.approx(1135, rel=0.02)
    assert d["pressure_difference_tilt_bar"] == pytest.approx(1135 / 13.5e-4 / 1e5, rel=0.02)


def test_workspace_writes_png_and_svg(capsys, tmp_path):
    code, out, _ = run(capsys, "workspace", "--out", str(tmp_path), "--json")
    assert code == 0
    d = json.loads(out)
    assert (tmp_path / "workspace.png").stat().st_size > 10_000
    assert (tmp_path / "workspace.svg").read_text().lstrip().startswith("<?xml")
    assert d["area_m2"] > 0.1
    assert not list(tmp_path.glob(".*tmp")), "no temporary files left behind"


def test_demo(capsys, tmp_path):
    code, out, _ = run(capsys, "demo", "--out", str(tmp_path))
    assert code == 0
    s = json.loads((tmp_path / "rig_summary.json").read_text())
    assert s["max_speed_m_s"]["horizontal"] == pytest.approx(0.0592, abs=5e-5)


@pytest.mark.parametrize("argv, words", [
    (["kinematics", "backward", "--x", "2", "--y", "0"], ["outside the workspace", "xp"]),
    (["kinematics", "backward", "--x", "nan", "--y", "0"], ["not finite"]),
    (["kinematics", "forward", "--xp", "0.5", "--xm", "0.1"], ["stroke"]),
    (["kinematics", "forward", "--xp", "abc", "--xm", "0.1"], ["--xp", "abc"]),
    (["kinematics", "forward", "--xp", "2 bar", "--xm", "0.1"], ["--xp", "does not convert"]),
    (["rig", "show", "--set", "tilt.valv.nominal_flow=19"], ["did you mean", "tilt.valve.nominal_flow"]),
    (["rig", "show", "--set", "masses.beam_mass=-5"], ["masses.beam_mass", "allowed"]),
    (["rig", "show", "--set", "masses.beam_mass"], ["KEY=VALUE"]),
    (["rig", "show", "--set", "supply.pressure=high"], ["supply.pressure", "not a number"]),
    (["rig", "show", "--rig", "/nonexistent/rig.toml"], ["does not exist"]),
    (["statics", "--xp", "0.1", "--xm", "0.1", "--load", "-3"], ["--load", ">= 0"]),
    (["frobnicate"], ["invalid choice"]),
    (["statics", "--xp", "0.1"], ["required"]),
])
def test_bad_input_exit_2_one_line(capsys, argv, words):
    code, out, err = run_exit(capsys, *argv)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("digtwin: error:"), err
    assert "Traceback" not in err
    for w in words:
        assert w in err, (w, err)


def test_console_script_exit_code_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[masses]\nbeam_mass = \"heavy\"\n")
    proc = subprocess.run([sys.executable, "-m", "digtwin.cli", "rig", "show", "--rig", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "masses.beam_mass" in proc.stderr
