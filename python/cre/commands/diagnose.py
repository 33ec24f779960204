"""``cre diagnose STUDY.toml``: the diagnosis of a study, written to its results folder.

The diagnosis itself is :func:`cre.commands.diagnose_study.run_diagnose`, which
returns the ``diagnosis.json`` contract
(:mod:`cre.commands.diagnosis_contract`); this module
prepares the results folder, checks the answer's shape and writes it.
"""

from __future__ import annotations

import time
from pathlib import Path

from cre.commands import diagnose_study
from cre.commands.diagnosis_contract import check_contract
from cre.commands.executor import open_loops
from cre.commands.revise import check_revision_free, write_revision
from cre.commands.updated_materials import read_updated_materials
from cre.io.manifest import sha256_of
from cre.io.results import ResultsFolder, check_outside, hold
from cre.study import load_study
from cre.util.limits import check_workload


def diagnose(
    study_path: str | Path,
    output=None,
    force: bool = False,
    progress=None,
    workers: int | None = None,
    scheduler: str | None = None,
    reduced: bool | None = None,
    revise: bool = False,
    echo=print,
) -> dict:
    """Run the diagnosis of a study into its results folder; returns diagnosis.json.

    The folder may already hold the ``cre update`` results of the study: the
    diagnosis is written beside them and starts from the updated materials
    (each material's best stage-2 model). The screening and candidate fits run
    on ``workers`` local processes or the Dask cluster at ``scheduler``
    (default: serial), with the same numbers. ``reduced``: on a certified
    reduced basis (True), on the full order (False), or whichever is
    estimated cheaper for this model (None, see :mod:`cre.diagnosis.basis_choice`).
    With ``revise``, the next revision of the study (:mod:`cre.commands.revise`)
    is written with the suggested effect added; its path is
    ``result["revision"]["study"]``.
    """
    run_diagnose = diagnose_study.run_diagnose
    if workers is not None and workers < 1:
        raise ValueError(f"--workers must be at least 1, got {workers}")
    study = load_study(study_path)
    path = Path(output or study.output)
    check_outside(path, study.inputs)
    if revise:
        check_revision_free(study)  # before any work
    lock = hold(path)  # a second run into this folder is refused before any work
    try:
        result = _diagnose(
            study, path, run_diagnose, force, progress, workers, scheduler, reduced, echo
        )
    finally:
        lock.release()
    if revise:
        result["revision"] = _revise(study, path, result, echo)
    return result


def _revise(study, path: Path, result: dict, echo) -> dict | None:
    """Write the next revision of ``study`` with the suggested candidate (see
    :mod:`cre.commands.revise`), and say how to update it."""
    index = result.get("suggested")
    if index is None:
        echo("cre diagnose: no effect is suggested, so no revision was written")
        return None
    candidate = result["candidates"][index]
    updated = (
        read_updated_materials(study, path / "update.json")
        if (path / "update.json").is_file()
        else None
    )
    written = write_revision(study, candidate, updated, results=path)
    echo(
        f"cre diagnose: wrote revision {study.revision.number + 1} of the study, "
        f"{written} ({candidate['effect']} on {candidate['target']} added)"
    )
    echo(f"  next: cre update {written}")
    return {"study": str(written), "command": f"cre update {written}"}


def _diagnose(
    study, path: Path, run_diagnose, force, progress, workers, scheduler, reduced=None, echo=print
) -> dict:
    model = study.acoustic_model()
    if study.update is not None:
        check_workload(
            model, len(study.update.frequencies), kind="diagnose", reduced=reduced is not False
        )
    beside_update = (path / "update.json").is_file()
    updated = read_updated_materials(study, path / "update.json") if beside_update else None
    # The executor before the folder: a scheduler that cannot be reached leaves nothing.
    # The folder is written as a whole: beside an update, its files are carried over.
    with (
        open_loops(study, model, workers, scheduler) as loops,
        ResultsFolder(
            path, force=force, protected=study.inputs, staged=True, keep=beside_update
        ) as folder,
    ):
        kept = {p.relative_to(folder.path) for p in folder.path.rglob("*") if p.is_file()}
        t0 = time.perf_counter()
        result = run_diagnose(
            study,
            folder,
            progress=progress,
            model=model,
            fits=loops.fits,
            updated=updated,
            reduced=reduced,
        )
        seconds = time.perf_counter() - t0
        check_contract(result)
        written = sorted(
            p
            for p in folder.path.rglob("*")
            if p.is_file() and p.relative_to(folder.path) not in kept and p.name != "diagnosis.json"
        )
        timing = {**result.get("timing", {}), "executor": loops.label, "seconds": seconds}
        result = {**result, "timing": timing}
        result["sha256"] = {str(p.relative_to(folder.path)): sha256_of(p) for p in written}
        folder.write_json("diagnosis.json", result)
    basis = result.get("basis", {})
    how = "a certified reduced basis" if basis.get("reduced") else "the full order"
    why = " (the cheaper by the estimate)" if basis.get("chosen_by") == "cost" else ""
    echo(f"cre diagnose: on {how}{why}, {seconds:.0f} s; wrote {folder.final / 'diagnosis.json'}")
    echo(answer_line(result))
    return result


def answer_line(result: dict) -> str:
    """The diagnosis in one line for the console: the misfit and what to add, if anything."""
    misfit = f"misfit {result['misfit']['normalized']:.3g} × the noise floor"
    index = result.get("suggested")
    if index is None:
        return f"  {misfit}; nothing worth adding (see summary in diagnosis.json)"
    best = result["candidates"][index]
    label = best.get("label") or f"{best['effect']} on {best['target']}"
    return f"  {misfit}; missing: {label} (→ {best['misfit_after']:.3g} × with it)"
