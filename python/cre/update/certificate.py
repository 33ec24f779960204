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
close to ``Z⁻¹``.

The estimate needs the residuals of two fields per load only, not one per
sensor: ``e² = β dᴴ(W⁻¹ + βS)⁻¹d`` with ``d`` from the forward field and
``S = G_rᴴ B_L G_r``, whose first-order change ``yᴴ δS y`` sees the adjoint
fields only through the multiplier ``G_r y``; and a Galerkin solution is
linear in its right-hand side, so the re-solve improves ``G_r y`` along the
correction of its own residual. The forward sensor pressures need ``x₀``.
:func:`residual_directions` gives the corrections of every field, which is
what :func:`cre.update.enrich` adds to the basis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from cre.reduced.basis import extended, grown
from cre.reduced.curvature import reduced_hessian
from cre.reduced.functional import ReducedCreFunctional, admittance_gradient
from cre.reduced.orthonormal import m_orthonormalize_blocks
from cre.reduced.pathc import ReducedOperators, ReducedSolution, solve_path_c
from cre.update.operating_point import OperatingPoint
from cre.update.stage1 import admittance_uncertainty

#: Default accuracy a certified basis must reach: relative error of ``e²`` and
#: of the forward sensor pressures. ``e²`` is compared with the noise floor, so
#: 1 % of it does not move a fit; pressures feed the FRF checks directly.
E2_TOLERANCE = 0.01
PRESSURE_TOLERANCE = 1e-3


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
        ``max_l ‖Zᴴ V λ_l − βΠᵀ y_l‖ / ‖βΠᵀ y_l‖`` for the multiplier
        ``λ_l = βG_r y_l`` of each load (the adjoint combination ``e²`` sees).
    admittance_shift : ndarray, shape (n_freqs, n_materials), complex
        Estimated move of the admittances that minimize ``e²`` (m/(Pa·s)), per
        material in the functional's order, when the basis is completed:
        ``δa = −H₊⁻¹ (g₊ − g)`` with ``g`` and ``g₊`` the gradients of ``e²``
        in ``(Re a, Im a)`` on ``V`` and on ``[V, W]``, and ``H₊`` the Hessian
        on ``[V, W]``. At a stage-1 result (``g = 0``) it estimates the error
        the basis leaves in the stage-1 admittances. NaN for every material
        at a frequency where one carries no admittance (the Hessian couples
        them) or the Hessian is singular.
    uncertainty_shift : ndarray, shape (n_freqs, n_materials), complex
        Estimated change of the stage-1 uncertainties (m/(Pa·s), real and
        imaginary parts as in :attr:`cre.update.Stage1Point.uncertainty`) when
        the basis is completed: the uncertainty from the Hessian and ``e²`` on
        ``[V, W]`` at the estimated full-order minimizer ``a + δa``, minus that
        on ``V`` at the state. Stage 2
        weights its residuals by these, so their error moves the fitted
        parameters too. NaN where ``admittance_shift`` is.
    """

    freqs: np.ndarray
    basis_size: int
    e2: np.ndarray
    e2_error: np.ndarray
    pressure_error: np.ndarray
    forward_residual: np.ndarray
    adjoint_residual: np.ndarray
    admittance_shift: np.ndarray
    uncertainty_shift: np.ndarray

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


def certify(functional: ReducedCreFunctional, point: OperatingPoint) -> Certificate:
    """Residuals and estimated errors of the reduced CRE at each frequency.

    Parameters
    ----------
    functional : ReducedCreFunctional
    point : OperatingPoint
        The frequencies (Hz), the measured FRFs there, and the state: per
        material and per patch a constant admittance (m/(Pa·s)) or a function
        of frequency, the sound speed and load gains as in
        :meth:`ReducedCreFunctional.evaluate`.
    """
    freqs, states = point.freqs, _states(functional, point)
    # The work over the full-order dofs is batched over the frequencies: one
    # pass over the basis vectors, one wide sparse product and few shifted
    # solves serve them all; only the small reduced algebra is per frequency.
    residuals, widths = _residuals(functional, states)
    corrections = _corrections(functional.basis.solver, residuals, widths)
    del residuals
    # E is (K − σM₀)-orthogonal to V already (Galerkin: R ⟂ V), so one pass of
    # M₀-orthogonalization conditions span(V, E) well.
    basis = functional.basis
    w, mw, kept = m_orthonormalize_blocks(
        basis.vectors, corrections, widths, basis.unit_mass, passes=1
    )
    del corrections
    projected = _projected(functional, states, w, mw, kept)
    del w, mw
    rows = [_estimate(functional, st, proj) for st, proj in zip(states, projected, strict=True)]
    return Certificate(
        freqs=freqs,
        basis_size=functional.basis.size,
        e2=np.array([r.e2 for r in rows]),
        e2_error=np.array([r.e2_error for r in rows]),
        pressure_error=np.array([r.pressure_error for r in rows]),
        forward_residual=np.array([r.forward_residual for r in rows]),
        adjoint_residual=np.array([r.adjoint_residual for r in rows]),
        admittance_shift=np.array([r.admittance_shift for r in rows]).reshape(len(freqs), -1),
        uncertainty_shift=np.array([r.uncertainty_shift for r in rows]).reshape(len(freqs), -1),
    )


def residual_directions(
    functional: ReducedCreFunctional, point: OperatingPoint
) -> dict[float, np.ndarray]:
    """The directions that enrich the basis at each frequency: ``(K − σM₀)⁻¹ R``.

    ``R`` holds the residuals of the forward field of every load and of the
    adjoint field of every sensor (real and imaginary parts), so that the
    enriched basis serves the whole neighbourhood of this state, not only the
    multiplier ``e²`` depends on here. Arguments as in :func:`certify`.
    Returns, per frequency (Hz), the real directions (N × 2(n_loads + n_sensors)),
    not orthonormalized.
    """
    freqs, states = point.freqs, _states(functional, point)
    residuals, widths = _residuals(functional, states, all_adjoints=True)
    corrections = _corrections(functional.basis.solver, residuals, widths)
    starts = np.cumsum([0, *widths])
    return {float(f): corrections[:, starts[i] : starts[i + 1]] for i, f in enumerate(freqs)}


def _states(functional, point: OperatingPoint) -> list[_ReducedState]:
    """The reduced solution at each frequency of ``point``."""
    meas_all = point.measured_by_load(functional.n_loads)
    return [
        _reduced_state(
            functional,
            f,
            meas_all[i],
            point.admittance_at(f),
            point.fixed_at(f),
            point.sound_speed,
            point.load_gain,
        )
        for i, f in enumerate(point.freqs)
    ]


@dataclass
class _ReducedState:
    """One frequency's reduced solution."""

    frequency: float
    meas: np.ndarray
    admittance: np.ndarray
    sound_speed: complex
    gain: np.ndarray
    solution: ReducedSolution
    relative_residual: np.ndarray | None = None
    #: Point admittances (the functional's holes): positions (n, dim), Y (n,).
    points: tuple[np.ndarray, np.ndarray] | None = None
    #: Their rows N(x_k)[V W] on the completed basis (see _projected).
    extended_rows: np.ndarray | None = None

    def point_terms(self, rows: np.ndarray):
        """``(rows, Y)`` for :func:`solve_path_c`, or None without points."""
        return None if self.points is None else (rows, self.points[1])


