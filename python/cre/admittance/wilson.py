"""Wilson's relaxational model of porous media (1993, 1997), for e^{+jωt}.

Wilson writes his model for ``e^{-iωt}``; in this package's ``e^{+jωt}``
convention every ``sqrt(1 − iωτ)`` becomes ``sqrt(1 + jωτ)``. Used as printed
in the seed paper (its (8)–(11)) together with the layer formula (7), the
absorption would come out negative.
"""

from __future__ import annotations

import numpy as np

from cre.fem.fluid import Fluid

from ._checks import as_frequencies, check_range
from .equivalent_fluid import EquivalentFluid, impedance_and_wavenumber
from .parameters import FORMULA_FLOW_RESISTIVITY, FORMULA_TORTUOSITY, POROSITY, SHAPE_FACTOR

__all__ = [
    "wilson",
    "wilson_one_parameter",
    "wilson_relaxation",
    "wilson_relaxation_times",
    "wilson_properties",
    "wilson_one_parameter_properties",
]

_DEFAULT_FLUID = Fluid()

# Products ωτ_vor = 13 X and ωτ_ent = 19 X (X = ρf/σ) of the one-parameter
# form: Wilson's times matched to Delany–Bazley at X = 0.1 (paper (10)–(11)).
_DB_VORTICITY = 13.0
_DB_ENTROPY = 19.0


def _relaxation_properties(omega, porosity, tortuosity, tau_vor, tau_ent, fluid):
    # Dynamic density: the viscous (vorticity) relaxation; tends to σ/(jω)
    # at low frequency and to ρ q²/Ω at high frequency.
    density = (fluid.density * tortuosity / porosity) / (
        1.0 - 1.0 / np.sqrt(1.0 + 1j * omega * tau_vor)
    )
    # Dynamic compressibility: thermal (entropy) relaxation from isothermal
    # (γ Ω/ρc²) at low frequency to adiabatic (Ω/ρc²) at high frequency.
    compressibility = (porosity / fluid.bulk_modulus) * (
        1.0 + (fluid.gamma - 1.0) / np.sqrt(1.0 + 1j * omega * tau_ent)
    )
    return impedance_and_wavenumber(omega, density, 1.0 / compressibility)


def wilson_relaxation_times(porosity, tortuosity, flow_resistivity, shape_factor, fluid):
    """Relaxation times (τ_vor, τ_ent), s, matched to Biot–Allard (paper (12)–(13)).

    ``τ_vor = 2ρq²/(Ωσ)`` and ``τ_ent = N_Pr s_B² τ_vor``.
    """
    tau_vor = 2.0 * fluid.density * tortuosity / (porosity * flow_resistivity)
    return tau_vor, fluid.prandtl * shape_factor**2 * tau_vor


def wilson_properties(freqs, porosity, tortuosity, flow_resistivity, shape_factor, fluid):
    """Raw ``(Z_c, Γ)`` of the 4-parameter form; accepts :class:`~._dual.Dual` parameters."""
    tau_vor, tau_ent = wilson_relaxation_times(
        porosity, tortuosity, flow_resistivity, shape_factor, fluid
    )
    return _relaxation_properties(
        2.0 * np.pi * freqs, porosity, tortuosity, tau_vor, tau_ent, fluid
    )


def wilson_one_parameter_properties(freqs, flow_resistivity, fluid):
    """Raw ``(Z_c, Γ)`` of the Delany–Bazley-equivalent form (Ω = q² = 1)."""
    # ωτ = n X with X = ρf/σ  ⇒  τ = n ρ / (2π σ).
    scale = fluid.density / (2.0 * np.pi * flow_resistivity)
    return _relaxation_properties(
        2.0 * np.pi * freqs, 1.0, 1.0, _DB_VORTICITY * scale, _DB_ENTROPY * scale, fluid
    )


