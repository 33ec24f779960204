"""The model objects and the registry: what a stage-2 fitter relies on."""

import numpy as np
import pytest

import cre.admittance as ad
from cre.fem.fluid import Fluid

FLUID = Fluid()
FREQS = np.geomspace(50.0, 5000.0, 30)
FOAM = dict(porosity=0.98, tortuosity=1.1, flow_resistivity=1.5e4, shape_factor=1.2)
SKIN = dict(porosity=0.9, tortuosity=1.6, flow_resistivity=8e4, shape_factor=0.8)


def _prefixed(prefix, params):
    return {f"{prefix}_{k}": v for k, v in params.items()}


def test_required_models_are_registered():
    names = ad.available_models()
    for required in ("delany-bazley", "miki", "wilson", "wilson-1", "jca", "panel"):
        assert required in names
    assert "two-layer-wilson" in names and "two-layer-wilson-tied" in names
    assert list(names) == sorted(names)
    for name in names:
        model = ad.get_model(name)
        assert isinstance(model, ad.AdmittanceModel)
        assert model.name == name
        assert model is ad.get_model(name)  # shared, immutable in use


def test_parameters_units_bounds_defaults_and_log_hint():
    model = ad.get_model("wilson")
    assert model.parameter_names == (
        "porosity",
        "tortuosity",
        "flow_resistivity",
        "shape_factor",
        "thickness",
    )
    lower, upper = model.bounds
    by_name = dict(zip(model.parameter_names, zip(lower, upper, strict=True), strict=True))
    assert by_name["flow_resistivity"] == (1e3, 1e6)
    assert by_name["shape_factor"] == (0.1, 10.0)
    assert by_name["porosity"] == (0.0, 1.0) and model.parameters[0].lower_open
    assert by_name["tortuosity"][0] == 1.0
    assert dict(zip(model.parameter_names, model.log_scale, strict=True)) == {
        "porosity": False,
        "tortuosity": False,
        "flow_resistivity": True,
        "shape_factor": False,
        "thickness": False,
    }
    units = {p.name: p.unit for p in model.parameters}
    assert units["flow_resistivity"] == "N·s/m⁴" and units["thickness"] == "m"
    for name in ad.available_models():
        m = ad.get_model(name)
        m.check(**m.defaults)  # every default is inside its bounds


def test_vector_round_trip():
    model = ad.get_model("jca")
    params = {**model.defaults, "flow_resistivity": 3.3e4}
    x = model.vector(**params)
    assert x.shape == (6,)
    assert model.values(x) == params
    with pytest.raises(ValueError, match="expected 6 values"):
        model.values(x[:3])


def test_single_layer_model_is_the_formula_on_a_rigid_wall():
    for name, params in [
        ("wilson", FOAM),
        ("wilson-1", {"flow_resistivity": 2e4}),
        ("miki", {"flow_resistivity": 2e4}),
        ("jca", ad.get_model("jca").defaults),
    ]:
        intrinsic = {k: v for k, v in params.items() if k != "thickness"}
        medium = ad.equivalent_fluid(name, FREQS, fluid=FLUID, **intrinsic)
        expected = 1 / ad.rigid_backed_impedance(medium, 0.04)
        got = ad.get_model(name).admittance(FREQS, FLUID, **intrinsic, thickness=0.04)
        np.testing.assert_allclose(got, expected, rtol=1e-12)
        np.testing.assert_allclose(
            ad.get_model(name).surface_impedance(FREQS, FLUID, **intrinsic, thickness=0.04),
            1 / expected,
            rtol=1e-12,
        )


def test_seat_is_one_call_and_matches_the_model_object():
    """Thick foam under the 8.25 mm foam-and-fabric layer, 60 mm in total (paper 3.2)."""
    top, bottom = ad.SEAT_TOP_THICKNESS, ad.BACKREST_THICKNESS - ad.SEAT_TOP_THICKNESS
    stack = ad.surface_admittance(
        FREQS,
        [ad.PorousLayer(top, "wilson", SKIN), ad.PorousLayer(bottom, "wilson", FOAM)],
        fluid=FLUID,
    )
    backrest = ad.seat_model(ad.BACKREST_THICKNESS, fluid_model="wilson")
    params = {**_prefixed("top", SKIN), **_prefixed("bottom", FOAM)}
    np.testing.assert_allclose(backrest.admittance(FREQS, FLUID, **params), stack, rtol=1e-12)
    full = ad.get_model("two-layer-wilson")
    np.testing.assert_allclose(
        full.admittance(FREQS, FLUID, **params, top_thickness=top, bottom_thickness=bottom),
        stack,
        rtol=1e-12,
    )


def test_two_seat_patches_share_their_parameters():
    backrest = ad.seat_model(ad.BACKREST_THICKNESS)
    cushion = ad.seat_model(ad.CUSHION_THICKNESS)
    assert backrest.parameter_names == cushion.parameter_names
    assert len(backrest.parameter_names) == 8  # 4 Wilson parameters per layer
    assert backrest.fixed["bottom_thickness"] == pytest.approx(0.060 - 0.00825)
    assert cushion.fixed["bottom_thickness"] == pytest.approx(0.055 - 0.00825)
    params = {**_prefixed("top", SKIN), **_prefixed("bottom", FOAM)}
    # Same material, different thickness: different admittances.
    a, b = backrest.admittance(FREQS, **params), cushion.admittance(FREQS, **params)
    assert np.max(np.abs(a / b - 1)) > 1e-3
    with pytest.raises(ValueError, match="top_thickness = 0.07 must be less than"):
        ad.seat_model(0.06, top_thickness=0.07)


