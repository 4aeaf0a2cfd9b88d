"""Identification on records digtwin did not make: the independent simulator of
tests/foreign (its own valve, friction laws, integrator and noise), written as a rig's
logger writes them (mm, bar, ms, mA; 500 Hz or 1 kHz; delays). Every estimate lands within
its stated accuracy (docs/model.md) or comes with a warning that names the cause."""

import numpy as np
import pytest

import digtwin
from digtwin.errors import ParameterError
from digtwin.identify import COLUMNS
from digtwin.identify.workflow import OPTIONAL_COLUMNS, identify_record
from digtwin.io import read_record
from foreign_rig import LOGGER_UNITS, L, dataclasses, matched, other_position, rel

#: stated accuracy of the FRF estimates on a linear plant (docs/model.md)
FRF_ACC = {40: {"w0": 0.005, "beta": 0.03, "E": 0.01},
           20: {"w0": 0.01, "beta": 0.05, "E": 0.02},
           10: {"w0": 0.03, "beta": 0.15, "E": 0.06}}


def _read(rec, kind, tmp_path):
    """The record through a CSV file, as a user's logger file is read."""
    path = rec.write_csv(tmp_path / f"{kind}.csv")
    need = [c for c in COLUMNS[kind] if c not in OPTIONAL_COLUMNS[kind]]
    return read_record(path, COLUMNS[kind], required=need, what=f"{kind} record")


def _frf_errors(ir, truth):
    f = ir.result["fit"]
    return {"w0": rel(f.w0_, truth["w0_rad_s"]), "beta": rel(f.beta_, truth["beta"]),
            "E": rel(ir.result["bulk_modulus_Pa"], truth["bulk_modulus_Pa"])}


def test_units_in_the_header_give_the_si_estimates(tmp_path):
    """A record written in ms, mm, mA and bar reads to the same estimates as its SI columns
    (the issue: x [mm] gave qN = 18,961 l/min, t [ms] 0.019 l/min, dp [bar] Fc = 0 N)."""
    plant, rig, pose = matched("tilt", law="hard")
    for kind, rec in (("frf", L.frf_record(dataclasses.replace(plant, Fc=0.0), x0=pose[1], snr_db=30,
                                          units=LOGGER_UNITS, amplitude=0.01)),
                      ("flow", L.flow_record(plant, snr_db=40, units=LOGGER_UNITS)),
                      ("friction", L.friction_record(plant, snr_db=40, units=LOGGER_UNITS, inner_hz=10000,
                                                     x_other=other_position("tilt", pose),
                                                     noise_std={"x": 5e-6}))):
        assert rec.units["t"] == "ms" and rec.units.get("dp", "bar") == "bar"
        r = rig if kind != "frf" else rig.with_overrides({"tilt.friction.coulomb": 0.0})
        opts = {"at": pose} if kind == "frf" else {}
        a = identify_record(r, kind, "tilt", _read(rec, kind, tmp_path), **opts)
        b = identify_record(r, kind, "tilt", rec.to_si(), **opts)
        for ea, eb in zip(a.estimates, b.estimates):
            assert ea.value == pytest.approx(eb.value, rel=1e-6)
        truth = {"frf": rec.truth["bulk_modulus_Pa"], "flow": rec.truth["nominal_flow_m3_s"],
                 "friction": rec.truth["coulomb_N"]}[kind]
        assert a.estimates[0].value == pytest.approx(truth, rel=0.03), kind


@pytest.mark.parametrize("unit, words", [("furlong", ["column x", "furlong"]), ("bar", ["column x", "bar"])])
def test_a_unit_that_is_unknown_or_of_the_wrong_kind_names_the_column(tmp_path, unit, words):
    plant, rig, pose = matched("tilt", law="hard")
    rec = L.flow_record(plant, snr_db=40, units={"t": "ms", "x": unit, "dp": "bar"})
    with pytest.raises(ParameterError) as info:
        _read(rec, "flow", tmp_path)
    for w in words:
        assert w in str(info.value)


