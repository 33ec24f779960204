"""Forward check of an update: FRFs of the model before and after, beside the
measurements, and the frequency-accumulated L² error (the paper's Fig. 9)."""

from __future__ import annotations

import numpy as np


def accumulated_error(freqs: np.ndarray, measured: np.ndarray, computed: np.ndarray) -> np.ndarray:
    """``E(f) = sqrt(∫_{f₀}^{f} |H_meas − H|² df)``, trapezoidal, per sensor.

    Parameters
    ----------
    freqs : ndarray, shape (n_freqs,)
        Hz, increasing.
    measured, computed : ndarray, shape (n_freqs, ...)
        FRFs (Pa·s/m).

    Returns
    -------
    ndarray, shape like ``measured``
        Accumulated error, Pa·s/m·Hz^½; 0 at the first frequency.
    """
    d2 = np.abs(np.asarray(measured) - np.asarray(computed)) ** 2
    f = np.asarray(freqs, dtype=float)
    steps = 0.5 * (d2[1:] + d2[:-1]) * np.diff(f).reshape((-1,) + (1,) * (d2.ndim - 1))
    out = np.concatenate([np.zeros_like(d2[:1]), np.cumsum(steps, axis=0)])
    return np.sqrt(out)
