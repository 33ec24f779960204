"""A reduced CRE whose basis is certified at a given state of the model, in one call."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from cre.fem.model import AcousticModel
from cre.reduced.basis import ReducedBasis, build_basis
from cre.reduced.functional import ReducedCreFunctional
from cre.update.enrich import Enrichment, EnrichOptions, enrich
from cre.update.operating_point import OperatingPoint, Parameter


def certified_functional(
    model: AcousticModel,
    sensors: np.ndarray,
    excitation,
    materials: Mapping[str, Sequence[str]],
    freqs: np.ndarray,
    measured: np.ndarray,
    admittance: Mapping[str, Parameter] | None = None,
    fixed: Mapping[str, Parameter] | None = None,
    patches: Sequence[str] | None = None,
    basis: ReducedBasis | None = None,
    strict: bool = True,
    **functional_kw,
) -> tuple[ReducedCreFunctional, Enrichment]:
    """Build a basis for the band of ``freqs``, the reduced CRE on it, and enrich it.

    Parameters
    ----------
    model, sensors, excitation, materials, **functional_kw
        As for :class:`ReducedCreFunctional` (``sigma``, ``r``, ``sensor_names``, ...).
    freqs : array_like
        Frequencies (Hz) where the certificate must hold; the band is their range.
    measured : array_like, shape (n_freqs, n_loads, n_sensors)
    admittance, fixed : mapping, optional
        The state to certify at: per material and per patch, constants or
        functions of frequency (Hz), m/(Pa·s).
    patches : sequence of str, optional
        Patches with static corrections (default: every patch, so that any
        patch can be a diagnosis candidate).
    basis : ReducedBasis, optional
        A basis already built (then ``patches`` is not used).
    strict : bool
        Raise :class:`cre.reduced.EnrichmentError` if the tolerance is not met.

    Returns
    -------
    functional : ReducedCreFunctional
    enrichment : Enrichment
    """
    freqs = np.asarray(freqs, dtype=float)
    if basis is None:
        basis = build_basis(model, (freqs.min(), freqs.max()), sensors=sensors, patches=patches)
    fx = ReducedCreFunctional(model, sensors, excitation, materials, basis=basis, **functional_kw)
    point = OperatingPoint(freqs, measured, admittance or {}, fixed)
    done = enrich(fx, point, EnrichOptions(strict=strict))
    return fx, done
