"""Greedy enrichment of a reduced basis until its certificate holds over a band."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from cre.reduced.functional import ReducedCreFunctional
from cre.update.certificate import (
    E2_TOLERANCE,
    PRESSURE_TOLERANCE,
    Certificate,
    Parameter,
    certify,
    residual_directions,
)


class EnrichmentError(RuntimeError):
    """The basis could not be enriched to the requested tolerance."""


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
    history : list of tuple
        Per round: ``(basis size, worst e² error, worst pressure error,
        frequencies enriched at)``.
    """

    certificate: Certificate
    converged: bool
    rounds: int
    history: list[tuple[int, float, float, list[float]]] = field(default_factory=list)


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
    functional: ReducedCreFunctional,
    freqs: np.ndarray,
    measured: np.ndarray,
    picked: list[int],
    admittance: Mapping[str, Parameter],
    fixed: Mapping[str, Parameter] | None = None,
    sound_speed: complex | None = None,
    load_gain: np.ndarray | None = None,
) -> int:
    """Add the residual directions of the state at ``freqs[picked]`` to the basis;
    returns the number of columns added (arguments as in :func:`enrich`)."""
    chosen = [float(freqs[i]) for i in picked]
    meas = np.asarray(measured).reshape(len(freqs), functional.n_loads, -1)[picked]
    directions = residual_directions(functional, chosen, meas, admittance, fixed,
                                     sound_speed, load_gain)  # fmt: skip
    return sum(functional.basis.add(directions[f], f"residual@{f:g}Hz") for f in chosen)


def enrich(
    functional: ReducedCreFunctional,
    freqs: np.ndarray,
    measured: np.ndarray,
    admittance: Mapping[str, Parameter],
    fixed: Mapping[str, Parameter] | None = None,
    sound_speed: complex | None = None,
    load_gain: np.ndarray | None = None,
    tol_e2: float = E2_TOLERANCE,
    tol_pressure: float = PRESSURE_TOLERANCE,
    per_round: int = 2,
    max_rounds: int = 30,
    max_size: int | None = None,
    strict: bool = True,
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
    freqs : array_like
        Certification frequencies (Hz), e.g. the updating frequencies.
    measured, admittance, fixed, sound_speed, load_gain
        As in :func:`certify`: the state at which the certificate must hold.
    tol_e2 : float
        Relative error allowed on ``e²`` (default 1%).
    tol_pressure : float
        Relative error allowed on the forward sensor pressures (default 0.1%).
    per_round : int
        Frequencies enriched per round.
    max_rounds : int
    max_size : int, optional
        Largest basis allowed.
    strict : bool
        Raise :class:`EnrichmentError` when the tolerance is not met.
    """
    freqs = np.atleast_1d(np.asarray(freqs, dtype=float))
    basis = functional.basis
    history = []
    cert = None
    for rounds in range(1, max_rounds + 1):
        cert = certify(functional, freqs, measured, admittance, fixed, sound_speed, load_gain)
        ratio = cert.ratio(tol_e2, tol_pressure)
        worst_e2, worst_p = float(cert.e2_error.max()), float(cert.pressure_error.max())
        if np.all(ratio <= 1.0):
            history.append((basis.size, worst_e2, worst_p, []))
            return Enrichment(cert, True, rounds, history)
        if max_size is not None and basis.size >= max_size:
            break
        picked = worst_frequencies(ratio, freqs, per_round)
        chosen = [float(freqs[i]) for i in picked]
        added = add_directions(functional, freqs, measured, picked, admittance, fixed,
                               sound_speed, load_gain)  # fmt: skip
        history.append((basis.size, worst_e2, worst_p, chosen))
        if added == 0:
            break
    assert cert is not None
    if strict:
        raise EnrichmentError(
            f"the reduced basis did not reach e2 within {tol_e2:g} and pressures within "
            f"{tol_pressure:g} after {len(history)} rounds (r = {basis.size}; worst estimated "
            f"errors {history[-1][1]:.2e} and {history[-1][2]:.2e})"
        )
    return Enrichment(cert, False, len(history), history)
