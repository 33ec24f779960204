"""Loads of unknown gain (FRFs per volt of a loudspeaker): the gain that minimizes ``e²``.

``e²`` is a quadratic form in each load's complex gain (``S`` does not depend
on the load), so the best gain is exact; these tests check it against a
numerical minimization, its noise floor against the mean ``e²`` of noisy
data, the reduced path against the full order, and stage 1's fitted gains
and uncertainties against the spread over noise draws.
"""

import numpy as np
import pytest

from cre.fem.fluid import Fluid
from cre.fem.forward import frequency_response
from cre.fem.geometry import box
from cre.fem.model import AcousticModel
from cre.fem.sources import PointSource
from cre.functional import CreFunctional
from cre.update import OperatingPoint, certified_functional, stage1
from cre.update.certificate import E2_TOLERANCE, PRESSURE_TOLERANCE

LENGTHS = (1.0, 0.8, 0.6)
FLUID = Fluid(density=1.2, sound_speed=340.0)
CASES = [PointSource((0.63, 0.41, 0.12)), PointSource((0.2, 0.6, 0.45))]
A_TRUE = 2e-3 * (1 + 0.3j)


def _sensors(n=10, seed=1):
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [rng.uniform(0.1, 0.9, n), rng.uniform(0.1, 0.7, n), rng.uniform(0.1, 0.5, n)]
    )


def speaker(f):
    """A loudspeaker's volume velocity per volt, m³/(s·V): a level and a phase that vary."""
    return 1e-4 * np.exp(1j * (0.3 + f / 400)) * (1 + f / 200)


@pytest.fixture(scope="module")
def model():
    return AcousticModel(box(*LENGTHS, mesh_size=0.2), order=1, fluid=FLUID)


def _data(model, freqs, sensors, gains):
    h = frequency_response(model, freqs, sensors, CASES, {"z1": A_TRUE}).values
    return h * np.asarray(gains)[..., None]


def test_the_fitted_gain_is_the_minimum_of_e2(model):
    sensors = _sensors()
    f = 150.0
    meas = _data(model, [f], sensors, [[speaker(f), 3.0 - 1j]])[0]
    meas = meas * (1 + 0.05 * np.random.default_rng(0).standard_normal(meas.shape))
    fx = CreFunctional(model, sensors, CASES, {"c": ["z1"]}, sigma=1e-3, free_gain=[True, True])
    a = {"c": 1e-3 * (1 + 1j)}
    res = fx.evaluate(f, meas, a)
    for k in range(2):
        # e² is a quadratic in (Re g, Im g) of load k: six values fix it, and
        # its minimum is the fitted gain. Each e² carries the solver's error
        # (its residual check accepts 1e-9), which the coefficients amplify by
        # e²/(a h²) < 10 for offsets h as large as the gain: hence 1e-7.
        g0 = res.gain * 1.1
        h = abs(g0[k])
        offsets = [(0, 0), (1, 0), (0, 1), (-1, 0), (0, -1), (1, 1)]
        rows, values = [], []
        for dx, dy in offsets:
            g = g0.copy()
            g[k] += h * (dx + 1j * dy)
            values.append(fx.evaluate(f, meas, a, load_gain=g, fit_gain=False).e2[k])
            rows.append([1, dx, dy, dx * dx, dx * dy, dy * dy])
        c = np.linalg.solve(np.array(rows, dtype=float), values)
        hess = np.array([[2 * c[3], c[4]], [c[4], 2 * c[5]]])
        dx, dy = np.linalg.solve(hess, -c[1:3])
        assert values[0] / c[3] < 10  # c[3] is a h² (offsets in units of h)
        assert g0[k] + h * (dx + 1j * dy) == pytest.approx(res.gain[k], rel=1e-7)
        # Isotropic: the curvature is the same in the real and imaginary directions.
        assert c[3] == pytest.approx(c[5], rel=1e-7) and abs(c[4]) < 1e-7 * c[3]


def test_the_gradient_is_that_of_the_minimum_over_the_gains(model):
    sensors = _sensors()
    f = 150.0
    meas = _data(model, [f], sensors, [[speaker(f), 2.0]])[0]
    fx = CreFunctional(model, sensors, CASES, {"c": ["z1"]}, sigma=1e-3, free_gain=[True, False])
    a = 1e-3 * (1 + 1j)
    res = fx.evaluate(f, meas, {"c": a})
    for k, d in enumerate((1.0, 1j)):
        h = 1e-6 * abs(a)
        up = fx.evaluate(f, meas, {"c": a + h * d}).total
        down = fx.evaluate(f, meas, {"c": a - h * d}).total
        assert (up - down) / (2 * h) == pytest.approx(res.grad_material["c"][k], rel=1e-6)


