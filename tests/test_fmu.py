"""The FMU, simulated by FMPy (an independent FMI importer), against digtwin simulate on
the same input."""

import numpy as np
import pytest

import digtwin
from digtwin.control import PController
from digtwin.reference import Reference
from digtwin.simulate import simulate

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")


_RUNNER = """
import os, pickle, sys
import fmpy
args, kw = pickle.load(open(sys.argv[1], "rb"))
out = fmpy.simulate_fmu(*args, **kw)
with open(sys.argv[2] + ".part", "wb") as f:
    pickle.dump(out, f)
os.replace(sys.argv[2] + ".part", sys.argv[2])
"""


def _simulate_fmu(path, **kw):
    """fmpy.simulate_fmu in its own process, as the README advises for a Python importer:
    pythonfmu's runtime freed inside a Python host may abort it at exit, after its results
    (upstream NTNU-IHB/PythonFMU#228); the results are taken once written whole."""
    import os
    import pickle
    import subprocess
    import sys
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        job, res = os.path.join(d, "job.pkl"), os.path.join(d, "out.pkl")
        with open(job, "wb") as f:
            pickle.dump(((path,), kw), f)
        p = subprocess.run([sys.executable, "-c", _RUNNER, job, res], capture_output=True, text=True, timeout=600)
        assert os.path.exists(res), f"the FMPy run failed (exit {p.returncode}): {p.stderr[-2000:]}"
        with open(res, "rb") as f:
            return pickle.load(f)


def _fmu(tmp_path, capsys, *extra):
    from digtwin.cli import main
    assert main(["export", "fmu", "--out", str(tmp_path / "f"), *extra]) == 0
    capsys.readouterr()
    return str(tmp_path / "f" / "rig.fmu")


def test_fmu_with_currents_matches_simulate(tmp_path, capsys):
    path = _fmu(tmp_path, capsys)
    md = fmpy.read_model_description(path)
    assert md.fmiVersion == "2.0" and md.coSimulation is not None
    causal = {v.name: v.causality for v in md.modelVariables}
    assert causal["i_h"] == causal["i_t"] == "input"
    assert all(causal[n] == "output" for n in ("xp", "xm", "vp", "vm", "p1_h", "p2_h", "p1_t", "p2_t", "x_L", "y_L"))
    assert causal["tilt_valve_nominal_flow"] == "parameter"
    T = 1.5
    t = np.arange(0.0, T + 1e-9, 1e-3)
    ih = 0.01 * np.sin(2 * np.pi * 1.5 * t)
    it = np.where(t >= 0.3, -0.006, 0.0)
    sig = np.zeros(t.size, dtype=[("time", float), ("i_h", float), ("i_t", float)])
    sig["time"], sig["i_h"], sig["i_t"] = t, ih, it
    out = _simulate_fmu(path, stop_time=T, step_size=1e-3, input=sig, output_interval=1e-3,
                            output=["xp", "xm", "p1_h", "p2_t", "y_L"])
    rig = digtwin.load_rig()
    xp0, xm0 = digtwin.start_pose(rig)
    ref = Reference.step(rig, xp0=xp0, xm0=xm0, duration=T)
    r = simulate(rig, ref.with_injection(wh=ih, wt=it), PController(kp_horizontal=0.0, kp_tilt=0.0),
                 initial=(xp0, xm0), method="bogacki-shampine")
    n = min(out.size, r.t.size)
    assert np.ptp(r.xm) > 0.05, "the test moves the pistons"
    np.testing.assert_allclose(out["time"][:n], r.t[:n], atol=1e-12)
    # the same kernel, the same held inputs: equal to round-off
    assert np.max(np.abs(out["xp"][:n] - r.xp[:n])) < 1e-9
    assert np.max(np.abs(out["xm"][:n] - r.xm[:n])) < 1e-9
    assert np.max(np.abs(out["p1_h"][:n] - r.p1_h[:n])) < 1.0          # Pa
    assert np.max(np.abs(out["y_L"][:n] - r.y_L[:n])) < 1e-9


