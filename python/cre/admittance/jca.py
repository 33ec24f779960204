"""Johnson–Champoux–Allard equivalent fluid (rigid frame), for e^{+jωt}."""

from __future__ import annotations

import numpy as np

from cre.fem.fluid import Fluid

from ._checks import as_frequencies
from .equivalent_fluid import EquivalentFluid, impedance_and_wavenumber
from .parameters import FORMULA_FLOW_RESISTIVITY, FORMULA_LENGTH, FORMULA_TORTUOSITY, POROSITY

__all__ = ["jca", "jca_properties"]

_DEFAULT_FLUID = Fluid()


def jca_properties(
    freqs, porosity, tortuosity, flow_resistivity, viscous_length, thermal_length, fluid
):
    """Raw ``(Z_c, Γ)`` without checks; accepts :class:`~._dual.Dual` parameters."""
    omega = 2.0 * np.pi * freqs
    rho, eta, pr = fluid.density, fluid.viscosity, fluid.prandtl
    # Johnson et al.: dynamic tortuosity with the viscous length Λ.
    viscous = np.sqrt(
        1.0
        + 4j
        * tortuosity**2
        * eta
        * rho
        * omega
        / (flow_resistivity**2 * viscous_length**2 * porosity**2)
    )
    density = (tortuosity * rho / porosity) * (
        1.0 + flow_resistivity * porosity / (1j * omega * rho * tortuosity) * viscous
    )
    # Champoux–Allard: dynamic compressibility with the thermal length Λ'.
    thermal = np.sqrt(1.0 + 1j * rho * omega * pr * thermal_length**2 / (16.0 * eta))
    alpha_thermal = 1.0 + 8.0 * eta / (1j * thermal_length**2 * pr * omega * rho) * thermal
    gamma = fluid.gamma
    bulk_modulus = (gamma * fluid.pressure / porosity) / (gamma - (gamma - 1.0) / alpha_thermal)
    return impedance_and_wavenumber(omega, density, bulk_modulus)


def jca(
    freqs,
    porosity: float,
    tortuosity: float,
    flow_resistivity: float,
    viscous_length: float,
    thermal_length: float,
    fluid: Fluid = _DEFAULT_FLUID,
) -> EquivalentFluid:
    """Johnson–Champoux–Allard equivalent fluid.

    ``ρ̃ = (α∞ρ/φ) [1 + σφ/(jωρα∞) sqrt(1 + 4jα∞²ηρω/(σ²Λ²φ²))]`` and
    ``K̃ = (γP₀/φ) / [γ − (γ−1) / (1 + 8η/(jΛ'²N_Pr ωρ) sqrt(1 + jρωN_Pr Λ'²/(16η)))]``.

    Parameters
    ----------
    freqs : array_like
        Frequencies, Hz (> 0).
    porosity : float
        φ, in (0, 1].
    tortuosity : float
        α∞, ≥ 1.
    flow_resistivity : float
        σ, N·s/m⁴ (> 0).
    viscous_length : float
        Λ, m (> 0).
    thermal_length : float
        Λ', m (> 0); usually Λ' ≥ Λ (not enforced).
    fluid : Fluid
        Saturating fluid (ρ, η, γ, N_Pr, P₀).

    Returns
    -------
    EquivalentFluid
    """
    f = as_frequencies(freqs)
    phi = POROSITY.check(porosity)
    alpha = FORMULA_TORTUOSITY.check(tortuosity)
    sigma = FORMULA_FLOW_RESISTIVITY.check(flow_resistivity)
    lv = FORMULA_LENGTH[0].check(viscous_length)
    lt = FORMULA_LENGTH[1].check(thermal_length)
    zc, gamma = jca_properties(f, phi, alpha, sigma, lv, lt, fluid)
    return EquivalentFluid(f, zc, gamma)
