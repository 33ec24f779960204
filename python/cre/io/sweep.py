"""Forward sweeps driven chunk by chunk, and the files they leave in a results folder."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from cre.admittance.openings import opening_walls, point_openings
from cre.fem.forward import FrequencyResponse, frequency_response
from cre.fem.model import AcousticModel
from cre.io.csv_pair import write_csv_pair
from cre.io.measurements import FRF_UNITS, Measurements
from cre.io.results import ResultsFolder
from cre.io.uff import write_uff
from cre.util.progress import Advance

#: Frequencies solved per call of :func:`cre.fem.forward.frequency_response`: small enough
#: for a live progress bar, large enough that the per-call cost does not show.
CHUNK = 4


def forward_sweep(
    model: AcousticModel,
    freqs: Sequence[float] | np.ndarray,
    sensors: np.ndarray,
    excitation,
    admittance: Mapping | None = None,
    sensor_names: Sequence[str] | None = None,
    advance: Advance | None = None,
    chunk: int = CHUNK,
    openings=(),
) -> FrequencyResponse:
    """:func:`cre.fem.forward.frequency_response` over ``freqs`` in chunks, reporting progress.

    Parameters are those of :func:`cre.fem.forward.frequency_response` (frequencies
    in Hz, positions in m), plus ``advance(n)`` called after each chunk of
    ``n`` frequencies and the chunk size. An admittance may also be an array
    of one value per frequency of ``freqs`` (m/(Pa·s)). ``openings``: holes
    of the model (:mod:`cre.admittance.openings`), at a place or spread over a patch.
    """
    freqs = np.asarray(freqs, dtype=float).ravel()
    parts = []
    for start in range(0, len(freqs), chunk):
        part = slice(start, start + chunk)
        block = freqs[part]
        values = {p: _part(v, len(freqs), part) for p, v in (admittance or {}).items()}
        values = {**opening_walls(model, openings, block), **values}
        points, y = point_openings(model, openings, block)
        parts.append(
            frequency_response(
                model,
                block,
                sensors,
                excitation,
                values,
                sensor_names,
                points=points,
                point_admittance=y,
            )
        )
        if advance is not None:
            advance(len(block))
    first = parts[0]
    values = np.concatenate([p.values for p in parts], axis=0)
    return FrequencyResponse(freqs, values, first.sensors, first.loads)


def _part(spec, n: int, part: slice):
    """The chunk ``part`` of an admittance given per frequency; other specs as they are."""
    if isinstance(spec, np.ndarray) and spec.ndim == 1 and spec.size == n:
        return spec[part]
    return spec


def as_measurements(
    response: FrequencyResponse,
    positions: np.ndarray,
    references: Sequence[str],
    source: str = "cre model",
    denominators: Sequence[str] | None = None,
) -> Measurements:
    """Model FRFs in the shape of measurements (positions padded to 3D, m);
    ``denominators``: what each reference's FRFs are per (default: velocity)."""
    full = np.zeros((len(response.sensors), 3))
    full[:, : np.shape(positions)[1]] = positions
    return Measurements(
        response.freqs,
        response.values,
        tuple(response.sensors),
        full,
        tuple(references),
        source=source,
        denominators=None if denominators is None else tuple(denominators),
    )


def plot_levels(
    curves: Mapping[str, Measurements],
    measured: Measurements | None = None,
    title: str = "",
    max_sensors: int = 9,
):
    """Figure of FRF levels, dB re 1 of their unit (Pa/(m/s), Pa/(m³/s), Pa/V), one
    panel per sensor.

    Parameters
    ----------
    curves : mapping of label to Measurements
        Model FRFs; one line per label and reference.
    measured : Measurements, optional
        Drawn as dots where its sensor and reference names match.
    title : str
        Figure title.
    max_sensors : int
        Panels shown at most (the first sensors).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = next(iter(curves.values()))
    names = first.sensors[:max_sensors]
    cols = min(3, len(names))
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(4.2 * cols, 2.8 * rows), squeeze=False, sharex=True
    )
    for ax, name in zip(axes.flat, names, strict=False):
        for label, data in curves.items():
            s = data.sensors.index(name)
            for r, ref in enumerate(data.references):
                tag = label if len(data.references) == 1 else f"{label}, ref {ref}"
                ax.plot(data.freqs, _db(data.frf[:, r, s]), lw=1.2, label=tag)
        if measured is not None and name in measured.sensors:
            s = measured.sensors.index(name)
            for r, ref in enumerate(measured.references):
                ax.plot(
                    measured.freqs,
                    _db(measured.frf[:, r, s]),
                    "k.",
                    ms=3,
                    label="measured" + (f", ref {ref}" if len(measured.references) > 1 else ""),
                )
        ax.set_title(f"sensor {name}", fontsize=9)
        ax.grid(True, alpha=0.3)
    for ax in axes.flat[len(names) :]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("frequency (Hz)")
    units = sorted({FRF_UNITS[d] for d in first.denominators})
    for ax in axes[:, 0]:
        ax.set_ylabel(f"level (dB re 1 {' and '.join(units)})")
    axes.flat[0].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def _db(values: np.ndarray) -> np.ndarray:
    return 20 * np.log10(np.maximum(np.abs(values), 1e-300))


def write_frfs(folder: ResultsFolder, frfs: Measurements, stem: str) -> dict[str, Path]:
    """Write model FRFs as ``<stem>.csv`` (frf.csv format), ``<stem>.uff`` and ``sensors.csv``.

    A Universal File's dataset 58 holds an evenly spaced abscissa, which one
    frequency does not define: with a single frequency only the CSV pair is
    written (with a warning).

    Returns
    -------
    dict
        Kind of file -> its path.
    """
    with folder.atomic("sensors.csv") as sensors, folder.atomic(f"{stem}.csv") as table:
        write_csv_pair(frfs, sensors, table)
    files = {"sensors": folder.file("sensors.csv"), f"{stem} csv": folder.file(f"{stem}.csv")}
    if len(frfs.freqs) < 2:
        import warnings

        warnings.warn(
            f"{stem}: one frequency, written as CSV only (a Universal File's dataset 58 "
            "needs at least two)",
            stacklevel=2,
        )
        return files
    with folder.atomic(f"{stem}.uff") as uff:
        write_uff(
            uff,
            frfs.freqs,
            frfs.frf,
            frfs.sensors,
            frfs.positions,
            frfs.references,
            denominators=frfs.denominators,
        )
    files[f"{stem} uff"] = folder.file(f"{stem}.uff")
    return files
