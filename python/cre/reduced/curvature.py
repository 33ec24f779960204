"""The exact Hessian of the reduced ``e²`` in the materials' admittances.

The same forward-mode differentiation of the gradient as the core's
``cre::curvature`` (see there for the derivation), on the dense reduced
operators: with ``E = jωρ B_m`` and ``δa`` = 1 or ``j``,

- ``δx₀ = −δa Z_r⁻¹E x₀``, ``δG = −conj(δa) conj(Z_r⁻¹E Z_r⁻¹Π_rᵀ)``;
- ``δA = β(δGᴴB_L G + Gᴴ B_L δG)``, ``δy = A⁻¹(Π_r (−δx₀) − δA y)``;
- ``δλ = β(δG y + G δy)``, ``δx = Z_r⁻¹ B_L δλ − δa Z_r⁻¹E x``;
- ``δs_n = Σ_l δλ_lᴴ B_n x_l + (B_n λ_l)ᴴ δx_l``.

Two batched solves with the factor of the evaluation, no factorization.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg as sla

from cre.reduced.pathc import ReducedOperators, real_times


def reduced_hessian(
    ops: ReducedOperators, out: dict, groups: Sequence[tuple[int, ...]], rho: float, beta: float
) -> np.ndarray:
    """``∂²e²/∂(Re a, Im a)²`` for one admittance per group of patches.

    Parameters
    ----------
    ops : ReducedOperators
    out : ReducedSolution
        What :func:`cre.reduced.pathc.solve_path_c` returned at this point.
    groups : sequence of tuple of int
        Patch indices of each material (sorted).
    rho : float
        Density of the fluid, kg/m³.
    beta : float
        ``β = r/(1 − r)``.

    Returns
    -------
    ndarray, shape (2 M, 2 M)
        Rows and columns ordered ``Re a_0, Im a_0, Re a_1, …``.
    """
    factor, chol = out.factor, out.chol
    x0, x, lam, y = out.x0, out.x, out.lam, out.y
    g_plain = out.g_plain
    g = np.conj(g_plain)
    blg = out.blg
    nl, ns, nm = x.shape[1], g.shape[1], len(groups)
    wr = out.omega * rho
    masses = [ops.summed_boundary_mass(tuple(grp)) for grp in groups]

    # Z⁻¹E [x₀, x, Π_rᵀ-field] of every material in one solve.
    width = 2 * nl + ns
    fields = np.hstack([x0, x, g_plain])
    sol = factor.solve(1j * wr * np.hstack([real_times(b, fields) for b in masses]))
    bx = [real_times(b, x) for b in masses]
    blam = [real_times(b, lam) for b in masses]

    dlams, corrections = [], []
    for m in range(nm):
        block = sol[:, m * width : (m + 1) * width]
        u0, u1, ug = block[:, :nl], block[:, nl : 2 * nl], np.conj(block[:, 2 * nl :])
        t = ug.conj().T @ blg
        pu0 = ops.sensors @ u0
        for da in (1.0, 1j):
            d_a = -beta * (da * t + np.conj(da) * t.conj().T)
            dy = sla.cho_solve(chol, da * pu0 - d_a @ y, check_finite=False)
            dlams.append(beta * (g @ dy - np.conj(da) * (ug @ y)))
            corrections.append(da * u1)
    dlam = np.hstack(dlams)
    w = factor.solve(real_times(ops.less_reliable, dlam))

    hess = np.zeros((2 * nm, 2 * nm))
    for k in range(2 * nm):
        cols = slice(k * nl, (k + 1) * nl)
        dx = w[:, cols] - corrections[k]
        for q in range(nm):
            ds = np.sum(dlam[:, cols].conj() * bx[q]) + np.sum(blam[q].conj() * dx)
            hess[2 * q, k] = -2 * wr * ds.imag
            hess[2 * q + 1, k] = -2 * wr * ds.real
    return hess
