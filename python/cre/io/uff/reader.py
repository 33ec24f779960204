"""Measured FRFs from a Universal File: datasets 58 with the coordinates of 15 or 2411."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cre.io.measurements import (
    LengthUnitWarning,
    MeasurementError,
    Measurements,
    lines_note,
    note,
)
from cre.io.uff.coordinates import read_nodes, sensor_positions
from cre.io.uff.files import read_datasets
from cre.io.uff.functions import Frf, read_frf, unit_system
from cre.io.uff.names import names_in_id_lines, one_to_one, reference_names
from cre.util import units

#: Relative tolerance under which the frequency grids of two datasets are the same:
#: ASCII abscissas have 6 significant digits (E13.5).
GRID_RTOL = 1e-6


def read_uff(
    path: str | Path,
    coordinates: str | Path | None = None,
    *,
    length_unit: str | None = None,
    frf_unit: str | None = None,
    band: tuple[float, float] | None = None,
) -> Measurements:
    """Read measured FRFs from a Universal File (datasets 58 with 15 or 2411).

    Parameters
    ----------
    path : str or Path
        File with the datasets 58: complex FRFs of pressure per velocity,
        volume velocity or voltage, all on one frequency grid (Hz), in any
        units pint reads (converted to SI). Response nodes are the sensors,
        each distinct (reference node, direction) a reference.
    coordinates : str or Path, optional
        A second file with the node coordinates (datasets 15 or 2411, with
        its own 164, 18, 2420); it wins over nodes of ``path`` itself.
    length_unit : str, optional
        Unit of the coordinates of a file without dataset 164 (e.g. ``"mm"``);
        with a dataset 164 it must agree with it.
    frf_unit : str, optional
        The FRF unit the caller expects (e.g. ``"Pa/(m/s)"``); the file's own
        units win, and a different one is an error.
    band : (float, float), optional
        Keep only the lines in [f_lo, f_hi] Hz. Lines at 0 Hz are dropped always.

    Returns
    -------
    Measurements
        FRFs in SI units referred to the positive directions (each dataset
        multiplied by sign(rsp_dir)·sign(ref_dir)), with ``denominators`` per
        reference and notes of what was done. Sensors are named by their
        node (sorted by node), references by node (with the direction, e.g.
        ``"3:+Z"``, when one node is a reference in several directions), in
        order of first appearance; names written by :func:`write_uff` are
        read back from the ID lines.
    """
    path = Path(path)
    sets = read_datasets(path, "measurement")
    found = [s for s in sets if s.type == 58]
    if not found:
        kinds = sorted({s.type for s in sets})
        raise MeasurementError(f"{path}: no FRFs (dataset 58) in the file; it holds {kinds}")
    system = unit_system(sets)
    frfs = [read_frf(s, system) for s in found]
    notes: list[str] = []
    freqs, keep = _common_grid(path, frfs, band, notes)
    keys = list(dict.fromkeys((f.ref_node, f.ref_dir) for f in frfs))
    refs = reference_names(keys)
    sensors = sorted({f.rsp_node for f in frfs})
    denominators = _denominators(keys, frfs)
    if frf_unit is not None:
        _check_frf_unit(path, frf_unit, frfs)
    table = _table(path, frfs, keys, sensors, keep)
    _unit_notes(path, frfs, system, notes)
    flipped = [f for f in frfs if f.sign < 0]
    if flipped:
        note(
            notes,
            f"{path}: {_places(flipped)} multiplied by -1: their response or reference "
            "direction is negative, cre refers every FRF to the positive directions",
        )
    tables = [read_nodes(sets, path, length_unit)]
    source = str(path)
    if coordinates is not None:
        coordinates = Path(coordinates)
        tables.append(
            read_nodes(read_datasets(coordinates, "coordinates"), coordinates, length_unit)
        )
        source += f" + {coordinates}"
    first_use = {}
    for f in frfs:
        first_use.setdefault(
            f.rsp_node, f"{path}: response node {f.rsp_node} (dataset #{f.dataset.number})"
        )
    positions, unit_notes, suspicious = sensor_positions(tables, sensors, first_use)
    for text in unit_notes:
        note(notes, text)
    for text in suspicious:
        note(notes, text, LengthUnitWarning)
    sensor_names, ref_names = _written_names(frfs, sensors, keys)
    return Measurements(
        freqs,
        table,
        tuple(sensor_names or (str(n) for n in sensors)),
        positions,
        tuple(ref_names or refs),
        source=source,
        notes=tuple(notes),
        denominators=denominators,
    )


def _places(frfs: list[Frf]) -> str:
    """``datasets #1-#12, #15 (58)``: the dataset numbers of ``frfs``, in runs."""
    numbers = sorted(f.dataset.number for f in frfs)
    runs, start, prev = [], numbers[0], numbers[0]
    for number in [*numbers[1:], None]:
        if number is not None and number == prev + 1:
            prev = number
            continue
        runs.append(f"#{start}" if start == prev else f"#{start}-#{prev}")
        start = prev = number
    return f"dataset{'s' if len(numbers) > 1 else ''} {', '.join(runs)} (58)"


