"""The candidate fits in two rounds: a short one for every candidate, the rest of the
iterations for the leaders only.

After an update each candidate is fitted together with the materials (about ten
parameters, :mod:`cre.diagnosis.joint`), and those fits converge slowly: on the
demo most of them used all 80 L-BFGS-B iterations, from two groups of starts,
although the candidates that end far behind were already far behind after a
few tens. So every candidate gets :data:`FIRST_ITERATIONS` first; those that
have not converged and whose ``Σe²`` is among the :data:`LEADING` lowest, or
within :data:`LEADING_RATIO` of the lowest, continue from where they stopped to
the full budget. The others keep their short fit: its ``Σe²`` can only be above
what more iterations would reach, so a candidate left behind is ranked no better
than it is. A fit that must be converged whatever its standing (the materials
re-fitted alone, against which the evidence is measured) is marked ``always``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

from cre.diagnosis.fitting import Fit
from cre.diagnosis.problem import ModelState, Problem
from cre.diagnosis.tasks import FitRunner, FitTask, run_tasks

#: L-BFGS-B iterations every candidate gets in the first round.
FIRST_ITERATIONS = 15

#: The candidates with the lowest ``Σe²`` after the first round that continue.
LEADING = 3

#: Any candidate within this factor of the lowest ``Σe²`` continues too.
LEADING_RATIO = 3.0


def fit_in_rounds(
    runner: FitRunner,
    problem: Problem,
    state: ModelState,
    tasks: Sequence[FitTask],
    always: Sequence[bool] = (),
    done: Callable[[int, Fit], None] | None = None,
    refined: Callable[[int, int, Fit], None] | None = None,
    first: int = FIRST_ITERATIONS,
) -> list[Fit]:
    """The fits of ``tasks`` (in their order), the leaders converged and the others
    stopped after the first round.

    Parameters
    ----------
    runner : FitRunner
    problem : Problem
    state : ModelState
    tasks : sequence of FitTask
        Each with its full iteration budget.
    always : sequence of bool, optional
        Tasks that get their full budget whatever their standing (excluded from
        the comparison).
    done : callable, optional
        ``done(i, fit)`` as each task's first-round fit is known.
    refined : callable, optional
        ``refined(k, n, fit)`` as the ``k``-th of the ``n`` leaders is refined.
    first : int
        Iterations of the first round.
    """
    always = list(always) + [False] * (len(tasks) - len(always))
    short = [
        replace(t, max_iterations=min(t.max_iterations, first)) if not a else t
        for t, a in zip(tasks, always, strict=True)
    ]
    fits = run_tasks(runner, problem, state, short, done)
    ranked = sorted((i for i in range(len(tasks)) if not always[i]), key=lambda i: fits[i].total)
    best = fits[ranked[0]].total if ranked else 0.0
    again = [
        i
        for n, i in enumerate(ranked)
        if not fits[i].converged
        and tasks[i].max_iterations > first
        and (n < LEADING or fits[i].total <= LEADING_RATIO * best)
    ]
    more = [
        FitTask(
            fits[i].effect,
            starts=[fits[i].effect.vector(fits[i].values)],
            max_iterations=tasks[i].max_iterations - first,
        )
        for i in again
    ]

    def continued(k: int, fit: Fit) -> None:
        if refined is not None:
            refined(k + 1, len(again), fit)

    for i, fit in zip(again, run_tasks(runner, problem, state, more, continued), strict=True):
        fit.evaluations += fits[i].evaluations
        fit.seconds += fits[i].seconds
        fits[i] = fit
    return fits
