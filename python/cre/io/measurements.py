"""Measured frequency response functions: the data a model is updated against.

A :class:`Measurements` holds the FRFs of every microphone for every
reference (load case), on one frequency grid, with the microphone positions:
pressure per the reference's excitation, which is a normal velocity (Pa·s/m),
a volume velocity (Pa·s/m³) or a loudspeaker voltage (Pa/V), one kind per
reference (:attr:`Measurements.denominators`). It is read
from a Universal File (datasets 58 and 15/2411, see :mod:`cre.io.uff`) or from a
plain CSV pair (``sensors.csv`` and ``frf.csv``, see :mod:`cre.io.csv_pair`), both
by :func:`cre.io.measurement_files.read_measurements`.

Every reader raises :class:`MeasurementError` (a ``ValueError``) naming the
file, the field and the offending value; no reader ever writes to its inputs.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from cre.util import units

#: Relative tolerance under which two frequency grids are the same grid.
SAME_GRID_RTOL = 1e-9
#: What the FRF of a reference is per: the kinds of :attr:`Measurements.denominators`.
DENOMINATORS = units.FRF_DENOMINATORS
#: SI unit of the FRF of each denominator.
FRF_UNITS = units.FRF_SI
#: Time conventions of measured FRFs: cre's own (e^{+jωt}) and its conjugate.
CONVENTIONS = ("e+jwt", "e-jwt")


class MeasurementError(ValueError):
    """Measured data that cannot be used; the message names file, field and value."""


class InterpolationWarning(UserWarning):
    """Measured FRFs were interpolated to other frequencies than those measured."""


class MeasurementNote(UserWarning):
    """Something was done to measured data while reading them: lines dropped, units
    converted, signs of directions applied, the time convention changed, units assumed.

    The same text is kept in :attr:`Measurements.notes`.
    """


class LengthUnitWarning(MeasurementNote):
    """Sensor coordinates without a length unit that look like millimetres read as metres."""


def note(notes: list[str], text: str, category: type[UserWarning] = MeasurementNote) -> None:
    """Add ``text`` to ``notes`` and warn it (the cli shows warnings as notes)."""
    notes.append(text)
    warnings.warn(text, category, stacklevel=3)


@dataclass(frozen=True, eq=False)
class Measurements:
    """Measured FRFs at microphones for one or more references.

    Parameters
    ----------
    freqs : ndarray, shape (n_freqs,)
        Frequencies, Hz, strictly increasing.
    frf : ndarray of complex, shape (n_freqs, n_refs, n_sensors)
        Pressure per unit excitation of each reference, in the SI unit of its
        denominator (:data:`FRF_UNITS`), time dependence ``e^{+jωt}``.
    sensors : tuple of str
        Sensor (microphone) names.
    positions : ndarray, shape (n_sensors, 3)
        Sensor positions, m (z = 0 for a 2D model).
    references : tuple of str
        Reference (load case) names, e.g. UFF reference node numbers.
    sigma : ndarray, shape (n_sensors,), optional
        Noise level (standard deviation of the FRF) per sensor, in the FRF's unit.
    source : str
        The file(s) the data came from, used in messages.
    notes : tuple of str
        What was done to the data after reading (interpolation, ...).
    denominators : tuple of str, optional
        What the FRF of each reference is per: ``"velocity"`` (normal
        velocity, m/s), ``"volume_velocity"`` (m³/s) or ``"voltage"`` (V);
        all ``"velocity"`` when not given.
    """

    freqs: np.ndarray
    frf: np.ndarray
    sensors: tuple[str, ...]
    positions: np.ndarray
    references: tuple[str, ...]
    sigma: np.ndarray | None = None
    source: str = "<memory>"
    notes: tuple[str, ...] = field(default=())
    denominators: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        src = self.source
        freqs = np.array(self.freqs, dtype=float).ravel()
        frf = np.array(self.frf, dtype=complex)
        pos = np.array(self.positions, dtype=float)
        sensors = tuple(str(s) for s in self.sensors)
        refs = tuple(str(r) for r in self.references)
        if len(freqs) == 0 or not np.all(np.isfinite(freqs)) or np.any(freqs <= 0):
            raise MeasurementError(f"{src}: frequencies must be finite and > 0 Hz")
        if np.any(np.diff(freqs) <= 0):
            raise MeasurementError(f"{src}: frequencies must be strictly increasing")
        if frf.shape != (len(freqs), len(refs), len(sensors)):
            raise MeasurementError(
                f"{src}: frf has shape {frf.shape}, expected (n_freqs, n_refs, n_sensors) = "
                f"{(len(freqs), len(refs), len(sensors))}"
            )
        if pos.shape != (len(sensors), 3):
            raise MeasurementError(f"{src}: positions must have shape ({len(sensors)}, 3)")
        kinds = ("velocity",) * len(refs) if self.denominators is None else self.denominators
        kinds = tuple(str(k) for k in kinds)
        if len(kinds) != len(refs) or any(k not in DENOMINATORS for k in kinds):
            raise MeasurementError(
                f"{src}: denominators must be one of {', '.join(DENOMINATORS)} per reference "
                f"({len(refs)}), got {kinds!r}"
            )
        for what, names in (("sensor", sensors), ("reference", refs)):
            if len(set(names)) != len(names):
                dup = next(n for n in names if names.count(n) > 1)
                raise MeasurementError(f"{src}: {what} {dup!r} appears twice")
        _check_finite(src, "frf", frf, freqs, refs, sensors)
        if not np.all(np.isfinite(pos)):
            bad = sensors[int(np.flatnonzero(~np.isfinite(pos).all(axis=1))[0])]
            raise MeasurementError(f"{src}: sensor {bad!r} has a non-finite position")
        sigma = None
        if self.sigma is not None:
            sigma = np.array(self.sigma, dtype=float).ravel()
            if sigma.shape != (len(sensors),) or not np.all(np.isfinite(sigma) & (sigma > 0)):
                raise MeasurementError(f"{src}: sigma must be one finite value > 0 per sensor")
        # Read-only copies: a Measurements is shared by stages and must not drift.
        for name, value in (("freqs", freqs), ("frf", frf), ("positions", pos), ("sigma", sigma)):
            if value is not None:
                value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "sensors", sensors)
        object.__setattr__(self, "references", refs)
        object.__setattr__(self, "notes", tuple(self.notes))
        object.__setattr__(self, "denominators", kinds)

    @property
    def n_sensors(self) -> int:
        """Number of sensors."""
        return len(self.sensors)

    def positions_in(self, dim: int) -> np.ndarray:
        """Sensor positions for a ``dim``-dimensional model, shape (n_sensors, dim), m.

        Raises
        ------
        MeasurementError
            For a 2D model, if a sensor has a z coordinate other than 0.
        """
        if dim == 3:
            return np.array(self.positions)
        off = np.abs(self.positions[:, dim:]).max(axis=1) > 1e-9
        if off.any():
            name = self.sensors[int(np.flatnonzero(off)[0])]
            raise MeasurementError(
                f"{self.source}: sensor {name!r} has z = {self.positions[off][0, 2]:g} m but the "
                "mesh is 2D (sensors of a 2D model need z = 0)"
            )
        return np.array(self.positions[:, :dim])

    def select(
        self, sensors: Sequence[str] | None = None, references: Sequence[str] | None = None
    ) -> Measurements:
        """The measurements of some sensors and references only, in the given order."""
        s_idx = _indices(self.source, "sensor", self.sensors, sensors)
        r_idx = _indices(self.source, "reference", self.references, references)
        return replace(
            self,
            frf=self.frf[:, r_idx][:, :, s_idx],
            sensors=tuple(self.sensors[i] for i in s_idx),
            positions=self.positions[s_idx],
            references=tuple(self.references[i] for i in r_idx),
            sigma=None if self.sigma is None else self.sigma[s_idx],
            denominators=tuple(self.denominators[i] for i in r_idx),
        )

    def at_frequencies(self, freqs: Sequence[float] | np.ndarray) -> Measurements:
        """The FRFs at other frequencies, Hz.

        On the measured grid (to a relative 1e-9) the values are taken as
        they are. Otherwise real and imaginary parts are interpolated linearly
        between neighbouring measured frequencies; this is said by an
        :class:`InterpolationWarning` and recorded in ``notes``.

        Raises
        ------
        MeasurementError
            If a frequency lies outside the measured range (no extrapolation).
        """
        target = np.asarray(freqs, dtype=float).ravel()
        if len(target) == 0 or not np.all(np.isfinite(target)):
            raise MeasurementError("requested frequencies must be finite and non-empty")
        lo, hi = self.freqs[0], self.freqs[-1]
        tol = SAME_GRID_RTOL * hi
        outside = (target < lo - tol) | (target > hi + tol)
        if outside.any():
            raise MeasurementError(
                f"{self.source}: {target[outside][0]:g} Hz is outside the measured range "
                f"{lo:g}-{hi:g} Hz; cre does not extrapolate measurements"
            )
        nearest = np.clip(np.searchsorted(self.freqs, target), 0, len(self.freqs) - 1)
        below = np.clip(nearest - 1, 0, None)
        pick = np.where(
            np.abs(self.freqs[below] - target) < np.abs(self.freqs[nearest] - target),
            below,
            nearest,
        )
        on_grid = np.abs(self.freqs[pick] - target) <= SAME_GRID_RTOL * np.maximum(target, 1.0)
        if on_grid.all():
            return replace(self, freqs=self.freqs[pick], frf=self.frf[pick])
        flat = self.frf.reshape(len(self.freqs), -1)
        values = np.empty((len(target), flat.shape[1]), dtype=complex)
        for j in range(flat.shape[1]):
            values[:, j] = np.interp(target, self.freqs, flat[:, j].real) + 1j * np.interp(
                target, self.freqs, flat[:, j].imag
            )
        values[on_grid] = flat[pick[on_grid]]
        note = (
            f"measured FRFs of {self.source} interpolated (linear in real and imaginary parts) "
            f"to {int((~on_grid).sum())} of {len(target)} frequencies not on the measured grid"
        )
        warnings.warn(note, InterpolationWarning, stacklevel=2)
        return replace(
            self,
            freqs=target,
            frf=values.reshape(len(target), *self.frf.shape[1:]),
            notes=(*self.notes, note),
        )


def _indices(source: str, what: str, known: tuple[str, ...], wanted) -> list[int]:
    if wanted is None:
        return list(range(len(known)))
    missing = [str(w) for w in wanted if str(w) not in known]
    if missing:
        raise MeasurementError(
            f"{source}: no {what} {missing[0]!r}; the {what}s are {', '.join(known)}"
        )
    return [known.index(str(w)) for w in wanted]


def _check_finite(source, what, frf, freqs, refs, sensors) -> None:
    bad = ~np.isfinite(frf)
    if bad.any():
        f, r, s = (int(i[0]) for i in np.nonzero(bad))
        raise MeasurementError(
            f"{source}: {what} of sensor {sensors[s]!r}, reference {refs[r]!r} at "
            f"{freqs[f]:g} Hz is {frf[f, r, s]} (not a finite number)"
        )


def in_time_convention(data: Measurements, convention: str) -> Measurements:
    """Measurements written for ``convention`` in cre's ``e+jwt`` (conjugated if ``e-jwt``).

    An FRF is the ratio of complex amplitudes; a signal written as
    ``Re(X e^{+jωt})`` is ``Re(X* e^{-jωt})``, so the ``e-jwt`` amplitudes are
    the conjugates of the ``e+jwt`` ones, and so are their ratios.
    """
    if convention not in CONVENTIONS:
        raise MeasurementError(
            f"convention must be {' or '.join(repr(c) for c in CONVENTIONS)}, got {convention!r}"
        )
    if convention == "e+jwt":
        return data
    notes: list[str] = list(data.notes)
    note(notes, f"FRFs of {data.source} conjugated: written for e-jwt, cre uses e+jwt")
    return replace(data, frf=np.conj(data.frf), notes=tuple(notes))


def lines_note(source: str, freqs: np.ndarray, dropped: np.ndarray, band, places: str) -> str:
    """The note of frequency lines dropped at reading: which lines of which datasets, and why."""
    lines = freqs[dropped]
    zero = lines <= 0
    why = []
    if zero.any():
        at = "0 Hz" if np.all(lines[zero] == 0) else "or below 0 Hz"
        why.append(f"{at} (cre needs frequencies > 0 Hz)")
    if (~zero).any():
        shown = ", ".join(f"{f:g}" for f in lines[~zero][:4]) + (
            ", ..." if (~zero).sum() > 4 else ""
        )
        why.append(f"{int((~zero).sum())} outside the band {band[0]:g}-{band[1]:g} Hz ({shown} Hz)")
    return f"{source}: dropped the line(s) at {' and '.join(why)} of {places}"
