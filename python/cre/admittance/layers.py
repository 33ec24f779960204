"""Surface impedance of wall build-ups: porous layers, air gaps and panels on a backing.

Layers are listed from the exposed face (the cavity side) to the backing.
Internally the recursion carries the admittance behind each layer as a ratio
``A = N/D`` and propagates it with ``E = exp(−2jΓd)`` (``|E| ≤ 1`` for a
passive layer) instead of ``tan(Γd)``: a rigid wall is ``(N, D) = (0, 1)``,
nothing overflows in thick lossy layers, and nothing blows up at the
quarter-wave resonances of air gaps, so that the exact derivatives stay
accurate there too.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from cre.fem.fluid import Fluid

from ._checks import as_frequencies
from .equivalent_fluid import EquivalentFluid
from .media import equivalent_fluid
from .panel import panel_impedance
from .parameters import FORMULA_THICKNESS

__all__ = [
    "PorousLayer",
    "AirGap",
    "propagate",
    "Panel",
    "in_series",
    "layer_admittance",
    "layer_impedance",
    "rigid_backed_impedance",
    "surface_admittance",
    "surface_impedance",
]

_DEFAULT_FLUID = Fluid()


def propagate(characteristic_impedance, propagation_constant, thickness, num, den):
    """Carry ``A = num/den`` at the back of a layer to its front face.

    With ``E = exp(−2jΓd)``, ``j tan(Γd) = (1 − E)/(1 + E)``, so paper (6)
    becomes ``A' = (A (1 + E) + (1 − E)/Z_c) / ((1 + E) + Z_c A (1 − E))``;
    the numerator and denominator are returned separately. No checks;
    accepts :class:`~._dual.Dual` values.
    """
    # expm1 keeps 1 − E accurate for thin layers (|Γd| ≪ 1), where 1 − exp(·) would cancel.
    e_minus_one = np.expm1(-2j * propagation_constant * thickness)
    plus, minus = 2.0 + e_minus_one, -e_minus_one
    zc = characteristic_impedance
    return num * plus + den * minus / zc, den * plus + zc * num * minus


def in_series(impedance, num, den):
    """``A' = A/(1 + Z A)`` (an impervious panel in front of ``A = num/den``), as a ratio."""
    return num, den + impedance * num


def layer_admittance(characteristic_impedance, propagation_constant, thickness, backing_admittance):
    """Admittance at the face of a layer on a backing of admittance ``A_b`` (m/(Pa·s)).

    Paper (6) for admittances: ``A = (A_b + j t/Z_c) / (1 + j Z_c t A_b)``,
    ``t = tan(Γd)``; ``A_b = 0`` (rigid) gives paper (7). No checks; accepts
    :class:`~._dual.Dual` values (used for gradients).
    """
    num, den = propagate(
        characteristic_impedance, propagation_constant, thickness, backing_admittance, 1.0
    )
    return num / den


def _backing(backing, freqs: np.ndarray):
    """``(num, den)`` of the backing admittance: rigid is (0, 1), an impedance Z is (1, Z)."""
    if isinstance(backing, str):
        if backing != "rigid":
            raise ValueError(f"backing = {backing!r}: use 'rigid' or a complex impedance in Pa·s/m")
        return np.zeros(freqs.shape, dtype=complex), np.ones(freqs.shape, dtype=complex)
    z = np.broadcast_to(np.asarray(backing, dtype=complex), freqs.shape)
    bad = np.isnan(z) | (z.real < 0.0) | (z == 0)
    if np.any(bad):
        raise ValueError(
            f"backing impedance = {complex(z[bad].flat[0])!r} is not allowed: it must be non-zero, "
            "not NaN, with Re Z ≥ 0 (passive), in Pa·s/m"
        )
    rigid = np.isinf(z)  # an infinite impedance is a rigid wall
    return np.where(rigid, 0.0, 1.0).astype(complex), np.where(rigid, 1.0, z)


def layer_impedance(medium: EquivalentFluid, thickness: float, backing_impedance) -> np.ndarray:
    """Paper (6): surface impedance of a layer on a backing of impedance ``Z_n0``.

    ``Z_n = Z_c (Z_c − j Z_n0 cot(Γd)) / (Z_n0 − j Z_c cot(Γd))``.

    Parameters
    ----------
    medium : EquivalentFluid
        The layer's material.
    thickness : float
        Layer thickness d, m (> 0).
    backing_impedance : complex or array_like
        ``Z_n0``, Pa·s/m; ``numpy.inf`` is a rigid wall.

    Returns
    -------
    numpy.ndarray
        Complex ``Z_n``, Pa·s/m.
    """
    d = FORMULA_THICKNESS.check(thickness)
    num, den = _backing(backing_impedance, medium.freqs)
    num, den = propagate(medium.characteristic_impedance, medium.propagation_constant, d, num, den)
    with np.errstate(divide="ignore", invalid="ignore"):
        return den / num


