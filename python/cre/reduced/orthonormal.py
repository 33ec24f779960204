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

from cre.pattern_operator import PatternOperator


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
    w = np.array(vectors, dtype=np.float64, copy=True).reshape(mass.shape[0], -1)
    if w.shape[1] == 0:
        return w
    # Scale each candidate to unit M-norm first, so tol is relative per column.
    norms = np.sqrt(np.maximum(np.einsum("ij,ij->j", w, mass @ w), 0.0))
    keep = norms > 0
    w = w[:, keep] / norms[keep]
    for _ in range(passes):
        if basis is not None and basis.shape[1]:
            w -= basis @ (basis.T @ (mass @ w))
    gram = w.T @ (mass @ w)
    gram = 0.5 * (gram + gram.T)
    vals, vecs = np.linalg.eigh(gram)
    good = vals > tol**2
    if not good.any():
        return np.zeros((w.shape[0], 0))
    out = w @ (vecs[:, good] / np.sqrt(vals[good]))
    # One more pass: the Gram step loses orthogonality to the basis in
    # proportion to 1/sqrt(smallest kept eigenvalue).
    if passes > 1 and basis is not None and basis.shape[1]:
        out -= basis @ (basis.T @ (mass @ out))
    gram = out.T @ (mass @ out)
    chol = np.linalg.cholesky(0.5 * (gram + gram.T))
    return np.linalg.solve(chol, out.T).T
