"""The materials as ``cre update`` left them: each material's best stage-2 model,
read back from ``update.json``, as a smooth admittance of frequency.

``cre diagnose`` into a folder holding the study's update starts from these
rather than from the study's nominal values: the diagnosis then asks what is
still missing *after* updating, which is the question a user has at that point.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cre.io.results import ResultsError
from cre.study import Study
from cre.update.layout import ParameterLayout


@dataclass
class UpdatedMaterials:
    """Admittance per patch from an ``update.json``.

    Attributes
    ----------
    source : Path
        The ``update.json`` read.
    models : dict of str to str
        Best model of each material (lowest AIC).
    admittance : dict of str to callable
        Patch -> ``a(f)`` (m/(Pa·s)) for frequencies ``f`` in Hz (array in, array out;
        a number for a number).
    values : dict of str to dict
        Material -> its best model's fitted free parameters, for the materials
        whose patches share them (one build-up, or tied build-ups).
    update : dict
        The whole ``update.json`` (its misfits of stage 1 and stage 2 tell
        whether a material's model is suspect, see :mod:`cre.diagnosis.buildups`).
    """

    source: Path
    models: dict[str, str]
    admittance: dict[str, Callable[[np.ndarray], np.ndarray]]
    values: dict[str, dict[str, float]]
    update: dict = field(default_factory=dict, repr=False)

    def describe(self) -> str:
        """``"seat: wilson, carpet: miki"``."""
        return ", ".join(f"{m}: {name}" for m, name in self.models.items())


def read_updated_materials(study: Study, path: Path) -> UpdatedMaterials:
    """Each material's best stage-2 model and its fitted values, from ``path``.

    Raises
    ------
    ResultsError
        If the file is not valid JSON, belongs to another study, or lacks a
        stage-2 fit of one of the study's materials (the study changed since).
    """
    try:
        update = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ResultsError(f"{path}: not a readable update.json ({exc})") from None
    theirs = update.get("study")
    if not theirs or Path(theirs).resolve() != Path(study.path).resolve():
        raise ResultsError(
            f"{path} is the update of {theirs!r}, not of {str(study.path)!r}: diagnose into "
            "another folder (-o) or run cre update for this study first"
        )
    stage2 = update.get("stage2", {})
    unknowns = update.get("unknowns", {})
    models: dict[str, str] = {}
    admittance: dict[str, Callable] = {}
    values: dict[str, dict[str, float]] = {}
    for material in study.materials:
        entry = stage2.get(material.name)
        if entry is None:
            raise ResultsError(
                f"{path} has no stage-2 fit of material {material.name!r} (the study changed "
                "since the update): run cre update again"
            )
        best = next(f for f in entry["fits"] if f["label"] == entry["best"])
        if best["label"] not in material.models:
            raise ResultsError(
                f"{path}: the best model of {material.name!r} is {best['label']!r}, which the "
                f"study no longer lists ({', '.join(material.models)}): run cre update again"
            )
        names = entry["unknowns"]
        layout = ParameterLayout(
            {u: material.model(best["label"], unknowns[u]["patches"][0]) for u in names},
            [names] if entry.get("tied") else [],
        )
        x = layout.vector(best["values"])
        for u in names:

            def a(f, u=u, layout=layout, x=x):
                values = layout.admittance(x, u, np.atleast_1d(np.asarray(f, float)), study.fluid)
                # A frequency gives a number, as every admittance function of cre does
                # (the reduced basis' certificate evaluates them one frequency at a time).
                return complex(values[0]) if np.ndim(f) == 0 else values

            for patch in unknowns[u]["patches"]:
                admittance[patch] = a
        models[material.name] = best["label"]
        if len(names) == 1 or entry.get("tied"):
            # Keys are "unknown.parameter" or "a+b.parameter" for a tied group.
            values[material.name] = {
                k.rsplit(".", 1)[1]: float(v) for k, v in best["values"].items()
            }
    return UpdatedMaterials(path, models, admittance, values, update)