@pytest.mark.parametrize("fs", [1000, 500])
@pytest.mark.parametrize("snr", [40, 20, 10])
@pytest.mark.parametrize("actuator", ["horizontal", "tilt"])
def test_frf_on_foreign_records(tmp_path, actuator, snr, fs):
    """The hold comes from the record's own time column (a 500 Hz record is not fitted
    with the rig file's 1 ms); no x_other in the record: the pose given, as --at does."""
    plant, rig, pose = matched(actuator)
    rec = L.frf_record(plant, x0=pose[0 if actuator == "horizontal" else 1], fs_ctrl=fs, snr_db=snr,
                       seed=3, units=LOGGER_UNITS, amplitude=0.01)
    ir = identify_record(rig, "frf", actuator, _read(rec, "frf", tmp_path), at=pose)
    assert ir.result["hold_s"] == pytest.approx(1.0 / fs, rel=1e-6)
    err = _frf_errors(ir, rec.truth)
    bad = {k: v for k, v in err.items() if abs(v) > FRF_ACC[snr][k]}
    assert not bad or ir.warnings, (bad, ir.warnings)
    if snr >= 20 and actuator == "horizontal":          # its resonance lies inside the coherent band
        assert not bad, (err, ir.warnings)
    if bad:
        assert any("extrapolated" in w or "does not explain" in w for w in ir.warnings), ir.warnings


def test_a_delay_is_named_and_then_estimated(tmp_path):
    """A one-sample computation delay: without --delay the fit says it does not explain
    the record and that a delay would; with --delay estimate the delay is found (1 ms)
    and the estimates are back within their accuracy."""
    plant, rig, pose = matched("tilt")
    rec = L.frf_record(plant, x0=pose[1], n_delay=1, snr_db=20, seed=5, units=LOGGER_UNITS, amplitude=0.01)
    data = _read(rec, "frf", tmp_path)
    plain = identify_record(rig, "frf", "tilt", data, at=pose)
    assert abs(_frf_errors(plain, rec.truth)["w0"]) > 0.05                   # silently wrong before
    assert any("delay" in w and "--delay estimate" in w for w in plain.warnings), plain.warnings
    fixed = identify_record(rig, "frf", "tilt", data, at=pose, delay="estimate")
    assert fixed.result["fit"].delay_ == pytest.approx(rec.truth["delay_s"], abs=2e-4)
    err = _frf_errors(fixed, rec.truth)
    assert all(abs(err[k]) < 3 * FRF_ACC[20][k] for k in err), err
    # within the 20 dB accuracy, or the heavily damped tilt's band warning names why not
    assert all(abs(err[k]) < FRF_ACC[20][k] for k in err) or any("extrapolated" in w for w in fixed.warnings)


@pytest.mark.parametrize("actuator", ["horizontal", "tilt"])
def test_a_faster_valve_is_named_and_then_fitted(tmp_path, actuator):
    """A valve four times faster than the rig file says: the fit says so (and how fast);
    with --fit-valve the valve's frequency is found and the estimates are right."""
    plant, rig, pose = matched(actuator)
    plant = dataclasses.replace(plant, wn=4 * plant.wn)
    rec = L.frf_record(plant, x0=pose[0 if actuator == "horizontal" else 1], snr_db=20, seed=6,
                       units=LOGGER_UNITS, amplitude=0.01)
    data = _read(rec, "frf", tmp_path)
    plain = identify_record(rig, "frf", actuator, data, at=pose)
    assert any("--fit-valve" in w for w in plain.warnings), plain.warnings
    fixed = identify_record(rig, "frf", actuator, data, at=pose, fit_valve=True)
    f = fixed.result["fit"]
    assert f.valve_wn_ == pytest.approx(plant.wn, rel=0.25)
    err = _frf_errors(fixed, rec.truth)
    # within the 20 dB accuracy, or (the heavily damped tilt) the band warning names why not
    assert all(abs(err[k]) < 4 * FRF_ACC[20][k] for k in err), (err, fixed.warnings)
    assert all(abs(err[k]) < FRF_ACC[20][k] for k in err) or any("extrapolated" in w for w in fixed.warnings)


