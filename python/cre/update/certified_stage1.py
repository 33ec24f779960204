"""Stage 1 on a reduced basis, certified where it ends up rather than where it starts.

A basis enriched at the starting admittances can be less accurate at the
admittances stage 1 finds: the certificate holds for a state, not for every
state. So the basis is certified again at the stage-1 result; where it fails
there, the residual directions of that state are added and stage 1 runs again
on the enriched basis, each frequency started from its previous solution,
until the certificate holds at the result without new columns.

The enriched basis is not certified again at the state it was enriched at:
stage 1 moves away from that state, and only the certificate at the new
result decides: one certification, the costliest step after the modes, is
saved per re-run, and a warm-started re-run costs a fraction of a cold one.
"""

from __future__ import annotations

from collections.abc import Mapping

from cre.reduced.functional import ReducedCreFunctional
from cre.update.certificate import E2_TOLERANCE, PRESSURE_TOLERANCE
from cre.update.enrich import Enrichment, EnrichmentError, EnrichOptions, enrich
from cre.update.operating_point import OperatingPoint
from cre.update.stage1 import Stage1Options, Stage1Result, stage1


def state_at(result: Stage1Result):
    """A stage-1 result as the admittances per frequency (Hz) and as the
    per-material functions of frequency that the certificate takes."""
    found = {p.frequency: p.admittance for p in result.points}
    at_result = {m: (lambda f, m=m: found[float(f)][m]) for m in result.materials}
    return found, at_result


def certified_stage1(
    functional: ReducedCreFunctional,
    point: OperatingPoint,
    options: Stage1Options | None = None,
    max_rounds: int = 8,
    tol_e2: float = E2_TOLERANCE,
    tol_pressure: float = PRESSURE_TOLERANCE,
    starts: Mapping[float, Mapping[str, complex]] | None = None,
) -> tuple[Stage1Result, list[Enrichment]]:
    """:func:`cre.update.stage1` on ``functional``, with its basis certified at the result.

    Parameters
    ----------
    functional : ReducedCreFunctional
        Its basis is enriched in place.
    point, options
        As in :func:`cre.update.stage1`; the basis is certified at the point's
        frequencies and measurements, at the stage-1 admittances.
    max_rounds : int
        Stage-1 runs allowed after the first (each follows one enrichment round).
    tol_e2, tol_pressure : float
        Tolerances of the certificate (see :func:`cre.update.enrich`).
    starts : mapping, optional
        Per-frequency starts of the first run, as in :func:`cre.update.stage1`.

    Returns
    -------
    result : Stage1Result
        Stage 1 on the final basis.
    enrichments : list of Enrichment
        One per certification at a stage-1 result; the last one held without
        adding columns.
    """
    history = []
    once = EnrichOptions(tol_e2=tol_e2, tol_pressure=tol_pressure, max_rounds=1, strict=False)
    result = stage1(functional, point, options, starts=starts)
    for _ in range(max_rounds + 1):
        found, at_result = state_at(result)
        size = functional.basis.size
        done = enrich(functional, point.with_admittance(at_result), once)
        history.append(done)
        if done.converged:
            return result, history
        if functional.basis.size == size or len(history) > max_rounds:
            break  # nothing new to add, or out of re-runs
        result = stage1(functional, point, options, starts=found)
    last = history[-1].history[-1]
    raise EnrichmentError(
        f"stage 1 did not settle on a certified basis after {len(history) - 1} re-runs "
        f"(r = {functional.basis.size}; worst estimated errors of the last certification: "
        f"e2 {last.e2_error:.2e}, pressures {last.pressure_error:.2e})"
    )
