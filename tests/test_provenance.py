"""Every output folder says what made it, and its rig.toml and task.toml run it again."""

import json
from pathlib import Path

import pytest

import digtwin
from digtwin.cli import main


def test_an_output_folder_reproduces_its_run(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["plan", "--set", "tilt.valve.nominal_flow=15", "--set", "supply.pressure=65 bar",
                 "--out", "a"]) == 0
    assert main(["plan", "--rig", "a/rig.toml", "--task", "a/task.toml", "--out", "b"]) == 0
    assert main(["plan", "--out", "c"]) == 0
    capsys.readouterr()
    a, b, c = (json.loads(Path(f"{x}/plan.json").read_text()) for x in "abc")
    assert a["duration_s"] == b["duration_s"] != c["duration_s"], "the overrides are in rig.toml"
    assert Path("a/trajectory.csv").read_bytes() == Path("b/trajectory.csv").read_bytes()
    prov = a["provenance"]
    assert prov["rig"]["overrides"] == ["tilt.valve.nominal_flow=15", "supply.pressure=65 bar"]
    assert prov["command"].startswith("digtwin plan --set") and prov["version"] == digtwin.__version__
    assert prov["task"]["name"] == "dig" and prov["numpy"]
    rig = digtwin.load_rig("a/rig.toml")
    assert rig.tilt.valve.nominal_flow == pytest.approx(15e-3 / 60, rel=1e-12)
    assert rig.supply.pressure == pytest.approx(65e5, rel=1e-12)
    assert rig.sources["supply.pressure"] == "override"
    run = json.loads(Path("a/run.json").read_text())
    assert run["wall_s"] > 0 and run["started"] <= run["ended"] and run["run_id"] == prov["run_id"]
    names = {e["name"] for e in json.loads(Path("a/manifest.json").read_text())["files"]}
    assert {"rig.toml", "task.toml", "run.json", "plan.json"} <= names


def test_the_dig_report_shows_the_provenance(tmp_path, capsys):
    assert main(["dig", "--set", "masses.load_mass=2", "--out", str(tmp_path / "d")]) == 0
    capsys.readouterr()
    page = (tmp_path / "d" / "report.html").read_text()
    assert "<h2>Provenance</h2>" in page and "masses.load_mass=2" in page
    s = json.loads((tmp_path / "d" / "summary.json").read_text())
    assert s["provenance"]["rig"]["overrides"] == ["masses.load_mass=2"]
    assert digtwin.load_rig(tmp_path / "d" / "rig.toml").masses.load_mass == 2.0