def _reduced_state(fn, frequency, meas, admittance, fixed, sound_speed, load_gain):
    model = fn.model
    meas, load_gain = fn.levelled(frequency, fn.checked_measured(frequency, meas), load_gain)
    fixed, positions, y = fn.opening_terms(frequency, fixed, None, None)
    a = fn.admittance_vector(admittance, fixed)
    fn.check_patches(a)
    c = complex(model.fluid.wave_speed if sound_speed is None else sound_speed)
    rho = model.fluid.density
    gain = np.ones(fn.n_loads) if load_gain is None else np.asarray(load_gain, complex)
    weights = fn.measurement_weights(frequency)
    points = None if positions is None else (positions, y)
    terms = None if points is None else (fn.point_rows_r(positions), y)
    out = solve_path_c(
        fn.operators,
        frequency,
        a,
        c,
        rho,
        gain,
        meas,
        fn.beta,
        weights,
        fn.dense_solver,
        free_gain=fn.free_gain,
        points=terms,
    )
    # A free gain is fitted once, here: the certificate's other solves keep it.
    return _ReducedState(frequency, meas, a, c, gain * out.gain, out, points=points)


def _residuals(fn, states: list[_ReducedState], all_adjoints: bool = False):
    """Full-order residuals of the forward and (conjugated) adjoint equations.

    Per frequency ``R = Z V [x₀, G_r ȳ] − [F, Πᵀȳ]``: the forward fields and
    the adjoint combination of each load that ``e²`` depends on (the
    multiplier ``λ = βG_r y``, conjugated); with ``all_adjoints`` every
    sensor's adjoint field ``G_r`` instead. One product of the basis with every
    frequency's coefficients and one product of ``K``, ``M₀`` and each loaded
    patch's ``B_m`` with every field; sets each state's
    ``relative_residual``. Returns the real blocks ``[Re R, Im R]`` of the
    frequencies side by side (the shifted factor is real) and their widths.
    """
    model, basis = fn.model, fn.basis
    rho = model.fluid.density
    pi_t = fn.sensor_matrix.T.tocsr()
    pi_dense = pi_t.toarray() if all_adjoints else None

    def adjoint(st):
        g, y = st.solution.g_plain, st.solution.y
        return (g, pi_dense) if all_adjoints else (g @ y.conj(), pi_t @ y.conj())

    adjoints = [adjoint(st) for st in states]
    coef = np.hstack(
        [np.hstack([st.solution.x0, g]) for st, (g, _) in zip(states, adjoints, strict=True)]
    )
    fields = basis.vectors @ coef.real + 1j * (basis.vectors @ coef.imag)
    k_fields, m_fields = basis.stiffness @ fields, basis.unit_mass @ fields
    loaded = sorted({int(m) for st in states for m in np.flatnonzero(st.admittance)})
    b_fields = {m: basis.boundary_mass(model.patch_names[m]) @ fields for m in loaded}
    n_dofs = fields.shape[0]
    del fields
    loads = fn.full_unit_loads
    widths = [fn.n_loads + g.shape[1] for g, _ in adjoints]
    out = np.empty((n_dofs, 2 * sum(widths)))
    start = 0
    for st, (_, pi_rhs), width in zip(states, adjoints, widths, strict=True):
        omega, a = st.solution.omega, st.admittance
        cols = slice(start, start + width)
        zf = k_fields[:, cols] - (omega / st.sound_speed) ** 2 * m_fields[:, cols]
        for m in np.flatnonzero(a):
            zf += (1j * omega * rho * a[m]) * b_fields[int(m)][:, cols]
        if st.points is not None:
            # jωρ Y_k n_k (n_kᵀ P): rank one per hole, from the fields' values there.
            # The values at the holes, n_k(V c) = (n_k V) c, from the reduced rows.
            at = fn.point_rows_r(st.points[0]) @ coef[:, cols]
            rows = fn.model.sensor_operator(st.points[0], what="hole")
            zf += rows.T @ ((1j * omega * rho) * st.points[1][:, None] * at)
        rhs = np.hstack([(1j * omega * rho) * loads * st.gain, pi_rhs])
        resid = zf - rhs
        st.relative_residual = np.linalg.norm(resid, axis=0) / np.maximum(
            np.linalg.norm(rhs, axis=0), 1e-300
        )
        out[:, 2 * start : 2 * start + width] = resid.real
        out[:, 2 * start + width : 2 * (start + width)] = resid.imag
        start += width
    return out, [2 * w for w in widths]