def test_the_noise_floor_of_a_fitted_gain_is_the_mean_e2_of_noise(model):
    # Data = the model itself with a gain, plus complex noise of covariance W⁻¹:
    # the mean e² must be the floor, one complex unknown fewer per fitted gain.
    sensors = _sensors(8)
    f = 120.0
    sigma = 2e-2
    clean = _data(model, [f], sensors, [[speaker(f), 1.0]])[0]
    fx = CreFunctional(model, sensors, CASES, {"c": ["z1"]}, sigma=sigma, free_gain=[True, False])
    fixed = CreFunctional(model, sensors, CASES, {"c": ["z1"]}, sigma=sigma)
    rng = np.random.default_rng(3)
    n = 400
    e2, e2_fixed = np.empty(n), np.empty(n)
    for i in range(n):
        noise = sigma * (rng.standard_normal(clean.shape) + 1j * rng.standard_normal(clean.shape))
        res = fx.evaluate(f, clean + noise / np.sqrt(2), {"c": A_TRUE})
        e2[i] = res.total
        e2_fixed[i] = fixed.evaluate(
            f, clean + noise / np.sqrt(2), {"c": A_TRUE}, load_gain=[speaker(f), 1.0]
        ).total
    floor = res.noise_floor * fx.n_loads
    floor_fixed = fixed.evaluate(f, clean, {"c": A_TRUE}, load_gain=[speaker(f), 1]).noise_floor
    assert floor < floor_fixed * fx.n_loads
    # Mean of n draws: within 4 standard errors.
    assert abs(e2.mean() - floor) < 4 * e2.std() / np.sqrt(n)
    assert abs(e2_fixed.mean() - floor_fixed * 2) < 4 * e2_fixed.std() / np.sqrt(n)


def test_reduced_and_full_order_fit_the_same_gain(model):
    sensors = _sensors()
    freqs = np.array([100.0, 150.0, 200.0])
    meas = _data(model, freqs, sensors, [[speaker(f), 1.0] for f in freqs])
    kw = dict(sigma=1e-3, free_gain=[True, False])
    full = CreFunctional(model, sensors, CASES, {"c": ["z1"]}, **kw)
    a = {"c": 1.5e-3 * (1 + 0.2j)}
    red, done = certified_functional(model, sensors, CASES, {"c": ["z1"]}, freqs, meas, a, **kw)
    assert done.converged
    for i, f in enumerate(freqs):
        rf, rr = full.evaluate(f, meas[i], a), red.evaluate(f, meas[i], a)
        # Certified: e² within E2_TOLERANCE and the sensor pressures within
        # PRESSURE_TOLERANCE; a gain is a ratio of sensor-pressure forms.
        assert rr.total == pytest.approx(rf.total, rel=E2_TOLERANCE)
        np.testing.assert_allclose(rr.gain, rf.gain, rtol=2 * PRESSURE_TOLERANCE)


def test_stage1_fits_gains_and_admittances_with_calibrated_uncertainties(model):
    # Every load of unknown gain: the data are expressed per unit source, and
    # the stage-1 standard deviations must match the spread over noise draws.
    sensors = _sensors()
    freqs = np.array([180.0])
    clean = _data(model, freqs, sensors, [[speaker(f), 0.5 * speaker(f)] for f in freqs])
    sigma = 0.01 * np.sqrt(np.mean(np.abs(clean[:, 0]) ** 2, axis=0))
    fx = CreFunctional(model, sensors, CASES, {"c": ["z1"]}, sigma=sigma, free_gain=[True, True])
    rng = np.random.default_rng(7)
    n = 40
    err_a, err_g, sig_a, sig_g = [], [], [], []
    for _ in range(n):
        noise = rng.standard_normal(clean.shape) + 1j * rng.standard_normal(clean.shape)
        s1 = stage1(fx, OperatingPoint(freqs, clean + sigma * noise / np.sqrt(2), {"c": 1e-3}))
        p = s1.points[0]
        err_a.append(p.admittance["c"] - A_TRUE)
        sig_a.append(p.uncertainty["c"])
        err_g.append(np.log(p.gain[0] / speaker(freqs[0])))
        sig_g.append(p.gain_uncertainty[0])
    err_a, sig_a, err_g, sig_g = map(np.array, (err_a, sig_a, err_g, sig_g))
    # The sample rms of n draws is within ±35 % of the true deviation with
    # probability > 99.9 % (χ² with 2n degrees of freedom for both parts).
    for err, sig in (
        (err_a.real, sig_a.real),
        (err_a.imag, sig_a.imag),
        (err_g.real, sig_g.real),
        (err_g.imag, sig_g.imag),
    ):
        ratio = np.sqrt(np.mean(err**2)) / np.mean(sig)
        assert 0.65 < ratio < 1.35, ratio
