"""The fill-reducing order of the sparse factorizations: a nested dissection.

The core factorizes ``Z`` (its ``LDLᵀ``) and ``K − σM₀`` (a Cholesky) in an
order that limits the fill of the factor. Its own is AMD (approximate
minimum degree), which on 3D meshes leaves about twice the fill of a nested
dissection: on the 59k-dof cabin METIS's order gives 20.1M factor entries
against AMD's 38.4M, and the numeric Cholesky of ``K − σM₀`` 2.6 times
faster. METIS (through pymetis) computes it in about 2 s there, once per
model, so :class:`~cre.fem.model.AcousticModel` uses it from
:data:`NESTED_DISSECTION_FROM` dofs on.
"""

from __future__ import annotations

import numpy as np
import pymetis
import scipy.sparse as sp

#: From this many dofs a model orders its factorizations by nested
#: dissection. At 21k dofs METIS takes 0.8 s and one factorization of
#: ``K − σM₀`` saves 0.35 s (a frequency sweep factorizes once per
#: frequency); below, the factorizations are fast anyway.
NESTED_DISSECTION_FROM = 20_000

#: The values of ``AcousticModel(fill_ordering=...)``.
FILL_ORDERINGS = ("auto", "nested-dissection", "amd")


def nested_dissection(indptr: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """METIS's nested dissection of a symmetric pattern.

    Parameters
    ----------
    indptr, indices : ndarray
        The pattern in compressed form (both triangles, with the diagonal).

    Returns
    -------
    ndarray of int64, shape (n,)
        ``order[p]`` is the dof eliminated at position ``p``.
    """
    n = len(indptr) - 1
    graph = sp.csr_matrix((np.ones(len(indices), dtype=np.int8), indices, indptr), shape=(n, n))
    graph.setdiag(0)  # METIS's graphs have no self-loops
    graph.eliminate_zeros()
    adjacency = pymetis.CSRAdjacency(graph.indptr.astype(np.int64), graph.indices.astype(np.int64))
    order, _ = pymetis.nested_dissection(adjacency)
    return np.asarray(order, dtype=np.int64)


def wants_nested_dissection(choice: str, n_dofs: int) -> bool:
    """Whether a model of ``n_dofs`` dofs asked for ``choice`` uses nested dissection."""
    if choice not in FILL_ORDERINGS:
        allowed = ", ".join(repr(c) for c in FILL_ORDERINGS)
        raise ValueError(f"fill_ordering must be one of {allowed}, got {choice!r}")
    return choice == "nested-dissection" or (choice == "auto" and n_dofs >= NESTED_DISSECTION_FROM)
