"""Passivity as a constraint: stage 2 fits only where a model is passive over the band,
the nominal models are checked when the study is read, and fits on a bound say so."""

import warnings

import numpy as np
import pytest
from helpers.cmd_cases import small_study
from scipy.optimize import brentq

from cre.admittance import get_model
from cre.admittance.passivity import flow_resistivity_limit, passive_bounds
from cre.fem.fluid import Fluid
from cre.study import StudyError, load_study
from cre.update import NotPassive, Stage1Point, Stage1Result, fit_stage2

FLUID = Fluid()
pytestmark = pytest.mark.filterwarnings("ignore::cre.admittance.ValidityRangeWarning")


def _im_bulk(log_sigma, name, f):
    from cre.admittance import equivalent_fluid

    medium = equivalent_fluid(name, [f], fluid=FLUID, flow_resistivity=np.exp(log_sigma))
    return medium.bulk_modulus[0].imag


@pytest.mark.parametrize("name", ["delany-bazley", "miki"])
@pytest.mark.parametrize("f", [40.0, 125.0])
def test_flow_resistivity_limit_is_where_the_bulk_modulus_turns_active(name, f):
    # Independent: the root of Im K̃ in σ by Brent's method on the public formula.
    expected = np.exp(brentq(_im_bulk, np.log(10.0), np.log(1e8), args=(name, f), xtol=1e-14))
    assert flow_resistivity_limit(name, f, FLUID) == pytest.approx(expected, rel=1e-9)
    # Delany–Bazley depends on ρf/σ: its limit is proportional to the frequency.
    assert flow_resistivity_limit(name, 2 * f, FLUID) == pytest.approx(
        2 * flow_resistivity_limit(name, f, FLUID), rel=1e-9
    )


def test_only_the_empirical_layers_get_passive_bounds():
    freqs = [50.0, 350.0]
    two = get_model("two-layer-delany-bazley").fix(top_thickness=0.01, bottom_thickness=0.04)
    bounds = passive_bounds(two, freqs, FLUID)
    assert sorted(bounds) == ["bottom_flow_resistivity", "top_flow_resistivity"]
    assert bounds["top_flow_resistivity"].frequency == 50.0
    wilson = get_model("two-layer-wilson").fix(top_thickness=0.01, bottom_thickness=0.04)
    assert passive_bounds(wilson, freqs, FLUID) == {}


def _stage1(model, freqs, values, rel_sigma=0.02):
    a = model.admittance(freqs, FLUID, **values)
    points = [
        Stage1Point(
            float(f),
            {"floor": complex(x)},
            {"floor": complex(rel_sigma * abs(x), rel_sigma * abs(x))},
            1.0,
            2.0,
            1.0,
            5,
            6,
            0.0,
            True,
            "ok",
        )
        for f, x in zip(freqs, a, strict=True)
    ]
    return Stage1Result(points, ["floor"])


def test_a_fit_that_would_be_active_stops_on_the_passive_bound_and_says_so():
    # Stage-1 values that Delany–Bazley matches only with a flow resistivity at which it
    # is active at the band's low end (its own values at twice the passive limit).
    freqs = np.arange(50.0, 351.0, 25.0)
    limit = flow_resistivity_limit("delany-bazley", 50.0, FLUID)
    truth = get_model("delany-bazley").fix(thickness=0.03)
    s1 = _stage1(truth, freqs, {"flow_resistivity": 2 * limit})
    db = get_model("delany-bazley").fix(thickness=0.03)
    fit = fit_stage2(s1, {"floor": db}, fluid=FLUID, label="delany-bazley")
    assert fit.values["floor.flow_resistivity"] <= limit
    a = fit.admittance(freqs, "floor")
    assert np.all(a.real >= 0)  # passive at every frequency of the band
    (hit,) = fit.at_bounds
    assert hit.side == "upper" and hit.parameter == "floor.flow_resistivity"
    assert "stops being passive" in hit.describe() and "50 Hz" in hit.describe()
    assert fit.to_dict()["at_bounds"][0]["passivity"]


def test_a_model_active_over_the_whole_band_is_refused():
    freqs = np.array([2.0, 4.0, 8.0])  # σ would have to be below 1000 N·s/m⁴ here
    s1 = _stage1(get_model("wilson").fix(thickness=0.03), freqs, {})
    with pytest.raises(NotPassive, match="not passive over 2-8 Hz"):
        fit_stage2(s1, {"floor": get_model("delany-bazley").fix(thickness=0.03)}, fluid=FLUID)


def test_a_fit_on_a_physical_bound_is_noted():
    freqs = np.arange(50.0, 351.0, 50.0)
    truth = get_model("wilson").fix(thickness=0.03)
    # Porosity 1 is its upper bound: the fit ends there.
    s1 = _stage1(truth, freqs, {"flow_resistivity": 20000.0, "porosity": 1.0}, rel_sigma=1e-3)
    fit = fit_stage2(s1, {"floor": truth}, fluid=FLUID, start={"floor.porosity": 0.9})
    hits = {h.parameter: h for h in fit.at_bounds}
    assert hits["floor.porosity"].side == "upper" and hits["floor.porosity"].limit == 1.0
    assert "do not identify it, or the bound is too tight" in hits["floor.porosity"].describe()
    assert "floor.flow_resistivity" not in hits


def test_an_active_nominal_model_is_refused_when_the_study_is_read(tmp_path):
    study = small_study(tmp_path, [40, 100, 200])
    text = study.read_text().replace(
        'models = ["miki"]', 'models = ["delany-bazley"]\nparameters = { flow_resistivity = 3e4 }'
    )
    study.write_text(text)
    line = text.splitlines().index('models = ["delany-bazley"]') + 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(StudyError) as err:
            load_study(study)
    message = str(err.value)
    assert f"line {line}: [material 2] models" in message
    assert "'delany-bazley' of material 'carpet' is not passive at 40" in message
    assert "flow resistivity ≤" in message and "flow_resistivity = 3e+04" in message
    assert "such as 'miki'" in message
