"""Hidden effects in data measured with point sources, against an independent truth.

The measurements come from :mod:`skfem_truth` (scikit-fem's own structured mesh,
P2, SciPy's SuperLU): not from cre, not on the user's mesh. The user's model
is cre's P2 on a gmsh mesh of the same box, whose own discretization error at
sensors more than two elements from a source is below 0.5 % (measured
against the exact series of ``exact_box``), well below the 2 % noise. The box
has a carpet on its floor, known to the user; the truth hides an absorber on
one wall. The diagnosis runs on a reduced basis checked against the full order.

- p/Q: two calibrated volume-velocity sources, two references;
- p/V: two loudspeakers of unknown, frequency-dependent gain (the user gives
  FRFs per volt), fitted at every evaluation.
"""

import warnings

import numpy as np
import pytest
from helpers.skfem_truth import BoxTruth

from cre.admittance import ValidityRangeWarning, get_model
from cre.diagnosis.problem import Problem
from cre.diagnosis.suggest import suggest
from cre.fem.fluid import Fluid
from cre.fem.geometry import box
from cre.fem.model import AcousticModel
from cre.fem.sources import PointSource
from cre.functional import CreFunctional
from cre.update import OperatingPoint, certified_functional, stage1

LENGTHS = (1.0, 0.8, 0.6)
FLUID = Fluid.air(20.0)
FREQS = np.linspace(60.0, 240.0, 8)
SOURCES = [(0.63, 0.41, 0.12), (0.15, 0.62, 0.45)]
NOISE = 0.02
CARPET = get_model("miki").fix(thickness=0.03)
CARPET_VALUES = {"flow_resistivity": 15000.0}
HIDDEN = get_model("miki")
HIDDEN_VALUES = {"flow_resistivity": 9000.0, "thickness": 0.04}


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityRangeWarning)
        yield


@pytest.fixture(scope="module")
def truth():
    return BoxTruth(LENGTHS, (10, 8, 6))


@pytest.fixture(scope="module")
def model():
    return AcousticModel(box(*LENGTHS, mesh_size=0.1), order=2, fluid=FLUID)


def _sensors(seed=0, n=12):
    rng = np.random.default_rng(seed)
    pts = []
    while len(pts) < n:
        p = rng.uniform([0.08, 0.08, 0.08], [0.92, 0.72, 0.52])
        # More than two elements (0.18 m across) from the sources.
        if min(np.linalg.norm(p - np.array(s)) for s in SOURCES) > 0.37:
            pts.append(p)
    return np.array(pts)


def speaker(f, k):
    """Volume velocity per volt of loudspeaker ``k`` (m³/(s·V)): a closed box of
    resonance 70 or 95 Hz, with the analyzer's delay."""
    f0, level = (70.0, 1e-4) if k == 0 else (95.0, 6e-5)
    s = 1j * f / f0
    return level * s / (1 + s / 0.8 + s**2) * np.exp(-2j * np.pi * f * 2e-4)


def _measure(truth, sensors, hidden, gains=None, seed=0, noise=NOISE):
    carpet = {"z0": lambda f: CARPET.admittance(f, FLUID, **CARPET_VALUES)}
    if hidden is not None:
        carpet[hidden] = lambda f: HIDDEN.admittance(f, FLUID, **HIDDEN_VALUES)
    h = truth.pressures(
        FREQS, sensors, [(s, 1.0) for s in SOURCES], carpet, FLUID.density, FLUID.sound_speed
    )
    if gains is not None:
        h = h * np.array([[gains(f, k) for k in range(len(SOURCES))] for f in FREQS])[..., None]
    sigma = noise * np.sqrt(np.mean(np.abs(h) ** 2, axis=(0, 1)))
    rng = np.random.default_rng(100 + seed)
    n = (rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)) / np.sqrt(2)
    return h + sigma * n, sigma


