"""What a plan identifies: the stage-1 admittances, or the parameters of a stage-2 model.

Stage 1 has two real unknowns per build-up and frequency, ``Re x, Im x`` with
``x = ρc·a`` (:func:`cre.plan.response.unknown_derivative`). Stage 2 has the
parameters of one model per material, shared by every frequency and, for a
material on patches of different thickness, by its build-ups (tied, as
``cre update`` ties them). The model's parameters at the nominal state are
those that fit the nominal admittances: for the material's first model, its
nominal values exactly; for another model, its best fit to them. They are
measured in relative units (``ln θ`` for a parameter spanning decades,
``θ/|θ₀|`` otherwise), so that A-optimality weighs them alike.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from cre.diagnosis.effects import StateDerivative
from cre.fem.fluid import Fluid
from cre.update import ModelFit, NotPassive, Stage1Point, Stage1Result, fit_stage2

TARGETS = ("stage1", "stage2")


@dataclass
class MaterialModel:
    """One material's stage-2 model at the nominal state.

    Attributes
    ----------
    material : str
    label : str
        The model's registry name.
    unknowns : list of str
        The stage-1 unknowns of the material.
    models : dict of str to AdmittanceModel
        The model of each unknown (thicknesses fixed).
    tie : list of list of str
    start : dict
        Where a fit starts (the study's nominal values for its first model).
    fit : ModelFit or None
        The model fitted to the nominal admittances (set by :func:`nominal_fits`).
    """

    material: str
    label: str
    unknowns: list[str]
    models: dict
    tie: list[list[str]]
    start: dict = field(default_factory=dict)
    fit: ModelFit | None = None


def material_models(study, unknowns: Mapping, choice: str | None = None) -> list[MaterialModel]:
    """The stage-2 model of every material: ``choice`` where the material lists it,
    else its first (nominal) model.

    Raises
    ------
    ValueError
        If ``choice`` is listed by no material.
    """
    if choice is not None and not any(choice in m.models for m in study.materials):
        listed = sorted({name for m in study.materials for name in m.models})
        raise ValueError(
            f"--model {choice!r} is not a model of any material of {study.path}; "
            f"they list {', '.join(listed)}"
        )
    out = []
    for material in study.materials:
        label = choice if choice in material.models else material.models[0]
        names = [u.name for u in unknowns.values() if u.material == material.name]
        models = {u: material.model(label, unknowns[u].patches[0]) for u in names}
        start = (
            {u: dict(material.parameters) for u in names}
            if label == material.models[0] and material.parameters
            else {}
        )
        out.append(
            MaterialModel(
                material.name, label, names, models, [names] if len(names) > 1 else [], start
            )
        )
    return out


def stage1_result(
    freqs, admittance: Mapping[str, np.ndarray], uncertainty: Mapping[str, np.ndarray]
) -> Stage1Result:
    """A :class:`Stage1Result` of given admittances and uncertainties per unknown
    (m/(Pa·s), arrays over ``freqs``): what stage 1 would return at those values."""
    points = []
    for i, f in enumerate(np.asarray(freqs, dtype=float)):
        points.append(
            Stage1Point(
                frequency=float(f),
                admittance={u: complex(a[i]) for u, a in admittance.items()},
                uncertainty={u: complex(s[i]) for u, s in uncertainty.items()},
                e2=0.0,
                e2_start=0.0,
                noise_floor=np.nan,
                iterations=0,
                evaluations=0,
                seconds=0.0,
                converged=True,
                message="predicted",
            )
        )
    return Stage1Result(points, list(admittance))


def fit_to(
    s1: Stage1Result, mm: MaterialModel, fluid: Fluid, n_starts: int = 1, weighted: bool = True
) -> ModelFit:
    """``mm``'s model fitted to ``s1`` as ``cre update``'s stage 2 fits it, from the
    nominal values (or from ``mm.fit`` when it was made)."""
    start = mm.fit.values if mm.fit is not None else (mm.start or None)
    return fit_stage2(
        s1,
        mm.models,
        tie=mm.tie,
        fluid=fluid,
        start=start,
        n_starts=n_starts,
        weighted=weighted,
        label=mm.label,
    )


def nominal_fits(
    models: list[MaterialModel], freqs, nominal: Mapping[str, np.ndarray], fluid: Fluid
) -> None:
    """Fit each material's model to the nominal admittances (exact for a first model
    at its nominal values), setting ``fit``.

    Raises
    ------
    ValueError
        If a model cannot be passive over the band.
    """
    for mm in models:
        values = {u: nominal[u] for u in mm.unknowns}
        ones = {u: np.full(len(freqs), np.nan) for u in mm.unknowns}
        s1 = stage1_result(freqs, values, ones)
        try:
            mm.fit = fit_to(s1, mm, fluid, n_starts=1 if mm.start else 8, weighted=False)
        except NotPassive as exc:
            raise ValueError(f"material {mm.material!r}: {exc}") from None


def parameter_names(models: list[MaterialModel]) -> list[str]:
    """``material/model.parameter`` keys of the stage-2 parameters, in order."""
    return [f"{mm.material}: {key}" for mm in models for key in mm.fit.layout.names]


def model_derivative(
    models: list[MaterialModel], patch_names, freqs, unknowns, fluid: Fluid
) -> StateDerivative:
    """The admittances' derivatives with respect to every stage-2 parameter in
    relative units (``ln θ`` or ``θ/|θ₀|``), (n_f, n_patches, n_parameters)."""
    names = list(patch_names)
    freqs = np.asarray(freqs, dtype=float)
    total = sum(mm.fit.layout.size for mm in models)
    d = np.zeros((len(freqs), len(names), total), dtype=complex)
    offset = 0
    for mm in models:
        layout = mm.fit.layout
        x = layout.vector(mm.fit.values, check=False)
        scale = relative_scale(layout, x)
        for u in mm.unknowns:
            _, jac = layout.admittance_and_jacobian(x, u, freqs, fluid)
            for p in unknowns[u].patches:
                d[:, names.index(p), offset : offset + layout.size] = jac * scale
        offset += layout.size
    return StateDerivative(admittance=d)


def relative_scale(layout, x: np.ndarray) -> np.ndarray:
    """``∂θ/∂u`` of the relative units: θ for log-scaled parameters, |θ| (1 at 0) else."""
    return np.where(layout.log_scale, x, np.where(np.abs(x) > 0, np.abs(x), 1.0))
