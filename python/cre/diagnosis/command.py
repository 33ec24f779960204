"""``cre diagnose STUDY.toml``: the diagnosis of a study, written to a results folder."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from cre.diagnosis.localize import localize
from cre.diagnosis.problem import Problem
from cre.diagnosis.render import export_vtu, wall_figure
from cre.diagnosis.report_json import diagnosis_dict
from cre.diagnosis.suggest import suggest
from cre.functional import CreFunctional
from cre.model import AcousticModel
from cre.reduced import certified_functional
from cre.results import ResultsFolder
from cre.study import Study, StudyError, load_study

#: Above this many unknowns the diagnosis runs on a certified reduced basis:
#: its thousands of candidate-fit evaluations then cost milliseconds each.
REDUCED_ABOVE = 20_000


def problem_from_study(study: Study, reduced: bool | None = None):
    """The diagnosis problem, the nominal state and the alternative material models.

    ``reduced``: evaluate on a reduced basis with every patch as a candidate,
    enriched until certified at the nominal state (default: above
    ``REDUCED_ABOVE`` unknowns). If the enrichment does not converge, the
    full-order CRE is used.
    """
    if study.update is None:
        raise StudyError(f"{study.path}: no [update] section (its frequencies are diagnosed)")
    model = AcousticModel(study.mesh, order=study.order, fluid=study.fluid)
    meas = study.read_measurements().at_frequencies(study.update.frequencies)
    materials = {m.name: list(m.patches) for m in study.materials}
    freqs = np.asarray(study.update.frequencies)
    args = (model, meas.positions_in(model.dim), study.load_cases(), materials)
    kw = dict(sigma=meas.sigma, r=study.update.r, sensor_names=meas.sensors)
    nominal = study.nominal_admittance()
    fx = None
    if model.n_dofs > REDUCED_ABOVE if reduced is None else reduced:
        fx, done = certified_functional(*args, freqs, meas.frf, fixed=nominal, strict=False, **kw)
        if not done.converged:
            fx = None
    if fx is None:
        fx = CreFunctional(*args, **kw)
    pb = Problem(fx, freqs, meas.frf, noise_known=meas.sigma is not None)
    state = pb.nominal_state(nominal)
    alternatives = {m.name: [{p: m.model(name, p) for p in m.patches} for name in m.models[1:]]
                    for m in study.materials}  # fmt: skip
    return pb, state, alternatives


def run_diagnose(study: Study | str | Path, folder: ResultsFolder | str | Path,
                 progress: Callable[[str, int, int], None] | None = None) -> dict:  # fmt: skip
    """Diagnose a study: write ``diagnosis.json``, the error map (PNG, VTU) and return the dict.

    Parameters
    ----------
    study : Study or path
    folder : ResultsFolder or path
        Where the results go (a path is opened with ``ResultsFolder(path)``).
    progress : callable, optional
        ``progress(step, done, total)``.
    """
    study = study if isinstance(study, Study) else load_study(study)
    folder = folder if isinstance(folder, ResultsFolder) else ResultsFolder(folder)
    pb, state, alternatives = problem_from_study(study)
    res = suggest(pb, state, material_models=alternatives, progress=progress)
    loc = localize(pb, state)
    data = diagnosis_dict(res, loc, noise_known=pb.noise_known)
    data["summary"] = res.text
    folder.write_json("diagnosis.json", data)
    fig = wall_figure(pb.model, loc.facet_density, title="constitutive error density")
    folder.save_figure("diagnosis-error-map.png", fig)
    with folder.atomic("diagnosis-error-map.vtu") as tmp:
        export_vtu(pb.model, loc.facet_density, tmp)
    return data
