"""The smooth loudspeaker gain: a rational function fitted to stage-1 gains."""

import numpy as np
import pytest

from cre.update.gain_model import GainModel, fit_gain_model

FREQS = np.arange(40.0, 301.0, 20.0)


def closed_box(f, f0=80.0, q=0.7, delay=1e-4):
    """Volume velocity per volt of a closed-box loudspeaker (a second-order
    high-pass of the cone velocity), with an analyzer delay."""
    s = 1j * f / f0
    return 1e-4 * s / (1 + s / q + s**2) * np.exp(-2j * np.pi * f * delay)


def test_an_exact_rational_gain_is_recovered_to_rounding():
    true = GainModel((1e-4 + 2e-5j, 3e-5 - 1e-5j), (0.4 + 0.1j,), 110.0, 0.0, 0)
    fit = fit_gain_model(FREQS, true(FREQS))
    np.testing.assert_allclose(fit(FREQS), true(FREQS), rtol=1e-10)
    assert fit.order == (1, 1)


def test_a_constant_gain_gets_the_constant_model():
    g = np.full(len(FREQS), 2e-4 * np.exp(0.4j))
    fit = fit_gain_model(FREQS, g)
    assert fit.order == (0, 0)
    assert fit.numerator[0] == pytest.approx(g[0], rel=1e-12)


def test_a_noisy_loudspeaker_is_fitted_down_to_its_noise():
    rng = np.random.default_rng(0)
    g = closed_box(FREQS)
    sigma = 0.003 * np.abs(g)
    noisy = g + sigma * (rng.standard_normal(len(g)) + 1j * rng.standard_normal(len(g)))
    fit = fit_gain_model(FREQS, noisy, sigma)
    dof = 2 * len(FREQS) - fit.n_params
    # χ² of the right model is χ²(dof): within its 99.9 % range.
    assert 0.2 * dof < fit.chi2 < 2.5 * dof
    # The smooth gain is closer to the truth than the noisy gains are.
    assert np.sqrt(np.mean(np.abs(fit(FREQS) - g) ** 2)) < np.sqrt(np.mean(sigma**2))


def test_it_round_trips_through_json():
    fit = fit_gain_model(FREQS, closed_box(FREQS))
    again = GainModel.from_dict(fit.to_dict())
    np.testing.assert_array_equal(again(FREQS), fit(FREQS))


def test_bad_input_is_refused_in_words():
    with pytest.raises(ValueError, match="finite"):
        fit_gain_model(FREQS, np.full(len(FREQS), np.nan))
    with pytest.raises(ValueError, match="frequencies for"):
        fit_gain_model(FREQS[:3], np.ones(4))
