"""The full-order check of a reduced diagnosis, and what it does when the check fails.

A reduced basis certified at the user's state need not be accurate where a
candidate takes the model (a new absorber, warmer air). So the leading
candidates' fitted states are re-evaluated with the full-order CRE at the
frequencies where their ``e²`` weighs most; where the two differ by more than
:data:`CHECK_TOLERANCE`, the basis is enriched at that state and frequency
(:func:`cre.update.enrich.add_directions`: the residual directions of that
state), the leading candidates are fitted again from where they were, and the
check is made again, for a stated number of rounds. Only a check that still
fails after them is reported as such, with its figures.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from cre.diagnosis.fitting import Fit
from cre.diagnosis.problem import ModelState, Problem
from cre.update import OperatingPoint
from cre.update.certificate import E2_TOLERANCE
from cre.update.enrich import add_directions

#: Relative difference of e² between the reduced and the full-order CRE that the
#: check accepts (the certificate's tolerance: 1 % of e² does not move a ranking).
CHECK_TOLERANCE = E2_TOLERANCE


@dataclass
class CheckRound:
    """One round of the full-order check.

    Attributes
    ----------
    basis_size : int
        Columns of the reduced basis during the round.
    rows : list of (str, float, float, float)
        ``(candidate, frequency Hz, e² reduced, e² full)`` per check.
    """

    basis_size: int
    rows: list[tuple[str, float, float, float]] = field(default_factory=list)

    @property
    def worst(self) -> float:
        """Largest relative difference of ``e²``."""
        return max((abs(r - f) / max(abs(f), 1e-300) for _, _, r, f in self.rows), default=0.0)

    @property
    def agrees(self) -> bool:
        return self.worst <= CHECK_TOLERANCE


def full_order_check(problem: Problem, fit: Fit, n: int = 2) -> list[tuple[float, float, float]]:
    """Reduced and full-order ``e²`` of a fitted state where it weighs most.

    The frequencies are the ``n`` with the largest reduced ``e²`` of the fitted
    state, where an error of the basis would change the ranking most.
    """
    e2 = fit.evaluation.e2
    picks = np.sort(np.argsort(-e2)[:n])
    out = []
    for i in picks:
        full = problem.evaluate_full_at(int(i), fit.state)
        out.append((float(problem.freqs[i]), float(e2[i]), float(full.total)))
    return out


def enrich_at(problem: Problem, state: ModelState, freqs: Sequence[float]) -> int:
    """Add the residual directions of ``state`` at ``freqs`` (Hz) to the basis;
    returns the columns added."""
    fx = problem.functional_for(state)
    index = {float(f): i for i, f in enumerate(problem.freqs)}
    picked = sorted({index[float(f)] for f in freqs})
    table = state.admittance

    def law(m):
        return lambda f: table[index[float(f)], m]

    fixed = {p: law(m) for m, p in enumerate(problem.patch_names) if np.any(table[:, m])}
    # The air and the source gains of a diagnosis state do not depend on frequency.
    c = complex(state.sound_speed[picked[0]])
    gain = np.asarray(state.load_gain[picked[0]], dtype=complex)
    point = OperatingPoint(problem.freqs, problem.measured, {}, fixed, c, gain)
    return add_directions(fx, point, picked)


def checked(
    problem: Problem,
    leading: Callable[[], list],
    refit: Callable[[list], None],
    rounds: int,
    n: int = 2,
    say=None,
) -> list[CheckRound]:
    """Check the leading candidates, enrich and re-fit until the check agrees.

    Parameters
    ----------
    problem : Problem
        On a reduced basis (its basis grows).
    leading : callable
        Returns the candidates to check, best first (each with ``.fit`` and
        ``.effect.label``), as ranked now.
    refit : callable
        ``refit(candidates)``: fit those candidates again on the grown basis
        and re-rank everything.
    rounds : int
        Enrichments allowed.
    n : int
        Frequencies checked per candidate.
    say : callable, optional
        ``say(step, done, total)``.
    """
    history: list[CheckRound] = []
    for k in range(rounds + 1):
        if say:
            say("full-order check", k, rounds + 1)
        lead = leading()
        now = CheckRound(problem.functional.basis.size)
        failing = []
        for c in lead:
            rows = full_order_check(problem, c.fit, n)
            now.rows += [(c.effect.label, f, r, e) for f, r, e in rows]
            bad = [f for f, r, e in rows if abs(r - e) > CHECK_TOLERANCE * max(abs(e), 1e-300)]
            if bad:
                failing.append((c, bad))
        history.append(now)
        if not failing or k == rounds:
            break
        added = sum(enrich_at(problem, c.fit.state, bad) for c, bad in failing)
        if added == 0:
            break
        refit(lead)
    return history
