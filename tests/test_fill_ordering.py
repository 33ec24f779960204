"""The nested-dissection fill ordering of the factorizations, against AMD's."""

import numpy as np
import pytest

import cre.fem.fill_ordering as fo
from cre.fem.geometry import cabin_3d
from cre.fem.model import AcousticModel
from cre.reduced.shift import ShiftedSolver

ADMITTANCE = {"seat_cushion": 2e-3 + 1e-3j, "seat_backrest": 1e-3 - 5e-4j}


@pytest.fixture(scope="module")
def mesh():
    return cabin_3d(mesh_size=0.3)  # 1,823 P2 dofs


@pytest.fixture(scope="module")
def models(mesh):
    return {c: AcousticModel(mesh, order=2, fill_ordering=c) for c in ("amd", "nested-dissection")}


def test_nested_dissection_is_a_permutation_with_less_fill(models):
    nd, amd = models["nested-dissection"], models["amd"]
    order = fo.nested_dissection(nd._indptr, nd._indices)
    assert np.array_equal(np.sort(order), np.arange(nd.n_dofs))
    assert nd._core.has_fill_ordering and not amd._core.has_fill_ordering
    # Measured: 125,398 factor entries against AMD's 167,808 here, and about
    # half of AMD's at 59k dofs (benches/ordering_perf.py).
    assert nd._core.ldlt_factor_entries() < amd._core.ldlt_factor_entries()


def _residual_bound(z, x, b):
    """‖Zx − b‖ computed in floating point, plus its own rounding: each entry
    of Zx is a sum of at most w products, within γ_w (|Z||x|) of exact."""
    w = int(np.diff(z.tocsr().indptr).max()) + 1
    eps = np.finfo(float).eps
    gamma = w * eps / (1 - w * eps)
    rounding = gamma * (abs(z) @ np.abs(x) + np.abs(b))
    return np.linalg.norm(z @ x - b) + np.linalg.norm(rounding)


def test_both_orderings_solve_the_same_system(models):
    # x₁ − x₂ = Z⁻¹(r₁ − r₂), so ‖x₁ − x₂‖ ≤ (‖r₁‖ + ‖r₂‖)/σ_min(Z): the
    # orderings round differently but solve the same equations.
    rng = np.random.default_rng(3)
    model = models["amd"]
    b = rng.standard_normal(model.n_dofs) + 1j * rng.standard_normal(model.n_dofs)
    f = 180.0
    z = model.system_matrix(f, ADMITTANCE)
    sigma_min = np.linalg.svd(z.toarray(), compute_uv=False)[-1]
    xs = {c: m.solve(f, b, ADMITTANCE) for c, m in models.items()}
    bounds = {c: _residual_bound(z, x, b) for c, x in xs.items()}
    diff = np.linalg.norm(xs["amd"] - xs["nested-dissection"])
    assert diff <= (bounds["amd"] + bounds["nested-dissection"]) / sigma_min
    assert diff > 0 or bounds["amd"] == 0  # two factorizations, not one reused


def test_the_shifted_factor_uses_the_ordering_and_solves_its_system(models):
    model = models["nested-dissection"]
    rng = np.random.default_rng(4)
    b = rng.standard_normal((model.n_dofs, 3))
    x = ShiftedSolver(model, -2.0).solve(b)
    a = (model.stiffness() + 2.0 * model.unit_mass()).tocsc()
    sigma_min = np.linalg.eigvalsh(a.toarray())[0]
    for j in range(3):
        # Against LAPACK's dense solve: both within their residual over σ_min.
        want = np.linalg.solve(a.toarray(), b[:, j])
        bound = _residual_bound(a, x[:, j], b[:, j]) + _residual_bound(a, want, b[:, j])
        assert np.linalg.norm(x[:, j] - want) <= bound / sigma_min


def test_auto_takes_nested_dissection_from_the_threshold(mesh, monkeypatch):
    assert not AcousticModel(mesh, order=1)._core.has_fill_ordering  # a few hundred dofs
    monkeypatch.setattr(fo, "NESTED_DISSECTION_FROM", 100)
    assert AcousticModel(mesh, order=1)._core.has_fill_ordering


def test_bad_orderings_are_refused(mesh, models):
    with pytest.raises(
        ValueError, match="fill_ordering must be one of 'auto', 'nested-dissection', 'amd'"
    ):
        AcousticModel(mesh, order=2, fill_ordering="metis")
    model = AcousticModel(mesh, order=1, fill_ordering="amd")
    n = model.n_dofs
    with pytest.raises(ValueError, match="entry 1 is 0"):
        model._core.set_fill_ordering(np.zeros(n, dtype=np.int64))
    with pytest.raises(ValueError, match=f"{n - 1} entries for {n} dofs"):
        model._core.set_fill_ordering(np.arange(n - 1, dtype=np.int64))
    with pytest.raises(ValueError, match="negative"):
        model._core.set_fill_ordering(-np.arange(n, dtype=np.int64))
    model._core.analyze()
    with pytest.raises(ValueError, match="before the first factorization"):
        model._core.set_fill_ordering(np.arange(n, dtype=np.int64))
    with pytest.raises(ValueError, match="already set"):
        models["nested-dissection"]._core.set_fill_ordering(np.arange(models["amd"].n_dofs))
