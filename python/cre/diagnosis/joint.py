"""Candidate effects fitted together with the materials' current models.

After an update, the fitted materials may have absorbed part of a missing
effect: with absorption missing on the roof, stage 1 gives the seat more
absorption than it has, and stage 2 fits that. A candidate fitted on top of
those materials held fixed then explains only part of the error (measured on
the demo cabin: the roof absorber left 385 × the noise floor instead of
1.05 ×), so after an update each candidate is fitted jointly with the
parameters of the materials' current models, starting from the update's
values. The materials' parameters are not counted in the candidate's
information criterion: the model had them before; the evidence threshold is
taken against the materials re-fitted alone (:class:`MaterialsOnly`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from cre.diagnosis.effects import Effect, StateDerivative
from cre.diagnosis.forms import material_edit
from cre.diagnosis.problem import ModelState, Problem
from cre.diagnosis.walls import AdmittanceModelFor


class WithMaterials(Effect):
    """``effect`` with the parameters of ``materials`` free as well.

    Parameters
    ----------
    effect : Effect
        The candidate; its parameters come first.
    materials : sequence of AdmittanceModelFor
        The materials' current models (a candidate model for one of them
        replaces it, so that material is left out).
    current : sequence of ndarray
        Their current parameter values (physical), the start of the fit.
    nominal : sequence of ndarray, optional
        Their nominal values (the study's): a second group of starts. An update
        that lacked the effect may have taken the materials far from where
        they are (a carpet driven to its largest flow resistivity to absorb
        warm air), and the minimum with the effect may lie near the nominal
        values instead.
    """

    def __init__(
        self,
        effect: Effect,
        materials: Sequence[AdmittanceModelFor],
        current: Sequence[np.ndarray],
        nominal: Sequence[np.ndarray] | None = None,
    ):
        # A candidate model for a material (alone or in a pair) replaces its current one.
        replaced = {
            e.target for e in getattr(effect, "parts", (effect,)) if e.kind == "admittance_model"
        }
        keep = [i for i, m in enumerate(materials) if m.target not in replaced]
        self.effect = effect
        self.materials = [materials[i] for i in keep]
        self.current = [np.asarray(current[i], dtype=float) for i in keep]
        self.nominal = (
            None if nominal is None else [np.asarray(nominal[i], dtype=float) for i in keep]
        )
        self.kind, self.target = effect.kind, effect.target
        self.parameters = tuple(effect.parameters) + tuple(
            replace(p, name=f"{m.target}.{p.name}") for m in self.materials for p in m.parameters
        )

    @property
    def label(self) -> str:
        return self.effect.label

    @property
    def n_counted(self) -> int:
        return self.effect.n_counted

    def _split(self, x: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        k = self.effect.n_params
        parts, at = [], k
        for m in self.materials:
            parts.append(x[at : at + m.n_params])
            at += m.n_params
        return x[:k], parts

    def own_values(self, values: dict[str, float]) -> dict[str, float]:
        """The candidate's own parameters among ``values``."""
        return {p.name: values[p.name] for p in self.effect.parameters}

    def applicable(self, problem: Problem, state: ModelState) -> bool:
        return self.effect.applicable(problem, state)

    def relative_size(self, problem, state, values, resolution):
        return self.effect.relative_size(problem, state, self.own_values(values), resolution)

    def apply(self, problem, state, x):
        xe, xm = self._split(np.asarray(x, dtype=float))
        s = state
        columns = []
        for m, xi in zip(self.materials, xm, strict=True):
            s, d = m.apply(problem, s, xi)
            columns.append(d.admittance)
        before = s.density_ratio
        new, de = self.effect.apply(problem, s, xe)
        # An effect that changes the air's density scales every wall admittance
        # by the ratio, the materials' new ones included.
        factor = (new.density_ratio / before)[:, None, None]
        n_f, n_p = state.admittance.shape
        k = self.n_params
        ke = self.effect.n_params
        adm = np.zeros((n_f, n_p, k), dtype=complex)
        if de.admittance is not None:
            adm[..., :ke] = de.admittance
        at = ke
        for col in columns:
            adm[..., at : at + col.shape[-1]] = col * factor
            at += col.shape[-1]
        out = StateDerivative(admittance=adm)
        if de.sound_speed is not None:
            out.sound_speed = np.zeros((n_f, k), dtype=complex)
            out.sound_speed[:, :ke] = de.sound_speed
        if de.load_gain is not None:
            out.load_gain = np.zeros(state.load_gain.shape + (k,), dtype=complex)
            out.load_gain[..., :ke] = de.load_gain
        if de.point_admittance is not None:
            out.point_admittance = np.zeros(new.point_admittance.shape + (k,), dtype=complex)
            out.point_admittance[..., :ke] = de.point_admittance
        for name in ("sensor_offset", "source_offset"):
            d = getattr(de, name)
            if d is not None:
                padded = np.zeros(d.shape[:-1] + (k,))
                padded[..., :ke] = d
                setattr(out, name, padded)
        return new, out

    def starts(self, problem, state):
        return [x for group in self.start_groups(problem, state) for x in group]

    def start_groups(self, problem, state) -> list[list[np.ndarray]]:
        """Starts from the materials' current values and, if they differ, from their
        nominal ones (the effect's own starts made at each); a fit refines the
        best of each group."""
        groups = [
            [
                np.concatenate([np.asarray(s, dtype=float), *self.current])
                for s in self.effect.starts(problem, state)
            ]
        ]
        if self.nominal is None or all(
            np.allclose(a, b, rtol=1e-6) for a, b in zip(self.nominal, self.current, strict=True)
        ):
            return groups
        # An effect whose starts come from a scan of e² (the air's temperature) scans
        # again with the nominal materials; a wall law's starts (fitted to the free
        # admittance of its patches) are kept.
        own = (
            self.effect.starts(problem, self._nominal_state(problem, state))
            if getattr(self.effect, "rescan", False)
            else [g[: self.effect.n_params] for g in groups[0]]
        )
        groups.append([np.concatenate([np.asarray(s, dtype=float), *self.nominal]) for s in own])
        return groups

    def _nominal_state(self, problem, state):
        # Kept in the problem's cache: the free-wall cache is keyed by the state's id.
        key = ("materials at nominal", id(state), tuple(m.target for m in self.materials))
        if key not in problem.cache:
            s = state
            for m, x in zip(self.materials, self.nominal, strict=True):
                s, _ = m.apply(problem, s, x)
            problem.cache[key] = (state, s)
        return problem.cache[key][1]

    def locate(self, problem, state):
        # The candidate is placed on the state as it is, the materials at their
        # current values (the scan does not move them).
        located = self.effect.locate(problem, state)
        if located is self.effect:
            return self
        out = WithMaterials(located, [], [])
        out.materials, out.current, out.parameters = self.materials, self.current, self.parameters
        return out

    def hole_points(self, problem):
        return self.effect.hole_points(problem)

    def describe(self, values):
        again = "; ".join(
            m.describe({p.name: values[f"{m.target}.{p.name}"] for p in m.parameters})
            for m in self.materials
        )
        text = self.effect.describe(self.own_values(values))
        return text + (f" [materials re-fitted with it: {again}]" if again else "")

    def how_to_add(self, values):
        # The materials' new values need not be pasted: cre update after adding
        # the effect fits them again (cre diagnose --revise writes them).
        names = ", ".join(repr(m.target) for m in self.materials)
        note = (
            f"\n# fitted together with {names} re-fitted; run cre update after adding it"
            if self.materials
            else ""
        )
        return self.effect.how_to_add(self.own_values(values)) + note

    def study_edits(self, values):
        """The candidate's form, then each re-fitted material's values (its
        current model first, :func:`cre.diagnosis.forms.material_edit`)."""
        out = list(self.effect.study_edits(self.own_values(values)))
        for m in self.materials:
            own = {p.name: values[f"{m.target}.{p.name}"] for p in m.parameters}
            free = {k: v for k, v in own.items() if k not in ("thickness", "air_gap_thickness")}
            out.append(material_edit(m.target, m.model_name, free))
        return out


class MaterialsOnly(WithMaterials):
    """The materials re-fitted alone: the baseline a jointly fitted candidate must beat."""

    def __init__(
        self,
        materials: Sequence[AdmittanceModelFor],
        current: Sequence[np.ndarray],
        nominal: Sequence[np.ndarray] | None = None,
    ):
        super().__init__(_Nothing(), materials, current, nominal)


class _Nothing(Effect):
    kind = "none"
    parameters = ()

    def apply(self, problem, state, x):
        return state.copy(), StateDerivative()

    def how_to_add(self, values):
        return ""

    def study_edits(self, values):
        return []

    def describe(self, values):
        return "nothing"


def current_materials(
    problem: Problem,
    models: dict[str, dict],
    values: dict[str, dict[str, float]],
    nominal: dict[str, dict[str, float]] | None = None,
) -> tuple:
    """The materials' current models as effects, their current values and their
    nominal ones.

    ``models``: material -> {patch: AdmittanceModel}; ``values`` and
    ``nominal``: material -> {parameter: value} of the free parameters
    (nominal values missing from ``nominal`` are the models' defaults).
    """
    effects, current, start = [], [], []
    for material, per_patch in models.items():
        eff = AdmittanceModelFor(material, per_patch)
        if not eff.applicable(problem, None):
            continue
        effects.append(eff)
        current.append(eff.vector(values[material]))
        start.append(eff.vector((nominal or {}).get(material, {})))
    return effects, current, start
