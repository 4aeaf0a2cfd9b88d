import math

import pytest

from digtwin import units


def test_conversions_at_the_edges():
    assert units.to_si(70.0, "bar") == pytest.approx(70e5)
    assert units.to_si(3.8, "l/min") == pytest.approx(3.8 / 60e3)
    assert units.from_si(0.02, "mm") == pytest.approx(20.0)
    assert units.to_si(180.0, "deg") == pytest.approx(math.pi)
    assert units.to_si(150.0, "Hz") == pytest.approx(942.48, rel=1e-4)  # seed 2.2.2: 150 Hz ~ 942 rad/s


@pytest.mark.parametrize("text, expected", [
    ("20mm", (20.0, "mm")), ("20 mm", (20.0, "mm")), ("1e-3", (1e-3, None)),
    ("-1.5e2 l/min", (-150.0, "l/min")), (".5", (0.5, None)),
])
def test_parse_quantity(text, expected):
    assert units.parse_quantity(text) == expected


@pytest.mark.parametrize("text", ["abc", "3 furlong", ""])
def test_parse_quantity_rejects(text):
    with pytest.raises(ValueError):
        units.parse_quantity(text)


def test_every_unit_maps_to_an_si_unit_that_maps_to_itself():
    for unit, (factor, si) in units.UNITS.items():
        assert si in units.UNITS, unit
        assert units.UNITS[si] == (1.0, si)
        assert factor > 0
