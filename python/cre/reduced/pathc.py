"""Path (C) of theory §4 on dense reduced operators.

The algebra is the full-order one with ``Z`` replaced by the r × r matrix
``Z_r`` and ``Π`` by ``Π_r``: one dense factorization of ``Z_r`` gives the
forward fields ``Z_r⁻¹ F_r`` and, because ``Z_r`` is complex symmetric and
``Π_r`` real, the adjoint fields ``G_r = conj(Z_r⁻¹ Π_rᵀ)`` from the same
solve.

The factorization is the core's complex-symmetric ``LDLᵀ`` without pivoting
(half the flops of an LU, and half of ``Z_r`` to assemble), kept when its
backward-error bound is no worse than a pivoted LU's; otherwise, and when
asked, an LU with partial pivoting.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np
import scipy.linalg as sla

from cre import _core
from cre.fem.model import SingularSystemError
from cre.reduced.blas import lu_threads, one_blas_thread

#: Most sums of boundary masses kept by :class:`ReducedOperators` (one per
#: material of a fit; more would mean a caller varies the groups).
_MAX_SUMS = 32


@dataclass
class ReducedOperators:
    """The operators of one functional on one basis (all real).

    Attributes
    ----------
    stiffness, mass : ndarray, shape (r, r)
        ``VᵀKV`` and ``VᵀM₀V``.
    boundary_mass : dict of int to ndarray, shape (r, r)
        ``VᵀB_mV`` by patch index, for the patches that may carry an admittance.
    less_reliable : ndarray, shape (r, r)
        ``V ᵀB_L V``, ``B_L`` summed over the less reliable patches.
    unit_loads : ndarray, shape (r, n_loads)
        ``Vᵀ Σ_m u_{l,m} ∫_{Γ_m}N`` (the load vectors without ``jωρ``).
    sensors : ndarray, shape (n_sensors, r)
        ``Π V``.
    """

    stiffness: np.ndarray
    mass: np.ndarray
    boundary_mass: dict[int, np.ndarray]
    less_reliable: np.ndarray
    unit_loads: np.ndarray
    sensors: np.ndarray

    # Caches of the sums that the terms of Z_r reuse (see `terms`), cleared
    # with the operators: they belong to this basis.
    _dynamic: tuple[complex, np.ndarray] | None = field(default=None, init=False, repr=False)
    _sums: dict[tuple[int, ...], np.ndarray] = field(default_factory=dict, init=False, repr=False)
    # The storage the dense LDLᵀ of one Z_r leaves for the next of this order.
    _buffers: _core.DenseBuffers = field(
        default_factory=_core.DenseBuffers, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        # The core reads the operators as contiguous float64 arrays.
        self.stiffness = np.ascontiguousarray(self.stiffness, dtype=float)
        self.mass = np.ascontiguousarray(self.mass, dtype=float)
        self.boundary_mass = {
            m: np.ascontiguousarray(b, dtype=float) for m, b in self.boundary_mass.items()
        }
        self.less_reliable = np.ascontiguousarray(self.less_reliable, dtype=float)
        self.sensors = np.ascontiguousarray(self.sensors, dtype=float)

    def summed_boundary_mass(self, patches: tuple[int, ...]) -> np.ndarray:
        """``Σ_{m ∈ patches} B_{m,r}``, kept for the next call with the same patches
        (the patches of one material, in a fit)."""
        if len(patches) == 1:
            return self.boundary_mass[patches[0]]
        # Read and written through locals: evaluations on threads share these
        # operators, and a cache entry replaced by another thread must not
        # change what this call returns.
        summed = self._sums.get(patches)
        if summed is None:
            summed = sum(self.boundary_mass[m] for m in patches)
            if len(self._sums) >= _MAX_SUMS:
                self._sums.clear()
            self._sums[patches] = summed
        return summed

    def dynamic_stiffness(self, k2: complex) -> list[tuple[complex, np.ndarray]]:
        """``K_r − k² M_r`` as terms: one real matrix, kept for the next call at
        the same ``k²``, when ``k²`` is real; the two operators otherwise."""
        if k2.imag != 0.0:
            return [(1.0, self.stiffness), (-k2, self.mass)]
        cached = self._dynamic
        if cached is None or cached[0] != k2:
            cached = (k2, self.stiffness - k2.real * self.mass)
            self._dynamic = cached
        return [(1.0, cached[1])]

    def terms(
        self, omega: float, a: np.ndarray, c: complex, density: float, points=None
    ) -> tuple[list[np.ndarray], np.ndarray]:
        """The real operators of ``Z_r`` and their complex coefficients.

        ``points``: ``(rows, y)``, the rows ``N(x_k)V`` (n_points × r) and the
        admittances ``Y_k`` (m³/(Pa·s)) of point admittances, each a rank-one
        term ``jωρ Y_k (N(x_k)V)ᵀ(N(x_k)V)``.

        Terms that repeat are summed once and reused, so that the assembly
        streams fewer operators: ``K_r − k² M_r`` at one frequency (stage 1
        evaluates tens of times there), and the boundary masses of patches
        that carry the same admittance (the patches of one material). On the
        cabin's three materials at r = 400 that is four terms instead of six,
        and the fastest factorization went from 7.8 to 7.0 ms.
        """
        k2 = complex((omega / c) ** 2)
        groups: dict[complex, list[int]] = {}
        for m in np.flatnonzero(a):
            groups.setdefault(complex(a[m]), []).append(int(m))
        terms = self.dynamic_stiffness(k2)
        terms += [
            (1j * omega * density * value, self.summed_boundary_mass(tuple(patches)))
            for value, patches in groups.items()
        ]
        if points is not None:
            rows, y = points
            terms += [
                (1j * omega * density * complex(yk), np.outer(row, row))
                for row, yk in zip(rows, y, strict=True)
                if yk != 0
            ]
        return [t[1] for t in terms], np.array([t[0] for t in terms], dtype=complex)

    def system(self, omega: float, a: np.ndarray, c: complex, density: float) -> np.ndarray:
        """``Z_r = K_r − (ω/c)² M_r + jωρ Σ a_m B_{m,r}``.

        One pass of the core over the real operators of the loaded patches:
        at r = 400 numpy's temporaries and the interleaving into a complex
        array cost half as much as the LU.
        """
        return _core.complex_combination(*self.terms(omega, a, c, density))


#: The dense factorizations of ``Z_r``: "ldlt" (the default; falls back to
#: "lu" where it would be less accurate) and "lu".
#: The factorizations of ``Z_r``: the core's LDLᵀ, or the pivoted LU where it is refused.
DenseSolver = Literal["ldlt", "lu"]
DENSE_SOLVERS: tuple[DenseSolver, ...] = get_args(DenseSolver)


def check_dense_solver(solver: str) -> None:
    """Raise ``ValueError`` unless ``solver`` is one of :data:`DENSE_SOLVERS`."""
    if solver not in DENSE_SOLVERS:
        raise ValueError(f"dense solver must be one of {DENSE_SOLVERS}, got {solver!r}")


def growth_limit(r: int) -> float:
    """The largest growth ``max (|L||D||Lᵀ|) / max |Z_r|`` at which the LDLᵀ is kept.

    The backward error of a solve with either factorization is bounded by
    ``γ (|Z| + |L||U|)``. A pivoted LU has multipliers of at most one, so with
    a growth factor of one ``|L||U|`` is at most ``r max |Z|``; an LDLᵀ with a
    growth up to ``r`` carries no larger bound.
    """
    return float(r)


class _LuFactor:
    """The pivoted LU of ``Z_r`` behind the ``solve`` of the core's factor."""

    def __init__(self, z: np.ndarray):
        with lu_threads(len(z)):
            self._lu = sla.lu_factor(z, overwrite_a=True, check_finite=False)

    def solve(self, b: np.ndarray) -> np.ndarray:
        return sla.lu_solve(self._lu, b, check_finite=False)


