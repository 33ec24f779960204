"""``cre diagnose STUDY.toml``: the diagnosis of a study, written to a results folder."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from cre.commands import REDUCED_ABOVE
from cre.commands.updated_materials import UpdatedMaterials
from cre.diagnosis.joint import current_materials
from cre.diagnosis.localize import localize
from cre.diagnosis.problem import Problem
from cre.diagnosis.render import export_vtu, wall_figure
from cre.diagnosis.report_json import diagnosis_dict
from cre.diagnosis.suggest import suggest
from cre.diagnosis.tasks import FitRunner
from cre.functional import CreFunctional
from cre.model import AcousticModel
from cre.reduced import ReducedCreFunctional, certified_functional
from cre.reduced.projected import ProjectedBasis
from cre.results import ResultsFolder
from cre.study import Study, StudyError, load_study


def problem_from_study(
    study: Study,
    reduced: bool | None = None,
    model: AcousticModel | None = None,
    projected: ProjectedBasis | None = None,
    start: Mapping[str, Callable] | None = None,
    current_models: Mapping[str, str] | None = None,
):
    """The diagnosis problem, the starting state and the alternative material models.

    Parameters
    ----------
    study : Study
    reduced : bool, optional
        Evaluate on a reduced basis with every patch as a candidate, enriched
        until certified at the nominal state (default: above ``REDUCED_ABOVE``
        unknowns). If the enrichment does not converge, the full-order CRE is
        used.
    model : AcousticModel, optional
        The study's model, if already built.
    projected : ProjectedBasis, optional
        Evaluate on this basis as it is (a worker receiving the basis built by
        :func:`problem_from_study` elsewhere; see :func:`projected_basis`).
    start : mapping of str to callable, optional
        Patch -> admittance of frequency (m/(Pa·s)) of the materials to start
        from, e.g. an update's (default: the study's nominal values).
    current_models : mapping of str to str, optional
        The model each material has in ``start`` (default: its first model);
        the others are the alternatives.
    """
    if study.update is None:
        raise StudyError(f"{study.path}: no [update] section (its frequencies are diagnosed)")
    if model is None:
        model = study.acoustic_model()
    meas = study.read_measurements().at_frequencies(study.update.frequencies)
    materials = {m.name: list(m.patches) for m in study.materials}
    freqs = np.asarray(study.update.frequencies)
    args = (model, meas.positions_in(model.dim), study.load_cases(), materials)
    kw = dict(sigma=meas.sigma, r=study.update.r, sensor_names=meas.sensors,
              free_gain=study.free_gains(), openings=study.openings)  # fmt: skip
    nominal = dict(start) if start is not None else study.nominal_admittance()
    fx = None
    if projected is not None:
        fx = ReducedCreFunctional(*args, basis=projected.attach(model), **kw)
    elif model.n_dofs > REDUCED_ABOVE if reduced is None else reduced:
        fx, done = certified_functional(*args, freqs, meas.frf, fixed=nominal, strict=False, **kw)
        if not done.converged:
            fx = None
    if fx is None:
        fx = CreFunctional(*args, **kw)
    pb = Problem(fx, freqs, meas.frf, noise_known=meas.sigma is not None)
    state = pb.nominal_state(nominal)
    pb.set_data_levels(state)
    current = dict(current_models or {})
    alternatives = {
        m.name: [{p: m.model(name, p) for p in m.patches}
                 for name in m.models if name != current.get(m.name, m.models[0])]
        for m in study.materials
    }  # fmt: skip
    return pb, state, alternatives


def projected_basis(problem: Problem) -> ProjectedBasis | None:
    """What a worker needs to rebuild ``problem`` from its study: the projected
    operators of its reduced basis (None for a full-order problem), with the rows
    of every point the basis covers (sensors, sources, the holes of the study and
    those of the candidates, see :meth:`Problem.cover_points`)."""
    if not problem.is_reduced:
        return None
    fx = problem.functional
    return ProjectedBasis(fx.basis, fx.basis.sensor_points)


def run_diagnose(study: Study | str | Path, folder: ResultsFolder | str | Path,
                 progress: Callable[[str, int, int], None] | None = None,
                 model: AcousticModel | None = None,
                 fits: FitRunner | None = None,
                 updated: UpdatedMaterials | None = None) -> dict:  # fmt: skip
    """Diagnose a study: write ``diagnosis.json``, the error map (PNG, VTU) and return the dict.

    Parameters
    ----------
    study : Study or path
    folder : ResultsFolder or path
        Where the results go (a path is opened with ``ResultsFolder(path)``).
    progress : callable, optional
        ``progress(step, done, total)``.
    model : AcousticModel, optional
        The study's model, if already built.
    fits : FitRunner, optional
        Where the candidate fits run (default: here, one after the other).
    updated : UpdatedMaterials, optional
        Start from these materials (an update's results) instead of the
        study's nominal values.
    """
    study = study if isinstance(study, Study) else load_study(study)
    folder = folder if isinstance(folder, ResultsFolder) else ResultsFolder(folder)
    start = None if updated is None else updated.admittance
    current = None if updated is None else updated.models
    pb, state, alternatives = problem_from_study(study, model=model, start=start,
                                                 current_models=current)  # fmt: skip
    refit = None
    if updated is not None:
        by_name = {m.name: m for m in study.materials}
        models = {name: {p: by_name[name].model(label, p) for p in by_name[name].patches}
                  for name, label in updated.models.items() if name in updated.values}  # fmt: skip
        refit = current_materials(pb, models, updated.values)
    res = suggest(pb, state, material_models=alternatives, progress=progress, fits=fits,
                  refit=refit)  # fmt: skip
    loc = localize(pb, state)
    data = diagnosis_dict(res, loc, noise_known=pb.noise_known)
    if updated is None:
        data["start"] = {"from": "nominal", "models": {m.name: m.models[0]
                                                       for m in study.materials}}  # fmt: skip
        data["summary"] = res.text
    else:
        data["start"] = {"from": updated.source.name, "models": dict(updated.models)}
        data["summary"] = (f"Starting from the updated materials ({updated.describe()}, from "
                           f"{updated.source.name}). {res.text}")  # fmt: skip
    folder.write_json("diagnosis.json", data)
    fig = wall_figure(pb.model, loc.facet_density, title="constitutive error density")
    folder.save_figure("diagnosis-error-map.png", fig)
    with folder.atomic("diagnosis-error-map.vtu") as tmp:
        export_vtu(pb.model, loc.facet_density, tmp)
    return data
