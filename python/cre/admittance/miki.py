"""Miki's modification of the Delany–Bazley model (1990)."""

from __future__ import annotations

import numpy as np

from cre.fem.fluid import Fluid

from ._checks import as_frequencies
from .equivalent_fluid import EquivalentFluid
from .parameters import FORMULA_FLOW_RESISTIVITY

__all__ = ["miki", "miki_properties"]

_DEFAULT_FLUID = Fluid()

# Miki's power laws in f/σ (σ in N·s/m⁴, no density), for e^{+jωt}. Using the
# same exponent for the real and imaginary parts is what Miki changed so that
# Z_c is a positive-real function of frequency.
_ZC = (0.0699, 0.107, -0.632)
_GAMMA = (0.109, 0.160, -0.618)


def miki_properties(freqs, flow_resistivity, fluid):
    """Raw ``(Z_c, Γ)`` without checks; accepts :class:`~._dual.Dual` parameters."""
    y = freqs / flow_resistivity
    a, b, pz = _ZC
    c, d, pg = _GAMMA
    zc = fluid.impedance * (1.0 + (a - 1j * b) * y**pz)
    gamma = (2.0 * np.pi * freqs / fluid.sound_speed) * (1.0 + (c - 1j * d) * y**pg)
    return zc, gamma


def miki(freqs, flow_resistivity: float, fluid: Fluid = _DEFAULT_FLUID) -> EquivalentFluid:
    """Delany–Bazley–Miki equivalent fluid.

    ``Z_c = ρc (1 + (0.0699 − j 0.107) (f/σ)^-0.632)`` and
    ``Γ = (ω/c)(1 + (0.109 − j 0.160) (f/σ)^-0.618)``.

    Parameters
    ----------
    freqs : array_like
        Frequencies, Hz (> 0).
    flow_resistivity : float
        Static airflow resistivity σ, N·s/m⁴ (> 0).
    fluid : Fluid
        Saturating fluid (ρ, c).

    Returns
    -------
    EquivalentFluid

    Notes
    -----
    With the published (rounded) coefficients the bulk modulus has
    ``Im K̃ < 0`` below ``f/σ ≈ 8.5e-4`` (e.g. under 85 Hz for σ = 1e5): thin
    layers are then slightly non-passive. No warning is raised.
    """
    f = as_frequencies(freqs)
    sigma = FORMULA_FLOW_RESISTIVITY.check(flow_resistivity)
    zc, gamma = miki_properties(f, sigma, fluid)
    return EquivalentFluid(f, zc, gamma)
