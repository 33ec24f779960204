"""Stage 1 on a reduced basis, certified where it ends up rather than where it starts.

A basis enriched at the starting admittances can be less accurate at the
admittances stage 1 finds: the certificate holds for a state, not for every
state. So the basis is certified again at the stage-1 result; if that needed
new columns, stage 1 runs again on the enriched basis, until the certificate
holds at the result without enrichment.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from cre.reduced.certificate import E2_TOLERANCE, PRESSURE_TOLERANCE
from cre.reduced.enrich import Enrichment, EnrichmentError, enrich
from cre.reduced.functional import ReducedCreFunctional
from cre.update import Stage1Options, Stage1Result, stage1


def certified_stage1(
    functional: ReducedCreFunctional,
    freqs: np.ndarray,
    measured: np.ndarray,
    start: Mapping[str, complex],
    fixed: Mapping[str, complex] | None = None,
    options: Stage1Options | None = None,
    max_rounds: int = 3,
    tol_e2: float = E2_TOLERANCE,
    tol_pressure: float = PRESSURE_TOLERANCE,
) -> tuple[Stage1Result, list[Enrichment]]:
    """:func:`cre.update.stage1` on ``functional``, with its basis certified at the result.

    Parameters
    ----------
    functional : ReducedCreFunctional
        Its basis is enriched in place.
    freqs, measured, start, fixed, options
        As in :func:`cre.update.stage1`.
    max_rounds : int
        Stage-1 runs allowed after the first.
    tol_e2, tol_pressure : float
        Tolerances of the certificate (see :func:`cre.reduced.enrich`).

    Returns
    -------
    result : Stage1Result
        Stage 1 on the final basis.
    enrichments : list of Enrichment
        One per certification at a stage-1 result; the last one held without
        adding columns.
    """
    history = []
    result = stage1(functional, freqs, measured, start, fixed, options)
    for _ in range(max_rounds + 1):
        found = {p.frequency: p.admittance for p in result.points}
        at_result = {m: (lambda f, m=m, found=found: found[float(f)][m])
                     for m in functional.materials}  # fmt: skip
        done = enrich(functional, freqs, measured, at_result, fixed=fixed,
                      tol_e2=tol_e2, tol_pressure=tol_pressure)  # fmt: skip
        history.append(done)
        if done.rounds == 1:  # the certificate held without new columns
            return result, history
        if len(history) > max_rounds:
            break
        result = stage1(functional, freqs, measured, start, fixed, options)
    raise EnrichmentError(
        f"stage 1 did not settle on a certified basis after {max_rounds} re-runs "
        f"(r = {functional.basis.size})"
    )