def test_fmu_parameters_change_the_plant(tmp_path, capsys):
    """A parameter set by the importer reaches the model: a heavier load sinks faster."""
    path = _fmu(tmp_path, capsys)
    runs = [_simulate_fmu(path, stop_time=0.5, step_size=1e-3, output=["xm"],
                              start_values={} if m is None else {"masses_load_mass": m}) for m in (None, 20.0)]
    rig = digtwin.load_rig(overrides={"masses.load_mass": 20.0})
    xp0, xm0 = digtwin.start_pose(rig)
    from digtwin.simulate import PlantStepper
    st = PlantStepper(rig)
    for _ in range(500):
        st.step(1e-3, 0.0, 0.0)
    assert runs[1]["xm"][-1] == pytest.approx(st.outputs()["xm"], abs=1e-9)
    assert runs[1]["xm"][-1] != pytest.approx(runs[0]["xm"][-1], abs=1e-7)


def test_fmu_with_the_controller_inside(tmp_path, capsys):
    path = _fmu(tmp_path, capsys, "--inputs", "references")
    rig = digtwin.load_rig()
    xp0, xm0 = digtwin.start_pose(rig)
    T = 1.0
    sig = np.array([(0.0, xp0, xm0), (0.2, xp0, xm0), (0.2, xp0 + 0.02, xm0 - 0.01), (T, xp0 + 0.02, xm0 - 0.01)],
                   dtype=[("time", float), ("xp_ref", float), ("xm_ref", float)])
    out = _simulate_fmu(path, stop_time=T, step_size=1e-3, input=sig, output=["xp", "xm"], output_interval=1e-3)
    t = np.arange(0.0, T + 1e-9, 1e-3)
    ref = Reference.from_arrays(rig, t, np.where(t >= 0.2, xp0 + 0.02, xp0), np.where(t >= 0.2, xm0 - 0.01, xm0),
                                np.zeros_like(t), np.zeros_like(t), np.zeros_like(t), np.zeros_like(t), dt=1e-3)
    r = simulate(rig, ref, PController(), method="bogacki-shampine")      # both at the loop's equilibrium
    n = min(out.size, r.t.size)
    assert abs(out["xp"][n - 1] - (xp0 + 0.02)) < 0.01           # the P loop brings it near the reference
    assert np.max(np.abs(out["xp"][:n] - r.xp[:n])) < 1e-9
    assert np.max(np.abs(out["xm"][:n] - r.xm[:n])) < 1e-9
    assert xm0 - out["xm"][0] == pytest.approx(2.35e-3, abs=0.05e-3)      # the P loop's holding offset, from the start


def test_fmu_references_start_at_the_start_pose_or_where_the_importer_sets_them(tmp_path, capsys):
    """The twenty-sixth hostile corpus, F3: the references FMU declared xp_ref/xm_ref with
    start = 0 and overwrote them with the start pose on leaving initialisation, so an
    importer's start values were ignored. They are declared at the start pose (4.17); a
    value set during initialisation is kept."""
    path = _fmu(tmp_path, capsys, "--inputs", "references")
    rig = digtwin.load_rig()
    xp0, xm0 = digtwin.start_pose(rig)
    md = fmpy.read_model_description(path)
    start = {v.name: v.start for v in md.modelVariables}
    assert float(start["xp_ref"]) == pytest.approx(xp0, abs=1e-12)
    assert float(start["xm_ref"]) == pytest.approx(xm0, abs=1e-12)
    T = 1.0
    kept = _simulate_fmu(path, stop_time=T, step_size=1e-3, output=["xp", "xm"], output_interval=1e-3)
    moved = _simulate_fmu(path, stop_time=T, step_size=1e-3, output=["xp", "xm"], output_interval=1e-3,
                          start_values={"xp_ref": xp0 + 0.02})
    # left alone, the horizontal holds its start; set to +20 mm, the P loop takes it towards there
    assert abs(kept["xp"][-1] - xp0) < 1e-3
    assert moved["xp"][-1] - xp0 > 0.01
    t = np.arange(0.0, T + 1e-9, 1e-3)
    ref = Reference.from_arrays(rig, t, np.full_like(t, xp0 + 0.02), np.full_like(t, xm0), *([np.zeros_like(t)] * 4),
                                dt=1e-3)
    r = simulate(rig, ref, PController(), initial=(xp0, xm0), method="bogacki-shampine")
    n = min(moved.size, r.t.size)
    # the FMU starts at the P loop's holding equilibrium, 1.4 um from the pose simulate starts at
    assert np.max(np.abs(moved["xp"][:n] - r.xp[:n])) < 5e-6


