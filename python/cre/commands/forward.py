"""``cre forward STUDY.toml``: the model FRFs of a study at its sensors.

The FRFs of every reference at the study's sensors (or its measurements'
microphones), at its frequencies, written to a results folder as the CSV pair,
a Universal File (dataset 58) and a level plot, with ``forward.json``; the
pressure field at chosen frequencies as VTU on request.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cre.commands.executor import open_loops
from cre.fem.forward import FrequencyResponse
from cre.fem.sources import case_label
from cre.io.fields_vtu import pressure_field, write_pressure_vtu
from cre.io.manifest import sha256_of
from cre.io.results import ResultsFolder, check_outside, hold
from cre.io.sweep import as_measurements, plot_levels, write_frfs
from cre.study import Study, load_study
from cre.study.checks import check_study_passive
from cre.util.limits import check_workload
from cre.util.progress import progress_bar

__all__ = ["forward", "forward_inputs"]


def forward(
    study_path: str | Path,
    output: str | Path | None = None,
    force: bool = False,
    fields: Sequence[float] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    echo=print,
) -> None:
    """Write the model FRFs of a study into its results folder.

    Parameters
    ----------
    study_path : str or Path
        The study file.
    output : str or Path, optional
        The results folder (default: the study's ``[output] folder``).
    force : bool
        Write into a folder that is not empty.
    fields : sequence of float, optional
        Frequencies (Hz) at which the pressure field is also written as VTU.
    workers, scheduler : optional
        The frequencies on ``workers`` local processes or the Dask cluster at
        ``scheduler`` (default: serial), with the same numbers.
    echo : callable
        Where the console lines go.
    """
    study = load_study(study_path)
    output = Path(output or study.output)
    check_outside(output, study.inputs)
    lock = hold(output)  # a second run into this folder is refused before any work
    try:
        _forward(study, output, force, fields, workers, scheduler, echo)
    finally:
        lock.release()


def forward_inputs(study: Study):
    """Frequencies (Hz), sensor names and positions (m), measurements of ``cre forward``."""
    measured = study.read_measurements() if study.measurements else None
    if study.forward.sensors:
        names = tuple(study.forward.sensors)
        positions = np.array([study.forward.sensors[n] for n in names])
    elif measured is not None:
        names, positions = measured.sensors, measured.positions_in(study.mesh.dim)
    else:
        raise ValueError(
            f"{study.path}: no sensors: add [measurements] or [forward] sensors = {{ name = [x, y"
            + (", z" if study.mesh.dim == 3 else "")
            + "] }"
        )
    if study.forward.frequencies is not None:
        freqs = np.array(study.forward.frequencies)
    elif measured is not None:
        freqs = measured.freqs
    elif study.update is not None:
        freqs = np.array(study.update.frequencies)
    else:
        raise ValueError(f"{study.path}: no frequencies: add [forward] frequencies")
    return freqs, names, positions, measured


def _forward(study: Study, output: Path, force: bool, fields, workers, scheduler, echo) -> None:
    freqs, names, positions, measured = forward_inputs(study)
    check_study_passive(study, freqs)
    model = study.acoustic_model()
    check_workload(model, len(freqs), kind="forward", processes=workers or 1)
    # Everything that can be checked without solving is checked before the folder
    # is made, so that a bad input leaves nothing behind.
    model.sensor_operator(positions, names)
    admittance = study.nominal_admittance()
    table = model.admittance_table(freqs, admittance)
    values = {p: table[:, model.patch_index(p)] for p in admittance}
    # The executor before the folder: a scheduler that cannot be reached leaves nothing.
    with (
        open_loops(study, model, workers, scheduler) as loops,
        ResultsFolder(output, force=force, protected=study.inputs, staged=True) as folder,
    ):
        echo(
            f"cre forward: {study.path.name}: {model.n_dofs} unknowns (P{study.order}), "
            f"{len(freqs)} frequencies {freqs[0]:g}-{freqs[-1]:g} Hz, {len(names)} sensors, "
            f"{len(study.references)} reference(s), {loops.label}"
        )
        with progress_bar("forward sweep", len(freqs)) as advance:
            frf = loops.forward(freqs, values, positions, names, advance=advance)
        loads = [case_label(case) for case in study.load_cases()]
        response = FrequencyResponse(freqs, frf, list(names), loads)
        frfs = as_measurements(
            response,
            positions,
            study.references,
            f"cre forward {study.path}",
            study.model_denominators(),
        )
        uncalibrated = [r for r, f in zip(study.references, study.free_gains(), strict=True) if f]
        if uncalibrated and measured is not None:
            warnings.warn(
                f"the FRFs of reference(s) {', '.join(uncalibrated)} are per volt and the "
                "model's per unit volume velocity: their gain is fitted by cre update "
                "(update.json, source_gains), not here",
                stacklevel=2,
            )
        files = write_frfs(folder, frfs, "model_frf")
        fig = plot_levels({"model": frfs}, measured, title=f"{study.path.name}: model FRFs")
        files["plot"] = folder.save_figure("model_frf.png", fig, dpi=110)
        if fields:
            for f in fields:
                pressures = {
                    f"load{k + 1}": pressure_field(
                        model, f, case, admittance, openings=study.openings
                    )
                    for k, case in enumerate(study.load_cases())
                }
                with folder.atomic(f"pressure_{f:g}Hz.vtu") as tmp:
                    write_pressure_vtu(model, tmp, pressures)
                files[f"pressure field {f:g} Hz"] = folder.path / f"pressure_{f:g}Hz.vtu"
        summary = {
            "study": study.path,
            "frequencies_hz": freqs,
            "sensors": list(names),
            "references": list(study.references),
            "measurements": measured.source if measured is not None else None,
            "notes": list(measured.notes) if measured is not None else [],
            "files": {k: p.name for k, p in files.items()},
            "sha256": {p.name: sha256_of(p) for p in files.values()},
        }
        files["summary"] = folder.write_json("forward.json", summary)
    echo(f"wrote into {folder.final}/:")
    for kind, path in files.items():
        echo(f"  {kind}: {path.name}")
