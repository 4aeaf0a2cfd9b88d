"""The rig as data: seed values, provenance, loading, overrides and validation."""

import math

import pytest

import digtwin
from digtwin.errors import ParameterError
from digtwin.rig import field_specs


def test_seed_values_are_loaded_in_si(rig):
    # seed App. A and section 1 of the digest
    assert rig.geometry.beam_length == 1.490
    assert rig.geometry.tilt_pin_distance == 0.740
    assert rig.horizontal.cylinder.area == pytest.approx(10.7e-4)
    assert rig.tilt.cylinder.area == pytest.approx(13.5e-4)
    assert rig.horizontal.cylinder.stroke == 0.4
    assert rig.tilt.cylinder.stroke == 0.284
    assert rig.supply.pressure == pytest.approx(70e5)
    assert rig.horizontal.cylinder.leakage == pytest.approx(1e-11)
    assert rig.horizontal.valve.nominal_flow == pytest.approx(3.8e-3 / 60)
    assert rig.tilt.valve.nominal_flow == pytest.approx(19e-3 / 60)
    assert rig.horizontal.valve.natural_frequency == 942.0
    assert rig.tilt.valve.natural_frequency == 565.0
    assert rig.horizontal.friction.coulomb == 46.0 and rig.tilt.friction.coulomb == 16.2
    assert rig.horizontal.friction.viscous == 749.0 and rig.tilt.friction.viscous == 945.0
    assert rig.horizontal.cylinder.dead_volume_1 == pytest.approx(2.4e-4)
    assert rig.tilt.cylinder.dead_volume_2 == pytest.approx(2.052e-5)
    assert rig.horizontal.sensor.position_gain == pytest.approx(5 / 0.4)
    assert rig.tilt.valve.amplifier_gain == pytest.approx(0.045 / 5)
    assert rig.masses.sledge_mass == 26.0


def test_every_parameter_has_a_unit_and_a_provenance(rig):
    for row in rig.table():
        assert row["source"], row["name"]
        assert row["source"].startswith(("seed", "reconstructed", "calibrated")), row["name"]
        spec = field_specs()[row["name"]]
        assert spec.choices is not None or spec.edge, row["name"]
        if row["source"].startswith("reconstructed"):
            assert len(row["source"]) > len("reconstructed: ") + 10, "say why"


def test_rig_is_immutable(rig):
    with pytest.raises(AttributeError):
        rig.geometry.beam_length = 2.0


def test_overrides_by_dotted_name_in_edge_units(rig):
    r = digtwin.load_rig(overrides={"tilt.valve.nominal_flow": "38 l/min"})
    assert r.tilt.valve.nominal_flow == pytest.approx(38e-3 / 60)
    assert rig.tilt.valve.nominal_flow == pytest.approx(19e-3 / 60), "the default is untouched"
    r = digtwin.load_rig(overrides={"supply.pressure": "100 bar", "horizontal.valve.nominal_flow": "1e-4 m^3/s"})
    assert r.supply.pressure == pytest.approx(1e7)
    assert r.horizontal.valve.nominal_flow == pytest.approx(1e-4)
    assert r.sources["supply.pressure"] == "override"


def test_user_file_on_top_of_the_default(tmp_path):
    f = tmp_path / "my.toml"
    f.write_text('name = "bigger valve"\n[horizontal.valve]\n'
                 'nominal_flow = { value = 7.6, unit = "l/min", source = "catalogue" }\n'
                 '[masses]\nload_mass = 5\n')
    r = digtwin.load_rig(f)
    assert r.name == "bigger valve"
    assert r.horizontal.valve.nominal_flow == pytest.approx(7.6e-3 / 60)
    assert r.masses.load_mass == 5.0
    assert r.sources["horizontal.valve.nominal_flow"] == "catalogue"
    assert r.geometry.beam_length == 1.490


def test_round_trip_through_the_file_format(tmp_path, rig):
    from digtwin.io import write_toml
    path = write_toml(tmp_path / "rig.toml", rig.to_toml_dict())
    again = digtwin.load_rig(path)
    for name, value in rig.values().items():
        if isinstance(value, str):
            assert again.get(name) == value
        else:
            assert again.get(name) == pytest.approx(value, rel=1e-12), name
    assert again.sources == rig.sources


@pytest.mark.parametrize("overrides, words", [
    ({"tilt.valv.nominal_flow": 19}, ["unknown", "tilt.valve.nominal_flow"]),
    ({"masses.beam_mass": -3}, ["masses.beam_mass", "-3", "allowed", "kg"]),
    ({"masses.sledge_mass": float("nan")}, ["masses.sledge_mass", "not finite"]),
    ({"supply.pressure": "seventy"}, ["supply.pressure", "not a number"]),
    ({"supply.pressure": "70 l/min"}, ["supply.pressure", "does not convert"]),
    ({"supply.pressure": True}, ["supply.pressure", "wrong type"]),
    ({"masses.inertia_convention": "magic"}, ["inertia_convention", "physical", "thesis"]),
    ({"tilt.cylinder.cushion_length": 0.2}, ["cushion_length", "half"]),
    ({"supply.return_pressure": 8e6}, ["return_pressure", "below"]),
    ({"geometry.tilt_pin_distance": 2.0}, ["tilt_pin_distance", "shorter"]),
    ({"geometry.x1_max": 1.5}, ["start pose", "xp", "stroke"]),
    ({"geometry.tilt_length_retracted": 0.3}, ["start pose", "xm", "stroke"]),
])
def test_bad_values_give_one_line_errors(overrides, words):
    with pytest.raises(ParameterError) as info:
        digtwin.load_rig(overrides=overrides)
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


@pytest.mark.parametrize("text, words", [
    ("[geometry]\nbeam_length = \"long\"\n", ["geometry.beam_length", "not a number"]),
    ("[geometry]\nbeam_length = [1, 2]\n", ["geometry.beam_length", "wrong type"]),
    ("[geometry]\nbeam_lenght = 1.5\n", ["unknown", "geometry.beam_length"]),
    ("[masses]\nbeam_mass = -1\n", ["masses.beam_mass", "allowed"]),
    ("[masses]\nbeam_mass = nan\n", ["masses.beam_mass", "not finite"]),
    ("[masses]\nbeam_mass = { value = 1, unit = \"kg\", colour = \"red\" }\n", ["colour"]),
    ("[masses]\nbeam_mass = { unit = \"kg\" }\n", ["missing 'value'"]),
    ("[masses]\nbeam_mass = { value = 80, unit = \"stone\" }\n", ["unknown unit", "stone"]),
    ("[masses\nbeam_mass = 80\n", ["not valid TOML"]),
])
def test_bad_files_give_one_line_errors(tmp_path, text, words):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ParameterError) as info:
        digtwin.load_rig(f)
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


def test_missing_file(tmp_path):
    with pytest.raises(ParameterError, match="does not exist"):
        digtwin.load_rig(tmp_path / "nope.toml")


def test_get_and_actuator_lookups(rig):
    assert rig.get("tilt.cylinder.area") == rig.tilt.cylinder.area
    with pytest.raises(ParameterError, match="did you mean"):
        rig.get("tilt.cylinder.aera")
    with pytest.raises(ParameterError, match="horizontal"):
        rig.actuator("boom")
    assert math.isclose(rig.actuator("tilt").max_speed, rig.tilt.valve.nominal_flow / rig.tilt.cylinder.area)
