"""``cre diagnose --revise``: the study with the suggested effect added, as a new file.

Revision ``N`` of a study is ``<name>-revN.toml`` next to the original (the
user's own study is revision 1). It is the study's text with the suggested
effect's study form inserted (:mod:`cre.study.revise`: comments and layout
stay), the materials' values of the update it was diagnosed beside (each
material's best model first, its fitted values as the nominal ones), an
``[output]`` folder ``revN-<effect>-<target>`` inside the first revision's
results folder (so that ``cre report`` of that folder tells the whole
story), and a ``[revision]`` table saying what it added. It is checked as a
study before it is written, and an existing file is never overwritten.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from cre.admittance import get_model
from cre.diagnosis.forms import material_edit
from cre.study import Study, StudyError, load_study
from cre.study.revise import ReviseError, revise_text

__all__ = ["revision_path", "write_revision"]


def revision_path(study: Study) -> Path:
    """Where the next revision of ``study`` goes: ``<name>-rev<N+1>.toml`` beside it."""
    number = study.revision.number
    stem = re.sub(rf"-rev{number}$", "", study.path.stem) if number > 1 else study.path.stem
    return study.path.with_name(f"{stem}-rev{number + 1}.toml")


def check_revision_free(study: Study) -> Path:
    """The next revision's path; a StudyError if a file is already there."""
    path = revision_path(study)
    if path.exists():
        raise StudyError(
            f"{path} already exists: cre diagnose --revise never overwrites a file; remove it "
            "or revise that study instead"
        )
    return path


def _root(study: Study, results: Path | None = None) -> Path:
    """The results folder of the first revision, where every revision's results go:
    ``results`` (the folder diagnosed, default the study's ``[output]`` folder) for
    the first revision, its parent for a later one (whose folder is inside it)."""
    folder = Path(results) if results is not None else study.output
    return folder if study.revision.number == 1 else folder.parent


def _slug(candidate: dict) -> str:
    words = [candidate["effect"], candidate.get("target") or ""]
    return re.sub(r"[^A-Za-z0-9]+", "-", "-".join(w for w in words if w)).strip("-").lower()


def _material_edits(study: Study, updated, edits: list[dict]) -> list[dict]:
    """The materials' values of the update, for those the candidate does not set itself."""
    if updated is None:
        return []
    done = {e["name"] for e in edits if e["op"] == "material"}
    fixed = {"thickness", "top_thickness", "bottom_thickness", "air_gap_thickness"}
    out = []
    for material in study.materials:
        if material.name in done or material.name not in updated.values:
            continue
        model = updated.models[material.name]
        names = set(get_model(model).parameter_names) - fixed
        values = {k: v for k, v in updated.values[material.name].items() if k in names}
        out.append(material_edit(material.name, model, values))
    return out


def write_revision(
    study: Study, candidate: dict, updated=None, results: Path | None = None
) -> Path:
    """Write the next revision of ``study`` with ``candidate`` (a diagnosis.json
    candidate with its ``study_edits``) added; returns its path.

    ``updated``: the :class:`~cre.commands.updated_materials.UpdatedMaterials`
    the diagnosis started from, whose values become the materials' nominal ones.
    ``results``: the results folder that was diagnosed (default the study's
    ``[output]`` folder); the revision's results go beside or inside it.

    Raises
    ------
    StudyError
        If the candidate has no study form, the revision would not be a valid
        study, or its file exists already.
    """
    path = check_revision_free(study)
    edits = candidate.get("study_edits")
    if not edits:
        raise StudyError(
            f"{study.path}: the suggested {candidate['effect']} has no study-file form; add it "
            f"by hand: {candidate['how_to_add']}"
        )
    edits = list(edits) + _material_edits(study, updated, list(edits))
    number = study.revision.number + 1
    output = _root(study, results) / f"rev{number}-{_slug(candidate)}"
    added = candidate.get("description") or f"{candidate['effect']} on {candidate['target']}"
    edits += [
        {
            "op": "set",
            "table": "output",
            "key": "folder",
            "value": os.path.relpath(output, study.path.parent),
        },
        {"op": "set", "table": "revision", "key": "number", "value": number},
        {"op": "set", "table": "revision", "key": "of", "value": study.path.name},
        {"op": "set", "table": "revision", "key": "added", "value": added},
    ]
    text = study.path.read_text(encoding="utf-8")
    try:
        revised = revise_text(text, edits)
    except ReviseError as exc:
        raise StudyError(f"{study.path}: cannot write revision {number}: {exc}") from None
    values = "" if updated is None else f" The materials' values are those of {updated.source}."
    head = (
        f"# Revision {number} of {study.path.name} (cre diagnose --revise): added {added}."
        f"{values}\n"
    )
    revised = head + revised
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(revised, encoding="utf-8")
    try:
        try:
            load_study(tmp)
        except StudyError as exc:
            raise StudyError(
                f"revision {number} of {study.path} would not be a valid study: "
                f"{str(exc).replace(str(tmp), path.name)}"
            ) from None
        try:
            os.link(tmp, path)  # fails if the file exists: never overwritten
        except FileExistsError:
            raise StudyError(
                f"{path} already exists: cre diagnose --revise never overwrites a file"
            ) from None
        except OSError:  # no hard links here: an exclusive create does the same
            with open(path, "x", encoding="utf-8") as out:
                out.write(revised)
    finally:
        tmp.unlink(missing_ok=True)
    return path