def _common_grid(path: Path, frfs: list[Frf], band, notes: list[str]):
    """The one frequency grid of all FRFs and the mask of the lines kept."""
    first = frfs[0]
    grid = first.freqs
    for f in frfs[1:]:
        if len(f.freqs) != len(grid) or not np.allclose(f.freqs, grid, rtol=GRID_RTOL, atol=0):
            raise MeasurementError(
                f"{f.where}: frequency grid ({f.freqs[0]:g}-{f.freqs[-1]:g} Hz, "
                f"{len(f.freqs)} values) differs from dataset #{first.dataset.number} "
                f"({grid[0]:g}-{grid[-1]:g} Hz, {len(grid)} values)"
            )
    keep = grid > 0
    if band is not None:
        lo, hi = (float(b) for b in band)
        tol = 1e-9 * max(abs(hi), 1.0)
        keep &= (grid >= lo - tol) & (grid <= hi + tol)
    if not keep.any():
        within = "above 0 Hz" if band is None else f"in {band[0]:g}-{band[1]:g} Hz"
        raise MeasurementError(
            f"{path}: no frequency line {within} ({grid[0]:g}-{grid[-1]:g} Hz in the file)"
        )
    if not keep.all():
        note(notes, lines_note(str(path), grid, ~keep, band, _places(frfs)))
    return grid[keep], keep


def _denominators(keys, frfs: list[Frf]) -> tuple[str, ...]:
    """What each reference's FRFs are per: the same for all its datasets."""
    kinds = []
    for key in keys:
        mine = [f for f in frfs if (f.ref_node, f.ref_dir) == key]
        odd = next((f for f in mine if f.denominator != mine[0].denominator), None)
        if odd is not None:
            raise MeasurementError(
                f"{odd.where}: an FRF per {units.name(odd.denominator)}, but dataset "
                f"#{mine[0].dataset.number} of the same reference is per "
                f"{units.name(mine[0].denominator)} (one kind per reference)"
            )
        kinds.append(mine[0].denominator)
    return tuple(kinds)


def _table(path: Path, frfs: list[Frf], keys, sensors, keep) -> np.ndarray:
    """FRFs (n_freqs, n_refs, n_sensors) referred to the positive directions."""
    values: dict[tuple[int, tuple[int, int]], Frf] = {}
    for f in frfs:
        key = (f.rsp_node, (f.ref_node, f.ref_dir))
        if key in values:
            raise MeasurementError(
                f"{f.where}: a second FRF for response node {f.rsp_node} and reference node "
                f"{f.ref_node} (direction {f.ref_dir}); the first is dataset "
                f"#{values[key].dataset.number}"
            )
        values[key] = f
    table = np.empty((int(keep.sum()), len(keys), len(sensors)), dtype=complex)
    for r, ref in enumerate(keys):
        for j, node in enumerate(sensors):
            f = values.get((node, ref))
            if f is None:
                raise MeasurementError(
                    f"{path}: no FRF for response node {node} and reference node {ref[0]} "
                    f"(direction {ref[1]}); every sensor needs every reference"
                )
            table[:, r, j] = f.sign * f.values[keep]
    return table


def _unit_notes(path: Path, frfs: list[Frf], system, notes: list[str]) -> None:
    """Notes of units assumed (no label, no dataset 164) or converted (factor not 1)."""
    assumed = [f for f in frfs if f.by_type and not system.given]
    if assumed:
        note(
            notes,
            f"{path}: {_places(assumed)} give no units labels and the file has no "
            "dataset 164: their units are taken as SI (Pa and m/s)",
        )
    converted: dict[tuple[str, str, float], list[Frf]] = {}
    for f in frfs:
        if f.factor != 1.0:
            converted.setdefault((f.units, f.denominator, f.factor), []).append(f)
    for (shown, den, factor), mine in converted.items():
        unit = units.FRF_SI[den]
        note(notes, f"{path}: {_places(mine)} in {shown} converted to {unit} (x {factor:.6g})")


def _check_frf_unit(path: Path, frf_unit: str, frfs: list[Frf]) -> None:
    try:
        kind, factor = units.frf_unit(frf_unit)
    except units.UnitError as exc:
        raise MeasurementError(f"{path}: frf_unit {exc}") from None
    for f in frfs:
        if f.denominator != kind or not np.isclose(f.factor, factor, rtol=1e-9, atol=0):
            raise MeasurementError(
                f"{f.where}: frf_unit = {frf_unit!r} conflicts with the file's units "
                f"({f.units}, pressure per {units.name(f.denominator)}); the file's own units "
                "win: remove frf_unit"
            )


def _written_names(frfs: list[Frf], sensors, keys):
    """Sensor and reference names from the ID lines of a file by cre, or (None, None)."""
    found = [
        names_in_id_lines(
            str(f.dataset.fields.get("id2", "")), str(f.dataset.fields.get("id4", ""))
        )
        for f in frfs
    ]
    if any(n is None for n in found):
        return None, None
    sensor = one_to_one([(f.rsp_node, n[0]) for f, n in zip(frfs, found, strict=True)])
    reference = one_to_one(
        [((f.ref_node, f.ref_dir), n[1]) for f, n in zip(frfs, found, strict=True)]
    )
    if sensor is None or reference is None:
        return None, None
    return [sensor[n] for n in sensors], [reference[k] for k in keys]
