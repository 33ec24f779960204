"""The dense kernels of a reduced evaluation against plain numpy."""

import numpy as np
import pytest
import scipy.linalg as sla
from helpers.reduced_cases import random_operators

from cre import _core
from cre.reduced.blas import THREADED_LU_FROM
from cre.reduced.pathc import (
    DENSE_SOLVERS,
    ReducedOperators,
    factor_system,
    growth_limit,
    real_times,
    solve_path_c,
)

EPS = np.finfo(float).eps


def test_system_is_the_complex_sum_of_the_realrandom_operators():
    ops = random_operators(57)
    omega, c, rho = 2 * np.pi * 120.0, 343.0 + 2.0j, 1.2
    a = np.array([0.003 - 0.001j, 0.0, 0.0, 0.02j])
    terms = [(1.0, ops.stiffness), (-((omega / c) ** 2), ops.mass)]
    terms += [(1j * omega * rho * a[m], ops.boundary_mass[m]) for m in (0, 3)]
    want = sum(coef * mat for coef, mat in terms)
    # Each entry is a sum of four products: four roundings of the magnitudes' sum.
    bound = 4 * EPS * sum(abs(coef) * np.abs(mat) for coef, mat in terms)
    got = ops.system(omega, a, c, rho)
    assert got.dtype == complex and got.shape == want.shape
    assert np.all(np.abs(got - want) <= bound)


def test_real_times_equals_the_complex_product():
    rng = np.random.default_rng(1)
    a = rng.standard_normal((40, 40))
    b = rng.standard_normal((40, 3)) + 1j * rng.standard_normal((40, 3))
    # Dot products of length 40: 40 roundings of |a| |b| at most.
    bound = 40 * EPS * (np.abs(a) @ np.abs(b))
    assert np.all(np.abs(real_times(a, b) - a @ b) <= bound)


def test_shared_terms_give_the_same_system_and_follow_the_frequency():
    # Two patches with one admittance share one summed boundary mass, and
    # K − k²M is one term at a real k²; both are kept for the next call, which
    # must still follow a change of frequency.
    ops = random_operators(57)
    ops.boundary_mass[3] = ops.boundary_mass[3] + ops.boundary_mass[0].T * 0.5
    c, rho = 343.0, 1.2
    a = np.array([0.003 - 0.001j, 0.0, 0.0, 0.003 - 0.001j])
    for frequency in (120.0, 120.0, 75.0):
        omega = 2 * np.pi * frequency
        matrices, _ = ops.terms(omega, a, c, rho)
        assert len(matrices) == 2
        terms = [(1.0, ops.stiffness), (-((omega / c) ** 2), ops.mass)]
        terms += [(1j * omega * rho * a[m], ops.boundary_mass[m]) for m in (0, 3)]
        want = sum(coef * mat for coef, mat in terms)
        # numpy's entry: four products summed, four roundings of the magnitudes'
        # sum (as above). The core's: K − k²M and B_0 + B_3 formed first (one
        # rounding each), then two scaled terms summed (two): four as well, so
        # the two differ by at most eight.
        bound = 8 * EPS * sum(abs(coef) * np.abs(mat) for coef, mat in terms)
        assert np.all(np.abs(ops.system(omega, a, c, rho) - want) <= bound)


@pytest.mark.parametrize("solver", DENSE_SOLVERS)
def test_each_dense_solver_solves_the_reduced_system_on_threads(solver):
    # Both factorizations run on the core's threads from here.
    r = max(THREADED_LU_FROM, _core.DENSE_THREADED_FROM) + 10
    ops = random_operators(r)
    omega, c, rho = 2 * np.pi * 10.0, 343.0, 1.2
    a = np.array([0.01 - 0.004j, 0.0, 0.0, 0.0])
    z = ops.system(omega, a, c, rho)
    f = (1j * omega * rho) * ops.unit_loads
    want = np.linalg.solve(z, np.hstack([f, ops.sensors.T]))
    meas = np.ones((1, ops.sensors.shape[0]), complex)
    out = solve_path_c(ops, 10.0, a, c, rho, np.ones(1), meas, 0.5, np.ones(6), solver)
    got = np.hstack([out.x0, out.g_plain])
    # Backward-stable solves: relative error ≤ r ε κ(Z), with Z's condition number.
    tol = r * EPS * np.linalg.cond(z)
    assert np.linalg.norm(got - want) <= tol * np.linalg.norm(want)


