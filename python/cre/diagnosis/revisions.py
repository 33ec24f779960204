"""Model revisions: add an effect in one call, keep every revision with its misfit,
and plot the error falling across revisions and across frequency."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from cre.diagnosis.effects import Effect  # noqa: E402
from cre.diagnosis.fitting import Fit, fit_effect  # noqa: E402
from cre.diagnosis.problem import Evaluation, ModelState, Problem  # noqa: E402


@dataclass
class Revision:
    """One version of the model: its name, state, the effect added and its misfit."""

    name: str
    state: ModelState
    evaluation: Evaluation
    effect: Effect | None = None
    values: dict | None = None

    @property
    def normalized(self) -> float:
        """``Σe²/floor``."""
        return self.evaluation.total / self.evaluation.total_floor


class RevisionHistory:
    """The revisions of a model against one set of measurements.

    Parameters
    ----------
    problem : Problem
    state : ModelState
        The model as it starts (revision 0).
    name : str
    """

    def __init__(self, problem: Problem, state: ModelState, name: str = "nominal"):
        self.problem = problem
        self.revisions = [Revision(name, state, problem.evaluate(state))]

    @property
    def current(self) -> Revision:
        return self.revisions[-1]

    def add(
        self,
        effect: Effect | Fit | object,
        values: Mapping[str, float] | None = None,
        name: str | None = None,
    ) -> Revision:
        """Add an effect: a fitted one (a :class:`Fit` or a suggest ``Candidate``), an
        effect with given values, or an effect to fit now (``values=None``)."""
        fit = getattr(effect, "fit", effect)
        if isinstance(fit, Fit):
            eff, vals = fit.effect, dict(fit.values)
        elif values is not None:
            eff, vals = effect, dict(values)
        else:
            f = fit_effect(self.problem, self.current.state, effect)
            eff, vals = f.effect, dict(f.values)
        state, _ = eff.apply(self.problem, self.current.state, eff.vector(vals))
        state.effects = (*self.current.state.effects, eff.describe(vals))
        rev = Revision(name or eff.label, state, self.problem.evaluate(state), eff, vals)
        self.revisions.append(rev)
        return rev

    def refit(self, sweeps: int = 2, name: str = "refit") -> Revision:
        """Re-fit every added effect with the others held, in turn (``sweeps`` times).

        An effect fitted while another was still missing is biased by it; once
        both are in, fitting each again with the other present removes that
        bias. Effects on walls, loads and the sound speed commute except that a
        temperature change scales the walls, which putting the re-fitted effect
        last (on top of the others) respects.
        """
        added = [(r.effect, dict(r.values)) for r in self.revisions[1:] if r.effect is not None]
        base = self.revisions[0].state
        for _ in range(sweeps):
            for k in range(len(added)):
                state = base
                for j, (eff, vals) in enumerate(added):
                    if j != k:
                        state, _ = eff.apply(self.problem, state, eff.vector(vals))
                eff, vals = added[k]
                f = fit_effect(
                    self.problem, state, eff, starts=[eff.vector(vals)], uncertainty=False
                )
                added[k] = (eff, dict(f.values))
        state = base
        for eff, vals in added:
            state, _ = eff.apply(self.problem, state, eff.vector(vals))
        state.effects = tuple(eff.describe(vals) for eff, vals in added)
        rev = Revision(
            name,
            state,
            self.problem.evaluate(state),
            None,
            {eff.label: vals for eff, vals in added},
        )
        self.revisions.append(rev)
        return rev

    def table(self) -> list[dict]:
        return [
            {
                "revision": k,
                "name": r.name,
                "normalized": r.normalized,
                "parameters": r.values or {},
            }
            for k, r in enumerate(self.revisions)
        ]

    def figure(self):
        """Misfit per revision and ``e²/floor`` per frequency of every revision."""
        fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
        norm = [r.normalized for r in self.revisions]
        a.semilogy(range(len(norm)), norm, "o-")
        a.axhline(1.0, color="grey", ls="--", label="noise floor")
        a.set_xticks(range(len(norm)), [r.name for r in self.revisions], rotation=20)
        a.set(ylabel="Σe² / noise floor", title="error across revisions")
        a.legend()
        for r in self.revisions:
            ev = r.evaluation
            b.semilogy(self.problem.freqs, ev.e2 / ev.floor, "o-", label=r.name)
        b.axhline(1.0, color="grey", ls="--")
        b.set(xlabel="frequency (Hz)", ylabel="e² / noise floor", title="error across frequency")
        b.legend()
        fig.tight_layout()
        return fig
