"""Reduced-order CRE: a modal-plus-static basis, path (C) on it, its certificate.

Build a basis for a band with :func:`build_basis`, evaluate the CRE on it
with :class:`ReducedCreFunctional` (the interface of
:class:`cre.functional.CreFunctional`), check it with :func:`certify`, grow
it with :func:`enrich` until the tolerance holds over the band, and compare
with the full-order path where the certificate is weakest with :func:`verify`;
:func:`certified_stage1` runs stage 1 and certifies the basis at its result;
:func:`certified_fit` runs both stages and enriches until the fitted
parameters are certified too.
"""

from cre.reduced.basis import ReducedBasis, build_basis
from cre.reduced.certificate import Certificate, certify
from cre.reduced.certified_fit import (
    PARAMETER_TOLERANCE,
    CertifiedFit,
    CertifiedFitOptions,
    FitRound,
    certified_fit,
)
from cre.reduced.certified_functional import certified_functional
from cre.reduced.certified_stage1 import certified_stage1
from cre.reduced.enrich import Enrichment, EnrichmentError, EnrichmentRound, EnrichOptions, enrich
from cre.reduced.functional import ReducedCreFunctional
from cre.reduced.projected import ProjectedBasis
from cre.reduced.verify import Verification, verify

__all__ = [
    "PARAMETER_TOLERANCE",
    "ProjectedBasis",
    "Certificate",
    "CertifiedFit",
    "CertifiedFitOptions",
    "EnrichOptions",
    "EnrichmentRound",
    "FitRound",
    "Enrichment",
    "EnrichmentError",
    "ReducedBasis",
    "ReducedCreFunctional",
    "Verification",
    "build_basis",
    "certified_fit",
    "certified_functional",
    "certified_stage1",
    "certify",
    "enrich",
    "verify",
]
