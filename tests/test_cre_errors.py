"""Bad input to the CRE gets a clear error and changes nothing."""

import numpy as np
import pytest
from helpers.cre_cases import make_case

from cre.fem.model import SingularSystemError
from cre.functional import CreFunctional


@pytest.fixture(scope="module")
def case():
    return make_case(dim=2, order=1, n_materials=1)


def test_nan_measurement_names_the_sensor(case):
    bad = case.measured.copy()
    bad[0, 2] = np.nan
    with pytest.raises(ValueError, match=r"sensor 's2' \(load case 0\) at 180 Hz is not finite"):
        case.functional.evaluate(case.frequency, bad, case.start)
    assert np.isfinite(case.measured).all()


def test_sensor_count_mismatch(case):
    with pytest.raises(ValueError, match=r"expected \(1 load cases, 6 sensors\)"):
        case.functional.evaluate(case.frequency, case.measured[:, :4], case.start)


def test_weights_must_be_positive(case):
    f = case.functional
    with pytest.raises(ValueError, match="sigma of sensor 1 must be finite and > 0"):
        CreFunctional(f.model, f.sensors, {"x0": 1.0}, f.materials, sigma=[1, 0, 1, 1, 1, 1])


@pytest.mark.parametrize("r", [-0.1, 1.0, 2.0, np.nan])
def test_r_outside_unit_interval(case, r):
    f = case.functional
    with pytest.raises(
        ValueError, match=r"r \(confidence in the measurements\) must be in \[0, 1\)"
    ):
        CreFunctional(f.model, f.sensors, {"x0": 1.0}, f.materials, r=r)


@pytest.mark.parametrize("freq", [0.0, -5.0, np.inf])
def test_frequency_must_be_positive(case, freq):
    with pytest.raises(ValueError, match="frequency must be finite and > 0 Hz"):
        case.functional.evaluate(freq, case.measured, case.start)


def test_unknown_material_and_patch(case):
    f = case.functional
    with pytest.raises(ValueError, match="unknown material 'seat'; the materials are m0"):
        f.evaluate(case.frequency, case.measured, {"seat": 1e-3})
    with pytest.raises(ValueError, match="has no patch 'x2'.*Did you mean 'x1'"):
        CreFunctional(f.model, f.sensors, {"x0": 1.0}, {"m": ["x2"]})
    with pytest.raises(ValueError, match="material 'm' has no patches"):
        CreFunctional(f.model, f.sensors, {"x0": 1.0}, {"m": []})


def test_singular_system_reports_the_frequency(case):
    """Rigid walls, no less reliable wall and (numerically) zero frequency."""
    f = case.functional
    g = CreFunctional(f.model, f.sensors, {"x0": 1.0}, {"m": ["x1"]}, less_reliable=[])
    with pytest.raises(SingularSystemError, match="singular at 1e-12 Hz") as info:
        g.evaluate(1e-12, case.measured, {"m": 0.0}, sound_speed=1e30)
    assert info.value.frequency == 1e-12


def test_enlarged_path_needs_nonzero_admittance(case):
    with pytest.raises(ValueError, match="path A.*nonzero admittance"):
        case.functional.evaluate(case.frequency, case.measured, {"m0": 0.0}, path="A")
