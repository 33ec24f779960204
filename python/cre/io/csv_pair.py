"""The CSV pair of measurements: ``sensors.csv`` and ``frf.csv``.

``sensors.csv``
    ``sensor,x,y,z[,sigma]`` — positions, optional noise level ``sigma``
    (standard deviation of the FRF) per sensor;
``frf.csv``
    ``frequency,sensor,reference,re,im`` — one row per frequency (Hz), sensor
    and reference.

Positions are in ``length_unit`` (default m), FRFs and ``sigma`` in
``frf_unit`` (default Pa/(m/s)); both are parsed by pint (:mod:`cre.util.units`)
and converted to SI, and ``frf_unit`` gives the denominator of every
reference (velocity, volume velocity or voltage). Rows at 0 Hz are dropped
with a note. Errors name the file, the line, the column and the value.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cre.io.measurements import MeasurementError, Measurements, lines_note, note
from cre.util import units

SENSOR_COLUMNS = ("sensor", "x", "y", "z")
FRF_COLUMNS = ("frequency", "sensor", "reference", "re", "im")


def _rows(path: Path, columns: Sequence[str], optional: Sequence[str] = ()):
    """Rows of a CSV file with a header, as (line number, dict); checks the header."""
    if not path.is_file():
        raise MeasurementError(f"{path}: file not found")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise MeasurementError(f"{path}: cannot read the file as text: {exc}") from None
    reader = csv.reader(text.splitlines())
    header = [h.strip().lower() for h in next(reader, [])]
    missing = [c for c in columns if c not in header]
    extra = [h for h in header if h not in (*columns, *optional)]
    if missing or extra:
        raise MeasurementError(
            f"{path}, line 1: header {','.join(header) or '(empty)'!r} must be "
            f"{','.join(columns)}" + (f"[,{','.join(optional)}]" if optional else "")
        )
    for line, values in enumerate(reader, start=2):
        if not values or all(not v.strip() for v in values):
            continue
        if len(values) != len(header):
            raise MeasurementError(
                f"{path}, line {line}: {len(values)} fields, the header has {len(header)}"
            )
        yield line, {h: v.strip() for h, v in zip(header, values, strict=True)}


def number_field(
    path: Path, line: int, column: str, text: str, error: type[ValueError] = MeasurementError
) -> float:
    """The finite number in a CSV field, or ``error`` naming the file, line and column."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise error(f"{path}, line {line}, column {column!r}: {text!r} is not a number")
    return value


