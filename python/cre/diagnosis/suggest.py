"""Which effect is missing: screen every effect on every plausible target, fit the
best, rank by what remains relative to the noise floor, and say it in words.

Ranking follows the cautions of theory §6: error maps are smeared with few
sensors and a wrong effect can remove most of a large error, so candidates are
*fitted* and ranked by an information criterion on the misfit that remains,
counted in noise-floor units: with ``χ² = n_data · Σe² / floor`` (expectation
``n_data`` for a correct model) the score is ``χ² + (k/2) ln(2 n_data)`` (BIC in
units of −log-likelihood for complex data, ``k`` real parameters). An effect is
suggested only if it beats the unchanged model by ``min_evidence``; the
probabilities quoted are the normalized ``exp(−score)`` of the fitted candidates.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from cre.admittance import AdmittanceModel
from cre.diagnosis.effects import BulkDamping, Effect, SoundSpeed, SourceGain
from cre.diagnosis.fitting import Fit, add_uncertainty
from cre.diagnosis.free_wall import smooth_key
from cre.diagnosis.joint import MaterialsOnly, WithMaterials
from cre.diagnosis.problem import Evaluation, ModelState, Problem, chi2_scale
from cre.diagnosis.screening import Screen, screen_effect
from cre.diagnosis.tasks import FitRunner, FitTask, serial_fits
from cre.diagnosis.walls import AdmittanceModelFor, SmoothWall, wall_candidates
from cre.reduced.certificate import E2_TOLERANCE

#: Relative difference of e² between the reduced and the full-order CRE
#: above which a reduced diagnosis says its answer cannot be trusted (the
#: certificate's default tolerance).
CHECK_TOLERANCE = E2_TOLERANCE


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
    """

    fit: Fit
    normalized: float
    drop: float
    explained: float
    score: float
    probability: float = 0.0

    @property
    def effect(self) -> Effect:
        return self.fit.effect


@dataclass
class Suggestion:
    """The answer of :func:`suggest`.

    Attributes
    ----------
    baseline : Evaluation
        ``e²`` of the model as it is.
    normalized : float
        ``Σe²/floor`` of the model as it is.
    candidates : list of Candidate
        Fitted candidates, best first.
    screens : list of Screen
        Cheap scores of every target, largest predicted drop first.
    best : Candidate or None
        The suggested effect, None when nothing is worth adding.
    text : str
        What was found, how sure, and how to add it.
    full_order_check : list of tuple
        With a reduced functional: ``(frequency, e² reduced, e² full)`` of the
        suggested (or best) candidate at the frequencies it weighs most.
    """

    baseline: Evaluation
    normalized: float
    candidates: list[Candidate]
    screens: list[Screen]
    best: Candidate | None
    text: str
    baseline_score: float = 0.0
    extra: dict = field(default_factory=dict)
    full_order_check: list[tuple[float, float, float]] = field(default_factory=list)

    @property
    def full_order_agrees(self) -> bool | None:
        """Whether the full-order check held (None: a full-order diagnosis)."""
        if not self.full_order_check:
            return None
        return all(abs(r - f) <= CHECK_TOLERANCE * abs(f) for _, r, f in self.full_order_check)


