"""What a diagnosis found, in words: misfits in one unit (× the noise floor) throughout."""

from __future__ import annotations

from collections.abc import Sequence

from cre.diagnosis.ranking import Candidate, resolution_text
from cre.diagnosis.settings import Resolution


def misfit_head(normalized: float, noise_known: bool, quantile: float | None) -> str:
    """``The model's misfit is 1.19 × the noise floor (…).``"""
    if not noise_known:
        return (
            f"The model's misfit is {normalized:.3g} × the best fit's misfit (the noise "
            "levels are unknown, so the noise floor is estimated from the best fit)."
        )
    text = f"The model's misfit is {normalized:.3g} × the noise floor"
    if quantile is not None and normalized <= quantile:
        text += (
            f", within what noise alone explains (99 % of noise-only misfits of these "
            f"data stay below {quantile:.3g} × the floor)"
        )
    return text + "."


def answer(
    normalized: float,
    candidates: Sequence[Candidate],
    best: Candidate | None,
    noise_known: bool,
    quantile: float | None,
    resolution: Resolution,
    min_evidence: float,
) -> str:
    """The answer: what was found and how sure, or why nothing is worth adding.

    When ``best`` is not the first candidate, the first is a pair with a
    negligible part (:func:`cre.diagnosis.pairs.significant_part`): both say
    that ``best`` is there, so the confidence is their probabilities together.
    """
    head = misfit_head(normalized, noise_known, quantile)
    if best is None:
        top = candidates[0] if candidates else None
        if top is not None and top.evidence > min_evidence and top.negligible:
            return head + (
                f" Nothing worth adding: {top.effect.describe(top.fit.values)} is statistically "
                "detectable but physically negligible (below the resolution of "
                f"{resolution_text(top.effect.kind, resolution)}; "
                f"→ {top.normalized:.3g} × floor)."
            )
        if normalized < 2.0:
            return head + " It explains the data down to the noise: nothing worth adding."
        if top is None:
            return head + " Nothing worth adding was found among the candidates."
        return head + (
            f" No candidate explains it convincingly (best: {top.effect.label}, "
            f"{top.normalized:.3g} × floor after); the missing effect may not be "
            "among the candidates."
        )
    parts = [
        f"{c.effect.label} explains {100 * c.explained:.0f}% of the excess error "
        f"(→ {c.normalized:.3g} × floor)"
        for c in candidates[:3]
    ]
    top = candidates[0]
    sure = best.probability + (top.probability if top is not best else 0.0)
    confidence = "almost certain" if sure > 0.99 else "likely" if sure > 0.8 else "uncertain"
    fitted = best.effect.describe(best.fit.values)
    within = (
        " That is down to the noise."
        if best.normalized < 2.0
        else " Something remains above the noise: diagnose again after adding it."
    )
    if top is not best:
        pair = getattr(top.effect, "effect", top.effect)  # without the materials
        other = next(p for p in pair.parts if p.label != best.effect.label)
        within += (
            f" With {other.label} beside it the fit is a little closer (→ "
            f"{top.normalized:.3g} × floor), but {other.label} is physically negligible "
            f"(below {resolution_text(other.kind, resolution)})."
        )
    return (
        f"{head} Found: {fitted}. "
        + "; ".join(parts)
        + f". Confidence: {confidence} (probability {sure:.2f} among the fitted "
        f"candidates).{within} To add it: {best.effect.how_to_add(best.fit.values)}"
    )
