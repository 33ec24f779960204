"""The exact Jacobian of every model against central finite differences.

The reference is the five-point central difference, whose error is O(h⁴)
(truncation) plus about 1.5 ε|A|/h (rounding). Near sharp resonances (a stiff
panel on a cavity) a fixed step is not enough, so for each parameter the
step is chosen from 1e-2 … 1e-6 (relative) where two steps a factor 2 apart
agree best; that difference estimates the reference's own error, and the
test requires it to be below 1e-7 of the derivative before it asserts the
1e-6 agreement. A failure therefore means a wrong derivative, not a noisy
reference.
"""

import numpy as np
import pytest

import cre.admittance as ad
from cre.fem.fluid import Fluid

FLUID = Fluid()
FREQS = np.geomspace(30.0, 6000.0, 25)
STEPS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
RTOL = 1e-6

pytestmark = pytest.mark.filterwarnings("ignore::cre.admittance.ValidityRangeWarning")


def _interior_point(model, rng):
    """A random point well inside the bounds (10–90 % of each range).

    Thicknesses are drawn from 5–100 mm: beyond that the wave dies out in the
    top layer and what lies below has an exponentially small, untestable effect.
    """
    values = {}
    for p in model.parameters:
        lo, hi = p.lower, p.upper
        if p.unit == "m" and not p.log_scale:
            lo, hi = 0.005, 0.1
        u = rng.uniform(0.1, 0.9)
        if p.log_scale:
            values[p.name] = float(np.exp(np.log(lo) + u * np.log(hi / lo)))
        else:
            values[p.name] = lo + u * (hi - lo)
    return values


def _five_point(model, values, name, h):
    def shifted(k):
        return model.admittance(FREQS, FLUID, **{**values, name: values[name] + k * h})

    return (shifted(-2) - 8 * shifted(-1) + 8 * shifted(1) - shifted(2)) / (12 * h)


def _reference_derivative(model, values, name):
    """Best five-point difference and an estimate of its error."""
    best = None
    for rel in STEPS:
        h = rel * abs(values[name])
        coarse, fine = _five_point(model, values, name, h), _five_point(model, values, name, h / 2)
        error = np.max(np.abs(coarse - fine))
        if best is None or error < best[1]:
            best = (fine, error)
    return best


def _check(model, values, require_all=True):
    a, jac = model.admittance_and_gradient(FREQS, FLUID, **values)
    np.testing.assert_allclose(a, model.admittance(FREQS, FLUID, **values), rtol=1e-14)
    assert jac.shape == (FREQS.size, len(model.parameter_names))
    tested = 0
    for i, name in enumerate(model.parameter_names):
        scale = np.max(np.abs(jac[:, i]))
        assert scale > 0, f"{name}: zero derivative"
        fd, fd_error = _reference_derivative(model, values, name)
        if fd_error > 0.1 * RTOL * scale:
            # The parameter barely matters here (e.g. a layer the wave hardly reaches).
            assert not require_all, f"{model.name}: {name} cannot be resolved by differences"
            continue
        error = np.max(np.abs(jac[:, i] - fd)) / scale
        assert error < RTOL, f"{model.name}: ∂A/∂{name} off by {error:.2e}"
        tested += 1
    return tested, len(model.parameter_names)


@pytest.mark.parametrize("name", ad.available_models())
def test_gradient_at_defaults(name):
    model = ad.get_model(name)
    _check(model, model.defaults)


@pytest.mark.parametrize("name", ad.available_models())
def test_gradient_at_random_interior_points(name):
    model = ad.get_model(name)
    rng = np.random.default_rng(7)
    tested = total = 0
    for _ in range(3):
        t, n = _check(model, _interior_point(model, rng), require_all=False)
        tested, total = tested + t, total + n
    assert tested >= 0.8 * total  # only a few parameters may be too weak to resolve


def test_gradient_of_a_seat_patch_with_fixed_thicknesses():
    model = ad.seat_model(ad.BACKREST_THICKNESS, fluid_model="wilson")
    assert "top_thickness" not in model.parameter_names
    _check(model, model.defaults)


def test_gradient_check_detects_a_wrong_derivative():
    # A Jacobian off by 1e-5 must fail the same comparison: the test can fail.
    model = ad.get_model("wilson")
    _, jac = model.admittance_and_gradient(FREQS, FLUID, **model.defaults)
    for i, name in enumerate(model.parameter_names):
        fd, _ = _reference_derivative(model, model.defaults, name)
        wrong = jac[:, i] * (1 + 1e-5)
        assert np.max(np.abs(wrong - fd)) / np.max(np.abs(jac[:, i])) > RTOL


def test_gradient_keeps_the_shape_of_the_frequencies():
    model = ad.get_model("miki")
    f = FREQS[:24].reshape(4, 6)
    a, jac = model.admittance_and_gradient(f, FLUID)
    assert a.shape == (4, 6) and jac.shape == (4, 6, 2)
    np.testing.assert_allclose(
        jac.reshape(24, 2), model.admittance_gradient(f.ravel(), FLUID), rtol=1e-15
    )
