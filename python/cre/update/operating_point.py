"""The measurements and the model's state at a set of frequencies, as one value.

Stage 1 starts from such a point, and the reduced basis is certified, enriched
and verified at one: the frequencies, what was measured there, and the
admittances, sound speed and load gains the CRE is evaluated with.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

#: An admittance per material or patch: a constant or a function of frequency (Hz).
Parameter = complex | Callable[[float], complex]


@dataclass(frozen=True, eq=False)
class OperatingPoint:
    """Measurements and model state at a set of frequencies.

    Attributes
    ----------
    freqs : ndarray, shape (n_freqs,)
        Hz.
    measured : ndarray of complex, shape (n_freqs, n_loads, n_sensors) or (n_freqs, n_sensors)
        Measured FRFs at each frequency, Pa·s/m (or per volt).
    admittance : mapping of str to Parameter
        Per material, a constant admittance (m/(Pa·s)) or a function of
        frequency (Hz) returning one: the state (for stage 1, its start).
    fixed : mapping of str to Parameter
        The same per patch that is not a material (empty: none).
    sound_speed : complex, optional
        m/s; default the model fluid's.
    load_gain : ndarray of complex, shape (n_loads,), optional
        Gain on each load case's sources (default 1).
    """

    freqs: np.ndarray
    measured: np.ndarray
    admittance: Mapping[str, Parameter]
    fixed: Mapping[str, Parameter] = field(default_factory=dict)
    sound_speed: complex | None = None
    load_gain: np.ndarray | None = None

    def __post_init__(self):
        # Frozen: the normalized arrays are set through object.__setattr__.
        object.__setattr__(self, "freqs", np.atleast_1d(np.asarray(self.freqs, dtype=float)))
        object.__setattr__(self, "measured", np.asarray(self.measured, dtype=complex))
        object.__setattr__(self, "fixed", self.fixed or {})

    @property
    def n_freqs(self) -> int:
        return len(self.freqs)

    def measured_by_load(self, n_loads: int) -> np.ndarray:
        """The measurements as (n_freqs, n_loads, n_sensors)."""
        return self.measured.reshape(self.n_freqs, n_loads, -1)

    def admittance_at(self, frequency: float) -> dict[str, complex]:
        """The material admittances at ``frequency`` (Hz), m/(Pa·s)."""
        return values_at(self.admittance, frequency)

    def fixed_at(self, frequency: float) -> dict[str, complex]:
        """The fixed patch admittances at ``frequency`` (Hz), m/(Pa·s)."""
        return values_at(self.fixed, frequency)

    def subset(self, picked: Sequence[int], n_loads: int) -> OperatingPoint:
        """The point at the frequencies ``freqs[picked]`` only."""
        picked = list(picked)
        return replace(
            self, freqs=self.freqs[picked], measured=self.measured_by_load(n_loads)[picked]
        )

    def with_admittance(self, admittance: Mapping[str, Parameter]) -> OperatingPoint:
        """The same measurements at other material admittances."""
        return replace(self, admittance=admittance)


def values_at(params: Mapping[str, Parameter], frequency: float) -> dict[str, complex]:
    """Every parameter's value at ``frequency`` (Hz), constants as they are."""
    return {k: complex(v(frequency)) if callable(v) else complex(v) for k, v in params.items()}