def wilson_relaxation(
    freqs,
    porosity: float,
    tortuosity: float,
    tau_vor: float,
    tau_ent: float,
    fluid: Fluid = _DEFAULT_FLUID,
) -> EquivalentFluid:
    """Wilson's model with the relaxation times given directly.

    ``ρ̃ = (ρ q²/Ω) / (1 − 1/sqrt(1 + jωτ_vor))`` and
    ``1/K̃ = (Ω/ρc²) (1 + (γ − 1)/sqrt(1 + jωτ_ent))``, so that
    ``Z_c/ρc = (q/Ω) [(1 + (γ−1)/sqrt(1 + jωτ_ent)) (1 − 1/sqrt(1 + jωτ_vor))]^(-1/2)``
    and ``Γ/(ω/c) = q [(1 + (γ−1)/sqrt(1 + jωτ_ent)) / (1 − 1/sqrt(1 + jωτ_vor))]^(1/2)``.

    Parameters
    ----------
    freqs : array_like
        Frequencies, Hz (> 0).
    porosity : float
        Ω, in (0, 1].
    tortuosity : float
        q², ≥ 1.
    tau_vor, tau_ent : float
        Vorticity-mode and entropy-mode relaxation times, s (> 0).
    fluid : Fluid
        Saturating fluid (ρ, c, γ).

    Returns
    -------
    EquivalentFluid
    """
    f = as_frequencies(freqs)
    phi = POROSITY.check(porosity)
    q2 = FORMULA_TORTUOSITY.check(tortuosity)
    tv = check_range("tau_vor", tau_vor, 0.0, lower_open=True, unit="s")
    te = check_range("tau_ent", tau_ent, 0.0, lower_open=True, unit="s")
    zc, gamma = _relaxation_properties(2.0 * np.pi * f, phi, q2, tv, te, fluid)
    return EquivalentFluid(f, zc, gamma)


def wilson(
    freqs,
    porosity: float,
    tortuosity: float,
    flow_resistivity: float,
    shape_factor: float,
    fluid: Fluid = _DEFAULT_FLUID,
) -> EquivalentFluid:
    """Wilson's 4-parameter model with relaxation times from Biot–Allard.

    Parameters
    ----------
    freqs : array_like
        Frequencies, Hz (> 0).
    porosity : float
        Ω, in (0, 1].
    tortuosity : float
        q², ≥ 1.
    flow_resistivity : float
        σ, N·s/m⁴ (> 0).
    shape_factor : float
        s_B, in [0.1, 10].
    fluid : Fluid
        Saturating fluid (ρ, c, γ, N_Pr).

    Returns
    -------
    EquivalentFluid
        With ``τ_vor = 2ρq²/(Ωσ)`` and ``τ_ent = N_Pr s_B² τ_vor``. At low
        frequency ``ρ̃ → σ/(jω)``.
    """
    f = as_frequencies(freqs)
    phi = POROSITY.check(porosity)
    q2 = FORMULA_TORTUOSITY.check(tortuosity)
    sigma = FORMULA_FLOW_RESISTIVITY.check(flow_resistivity)
    sb = SHAPE_FACTOR.check(shape_factor)
    zc, gamma = wilson_properties(f, phi, q2, sigma, sb, fluid)
    return EquivalentFluid(f, zc, gamma)


def wilson_one_parameter(
    freqs, flow_resistivity: float, fluid: Fluid = _DEFAULT_FLUID
) -> EquivalentFluid:
    """Wilson's one-parameter form, equivalent to Delany–Bazley (paper (10)–(11)).

    ``Ω = q² = 1``, ``ωτ_vor = 13 X`` and ``ωτ_ent = 19 X`` with ``X = ρf/σ``.

    Parameters
    ----------
    freqs : array_like
        Frequencies, Hz (> 0).
    flow_resistivity : float
        σ, N·s/m⁴ (> 0).
    fluid : Fluid
        Saturating fluid.

    Returns
    -------
    EquivalentFluid
    """
    f = as_frequencies(freqs)
    sigma = FORMULA_FLOW_RESISTIVITY.check(flow_resistivity)
    zc, gamma = wilson_one_parameter_properties(f, sigma, fluid)
    return EquivalentFluid(f, zc, gamma)