@pytest.mark.parametrize("snr", [40, 20])
@pytest.mark.parametrize("law", ["hard", "lugre", "tanh"])
def test_friction_is_unbiased_whatever_the_law(tmp_path, law, snr):
    """Constant-speed runs on hard-Coulomb, LuGre and tanh plants (the issue: the rig's
    smoothing as the sign regressor biased Fc by +3 % with intervals excluding the
    truth): within 0.5 % (40 dB) / 1.5 % (20 dB), the truth inside the interval."""
    plant, rig, pose = matched("tilt", law=law)
    noise = {"x": 5e-6 * 10 ** ((40 - snr) / 20)}           # a 16-bit position converter at 40 dB
    rec = L.friction_record(plant, law=law, snr_db=snr, seed=2, units=LOGGER_UNITS, inner_hz=10000,
                            x_other=other_position("tilt", pose), noise_std=noise)
    ir = identify_record(rig, "friction", "tilt", _read(rec, "friction", tmp_path))
    tol = 0.005 if snr == 40 else 0.015
    res = ir.result
    assert res["coulomb_N"] == pytest.approx(rec.truth["coulomb_N"], rel=tol)
    assert res["viscous_N_s_m"] == pytest.approx(rec.truth["viscous_N_s_m"], rel=tol)
    assert res["sign"] == "hard sign"


@pytest.mark.parametrize("law", ["lugre", "hard"])
def test_breakaway_on_foreign_records(tmp_path, law):
    """A one-axis rig logs no x_other: no statics of the rig file's two-axis mechanism is
    subtracted (its gravity load would vary with a pose this plant does not have)."""
    plant, rig, pose = matched("horizontal", law=law)
    rec = L.breakaway_record(plant, law=law, snr_db=40, seed=1, units=LOGGER_UNITS,
                             x_other=other_position("horizontal", pose))
    data = _read(rec, "breakaway", tmp_path)
    data.pop("x_other")
    ir = identify_record(rig, "breakaway", "horizontal", data)
    assert ir.result["coulomb_N"] == pytest.approx(rec.truth["coulomb_N"], rel=0.02)


@pytest.mark.parametrize("fs", [1000, 500])
def test_flow_on_foreign_records(tmp_path, fs):
    plant, rig, pose = matched("tilt", law="hard")
    rec = L.flow_record(plant, snr_db=40, fs=fs, units=LOGGER_UNITS)
    ir = identify_record(rig, "flow", "tilt", _read(rec, "flow", tmp_path))
    assert ir.result["nominal_flow_m3_s"] == pytest.approx(rec.truth["nominal_flow_m3_s"], rel=0.01)


def test_records_that_say_nothing_are_refused(tmp_path):
    """No excitation, no motion, negative friction: refused with the reason, never an
    estimate (and so never a rig file)."""
    plant, rig, pose = matched("tilt", law="hard")
    frf = L.frf_record(plant, x0=pose[1], snr_db=20, units=LOGGER_UNITS).to_si()
    frf["w"] = np.zeros_like(frf["w"])
    with pytest.raises(ParameterError, match="no excitation"):
        identify_record(rig, "frf", "tilt", frf, at=pose)
    fr = L.friction_record(plant, snr_db=40, inner_hz=10000, noise_std={"x": 5e-6},
                           x_other=other_position("tilt", pose)).to_si()
    still = dict(fr, x=np.full_like(fr["x"], 0.1))
    with pytest.raises(ParameterError, match="does not follow"):
        identify_record(rig, "friction", "tilt", still)
    flipped = dict(fr, dp=-fr["dp"])
    with pytest.raises(ParameterError, match="negative friction"):
        identify_record(rig, "friction", "tilt", flipped)
    flow = L.flow_record(plant, snr_db=40).to_si()
    with pytest.raises(ParameterError, match="does not move"):
        identify_record(rig, "flow", "tilt", dict(flow, x=np.full_like(flow["x"], 0.05)))


def test_identify_all_from_an_empty_folder_is_an_error(tmp_path, capsys):
    from digtwin.cli import main
    (tmp_path / "empty").mkdir()
    assert main(["identify", "all", "--from", str(tmp_path / "empty"), "--write-rig",
                 str(tmp_path / "rig.toml")]) == 2
    err = capsys.readouterr().err
    assert "no records" in err and err.count("\n") == 1
    assert not (tmp_path / "rig.toml").exists()
    assert main(["identify", "frf", "--actuator", "tilt", "--simulate", "--snr", "-20"]) == 2
    assert "--snr" in capsys.readouterr().err


