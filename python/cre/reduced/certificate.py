"""The error certificate of a reduced CRE evaluation.

For the reduced forward field ``V x₀`` and adjoint fields ``V G_r`` the
full-order residuals ``R_F = Z V x₀ − F`` and ``R_G = Zᴴ V G_r − Πᵀ`` cost
sparse products only. The error itself is estimated hierarchically: the
residuals, smoothed by the basis' own factor, ``E = (K − σM₀)⁻¹ R``, are the
directions a Krylov step would add; re-solving the reduced CRE in
``span(V, E)`` and comparing gives the estimate of the error in ``e²`` and
in the sensor pressures. Because Galerkin orthogonality makes ``R ⟂ V``,
``E`` has no part along the modes already in ``V``: it lives in the high
modes and the static responses the basis misses, where ``(K − σM₀)⁻¹`` is
close to ``Z⁻¹``. The same ``E`` at the worst frequency is what
:func:`cre.reduced.enrich` adds to the basis.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from cre.reduced.basis import grown
from cre.reduced.functional import ReducedCreFunctional
from cre.reduced.orthonormal import m_orthonormalize
from cre.reduced.pathc import ReducedOperators, solve_path_c

#: Default accuracy a certified basis must reach: relative error of ``e²`` and
#: of the forward sensor pressures. ``e²`` is compared with the noise floor, so
#: 1 % of it does not move a fit; pressures feed the FRF checks directly.
E2_TOLERANCE = 0.01
PRESSURE_TOLERANCE = 1e-3

#: An admittance per material: a constant or a function of frequency (Hz).
Parameter = complex | Callable[[float], complex]


@dataclass
class Certificate:
    """Certificate of a reduced CRE over a set of frequencies.

    Attributes
    ----------
    freqs : ndarray, shape (n_freqs,)
        Hz.
    basis_size : int
        ``r`` when certified.
    e2 : ndarray, shape (n_freqs,)
        Reduced ``Σ_l e²_l``.
    e2_error : ndarray, shape (n_freqs,)
        Estimated relative error of ``e²``, ``|e²₊ − e²| / e²₊``.
    pressure_error : ndarray, shape (n_freqs,)
        Estimated relative error of the forward sensor pressures (worst load).
    forward_residual : ndarray, shape (n_freqs,)
        ``max_l ‖Z V x₀ − F‖ / ‖F‖`` (full order, Euclidean).
    adjoint_residual : ndarray, shape (n_freqs,)
        ``max_s ‖Zᴴ V g_s − Πᵀ e_s‖ / ‖Πᵀ e_s‖``.
    corrections : dict of float to ndarray
        The real correction directions per frequency, when kept.
    """

    freqs: np.ndarray
    basis_size: int
    e2: np.ndarray
    e2_error: np.ndarray
    pressure_error: np.ndarray
    forward_residual: np.ndarray
    adjoint_residual: np.ndarray
    corrections: dict[float, np.ndarray] = field(default_factory=dict, repr=False)

    def ratio(
        self, tol_e2: float = E2_TOLERANCE, tol_pressure: float = PRESSURE_TOLERANCE
    ) -> np.ndarray:
        """Worst estimated error over its tolerance, per frequency (≤ 1: holds)."""
        return np.maximum(self.e2_error / tol_e2, self.pressure_error / tol_pressure)

    def holds(self, tol_e2: float = E2_TOLERANCE, tol_pressure: float = PRESSURE_TOLERANCE) -> bool:
        """Whether both tolerances hold at every frequency."""
        return bool(np.all(self.ratio(tol_e2, tol_pressure) <= 1.0))

    def weakest(
        self, n: int = 2, tol_e2: float = E2_TOLERANCE, tol_pressure: float = PRESSURE_TOLERANCE
    ) -> np.ndarray:
        """Indices of the ``n`` frequencies with the largest error relative to tolerance."""
        return np.argsort(-self.ratio(tol_e2, tol_pressure), kind="stable")[:n]


def certify(
    functional: ReducedCreFunctional,
    freqs: np.ndarray,
    measured: np.ndarray,
    admittance: Mapping[str, Parameter],
    fixed: Mapping[str, Parameter] | None = None,
    sound_speed: complex | None = None,
    load_gain: np.ndarray | None = None,
    keep_corrections: bool = False,
) -> Certificate:
    """Residuals and estimated errors of the reduced CRE at each frequency.

    Parameters
    ----------
    functional : ReducedCreFunctional
    freqs : array_like, shape (n_freqs,)
        Hz.
    measured : array_like, shape (n_freqs, n_loads, n_sensors) or (n_freqs, n_sensors)
        Measured FRFs at each frequency.
    admittance, fixed : mapping
        Per material / per patch, a constant admittance (m/(Pa·s)) or a function
        of frequency (Hz) returning one.
    sound_speed, load_gain
        As in :meth:`ReducedCreFunctional.evaluate`.
    keep_corrections : bool
        Keep the correction directions (for enrichment).
    """
    freqs = np.atleast_1d(np.asarray(freqs, dtype=float))
    meas_all = np.asarray(measured, dtype=complex).reshape(len(freqs), functional.n_loads, -1)
    rows = [
        _certify_one(
            functional,
            f,
            meas_all[i],
            _at(admittance, f),
            _at(fixed or {}, f),
            sound_speed,
            load_gain,
            keep_corrections,
        )  # fmt: skip
        for i, f in enumerate(freqs)
    ]
    cert = Certificate(
        freqs=freqs,
        basis_size=functional.basis.size,
        e2=np.array([r[0] for r in rows]),
        e2_error=np.array([r[1] for r in rows]),
        pressure_error=np.array([r[2] for r in rows]),
        forward_residual=np.array([r[3] for r in rows]),
        adjoint_residual=np.array([r[4] for r in rows]),
    )
    if keep_corrections:
        cert.corrections = {float(f): r[5] for f, r in zip(freqs, rows, strict=True)}
    return cert


def _at(params: Mapping[str, Parameter], f: float) -> dict[str, complex]:
    return {k: complex(v(f)) if callable(v) else complex(v) for k, v in params.items()}


def _certify_one(fn, frequency, meas, admittance, fixed, sound_speed, load_gain, keep):
    model, basis = fn.model, fn.basis
    meas = fn._check_measured(frequency, meas)
    a = fn.admittance_vector(admittance, fixed)
    fn._check_patches(a)
    c = complex(model.fluid.sound_speed if sound_speed is None else sound_speed)
    rho = model.fluid.density
    gain = np.ones(fn.n_loads) if load_gain is None else np.asarray(load_gain, complex)
    ops = fn.operators
    out = solve_path_c(ops, frequency, a, c, rho, gain, meas, fn.beta, fn.weights)
    omega = out["omega"]
    nl = fn.n_loads

    # Full-order residuals of the forward and (conjugated) adjoint equations.
    coef = np.hstack([out["x0"], out["g_plain"]])
    fields = basis.vectors @ coef.real + 1j * (basis.vectors @ coef.imag)
    zf = basis._k.combine(basis._m0, 1.0, -((omega / c) ** 2)) @ fields
    for m in np.flatnonzero(a):
        zf += (1j * omega * rho * a[m]) * (basis._bm[model.patch_names[m]] @ fields)
    loads = np.stack([basis._loads[p] for p in model.patch_names], axis=1) @ fn.velocities.T
    rhs = np.hstack([(1j * omega * rho) * loads * gain, fn._pi.T.toarray()])
    resid = zf - rhs
    rel = np.linalg.norm(resid, axis=0) / np.maximum(np.linalg.norm(rhs, axis=0), 1e-300)

    # Hierarchical estimate in span(V, E).
    corr = basis.solver.solve(resid)
    # E is (K − σM₀)-orthogonal to V already (Galerkin: R ⟂ V), so one pass of
    # M₀-orthogonalization conditions span(V, E) well; enrichment, which keeps
    # these directions, orthonormalizes them again in full (ReducedBasis.add).
    w = m_orthonormalize(basis.vectors, np.hstack([corr.real, corr.imag]), basis._m0, passes=1)
    plus = _enlarged(fn, ops, w, a)
    out_p = solve_path_c(plus, frequency, a, c, rho, gain, meas, fn.beta, fn.weights)
    e2, e2p = out["e2"].sum(), out_p["e2"].sum()
    e2_err = abs(e2p - e2) / max(abs(e2p), 1e-300)
    dp = np.linalg.norm(out_p["p0"] - out["p0"], axis=0)
    p_err = float(np.max(dp / np.maximum(np.linalg.norm(out_p["p0"], axis=0), 1e-300)))
    return e2, e2_err, p_err, float(rel[:nl].max()), float(rel[nl:].max()), (w if keep else None)


def _enlarged(fn, ops: ReducedOperators, w: np.ndarray, a: np.ndarray) -> ReducedOperators:
    """The functional's reduced operators on ``[V, W]`` (only those this evaluation uses)."""
    basis, names = fn.basis, fn.model.patch_names
    v = basis.vectors

    def grow(old, op, rows=None):
        return grown(old, op, v, w, rows)

    # Boundary masses are small sparse matrices: summed, not put on the pattern.
    lr = [names[m] for m in range(len(names)) if fn.less_reliable[m]]
    terms = [basis._bm[p] for p in lr]
    bl = sum(terms[1:], terms[0]) if terms else sp.csc_matrix(basis._m0.shape)
    bl_rows = np.unique(np.concatenate([basis.boundary_rows(p) for p in lr])) if lr else None
    loads = np.stack([basis._loads[p] for p in names], axis=1) @ fn.velocities.T
    return ReducedOperators(
        stiffness=grow(ops.stiffness, basis._k),
        mass=grow(ops.mass, basis._m0),
        boundary_mass={
            int(m): grow(
                ops.boundary_mass[int(m)], basis._bm[names[m]], basis.boundary_rows(names[m])
            )
            for m in np.flatnonzero(a)
        },  # fmt: skip
        less_reliable=grow(ops.less_reliable, bl, bl_rows),
        unit_loads=np.vstack([ops.unit_loads, w.T @ loads]),
        sensors=np.hstack([ops.sensors, np.asarray(fn._pi @ w)]),
    )
