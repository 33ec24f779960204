"""The core's one-call reduced path (C) against the same algebra step by step on
numpy's pivoted LU: two implementations and two factorizations of one problem."""

import numpy as np
import pytest
import scipy.linalg as sla
from helpers.reduced_cases import random_operators

from cre import _core
from cre.fem.model import SingularSystemError
from cre.reduced.pathc import growth_limit, solve_path_c

EPS = np.finfo(float).eps
OMEGA, C, RHO, BETA = 2 * np.pi * 120.0, 343.0 + 2.0j, 1.2, 0.7
A = np.array([0.003 - 0.001j, 0.0, 0.0, 0.02j])
FORMS_OF = ("mass", 0, 3)


def _problem(r=57, n_sensors=6, n_loads=2, seed=3):
    ops = random_operators(r, n_sensors, seed=seed, n_loads=n_loads)
    rng = np.random.default_rng(seed + 1)
    measured = rng.standard_normal((n_loads, n_sensors)) + 1j * rng.standard_normal(
        (n_loads, n_sensors)
    )
    weights = rng.uniform(0.5, 2.0, n_sensors)
    forms = [ops.mass if k == "mass" else ops.boundary_mass[k] for k in FORMS_OF]
    return ops, measured, weights, forms


def _solve(ops, measured, weights, forms, solver):
    return solve_path_c(
        ops,
        OMEGA / (2 * np.pi),
        A,
        C,
        RHO,
        np.array([1.0, 0.5j]),
        measured,
        BETA,
        weights,
        solver,
        forms,
    )


def _bounds(ops, lu, measured, weights, forms, r):
    """First-order bounds on the difference of every output of the two paths.

    Each path solves with a backward-stable factorization: the solutions of
    ``Z_r`` differ by at most ``e = r ε κ(Z)((1 + g_LDLᵀ) + (1 + g_LU))``
    relative (the bound of test_reduced_kernels). That difference then runs
    through the sensor-space algebra; each step below is the first-order
    perturbation of its formula, in 2-norms, plus ``(r + n_s) ε`` relative
    for the rounding of the step itself. Second-order terms are below
    ``e²`` (``e`` is about 1e-11 here) and are left out.
    """
    z = ops.system(OMEGA, A, C, RHO)
    factor = _core.symmetric_factor(*ops.terms(OMEGA, A, C, RHO))
    lu_mat = sla.lu_factor(z)[0]
    lower, upper = np.tril(lu_mat, -1) + np.eye(r), np.triu(lu_mat)
    lu_growth = np.max(np.abs(lower) @ np.abs(upper)) / np.max(np.abs(z))
    e = r * EPS * np.linalg.cond(z) * ((1 + factor.growth) + (1 + lu_growth))
    ns = len(weights)
    rnd = (r + ns) * EPS
    n2 = np.linalg.norm
    g, x0, y, x, lam = np.conj(lu.g_plain), lu.x0, lu.y, lu.x, lu.lam
    b_l, pi = ops.less_reliable, ops.sensors
    s_mat = g.conj().T @ b_l @ g
    amat = np.diag(1 / weights) + 0.5 * BETA * (s_mat + s_mat.conj().T)
    a_inv = n2(np.linalg.inv(amat), 2)
    d_s = 2 * e * n2(g, 2) ** 2 * n2(b_l, 2) + rnd * n2(g, 2) ** 2 * n2(b_l, 2)
    d_a = BETA * d_s
    d_d = (e + rnd) * n2(pi, 2) * n2(x0)
    d_y = a_inv * (d_a * n2(y) + d_d) + rnd * n2(y)
    d_lam = BETA * n2(g, 2) * ((e + rnd) * n2(y) + d_y)
    d_bl_lam = n2(b_l, 2) * d_lam + rnd * n2(b_l, 2) * n2(lam)
    d_x = (e + rnd) * n2(x) + n2(np.linalg.inv(z), 2) * d_bl_lam
    d_norm = n2(measured.T - lu.p0)
    return {
        "x0": (e + rnd) * n2(x0),
        "g_plain": (e + rnd) * n2(g),
        "blg": n2(b_l, 2) * (e + rnd) * n2(g),
        "p0": n2(pi, 2) * (e + rnd) * n2(x0),
        "y": d_y,
        "lam": d_lam,
        "bl_lam": d_bl_lam,
        "x": d_x,
        "chol": np.linalg.cond(amat) * d_a / n2(amat, 2) * n2(np.linalg.cholesky(amat), 2)
        + rnd * n2(np.linalg.cholesky(amat), 2),
        "e2": BETA * (d_d * n2(y) + d_norm * d_y) + rnd * BETA * d_norm * n2(y),
        "noise_floor": BETA * np.sum(1 / weights) * (a_inv**2 * d_a + rnd * a_inv),
        "forms": np.array(
            [n2(b, 2) * (d_lam * n2(x) + n2(lam) * d_x + rnd * n2(lam) * n2(x)) for b in forms]
        ),
    }