#: Real columns per shifted solve of the certificate: the solves of all
#: frequencies go in as few blocks as this allows (a block of 312 columns
#: costs 5.2 ms per column at 59k dofs, one frequency's 26 columns 9.4 ms),
#: while the block stays a few hundred MB.
_SOLVE_COLUMNS = 320


def _corrections(solver, residuals: np.ndarray, widths: list[int]) -> np.ndarray:
    """``(K − σM₀)⁻¹ R`` for the frequencies' blocks side by side, solved in batches."""
    out = np.empty_like(residuals)
    starts = np.cumsum([0, *widths])
    lo = 0
    for i in range(len(widths)):
        # Close the batch before this block would overflow it.
        last = i + 1 == len(widths)
        if last or starts[i + 2] - starts[lo] > _SOLVE_COLUMNS:
            cols = slice(starts[lo], starts[i + 1])
            out[:, cols] = solver.solve(residuals[:, cols])
            lo = i + 1
    return out


@dataclass
class _Estimate:
    """One frequency's row of the :class:`Certificate` (the attributes of the same name)."""

    e2: float
    e2_error: float
    pressure_error: float
    forward_residual: float
    adjoint_residual: float
    admittance_shift: np.ndarray
    uncertainty_shift: np.ndarray


def _estimate(fn, state: _ReducedState, ops: ReducedOperators) -> _Estimate:
    """The hierarchical estimate: the reduced CRE re-solved on ``[V, W]``."""
    out, a = state.solution, state.admittance
    rho, nl = fn.model.fluid.density, fn.n_loads
    out_p = solve_path_c(
        ops,
        state.frequency,
        a,
        state.sound_speed,
        rho,
        state.gain,
        state.meas,
        fn.beta,
        fn.measurement_weights(state.frequency),
        fn.dense_solver,
        points=state.point_terms(state.extended_rows),
    )
    e2, e2p = out.e2.sum(), out_p.e2.sum()
    dp = np.linalg.norm(out_p.p0 - out.p0, axis=0)
    rel = state.relative_residual
    shift = _minimizer_shift(fn, out, fn.operators, out_p, ops)
    return _Estimate(
        e2=e2,
        e2_error=abs(e2p - e2) / max(abs(e2p), 1e-300),
        pressure_error=float(np.max(dp / np.maximum(np.linalg.norm(out_p.p0, axis=0), 1e-300))),
        forward_residual=float(rel[:nl].max()),
        adjoint_residual=float(rel[nl:].max()),
        admittance_shift=shift,
        uncertainty_shift=_uncertainty_shift(fn, state, ops, shift),
    )


