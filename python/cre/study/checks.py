"""Checks of a study that need its models, not only its syntax: the nominal walls
must be passive over the study's frequencies.

A wall admittance with ``Re A_n < 0`` gives energy to the cavity; the finite
element model refuses it. The empirical Delany–Bazley and Miki laws are
active at low ``f/σ`` (:mod:`cre.admittance.passivity`), so a nominal model
can be fine at 100 Hz and active at 40: this is said when the study is read,
with the material, the model, the study line, the frequencies and a model
that is passive there.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cre.admittance.passivity import active_frequencies, passive_bounds
from cre.fem.fluid import Fluid
from cre.study.schema import StudyError, key_lines, show

__all__ = ["NominalActivity", "check_study_passive", "nominal_activity"]

#: Equivalent-fluid families a study may switch to, most often passive first.
_FAMILIES = ("delany-bazley", "miki", "wilson-1", "wilson", "jca")


@dataclass(frozen=True)
class NominalActivity:
    """A material whose nominal model is active at some of the study's frequencies."""

    index: int
    material: str
    model: str
    freqs: np.ndarray
    reason: str
    alternatives: tuple[str, ...]

    def message(self) -> str:
        f = self.freqs
        where = f"{f[0]:g} Hz" if len(f) == 1 else f"{f[0]:g}-{f[-1]:g} Hz ({len(f)} frequencies)"
        text = (
            f"the nominal model {self.model!r} of material {self.material!r} is not passive at "
            f"{where}: Re A < 0, the wall would give energy to the cavity"
        )
        if self.reason:
            text += f" ({self.reason})"
        if self.alternatives:
            names = " or ".join(repr(a) for a in self.alternatives[:2])
            text += f"; use a model that is passive there, such as {names}"
        return text


def _family(name: str) -> str | None:
    for family in sorted(_FAMILIES, key=len, reverse=True):
        if family in name:
            return family
    return None


def _alternatives(material, patch: str, freqs, fluid: Fluid) -> tuple[str, ...]:
    """Models of the same build-up with another medium that are passive at ``freqs``
    with the material's flow resistivity (the others at their defaults)."""
    name = material.models[0]
    family = _family(name)
    if family is None:
        return ()
    sigma = {k: v for k, v in material.parameters.items() if k.endswith("flow_resistivity")}
    out = []
    for other in ("miki", "jca", "wilson"):
        if other == family:
            continue
        candidate = name.replace(family, other)
        try:
            model = material.model(candidate, patch)
        except ValueError:
            continue
        lower, upper = model.bounds
        values = {
            k: float(np.clip(v, lower[i], upper[i]))
            for i, k in enumerate(model.parameter_names)
            if (v := sigma.get(k)) is not None
        }
        if not len(active_frequencies(model, freqs, fluid, values)):
            out.append(candidate)
    return tuple(out)


def nominal_activity(materials: Sequence, fluid: Fluid, freqs) -> NominalActivity | None:
    """The first material whose nominal model (first model, nominal parameters) is
    active at some of ``freqs`` (Hz), or None."""
    f = np.unique(np.asarray(freqs, dtype=float))
    if f.size == 0:
        return None
    for i, material in enumerate(materials):
        for patch in material.patches:
            model = material.model(material.models[0], patch)
            values = dict(material.parameters)
            active = active_frequencies(model, f, fluid, values)
            if not len(active):
                continue
            full = {**model.defaults, **values}
            bounds = passive_bounds(model, active, fluid).items()
            over = [(p, b) for p, b in bounds if full.get(p, 0.0) > b.upper]
            reasons = []
            if over:
                b = over[0][1]
                names = ", ".join(f"{p} = {full[p]:.4g}" for p, _ in over)
                reasons.append(
                    f"{b.medium} is passive at {b.frequency:g} Hz only for a flow resistivity "
                    f"≤ {b.upper:.4g} N·s/m⁴, and the nominal {names}"
                )
            alternatives = _alternatives(material, patch, active, fluid)
            return NominalActivity(
                i, material.name, material.models[0], active, "; ".join(reasons), alternatives
            )
    return None


def check_study_passive(study, freqs) -> None:
    """Raise :class:`cre.study.StudyError` (file, line, key) if a nominal model of
    ``study`` is active at some of ``freqs`` (Hz): the frequencies a command solves at."""
    found = nominal_activity(study.materials, study.fluid, freqs)
    if found is None:
        return
    key = ("material", found.index, "models")
    try:
        line = key_lines(study.path.read_text(encoding="utf-8")).get(key)
    except OSError:
        line = None
    where = f"{study.path}, line {line}" if line else str(study.path)
    raise StudyError(f"{where}: {show(key)}: {found.message()}")
