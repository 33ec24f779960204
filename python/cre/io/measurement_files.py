"""Measurements read from their files: a Universal File or a CSV pair.

The readers of each format (:mod:`cre.io.uff`, :mod:`cre.io.csv_pair`) build a
:class:`~cre.io.measurements.Measurements`; :func:`read_measurements` picks the
reader from the files it is given and puts the FRFs in cre's time convention.
"""

from __future__ import annotations

from pathlib import Path

from cre.io.csv_pair import read_csv_pair
from cre.io.measurements import CONVENTIONS, MeasurementError, Measurements, in_time_convention
from cre.io.uff import read_uff

__all__ = ["read_measurements"]


def read_measurements(
    file: str | Path | None = None,
    *,
    coordinates: str | Path | None = None,
    sensors: str | Path | None = None,
    frf: str | Path | None = None,
    convention: str = "e+jwt",
    length_unit: str | None = None,
    frf_unit: str | None = None,
    band: tuple[float, float] | None = None,
) -> Measurements:
    """Read measurements from a Universal File or from a CSV pair.

    Parameters
    ----------
    file : str or Path, optional
        Universal File with FRFs (dataset 58) and usually coordinates (15 or 2411).
    coordinates : str or Path, optional
        A second Universal File with the coordinates, if ``file`` lacks them.
    sensors, frf : str or Path, optional
        The CSV pair, instead of ``file``.
    convention : {"e+jwt", "e-jwt"}
        Time dependence the FRFs were written for. FRFs of FFT analysers
        follow ``e+jwt``, cre's own; ``e-jwt`` data are conjugated (with a
        note).
    length_unit : str, optional
        Unit of the coordinates (``"mm"``, ...): for a Universal File when it
        has no dataset 164 (with one, they must agree); for the CSV pair the
        unit of ``sensors.csv`` (default m).
    frf_unit : str, optional
        Unit of the FRFs of the CSV pair (default ``"Pa/(m/s)"``; e.g.
        ``"Pa/(m^3/s)"``, ``"Pa/V"``, ``"kPa/(mm/s)"``). For a Universal File
        the file's own units win: a different ``frf_unit`` is an error.
    band : (float, float), optional
        Keep only the lines within [f_lo, f_hi] Hz (a note says which were
        dropped). Lines at 0 Hz are always dropped, with a note.
    """
    if convention not in CONVENTIONS:
        raise MeasurementError(
            f"convention must be {' or '.join(repr(c) for c in CONVENTIONS)}, got {convention!r}"
        )
    if file is not None and (sensors is not None or frf is not None):
        raise MeasurementError("give either a Universal File or a sensors.csv + frf.csv pair")
    if file is not None:
        data = read_uff(
            file, coordinates=coordinates, length_unit=length_unit, frf_unit=frf_unit, band=band
        )
    else:
        if sensors is None or frf is None:
            raise MeasurementError("a CSV pair needs both sensors.csv and frf.csv")
        data = read_csv_pair(
            sensors, frf, frf_unit=frf_unit or "Pa/(m/s)", length_unit=length_unit or "m", band=band
        )
    return in_time_convention(data, convention)