def suggest(
    problem: Problem,
    state: ModelState,
    material_models: Mapping[str, Sequence[Mapping[str, AdmittanceModel]]] | None = None,
    n_targets: int = 2,
    min_evidence: float = 10.0,
    effects: Sequence[Effect] | None = None,
    n_uncertain: int = 3,
    progress: Callable[[str, int, int], None] | None = None,
    fits: FitRunner | None = None,
    refit: tuple[Sequence[AdmittanceModelFor], Sequence[np.ndarray]] | None = None,
) -> Suggestion:
    """Rank candidate effects and suggest the one that is missing, if any.

    Parameters
    ----------
    problem : Problem
        Functional, diagnosis frequencies, measurements.
    state : ModelState
        The model as it is (see :meth:`Problem.nominal_state`).
    material_models : mapping, optional
        For each material, alternative admittance models to try, each as
        ``{patch: AdmittanceModel}`` with its thicknesses fixed.
    n_targets : int
        How many patches (best cheap score first) get absorber, panel and leak fits.
    min_evidence : float
        How much the best candidate's score must beat the unchanged model's
        (−log-likelihood units; 10 is "very strong" evidence).
    effects : sequence of Effect, optional
        Fit exactly these instead of screening.
    n_uncertain : int
        How many of the best candidates get confidence intervals.
    progress : callable, optional
        ``progress(step, done, total)``.
    fits : callable, optional
        Runs the screening and candidate fits (see :mod:`cre.diagnosis.tasks`);
        default :func:`~cre.diagnosis.tasks.serial_fits`, in this process.
    refit : (materials, values), optional
        Fit every candidate together with these materials' current models
        (:class:`~cre.diagnosis.joint.WithMaterials`), from these values: the
        diagnosis of an updated model, whose materials may have absorbed part
        of what is missing. The evidence is then measured against the
        materials re-fitted alone.
    """
    say = progress or (lambda *a: None)
    runner = fits or serial_fits
    say("screening", 0, 0)
    base = problem.evaluate(state)
    floor = base.total_floor
    screens: list[Screen] = []
    seeds: dict[tuple[str, ...], np.ndarray] = {}
    if effects is None:
        effects = _screened(problem, state, base, material_models or {}, n_targets, screens,
                            runner, seeds)  # fmt: skip
    effects = [e for e in effects if e.applicable(problem, state)]
    if refit is not None:
        effects = [WithMaterials(e, *refit) for e in effects]
        null_task = [FitTask(MaterialsOnly(*refit))]
    else:
        null_task = []
    # Holes are placed here (their scans), not inside the fits: the basis of a
    # reduced problem gets their points once, before any fit, so that the fits
    # give the same numbers here and on workers (which cannot grow it).
    effects = [e.locate(problem, state) for e in effects]
    problem.cover_points(
        np.vstack([np.zeros((0, problem.model.dim))] + [e.hole_points(problem) for e in effects])
    )
    tasks = [FitTask(e, seeds=seeds) for e in effects] + null_task
    say("fitting candidates", 0, len(tasks))
    finished = []

    def done(i: int, fit: Fit) -> None:
        finished.append(i)
        say(f"fitted {fit.effect.label}", len(finished), len(tasks))

    fitted = runner(problem, state, tasks, done)
    # Without a refit the null model is the unchanged one; with it, the materials
    # re-fitted alone.
    null_total = fitted.pop().total if null_task else base.total
    say("ranking", len(effects), len(effects))
    best_total = min([f.total for f in fitted] + [base.total, null_total])
    scale = chi2_scale(problem, floor, best_total)
    penalty = 0.5 * np.log(2 * problem.n_data)
    candidates = []
    for f in fitted:
        excess = max(base.total - floor, 1e-300)
        candidates.append(Candidate(
            fit=f,
            normalized=f.total / (floor if problem.noise_known else best_total),
            drop=1.0 - f.total / base.total,
            explained=float(np.clip((base.total - f.total) / excess, 0.0, 1.0)),
            score=scale * f.total + penalty * f.n_params,
        ))  # fmt: skip
    candidates.sort(key=lambda c: c.score)
    if candidates:
        s = np.array([c.score for c in candidates])
        w = np.exp(-(s - s.min()))
        for c, p in zip(candidates, w / w.sum(), strict=True):
            c.probability = float(p)
    for c in candidates[:n_uncertain]:
        add_uncertainty(problem, state, c.fit)
    base_score = scale * min(base.total, null_total)
    best = candidates[0] if candidates and base_score - candidates[0].score > min_evidence else None
    normalized = base.total / (floor if problem.noise_known else best_total)
    text = _words(normalized, candidates, best, base_score, problem.noise_known)
    check = []
    if problem.is_reduced and candidates:
        say("full-order check", len(effects), len(effects))
        check = full_order_check(problem, (best or candidates[0]).fit)
        worst = max(abs(r - f) / abs(f) for _, r, f in check)
        at = ", ".join(f"{f:g}" for f, _, _ in check)
        if worst <= CHECK_TOLERANCE:
            text += (f" (Reduced model checked against the full-order CRE at {at} Hz: "
                     f"e² within {100 * worst:.2g}%.)")  # fmt: skip
        else:
            text += (f" WARNING: at the suggested state the reduced model's e² differs from "
                     f"the full-order one by up to {100 * worst:.3g}% ({at} Hz): the basis is "
                     "not accurate there and this ranking cannot be trusted. Enrich the basis "
                     "at that state (cre.reduced.enrich) or add static corrections for the "
                     "candidate patches, and diagnose again.")  # fmt: skip
    return Suggestion(base, normalized, candidates, screens, best, text, base_score,
                      full_order_check=check)  # fmt: skip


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


