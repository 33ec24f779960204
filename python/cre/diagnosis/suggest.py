"""Which effect is missing: screen every effect on every plausible target, fit the
best, rank by what remains relative to the noise floor, and say it in words.

The steps, each a function of its own that :func:`suggest` runs in turn
(ranking: :mod:`cre.diagnosis.ranking`):

1. :func:`screen`: a smooth wall law on every wall alone (what each wall can
   explain: the map of :func:`cre.diagnosis.wall_map`), the first-order drop of
   every effect on the whole cavity, a move of every microphone;
2. :func:`fit_candidates`: absorber, panel and leak on the walls that explain
   most, the materials' other models and build-ups, the air's temperature and
   losses, the source's gain and position, the microphones that explain most;
   one- and two-parameter effects start from scans over their physical range;
3. :func:`rank_candidates`: the fits ranked and, when no single candidate
   reaches the noise, pairs (:mod:`cre.diagnosis.pairs`);
4. :func:`check_candidates`: on a reduced basis, the full-order check of the
   leading candidates, which enriches the basis and fits again where it fails
   (:mod:`cre.diagnosis.self_check`); then the leading candidates' intervals;
5. :func:`explain`: the answer: the best candidate if the evidence is strong
   *and* its size matters (:class:`cre.diagnosis.settings.Resolution`), else why
   nothing is worth adding. It comes after the check, whose refits can change
   the ranking and whose outcome it reports.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from cre.admittance import AdmittanceModel
from cre.diagnosis.budget import fit_in_rounds
from cre.diagnosis.effects import BulkDamping, Effect, SoundSpeed, SourceGain
from cre.diagnosis.fitting import Fit, add_uncertainty
from cre.diagnosis.joint import MaterialsOnly, WithMaterials
from cre.diagnosis.leak_effect import locate_leaks, unplaced_leaks
from cre.diagnosis.pairs import parts_alone, second_round, significant_part
from cre.diagnosis.position import screen_sensors, source_candidates
from cre.diagnosis.problem import Evaluation, ModelState, Problem
from cre.diagnosis.ranking import Candidate, noise_quantile, rank
from cre.diagnosis.screening import Screen, screen_effect, screen_smooth
from cre.diagnosis.self_check import CHECK_TOLERANCE, CheckRound, checked, full_order_check
from cre.diagnosis.settings import Resolution
from cre.diagnosis.tasks import FitRunner, FitTask, serial_fits
from cre.diagnosis.walls import AdmittanceModelFor, wall_candidates
from cre.diagnosis.words import answer

__all__ = [
    "CHECK_TOLERANCE",
    "Candidate",
    "Fitted",
    "Ranking",
    "Screening",
    "Suggestion",
    "check_candidates",
    "explain",
    "fit_candidates",
    "full_order_check",
    "rank_candidates",
    "screen",
    "suggest",
]

#: Microphones whose move is fitted (those whose screening predicts most).
N_SENSORS = 2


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
    wall_screens : list of Screen
        What each wall alone can explain (drop of ``Σe²`` with a smooth wall law).
    check_rounds : list of CheckRound
        The full-order checks of a reduced diagnosis, one per round.
    noise_quantile : float or None
        99 % quantile of the misfit (× floor) of noise alone.
    negligible : bool
        Nothing suggested because the best candidate, statistically detectable,
        is physically negligible (below its resolution).
    """

    baseline: Evaluation
    normalized: float
    candidates: list[Candidate]
    screens: list[Screen]
    best: Candidate | None
    text: str
    baseline_score: float = 0.0
    extra: dict = field(default_factory=dict)
    wall_screens: list[Screen] = field(default_factory=list)
    check_rounds: list[CheckRound] = field(default_factory=list)
    noise_quantile: float | None = None
    negligible: bool = False

    @property
    def full_order_check(self) -> list[tuple[float, float, float]]:
        """``(frequency, e² reduced, e² full)`` of the best candidate in the last
        round of the full-order check (empty for a full-order diagnosis)."""
        if not self.check_rounds or not self.candidates:
            return []
        label = self.candidates[0].effect.label
        last = self.check_rounds[-1].rows
        return [(f, r, e) for name, f, r, e in last if name == label] or [
            (f, r, e) for _, f, r, e in last
        ]

    @property
    def full_order_agrees(self) -> bool | None:
        """Whether the full-order check held (None: a full-order diagnosis)."""
        if not self.check_rounds:
            return None
        return self.check_rounds[-1].agrees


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
    refit: tuple | None = None,
    resolution: Resolution | None = None,
    build_ups: Sequence[Effect] = (),
    check_rounds: int = 3,
    pairs: bool = True,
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
        How many walls (those a smooth wall law explains most on) get absorber,
        panel and leak fits.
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
    refit : (materials, values[, nominal]), optional
        Fit every candidate together with these materials' current models
        (:class:`~cre.diagnosis.joint.WithMaterials`), from these values and
        from their nominal ones: the diagnosis of an updated model, whose
        materials may have absorbed part of what is missing. The evidence is
        then measured against the materials re-fitted alone.
    resolution : Resolution, optional
        Sizes below which an effect does not matter (default: the defaults).
    build_ups : sequence of Effect
        Other build-ups of the materials (:func:`cre.diagnosis.buildups.build_ups`).
    check_rounds : int
        On a reduced basis, enrichments allowed when the full-order check fails.
    pairs : bool
        Fit two effects at once when no single one reaches the noise.
    """
    say = progress or _silent
    runner = fits or serial_fits
    resolution = resolution or Resolution()
    say("screening", 0, 0)
    found = screen(problem, state, material_models, n_targets, effects, build_ups, runner)
    fitted = fit_candidates(problem, state, found, refit, runner, say)
    ranked = rank_candidates(
        problem, state, found, fitted, resolution, pairs, min_evidence, n_targets, runner, say
    )
    rounds = check_candidates(problem, ranked, check_rounds, say)
    for c in ranked.candidates[:n_uncertain]:
        add_uncertainty(problem, state, c.fit)
    say("ranking", len(fitted.effects), len(fitted.effects))
    return explain(problem, found, ranked, rounds, min_evidence, resolution)


def _silent(step: str, done: int, total: int) -> None:
    """A progress callback that says nothing."""


@dataclass
class Screening:
    """What :func:`screen` found.

    Attributes
    ----------
    base : Evaluation
        The unchanged model's ``e²`` at every frequency.
    effects : list of Effect
        The candidates worth fitting (or the ones asked for), not yet located.
    screens : list of Screen
        Cheap scores of every target, largest predicted drop first (empty when
        the effects were given).
    walls : list of Screen
        What each wall alone can explain with a smooth wall law.
    seeds : dict
        The smooth laws' fitted admittances per patch group, which seed the
        candidate fits on those walls.
    """

    base: Evaluation
    effects: list[Effect]
    screens: list[Screen] = field(default_factory=list)
    walls: list[Screen] = field(default_factory=list)
    seeds: dict[tuple[str, ...], np.ndarray] = field(default_factory=dict)


def screen(
    problem: Problem,
    state: ModelState,
    material_models: Mapping[str, Sequence[Mapping[str, AdmittanceModel]]] | None = None,
    n_targets: int = 2,
    effects: Sequence[Effect] | None = None,
    build_ups: Sequence[Effect] = (),
    runner: FitRunner = serial_fits,
) -> Screening:
    """Step 1: the model's misfit and, unless ``effects`` are given, the cheap scores
    of every target and the candidates worth fitting (arguments as in :func:`suggest`)."""
    found = Screening(problem.evaluate(state), [])
    if effects is None:
        effects = screened(
            problem,
            state,
            found.base,
            material_models or {},
            n_targets,
            found.screens,
            found.walls,
            runner,
            found.seeds,
        )
        effects += list(build_ups)
    found.effects = list(effects)
    return found


@dataclass
class Fitted:
    """The candidates of a screening as :func:`fit_candidates` fitted them.

    Attributes
    ----------
    effects : list of Effect
        The applicable candidates, located (holes placed) and, for a refit,
        fitted together with the materials.
    fits : list of Fit
        Their fits, in the same order.
    null : Fit or None
        For a refit, the materials re-fitted alone (the model to beat).
    joint : tuple or None
        ``(materials, current, nominal)`` of a refit.
    """

    effects: list[Effect]
    fits: list[Fit]
    null: Fit | None = None
    joint: tuple | None = None


def fit_candidates(
    problem: Problem,
    state: ModelState,
    found: Screening,
    refit: tuple | None = None,
    runner: FitRunner = serial_fits,
    say: Callable[[str, int, int], None] = _silent,
) -> Fitted:
    """Step 2: fit every applicable candidate of ``found`` (arguments as in :func:`suggest`)."""
    effects = [e for e in found.effects if e.applicable(problem, state)]
    joint = _joint(refit)
    if joint is not None:
        effects = [WithMaterials(e, *joint) for e in effects]
    # Holes are placed here (their scans), not inside the fits: the basis of a
    # reduced problem gets their points once, before any fit, so that the fits
    # give the same numbers here and on workers (which cannot grow it).
    locate_leaks(problem, state, unplaced_leaks(effects))  # side by side, one solve per stage
    effects = [e.locate(problem, state) for e in effects]
    problem.cover_points(
        np.vstack([np.zeros((0, problem.model.dim))] + [e.hole_points(problem) for e in effects])
    )
    tasks = [FitTask(e, seeds=found.seeds) for e in effects]
    null_task = [FitTask(MaterialsOnly(*joint))] if joint is not None else []
    say("fitting candidates", 0, len(tasks))
    finished = []

    def done(i: int, fit: Fit) -> None:
        finished.append(i)
        say(f"fitted {fit.effect.label}", len(finished), len(tasks) + len(null_task))

    def refined(k: int, n: int, fit: Fit) -> None:
        say(f"refined {fit.effect.label}", k, n)

    always = [False] * len(tasks) + [True] * len(null_task)
    fits = fit_in_rounds(runner, problem, state, tasks + null_task, always, done, refined)
    null = fits.pop() if null_task else None
    return Fitted(effects, fits, null, joint)


def rank_candidates(
    problem: Problem,
    state: ModelState,
    found: Screening,
    fitted: Fitted,
    resolution: Resolution | None = None,
    pairs: bool = True,
    min_evidence: float = 10.0,
    n_targets: int = 2,
    runner: FitRunner = serial_fits,
    say: Callable[[str, int, int], None] = _silent,
) -> Ranking:
    """Step 3: rank the fits and, with ``pairs``, add the pairs of effects fitted when
    no single one reaches the noise (arguments as in :func:`suggest`)."""
    ranked = Ranking(
        problem, state, found.base, fitted.null, fitted.fits, resolution or Resolution()
    )
    if pairs and fitted.effects:
        say("pairs", 0, 0)
        extra = second_round(
            problem,
            state,
            ranked.candidates,
            fitted.joint,
            runner,
            min_evidence,
            n_targets,
            walls=wall_map(found.walls, ranked.candidates, ranked.base.total, problem),
        )
        if extra:
            ranked.add(extra)
        alone = parts_alone(
            problem, state, ranked.candidates, fitted.joint, runner, ranked.resolution
        )
        if alone:
            ranked.add(alone)
    return ranked


def check_candidates(
    problem: Problem,
    ranked: Ranking,
    check_rounds: int = 3,
    say: Callable[[str, int, int], None] = _silent,
) -> list[CheckRound]:
    """Step 4: on a reduced basis, the full-order check of the leading candidates,
    which enriches the basis and fits them again where it fails (``ranked`` is
    updated); nothing on the full order."""
    if not (problem.is_reduced and ranked.candidates):
        return []
    return checked(problem, lambda: ranked.leading(), ranked.refit, check_rounds, say=say)


def explain(
    problem: Problem,
    found: Screening,
    ranked: Ranking,
    rounds: Sequence[CheckRound] = (),
    min_evidence: float = 10.0,
    resolution: Resolution | None = None,
) -> Suggestion:
    """Step 5: the answer: the best candidate if its evidence is strong and its size
    matters, and the words that say what was found (arguments as in :func:`suggest`)."""
    resolution = resolution or Resolution()
    candidates = ranked.candidates
    walls = wall_map(found.walls, candidates, ranked.base.total, problem)
    top = candidates[0] if candidates else None
    strong = top is not None and top.evidence > min_evidence
    best = top if strong and not top.negligible else None
    if strong and best is None:
        # A pair with one negligible part: the answer is its other part, fitted alone.
        part = significant_part(problem, ranked.state, top, ranked.resolution)
        label = part[0].label if part else None
        alone = next((c for c in candidates if c.effect.label == label), None)
        if alone is not None and alone.evidence > min_evidence and not alone.negligible:
            best = alone
    normalized = ranked.base.total / ranked.unit
    quantile = noise_quantile(problem.n_data) if problem.noise_known else None
    text = answer(
        normalized, candidates, best, problem.noise_known, quantile, resolution, min_evidence
    )
    text += _check_words(list(rounds))
    return Suggestion(
        ranked.base,
        normalized,
        candidates,
        found.screens,
        best,
        text,
        ranked.base_score,
        wall_screens=walls,
        check_rounds=list(rounds),
        noise_quantile=quantile,
        negligible=bool(best is None and strong and top.negligible),
    )


#: Kinds whose fitted drop counts for the map of their walls.
_WALL_KINDS = ("absorber", "panel", "leak", "admittance_model")


def wall_map(
    screens: list[Screen], candidates: Sequence[Candidate], base_total: float, problem: Problem
) -> list[Screen]:
    """What each wall can explain: the largest drop of ``Σe²`` that a wall law there
    achieved alone, the screening's smooth law or a fitted candidate on it (an
    absorber, a panel, a leak, a material's other model). A resonant panel falls
    between the smooth law's frequencies; its fit does not."""
    best = {s.name: s for s in screens}
    for c in candidates:
        if c.effect.kind not in _WALL_KINDS:
            continue
        inner = getattr(c.effect, "effect", c.effect)
        for p in getattr(inner, "patches", ()):
            drop = base_total - c.fit.total
            s = best.get(p)
            if s is not None and drop > s.predicted_drop:
                best[p] = Screen(s.name, s.patches, s.sensitivity, drop)
    return sorted(best.values(), key=lambda s: -s.predicted_drop)


