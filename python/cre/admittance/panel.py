"""Impervious panels: limp mass or mass–spring–damper, as a wall or in a stack."""

from __future__ import annotations

import numpy as np

from ._checks import as_frequencies, check_range

__all__ = ["panel_impedance", "panel_impedance_raw"]


def panel_impedance_raw(freqs, mass, resistance, stiffness):
    """``jωm + r + k/(jω)`` without checks; accepts :class:`~._dual.Dual` parameters."""
    omega = 2.0 * np.pi * freqs
    return 1j * omega * mass + resistance + stiffness / (1j * omega)


def panel_impedance(freqs, mass: float, resistance: float = 0.0, stiffness: float = 0.0):
    """Impedance of a locally reacting panel, ``Z = jωm + r + k/(jω)``.

    A limp panel is ``stiffness = 0`` (and ``resistance = 0`` if lossless).
    In a layer stack the panel is in series with what lies behind it: the
    same normal velocity on both faces, the pressure jump ``Z v``.

    Parameters
    ----------
    freqs : array_like
        Frequencies, Hz (> 0).
    mass : float
        Surface mass density m, kg/m² (≥ 0).
    resistance : float
        Surface resistance r, Pa·s/m (≥ 0).
    stiffness : float
        Surface stiffness k, Pa/m (≥ 0).

    Returns
    -------
    numpy.ndarray
        Complex impedance, Pa·s/m; ``Re Z = r ≥ 0``.
    """
    f = as_frequencies(freqs)
    m = check_range("mass", mass, 0.0, unit="kg/m²")
    r = check_range("resistance", resistance, 0.0, unit="Pa·s/m")
    k = check_range("stiffness", stiffness, 0.0, unit="Pa/m")
    return np.asarray(panel_impedance_raw(f, m, r, k), dtype=complex)
