"""Forward frequency response: pressure per unit panel velocity at sensors."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from cre import _core
from cre.fem.model import AcousticModel, AdmittanceSpec, SingularSystemError, _check_frequencies
from cre.fem.sources import case_label, load_cases, load_distribution


@dataclass
class FrequencyResponse:
    """Frequency response functions at sensors: the pressure of each load case.

    Attributes
    ----------
    freqs : ndarray, shape (n_freqs,)
        Frequencies, Hz.
    values : ndarray of complex, shape (n_freqs, n_loads, n_sensors)
        Pressure of each load case as given (per unit normal velocity of a
        driving panel with ``u_s = 1`` m/s: Pa·s/m; per unit volume velocity
        of a point source with ``Q = 1`` m³/s: Pa·s/m³).
    sensors : list of str
        Sensor names.
    loads : list of str
        Load-case names (the driven patches and point sources).
    """

    freqs: np.ndarray
    values: np.ndarray
    sensors: list[str]
    loads: list[str]

    def level_db(self) -> np.ndarray:
        """``20 log10 |H|`` in dB re 1 (Pa·s/m for patch loads, Pa·s/m³ for point sources)."""
        return 20 * np.log10(np.maximum(np.abs(self.values), 1e-300))


def frequency_response(
    model: AcousticModel,
    freqs: Sequence[float] | np.ndarray,
    sensors: np.ndarray,
    excitation,
    admittance: Mapping[str, AdmittanceSpec] | None = None,
    sensor_names: Sequence[str] | None = None,
    sound_speed: complex | None = None,
    points: np.ndarray | None = None,
    point_admittance: np.ndarray | None = None,
) -> FrequencyResponse:
    """Frequency response at the sensors for one or several load cases.

    Parameters
    ----------
    model : AcousticModel
        The discretized cavity.
    freqs : array_like
        Frequencies, Hz (> 0).
    sensors : array_like, shape (n_sensors, dim)
        Microphone positions, m.
    excitation : mapping, source or sequence of those
        The load cases (see :func:`cre.fem.sources.load_cases`): e.g.
        ``{"dashboard": 1.0}`` (normal velocity, m/s, into the cavity) or
        ``PointSource((1.2, 0.4, 0.9), 1e-3)`` (volume velocity, m³/s).
    admittance : mapping, optional
        Wall admittance (m/(Pa·s)) per patch: constants or functions of
        frequency. Patches not named are rigid.
    sensor_names : sequence of str, optional
        Names of the sensors (default ``s0, s1, …``).
    sound_speed : complex, optional
        Overrides the fluid's sound speed (a complex value models bulk damping).
    points : array_like, shape (n_points, dim), optional
        Positions of point admittances (holes in the walls), m.
    point_admittance : array_like, shape (n_freqs, n_points), optional
        Their volume-velocity admittances ``Y`` at each frequency, m³/(Pa·s)
        (see :mod:`cre.admittance.openings`).
    """
    freqs = np.asarray(freqs, dtype=float).ravel()
    _check_frequencies(freqs)
    cases = load_cases(excitation)
    loads = load_distribution(model, cases)
    names = (
        list(sensor_names) if sensor_names is not None else [f"s{i}" for i in range(len(sensors))]
    )
    pi = model.sensor_operator(sensors, names)
    table = model.admittance_table(freqs, admittance)
    c = complex(model.fluid.wave_speed if sound_speed is None else sound_speed)
    point_kw = model.point_arguments(points, point_admittance, len(freqs))
    try:
        values = model._core.sensor_pressures(
            freqs,
            model.fluid.density,
            c,
            table,
            loads,
            model.sensor_rows(pi),
            **point_kw,
        )
    except _core.SingularSystemError as err:
        raise SingularSystemError(err.args[0], err.args[1]) from None
    return FrequencyResponse(freqs, values, names, [case_label(c) for c in cases])