def _joint(refit):
    """``(materials, current, nominal)`` of a refit, or None."""
    if refit is None:
        return None
    materials, current, *rest = refit
    return (materials, current, rest[0] if rest else None)


class Ranking:
    """The fitted candidates, ranked, and what it takes to fit the leading ones again.

    Attributes
    ----------
    candidates : list of Candidate
        Best first.
    base : Evaluation
        ``e²`` of the model as it is (on the current basis).
    base_score : float
        The unchanged model's score.
    unit : float
        What ``Σe²`` is normalized by: the noise floor, or with unknown noise
        the best fit's ``Σe²``.
    """

    def __init__(self, problem, state, base, null, fits, resolution):
        self.problem, self.state, self.resolution = problem, state, resolution
        self.base, self.null, self.fits = base, null, list(fits)
        self._rank()

    def _rank(self):
        pb = self.problem
        null_total = self.null.total if self.null is not None else self.base.total
        floor = self.base.total_floor
        self.candidates, self.base_score = rank(
            pb, self.state, self.fits, self.base.total, null_total, floor, self.resolution
        )
        best_total = min([f.total for f in self.fits] + [self.base.total, null_total])
        self.unit = floor if pb.noise_known else best_total

    def add(self, fits):
        self.fits += list(fits)
        self._rank()

    def leading(self, n: int = 3) -> list[Candidate]:
        return self.candidates[:n]

    def refit(self, lead: list[Candidate]) -> None:
        """Fit the leading candidates (and the null model) again from their values on
        the grown basis, and evaluate the others there."""
        from cre.diagnosis.fitting import fit_effect, reevaluate

        pb, state = self.problem, self.state
        again = {id(c.fit) for c in lead}
        self.fits = [
            fit_effect(
                pb,
                state,
                f.effect,
                starts=[f.effect.vector(f.values)],
                max_iterations=40,
                uncertainty=False,
            )
            if id(f) in again
            else reevaluate(pb, state, f)
            for f in self.fits
        ]
        self.base = pb.evaluate(state)
        if self.null is not None:
            self.null = fit_effect(
                pb,
                state,
                self.null.effect,
                starts=[self.null.effect.vector(self.null.values)],
                max_iterations=40,
                uncertainty=False,
            )
        self._rank()


