"""Passivity of every registered model: Re Z_s ≥ 0 and 0 ≤ α ≤ 1 over 10 Hz–10 kHz.

Each model is evaluated on a grid of its parameters within its bounds (a full
three-level grid for up to four free parameters, otherwise 200 seeded random
points, log-uniform for log-scaled parameters). Delany–Bazley and Miki are
empirical fits that become active (Im K̃ < 0) at low reduced frequency (see
test_admittance_delany_bazley.py); for them only frequencies above that limit
are used.
"""

import itertools
import warnings

import numpy as np
import pytest
from scipy.optimize import brentq

import cre.admittance as ad
from cre.fem.fluid import Fluid

FLUID = Fluid()
FREQS = np.geomspace(10.0, 10000.0, 80)
# Rounding in tan and the divisions: |Re A| can be ~1e-16 |A| when the wall is
# nearly lossless (a panel with r = 0, an air gap), so allow that much.
ROUNDING = 1e-12

pytestmark = pytest.mark.filterwarnings("ignore::cre.admittance.ValidityRangeWarning")


def _levels(p, count):
    lo = p.lower * (1 + 1e-9) + 1e-12 if p.lower_open else p.lower
    if p.log_scale:
        return tuple(np.geomspace(lo, p.upper, count))
    return tuple(np.linspace(lo, p.upper, count))


def _samples(model, rng):
    params = model.parameters
    if len(params) <= 4:
        count = 6 if len(params) <= 2 else 4
        for combo in itertools.product(*(_levels(p, count) for p in params)):
            yield dict(zip(model.parameter_names, map(float, combo), strict=True))
        return
    for _ in range(200):
        values = {}
        for p in params:
            lo, hi = _levels(p, 2)
            if p.log_scale:
                values[p.name] = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
            else:
                values[p.name] = float(rng.uniform(lo, hi))
        yield values


def _im_bulk(x, name):
    sigma = 1.0e4
    f = x * sigma / FLUID.density if name == "delany-bazley" else x * sigma
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ad.ValidityRangeWarning)
        medium = ad.equivalent_fluid(name, [f], fluid=FLUID, flow_resistivity=sigma)
    return medium.bulk_modulus[0].imag


# Lowest f/σ (Hz·m⁴/(N·s)) at which each empirical model is passive, computed once.
_PASSIVE_FROM = {
    "delany-bazley": brentq(_im_bulk, 1e-3, 0.1, args=("delany-bazley",)) / FLUID.density,
    "miki": brentq(_im_bulk, 1e-5, 1e-2, args=("miki",)),
}


def _frequencies(name, values):
    family = next((k for k in _PASSIVE_FROM if name.removeprefix("two-layer-").startswith(k)), None)
    if family is None:
        return FREQS
    sigmas = [v for k, v in values.items() if k.endswith("flow_resistivity")]
    f_min = 1.001 * _PASSIVE_FROM[family] * max(sigmas)
    return FREQS[FREQS >= f_min]


@pytest.mark.parametrize("name", ad.available_models())
def test_every_model_is_passive_over_its_parameter_grid(name):
    model = ad.get_model(name)
    rng = np.random.default_rng(12345)
    checked = total = 0
    for values in _samples(model, rng):
        total += 1
        freqs = _frequencies(name, values)
        if freqs.size == 0:
            continue
        a = model.admittance(freqs, FLUID, **values)
        assert np.all(np.isfinite(a)), values
        assert np.all(a.real >= -ROUNDING * np.abs(a)), (values, freqs[a.real < 0])
        z = 1 / a
        assert np.all(z.real >= -ROUNDING * np.abs(z)), values
        alpha = ad.absorption_from_admittance(a, FLUID)
        r = (1 - FLUID.impedance * a) / (1 + FLUID.impedance * a)
        np.testing.assert_allclose(alpha, 1 - np.abs(r) ** 2, atol=1e-12)
        assert np.all(alpha >= -ROUNDING) and np.all(alpha <= 1 + ROUNDING), values
        checked += 1
    # The frequency restriction of DB and Miki must leave most of the grid.
    assert checked >= total / 2 and checked >= 16


def test_passivity_check_can_fail():
    # The same check on the e^{-iωt} formulas (the paper's (8)–(9) as printed,
    # i.e. the complex conjugates) combined with (7) must flag activity.
    medium = ad.wilson(FREQS, 0.95, 1.2, 2e4, 1.0, FLUID)
    zc, gamma = np.conj(medium.characteristic_impedance), np.conj(medium.propagation_constant)
    z = -1j * zc / np.tan(gamma * 0.05)
    assert np.any(z.real < 0)
    assert np.any(ad.absorption_coefficient(z, FLUID) < 0)
