"""The dense kernels of a reduced evaluation against plain numpy."""

import numpy as np

from cre.reduced.blas import THREADED_LU_FROM
from cre.reduced.pathc import ReducedOperators, real_times, solve_path_c

EPS = np.finfo(float).eps


def _operators(r, n_sensors=6, seed=0):
    """Well-conditioned reduced operators of order r (stiffness eigenvalues in [1, 2])."""
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.standard_normal((r, r)))
    stiffness = (q * rng.uniform(1.0, 2.0, r)) @ q.T
    half = rng.standard_normal((r, r // 4)) / np.sqrt(r)
    boundary = {0: half @ half.T, 3: np.abs(rng.standard_normal()) * np.eye(r) * 1e-2}
    return ReducedOperators(
        stiffness=stiffness,
        mass=np.eye(r),
        boundary_mass=boundary,
        less_reliable=boundary[0],
        unit_loads=rng.standard_normal((r, 1)),
        sensors=rng.standard_normal((n_sensors, r)),
    )


def test_system_is_the_complex_sum_of_the_real_operators():
    ops = _operators(57)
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


def test_the_threaded_lu_solves_the_reduced_system():
    r = THREADED_LU_FROM + 10  # the LU runs on the core's threads from this order
    ops = _operators(r)
    omega, c, rho = 2 * np.pi * 10.0, 343.0, 1.2
    a = np.array([0.01 - 0.004j, 0.0, 0.0, 0.0])
    z = ops.system(omega, a, c, rho)
    f = (1j * omega * rho) * ops.unit_loads
    want = np.linalg.solve(z, np.hstack([f, ops.sensors.T]))
    meas = np.ones((1, ops.sensors.shape[0]), complex)
    out = solve_path_c(ops, 10.0, a, c, rho, np.ones(1), meas, 0.5, np.ones(6))
    got = np.hstack([out["x0"], out["g_plain"]])
    # Backward-stable LU: relative error ≤ r ε κ(Z), with Z's condition number.
    tol = r * EPS * np.linalg.cond(z)
    assert np.linalg.norm(got - want) <= tol * np.linalg.norm(want)