def test_the_ldlt_is_kept_for_a_damped_system_and_gives_the_lu_answer():
    r = 57
    ops = random_operators(r)
    omega, c, rho = 2 * np.pi * 120.0, 343.0 + 2.0j, 1.2
    a = np.array([0.003 - 0.001j, 0.0, 0.0, 0.02j])
    factor = factor_system(ops, omega, a, c, rho)
    assert isinstance(factor, _core.SymmetricFactor)
    assert factor.growth <= growth_limit(r)
    z = ops.system(omega, a, c, rho)
    b = np.hstack([ops.unit_loads, ops.sensors.T]).astype(complex)
    x_ldlt, x_lu = factor.solve(b), factor_system(ops, omega, a, c, rho, "lu").solve(b)
    # Each solve is backward stable: its backward error is at most about
    # r ε (1 + g) max|Z|, with g = max(|L||D||Lᵀ|) / max|Z| for the LDLᵀ (the
    # factor's growth) and g = max(|L||U|) / max|Z| for the pivoted LU (computed
    # here). Each solution is then within κ(Z) times that of the exact one.
    lu = sla.lu_factor(z)[0]
    lower, upper = np.tril(lu, -1) + np.eye(r), np.triu(lu)
    lu_growth = np.max(np.abs(lower) @ np.abs(upper)) / np.max(np.abs(z))
    tol = r * EPS * np.linalg.cond(z) * ((1 + factor.growth) + (1 + lu_growth))
    assert np.linalg.norm(x_ldlt - x_lu) <= tol * np.linalg.norm(x_lu)


def _two_by_two_block(first_pivot: float) -> ReducedOperators:
    """Operators whose ``Z`` starts with the block [[p, 1], [1, 0]] (rigid walls, ω → 0)."""
    r = 6
    k = np.eye(r)
    k[:2, :2] = [[first_pivot, 1.0], [1.0, 0.0]]
    zero = np.zeros((r, r))
    return ReducedOperators(k, zero, {0: zero}, zero, np.ones((r, 1)), np.ones((2, r)))


@pytest.mark.parametrize("first_pivot", [0.0, 1e-10])
def test_a_system_that_needs_pivoting_goes_to_the_lu(first_pivot):
    # A zero pivot, or a tiny one whose growth (2/p, far above r) would cost
    # the LDLᵀ its accuracy: the pivoted LU solves instead, exactly here.
    ops = _two_by_two_block(first_pivot)
    a = np.zeros(1)
    raw = _core.symmetric_factor(*ops.terms(1.0, a, 343.0, 1.2))
    assert raw is None if first_pivot == 0.0 else raw.growth > growth_limit(6)
    factor = factor_system(ops, 1.0, a, 343.0, 1.2)
    assert not isinstance(factor, _core.SymmetricFactor)
    b = np.arange(1.0, 7.0)[:, None].astype(complex)
    z = ops.system(1.0, a, 343.0, 1.2)
    x = factor.solve(b)
    # Backward-stable LU: residual ≤ γ |Z||x| with γ = 3rε.
    assert np.all(np.abs(z @ x - b) <= 3 * 6 * EPS * (np.abs(z) @ np.abs(x)))


def test_an_unknown_dense_solver_is_refused_by_name():
    ops = random_operators(8)
    with pytest.raises(ValueError, match=r"dense solver must be one of \('ldlt', 'lu'\), got 'qr'"):
        solve_path_c(
            ops, 10.0, np.zeros(4), 343.0, 1.2, np.ones(1), np.ones((1, 6)), 0.5, np.ones(6), "qr"
        )
