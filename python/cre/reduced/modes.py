"""Rigid-cavity modes ``K φ = λ M₀ φ`` below a cut-off, by shift-invert block Lanczos.

``λ = k² = (ω/c)²`` (1/m²). The modes are M₀-orthonormal (``Φᵀ M₀ Φ = I``)
and include the constant pressure (``λ = 0``), which carries the
compressibility response at low frequency.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from cre.fem.model import AcousticModel
from cre.reduced.orthonormal import m_orthonormalize
from cre.reduced.shift import ShiftedSolver

#: Below this size the dense generalized eigensolver is faster and exact.
DENSE_LIMIT = 1500

#: Block size of the Lanczos (see :func:`cavity_modes`).
BLOCK = 16


def cavity_modes(
    model: AcousticModel,
    solver: ShiftedSolver,
    cutoff_wavenumber: float,
    min_modes: int = 6,
    tol: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray]:
    """All modes with ``λ ≤ cutoff_wavenumber²``, and at least ``min_modes``.

    Parameters
    ----------
    model : AcousticModel
    solver : ShiftedSolver
        Factor of ``K − σM₀``; the Lanczos runs on ``(K − σM₀)⁻¹ M₀``.
    cutoff_wavenumber : float
        1/m.
    min_modes : int
        Floor on the count, so a band below the first non-zero mode still
        gets the first few modes above it.
    tol : float
        Convergence of a Ritz pair: the residual of the shift-inverted
        problem relative to its Ritz value. The modes serve as basis
        vectors (the reduced operators are exact projections whatever the
        vectors), and the eigenvalue error is of order ``tol²``, so 1e-6
        gives eigenvalues to about 1e-12.

    Returns
    -------
    eigenvalues : ndarray, shape (n_modes,)
        ``λ`` (1/m²), ascending.
    modes : ndarray, shape (n_dofs, n_modes)
        M₀-orthonormal.
    """
    n = model.n_dofs
    lam_cut = cutoff_wavenumber**2
    if n <= DENSE_LIMIT:
        vals, vecs = sla.eigh(model.stiffness().toarray(), model.unit_mass().toarray())
        keep = max(int(np.searchsorted(vals, lam_cut, side="right")), min(min_modes, n))
        return vals[:keep], vecs[:, :keep]
    # Measured on the 3D cabin (21k and 59k P2 dofs, ~80 modes): blocks of 16
    # beat 8, 12, 24, 32 and 48 (fewer vectors than larger blocks, cheaper
    # solves per vector than smaller ones), and resolve multiplicities to 16.
    return block_lanczos(model.unit_mass_operator(), solver, lam_cut, min_modes, tol, block=BLOCK)


def block_lanczos(
    mass,
    solver: ShiftedSolver,
    lam_cut: float,
    min_modes: int,
    tol: float,
    block: int,
    seed: int = 0,
    segment: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Shift-invert block Lanczos with full M₀-reorthogonalization.

    On ``T = (K − σM₀)⁻¹M₀``, self-adjoint in the M₀ inner product with
    eigenvalues ``θ = 1/(λ − σ)``, the Krylov blocks ``Q_j`` are kept
    M₀-orthonormal (classical Gram–Schmidt twice) and the projection
    ``H = QᵀM₀TQ`` is read off the orthogonalization coefficients. After
    each block the Ritz pairs ``(θ, Qy)`` have the residual
    ``‖R_{j+1} y_j‖`` (``y_j``: the last block of ``y``), which costs no
    operator product. Blocks make each solve a multi-right-hand-side solve,
    several times cheaper per vector than the single-vector solves of
    ARPACK's Lanczos, and the orthogonalization is matrix–matrix products.

    It stops when every Ritz pair below the cut-off and the first above it
    (which shows the cut-off is passed), and at least ``min_modes``, have
    converged. Ritz values approach the extreme eigenvalues from inside and
    a block of random starts resolves multiplicities up to the block size,
    so a converged pair above the cut-off leaves no mode below it missing
    except by an extraordinarily unlucky start.

    ``segment``: columns per storage segment of ``Q`` (default ``16 × block``).
    """
    n = mass.shape[0]
    sigma = solver.sigma
    rng = np.random.default_rng(seed)
    space = _Space(n, segment or 16 * block)
    x = m_orthonormalize(None, rng.standard_normal((n, block)), mass)
    mx = mass @ x  # M₀ times the newest block
    space.append(x, mx)
    first = 0  # first column of the newest block
    h = np.zeros((0, 0))
    while True:
        m = space.size
        y = solver.solve(mx)
        coef = space.inner(y)
        y -= space.combine(coef)
        again = space.inner(y)
        y -= space.combine(again)
        coef += again
        x_new, mx_new, r_new = _normalize_block(space, y, mass)
        b = m - first
        h = np.pad(h, ((0, b), (0, b)))
        # Column block j of H, and by symmetry its row block (the coefficient
        # against block j−1 there is R_jᵀ of the previous step).
        h[:, first:] = coef
        h[first:, :] = coef.T
        h[first:, first:] = 0.5 * (coef[first:] + coef[first:].T)
        theta, vecs = np.linalg.eigh(h)
        theta, vecs = theta[::-1], vecs[:, ::-1]
        resid = np.linalg.norm(r_new @ vecs[first:, :], axis=0)
        converged = resid <= tol * np.abs(theta)
        lam = sigma + 1.0 / theta
        below = np.flatnonzero(lam <= lam_cut)
        n_need = max(len(below) + 1, min_modes)
        if n_need <= m and converged[:n_need].all():
            keep = max(len(below), min_modes)
            return lam[:keep], space.combine(vecs[:, :keep])
        k = x_new.shape[1]
        if k == 0 or m + k > n - 1:
            raise RuntimeError(
                f"block Lanczos stopped at {m} vectors with {int(converged.sum())} converged "
                f"Ritz pairs, short of the modes below the cut-off ({len(below)} so far)"
            )
        first, mx = m, mx_new
        space.append(x_new, mx_new)


