"""The shifted factorization ``K − σM₀`` (σ < 0) shared by the whole reduced basis.

One sparse Cholesky in the Rust core serves the shift-invert Lanczos of the
rigid-cavity modes, every static correction and the residual corrections of
the error certificate, so that a basis costs one factorization.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla

from cre import _core
from cre.fem.model import AcousticModel


class ShiftedSolver:
    """Solves ``(K − σM₀) x = b`` with one factorization.

    Parameters
    ----------
    model : AcousticModel
        The discretized cavity.
    sigma : float
        The shift, a squared wavenumber (1/m²), < 0 so that ``K − σM₀`` is
        positive definite even with the constant pressure mode of ``K``.
    """

    def __init__(self, model: AcousticModel, sigma: float):
        if not (np.isfinite(sigma) and sigma < 0):
            raise ValueError(f"the shift sigma must be finite and < 0 (1/m²), got {sigma!r}")
        self.model = model
        self.sigma = float(sigma)
        self._factor = _core.factor_shifted(model._core, self.sigma)
        self.n_solves = 0

    @property
    def n_dofs(self) -> int:
        return self.model.n_dofs

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``(K − σM₀)⁻¹ b`` for a real or complex ``b`` of shape (n,) or (n, k)."""
        b = np.asarray(rhs)
        cols = b.reshape(self.n_dofs, -1)
        if np.iscomplexobj(cols):
            # The factor is real: solve real and imaginary parts as one block.
            k = cols.shape[1]
            both = np.ascontiguousarray(np.hstack([cols.real, cols.imag]))
            x = self._factor.solve(both)
            out = x[:, :k] + 1j * x[:, k:]
            self.n_solves += 2 * k
        else:
            # Any strides: the core copies the block into its own layout anyway.
            out = self._factor.solve(cols.astype(np.float64, copy=False))
            self.n_solves += cols.shape[1]
        return out.reshape(b.shape)

    def inverse_operator(self) -> spla.LinearOperator:
        """``(K − σM₀)⁻¹`` as a real LinearOperator (the ``OPinv`` of shift-invert eigsh)."""
        n = self.n_dofs
        return spla.LinearOperator((n, n), matvec=self.solve, matmat=self.solve, dtype=np.float64)
