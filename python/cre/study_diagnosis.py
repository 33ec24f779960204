"""The ``[diagnosis]`` section of a study file: what is too small to matter.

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

from dataclasses import dataclass, field, fields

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


def read_diagnosis(doc, value) -> DiagnosisSettings:
    """Validate ``[diagnosis]`` (``value`` its TOML table, or None)."""
    if value is None:
        return DiagnosisSettings()
    t = doc.table(("diagnosis",), value, ("resolution", "check_rounds"))
    resolution = Resolution()
    if "resolution" in t:
        names = tuple(f.name for f in fields(Resolution))
        r = doc.table(("diagnosis", "resolution"), t.raw("resolution"), names)
        given = {n: r.number(n, unit=RESOLUTION_UNITS[n]) for n in names if n in r}
        for n, v in given.items():
            if v < 0:
                raise r.error(n, f"must be ≥ 0 ({RESOLUTION_UNITS[n]}), got {v!r}")
        resolution = Resolution(**given)
    rounds = t.number("check_rounds", default=3, low=0, high=20)
    if rounds != int(rounds):
        raise t.error("check_rounds", f"must be a whole number, got {rounds!r}")
    return DiagnosisSettings(resolution, int(rounds))
