"""Passivity of the admittance models: where a model's material gives energy back.

A passive equivalent fluid has, for ``e^{+jωt}``, an effective density with
``Im ρ̃ ≤ 0`` and a bulk modulus with ``Im K̃ ≥ 0`` at every frequency; a
layered wall made of passive layers has ``Re A_n ≥ 0``. The physical models
(Wilson, JCA, Wilson's one-parameter form) are passive for every parameter
value; the empirical power laws are not: Delany–Bazley's ``K̃`` turns active
below ``ρf/σ ≈ 0.0141`` and Miki's below ``f/σ ≈ 8.47e-4`` Hz·m⁴/(N·s), that
is above a flow resistivity that grows with the lowest frequency of a band.

:func:`flow_resistivity_limit` finds that flow resistivity from the formulas
themselves (bisection on the sign of ``Im K̃`` and ``Im ρ̃``), and
:func:`passive_bounds` turns it into bounds on a model's parameters over a
band: what stage 2 fits within, so that a fitted model is physical there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from cre.fem.fluid import Fluid

from .media import FLUID_MODELS, FluidModel

__all__ = ["PassiveBound", "flow_resistivity_limit", "medium_is_passive", "passive_bounds"]

#: Equivalent-fluid models that are passive for every parameter value (physical models).
ALWAYS_PASSIVE = frozenset({"wilson", "wilson-1", "jca"})


@dataclass(frozen=True)
class PassiveBound:
    """An upper bound on a parameter beyond which a model is not passive in a band.

    Attributes
    ----------
    parameter : str
        The model's parameter (e.g. ``bottom_flow_resistivity``).
    upper : float
        Its largest passive value over the band, in its unit.
    medium : str
        The equivalent-fluid model that sets it (``delany-bazley``).
    frequency : float
        The band's lowest frequency, Hz, where the bound is tightest.
    """

    parameter: str
    upper: float
    medium: str
    frequency: float

    def describe(self) -> str:
        """The bound in words."""
        return (
            f"{self.medium} is passive only for {self.parameter} ≤ {self.upper:.4g} N·s/m⁴ "
            f"at {self.frequency:g} Hz"
        )


def medium_is_passive(medium: FluidModel, freqs, values, fluid: Fluid) -> np.ndarray:
    """Boolean per frequency: ``Im ρ̃ ≤ 0`` and ``Im K̃ ≥ 0`` for ``values`` (in the
    medium's parameter order)."""
    f = np.atleast_1d(np.asarray(freqs, dtype=float))
    zc, gamma = medium.properties(f, *values, fluid)
    omega = 2.0 * np.pi * f
    density = zc * gamma / omega
    bulk = zc * omega / gamma
    # A passive value sits at zero to rounding only at the limit itself.
    tol = 1e-12
    return (density.imag <= tol * np.abs(density)) & (bulk.imag >= -tol * np.abs(bulk))


def flow_resistivity_limit(medium: FluidModel | str, frequency: float, fluid: Fluid) -> float:
    """The largest flow resistivity (N·s/m⁴) at which a one-parameter empirical medium
    is passive at ``frequency`` (Hz); ``inf`` for a medium that always is.

    The empirical laws depend on ``f/σ`` alone and are active below one value
    of it, so the passive flow resistivities at ``frequency`` are ``(0, σ_max]``.
    """
    medium = FLUID_MODELS[medium] if isinstance(medium, str) else medium
    if medium.name in ALWAYS_PASSIVE or len(medium.parameters) != 1:
        return math.inf

    def passive(log_sigma: float) -> bool:
        return bool(medium_is_passive(medium, [frequency], [math.exp(log_sigma)], fluid)[0])

    lo, hi = math.log(1e-6 * frequency), math.log(1e9 * frequency)
    if passive(hi):
        return math.inf
    for _ in range(200):  # to the last bits of log σ
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (mid, hi) if passive(mid) else (lo, mid)
    return math.exp(lo)


def passive_bounds(model, freqs, fluid: Fluid) -> dict[str, PassiveBound]:
    """Upper bounds on a model's free parameters that keep every layer passive over
    ``freqs`` (Hz), by parameter; empty for a model that always is passive.

    ``model`` is an :class:`~cre.admittance.AdmittanceModel`; only models built from
    equivalent-fluid layers (:func:`~cre.admittance.layered_model`) have such bounds.
    """
    layers = getattr(model, "layers", ())
    f_min = float(np.min(freqs))
    out: dict[str, PassiveBound] = {}
    free = set(model.parameter_names)
    for name, intrinsic in layers:
        medium = FLUID_MODELS[name]
        if medium.name in ALWAYS_PASSIVE or len(intrinsic) != 1 or intrinsic[0] not in free:
            continue
        upper = flow_resistivity_limit(medium, f_min, fluid)
        if math.isfinite(upper) and (intrinsic[0] not in out or upper < out[intrinsic[0]].upper):
            out[intrinsic[0]] = PassiveBound(intrinsic[0], upper, medium.name, f_min)
    return out


def active_frequencies(model, freqs, fluid: Fluid, values: Mapping[str, float]) -> np.ndarray:
    """The frequencies of ``freqs`` (Hz) where the wall of ``model`` with ``values`` has
    ``Re A_n < 0``: it would give energy to the cavity."""
    f = np.asarray(freqs, dtype=float)
    a = model.admittance(f, fluid, **values)
    return f[a.real < 0]