def _check_words(rounds: list[CheckRound]) -> str:
    if not rounds:
        return ""
    last = rounds[-1]
    at = ", ".join(sorted({f"{f:g}" for _, f, _, _ in last.rows}, key=float))
    grown = (
        f" after {len(rounds) - 1} enrichment(s) of the basis at the candidates' states "
        f"(r = {rounds[0].basis_size} → {last.basis_size})"
        if len(rounds) > 1
        else ""
    )
    if last.agrees:
        return (
            f" (Reduced model checked against the full-order CRE at {at} Hz{grown}: e² "
            f"within {100 * last.worst:.2g}%.)"
        )
    return (
        f" WARNING: at the leading candidates' states the reduced model's e² still differs "
        f"from the full-order one by up to {100 * last.worst:.3g}% ({at} Hz){grown}: the "
        "basis is not accurate there and this ranking cannot be trusted; diagnose on the "
        "full order (cre diagnose --full-order)."
    )


def screened(
    problem, state, base, material_models, n_targets, screens, walls, runner, seeds
) -> list[Effect]:
    """The candidates worth fitting; fills ``screens`` (every cheap score) and ``walls``
    (what each wall alone explains)."""
    driven = problem.driven_patches()
    candidates_walls = [p for p in problem.patch_names if p not in driven]
    walls += screen_smooth(problem, state, base, candidates_walls, fits=runner, seeds=seeds)
    walls.sort(key=lambda s: -s.predicted_drop)
    cavity = [SoundSpeed(), BulkDamping(), SourceGain(problem.functional.n_loads)]
    cavity = [e for e in cavity if e.applicable(problem, state)]
    glob = [screen_effect(problem, state, e) for e in cavity]
    sensors = screen_sensors(problem, state, base)
    screens.extend(sorted(walls + glob + [s for s, _ in sensors], key=lambda s: -s.predicted_drop))
    rigid = [
        s for s in walls if np.all(state.admittance[:, problem.patch_names.index(s.name)] == 0)
    ]
    effects: list[Effect] = wall_candidates(problem, [s.name for s in rigid[:n_targets]])
    for material, options in material_models.items():
        effects += [AdmittanceModelFor(material, models) for models in options]
    moved = [e for s, e in sorted(sensors, key=lambda t: -t[0].predicted_drop)[:N_SENSORS]]
    return effects + cavity + moved + source_candidates(problem)
