"""The choice of basis by cost: its rules, and the reduced evaluation it times.

The estimates themselves are seconds on this machine and are not asserted
(benches/basis_choice.py measures them against both paths); what is checked
here is what decides with them.
"""

import numpy as np
import pytest
from helpers.diagnosis_cases import setup

from cre import _core
from cre.diagnosis.basis_choice import (
    REDUCED_PYTHON_SHARE,
    TIMED_ORDER_MAX,
    CostEstimate,
    _timed_full,
    _timed_reduced,
    choose,
    estimate,
)
from cre.diagnosis.problem import Problem
from cre.fem.fluid import Fluid
from cre.fem.geometry import box
from cre.fem.model import AcousticModel
from cre.functional import CreFunctional


def _functional(geometry: str = "cabin"):
    s = setup(geometry, n_sensors=8, n_freqs=4)
    args = (s.model, s.sensors, s.loads, {s.material: s.material_patches})
    return CreFunctional(*args, sigma=np.full(8, 0.01)), s


def test_basis_as_large_as_the_model_is_never_chosen():
    """A coarse box: the estimated basis (modes, static corrections, sensors) is
    larger than the model, so the full order is taken without timing anything."""
    model = AcousticModel(box(mesh_size=0.4), order=1, fluid=Fluid.air(20.0))
    sensors = np.random.default_rng(0).uniform(0.1, 0.5, (8, 3))
    fx = CreFunctional(model, sensors, [{"x0": 1.0}], {"floor": ["z0"]}, sigma=np.full(8, 0.01))
    freqs = np.linspace(60.0, 300.0, 4)
    est = estimate(fx, freqs, "diagnose")
    assert est.basis_size >= est.n_dofs
    assert not est.timed
    assert not est.reduced_is_cheaper
    use, decided = choose(fx, freqs, "diagnose")
    assert use is False and decided == est


def test_cheaper_estimate_decides_when_the_basis_is_smaller():
    est = dict(
        n_dofs=10_000,
        n_freqs=14,
        n_modes=100,
        basis_size=500,
        evaluation_full=0.1,
        evaluation_reduced=0.01,
        timed=True,
    )
    assert CostEstimate(full=100.0, reduced=50.0, **est).reduced_is_cheaper
    assert not CostEstimate(full=50.0, reduced=100.0, **est).reduced_is_cheaper
    small = dict(est, basis_size=10_000)
    assert not CostEstimate(full=100.0, reduced=50.0, **small).reduced_is_cheaper


def test_user_choice_is_not_estimated():
    fx, s = _functional("box")
    assert choose(fx, s.freqs, "diagnose", reduced=True) == (True, None)
    assert choose(fx, s.freqs, "diagnose", reduced=False) == (False, None)


@pytest.mark.parametrize("r", [40, 120])
def test_timed_reduced_runs_the_core_path(r, monkeypatch):
    """The timed evaluation is the core's reduced path C on operators of order
    ``r``: it must succeed there (a refused factorization would time nothing)."""
    calls = []
    real = _core.reduced_path_c

    def spy(*args):
        out = real(*args)
        calls.append((len(args[0][0]), out))
        return out

    monkeypatch.setattr(_core, "reduced_path_c", spy)
    t = _timed_reduced(r, n_terms=3, n_sensors=8, n_loads=2)
    assert np.isfinite(t) and t > 0
    assert [n for n, _ in calls] == [r] * 3
    assert all(out is not None and np.all(np.isfinite(out.e2)) for _, out in calls)


def test_timed_reduced_caps_the_order(monkeypatch):
    """Above TIMED_ORDER_MAX the core runs at that order and the time scales as r³."""
    orders = []
    real = _core.reduced_path_c

    def spy(*args):
        orders.append(len(args[0][0]))
        return real(*args)

    monkeypatch.setattr(_core, "reduced_path_c", spy)
    ticks = iter(np.arange(0.0, 100.0, 0.5))  # every call "takes" 0.5 s
    monkeypatch.setattr("cre.diagnosis.basis_choice.time.perf_counter", lambda: next(ticks))
    t = _timed_reduced(2 * TIMED_ORDER_MAX, n_terms=3, n_sensors=4, n_loads=1)
    assert orders == [TIMED_ORDER_MAX] * 3
    assert t == pytest.approx(0.5 * 8 * (1 + REDUCED_PYTHON_SHARE))


def test_timed_full_is_a_pass_over_the_top_frequencies(monkeypatch):
    """The full order is timed as the diagnosis runs it: a pass of the problem
    (its frequencies side by side on a small model), over the band's top
    frequencies, three times, per frequency evaluated."""
    fx, _ = _functional("box")
    freqs = np.linspace(50.0, 300.0, 10)
    seen = []
    real = Problem.evaluate

    def spy(self, state, **kw):
        seen.append(self.freqs.copy())
        return real(self, state, **kw)

    monkeypatch.setattr(Problem, "evaluate", spy)
    t = _timed_full(fx, freqs)
    k = min(len(freqs), 2 * _core.num_threads())
    assert len(seen) == 3
    for f in seen:
        np.testing.assert_array_equal(f, freqs[-k:])
    assert np.isfinite(t) and t > 0