def _screened(problem, state, base, material_models, n_targets, screens, runner,
              seeds) -> list[Effect]:  # fmt: skip
    driven = problem.driven_patches()
    rigid = [p for m, p in enumerate(problem.patch_names)
             if np.all(state.admittance[:, m] == 0) and p not in driven]  # fmt: skip
    walls = screen_smooth(problem, state, base, rigid, fits=runner, seeds=seeds)
    cavity = [SoundSpeed(), BulkDamping(), SourceGain(problem.functional.n_loads)]
    glob = [screen_effect(problem, state, e) for e in cavity]
    screens.extend(sorted(walls + glob, key=lambda s: -s.predicted_drop))
    chosen = sorted(walls, key=lambda s: -s.predicted_drop)[:n_targets]
    effects: list[Effect] = wall_candidates(problem, [s.name for s in chosen])
    for material, options in material_models.items():
        effects += [AdmittanceModelFor(material, models) for models in options]
    return effects + cavity


def screen_smooth(problem: Problem, state: ModelState, base: Evaluation,
                  patches: Sequence[str], max_iterations: int = 25,
                  fits: FitRunner | None = None,
                  seeds: dict | None = None) -> list[Screen]:  # fmt: skip
    """Fit the generic :class:`~cre.diagnosis.walls.SmoothWall` to each patch; the
    drop of ``Σe²`` it achieves is the patch's screening score.

    Each patch's fitted smooth admittance is kept in the problem's cache (and
    in ``seeds``, by patch group) as the start of its free-wall fit.
    """
    f_c = float(np.sqrt(problem.freqs.min() * problem.freqs.max()))
    walls = [SmoothWall([p], f_c) for p in patches]
    tasks = [FitTask(w, starts=[w.default()], max_iterations=max_iterations) for w in walls]
    out = []
    for p, wall, fit in zip(patches, walls, (fits or serial_fits)(problem, state, tasks),
                            strict=True):  # fmt: skip
        a = wall.admittance(problem, wall.vector(fit.values))[0][:, 0]
        problem.cache[smooth_key((p,), state)] = a
        if seeds is not None:
            seeds[(p,)] = a
        sens = sum(float(np.hypot(*r.grad_patch[p])) for r in base.results) / problem.rho_c
        out.append(Screen(p, (p,), sens, base.total - fit.total))
    return out


def _words(normalized, candidates, best, base_score, noise_known) -> str:
    unit = "the noise floor" if noise_known else "the best fit's misfit (noise unknown)"
    head = f"The model's misfit is {normalized:.3g} × {unit}."
    if best is None:
        if normalized < 2.0 or not candidates:
            return head + " It explains the data down to the noise: nothing to add."
        c = candidates[0]
        return head + (f" No candidate explains it convincingly (best: {c.effect.label}, "
                       f"{c.normalized:.3g} × floor after); the missing effect may not be "
                       "among the candidates.")  # fmt: skip
    parts = [f"{c.effect.label} explains {100 * c.explained:.0f}% of the excess error "
             f"(→ {c.normalized:.3g} × floor)" for c in candidates[:3]]  # fmt: skip
    sure = best.probability
    confidence = "almost certain" if sure > 0.99 else "likely" if sure > 0.8 else "uncertain"
    fitted = best.effect.describe(best.fit.values)
    within = (
        " That is down to the noise."
        if best.normalized < 2.0
        else (" Something remains above the noise: diagnose again after adding it.")
    )
    return (
        f"{head} Found: {fitted}. "
        + "; ".join(parts)
        + f". Confidence: {confidence} (probability {sure:.2f} among the fitted "
        f"candidates).{within} To add it: {best.effect.how_to_add(best.fit.values)}"
    )
