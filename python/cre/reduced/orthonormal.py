"""M-orthonormalization with deflation of near-dependent vectors.

New directions are orthogonalized against the basis twice (classical
Gram–Schmidt applied twice is as stable as modified Gram–Schmidt and works on
blocks), then made orthonormal among themselves through the eigen-decomposition
of their Gram matrix: directions whose remaining M-norm is below ``tol`` times
their original norm carry no new information and are dropped instead of being
amplified into noise.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg import solve_triangular

from cre.fem.pattern_operator import PatternOperator


def m_orthonormalize(
    basis: np.ndarray | None,
    vectors: np.ndarray,
    mass: sp.spmatrix | PatternOperator,
    tol: float = 1e-6,
    passes: int = 2,
) -> np.ndarray:
    """The part of ``vectors`` M-orthogonal to ``basis``, M-orthonormal, deflated.

    Parameters
    ----------
    basis : ndarray, shape (n, r), or None
        Columns already M-orthonormal (``Vᵀ M V = I``).
    vectors : ndarray, shape (n, k)
        Real candidate directions.
    mass : sparse matrix or PatternOperator, shape (n, n)
        Symmetric positive definite inner product ``M``.
    tol : float
        Relative M-norm below which a direction counts as dependent.
    passes : int
        Gram–Schmidt passes against ``basis`` before the Gram step (and one
        after it when more than one). Two keep the result orthogonal to
        ``basis`` to rounding; one is enough for directions that are nearly
        orthogonal to it already and are not kept (the certificate's).

    Returns
    -------
    ndarray, shape (n, k')
        ``k' ≤ k`` new M-orthonormal columns, M-orthogonal to ``basis``.
    """
    vectors = np.asarray(vectors).reshape(mass.shape[0], -1)
    return m_orthonormalize_blocks(basis, vectors, [vectors.shape[1]], mass, tol, passes)[0]


def m_orthonormalize_blocks(
    basis: np.ndarray | None,
    vectors: np.ndarray,
    widths: list[int],
    mass: sp.spmatrix | PatternOperator,
    tol: float = 1e-6,
    passes: int = 2,
) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """:func:`m_orthonormalize` of several independent blocks side by side, with ``M W``.

    ``vectors`` holds the blocks' columns one after another, ``widths[i]``
    columns for block ``i``. Each block is made M-orthogonal to ``basis`` and
    M-orthonormal within itself (not against the other blocks). The products
    with ``M`` and with ``basis`` are made once for all blocks — one pass over
    ``basis`` and one wide sparse product instead of one per block — and
    ``M W`` is returned because the caller usually needs it next.

    Returns
    -------
    w, mw : ndarray, shape (n, Σ k'_i)
        The blocks' new columns side by side, and ``M`` times them.
    kept : list of int
        ``k'_i ≤ widths[i]``, the columns each block kept.
    """
    w = np.array(vectors, dtype=np.float64, copy=True).reshape(mass.shape[0], -1)
    n = w.shape[0]
    if w.shape[1] == 0:
        return w, w.copy(), [0 for _ in widths]
    # Scale each candidate to unit M-norm first, so tol is relative per column;
    # a zero column stays zero and the Gram step drops it.
    mw = mass @ w
    norms = np.sqrt(np.maximum(np.einsum("ij,ij->j", w, mw), 0.0))
    scale = np.divide(1.0, norms, out=np.zeros_like(norms), where=norms > 0)
    w *= scale
    mw *= scale
    has_basis = basis is not None and basis.shape[1] > 0
    for _ in range(passes if has_basis else 0):
        w -= basis @ (basis.T @ mw)
        mw = mass @ w
    out_w, out_mw = np.empty((n, w.shape[1])), np.empty((n, w.shape[1]))
    kept, end = [], 0
    for lo, hi in zip(np.cumsum([0, *widths[:-1]]), np.cumsum(widths), strict=True):
        wb, mwb = w[:, lo:hi], mw[:, lo:hi]
        gram = wb.T @ mwb
        vals, vecs = np.linalg.eigh(0.5 * (gram + gram.T))
        good = vals > tol**2
        kept.append(int(good.sum()))
        if not good.any():
            continue
        t = vecs[:, good] / np.sqrt(vals[good])
        ob, mob = wb @ t, mwb @ t
        # One more pass: the Gram step loses orthogonality to the basis in
        # proportion to 1/sqrt(smallest kept eigenvalue).
        if passes > 1 and has_basis:
            ob -= basis @ (basis.T @ mob)
            mob = mass @ ob
        gram = ob.T @ mob
        chol = np.linalg.cholesky(0.5 * (gram + gram.T))
        # W = O L⁻ᵀ through the small explicit inverse: two n × k × k products
        # instead of a general solve with n right-hand sides (59k dofs, 26
        # columns: 5 ms against 33), and L is well conditioned (its Gram
        # matrix is the identity to rounding).
        inv_t = solve_triangular(chol, np.eye(chol.shape[0]), lower=True).T
        cols = slice(end, end + kept[-1])
        out_w[:, cols], out_mw[:, cols] = ob @ inv_t, mob @ inv_t
        end = cols.stop
    return out_w[:, :end], out_mw[:, :end], kept
