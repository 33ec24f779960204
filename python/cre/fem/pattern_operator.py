"""A symmetric operator on the model's sparse pattern, applied by the Rust core.

``K``, ``M₀`` and their combinations share one symmetric pattern. scipy's
sparse-times-dense product runs on one thread and, for a complex block,
first copies the real matrix to complex; the core's product runs the rows
in parallel and applies a real operator to a complex block as to its real
and imaginary parts at once. The reduced basis multiplies blocks of tens to
hundreds of vectors by these operators, so this is where its time went.
"""

from __future__ import annotations

import numpy as np


class PatternOperator:
    """``A`` given by its values on the pattern of a model's discretization.

    Parameters
    ----------
    core : cre._core.Discretization
        The discretization whose pattern the values are on.
    values : ndarray, shape (nnz,), real or complex
        Values of ``A`` in the pattern's order (symmetric ``A``).
    """

    def __init__(self, core, values: np.ndarray):
        self._core = core
        self.values = np.ascontiguousarray(values)
        n = core.n_dofs
        self.shape = (n, n)

    @property
    def T(self) -> PatternOperator:  # noqa: N802 - the numpy/scipy name
        """``Aᵀ = A`` (the pattern's operators are symmetric)."""
        return self

    def combine(self, other: PatternOperator, alpha: complex, beta: complex) -> PatternOperator:
        """``α A + β B`` on the same pattern."""
        return PatternOperator(self._core, alpha * self.values + beta * other.values)

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x)
        if x.ndim not in (1, 2) or x.shape[0] != self.shape[0]:
            raise ValueError(
                f"the block has shape {x.shape}; the operator needs {self.shape[0]} rows"
            )
        block = x.reshape(self.shape[0], -1)
        if np.iscomplexobj(self.values):
            y = self._core.product_complex(
                self.values, np.ascontiguousarray(block, dtype=np.complex128)
            )
        elif np.iscomplexobj(block):
            # Row-major complex (n, k) is real (n, 2k) interleaved: one real product.
            pairs = np.ascontiguousarray(block, dtype=np.complex128).view(np.float64)
            y = self._core.product_real(self.values, pairs).view(np.complex128)
        else:
            y = self._core.product_real(self.values, np.ascontiguousarray(block, dtype=np.float64))
        return y.reshape(x.shape)