def read_csv_pair(
    sensors: str | Path,
    frf: str | Path,
    *,
    frf_unit: str = "Pa/(m/s)",
    length_unit: str = "m",
    band: tuple[float, float] | None = None,
) -> Measurements:
    """Read measurements from ``sensors.csv`` and ``frf.csv`` (formats in the module doc).

    Parameters
    ----------
    sensors : str or Path
        ``sensor,x,y,z[,sigma]``: positions in ``length_unit``; ``sigma`` in
        ``frf_unit``.
    frf : str or Path
        ``frequency,sensor,reference,re,im``: frequency, Hz; FRF in
        ``frf_unit``. Every (frequency, sensor, reference) must appear
        exactly once.
    frf_unit : str
        Pressure per velocity, volume velocity or voltage, e.g.
        ``"Pa/(m/s)"``, ``"Pa/(m^3/s)"``, ``"Pa/(l/s)"``, ``"Pa/V"``.
    length_unit : str
        Unit of the positions, e.g. ``"m"``, ``"mm"``.
    band : (float, float), optional
        Keep only the frequencies in [f_lo, f_hi] Hz (with a note).

    Returns
    -------
    Measurements
        Sensors in the order of ``sensors.csv``, references in order of first
        appearance in ``frf.csv``.
    """
    sensors, frf = Path(sensors), Path(frf)
    try:
        denominator, factor = units.frf_unit(frf_unit)
        metres = units.length_factor(length_unit)
    except units.UnitError as exc:
        raise MeasurementError(f"{sensors} + {frf}: {exc}") from None
    names, positions, sigmas = [], [], []
    for line, row in _rows(sensors, SENSOR_COLUMNS, ("sigma",)):
        if not row["sensor"]:
            raise MeasurementError(f"{sensors}, line {line}, column 'sensor': empty name")
        if row["sensor"] in names:
            raise MeasurementError(f"{sensors}, line {line}: sensor {row['sensor']!r} repeated")
        names.append(row["sensor"])
        positions.append([number_field(sensors, line, c, row[c]) for c in "xyz"])
        if "sigma" in row:
            sigmas.append(number_field(sensors, line, "sigma", row["sigma"]))
    if not names:
        raise MeasurementError(f"{sensors}: no sensors")
    values: dict[tuple[float, str, str], complex] = {}
    refs: list[str] = []
    for line, row in _rows(frf, FRF_COLUMNS):
        f = number_field(frf, line, "frequency", row["frequency"])
        if f < 0:
            raise MeasurementError(f"{frf}, line {line}, column 'frequency': {f:g} Hz is < 0")
        if row["sensor"] not in names:
            raise MeasurementError(
                f"{frf}, line {line}, column 'sensor': {row['sensor']!r} has no coordinates "
                f"in {sensors}"
            )
        key = (f, row["sensor"], row["reference"])
        if key in values:
            raise MeasurementError(f"{frf}, line {line}: a second row for {key}")
        values[key] = complex(
            number_field(frf, line, "re", row["re"]), number_field(frf, line, "im", row["im"])
        )
        if row["reference"] not in refs:
            refs.append(row["reference"])
    if not values:
        raise MeasurementError(f"{frf}: no FRF rows")
    notes: list[str] = []
    freqs = _kept(frf, sorted({k[0] for k in values}), band, notes)
    table = np.empty((len(freqs), len(refs), len(names)), dtype=complex)
    for i, f in enumerate(freqs):
        for r, ref in enumerate(refs):
            for s, name in enumerate(names):
                try:
                    table[i, r, s] = values[(f, name, ref)]
                except KeyError:
                    raise MeasurementError(
                        f"{frf}: no row for frequency {f:g} Hz, sensor {name!r}, reference "
                        f"{ref!r} (every sensor needs every frequency and reference)"
                    ) from None
    if factor != 1.0:
        note(
            notes,
            f"{frf}: FRFs in {frf_unit} converted to {units.FRF_SI[denominator]} (x {factor:.6g})",
        )
    if metres != 1.0:
        note(notes, f"{sensors}: positions in {length_unit} converted to m (x {metres:.6g})")
    return Measurements(
        np.array(freqs),
        table * factor,
        tuple(names),
        np.array(positions) * metres,
        tuple(refs),
        sigma=np.array(sigmas) * factor if sigmas else None,
        source=f"{sensors} + {frf}",
        notes=tuple(notes),
        denominators=(denominator,) * len(refs),
    )


def _kept(path: Path, freqs: list[float], band, notes: list[str]) -> list[float]:
    """The frequencies above 0 Hz (and within ``band``), with a note of the others."""
    grid = np.array(freqs)
    keep = grid > 0
    if band is not None:
        tol = 1e-9 * max(abs(float(band[1])), 1.0)
        keep &= (grid >= float(band[0]) - tol) & (grid <= float(band[1]) + tol)
    if not keep.any():
        raise MeasurementError(
            f"{path}: no frequency above 0 Hz"
            + (f" in {band[0]:g}-{band[1]:g} Hz" if band is not None else "")
        )
    if not keep.all():
        note(notes, lines_note(str(path), grid, ~keep, band, "every sensor and reference"))
    return [f for f, k in zip(freqs, keep, strict=True) if k]


def write_csv_pair(measurements: Measurements, sensors: str | Path, frf: str | Path) -> None:
    """Write measurements (or model FRFs) as a CSV pair that :func:`read_csv_pair` reads.

    Values are written with 17 significant digits, so the round trip is exact.
    """
    m = measurements
    with open(sensors, "w", newline="", encoding="utf-8") as fh:
        out = csv.writer(fh)
        out.writerow([*SENSOR_COLUMNS, *(["sigma"] if m.sigma is not None else [])])
        for s, name in enumerate(m.sensors):
            extra = [repr(float(m.sigma[s]))] if m.sigma is not None else []
            out.writerow([name, *(repr(float(x)) for x in m.positions[s]), *extra])
    with open(frf, "w", newline="", encoding="utf-8") as fh:
        out = csv.writer(fh)
        out.writerow(FRF_COLUMNS)
        for i, f in enumerate(m.freqs):
            for r, ref in enumerate(m.references):
                for s, name in enumerate(m.sensors):
                    h = m.frf[i, r, s]
                    out.writerow(
                        [repr(float(f)), name, ref, repr(float(h.real)), repr(float(h.imag))]
                    )
