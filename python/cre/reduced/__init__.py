"""Reduced-order CRE: a modal-plus-static basis and path (C) on it.

Build a basis for a band with :func:`build_basis` and evaluate the CRE on it
with :class:`ReducedCreFunctional` (the interface of
:class:`cre.functional.CreFunctional`); :class:`ProjectedBasis` carries a basis
to another process. Certifying a stage-1 result on the basis, enriching the
basis until it holds and the certified fits are part of updating
(:mod:`cre.update`).
"""

from cre.reduced.basis import ReducedBasis, build_basis
from cre.reduced.functional import ReducedCreFunctional
from cre.reduced.projected import ProjectedBasis

__all__ = [
    "ProjectedBasis",
    "ReducedBasis",
    "ReducedCreFunctional",
    "build_basis",
]