def test_a_logger_with_epoch_time_stamps_identifies_as_one_from_zero(tmp_path):
    """The independent simulator's 500 Hz horizontal FRF record in the logger's units (ms,
    mm, mA), its time column the integer milliseconds since 1970 such a logger writes
    (1.7e12 ms: a double in seconds resolves 2.4e-7 s there, so its exact 2 ms steps read
    back jittered): the same w0, beta and bulk modulus as the record counted from 0, and
    the truth within the stated accuracy at 40 dB."""
    plant, rig, pose = matched("horizontal")
    rec = L.frf_record(plant, x0=pose[0], fs_ctrl=500, snr_db=40, seed=3, units=LOGGER_UNITS, amplitude=0.01)
    names = list(rec.columns)
    header = ",".join(rec.header())
    files = {}
    for label, offset in (("zero", 0.0), ("epoch", 1.7e12)):
        data = np.column_stack([np.round(rec.columns[n] + offset) if n == "t" else rec.columns[n] for n in names])
        files[label] = tmp_path / f"{label}.csv"
        np.savetxt(files[label], data, delimiter=",", fmt="%.17g", header=header, comments="")
    need = [c for c in COLUMNS["frf"] if c not in OPTIONAL_COLUMNS["frf"]]
    got = {k: identify_record(rig, "frf", "horizontal", read_record(p, COLUMNS["frf"], required=need), at=pose)
           for k, p in files.items()}
    assert np.ptp(np.diff(read_record(files["epoch"], COLUMNS["frf"], required=need)["t"])) > 1e-7   # jittered
    zero, epoch = (g.result for g in (got["zero"], got["epoch"]))
    assert epoch["hold_s"] == pytest.approx(2e-3, rel=1e-8)      # the span to a 2.4e-7 s stamp
    assert epoch["fit"].w0_ == pytest.approx(zero["fit"].w0_, rel=1e-6)
    assert epoch["fit"].beta_ == pytest.approx(zero["fit"].beta_, rel=1e-6)
    assert epoch["bulk_modulus_Pa"] == pytest.approx(zero["bulk_modulus_Pa"], rel=1e-6)
    err = _frf_errors(got["epoch"], rec.truth)
    assert all(abs(v) <= FRF_ACC[40][k] for k, v in err.items()), err


@pytest.mark.parametrize("other_fc", [1.0, 1.5])
def test_identify_all_holds_breakaway_against_the_runs_on_foreign_records(tmp_path, other_fc):
    """identify all takes the breakaway tests' Coulomb friction and holds it against the
    constant-speed runs' (corpus 32, F3), here on the independent simulator's records in
    the logger's units: from one plant the two agree, the interval holds the truth and no
    note is made; with the breakaway record from a plant of 1.5 times the Coulomb friction
    the breakaway value is kept, its interval widened to hold both plants' truths, and the
    note says so."""
    from digtwin.identify.workflow import identify_all
    plant, rig, pose = matched("horizontal", law="hard")
    runs = L.friction_record(plant, law="hard", snr_db=40, seed=2, units=LOGGER_UNITS, inner_hz=10000,
                             x_other=other_position("horizontal", pose), noise_std={"x": 5e-6})
    other = dataclasses.replace(plant, Fc=plant.Fc * other_fc)
    brk = L.breakaway_record(other, law="hard", snr_db=40, seed=1, units=LOGGER_UNITS,
                             x_other=other_position("horizontal", pose))
    b = _read(brk, "breakaway", tmp_path)
    b.pop("x_other")
    res = identify_all(rig, {("friction", "horizontal"): _read(runs, "friction", tmp_path),
                             ("breakaway", "horizontal"): b})
    fc = next(e for e in res.estimates if e.parameter == "horizontal.friction.coulomb")
    assert fc.value == pytest.approx(other.Fc, rel=0.02)
    held = [n for n in res.notes if "beyond their intervals: the breakaway value is kept" in n]
    if other_fc == 1.0:
        assert not held, res.notes
        assert fc.ci[0] <= plant.Fc <= fc.ci[1]
    else:
        assert held, res.notes
        runs_fc = res.results["friction_horizontal"].result["coulomb_N"]
        assert runs_fc == pytest.approx(plant.Fc, rel=0.005)
        assert fc.ci[0] <= runs_fc and fc.ci[1] >= fc.value         # both estimates inside
        assert fc.ci[0] <= plant.Fc * 1.005 and fc.ci[1] >= other.Fc * 0.98
