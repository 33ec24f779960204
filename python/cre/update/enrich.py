"""Greedy enrichment of a reduced basis until its certificate holds over a band."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from cre.reduced.functional import ReducedCreFunctional
from cre.update.certificate import (
    E2_TOLERANCE,
    PRESSURE_TOLERANCE,
    Certificate,
    certify,
    residual_directions,
)
from cre.update.operating_point import OperatingPoint


class EnrichmentError(RuntimeError):
    """The basis could not be enriched to the requested tolerance."""


@dataclass(frozen=True)
class EnrichOptions:
    """Tolerances and limits of :func:`enrich`.

    Attributes
    ----------
    tol_e2 : float
        Relative error allowed on ``e²`` (default 1%).
    tol_pressure : float
        Relative error allowed on the forward sensor pressures (default 0.1%).
    per_round : int
        Frequencies enriched per round.
    max_rounds : int
        Certification rounds allowed.
    max_size : int, optional
        Largest basis allowed.
    strict : bool
        Raise :class:`EnrichmentError` when the tolerance is not met.
    """

    tol_e2: float = E2_TOLERANCE
    tol_pressure: float = PRESSURE_TOLERANCE
    per_round: int = 2
    max_rounds: int = 30
    max_size: int | None = None
    strict: bool = True


class EnrichmentRound(NamedTuple):
    """One certification round of :func:`enrich` (a tuple, so JSON writes it as a list)."""

    #: ``r`` when certified.
    basis_size: int
    #: Worst estimated relative error of ``e²`` over the frequencies.
    e2_error: float
    #: Worst estimated relative error of the forward sensor pressures.
    pressure_error: float
    #: Frequencies (Hz) whose residual directions were added after it.
    enriched_at: list[float]


@dataclass
class Enrichment:
    """Outcome of :func:`enrich`.

    Attributes
    ----------
    certificate : Certificate
        The final certificate (it holds when ``converged``).
    converged : bool
    rounds : int
        Certification rounds made.
    history : list of EnrichmentRound
        Per round: basis size, worst e² error, worst pressure error,
        frequencies enriched at.
    """

    certificate: Certificate
    converged: bool
    rounds: int
    history: list[EnrichmentRound] = field(default_factory=list)


def worst_frequencies(ratio: np.ndarray, freqs: np.ndarray, per_round: int) -> list[int]:
    """Indices of up to ``per_round`` frequencies where ``ratio`` exceeds 1 most,
    at least a fifth of the band apart, so that one resonance does not take
    every slot."""
    span = max(float(np.ptp(freqs)), 1e-12)
    picked: list[int] = []
    for i in np.argsort(-np.asarray(ratio), kind="stable"):
        if ratio[i] <= 1.0 or len(picked) == per_round:
            break
        if all(abs(freqs[i] - freqs[j]) >= span / 5 for j in picked):
            picked.append(int(i))
    return picked


def add_directions(
    functional: ReducedCreFunctional, point: OperatingPoint, picked: list[int]
) -> int:
    """Add the residual directions of ``point`` at its frequencies ``picked`` to the
    basis; returns the number of columns added."""
    chosen = point.subset(picked, functional.n_loads)
    directions = residual_directions(functional, chosen)
    return sum(
        functional.basis.add(directions[f], f"residual@{f:g}Hz") for f in map(float, chosen.freqs)
    )


def enrich(
    functional: ReducedCreFunctional,
    point: OperatingPoint,
    options: EnrichOptions | None = None,
) -> Enrichment:
    """Add residual directions at the worst frequencies until the certificate holds.

    Each round certifies every frequency of ``freqs`` (see :func:`certify`),
    then adds to the basis the correction directions ``(K − σM₀)⁻¹ R`` of the
    ``per_round`` frequencies where the estimated error exceeds the tolerance
    most (at least a fifth of the band apart, so one resonance does not take
    every slot).

    Parameters
    ----------
    functional : ReducedCreFunctional
        Its basis is grown in place.
    point : OperatingPoint
        As in :func:`certify`: the certification frequencies (Hz; e.g. the
        updating frequencies) and the state at which the certificate must hold.
    options : EnrichOptions, optional
        Tolerances and limits (default: :class:`EnrichOptions`).
    """
    opt = options or EnrichOptions()
    tol_e2, tol_pressure = opt.tol_e2, opt.tol_pressure
    freqs = point.freqs
    basis = functional.basis
    history: list[EnrichmentRound] = []
    cert = None
    for rounds in range(1, opt.max_rounds + 1):
        cert = certify(functional, point)
        ratio = cert.ratio(tol_e2, tol_pressure)
        worst_e2, worst_p = float(cert.e2_error.max()), float(cert.pressure_error.max())
        if np.all(ratio <= 1.0):
            history.append(EnrichmentRound(basis.size, worst_e2, worst_p, []))
            return Enrichment(cert, True, rounds, history)
        if opt.max_size is not None and basis.size >= opt.max_size:
            break
        picked = worst_frequencies(ratio, freqs, opt.per_round)
        chosen = [float(freqs[i]) for i in picked]
        added = add_directions(functional, point, picked)
        history.append(EnrichmentRound(basis.size, worst_e2, worst_p, chosen))
        if added == 0:
            break
    assert cert is not None
    if opt.strict:
        raise EnrichmentError(
            f"the reduced basis did not reach e2 within {tol_e2:g} and pressures within "
            f"{tol_pressure:g} after {len(history)} rounds (r = {basis.size}; worst estimated "
            f"errors {history[-1].e2_error:.2e} and {history[-1].pressure_error:.2e})"
        )
    return Enrichment(cert, False, len(history), history)
