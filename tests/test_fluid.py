"""cre.fem.fluid: air properties from temperature and pressure, and validation."""

import math

import pytest

from cre.fem.fluid import Fluid


def test_air_at_20_celsius_matches_the_textbook_formulas():
    air = Fluid.air(20.0)
    assert air.sound_speed == pytest.approx(331.3 * math.sqrt(1 + 20 / 273.15), rel=1e-12)
    # Ideal gas with R = 287.05 J/(kg·K).
    assert air.density == pytest.approx(101325 / (287.05 * 293.15), rel=1e-12)
    # Sutherland's law gives 1.81e-5 Pa·s at 20 °C to three digits (tables: 1.81e-5).
    assert air.viscosity == pytest.approx(1.81e-5, rel=5e-3)
    assert air.gamma == 1.4 and air.prandtl == 0.71 and air.pressure == 101325.0


def test_defaults_are_air_at_20_celsius_within_rounding():
    default, air = Fluid(), Fluid.air(20.0)
    # The defaults are rounded to four significant digits: 0.2 % at most.
    for name in ("density", "sound_speed", "viscosity", "pressure", "gamma", "prandtl"):
        assert getattr(default, name) == pytest.approx(getattr(air, name), rel=2e-3), name


def test_impedance_and_bulk_modulus():
    f = Fluid(density=1.2, sound_speed=340.0)
    assert f.impedance == pytest.approx(408.0, rel=1e-15)
    assert f.bulk_modulus == pytest.approx(1.2 * 340.0**2, rel=1e-15)


def test_temperature_and_pressure_dependence():
    cold, hot = Fluid.air(0.0), Fluid.air(40.0)
    assert cold.sound_speed == pytest.approx(331.3, rel=1e-12)
    assert hot.sound_speed > cold.sound_speed
    assert hot.density < cold.density  # hotter air is lighter at equal pressure
    assert hot.viscosity > cold.viscosity  # gas viscosity grows with temperature
    assert cold.viscosity == pytest.approx(1.716e-5, rel=1e-12)  # Sutherland reference
    half = Fluid.air(20.0, pressure=50662.5)
    assert half.density == pytest.approx(Fluid.air(20.0).density / 2, rel=1e-12)


def test_fluid_is_frozen_and_hashable():
    f = Fluid()
    with pytest.raises(AttributeError):
        f.density = 1.0  # type: ignore[misc]
    assert hash(f) == hash(Fluid())


@pytest.mark.parametrize(
    ("field", "value", "range_text"),
    [
        ("density", 0.0, "(0, inf)"),
        ("density", -1.2, "(0, inf)"),
        ("sound_speed", float("nan"), "(0, inf)"),
        ("gamma", 1.0, "(1, 1.66667]"),
        ("gamma", 2.0, "(1, 1.66667]"),
        ("prandtl", -0.7, "(0, inf)"),
        ("viscosity", 0.0, "(0, inf)"),
        ("pressure", float("inf"), "(0, inf)"),
    ],
)
def test_bad_fields_raise_with_name_value_and_range(field, value, range_text):
    with pytest.raises(ValueError) as err:
        Fluid(**{field: value})
    message = str(err.value)
    assert f"Fluid.{field}" in message
    assert repr(value) in message
    assert range_text in message


def test_non_numeric_field_is_rejected():
    with pytest.raises(ValueError, match="Fluid.density must be a real number"):
        Fluid(density="heavy")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "text"),
    [
        (
            {"temperature": -300.0},
            "temperature = -300.0 is outside the allowed range (-273.15, 1000]",
        ),
        ({"temperature": float("nan")}, "temperature = nan"),
        ({"pressure": 0.0}, "pressure = 0.0 is outside the allowed range (0, inf) Pa"),
    ],
)
def test_bad_air_arguments(kwargs, text):
    with pytest.raises(ValueError) as err:
        Fluid.air(**kwargs)
    assert text in str(err.value)
