"""Compare: measured and model FRFs per sensor (dB, phase), misfit per sensor and per
frequency, the frequency-accumulated error, and ``e²`` per frequency in noise-floor units."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cre.diagnosis.problem import ModelState, Problem
from cre.fem.forward import frequency_response
from cre.update import accumulated_error


@dataclass
class Comparison:
    """Model against measurement at the diagnosis frequencies.

    Attributes
    ----------
    freqs : ndarray, shape (n_f,)
    measured, model : ndarray of complex, shape (n_f, n_loads, n_s)
        FRFs, Pa·s/m.
    misfit : ndarray, shape (n_f, n_s)
        ``|H − H̃|²/σ²`` averaged over load cases (1: at the noise).
    e2_normalized : ndarray, shape (n_f,)
        ``e²`` per frequency over its noise floor.
    accumulated : ndarray, shape (n_f, n_loads, n_s)
        ``sqrt(∫|H̃ − H|² df)``, Pa·s/m·Hz^½.
    """

    freqs: np.ndarray
    measured: np.ndarray
    model: np.ndarray
    misfit: np.ndarray
    e2_normalized: np.ndarray
    accumulated: np.ndarray

    def level_db(self, which: str = "model") -> np.ndarray:
        """``20 log10 |H|``, dB re 1 Pa·s/m."""
        return 20 * np.log10(np.maximum(np.abs(getattr(self, which)), 1e-300))

    def phase_deg(self, which: str = "model") -> np.ndarray:
        return np.rad2deg(np.angle(getattr(self, which)))

    @property
    def misfit_per_sensor(self) -> np.ndarray:
        return self.misfit.mean(axis=0)

    @property
    def misfit_per_frequency(self) -> np.ndarray:
        return self.misfit.mean(axis=1)


def model_frf(problem: Problem, state: ModelState, gains: np.ndarray | None = None) -> np.ndarray:
    """Forward FRFs of ``state`` at the sensors, shape (n_f, n_loads, n_s).

    ``gains`` (n_f, n_loads): further factors on the loads, e.g. the fitted
    gains of loads of unknown gain (``CreResult.gain``)."""
    fx = problem.functional
    names = problem.patch_names
    out = np.zeros(problem.measured.shape, dtype=complex)
    for i, f in enumerate(problem.freqs):
        adm = {p: a for p, a in zip(names, state.admittance[i], strict=True) if a != 0}
        h = frequency_response(
            fx.model, [f], fx.sensors, fx.load_cases, adm, sound_speed=state.sound_speed[i]
        ).values[0]
        g = state.load_gain[i] if gains is None else state.load_gain[i] * gains[i]
        out[i] = h * g[:, None]
    return out


def compare(problem: Problem, state: ModelState) -> Comparison:
    """Measured against model FRFs and the misfits of ``state`` (loads of
    unknown gain at the gains the CRE fits)."""
    ev = problem.evaluate(state)
    gains = np.array([r.gain for r in ev.results])
    h = model_frf(problem, state, gains)
    w = problem.functional.weights
    misfit = (np.abs(h - problem.measured) ** 2 * w).mean(axis=1)
    return Comparison(
        problem.freqs,
        problem.measured,
        h,
        misfit,
        ev.e2 / ev.floor,
        accumulated_error(problem.freqs, problem.measured, h),
    )
