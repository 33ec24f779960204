"""Competing explanations of the data: candidate effects, fitted, as states of the model.

A hypothesis is an effect of :mod:`cre.diagnosis` (an absorber, a panel or a
leak on a patch, a temperature change, bulk damping) with its fitted
parameters, added to the model's state. They come from a ``diagnosis.json``
(its best candidates, with the values it fitted) or are named on the command
line (``absorber:roof``) and fitted here to the study's measurements.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cre.diagnosis.effects import BulkDamping, Effect, SoundSpeed, StateDerivative
from cre.diagnosis.fitting import fit_effect
from cre.diagnosis.problem import ModelState, Problem
from cre.diagnosis.walls import Absorber, Panel, SpreadLeak

#: The effects a plan can tell apart, by their diagnosis.json name; those on a
#: patch take it as their target.
WALL_EFFECTS = {"absorber": Absorber, "panel": Panel, "leak": SpreadLeak}
CAVITY_EFFECTS = {"sound_speed": SoundSpeed, "bulk_damping": BulkDamping}


class HypothesisError(ValueError):
    """A candidate effect that cannot be planned for; the message says which and why."""


@dataclass
class Hypothesis:
    """One explanation: an effect with its values, and the state it gives.

    Attributes
    ----------
    label : str
        ``absorber on roof``.
    effect : Effect
    values : dict of str to float
        Its parameters (physical units).
    state : ModelState
        The base state with the effect.
    derivative : StateDerivative
        The state's derivatives with respect to the effect's parameters in the
        fitter's internal units (``ln θ`` or ``θ/scale``).
    """

    label: str
    effect: Effect
    values: dict[str, float]
    state: ModelState
    derivative: StateDerivative


def effect_of(kind: str, target: str | None, patches) -> Effect:
    """The effect called ``kind`` (diagnosis.json's name) on ``target``.

    Raises
    ------
    HypothesisError
        For a kind the plan cannot rebuild, or a patch the mesh lacks.
    """
    if kind in WALL_EFFECTS:
        if target not in patches:
            raise HypothesisError(
                f"{kind} on {target!r}: the mesh has no patch {target!r}; its "
                f"patches are {', '.join(patches)}"
            )
        return WALL_EFFECTS[kind](target)
    if kind in CAVITY_EFFECTS:
        return CAVITY_EFFECTS[kind]()
    known = ", ".join([*WALL_EFFECTS, *CAVITY_EFFECTS])
    raise HypothesisError(f"cre plan cannot tell apart {kind!r} candidates; it knows {known}")


def parse_named(text: str, patches) -> list[Effect]:
    """``"absorber:roof,panel:roof"`` (or ``sound_speed``) as effects.

    Raises
    ------
    HypothesisError
        For a malformed item, an unknown kind or patch, or fewer than two.
    """
    effects = []
    for item in (p.strip() for p in text.split(",")):
        if not item:
            continue
        kind, _, target = item.partition(":")
        if kind in WALL_EFFECTS and not target:
            raise HypothesisError(f"{item!r}: a {kind} needs a patch, e.g. {kind}:roof")
        effects.append(effect_of(kind, target or None, patches))
    if len(effects) < 2:
        raise HypothesisError(
            f"{text!r}: name at least two candidate effects to tell apart, "
            "e.g. absorber:roof,panel:roof"
        )
    return effects


def read_candidates(path: str | Path, patches, n: int = 2) -> list[tuple[Effect, dict]]:
    """The ``n`` best candidates of a ``diagnosis.json`` the plan can rebuild, with
    their fitted values (those of the effect itself; materials fitted with it
    stay at the state the plan starts from).

    Raises
    ------
    HypothesisError
        If the file is unreadable or has fewer than two usable candidates.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        candidates = data["candidates"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise HypothesisError(f"{path}: not a readable diagnosis.json ({exc})") from None
    out, skipped = [], []
    for c in candidates:
        try:
            effect = effect_of(c["effect"], c.get("target"), patches)
        except HypothesisError as exc:
            skipped.append(str(exc))
            continue
        names = [p.name for p in effect.parameters]
        values = {k: float(v) for k, v in (c.get("parameters") or {}).items() if k in names}
        if set(values) != set(names):
            skipped.append(
                f"{effect.label}: its parameters {sorted(c.get('parameters') or {})} "
                f"are not those of the effect ({', '.join(names)})"
            )
            continue
        out.append((effect, values))
        if len(out) == n:
            return out
    why = f" ({'; '.join(skipped)})" if skipped else ""
    raise HypothesisError(f"{path}: fewer than two candidates to tell apart{why}")


def make_hypothesis(
    problem: Problem, base: ModelState, effect: Effect, values: dict[str, float]
) -> Hypothesis:
    """The state of ``effect`` at ``values`` on ``base`` and its derivatives in internal units."""
    x = effect.vector(values)
    state, d = effect.apply(problem, base, x)
    # A parameter on one of its bounds keeps its derivative: the rival may move
    # inward, and the rounds of discrimination refit it where it goes.
    scale = np.array([p.dphys(v) for p, v in zip(effect.parameters, x, strict=True)])
    internal = StateDerivative(
        admittance=None if d.admittance is None else d.admittance * scale,
        sound_speed=None if d.sound_speed is None else d.sound_speed * scale,
        load_gain=None if d.load_gain is None else d.load_gain * scale,
    )
    return Hypothesis(effect.label, effect, dict(values), state, internal)


def fitted(problem: Problem, base: ModelState, effect: Effect) -> dict[str, float]:
    """``effect``'s parameters fitted to the measurements of ``problem`` (cre.diagnosis)."""
    fit = fit_effect(problem, base, effect, uncertainty=False)
    return fit.values


def hypotheses_of(plan_problem, spec: str, n: int = 2) -> list[Hypothesis]:
    """The hypotheses of ``--discriminate``: a ``diagnosis.json`` (its ``n`` best
    candidates with their fitted values) or named effects (``absorber:roof,panel:roof``)
    fitted here to the study's measurements.

    Parameters
    ----------
    plan_problem : PlanProblem
    spec : str
        A path ending in ``.json``, or the named effects.
    n : int
        Candidates taken from a ``diagnosis.json``.

    Raises
    ------
    HypothesisError, StudyError
    """
    pb = plan_problem.diagnosis_problem()
    base = plan_problem.state
    names = list(plan_problem.model.patch_names)
    if spec.lower().endswith(".json"):
        pairs = read_candidates(spec, names, n)
    else:
        pairs = [(e, fitted(pb, base, e)) for e in parse_named(spec, names)]
    return [make_hypothesis(pb, base, e, v) for e, v in pairs]
