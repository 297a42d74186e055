"""sins_core.units: the one unit parser and the constants, against numbers computed here, and the
units of the FMUs, the SSVs, the record columns and the Allan report that go through it."""
import math
from fractions import Fraction

import pytest

from fmu_adapter.units import DISPLAY_UNITS, unit_exponents
from sins_core import earth, units
from sins_fmu.noise.readoff import DATASHEET, SI_UNITS
from sins_fmu.ssp.units import convert

DEG = math.pi / 180.0   # independent of the module


def test_constants():
    assert units.G0_MPS2 == 9.80665 and earth.G0_MPS2 == units.G0_MPS2
    assert units.RAD_PER_DEG == DEG and units.DEG_PER_RAD == 180.0 / math.pi
    assert units.RAD_PER_ARCSEC == DEG / 3600.0 == math.pi / (180.0 * 3600.0)


@pytest.mark.parametrize("name, factor, dims", [
    ("deg/h", DEG / 3600.0, {"rad": 1, "s": -1}),
    ("deg/sqrt(h)", DEG / 60.0, {"rad": 1, "s": Fraction(-1, 2)}),
    ("m/s/h/sqrt(h)", 1.0 / 3600.0 / 60.0, {"m": 1, "s": Fraction(-5, 2)}),
    ("mg", 9.80665e-3, {"m": 1, "s": -2}),
    ("g", 9.80665, {"m": 1, "s": -2}),
    ("ug/sqrt(Hz)", 9.80665e-6, {"m": 1, "s": Fraction(-3, 2)}),
    ("m/s^2", 1.0, {"m": 1, "s": -2}),
    ("kg.m2/s2", 1.0, {"kg": 1, "m": 2, "s": -2}),
    ("arcsec", math.pi / 648000.0, {"rad": 1}),
    ("mrad", 1e-3, {"rad": 1}),
    ("ppm", 1e-6, {}),
])
def test_parse_unit_name_against_independent_factors(name, factor, dims):
    f, e = units.parse_unit_name(name)
    assert f == pytest.approx(factor, rel=1e-15)
    assert units.dimension(e) == units.dimension(dims)


@pytest.mark.parametrize("name", ["furlong", "deg/", "sqrt(", "m^x", "s" * 101])
def test_unknown_or_malformed_units_are_refused(name):
    with pytest.raises(ValueError):
        units.si_factor(name, "rad/s")


def test_si_factor_checks_the_quantity():
    assert units.si_factor("deg/h", "rad/s") == DEG / 3600.0
    with pytest.raises(ValueError, match=r"unit 'm/s' is not a unit of the same quantity as 'rad/s'"):
        units.si_factor("m/s", "rad/s")


def test_every_user_of_units_agrees_with_the_parser():
    """The FMUs' display units, the SSV conversion and the Allan report's datasheet units: one
    parser, so one factor per unit name (to the rounding of the hand-written products)."""
    for name, (unit, factor) in DISPLAY_UNITS.items():
        assert factor == pytest.approx(1.0 / units.si_factor(name, unit), rel=1e-15), name
        assert convert(1.0, name, unit) == pytest.approx(1.0 / factor, rel=1e-15), name
    for sensor, table in DATASHEET.items():
        for key, (name, factor) in table.items():
            assert factor * units.si_factor(name, SI_UNITS[sensor][key]) == pytest.approx(1.0, rel=1e-15)
    assert unit_exponents("m/s2") == {"m": 1, "s": -2} and unit_exponents("m2/s/s") == {"m": 2, "s": -2}
    for name in ("deg", "km", "rad/sqrt(s)", "furlong"):   # a factor, a non-integer exponent, unknown
        with pytest.raises(ValueError, match="UNITS"):
            unit_exponents(name)