def _minimizer_shift(fn, out, ops, out_p, ops_p) -> np.ndarray:
    """``δa = −H₊⁻¹ (g₊ − g)`` per material (see :class:`Certificate`).

    One Newton step on the completed basis from the state: the first-order
    move of the minimizer of ``e²`` that the missing directions cause. The
    difference of the gradients, not ``g₊`` alone, so that the estimate
    measures the basis and not the distance of the state from a minimum.
    """
    groups = [tuple(g) for g in fn.material_groups()]
    if any(m not in ops_p.boundary_mass for g in groups for m in g):
        return np.full(len(groups), np.nan + 0j)
    rho = fn.model.fluid.density
    hess = reduced_hessian(ops_p, out_p, groups, rho, fn.beta)
    delta = _material_gradient(out_p, ops_p, groups, rho) - _material_gradient(
        out, ops, groups, rho
    )
    try:
        step = -np.linalg.solve(hess, delta)
    except np.linalg.LinAlgError:
        return np.full(len(groups), np.nan + 0j)
    return step[0::2] + 1j * step[1::2]


def _uncertainty_shift(fn, state: _ReducedState, ops_p: ReducedOperators, shift) -> np.ndarray:
    """The stage-1 uncertainties on ``[V, W]`` at the estimated full-order minimizer
    ``a + δa``, minus those on ``V`` at the state (see :class:`Certificate`).

    At ``a + δa``, not at ``a``: the curvature of ``e²`` changes with the
    admittance, and on the 2D cabin that change was as large as the basis'
    own (estimates within 0.35–2.8 of the measured change at ``a``).
    """
    groups = [list(g) for g in fn.material_groups()]
    if not np.all(np.isfinite(shift)):
        return np.full(len(groups), np.nan + 0j)
    rho = fn.model.fluid.density
    moved = np.array(state.admittance, dtype=complex)
    for g, da in zip(groups, shift, strict=True):
        moved[g] += da
    weights = fn.measurement_weights(state.frequency)
    out_q = solve_path_c(
        ops_p,
        state.frequency,
        moved,
        state.sound_speed,
        rho,
        state.gain,
        state.meas,
        fn.beta,
        weights,
        fn.dense_solver,
        points=state.point_terms(state.extended_rows),
    )
    d = _stage1_uncertainty(fn, ops_p, out_q) - _stage1_uncertainty(
        fn, fn.operators, state.solution
    )
    return d[0::2] + 1j * d[1::2]


