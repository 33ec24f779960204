"""Normal-incidence reflection and absorption of a locally reacting wall."""

from __future__ import annotations

import numpy as np

from cre.fem.fluid import Fluid

__all__ = [
    "reflection_coefficient",
    "absorption_coefficient",
    "absorption_from_admittance",
    "normalized_admittance",
]

_DEFAULT_FLUID = Fluid()


def normalized_admittance(admittance, fluid: Fluid = _DEFAULT_FLUID) -> np.ndarray:
    """``ρc A_n`` (dimensionless) from the admittance ``A_n`` in m/(Pa·s)."""
    return fluid.impedance * np.asarray(admittance)


def reflection_coefficient(surface_impedance, fluid: Fluid = _DEFAULT_FLUID) -> np.ndarray:
    """Pressure reflection coefficient ``R = (Z_s − ρc)/(Z_s + ρc)`` at normal incidence.

    Parameters
    ----------
    surface_impedance : array_like
        Complex ``Z_s``, Pa·s/m.
    fluid : Fluid
        Fluid in front of the wall.

    Returns
    -------
    numpy.ndarray
    """
    zeta = np.asarray(surface_impedance, dtype=complex) / fluid.impedance
    return (zeta - 1.0) / (zeta + 1.0)


def _alpha(zeta: np.ndarray) -> np.ndarray:
    # 1 − |R|² = 4 Re ζ / |1 + ζ|²: no cancellation, so α ≥ 0 exactly when Re ζ ≥ 0.
    return 4.0 * zeta.real / np.abs(1.0 + zeta) ** 2


def absorption_coefficient(surface_impedance, fluid: Fluid = _DEFAULT_FLUID) -> np.ndarray:
    """Normal-incidence absorption coefficient ``α = 1 − |R|²``.

    Parameters
    ----------
    surface_impedance : array_like
        Complex ``Z_s``, Pa·s/m.
    fluid : Fluid
        Fluid in front of the wall.

    Returns
    -------
    numpy.ndarray
        Real; in [0, 1] for a passive wall (``Re Z_s ≥ 0``).
    """
    return _alpha(np.asarray(surface_impedance, dtype=complex) / fluid.impedance)


def absorption_from_admittance(admittance, fluid: Fluid = _DEFAULT_FLUID) -> np.ndarray:
    """Normal-incidence ``α`` from the admittance ``A_n = 1/Z_s`` (m/(Pa·s)).

    Uses ``α = 4 Re β / |1 + β|²`` with ``β = ρc A_n``, which also covers a
    rigid wall (``A_n = 0``).
    """
    return _alpha(fluid.impedance * np.asarray(admittance, dtype=complex))
