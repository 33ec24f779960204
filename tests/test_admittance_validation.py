"""Bad inputs raise a ValueError naming the parameter, its value and its allowed range."""

import warnings

import numpy as np
import pytest

import cre.admittance as ad
from cre.admittance import ValidityRangeWarning

FREQS = np.array([100.0, 1000.0])
WILSON = dict(porosity=0.95, tortuosity=1.2, flow_resistivity=2e4, shape_factor=1.0)
JCA = dict(
    porosity=0.95, tortuosity=1.2, flow_resistivity=2e4, viscous_length=1e-4, thermal_length=3e-4
)


def _raises(text, func, *args, **kwargs):
    with pytest.raises(ValueError) as err:
        func(*args, **kwargs)
    assert text in str(err.value), str(err.value)


@pytest.mark.parametrize("bad", [0.0, -10.0, float("nan"), float("inf")])
@pytest.mark.parametrize(
    "func", [ad.delany_bazley, ad.miki, ad.wilson_one_parameter], ids=lambda f: f.__name__
)
def test_frequency_must_be_positive_and_finite(func, bad):
    _raises(f"freqs = {bad!r}", func, [100.0, bad], 2e4)
    _raises("allowed range (0, inf) Hz", func, [100.0, bad], 2e4)


def test_empty_frequencies():
    _raises("freqs is empty", ad.delany_bazley, [], 2e4)


@pytest.mark.parametrize(
    ("name", "value", "range_text"),
    [
        ("porosity", 0.0, "(0, 1]"),
        ("porosity", 1.2, "(0, 1]"),
        ("porosity", float("nan"), "(0, 1]"),
        ("tortuosity", 0.9, "[1, inf)"),
        ("flow_resistivity", -5.0, "(0, inf) N·s/m⁴"),
        ("flow_resistivity", 0.0, "(0, inf) N·s/m⁴"),
        ("shape_factor", 0.05, "[0.1, 10]"),
        ("shape_factor", 11.0, "[0.1, 10]"),
    ],
)
def test_wilson_parameters(name, value, range_text):
    params = {**WILSON, name: value}
    _raises(
        f"{name} = {value!r} is outside the allowed range {range_text}", ad.wilson, FREQS, **params
    )


@pytest.mark.parametrize(
    ("name", "value", "range_text"),
    [
        ("porosity", -0.1, "(0, 1]"),
        ("tortuosity", 0.5, "[1, inf)"),
        ("viscous_length", 0.0, "(0, inf) m"),
        ("thermal_length", -1e-4, "(0, inf) m"),
    ],
)
def test_jca_parameters(name, value, range_text):
    params = {**JCA, name: value}
    _raises(
        f"{name} = {value!r} is outside the allowed range {range_text}", ad.jca, FREQS, **params
    )


@pytest.mark.parametrize("thickness", [0.0, -0.01, float("nan")])
def test_thickness_must_be_positive(thickness):
    medium = ad.miki(FREQS, 2e4)
    text = f"thickness = {thickness!r} is outside the allowed range (0, inf) m"
    _raises(text, ad.rigid_backed_impedance, medium, thickness)
    _raises(text, ad.layer_impedance, medium, thickness, 400.0)
    _raises(text, ad.surface_impedance, FREQS, [ad.AirGap(thickness)])


def test_panel_parameters():
    _raises(
        "mass = -1.0 is outside the allowed range [0, inf) kg/m²", ad.panel_impedance, FREQS, -1.0
    )
    _raises("resistance = -2.0", ad.panel_impedance, FREQS, 1.0, resistance=-2.0)


def test_model_bounds_are_narrower_than_formula_bounds():
    model = ad.get_model("wilson")
    # 500 N·s/m⁴ is a valid formula input but outside the fitting bounds [1e3, 1e6].
    ad.wilson(FREQS, **{**WILSON, "flow_resistivity": 500.0})
    _raises(
        "flow_resistivity = 500.0 is outside the allowed range [1000, 1e+06] N·s/m⁴",
        model.admittance,
        FREQS,
        flow_resistivity=500.0,
    )
    _raises("flow_resistivity = 2000000.0", model.admittance, FREQS, flow_resistivity=2e6)
    _raises(
        "thickness = 0.0 is outside the allowed range (0, 1] m",
        model.admittance,
        FREQS,
        thickness=0.0,
    )


def test_model_rejects_unknown_parameters():
    _raises(
        "unknown parameter(s) ['flow_resistance']",
        ad.get_model("miki").admittance,
        FREQS,
        flow_resistance=1e4,
    )


def test_unknown_model_names_list_the_known_ones():
    with pytest.raises(ValueError) as err:
        ad.get_model("delaney-bazley")
    message = str(err.value)
    assert "'delaney-bazley'" in message
    for name in ("delany-bazley", "miki", "wilson", "wilson-1", "jca", "panel"):
        assert name in message
    _raises(
        "unknown equivalent-fluid model 'foam'",
        ad.surface_impedance,
        FREQS,
        [ad.PorousLayer(0.05, "foam", {})],
    )


def test_layer_parameters_are_checked_in_stacks():
    layer = ad.PorousLayer(0.05, "wilson", {**WILSON, "porosity": 1.5})
    _raises("porosity = 1.5", ad.surface_impedance, FREQS, [layer])
    _raises(
        "missing: ['shape_factor']",
        ad.surface_impedance,
        FREQS,
        [ad.PorousLayer(0.05, "wilson", {k: v for k, v in WILSON.items() if k != "shape_factor"})],
    )


def test_bad_backings():
    layer = [ad.AirGap(0.01)]
    _raises("backing = 'soft'", ad.surface_impedance, FREQS, layer, backing="soft")
    _raises("backing impedance = (-1+0j)", ad.surface_impedance, FREQS, layer, backing=-1.0)


def test_delany_bazley_warns_outside_its_validity_range_but_still_computes():
    with pytest.warns(ValidityRangeWarning, match="0.01 < ρf/σ < 1"):
        out = ad.delany_bazley([10.0, 100.0], 1e5)  # ρf/σ ≈ 1.2e-4 .. 1.2e-3
    assert np.all(np.isfinite(out.characteristic_impedance))
    with pytest.warns(ValidityRangeWarning):
        ad.delany_bazley([5000.0], 2e3)  # ρf/σ ≈ 3
    with pytest.warns(ValidityRangeWarning):
        ad.get_model("delany-bazley").admittance([10.0], flow_resistivity=1e5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ad.delany_bazley([500.0, 2000.0], 2e4)  # ρf/σ in 0.03 .. 0.12: silent
        ad.miki([10.0], 1e5)  # Miki does not warn