def test_the_core_path_equals_the_lu_path_step_by_step():
    r = 57
    ops, measured, weights, forms = _problem(r)
    core = _solve(ops, measured, weights, forms, "ldlt")
    assert isinstance(core.factor, _core.SymmetricFactor)  # the one-call path ran
    lu = _solve(ops, measured, weights, forms, "lu")
    assert not isinstance(lu.factor, _core.SymmetricFactor)
    bounds = _bounds(ops, lu, measured, weights, forms, r)
    for key, bound in bounds.items():
        if key == "chol":
            got, want = np.tril(core.chol[0]), np.tril(lu.chol[0])
            assert core.chol[1] and lu.chol[1]
        else:
            got, want = np.asarray(getattr(core, key)), np.asarray(getattr(lu, key))
        assert got.shape == want.shape, key
        assert np.all(np.isfinite(got)), key
        diff = np.abs(got - want) if key in ("forms", "e2") else np.linalg.norm(got - want)
        assert np.all(diff <= bound), (key, diff, bound)
    # The bounds are not vacuous: far below the quantities they bound.
    assert bounds["x"] < 1e-8 * np.linalg.norm(lu.x)
    assert np.all(bounds["forms"] < 1e-8 * np.abs(lu.forms))


def test_the_core_path_gives_the_factor_and_cholesky_factor_the_curvature_uses():
    ops, measured, weights, forms = _problem()
    out = _solve(ops, measured, weights, forms, "ldlt")
    z = ops.system(OMEGA, A, C, RHO)
    b = np.hstack([out.f_r, ops.sensors.T])
    x = out.factor.solve(b)
    # The LDLᵀ solve's backward error, row by row (as in test_reduced_kernels):
    # |b − Z x̂| ≤ 3rε max|Z| (1 + growth) Σ|x̂| for each column.
    r = len(z)
    bound = 3 * r * EPS * np.max(np.abs(z)) * (1 + out.factor.growth) * np.abs(x).sum(axis=0)
    assert np.all(np.abs(z @ x - b) <= bound)
    # chol: the lower factor of W⁻¹ + βS, usable by scipy's cho_solve.
    g = np.conj(out.g_plain)
    s_mat = g.conj().T @ ops.less_reliable @ g
    amat = np.diag(1 / weights) + 0.5 * BETA * (s_mat + s_mat.conj().T)
    ns = len(weights)
    inv = sla.cho_solve(out.chol, np.eye(ns))
    # Each column of the inverse solves (A + ΔA) x̂ = e with |ΔA| ≤ γ_(3n+1) |L̂||L̂ᴴ|
    # (Cholesky and two triangular solves), and ‖|L̂||L̂ᴴ|‖₂ ≤ n‖A‖₂; forming A X̂
    # adds γ_n |A||X̂|. Complex arithmetic: at most twice the real γ.
    resid = np.linalg.norm(amat @ inv - np.eye(ns))
    bound = (
        2
        * EPS
        * (
            (3 * ns + 1) * ns * np.linalg.norm(amat, 2) * np.linalg.norm(inv)
            + ns * np.linalg.norm(np.abs(amat) @ np.abs(inv))
        )
    )
    assert resid <= bound


def test_a_refused_ldlt_falls_back_to_the_lu_path():
    ops, measured, weights, forms = _problem()
    terms = ops.terms(OMEGA, A, C, RHO)
    args = (
        ops.unit_loads.astype(complex),
        ops.sensors,
        ops.less_reliable,
        measured,
        weights,
        BETA,
        forms,
    )
    factor = _core.symmetric_factor(*terms)
    # A growth limit below this factor's growth: the core declines ...
    assert _core.reduced_path_c(*terms, *args, 0.5 * factor.growth, 120.0) is None
    assert _core.reduced_path_c(*terms, *args, growth_limit(57), 120.0) is not None


def test_a_singular_reduced_system_is_a_singular_system_error():
    # Z_r = K_r with a zero row and column away from the first pivot: the
    # LDLᵀ meets a zero pivot (refused), and the LU's solution is not finite.
    ops, measured, weights, forms = _problem(r=8)
    ops.stiffness[:] = np.diag([1.0, 2.0, 3.0, 0.0, 1.0, 1.0, 1.0, 1.0])
    ops.mass[:] = 0.0
    for b in ops.boundary_mass.values():
        b[:] = 0.0
    ops._dynamic = None
    with pytest.raises(SingularSystemError, match="singular at 120 Hz"):
        solve_path_c(
            ops, 120.0, np.zeros(4), 343.0, RHO, np.ones(2), measured, BETA, weights, "ldlt", forms
        )


def test_shapes_that_do_not_match_are_refused_by_name():
    ops, measured, weights, forms = _problem()
    terms = ops.terms(OMEGA, A, C, RHO)
    loads = ops.unit_loads.astype(complex)
    with pytest.raises(
        _core.CoreError,
        match="measured pressures does not match 57 basis "
        r"vectors, 6 sensors and 2 loads: got 6 × 1",
    ):
        _core.reduced_path_c(
            *terms,
            loads,
            ops.sensors,
            ops.less_reliable,
            measured[:1],
            weights,
            BETA,
            forms,
            57.0,
            120.0,
        )
    with pytest.raises(_core.CoreError, match="weights .* got 5 weights"):
        _core.reduced_path_c(
            *terms,
            loads,
            ops.sensors,
            ops.less_reliable,
            measured,
            weights[:5],
            BETA,
            forms,
            57.0,
            120.0,
        )
    with pytest.raises(_core.CoreError, match="form matrices .* got 56 × 56"):
        _core.reduced_path_c(
            *terms,
            loads,
            ops.sensors,
            ops.less_reliable,
            measured,
            weights,
            BETA,
            [forms[0][:56, :56].copy()],
            57.0,
            120.0,
        )
    # Fortran order would be read as the transpose: refused.
    with pytest.raises(_core.CoreError, match="reduced sensor operator must be a C-contiguous"):
        _core.reduced_path_c(
            *terms,
            loads,
            np.asfortranarray(ops.sensors),
            ops.less_reliable,
            measured,
            weights,
            BETA,
            forms,
            57.0,
            120.0,
        )