class _Space:
    """The Lanczos vectors ``Q`` and ``M₀Q``, stored in segments of ``width`` columns.

    A full space gets a new segment: one preallocated array grown by copying
    cost 1.1 s of page faults and copies at 59k dofs (two doublings), and
    appending by ``hstack`` would copy the whole space at every block.
    """

    def __init__(self, n: int, width: int):
        self.n, self.width, self.size = n, width, 0
        self._q: list[np.ndarray] = []
        self._mq: list[np.ndarray] = []

    def append(self, x: np.ndarray, mx: np.ndarray) -> None:
        done = 0
        while done < x.shape[1]:
            at = self.size - self.width * (len(self._q) - 1)
            if not self._q or at == self.width:
                self._q.append(np.empty((self.n, self.width)))
                self._mq.append(np.empty((self.n, self.width)))
                at = 0
            take = min(x.shape[1] - done, self.width - at)
            self._q[-1][:, at : at + take] = x[:, done : done + take]
            self._mq[-1][:, at : at + take] = mx[:, done : done + take]
            done += take
            self.size += take

    def _segments(self):
        for i, (q, mq) in enumerate(zip(self._q, self._mq, strict=True)):
            used = min(self.width, self.size - i * self.width)
            yield slice(i * self.width, i * self.width + used), q[:, :used], mq[:, :used]

    def inner(self, y: np.ndarray) -> np.ndarray:
        """``(M₀Q)ᵀ y``."""
        return np.vstack([mq.T @ y for _, _, mq in self._segments()])

    def combine(self, c: np.ndarray) -> np.ndarray:
        """``Q c``."""
        parts = (q @ c[rows] for rows, q, _ in self._segments())
        out = next(parts)
        for part in parts:
            out += part
        return out


def _normalize_block(space: _Space, y, mass):
    """M₀-orthonormal ``X`` with ``y ≈ XR``, and ``M₀X`` and ``R``.

    ``y`` is already M₀-orthogonal to the space. The Gram matrix's eigenvectors
    give ``X`` (directions with a relative M₀-norm under 1e-10 are deflated);
    when a direction was much shortened by the projection, rounding left in
    it is amplified, so it is projected once more.
    """
    my = mass @ y
    gram = y.T @ my
    gram = 0.5 * (gram + gram.T)
    vals, vecs = np.linalg.eigh(gram)
    scale = max(float(vals[-1]), 1e-300)
    good = vals > 1e-20 * scale
    if np.any(vals[good] < 1e-8 * scale):
        y = y - space.combine(space.inner(y))
        my = mass @ y
    t = vecs[:, good] / np.sqrt(vals[good])
    x, mx = y @ t, my @ t
    return x, mx, mx.T @ y