def _problem(model, sensors, measured, sigma, free, reduced=True):
    """The diagnosis problem, on a reduced basis certified at the nominal state
    (every wall a candidate) unless ``reduced`` is False."""
    args = (model, sensors, [PointSource(s) for s in SOURCES], {"carpet": ["z0"]})
    kw = dict(sigma=sigma, free_gain=[free] * len(SOURCES))
    nominal = {"z0": lambda f: CARPET.admittance(f, FLUID, **CARPET_VALUES)}
    if reduced:
        fx, done = certified_functional(*args, FREQS, measured, fixed=nominal, **kw)
        assert done.converged
    else:
        fx = CreFunctional(*args, **kw)
    pb = Problem(fx, FREQS, measured)
    state = pb.nominal_state(nominal)
    pb.set_data_levels(state)
    return pb, state


def test_the_user_model_agrees_with_the_truth_below_the_noise(truth, model):
    # Without the hidden absorber, the two discretizations differ by far less
    # than the noise: the diagnosis tests below test the diagnosis.
    sensors = _sensors()
    clean, _ = _measure(truth, sensors, None, noise=0.0)
    pb, state = _problem(model, sensors, clean, np.abs(clean).mean(), free=False, reduced=False)
    from cre.diagnosis.compare import model_frf

    h = model_frf(pb, state)
    rel = np.sqrt(np.mean(np.abs(h - clean) ** 2)) / np.sqrt(np.mean(np.abs(clean) ** 2))
    assert rel < 0.25 * NOISE, rel


@pytest.mark.parametrize("free", [False, True], ids=["p_per_Q", "p_per_V"])
def test_no_effect_is_found_in_clean_data(truth, model, free):
    sensors = _sensors(1)
    measured, sigma = _measure(truth, sensors, None, speaker if free else None, seed=1)
    pb, state = _problem(model, sensors, measured, sigma, free)
    res = suggest(pb, state)
    assert res.normalized < 2.0, res.text
    assert res.best is None, res.text


@pytest.mark.parametrize("free", [False, True], ids=["p_per_Q", "p_per_V"])
def test_a_hidden_absorber_is_found_with_point_sources(truth, model, free):
    sensors = _sensors(2)
    measured, sigma = _measure(truth, sensors, "x1", speaker if free else None, seed=2)
    pb, state = _problem(model, sensors, measured, sigma, free)
    res = suggest(pb, state)
    print(res.text)
    assert res.normalized > 5.0, res.text  # the hidden absorber matters
    assert res.best is not None, res.text
    assert (res.best.effect.kind, res.best.effect.target) == ("absorber", "x1"), res.text
    assert res.best.normalized < 2.0, res.text
    assert "checked against the full-order CRE" in res.text
    if not free:
        return
    # Added to the model, the absorber leaves stage 1 fitting the carpet and
    # each loudspeaker's gain; the gains must be the truth within their noise.
    fixed = {"x1": res.best.fit.state.admittance[:, pb.patch_names.index("x1")]}
    fx = pb.functional
    points = []
    for i, f in enumerate(FREQS):
        start = {"carpet": complex(CARPET.admittance(np.array([f]), FLUID, **CARPET_VALUES)[0])}
        points += stage1(
            fx, OperatingPoint([f], measured[i : i + 1], start, fixed={"x1": fixed["x1"][i]})
        ).points
    z = []
    for p, f in zip(points, FREQS, strict=True):
        for k in range(len(SOURCES)):
            err = np.log(p.gain[k] / speaker(f, k))
            sig = p.gain_uncertainty[k]
            z += [err.real / sig.real, err.imag / sig.imag]
    z = np.array(z)
    # Σ z² is χ² with 32 degrees of freedom: below its 99.9 % quantile (62.5).
    assert np.sum(z**2) < 62.5, z
    # And every gain within its 99.9 % interval (|z| < 3.29) but for at most one.
    assert np.sum(np.abs(z) > 3.29) <= 1, z
