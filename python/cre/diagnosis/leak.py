"""Admittance of a leak: a circular hole through a thin wall (see
:mod:`cre.admittance.hole` for its impedance ``Z_h``), spread over its patch.

A patch of area ``S`` with one hole of area ``S_h`` has the mean admittance
``A = (S_h/S)/Z_h``: the volume velocity through the hole, shared out over
the patch as a locally reacting wall would carry it. That is the form of a
leak along seams; a hole at a place is a point admittance ``Y = S_h/Z_h``
(:func:`cre.admittance.hole.hole_admittance`, :class:`cre.diagnosis.Leak`
with a position).
"""

from __future__ import annotations

import numpy as np

from cre.admittance.hole import (
    END_CORRECTION,
    hole_admittance,
    hole_admittance_and_derivative,
    hole_impedance,
)
from cre.fem.fluid import Fluid

__all__ = ["END_CORRECTION", "hole_impedance", "leak_admittance", "leak_admittance_and_derivative"]


def leak_admittance(freqs, area, length: float, patch_area: float, fluid: Fluid) -> np.ndarray:
    """Mean admittance of a patch with one circular hole of area ``area``, m/(Pa·s).

    Parameters
    ----------
    freqs : array_like
        Hz.
    area : float or complex
        Hole area ``S_h``, m² (complex only for complex-step derivatives).
    length : float
        Wall thickness, m.
    patch_area : float
        Area of the patch, m².
    fluid : Fluid

    Returns
    -------
    numpy.ndarray
        ``(S_h/S)/Z_h``; ``Re A ≥ 0``.
    """
    return hole_admittance(freqs, area, length, fluid) / patch_area


def leak_admittance_and_derivative(
    freqs, area: float, length: float, patch_area: float, fluid: Fluid
) -> tuple[np.ndarray, np.ndarray]:
    """Admittance and its derivative ``∂A/∂S_h`` with respect to the hole area, m/(Pa·s) per m²."""
    y, dy = hole_admittance_and_derivative(freqs, area, length, fluid)
    return y / patch_area, dy / patch_area