def _stage1_uncertainty(fn, ops: ReducedOperators, out: dict) -> np.ndarray:
    """Stage 1's uncertainties (m/(Pa·s), ``Re, Im`` per material in turn) from the
    Hessian of ``e²`` on ``ops`` at the solution ``out``, as stage 1 computes them."""
    groups = [tuple(g) for g in fn.material_groups()]
    hess = reduced_hessian(ops, out, groups, fn.model.fluid.density, fn.beta)
    return admittance_uncertainty(hess, float(out.e2.sum()), fn)


def _material_gradient(out, ops, groups, rho) -> np.ndarray:
    """``∂e²/∂(Re a, Im a)`` of every material, side by side."""
    wr = out.omega * rho
    return np.concatenate(
        [admittance_gradient(ops.summed_boundary_mass(g), out.lam, out.x, wr) for g in groups]
    )


def _projected(
    fn, states: list[_ReducedState], w_all: np.ndarray, mw_all: np.ndarray, kept: list[int]
) -> list[ReducedOperators]:
    """The functional's reduced operators on ``[V, W_f]`` for every frequency's ``W_f``.

    ``W_f`` is the ``f``-th group of ``kept[f]`` columns of ``w_all`` (and
    ``M₀ W_f`` of ``mw_all``). Only the operators the frequency's evaluation
    uses (the patches it loads). The cross terms with ``V`` of all
    frequencies come from one product with ``K`` and one pass over ``V``;
    the boundary masses are small sparse matrices, taken over their patch's
    rows only.
    """
    basis, names, ops = fn.basis, fn.model.patch_names, fn.operators
    v = basis.vectors
    kw_all = basis.stiffness @ w_all
    vk_all, vm_all = v.T @ kw_all, v.T @ mw_all
    lr = [names[m] for m in range(len(names)) if fn.less_reliable[m]]
    terms = [basis.boundary_mass(p) for p in lr]
    bl = sum(terms[1:], terms[0]) if terms else sp.csc_matrix(basis.unit_mass.shape)
    bl_rows = np.unique(np.concatenate([basis.boundary_rows(p) for p in lr])) if lr else None
    loads = fn.full_unit_loads
    out, start = [], 0
    for st, k in zip(states, kept, strict=True):
        cols = slice(start, start + k)
        start = cols.stop
        w = w_all[:, cols]
        if st.points is not None:
            # N(x_k)[V W]: the rows of the holes on the completed basis.
            rows = fn.model.sensor_operator(st.points[0], what="hole")
            st.extended_rows = np.hstack([fn.point_rows_r(st.points[0]), np.asarray(rows @ w)])
        out.append(
            ReducedOperators(
                stiffness=extended(ops.stiffness, vk_all[:, cols], w.T @ kw_all[:, cols]),
                mass=extended(ops.mass, vm_all[:, cols], w.T @ mw_all[:, cols]),
                boundary_mass={
                    m: grown(
                        ops.boundary_mass[m],
                        basis.boundary_mass(names[m]),
                        v,
                        w,
                        basis.boundary_rows(names[m]),
                    )
                    for m in map(int, np.flatnonzero(st.admittance))
                },
                less_reliable=grown(ops.less_reliable, bl, v, w, bl_rows),
                unit_loads=np.vstack([ops.unit_loads, w.T @ loads]),
                sensors=np.hstack([ops.sensors, np.asarray(fn.sensor_matrix @ w)]),
            )
        )
    return out
