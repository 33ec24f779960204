"""Ranking fitted candidates: information criterion, probability, practical size.

Ranking follows the cautions of theory §6: error maps are smeared with few
sensors and a wrong effect can remove most of a large error, so candidates are
*fitted* and ranked by an information criterion on the misfit that remains,
counted in noise-floor units: with ``χ² = n_data · Σe² / floor`` (expectation
``n_data`` for a correct model) the score is ``χ² + (k/2) ln(2 n_data)`` (BIC in
units of −log-likelihood for complex data, ``k`` real parameters). The
probabilities quoted are the normalized ``exp(−score)`` of the fitted candidates.

Statistics alone do not say an effect matters: air 0.08 K warmer than the
model can lower the score of a control measurement by more than the evidence
threshold. Each candidate also gets its fitted size in units of the effect's
resolution (:class:`cre.diagnosis.settings.Resolution`); below 1 it is
*statistically detectable but physically negligible*.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from cre.diagnosis.effects import Effect
from cre.diagnosis.fitting import Fit
from cre.diagnosis.problem import ModelState, Problem, chi2_scale
from cre.diagnosis.settings import Resolution


@dataclass
class Candidate:
    """A fitted candidate effect and its standing.

    Attributes
    ----------
    fit : Fit
    normalized : float
        ``Σe²/floor`` after adding the effect (1: down to the noise).
    drop : float
        Fraction of ``Σe²`` removed, ``1 − Σe²_after/Σe²_before``.
    explained : float
        Fraction of the error above the noise floor that it removes (0 to 1).
    score : float
        ``χ² + (k/2) ln(2 n_data)``; lower is better.
    probability : float
        Share of ``exp(−score)`` among the fitted candidates.
    evidence : float
        How much lower its score is than the model's without it.
    size : float
        The fitted effect's size in units of its resolution (< 1: negligible).
    """

    fit: Fit
    normalized: float
    drop: float
    explained: float
    score: float
    probability: float = 0.0
    evidence: float = 0.0
    size: float = float("inf")

    @property
    def effect(self) -> Effect:
        return self.fit.effect

    @property
    def own_values(self) -> dict[str, float]:
        """The candidate's own parameters, without materials re-fitted with it."""
        own = getattr(self.effect, "own_values", None)
        return own(self.fit.values) if own else dict(self.fit.values)

    @property
    def negligible(self) -> bool:
        return self.size < 1.0


def rank(
    problem: Problem,
    state: ModelState,
    fits: Sequence[Fit],
    base_total: float,
    null_total: float,
    floor: float,
    resolution: Resolution,
) -> tuple[list[Candidate], float]:
    """Candidates best first, and the score of the model without any of them.

    ``base_total``: ``Σe²`` of the model as it is; ``null_total``: with its
    materials re-fitted alone (the baseline of candidates fitted with them).
    """
    best_total = min([f.total for f in fits] + [base_total, null_total])
    scale = chi2_scale(problem, floor, best_total)
    penalty = 0.5 * np.log(2 * problem.n_data)
    unit = floor if problem.noise_known else best_total
    base_score = scale * min(base_total, null_total)
    out = []
    excess = max(base_total - floor, 1e-300)
    for f in fits:
        score = scale * f.total + penalty * f.n_params
        c = Candidate(
            fit=f,
            normalized=f.total / unit,
            drop=1.0 - f.total / base_total,
            explained=float(np.clip((base_total - f.total) / excess, 0.0, 1.0)),
            score=score,
            evidence=base_score - score,
        )
        c.size = float(f.effect.relative_size(problem, state, f.values, resolution))
        out.append(c)
    out.sort(key=lambda c: c.score)
    if out:
        s = np.array([c.score for c in out])
        w = np.exp(-(s - s.min()))
        for c, p in zip(out, w / w.sum(), strict=True):
            c.probability = float(p)
    return out, base_score


def noise_quantile(n_data: int, level: float = 0.99) -> float:
    """The ``level`` quantile of ``Σe²/floor`` for noise alone.

    With ``W = 1/σ²`` and complex Gaussian noise, a correct model's
    ``Σe²/floor`` is close to ``χ²(2 n_data) / (2 n_data)`` (exact when the
    model-error term ``βS`` is small; wider otherwise).
    """
    dof = 2 * max(int(n_data), 1)
    return float(chi2.ppf(level, dof) / dof)


def resolution_text(kind: str, resolution: Resolution) -> str:
    """The resolution of an effect kind in words (``"0.5 K"``)."""
    r = resolution
    parts = {
        "sound_speed": f"{r.temperature_change:g} K",
        "bulk_damping": f"a loss factor of {r.loss_factor:g}",
        "source_gain": f"±{100 * r.magnitude:g} % and ±{r.phase:g}°",
        "sensor_position": f"{100 * r.position:g} cm",
        "source_position": f"{100 * r.position:g} cm",
    }
    walls = f"|ρc·a| of {r.admittance:g}"
    return " and ".join(parts.get(k, walls) for k in kind.split("+"))
