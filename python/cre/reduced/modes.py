"""Rigid-cavity modes ``K φ = λ M₀ φ`` below a cut-off, by shift-invert Lanczos.

``λ = k² = (ω/c)²`` (1/m²). The modes are M₀-orthonormal (``Φᵀ M₀ Φ = I``)
and include the constant pressure (``λ = 0``), which carries the
compressibility response at low frequency.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from cre.model import AcousticModel
from cre.reduced.shift import ShiftedSolver

#: Below this size the dense generalized eigensolver is faster and exact.
DENSE_LIMIT = 1500


def weyl_count(model: AcousticModel, wavenumber: float) -> float:
    """Expected number of Neumann modes with ``k ≤ wavenumber`` (1/m), Weyl's law.

    The leading volume term and the Neumann boundary term; the volume and
    the surface come from the operators (``1ᵀM₀1`` and ``Σ_m ∫_{Γ_m} 1``).
    """
    ones = np.ones(model.n_dofs)
    volume = float(ones @ (model.unit_mass() @ ones))
    surface = float(sum(model.boundary_load(p).sum() for p in model.patch_names))
    k = wavenumber
    if model.dim == 3:
        return volume * k**3 / (6 * math.pi**2) + surface * k**2 / (16 * math.pi)
    return volume * k**2 / (4 * math.pi) + surface * k / (4 * math.pi)


def cavity_modes(
    model: AcousticModel,
    solver: ShiftedSolver,
    cutoff_wavenumber: float,
    min_modes: int = 6,
    tol: float = 1e-10,
) -> tuple[np.ndarray, np.ndarray]:
    """All modes with ``λ ≤ cutoff_wavenumber²``, and at least ``min_modes``.

    Parameters
    ----------
    model : AcousticModel
    solver : ShiftedSolver
        Factor of ``K − σM₀``; Lanczos runs on ``(K − σM₀)⁻¹ M₀``.
    cutoff_wavenumber : float
        1/m.
    min_modes : int
        Floor on the count, so a band below the first non-zero mode still
        gets the first few modes above it.
    tol : float
        Relative accuracy of the Ritz values requested from ARPACK.

    Returns
    -------
    eigenvalues : ndarray, shape (n_modes,)
        ``λ`` (1/m²), ascending.
    modes : ndarray, shape (n_dofs, n_modes)
        M₀-orthonormal.
    """
    n = model.n_dofs
    lam_cut = cutoff_wavenumber**2
    k_mat, m_mat = model.stiffness(), model.unit_mass()
    if n <= DENSE_LIMIT:
        vals, vecs = sla.eigh(k_mat.toarray(), m_mat.toarray())
        keep = max(int(np.searchsorted(vals, lam_cut, side="right")), min(min_modes, n))
        return vals[:keep], vecs[:, :keep]
    # Ask for ~25% more than Weyl's estimate (its boundary term is rough on
    # curved or re-entrant cavities); grow until the cut-off is passed.
    want = max(min_modes, int(1.25 * weyl_count(model, cutoff_wavenumber)) + 8)
    opinv = solver.inverse_operator()
    while True:
        want = min(want, n - 2)
        ncv = min(n - 1, max(2 * want + 1, want + 32))
        vals, vecs = spla.eigsh(
            k_mat, k=want, M=m_mat, sigma=solver.sigma, which="LM", OPinv=opinv,
            ncv=ncv, tol=tol,
        )  # fmt: skip
        order = np.argsort(vals)
        vals, vecs = vals[order], vecs[:, order]
        if vals[-1] > lam_cut or want >= n - 2:
            break
        want = int(1.5 * want) + 8
    keep = max(int(np.searchsorted(vals, lam_cut, side="right")), min_modes)
    return vals[:keep], vecs[:, :keep]
