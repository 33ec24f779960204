"""Where a hole is: ``Σ_f e²`` of a hole at many candidate points and areas at once.

A hole at ``x₀`` adds the rank-one term ``α n nᵀ`` to ``Z`` (``n = N(x₀)``,
``α = jωρ Y``), so with ``u = Z⁻¹n`` and ``c = α/(1 + α nᵀu)`` (Sherman–Morrison)

    Z'⁻¹ = Z⁻¹ − c u uᵀ,
    p₀'  = p₀ − c (Πu)(nᵀX₀),              X₀ = Z⁻¹F, the forward fields
    G_p' = G_p − c u (Πu)ᵀ,                G_p = Z⁻¹Πᵀ, the adjoint fields
    T'   = T − c w qᵀ − c̄ q̄ wᴴ + |c|² (uᴴB_L u) q̄ qᵀ,

with ``q = Πu = G_pᵀ n``, ``w = G_pᴴ B_L u`` and ``T = G_pᴴ B_L G_p``, whose
conjugate is the ``S`` of path (C) (theory §4). So one factorization of
``Z`` per frequency and one solve per candidate point give ``e²`` of every
candidate at every area by ``n_sensors × n_sensors`` algebra: the area
search costs nothing more, and a scan of a patch costs about one CRE
evaluation per candidate point. The result is the exact CRE of the state
with the hole (the tests compare it with the functional's).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from cre.admittance.hole import hole_admittance
from cre.diagnosis.problem import ModelState, Problem

#: Bytes of right-hand sides solved at once: more candidates are solved in
#: several passes (each its own factorization per frequency).
_MAX_BLOCK_BYTES = 256 * 2**20


def _less_reliable_mass(problem: Problem) -> sp.csr_matrix:
    """``B_L`` of the problem's functional (cached)."""
    key = ("scan: B_L",)
    if key not in problem.cache:
        fx, model = problem.functional, problem.model
        b = sp.csr_matrix((model.n_dofs, model.n_dofs))
        for m, name in enumerate(model.patch_names):
            if fx.less_reliable[m]:
                b = b + model.boundary_mass(name)
        problem.cache[key] = sp.csr_matrix(b)
    return problem.cache[key]


def scan_holes(
    problem: Problem, state: ModelState, points: np.ndarray, areas: np.ndarray, length: float
) -> np.ndarray:
    """``Σ_f e²`` of ``state`` with one more hole at each point and of each area.

    Parameters
    ----------
    problem : Problem
        Its functional's full-order operators are used (a reduced
        functional's too: the scan needs no basis).
    state : ModelState
    points : array_like, shape (n_points, dim)
        Candidate positions on the walls, m.
    areas : array_like, shape (n_areas,)
        Hole areas, m².
    length : float or array_like, shape (n_points,)
        Wall thickness at the hole, m (one per point: the points of several
        patches are scanned in one solve).

    Returns
    -------
    ndarray, shape (n_points, n_areas)
    """
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    areas = np.atleast_1d(np.asarray(areas, dtype=float))
    length = np.broadcast_to(np.asarray(length, dtype=float), (len(pts),))
    n = problem.model.n_dofs
    fx = problem.functional
    cols = fx.n_loads + fx.n_sensors
    per_block = max(1, int(_MAX_BLOCK_BYTES // (16 * n)) - cols)
    out = np.zeros((len(pts), len(areas)))
    for start in range(0, len(pts), per_block):
        block = slice(start, start + per_block)
        for i in range(len(problem.freqs)):
            out[block] += _scan_frequency(problem, state, i, pts[block], areas, length[block])
    return out


def _scan_frequency(problem, state, i, pts, areas, length) -> np.ndarray:
    """``e²`` at the ``i``-th frequency for every point and area, (n_points, n_areas)."""
    fx, model = problem.functional, problem.model
    f = float(problem.freqs[i])
    omega, rho = 2 * np.pi * f, model.fluid.density
    meas = fx.checked_measured(f, problem.measured[i])
    meas, gain = fx.levelled(f, meas, state.load_gain[i])
    weights = fx.measurement_weights(f)
    free = [bool(g) for g in fx.free_gain] if any(fx.free_gain) else []
    nl, ns = fx.n_loads, fx.n_sensors
    loads = (1j * omega * rho) * (fx.loads * gain[:, None]).T
    pi = fx.sensor_matrix
    rows = model.sensor_operator(pts, what="hole")
    rhs = np.hstack([loads, pi.T.toarray(), rows.T.toarray()])
    admittance = dict(zip(model.patch_names, state.admittance[i], strict=True))
    x = model.solve(
        f, rhs, admittance, sound_speed=state.sound_speed[i], **problem.point_arguments(i, state)
    )
    x0, gp, u = x[:, :nl], x[:, nl : nl + ns], x[:, nl + ns :]
    b_l = _less_reliable_mass(problem)
    bu, bgp = b_l @ u, b_l @ gp
    p0 = pi @ x0  # (ns, nl)
    t = gp.conj().T @ bgp  # (ns, ns)
    gamma = np.asarray(rows.multiply(u.T).sum(axis=1)).ravel()  # nᵀZ⁻¹n per point
    q = np.asarray(rows @ gp)  # (k, ns)
    nx0 = np.asarray(rows @ x0)  # (k, nl)
    w = (gp.conj().T @ bu).T  # (k, ns)
    beta_u = np.real(np.sum(u.conj() * bu, axis=0))  # (k,)
    # (k, a): each point's wall thickness (one value per patch scanned).
    thick = np.unique(length)
    y = np.stack([hole_admittance(np.array([f]), areas, t, model.fluid) for t in thick])
    alpha = 1j * omega * rho * state.density_ratio[i] * y[np.searchsorted(thick, length)]
    c = alpha / (1.0 + alpha * gamma[:, None])  # (k, a)
    # p0' (k, a, ns, nl) and T' (k, a, ns, ns)
    p0n = p0[None, None] - c[..., None, None] * (q[:, None, :, None] * nx0[:, None, None, :])
    cw_q = c[..., None, None] * (w[:, None, :, None] * q[:, None, None, :])
    tn = (
        t[None, None]
        - cw_q
        - np.conj(np.swapaxes(cw_q, -1, -2))
        + (np.abs(c) ** 2 * beta_u[:, None])[..., None, None]
        * (q.conj()[:, None, :, None] * q[:, None, None, :])
    )
    s_new = np.conj(tn)
    beta = fx.beta
    a_mat = np.diag(1.0 / weights)[None, None] + 0.5 * beta * (
        s_new + np.conj(np.swapaxes(s_new, -1, -2))
    )
    m = meas.T  # (ns, nl)
    g = np.ones(p0n.shape[:2] + (nl,), dtype=complex)
    if free:
        u0 = np.linalg.solve(a_mat, p0n)  # A⁻¹ p0 (k, a, ns, nl)
        num = np.einsum("kasl,sl->kal", u0.conj(), m)
        den = np.real(np.einsum("kasl,kasl->kal", p0n.conj(), u0))
        for load, is_free in enumerate(free):
            if is_free:
                g[..., load] = num[..., load] / den[..., load]
    d = m[None, None] - p0n * g[..., None, :]
    yv = np.linalg.solve(a_mat, d)
    return beta * np.real(np.einsum("kasl,kasl->ka", d.conj(), yv))
