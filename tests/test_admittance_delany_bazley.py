"""Delany–Bazley: published figures, validity range and where the model stops being passive."""

import numpy as np
import pytest
from scipy.optimize import brentq

import cre.admittance as ad
from cre.fem.fluid import Fluid

# Reference figures (as quoted to the project) for a 5 cm rigid-backed layer, σ = 10 000 N·s/m⁴.
FIGURE_FLUID = Fluid(density=1.213, sound_speed=342.2)
FIGURE_SIGMA, FIGURE_THICKNESS = 1.0e4, 0.05
FIGURE_ALPHA = {250.0: 0.181, 500.0: 0.508, 1000.0: 0.892, 2000.0: 0.987}
FIGURE_Z250 = 0.639 - 3.377j

# With the standard formulas (X = ρf/σ, the 1970 coefficients) this package
# gets α = 0.1732, 0.4974, 0.8859, 0.9859 and Z_s/ρc = 0.6044 − 3.3739j at
# 250 Hz. acoustipy's independent DB gives the same to 1e-15
# (test_admittance_reference_impl.py). The 250 Hz figures are matched instead
# (to 0.4 %) if X = f/σ (density left out) — but then 500 and 1000 Hz are off
# by 5 % and 3 %, so the quoted set is not consistent with any one variant.
_DISAGREES = "quoted figure disagrees with the standard DB formula (see module comment)"


def _figure_impedance(freqs):
    medium = ad.delany_bazley(freqs, FIGURE_SIGMA, FIGURE_FLUID)
    return ad.rigid_backed_impedance(medium, FIGURE_THICKNESS)


@pytest.mark.parametrize(
    "freq",
    [
        pytest.param(250.0, marks=pytest.mark.xfail(strict=True, reason=_DISAGREES)),
        pytest.param(500.0, marks=pytest.mark.xfail(strict=True, reason=_DISAGREES)),
        1000.0,
        2000.0,
    ],
)
def test_published_absorption_to_one_percent(freq):
    alpha = ad.absorption_coefficient(_figure_impedance([freq]), FIGURE_FLUID)[0]
    assert alpha == pytest.approx(FIGURE_ALPHA[freq], rel=0.01)


@pytest.mark.xfail(strict=True, reason=_DISAGREES)
def test_published_real_part_of_impedance_at_250_hz():
    zeta = _figure_impedance([250.0])[0] / FIGURE_FLUID.impedance
    assert zeta.real == pytest.approx(FIGURE_Z250.real, rel=0.01)


def test_published_imaginary_part_of_impedance_at_250_hz():
    zeta = _figure_impedance([250.0])[0] / FIGURE_FLUID.impedance
    assert zeta.imag == pytest.approx(FIGURE_Z250.imag, rel=0.01)


def test_formulas_as_published():
    # The 1970 power laws, written out here independently of the package; the same
    # arithmetic, so the two agree to rounding (a few ulps).
    f = np.array([250.0, 800.0, 2500.0])
    fluid = Fluid()
    x = fluid.density * f / 2.5e4
    zc = fluid.impedance * (1 + 0.0571 * x**-0.754 - 0.087j * x**-0.732)
    k = 2 * np.pi * f / fluid.sound_speed * (1 + 0.0978 * x**-0.700 - 0.189j * x**-0.595)
    medium = ad.delany_bazley(f, 2.5e4, fluid)
    np.testing.assert_allclose(medium.characteristic_impedance, zc, rtol=1e-14)
    np.testing.assert_allclose(medium.propagation_constant, k, rtol=1e-14)
    # e^{+jωt}: a lossy wave decays along +x, so Im Γ < 0, and Re Z_c > 0.
    assert np.all(medium.propagation_constant.imag < 0)
    assert np.all(medium.characteristic_impedance.real > 0)


def _im_bulk_modulus(x, model):
    fluid = Fluid()
    sigma = 1.0e4
    f = x * sigma / fluid.density if model == "delany-bazley" else x * sigma
    medium = ad.equivalent_fluid(model, [f], fluid=fluid, flow_resistivity=sigma)
    return medium.bulk_modulus[0].imag


@pytest.mark.filterwarnings("ignore::cre.admittance.ValidityRangeWarning")
@pytest.mark.parametrize(
    ("model", "bracket"), [("delany-bazley", (1e-3, 0.1)), ("miki", (1e-5, 1e-2))]
)
def test_empirical_models_lose_passivity_at_low_reduced_frequency(model, bracket):
    """Below a reduced frequency X* the bulk modulus has Im K̃ < 0 (it gives energy).

    Measured: X* = ρf/σ ≈ 0.0141 for Delany–Bazley (inside its nominal range
    0.01–1) and X* = f/σ ≈ 8.5e-4 for Miki. A thin rigid-backed layer, whose
    impedance is K̃/(jωd), then has Re Z_s < 0. The passivity test therefore
    covers these models only above X*.
    """
    x_star = brentq(_im_bulk_modulus, *bracket, args=(model,), xtol=1e-12)
    assert _im_bulk_modulus(1.01 * x_star, model) > 0
    assert _im_bulk_modulus(0.99 * x_star, model) < 0
    fluid, sigma = Fluid(), 1.0e4
    x = 0.5 * x_star
    f = x * sigma / fluid.density if model == "delany-bazley" else x * sigma
    medium = ad.equivalent_fluid(model, [f], fluid=fluid, flow_resistivity=sigma)
    assert ad.rigid_backed_impedance(medium, 0.005)[0].real < 0
