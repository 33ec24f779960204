"""Delany and Bazley's empirical model of fibrous absorbers (1970)."""

from __future__ import annotations

import warnings

import numpy as np

from cre.fem.fluid import Fluid

from ._checks import ValidityRangeWarning, as_frequencies
from .equivalent_fluid import EquivalentFluid
from .parameters import FORMULA_FLOW_RESISTIVITY

__all__ = ["delany_bazley", "delany_bazley_properties", "warn_outside_validity"]

_DEFAULT_FLUID = Fluid()

# Delany & Bazley's power laws in X = ρf/σ, written for e^{+jωt}
# (losses appear with a minus sign on the imaginary parts).
_ZC = (0.0571, -0.754, 0.087, -0.732)
_GAMMA = (0.0978, -0.700, 0.189, -0.595)


def warn_outside_validity(freqs: np.ndarray, flow_resistivity: float, fluid: Fluid) -> None:
    """Warn (:class:`ValidityRangeWarning`) if some ``X = ρf/σ`` lie outside (0.01, 1)."""
    x = fluid.density * np.asarray(freqs) / flow_resistivity
    if np.any(x <= 0.01) or np.any(x >= 1.0):
        warnings.warn(
            f"Delany-Bazley used outside its validity range 0.01 < ρf/σ < 1 "
            f"(ρf/σ from {x.min():.3g} to {x.max():.3g}, σ = {flow_resistivity:g} N·s/m⁴)",
            ValidityRangeWarning,
            stacklevel=3,
        )


def delany_bazley_properties(freqs, flow_resistivity, fluid):
    """Raw ``(Z_c, Γ)`` without checks; accepts :class:`~._dual.Dual` parameters."""
    x = fluid.density * freqs / flow_resistivity
    a, pa, b, pb = _ZC
    c, pc, d, pd = _GAMMA
    zc = fluid.impedance * (1.0 + a * x**pa - 1j * b * x**pb)
    gamma = (2.0 * np.pi * freqs / fluid.sound_speed) * (1.0 + c * x**pc - 1j * d * x**pd)
    return zc, gamma


def delany_bazley(freqs, flow_resistivity: float, fluid: Fluid = _DEFAULT_FLUID) -> EquivalentFluid:
    """Delany–Bazley equivalent fluid.

    ``Z_c = ρc (1 + 0.0571 X^-0.754 − j 0.087 X^-0.732)`` and
    ``Γ = (ω/c)(1 + 0.0978 X^-0.700 − j 0.189 X^-0.595)`` with ``X = ρf/σ``.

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

    Warns
    -----
    ValidityRangeWarning
        If some ``ρf/σ`` are outside (0.01, 1), the range of the original
        measurements. Note that below ``ρf/σ ≈ 0.014`` the model's bulk
        modulus has ``Im K̃ < 0`` (non-passive): thin layers then show
        ``Re Z_s < 0`` at low frequency.
    """
    f = as_frequencies(freqs)
    sigma = FORMULA_FLOW_RESISTIVITY.check(flow_resistivity)
    warn_outside_validity(f, sigma, fluid)
    zc, gamma = delany_bazley_properties(f, sigma, fluid)
    return EquivalentFluid(f, zc, gamma)
