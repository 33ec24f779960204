"""The result of an equivalent-fluid model: characteristic impedance and wavenumber."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["EquivalentFluid", "impedance_and_wavenumber"]


def impedance_and_wavenumber(omega, density, bulk_modulus):
    """``Z_c = sqrt(ρ̃ K̃)`` and ``Γ = ω sqrt(ρ̃/K̃)`` from effective density and bulk modulus.

    With ``e^{+jωt}`` a passive medium has ``Im ρ̃ ≤ 0`` and ``Im K̃ ≥ 0``, so the
    principal square roots give ``Re Z_c > 0`` and ``Im Γ ≤ 0`` (a wave that
    decays as it travels). Works on arrays and on :class:`~._dual.Dual`.
    """
    return np.sqrt(density * bulk_modulus), omega * np.sqrt(density / bulk_modulus)


@dataclass(frozen=True, eq=False)
class EquivalentFluid:
    """A homogeneous fluid that stands for a porous material, per frequency.

    Attributes
    ----------
    freqs : numpy.ndarray
        Frequencies, Hz.
    characteristic_impedance : numpy.ndarray
        Complex characteristic impedance ``Z_c``, Pa·s/m.
    propagation_constant : numpy.ndarray
        Complex wavenumber ``Γ``, rad/m, with ``Im Γ ≤ 0`` for a lossy
        medium in the ``e^{+jωt}`` convention (a wave ``e^{j(ωt − Γx)}``).
    """

    freqs: np.ndarray
    characteristic_impedance: np.ndarray
    propagation_constant: np.ndarray

    @property
    def omega(self) -> np.ndarray:
        """Angular frequency, rad/s."""
        return 2.0 * np.pi * self.freqs

    @property
    def density(self) -> np.ndarray:
        """Effective (dynamic) density ``ρ̃ = Z_c Γ/ω`` of the equivalent fluid, kg/m³."""
        return self.characteristic_impedance * self.propagation_constant / self.omega

    @property
    def bulk_modulus(self) -> np.ndarray:
        """Effective bulk modulus ``K̃ = Z_c ω/Γ``, Pa."""
        return self.characteristic_impedance * self.omega / self.propagation_constant

    @classmethod
    def from_density_and_bulk_modulus(cls, freqs, density, bulk_modulus) -> EquivalentFluid:
        """Build from effective density (kg/m³) and bulk modulus (Pa) arrays."""
        freqs = np.asarray(freqs, dtype=float)
        zc, gamma = impedance_and_wavenumber(2.0 * np.pi * freqs, density, bulk_modulus)
        return cls(freqs, np.asarray(zc, dtype=complex), np.asarray(gamma, dtype=complex))
