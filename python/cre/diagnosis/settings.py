"""The settings of a diagnosis: what is too small to matter.

They are the ``[diagnosis]`` section of a study file (read by
:func:`cre.study.diagnosis.read_diagnosis`):

.. code-block:: toml

    [diagnosis]
    check_rounds = 3      # enrichments of a reduced basis whose full-order check fails

    [diagnosis.resolution]  # sizes below which a fitted effect does not matter (defaults)
    temperature_change = 0.5  # K
    loss_factor = 1e-3
    magnitude = 0.02          # relative
    phase = 2.0               # degrees
    admittance = 0.01         # largest |ρc·a| of a new wall law over the band
    position = 0.01           # m

An effect the data can detect but whose fitted size stays below its
resolution (air 0.08 K warmer, a source 0.5 % stronger) is reported as
statistically detectable but physically negligible, and not suggested.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: Units of each resolution, for messages and the documentation.
RESOLUTION_UNITS = {
    "temperature_change": "K",
    "loss_factor": "",
    "magnitude": "relative",
    "phase": "deg",
    "admittance": "of 1/ρc",
    "position": "m",
}


@dataclass(frozen=True)
class Resolution:
    """Sizes below which an effect is physically negligible.

    Attributes
    ----------
    temperature_change : float
        Air temperature change, K (a thermometer's resolution).
    loss_factor : float
        Bulk loss factor of the air.
    magnitude : float
        Relative change of a source's strength (0.02: within ±2 %).
    phase : float
        Change of a source's phase, degrees.
    admittance : float
        Largest ``|ρc·a|`` over the band of a new wall law (an absorber, a
        panel, a leak), or of its change (a material's other build-up): 0.01
        absorbs at most about 4 % of the sound at normal incidence.
    position : float
        Distance a microphone or a point source is moved, m.
    """

    temperature_change: float = 0.5
    loss_factor: float = 1e-3
    magnitude: float = 0.02
    phase: float = 2.0
    admittance: float = 0.01
    position: float = 0.01


@dataclass(frozen=True)
class DiagnosisSettings:
    """The ``[diagnosis]`` section (defaults when the study has none)."""

    resolution: Resolution = field(default_factory=Resolution)
    check_rounds: int = 3
