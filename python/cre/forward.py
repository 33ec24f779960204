"""Forward frequency response: pressure per unit panel velocity at sensors."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from cre import _core
from cre.model import AcousticModel, AdmittanceSpec, SingularSystemError, _check_frequencies


@dataclass
class FrequencyResponse:
    """Frequency response functions ``H = p/u_s`` at sensors.

    Attributes
    ----------
    freqs : ndarray, shape (n_freqs,)
        Frequencies, Hz.
    values : ndarray of complex, shape (n_freqs, n_loads, n_sensors)
        Pressure per unit normal velocity of the driving panel, Pa·s/m.
    sensors : list of str
        Sensor names.
    loads : list of str
        Load-case names (the driven patches).
    """

    freqs: np.ndarray
    values: np.ndarray
    sensors: list[str]
    loads: list[str]

    def level_db(self) -> np.ndarray:
        """``20 log10 |H|`` in dB re 1 Pa·s/m."""
        return 20 * np.log10(np.maximum(np.abs(self.values), 1e-300))


def frequency_response(
    model: AcousticModel,
    freqs: Sequence[float] | np.ndarray,
    sensors: np.ndarray,
    excitation: Mapping[str, complex] | Sequence[Mapping[str, complex]],
    admittance: Mapping[str, AdmittanceSpec] | None = None,
    sensor_names: Sequence[str] | None = None,
    sound_speed: complex | None = None,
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
    excitation : mapping or sequence of mappings
        Per load case, the normal velocity (m/s, into the cavity) of each driven
        patch, e.g. ``{"dashboard": 1.0}``.
    admittance : mapping, optional
        Wall admittance (m/(Pa·s)) per patch: constants or functions of
        frequency. Patches not named are rigid.
    sensor_names : sequence of str, optional
        Names of the sensors (default ``s0, s1, …``).
    sound_speed : complex, optional
        Overrides the fluid's sound speed (a complex value models bulk damping).
    """
    freqs = np.asarray(freqs, dtype=float).ravel()
    _check_frequencies(freqs)
    cases = [excitation] if isinstance(excitation, Mapping) else list(excitation)
    if not cases:
        raise ValueError("at least one load case (excitation) is needed")
    velocities = np.zeros((len(cases), len(model.patch_names)), dtype=complex)
    for row, case in enumerate(cases):
        for name, u in case.items():
            velocities[row, model.patch_index(name)] = u
    names = (
        list(sensor_names) if sensor_names is not None else [f"s{i}" for i in range(len(sensors))]
    )
    pi = model.sensor_operator(sensors, names)
    table = model.admittance_table(freqs, admittance)
    c = complex(model.fluid.sound_speed if sound_speed is None else sound_speed)
    try:
        values = model._core.sensor_pressures(
            freqs,
            model.fluid.density,
            c,
            table,
            velocities,
            pi.indptr.astype(np.int64),
            pi.indices.astype(np.int64),
            pi.data,
        )
    except _core.SingularSystemError as err:
        raise SingularSystemError(err.args[0], err.args[1]) from None
    loads = ["+".join(case) for case in cases]
    return FrequencyResponse(freqs, values, names, loads)
