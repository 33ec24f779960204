"""The ``[diagnosis]`` section of a study file, read into
:class:`~cre.diagnosis.settings.DiagnosisSettings` (what is too small to matter)."""

from __future__ import annotations

from dataclasses import fields

from cre.diagnosis.settings import RESOLUTION_UNITS, DiagnosisSettings, Resolution

__all__ = ["read_diagnosis"]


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