def test_fmu_guid_names_the_model(tmp_path):
    """The GUID is one per rig, input choice and digtwin version: two builds of one rig
    carry the same (pythonfmu drew a new uuid1 per build), another rig or the other
    inputs another; the FMU still runs in FMPy (which passes that GUID when it instantiates)."""
    from digtwin.fmu import export_fmu
    rig = digtwin.load_rig()
    g = [fmpy.read_model_description(str(export_fmu(r, tmp_path / f"{i}.fmu", inputs))).guid
         for i, (r, inputs) in enumerate([(rig, "currents"), (rig, "currents"), (rig, "references"),
                                          (rig.with_overrides({"supply.pressure": 6e6}), "currents")])]
    assert g[0] == g[1] and len({g[0], g[2], g[3]}) == 3
    out = _simulate_fmu(str(tmp_path / "1.fmu"), stop_time=0.05, output_interval=0.01, output=["xp"])
    assert np.all(np.isfinite(out["xp"]))


def test_fmu_declares_units_an_importer_can_convert(tmp_path):
    """Every number crossing the FMU carries its SI unit, defined in UnitDefinitions as
    powers of the base units, with the display unit of files and `rig show` (pressures
    in bar, pistons in mm): FMPy's validation of the modelDescription finds nothing. The
    base units are checked by physics, not against the table that made them: pressure x
    area is a force, a leakage coefficient x pressure a flow, a flow / area a velocity."""
    from fmpy.validation import validate_fmu

    from digtwin.fmu import export_fmu
    from digtwin.rig import field_specs
    specs = field_specs()
    for inputs in ("currents", "references"):
        path = str(export_fmu(digtwin.load_rig(), tmp_path / f"{inputs}.fmu", inputs))
        assert validate_fmu(path) == []
        md = fmpy.read_model_description(path)
        units = {u.name: u for u in md.unitDefinitions}
        var = {v.name: v for v in md.modelVariables}
        for n, s in specs.items():
            v = var[n.replace(".", "_")]
            assert v.unit == (None if s.si in (None, "-") else s.si), n
        for n in ("p1_h", "p2_h", "p1_t", "p2_t"):
            assert (var[n].unit, var[n].displayUnit) == ("Pa", "bar")
        ref = ("i_h", "A") if inputs == "currents" else ("xp_ref", "m")
        assert var[ref[0]].unit == ref[1] and var["xp"].unit == "m" and var["vm"].unit == "m/s"

        def dims(name):
            b = units[name].baseUnit
            return np.array([b.kg, b.m, b.s, b.A, b.rad])
        assert np.array_equal(dims("Pa") + dims("m^2"), dims("N"))
        assert np.array_equal(dims("m^3/(s*Pa)") + dims("Pa"), dims("m^3/s"))
        assert np.array_equal(dims("m^3/s") - dims("m^2"), dims("m/s"))
        assert np.array_equal(dims("N*s/m") + dims("m/s"), dims("N"))
        shown = {d.name: d.factor for d in units["Pa"].displayUnits}
        assert shown == {"bar": pytest.approx(1e-5, rel=1e-15)}
        assert {d.name: d.factor for d in units["m^3/s"].displayUnits} == {"l/min": pytest.approx(6e4)}