def test_tied_two_layer_model_is_one_layer_of_the_summed_thickness():
    tied = ad.get_model("two-layer-wilson-tied")
    assert tied.parameter_names == (
        "porosity",
        "tortuosity",
        "flow_resistivity",
        "shape_factor",
        "top_thickness",
        "bottom_thickness",
    )
    got = tied.admittance(FREQS, **FOAM, top_thickness=0.01, bottom_thickness=0.03)
    one = ad.get_model("wilson").admittance(FREQS, **FOAM, thickness=0.04)
    np.testing.assert_allclose(got, one, rtol=1e-10)


def test_fix_removes_parameters_and_checks_them():
    model = ad.get_model("wilson").fix(thickness=0.03)
    assert "thickness" not in model.parameter_names
    assert model.fixed == {"thickness": 0.03}
    np.testing.assert_allclose(
        model.admittance(FREQS, **FOAM),
        ad.get_model("wilson").admittance(FREQS, **FOAM, thickness=0.03),
        rtol=1e-15,
    )
    with pytest.raises(ValueError, match="cannot fix \\['depth'\\]"):
        model.fix(depth=0.1)
    with pytest.raises(ValueError, match="thickness = -0.01 is outside the allowed range"):
        ad.get_model("wilson").fix(thickness=-0.01)
    with pytest.raises(ValueError, match="unknown parameter"):
        model.admittance(FREQS, thickness=0.05)  # fixed parameters are no longer free


def test_panel_models():
    panel = ad.get_model("panel")
    a = panel.admittance(FREQS, mass=2.0, resistance=500.0, stiffness=1e6)
    np.testing.assert_allclose(a, 1 / ad.panel_impedance(FREQS, 2.0, 500.0, 1e6), rtol=1e-14)
    cavity = ad.get_model("panel-cavity")
    got = cavity.admittance(FREQS, mass=0.3, resistance=200.0, stiffness=0.0, cavity_depth=0.05)
    stack = ad.surface_admittance(FREQS, [ad.Panel(0.3, 200.0), ad.AirGap(0.05)], fluid=FLUID)
    np.testing.assert_allclose(got, stack, rtol=1e-12)


def test_air_gap_variant_matches_the_stack():
    model = ad.get_model("jca-air-gap")
    params = {**model.defaults, "thickness": 0.02, "air_gap_thickness": 0.03}
    intrinsic = {k: v for k, v in params.items() if not k.endswith("thickness")}
    stack = ad.surface_admittance(
        FREQS, [ad.PorousLayer(0.02, "jca", intrinsic), ad.AirGap(0.03)], fluid=FLUID
    )
    np.testing.assert_allclose(model.admittance(FREQS, FLUID, **params), stack, rtol=1e-12)


def test_layered_model_builder():
    mixed = ad.layered_model(["delany-bazley", "wilson"])
    assert mixed.parameter_names[0] == "top_flow_resistivity"
    assert "bottom_shape_factor" in mixed.parameter_names
    three = ad.layered_model(["miki", "miki", "miki"])
    assert "layer3_thickness" in three.parameter_names
    with pytest.raises(ValueError, match="tied=True needs the same model"):
        ad.layered_model(["miki", "jca"], tied=True)
    with pytest.raises(ValueError, match="unknown equivalent-fluid model 'glasswool'"):
        ad.layered_model(["glasswool"])


def test_register_model_rejects_duplicates():
    with pytest.raises(ValueError, match="already registered"):
        ad.register_model("wilson", lambda: ad.get_model("wilson"))


def test_import_does_not_need_the_compiled_core():
    import subprocess
    import sys

    code = (
        "import sys, cre.admittance, cre.fem.fluid; "
        "assert 'cre._core' not in sys.modules, 'cre._core was imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_models_travel_to_worker_processes():
    """Pickled (as a worker receives them), models give the same admittance, bit for bit."""
    import pickle

    models = [
        ad.get_model(n).fix(**{p.name: p.default for p in ad.get_model(n).parameters[-1:]})
        for n in ad.available_models()
    ]
    models.append(ad.seat_model(0.055))
    models.append(ad.layered_model(["jca", "wilson"], air_gap=True).fix(air_gap_thickness=0.01))
    for model in models:
        copy = pickle.loads(pickle.dumps(model))
        assert copy.name == model.name and copy.fixed == model.fixed
        assert copy.parameter_names == model.parameter_names
        values = model.defaults
        np.testing.assert_array_equal(
            copy.admittance(FREQS, FLUID, **values), model.admittance(FREQS, FLUID, **values)
        )


def test_a_model_with_a_handwritten_kernel_says_why_it_cannot_travel():
    import pickle

    from cre.admittance.parameters import MASS

    model = ad.AdmittanceModel("mine", (MASS,), lambda f, v, fluid: 0 * f + 1e-3 / v["mass"])
    with pytest.raises(TypeError, match="'mine' cannot be sent to another process"):
        pickle.dumps(model)
