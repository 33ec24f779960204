"""``cre diagnose STUDY.toml``: the diagnosis of a study, written to a results folder."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from cre.commands.updated_materials import UpdatedMaterials
from cre.diagnosis.basis_choice import choose
from cre.diagnosis.buildups import build_ups, suspects
from cre.diagnosis.joint import current_materials
from cre.diagnosis.localize import localize
from cre.diagnosis.problem import Problem
from cre.diagnosis.render import export_vtu, residual_figure, wall_figure, wall_views
from cre.diagnosis.report_json import diagnosis_dict, map_dict
from cre.diagnosis.suggest import suggest
from cre.diagnosis.tasks import FitRunner
from cre.fem.model import AcousticModel
from cre.functional import CreFunctional
from cre.io.results import ResultsFolder
from cre.reduced import ReducedCreFunctional
from cre.reduced.projected import ProjectedBasis
from cre.study import Study, StudyError, load_study
from cre.update import certified_functional


def problem_from_study(
    study: Study,
    reduced: bool | None = None,
    model: AcousticModel | None = None,
    projected: ProjectedBasis | None = None,
    start: Mapping[str, Callable] | None = None,
    current_models: Mapping[str, str] | None = None,
    choice: dict | None = None,
):
    """The diagnosis problem, the starting state and the alternative material models.

    Parameters
    ----------
    study : Study
    reduced : bool, optional
        Evaluate on a reduced basis with every patch as a candidate, enriched
        until certified at the starting state (True), on the full order
        (False), or whichever is estimated cheaper (None, see
        :mod:`cre.diagnosis.basis_choice`). If the enrichment does not
        converge, the full-order CRE is used.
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
    choice : dict, optional
        Filled with what decided the basis (``reduced``, the cost estimate).
    """
    if study.update is None:
        raise StudyError(f"{study.path}: no [update] section (its frequencies are diagnosed)")
    if model is None:
        model = study.acoustic_model()
    meas = study.read_measurements().at_frequencies(study.update.frequencies)
    materials = {m.name: list(m.patches) for m in study.materials}
    freqs = np.asarray(study.update.frequencies)
    args = (model, meas.positions_in(model.dim), study.load_cases(), materials)
    kw = dict(
        sigma=meas.sigma,
        r=study.update.r,
        sensor_names=meas.sensors,
        free_gain=study.free_gains(),
        openings=study.openings,
    )
    nominal = dict(start) if start is not None else study.nominal_admittance()
    fx = None
    if projected is not None:
        fx = ReducedCreFunctional(*args, basis=projected.attach(model), **kw)
    else:
        full = CreFunctional(*args, **kw)
        use, estimate = choose(full, freqs, "diagnose", reduced)
        if choice is not None:
            choice.update(
                reduced=use,
                estimate=None if estimate is None else estimate.to_dict(),
                chosen_by="cost" if reduced is None else "user",
            )
        if use:
            fx, done = certified_functional(
                *args, freqs, meas.frf, fixed=nominal, strict=False, **kw
            )
            if not done.converged:
                fx = None
                if choice is not None:
                    choice.update(
                        reduced=False,
                        note="the reduced basis could not be "
                        "certified at the starting state: full order",
                    )
        if fx is None:
            fx = full
    pb = Problem(fx, freqs, meas.frf, noise_known=meas.sigma is not None)
    state = pb.nominal_state(nominal)
    pb.set_data_levels(state)
    current = dict(current_models or {})
    alternatives = {
        m.name: [
            {p: m.model(name, p) for p in m.patches}
            for name in m.models
            if name != current.get(m.name, m.models[0])
        ]
        for m in study.materials
    }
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


def _refit(pb: Problem, study: Study, updated: UpdatedMaterials):
    """The updated materials as effects, their values and their nominal values."""
    by_name = {m.name: m for m in study.materials}
    models, nominal = {}, {}
    for name, label in updated.models.items():
        if name not in updated.values:
            continue
        m = by_name[name]
        models[name] = {p: m.model(label, p) for p in m.patches}
        # The study's nominal values belong to its first model; another model starts
        # from its defaults.
        nominal[name] = dict(m.parameters) if label == m.models[0] else {}
    return current_materials(pb, models, updated.values, nominal)


def run_diagnose(
    study: Study | str | Path,
    folder: ResultsFolder | str | Path,
    progress: Callable[[str, int, int], None] | None = None,
    model: AcousticModel | None = None,
    fits: FitRunner | None = None,
    updated: UpdatedMaterials | None = None,
    reduced: bool | None = None,
) -> dict:
    """Diagnose a study: write ``diagnosis.json``, the maps (PNG, VTU, JSON) and return the dict.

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
    reduced : bool, optional
        Reduced basis (True), full order (False), or the cheaper (None).
    """
    t0 = time.perf_counter()
    study = study if isinstance(study, Study) else load_study(study)
    folder = folder if isinstance(folder, ResultsFolder) else ResultsFolder(folder)
    start = None if updated is None else updated.admittance
    current = None if updated is None else updated.models
    choice: dict = {}
    pb, state, alternatives = problem_from_study(
        study, reduced=reduced, model=model, start=start, current_models=current, choice=choice
    )
    t_problem = time.perf_counter() - t0
    refit = _refit(pb, study, updated) if updated is not None else None
    ups = []
    for m in study.materials:
        now = (current or {}).get(m.name, m.models[0])
        ups += build_ups(m, now, skip=m.models)
    checks = suspects(updated.update) if updated is not None else []
    res = suggest(
        pb,
        state,
        material_models=alternatives,
        progress=progress,
        fits=fits,
        refit=refit,
        resolution=study.diagnosis.resolution,
        build_ups=ups,
        check_rounds=study.diagnosis.check_rounds,
    )
    loc = localize(pb, state, walls=res.wall_screens)
    data = diagnosis_dict(res, loc, noise_known=pb.noise_known)
    suspected = [c for c in checks if c.suspect]
    if updated is None:
        data["start"] = {
            "from": "nominal",
            "models": {m.name: m.models[0] for m in study.materials},
        }
        data["summary"] = res.text
    else:
        data["start"] = {"from": updated.source.name, "models": dict(updated.models)}
        data["summary"] = (
            f"Starting from the updated materials ({updated.describe()}, from "
            f"{updated.source.name}). " + "".join(c.text() + ". " for c in suspected) + res.text
        )
    data["materials"] = [
        {
            "material": c.material,
            "stage1": c.stage1,
            "updated": c.updated,
            "stage2_chi2": c.stage2_chi2,
            "model": c.model,
            "suspect": c.suspect,
        }
        for c in checks
    ]
    data["basis"] = {
        "reduced": pb.is_reduced,
        "size": pb.functional.basis.size if pb.is_reduced else None,
        **choice,
    }
    # What this process did and how long it took: not part of the answer, which is the
    # same whether the fits ran here or on workers.
    data["timing"] = {
        "evaluations_here": pb.evaluations,
        "passes_here": pb.evaluations / len(pb.freqs),
        "problem_seconds": t_problem,
    }
    _write_maps(folder, pb, loc)
    folder.write_json("diagnosis.json", data)
    return data


def _write_maps(folder: ResultsFolder, pb: Problem, loc) -> None:
    """The error maps: what each wall explains (primary), the constitutive error
    density, the residuals per sensor and frequency; PNG, VTU and the viewer's JSON."""
    model = pb.model
    explain = loc.explained_facets()
    folder.save_figure(
        "diagnosis-error-map.png",
        wall_views(
            model,
            loc.explained_facets("left"),
            loc.left,
            title="where it fails: what a wall law on each wall explains",
        ),
    )
    folder.save_figure(
        "diagnosis-density-map.png",
        wall_figure(model, loc.facet_density, title="constitutive error density"),
    )
    folder.save_figure("diagnosis-residuals.png", residual_figure(pb, loc))
    with folder.atomic("diagnosis-error-map.vtu") as tmp:
        export_vtu(model, {"explained": explain, "error_density": loc.facet_density}, tmp)
    folder.write_json("diagnosis-map.json", map_dict(model, explain, loc))
