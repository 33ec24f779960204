"""Both stages on a reduced basis, enriched until the fitted parameters are certified.

The certificate of :func:`certified_stage1` bounds ``e²`` and the sensor
pressures, not the parameters stage 2 fits to the stage-1 admittances, and a
fit with several parameters can amplify a small admittance error a hundred
times or more (at 59k dofs, admittances within 7e-5 gave a two-layer Wilson
flow resistivity 2.4 % off). So the error is carried to the parameters: the
certificate's admittance shift (the move of the minimizer of ``e²`` that the
directions missing from the basis cause) and its change of the stage-1
uncertainties (which weight the fit) through the fit's first-order
sensitivity (:func:`cre.update.parameter_shift`). Where the estimated
parameter error exceeds its tolerance, the basis is enriched at the
frequencies that contribute most to it, stage 1 runs again from its previous
solution and certifies at its result, and the models are fitted again.

Enrichment at a frequency removes, to first order, that frequency's part of the
estimate, and the parts of one parameter can have either sign. So each round
picks, greedily by the largest part, frequencies until the parts left over
could not exceed any parameter's tolerance even if they all added up
(the triangle inequality); picking only the largest few can leave parts that
cancelled a removed one to stand alone, and waste the round.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from cre.reduced.functional import ReducedCreFunctional
from cre.update.certificate import E2_TOLERANCE, PRESSURE_TOLERANCE
from cre.update.certified_stage1 import certified_stage1, state_at
from cre.update.enrich import Enrichment, EnrichmentError, add_directions
from cre.update.operating_point import OperatingPoint
from cre.update.stage1 import Stage1Options, Stage1Result
from cre.update.stage2 import ModelFit, parameter_shift

#: Default relative error allowed on every fitted parameter (0.1 %).
PARAMETER_TOLERANCE = 1e-3


def covering_frequencies(parts: np.ndarray, limit: int | None = None) -> list[int]:
    """Frequencies to enrich at, so that what is left of every estimate is within tolerance.

    Parameters
    ----------
    parts : ndarray, shape (n_parameters, n_freqs)
        Each frequency's part of each parameter's estimated error, in units of
        the parameter's tolerance (absolute values are taken).
    limit : int, optional
        Most frequencies picked.

    Returns
    -------
    list of int
        Frequency indices, largest part first, until for every parameter the
        sum of the absolute parts not picked is at most 1: then the error left,
        if enrichment removes the picked parts, is within tolerance whatever the
        signs of the rest.
    """
    left = np.abs(np.atleast_2d(parts)).astype(float)
    picked: list[int] = []
    while limit is None or len(picked) < limit:
        over = left.sum(axis=1) > 1.0
        if not over.any():
            break
        i = int(np.argmax(left[over].max(axis=0)))
        picked.append(i)
        left[:, i] = 0.0
    return picked


@dataclass(frozen=True)
class CertifiedFitOptions:
    """Tolerances and limits of :func:`certified_fit`.

    Attributes
    ----------
    stage1 : Stage1Options, optional
        Stage 1's convergence criterion.
    tol_e2, tol_pressure : float
        Tolerances of the certificate at every stage-1 result.
    tol_parameters : float
        Relative error allowed on every fitted parameter (a parameter of value
        zero is compared in its own unit).
    per_round : int, optional
        Most frequencies enriched per round (default: as many as the rule of
        :func:`covering_frequencies` picks).
    max_rounds : int
        Enrichments for the parameters allowed.
    strict : bool
        Raise :class:`cre.reduced.EnrichmentError` if the tolerance is not met.
    """

    stage1: Stage1Options | None = None
    tol_e2: float = E2_TOLERANCE
    tol_pressure: float = PRESSURE_TOLERANCE
    tol_parameters: float = PARAMETER_TOLERANCE
    per_round: int | None = None
    max_rounds: int = 8
    strict: bool = True


class FitRound(NamedTuple):
    """One fit of the models in :func:`certified_fit` (a tuple, so JSON writes it as a list)."""

    #: ``r`` when fitted.
    basis_size: int
    #: Worst estimated relative error of a fitted parameter.
    parameter_error: float
    #: Frequencies (Hz) whose residual directions were added after it.
    enriched_at: list[float]


@dataclass
class CertifiedFit:
    """Outcome of :func:`certified_fit`.

    Attributes
    ----------
    stage1 : Stage1Result
        Stage 1 on the final basis.
    fits : dict of str to ModelFit
        The models fitted to it.
    basis_error : dict of str to dict of str to float
        Per fit and parameter, the estimated full-order minus reduced value, in
        the parameter's unit.
    converged : bool
        Every estimated relative parameter error is within the tolerance.
    certifications : list of Enrichment
        Every certification at a stage-1 result, in order.
    history : list of FitRound
        Per fit of the models: basis size, worst estimated relative parameter
        error, frequencies enriched at.
    """

    stage1: Stage1Result
    fits: dict[str, ModelFit]
    basis_error: dict[str, dict[str, float]]
    converged: bool
    certifications: list[Enrichment] = field(default_factory=list)
    history: list[FitRound] = field(default_factory=list)


def certified_fit(
    functional: ReducedCreFunctional,
    point: OperatingPoint,
    fit: Callable[[Stage1Result, Mapping[str, ModelFit] | None], Mapping[str, ModelFit]],
    options: CertifiedFitOptions | None = None,
    starts: Mapping[float, Mapping[str, complex]] | None = None,
) -> CertifiedFit:
    """Certified stage 1, then the fits of ``fit``, until their parameters are certified.

    Parameters
    ----------
    functional, point, starts
        As in :func:`cre.update.certified_stage1` (``starts`` serves the first
        stage-1 run; later runs start from the previous solution).
    fit : callable
        ``fit(stage1, previous)`` fits the models to a stage-1 result and
        returns them by name (each a :func:`cre.update.fit_stage2` result,
        fitted with ``weighted=True``). ``previous`` is None at the first call,
        then the fits of the previous round, on stage-1 values that moved
        little: a refit can start from them instead of searching again.
    options : CertifiedFitOptions, optional
        Tolerances and limits (default: :class:`CertifiedFitOptions`).
    """
    opt = options or CertifiedFitOptions()
    tol_parameters, max_rounds = opt.tol_parameters, opt.max_rounds
    freqs = point.freqs

    def stage1_certified(starts):
        return certified_stage1(
            functional,
            point,
            opt.stage1,
            tol_e2=opt.tol_e2,
            tol_pressure=opt.tol_pressure,
            starts=starts,
        )

    result, certifications = stage1_certified(starts)
    history: list[FitRound] = []
    fits: dict[str, ModelFit] | None = None
    for rounds in range(max_rounds + 1):
        fits = dict(fit(result, fits))
        cert = certifications[-1].certificate
        shift = {m: cert.admittance_shift[:, k] for k, m in enumerate(functional.materials)}
        sigma = {m: cert.uncertainty_shift[:, k] for k, m in enumerate(functional.materials)}
        parts = {
            name: parameter_shift(f, result, shift, by_frequency=True, uncertainty_shift=sigma)
            for name, f in fits.items()
        }
        # Per parameter, each frequency's part in units of the parameter's tolerance.
        scaled = []
        worst = 0.0
        for name, f in fits.items():
            for key, part in parts[name].items():
                if not np.all(np.isfinite(part)):
                    bad = [float(x) for x in freqs[~np.isfinite(part)]]
                    raise EnrichmentError(
                        f"the basis error of {key} ({name}) cannot be estimated at "
                        f"{', '.join(f'{x:g}' for x in bad)} Hz: a material there carries no "
                        "admittance or e² has a singular curvature in the admittances"
                    )
                scale = abs(f.values[key]) or 1.0
                scaled.append(np.abs(part) / (tol_parameters * scale))
                worst = max(worst, abs(part.sum()) / scale)
        error = {name: {k: float(v.sum()) for k, v in p.items()} for name, p in parts.items()}
        if worst <= tol_parameters:
            history.append(FitRound(functional.basis.size, worst, []))
            return CertifiedFit(result, fits, error, True, certifications, history)
        picked = (
            covering_frequencies(np.array(scaled), opt.per_round) if rounds < max_rounds else []
        )
        chosen = [float(freqs[i]) for i in picked]
        history.append(FitRound(functional.basis.size, worst, chosen))
        if not picked:
            break
        found, at_result = state_at(result)
        if add_directions(functional, point.with_admittance(at_result), picked) == 0:
            break
        result, more = stage1_certified(found)
        certifications += more
    if opt.strict:
        raise EnrichmentError(
            f"the fitted parameters did not reach a relative error within {tol_parameters:g} "
            f"after {len(history)} fits (r = {functional.basis.size}; worst estimated relative "
            f"error {history[-1].parameter_error:.2e})"
        )
    return CertifiedFit(result, fits, error, False, certifications, history)
