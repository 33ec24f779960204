"""Impedance of a hole: a circular opening through a thin wall.

Per unit area of the hole (Pa·s/m), with radius ``a``, wall thickness ``ℓ``,
``k = ω/c`` and the viscous term ``R_s = √(2ωρη)``::

    Z_h = R_s (1 + j) ℓ/a      wide-tube friction in the neck (Kirchhoff)
        + R_s                  friction at the two ends (Ingard: ½ R_s per face)
        + ρc (ka)²/2           radiation resistance of the outer end (flanged piston)
        + jωρ (ℓ + 2·8a/(3π))  mass of the neck plus the two flanged end corrections

A hole of area ``S_h = πa²`` passes the volume velocity ``Y p`` out of the
cavity under a pressure ``p``, with the volume-velocity admittance
``Y = S_h/Z_h`` (m³/(Pa·s)). The formula is valid for ``ka ≪ 1`` and ``a``
much larger than the viscous boundary layer ``√(2η/(ρω))``.
"""

from __future__ import annotations

import numpy as np

from cre.fem.fluid import Fluid

__all__ = ["END_CORRECTION", "hole_admittance", "hole_admittance_and_derivative", "hole_impedance"]

#: Flanged end correction per end, as a fraction of the radius: 8/(3π) ≈ 0.849.
END_CORRECTION = 8.0 / (3.0 * np.pi)


def hole_impedance(freqs, radius, length: float, fluid: Fluid) -> np.ndarray:
    """Impedance per unit area of a circular hole through a wall, Pa·s/m.

    Parameters
    ----------
    freqs : array_like
        Frequencies, Hz (> 0).
    radius : float or complex
        Hole radius ``a``, m (complex only for complex-step derivatives).
    length : float
        Wall thickness ``ℓ`` (neck length), m (≥ 0).
    fluid : Fluid
        Air (density, sound speed, viscosity).

    Returns
    -------
    numpy.ndarray
        Complex impedance ``Z_h``, Pa·s/m; ``Re Z_h > 0``.
    """
    omega = 2.0 * np.pi * np.asarray(freqs, dtype=float)
    rho, c = fluid.density, fluid.sound_speed
    rs = np.sqrt(2.0 * omega * rho * fluid.viscosity)
    ka = omega / c * radius
    return (
        rs * (1.0 + 1.0j) * length / radius
        + rs
        + rho * c * ka**2 / 2.0
        + 1j * omega * rho * (length + 2.0 * END_CORRECTION * radius)
    )


def hole_admittance(freqs, area, length: float, fluid: Fluid) -> np.ndarray:
    """Volume-velocity admittance ``Y = S_h/Z_h`` of a circular hole, m³/(Pa·s).

    Parameters
    ----------
    freqs : array_like
        Hz.
    area : float or complex
        Hole area ``S_h``, m² (complex only for complex-step derivatives).
    length : float
        Wall thickness, m.
    fluid : Fluid

    Returns
    -------
    numpy.ndarray
        ``Y``; ``Re Y ≥ 0`` (the hole takes energy out of the cavity).
    """
    radius = np.sqrt(area / np.pi)
    return area / hole_impedance(freqs, radius, length, fluid)


def hole_admittance_and_derivative(
    freqs, area: float, length: float, fluid: Fluid
) -> tuple[np.ndarray, np.ndarray]:
    """``Y`` (m³/(Pa·s)) and its derivative ``∂Y/∂S_h`` with respect to the hole area (m/(Pa·s)).

    ``Y = S_h/Z_h(a)`` with ``a = √(S_h/π)``, so
    ``∂Y/∂S_h = Y/S_h − Y (∂Z_h/∂a)(a/(2S_h))/Z_h``.
    """
    omega = 2.0 * np.pi * np.asarray(freqs, dtype=float)
    rho, c = fluid.density, fluid.sound_speed
    rs = np.sqrt(2.0 * omega * rho * fluid.viscosity)
    radius = np.sqrt(area / np.pi)
    z = hole_impedance(freqs, radius, length, fluid)
    dz_da = (
        -rs * (1.0 + 1.0j) * length / radius**2
        + rho * c * (omega / c) ** 2 * radius
        + 2j * omega * rho * END_CORRECTION
    )
    y = area / z
    return y, y / area - y * dz_da * (radius / (2.0 * area)) / z
