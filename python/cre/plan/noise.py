"""The noise a microphone at a new position would have.

A study declares its noise through the ``sigma`` of its measured sensors (in
``sensors.csv`` or the UFF) or in its ``[plan]`` table: ``noise``, a fraction
of the FRF's RMS level at the position (a measurement chain whose error is a
fraction of what it measures), or ``sigma``, one level for every position.
Without either, the measured sensors' ``sigma`` relative to their own
measured level gives the fraction (the median over the sensors).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class NoiseModelError(ValueError):
    """No noise model can be made from the study."""


@dataclass(frozen=True)
class NoiseModel:
    """σ of a microphone (the FRFs' unit) from the level it would measure.

    Attributes
    ----------
    relative : float or None
        σ = ``relative`` × RMS level of the FRF at the position.
    sigma : float or None
        One σ for every position.
    source : str
        Where the model comes from, in words.
    """

    relative: float | None = None
    sigma: float | None = None
    source: str = ""

    def levels(self, rms: np.ndarray) -> np.ndarray:
        """σ at positions whose FRFs have the RMS levels ``rms``."""
        rms = np.asarray(rms, dtype=float)
        if self.sigma is not None:
            return np.full(rms.shape, float(self.sigma))
        return float(self.relative) * rms

    def describe(self) -> str:
        if self.sigma is not None:
            return f"σ = {self.sigma:.4g} at every position ({self.source})"
        return f"σ = {100 * self.relative:.3g} % of the RMS level at each position ({self.source})"


def noise_model(settings, measured=None, study_path="") -> NoiseModel:
    """The noise model of a study.

    Parameters
    ----------
    settings : PlanSettings
        The study's ``[plan]`` table.
    measured : Measurements, optional
        The study's measurements at its updating frequencies.
    study_path : str or Path
        For messages.

    Raises
    ------
    NoiseModelError
        If neither ``[plan]`` nor the measurements give a noise level.
    """
    if settings.sigma is not None:
        return NoiseModel(sigma=settings.sigma, source="[plan] sigma")
    if settings.noise is not None:
        return NoiseModel(relative=settings.noise, source="[plan] noise")
    if measured is None or measured.sigma is None:
        why = "has no measurements" if measured is None else "has measurements without sigma"
        raise NoiseModelError(
            f"{study_path}: no noise model: the study {why}; give [plan] noise = 0.01 (σ as "
            "a fraction of the FRF's level) or sigma = ... (one σ in the FRFs' unit)"
        )
    rms = np.sqrt(np.mean(np.abs(measured.frf) ** 2, axis=(0, 1)))
    ratio = np.asarray(measured.sigma) / np.where(rms > 0, rms, np.inf)
    rel = float(np.median(ratio))
    return NoiseModel(
        relative=rel, source=f"the measured sensors' sigma over their level, median of {len(ratio)}"
    )