def rigid_backed_impedance(medium: EquivalentFluid, thickness: float) -> np.ndarray:
    """Paper (7): ``Z_s = −j Z_c cot(Γ d)`` for a layer on a rigid wall.

    Parameters
    ----------
    medium : EquivalentFluid
        The layer's material.
    thickness : float
        Layer thickness d, m (> 0).

    Returns
    -------
    numpy.ndarray
        Complex ``Z_s``, Pa·s/m.
    """
    d = FORMULA_THICKNESS.check(thickness)
    return -1j * medium.characteristic_impedance / np.tan(medium.propagation_constant * d)


@dataclass(frozen=True)
class PorousLayer:
    """A layer of an equivalent-fluid material.

    Parameters
    ----------
    thickness : float
        m (> 0).
    model : str
        Equivalent-fluid model name (see ``FLUID_MODELS``).
    params : mapping
        Its intrinsic parameters, e.g. ``{"flow_resistivity": 2e4}``.
    """

    thickness: float
    model: str
    params: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class AirGap:
    """A layer of the surrounding fluid (lossless), thickness in m (> 0)."""

    thickness: float


@dataclass(frozen=True)
class Panel:
    """An impervious panel in series: ``Z = jωm + r + k/(jω)`` (kg/m², Pa·s/m, Pa/m)."""

    mass: float
    resistance: float = 0.0
    stiffness: float = 0.0


Layer = PorousLayer | AirGap | Panel


def surface_admittance(
    freqs, layers: Sequence[Layer], backing="rigid", fluid: Fluid = _DEFAULT_FLUID
) -> np.ndarray:
    """Admittance ``A_n = 1/Z_s`` of a build-up, in m/(Pa·s).

    Parameters
    ----------
    freqs : array_like
        Frequencies, Hz (> 0).
    layers : sequence of PorousLayer, AirGap, Panel
        From the exposed face to the backing (at least one).
    backing : "rigid" or complex array_like
        The wall behind the last layer: rigid, or its impedance in Pa·s/m
        (``numpy.inf`` is rigid).
    fluid : Fluid
        The fluid in the cavity, the air gaps and the pores.

    Returns
    -------
    numpy.ndarray
        Complex admittance, shape of ``freqs``.

    Examples
    --------
    A car seat: 8.25 mm of foam and fabric over a thick foam, 60 mm in total.

    >>> top = PorousLayer(0.00825, "wilson", dict(porosity=0.95, tortuosity=1.5,
    ...                   flow_resistivity=6e4, shape_factor=1.0))
    >>> foam = PorousLayer(0.05175, "wilson", dict(porosity=0.98, tortuosity=1.1,
    ...                    flow_resistivity=1.5e4, shape_factor=1.0))
    >>> a = surface_admittance([100.0, 200.0], [top, foam])
    """
    f = as_frequencies(freqs)
    if not layers:
        raise ValueError("layers is empty; give at least one layer")
    num, den = _backing(backing, f)
    for layer in reversed(list(layers)):
        if isinstance(layer, PorousLayer):
            d = FORMULA_THICKNESS.check(layer.thickness)
            medium = equivalent_fluid(layer.model, f, fluid=fluid, **dict(layer.params))
            zc, gamma = medium.characteristic_impedance, medium.propagation_constant
            num, den = propagate(zc, gamma, d, num, den)
        elif isinstance(layer, AirGap):
            d = FORMULA_THICKNESS.check(layer.thickness)
            k = 2.0 * np.pi * f / fluid.sound_speed
            num, den = propagate(fluid.impedance, k, d, num, den)
        elif isinstance(layer, Panel):
            z = panel_impedance(f, layer.mass, layer.resistance, layer.stiffness)
            num, den = in_series(z, num, den)
        else:
            raise ValueError(f"unknown layer {layer!r}: use PorousLayer, AirGap or Panel")
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(num / den, dtype=complex)


def surface_impedance(
    freqs, layers: Sequence[Layer], backing="rigid", fluid: Fluid = _DEFAULT_FLUID
) -> np.ndarray:
    """Surface impedance ``Z_s`` of a build-up, Pa·s/m (see :func:`surface_admittance`)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return 1.0 / surface_admittance(freqs, layers, backing, fluid)
