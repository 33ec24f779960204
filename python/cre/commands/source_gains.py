"""The gains of sources of unknown sensitivity in an update: stage 1's per
frequency, and a smooth rational model of each for the forward check.

A loudspeaker driven by a known voltage gives FRFs per volt; stage 1 fits its
gain (volume velocity per volt) with the admittances at every frequency
(:class:`cre.functional.CreFunctional` ``free_gain``). To compare the model's
FRFs with the measured ones between the updating frequencies, the gains are
smoothed by :func:`cre.update.gain_model.fit_gain_model`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cre.commands.context import UpdateContext
from cre.update import Stage1Result
from cre.update.gain_model import GainModel, fit_gain_model


@dataclass(frozen=True)
class SourceGains:
    """Stage 1's gains of the references of unknown gain, and their smooth models.

    Attributes
    ----------
    references : tuple of str
        The references whose gain was fitted.
    freqs : ndarray
        The updating frequencies, Hz.
    values, uncertainty : ndarray of complex, shape (n_freqs, n_references)
        The fitted gains and the standard deviations of ``ln|g|`` (real part)
        and of the phase in radians (imaginary part).
    models : dict of str to GainModel
        The smooth gain of each reference.
    """

    references: tuple[str, ...]
    freqs: np.ndarray
    values: np.ndarray
    uncertainty: np.ndarray
    models: dict[str, GainModel]

    def factors(self, study_references, freqs) -> np.ndarray:
        """Per frequency (Hz) and reference of the study, the smooth gain
        (1 for a calibrated reference), shape (n_freqs, n_refs)."""
        out = np.ones((len(freqs), len(study_references)), dtype=complex)
        for r, ref in enumerate(study_references):
            if ref in self.models:
                out[:, r] = self.models[ref](freqs)
        return out

    def to_dict(self) -> dict:
        out = {}
        for k, ref in enumerate(self.references):
            model = self.models[ref]
            out[ref] = {
                "frequencies_hz": self.freqs,
                "gain": [[g.real, g.imag] for g in self.values[:, k]],
                "sigma_ln_magnitude": self.uncertainty[:, k].real,
                "sigma_phase_rad": self.uncertainty[:, k].imag,
                "smooth": {**model.to_dict(), "order": list(model.order)},
            }
        return out


def source_gains(ctx: UpdateContext, s1: Stage1Result) -> SourceGains | None:
    """The fitted gains of the study's uncalibrated references (None if there are none).

    Also sets the functional's data levels to stage 1's, so that the CRE
    misfits computed afterwards in this process are in stage 1's units.
    """
    free = ctx.functional.free_gain
    if not any(free):
        return None
    ctx.functional.data_level = {p.frequency: p.data_level for p in s1.points}
    refs = tuple(ref for ref, f in zip(ctx.study.references, free, strict=True) if f)
    index = [k for k, f in enumerate(free) if f]
    values = np.array([[p.gain[k] for k in index] for p in s1.points], dtype=complex)
    sigma = np.array([[p.gain_uncertainty[k] for k in index] for p in s1.points], dtype=complex)
    models = {}
    for j, ref in enumerate(refs):
        # σ of the real and imaginary parts of g from those of ln|g| and the phase.
        spread = np.abs(values[:, j]) * np.hypot(sigma[:, j].real, sigma[:, j].imag) / np.sqrt(2)
        ok = np.isfinite(spread) & (spread > 0)
        models[ref] = fit_gain_model(ctx.freqs, values[:, j], spread if ok.all() else None)
    return SourceGains(refs, np.asarray(ctx.freqs, dtype=float), values, sigma, models)
