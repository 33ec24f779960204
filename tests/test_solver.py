"""The core's factorizations of Z (symmetric LDLᵀ, the default, and faer's LU)
against SuperLU and each other, for Z, Zᵀ and Zᴴ."""

import numpy as np
import pytest
import scipy.sparse.linalg as sla

from cre.fem.forward import frequency_response
from cre.fem.model import AcousticModel, SingularSystemError

ADMITTANCE = {"x1": 1 / (413.0 * (2.0 - 1.0j)), "y0": 1 / (413.0 * (0.5 + 3.0j))}


@pytest.fixture(scope="module", params=[1, 2], ids=["P1", "P2"])
def model(request, box_coarse):
    return AcousticModel(box_coarse, order=request.param)


def _rhs(n, k, seed=0):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, k)) + 1j * rng.standard_normal((n, k))


def _rel(x, y):
    return np.linalg.norm(x - y) / np.linalg.norm(y)


@pytest.fixture(params=["ldlt", "lu"])
def factorization(request, model):
    model._core.set_factorization(request.param)
    yield request.param
    model._core.set_factorization("ldlt")


@pytest.mark.parametrize("op", ["N", "T", "H"])
def test_solves_match_superlu(model, op, factorization):
    z = model.system_matrix(260.0, ADMITTANCE)
    matrix = {"N": z, "T": z.T, "H": z.conj().T}[op].tocsc()
    b = _rhs(model.n_dofs, 3)
    x = model.solve(260.0, b, ADMITTANCE, op=op)
    assert _rel(x, sla.spsolve(matrix, b)) < 1e-10


def test_ldlt_and_lu_give_the_same_cre(model):
    """Every path-C solve (forward and adjoints) through either factorization."""
    from cre.functional import CreFunctional

    sensors = np.array([[0.2, 0.3, 0.1], [0.7, 0.5, 0.4], [0.5, 0.1, 0.3]])
    fx = CreFunctional(model, sensors, {"x0": 1.0}, {"wall": ["x1"]})
    measured = np.array([[1.0 + 2.0j, -0.5j, 0.3]])
    results = {}
    for kind in ("lu", "ldlt"):
        model._core.set_factorization(kind)
        assert model._core.factorization == kind
        results[kind] = fx.evaluate(260.0, measured, {"wall": ADMITTANCE["x1"]})
    model._core.set_factorization("ldlt")
    lu, ldlt = results["lu"], results["ldlt"]
    # Two backward-stable factorizations of the same Z: each solve is accurate to
    # κ(Z)·ε, and e² and its gradient combine a handful of solves.
    z = model.system_matrix(260.0, {"x1": ADMITTANCE["x1"]}).toarray()
    bound = 10 * np.linalg.cond(z) * np.finfo(float).eps
    assert abs(ldlt.total - lu.total) <= bound * abs(lu.total)
    g_lu, g_ldlt = lu.grad_material["wall"], ldlt.grad_material["wall"]
    assert np.abs(g_ldlt - g_lu).max() <= bound * np.abs(g_lu).max()


def test_an_unknown_factorization_is_refused(model):
    with pytest.raises(ValueError, match='use "ldlt" or "lu"'):
        model._core.set_factorization("cholesky")
    assert model._core.factorization == "ldlt"


def test_the_factorization_belongs_to_its_model(box_coarse):
    """Choosing LU on one model leaves another on LDLᵀ (no switch shared by all)."""
    a, b = AcousticModel(box_coarse, order=1), AcousticModel(box_coarse, order=1)
    a._core.set_factorization("lu")
    assert (a._core.factorization, b._core.factorization) == ("lu", "ldlt")


def test_system_is_complex_symmetric(model):
    z = model.system_matrix(180.0, ADMITTANCE)
    assert abs(z - z.T).max() == 0.0


def test_adjoint_solve_is_conjugate_of_plain_solve(model):
    """Z is complex symmetric, so Zᴴ x = b  ⇔  Z conj(x) = conj(b)."""
    b = _rhs(model.n_dofs, 2, seed=1)
    xh = model.solve(310.0, b, ADMITTANCE, op="H")
    xn = model.solve(310.0, b.conj(), ADMITTANCE, op="N")
    assert _rel(xh, xn.conj()) < 1e-12


def test_sweep_matches_direct_solves(model):
    sensors = np.array([[0.3, 0.2, 0.1], [0.7, 0.5, 0.4]])
    freqs = np.array([120.0, 250.0])
    h = frequency_response(model, freqs, sensors, [{"x0": 1.0}, {"z1": 0.5j}], ADMITTANCE)
    pi = model.sensor_operator(sensors)
    for i, f in enumerate(freqs):
        omega = 2 * np.pi * f
        z = model.system_matrix(f, ADMITTANCE)
        for case, (patch, u) in enumerate([("x0", 1.0), ("z1", 0.5j)]):
            load = 1j * omega * model.fluid.density * u * model.boundary_load(patch)
            assert _rel(h.values[i, case], pi @ sla.spsolve(z, load)) < 1e-10


def test_singular_system_names_the_frequency(box_coarse):
    """A rigid cavity at (numerically) zero frequency has the constant mode in
    its null space: the solve must fail loudly, not return garbage."""
    model = AcousticModel(box_coarse, order=1)
    with pytest.raises(SingularSystemError, match="1e-15 Hz") as info:
        model.solve(1e-15, np.ones(model.n_dofs), sound_speed=1e30)
    assert info.value.frequency == 1e-15
    assert "resonance" in str(info.value)
