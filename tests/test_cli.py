"""The command line: results, --json everywhere, exit code 2 with one line on bad input."""

import json
import subprocess
import sys

import numpy as np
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
    (["statics", "--xp", "0.1", "--xm", "0.1", "--load", "-3"], ["--load", "[0, 10000] kg"]),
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
    proc = subprocess.run([sys.executable, "-m", "digtwin", "rig", "show", "--rig", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "masses.beam_mass" in proc.stderr


def test_simulate_step_writes_consistent_files(capsys, tmp_path):
    code, out, err = run(capsys, "simulate", "--step", "--to", "0.1,0.12", "--duration", "2",
                         "--out", str(tmp_path), "--json")
    assert code == 0, err
    summary = json.loads(out)["summary"]
    import numpy as np
    from scipy.io import loadmat
    import pyarrow.parquet as pq
    from digtwin.io import read_csv_columns
    cols = read_csv_columns(tmp_path / "simulation.csv")
    assert cols["_units"]["xp"] == "m" and cols["_units"]["p1_h"] == "Pa"
    assert np.max(np.abs(cols["error_p"])) * 1e3 == pytest.approx(summary["horizontal"]["max_error_mm"], rel=1e-6)
    mat = loadmat(tmp_path / "simulation.mat")["simulation"]
    np.testing.assert_allclose(mat["xm"][0, 0].ravel(), cols["xm"], rtol=1e-9)
    table = pq.read_table(tmp_path / "simulation.parquet")
    np.testing.assert_allclose(table.column("t").to_numpy(), cols["t"], rtol=1e-9)
    assert table.schema.field("vp").metadata[b"unit"] == b"m/s"
    assert (tmp_path / "simulation.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "summary.json").read_text())["summary"] == summary


def test_simulate_reference_csv(capsys, tmp_path):
    import numpy as np
    t = np.arange(0, 1.0001, 1e-3)
    ref = tmp_path / "ref.csv"
    np.savetxt(ref, np.column_stack([t, 20 + 30 * t, np.full_like(t, 142.0)]), delimiter=",",
               header="t [s],xp [mm],xm [mm]", comments="")
    code, out, err = run(capsys, "simulate", str(ref), "--json")
    assert code == 0, err
    assert json.loads(out)["summary"]["duration_s"] == pytest.approx(1.0)


@pytest.mark.parametrize("rows, words", [
    ("t,xp,xm\n0,0.1,0.1\n0,0.1,0.1\n", ["not increasing"]),
    ("t,xp,xm\n0,0.1,0.1\n1,nan,0.1\n", ["not finite"]),
    ("t,xp,xm\n0,0.1,0.1\n1,0.9,0.1\n", ["xp", "stroke"]),
    ("t,xp\n0,0.1\n1,0.1\n", ["lacks the column", "xm"]),
    ("t,xp,xm\n0,0.1\n", ["columns"]),
    ("t [s],xp [bar],xm\n0,0.1,0.1\n1,0.1,0.1\n", ["unit", "bar"]),
])
def test_simulate_bad_reference_csv(capsys, tmp_path, rows, words):
    f = tmp_path / "bad.csv"
    f.write_text(rows)
    code, out, err = run_exit(capsys, "simulate", str(f))
    assert code == 2 and err.count("\n") == 1, err
    for w in words:
        assert w in err, (w, err)


def test_linear_json_and_bode(capsys, tmp_path):
    code, out, err = run(capsys, "linear", "--actuator", "tilt", "--xp", "0.02", "--out", str(tmp_path), "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["w0_rad_s"] == pytest.approx(d["linearised_w0_rad_s"], rel=0.01)
    # c4 s^3 + c5 s^2 + s + c0 = c4 (s + pole) (s^2 + 2 beta w0 s + w0^2)
    assert d["c4_s2"] * d["pole_rad_s"] * d["w0_rad_s"] ** 2 == pytest.approx(d["c0"], rel=1e-6)
    assert (tmp_path / "bode_tilt.png").exists()


def test_records_from_mat_and_parquet(tmp_path, capsys):
    """What MATLAB users have: a breakaway record as .mat variables, the same as a
    digtwin struct export and as Parquet, read by --from; a trajectory's .mat export
    (its [t xp xm] 'ref' matrix) simulated directly."""
    import json
    import digtwin
    from digtwin.cli import main
    from digtwin.identify import COLUMNS, breakaway_runs
    from digtwin.io import export_series, write_mat
    rig = digtwin.load_rig()
    d = breakaway_runs(rig, "tilt", snr_db=40, seed=3)
    cols = list(COLUMNS["breakaway"])
    write_mat(tmp_path / "flat.mat", {c: d[c] for c in cols})
    export_series(tmp_path, "struct", cols, np.column_stack([d[c] for c in cols]), COLUMNS["breakaway"])
    results = []
    for f in ("flat.mat", "struct.mat", "struct.parquet", "struct.csv"):
        assert main(["identify", "breakaway", "--actuator", "tilt", "--from", str(tmp_path / f), "--json"]) == 0
        results.append(json.loads(capsys.readouterr().out)["coulomb_N"])
    assert results == pytest.approx([results[0]] * 4, rel=1e-8)        # CSV: 12 digits
    assert results[0] == pytest.approx(16.2, rel=0.02)
    assert main(["plan", "--out", str(tmp_path / "plan")]) == 0
    capsys.readouterr()
    assert main(["simulate", str(tmp_path / "plan" / "trajectory.mat"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["summary"]["duration_s"] == pytest.approx(14.35, abs=0.01)
    write_mat(tmp_path / "bad.mat", {"t": np.arange(5.0), "x": np.arange(4.0)})
    assert main(["identify", "flow", "--actuator", "tilt", "--from", str(tmp_path / "bad.mat")]) == 2
    assert "different lengths" in capsys.readouterr().err