def factor_system(
    ops: ReducedOperators,
    omega: float,
    a: np.ndarray,
    c: complex,
    density: float,
    solver: DenseSolver = "ldlt",
):
    """A factorization of ``Z_r`` with a ``solve(b)`` method.

    ``solver="ldlt"`` tries the core's LDLᵀ and keeps it when a pivot is
    nonzero everywhere and the growth is within :func:`growth_limit`; it
    falls back to the LU otherwise (near a resonance of a lightly damped
    cavity, say). The LU raises ``LinAlgError`` or gives non-finite solutions
    if ``Z_r`` is singular.
    """
    check_dense_solver(solver)
    terms = ops.terms(omega, a, c, density)
    if solver == "ldlt":
        factor = _core.symmetric_factor(*terms, ops._buffers)
        if factor is not None and factor.growth <= growth_limit(len(ops.stiffness)):
            return factor
    return _LuFactor(_core.complex_combination(*terms))


def real_times(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` for a real ``a`` and a complex ``b`` in one real product.

    numpy would copy ``a`` to complex and multiply in complex arithmetic:
    four times the flops and a copy of ``a`` (r × r) for a few columns.
    """
    k = b.shape[1]
    ab = a @ np.hstack([b.real, b.imag])
    return ab[:, :k] + 1j * ab[:, k:]


@dataclass
class ReducedSolution:
    """Path (C) at one frequency on a reduced basis (see :func:`solve_path_c`).

    Attributes
    ----------
    x, lam : ndarray of complex, shape (r, n_loads)
        The reduced pressure and multiplier; ``bl_lam = B_{L,r} lam``.
    x0 : ndarray of complex, shape (r, n_loads)
        The plain forward field (of the scaled loads).
    g_plain : ndarray of complex, shape (r, n_sensors)
        The non-conjugated adjoint solve ``Z_r⁻¹Π_rᵀ``; ``blg = B_{L,r} G_r``.
    y : ndarray of complex, shape (n_sensors, n_loads)
        The sensor weights of the multiplier (``lam = β G_r y``).
    p0 : ndarray of complex, shape (n_sensors, n_loads)
        The forward sensor pressures, Pa.
    factor
        The factorization of ``Z_r`` (a ``solve(b)`` method).
    chol : tuple
        The Cholesky factor of ``W⁻¹ + βS``, as :func:`scipy.linalg.cho_factor` gives it.
    e2 : ndarray, shape (n_loads,)
        ``e²`` per load; ``noise_floor`` its expectation for a right model.
    gain : ndarray of complex, shape (n_loads,)
        The factor applied to each load (the best one for the free gains, else 1).
    forms : ndarray of complex
        ``Σ_l λ_lᴴ B x_l`` for each matrix ``B`` of the call's ``forms``.
    frequency, omega : float
        Hz, rad/s.
    c : complex
        The sound speed, m/s.
    f_r : ndarray of complex, shape (r, n_loads)
        The reduced loads, scaled by ``gain``.
    meas, point_terms, material_forms
        Set by the reduced functional: the measurements as levelled, the point
        admittances' rows and values, and the forms of each material.
    """

    x: np.ndarray
    lam: np.ndarray
    bl_lam: np.ndarray
    x0: np.ndarray
    g_plain: np.ndarray
    y: np.ndarray
    p0: np.ndarray
    factor: object
    chol: tuple
    blg: np.ndarray
    e2: np.ndarray
    noise_floor: float
    gain: np.ndarray
    forms: np.ndarray
    frequency: float = 0.0
    omega: float = 0.0
    c: complex = 0j
    f_r: np.ndarray | None = None
    meas: np.ndarray | None = None
    point_terms: tuple | None = None
    material_forms: dict = field(default_factory=dict)


def solve_path_c(
    ops: ReducedOperators,
    frequency: float,
    a: np.ndarray,
    c: complex,
    density: float,
    gain: np.ndarray,
    measured: np.ndarray,
    beta: float,
    weights: np.ndarray,
    solver: DenseSolver = "ldlt",
    forms: Sequence[np.ndarray] = (),
    free_gain: Sequence[bool] | None = None,
    points=None,
) -> ReducedSolution:
    """Reduced path (C) at one frequency (Hz), ``Z_r`` factorized by ``solver``
    (see :func:`factor_system`); ``points`` as in :meth:`ReducedOperators.terms`.

    ``free_gain`` flags the loads whose gain is unknown: each is multiplied
    by the factor that minimizes its ``e²`` (:func:`best_gain`), returned as
    ``gain`` (1 for the other loads); ``f_r``, ``x0`` and ``p0`` are those of
    the scaled loads.

    Returns a :class:`ReducedSolution`: the fields, ``e²`` and the noise
    floor, the forms ``Σ_l λ_lᴴ B x_l`` of each symmetric ``B`` (r × r) of
    ``forms``, and what :func:`cre.reduced.curvature.reduced_hessian` needs.

    With the LDLᵀ, everything runs in one call into the core
    (``_core.reduced_path_c``); where the LDLᵀ is refused, and with the LU,
    the same algebra runs here.
    """
    omega = 2 * np.pi * frequency
    check_dense_solver(solver)  # before the singular-system handling below
    r = len(ops.stiffness)
    f_r = (1j * omega * density) * ops.unit_loads * gain
    measured = np.ascontiguousarray(measured, dtype=complex)
    weights = np.ascontiguousarray(weights, dtype=float)
    forms = [np.ascontiguousarray(b, dtype=float) for b in forms]
    core = None
    free = None if free_gain is None or not any(free_gain) else [bool(g) for g in free_gain]
    if solver == "ldlt":
        try:
            core = _core.reduced_path_c(
                *ops.terms(omega, a, c, density, points),
                f_r,
                ops.sensors,
                ops.less_reliable,
                measured,
                weights,
                beta,
                forms,
                growth_limit(r),
                frequency,
                free,
                ops._buffers,
            )
        except _core.SingularSystemError as err:
            raise SingularSystemError(err.args[0], err.args[1]) from None
        except _core.CoreError as err:
            raise ValueError(str(err)) from None
    if core is None:
        # Small dense products, which OpenBLAS's threads slow down (see cre.reduced.blas).
        with one_blas_thread():
            out = _solve_with_lu(
                ops, omega, a, c, density, f_r, measured, beta, weights, forms, free, points
            )
    else:
        out = ReducedSolution(
            x=core.x,
            lam=core.lam,
            bl_lam=core.bl_lam,
            x0=core.x0,
            g_plain=core.g_plain,
            y=core.y,
            p0=core.p0,
            factor=core.factor,
            chol=(core.chol_lower, True),
            blg=core.blg,
            e2=core.e2,
            noise_floor=core.noise_floor,
            gain=core.gain,
            forms=core.forms,
        )
    out.frequency, out.omega, out.c, out.f_r = frequency, omega, c, f_r * out.gain
    return out


def best_gain(
    chol, p0: np.ndarray, measured: np.ndarray, weights: np.ndarray, beta: float, frequency: float
) -> tuple[complex, float]:
    """The gain ``g`` of one load that minimizes ``e²``, and what it takes from the floor.

    ``e²(g) = β (P̃ − g p0)ᴴ A⁻¹ (P̃ − g p0)`` with ``A = W⁻¹ + βS`` (its
    Cholesky factor ``chol``, as :func:`scipy.linalg.cho_factor` gives it) is a
    quadratic form in ``g``: ``g = p0ᴴA⁻¹P̃ / p0ᴴA⁻¹p0``. Fitting one complex
    number to the noise lowers the expected ``e²`` by ``β uᴴW⁻¹u / p0ᴴA⁻¹p0``,
    ``u = A⁻¹p0``. The core computes the same (``best_gain`` of its path C).
    """
    u = sla.cho_solve(chol, p0, check_finite=False)
    den = float(np.real(np.vdot(p0, u)))
    if not (np.isfinite(den) and den > 0):
        raise ValueError(
            f"a load case gives no pressure at the sensors at {frequency:g} Hz: its gain "
            "cannot be fitted"
        )
    gain = complex(np.vdot(u, measured)) / den
    return gain, beta * float(np.sum(np.abs(u) ** 2 / weights)) / den


def _solve_with_lu(
    ops, omega, a, c, density, f_r, measured, beta, weights, forms, free_gain=None, points=None
) -> ReducedSolution:
    """:func:`solve_path_c` on the pivoted LU of ``Z_r``, step by step."""
    frequency = omega / (2 * np.pi)
    nl, ns, r = f_r.shape[1], ops.sensors.shape[0], len(ops.stiffness)
    try:
        factor = _LuFactor(_core.complex_combination(*ops.terms(omega, a, c, density, points)))
        sol = factor.solve(np.hstack([f_r, ops.sensors.T]))
    except (ValueError, np.linalg.LinAlgError):
        sol = np.full((r, nl + ns), np.nan)
    if not np.all(np.isfinite(sol)):
        raise SingularSystemError(f"the reduced system is singular at {frequency:g} Hz", frequency)
    x0, g_plain = sol[:, :nl], sol[:, nl:]
    g = np.conj(g_plain)
    blg = real_times(ops.less_reliable, g)
    s_mat = g.conj().T @ blg
    amat = np.diag(1.0 / weights) + 0.5 * beta * (s_mat + s_mat.conj().T)
    try:
        chol = sla.cho_factor(amat, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        raise SingularSystemError(
            f"W⁻¹ + βS is not positive definite at {frequency:g} Hz", frequency
        ) from None
    p0 = ops.sensors @ x0
    a_inv_diag = np.real(np.diag(sla.cho_solve(chol, np.eye(ns), check_finite=False)))
    floor = beta * float(np.sum(a_inv_diag / weights)) * nl
    gain = np.ones(nl, dtype=complex)
    for load in np.flatnonzero(free_gain) if free_gain is not None else ():
        gain[load], drop = best_gain(chol, p0[:, load], measured[load], weights, beta, frequency)
        floor -= drop
    x0, p0 = x0 * gain, p0 * gain
    d = measured.T - p0
    y = sla.cho_solve(chol, d, check_finite=False)
    lam = beta * (g @ y)
    bl_lam = beta * (blg @ y)  # B_L Λ, without another pass over B_L
    x = factor.solve(f_r * gain + bl_lam)
    return ReducedSolution(
        x=x,
        lam=lam,
        bl_lam=bl_lam,
        x0=x0,
        g_plain=g_plain,
        y=y,
        p0=p0,
        factor=factor,
        chol=chol,
        blg=blg,
        e2=beta * np.real(np.einsum("sl,sl->l", d.conj(), y)),
        noise_floor=floor / nl,
        gain=gain,
        forms=np.array([np.sum(lam.conj() * real_times(b, x)) for b in forms], dtype=complex),
    )
