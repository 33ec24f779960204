"""Equivalent-fluid models by name, with their intrinsic parameters.

This table is what the layer stacks and the model objects use to turn a name
such as ``"wilson"`` into formulas and parameters.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from cre.fem.fluid import Fluid

from .delany_bazley import delany_bazley, delany_bazley_properties, warn_outside_validity
from .equivalent_fluid import EquivalentFluid
from .jca import jca, jca_properties
from .miki import miki, miki_properties
from .parameters import (
    FLOW_RESISTIVITY,
    POROSITY,
    SHAPE_FACTOR,
    THERMAL_LENGTH,
    TORTUOSITY,
    VISCOUS_LENGTH,
    Parameter,
)
from .wilson import (
    wilson,
    wilson_one_parameter,
    wilson_one_parameter_properties,
    wilson_properties,
)

__all__ = ["FluidModel", "FLUID_MODELS", "equivalent_fluid", "get_fluid_model"]

_DEFAULT_FLUID = Fluid()


@dataclass(frozen=True)
class FluidModel:
    """An equivalent-fluid model: its parameters, raw formulas and checked function.

    Attributes
    ----------
    name : str
        Registry name.
    parameters : tuple of Parameter
        Intrinsic parameters, in the order the formulas take them.
    properties : callable
        ``properties(freqs, *values, fluid) -> (Z_c, Γ)`` without checks
        (accepts dual numbers, used for gradients).
    function : callable
        The public, checked function returning an :class:`EquivalentFluid`.
    reference : str
        Original publication.
    check : callable or None
        ``check(freqs, values, fluid)`` run on real values before evaluating
        (e.g. a validity-range warning).
    """

    name: str
    parameters: tuple[Parameter, ...]
    properties: Callable
    function: Callable
    reference: str
    check: Callable | None = None


def _db_check(freqs, values, fluid):
    warn_outside_validity(freqs, values[0], fluid)


FLUID_MODELS: dict[str, FluidModel] = {
    m.name: m
    for m in (
        FluidModel(
            "delany-bazley",
            (FLOW_RESISTIVITY,),
            delany_bazley_properties,
            delany_bazley,
            "M. E. Delany, E. N. Bazley, Applied Acoustics 3 (1970) 105-116",
            _db_check,
        ),
        FluidModel(
            "miki",
            (FLOW_RESISTIVITY,),
            miki_properties,
            miki,
            "Y. Miki, J. Acoust. Soc. Jpn. (E) 11(1) (1990) 19-24",
        ),
        FluidModel(
            "wilson",
            (POROSITY, TORTUOSITY, FLOW_RESISTIVITY, SHAPE_FACTOR),
            wilson_properties,
            wilson,
            "D. K. Wilson, J. Acoust. Soc. Am. 94(2) (1993) 1136-1145; "
            "Applied Acoustics 50(3) (1997) 171-188",
        ),
        FluidModel(
            "wilson-1",
            (FLOW_RESISTIVITY,),
            wilson_one_parameter_properties,
            wilson_one_parameter,
            "D. K. Wilson, Applied Acoustics 50(3) (1997) 171-188 (Delany-Bazley-equivalent form)",
        ),
        FluidModel(
            "jca",
            (POROSITY, TORTUOSITY, FLOW_RESISTIVITY, VISCOUS_LENGTH, THERMAL_LENGTH),
            jca_properties,
            jca,
            "D. L. Johnson, J. Koplik, R. Dashen, J. Fluid Mech. 176 (1987) 379-402; "
            "Y. Champoux, J.-F. Allard, J. Appl. Phys. 70(4) (1991) 1975-1979",
        ),
    )
}


def get_fluid_model(name: str) -> FluidModel:
    """The equivalent-fluid model called ``name``.

    Raises
    ------
    ValueError
        For an unknown name, listing the known ones.
    """
    try:
        return FLUID_MODELS[name]
    except (KeyError, TypeError):
        known = ", ".join(sorted(FLUID_MODELS))
        raise ValueError(f"unknown equivalent-fluid model {name!r}; known: {known}") from None


def equivalent_fluid(name: str, freqs, fluid: Fluid = _DEFAULT_FLUID, **params) -> EquivalentFluid:
    """Evaluate the equivalent-fluid model ``name`` with keyword parameters.

    Parameters
    ----------
    name : str
        One of ``FLUID_MODELS``.
    freqs : array_like
        Frequencies, Hz.
    fluid : Fluid
        Saturating fluid.
    **params : float
        The model's intrinsic parameters by name (all required).

    Returns
    -------
    EquivalentFluid
    """
    model = get_fluid_model(name)
    expected = [p.name for p in model.parameters]
    unknown = sorted(set(params) - set(expected))
    missing = [n for n in expected if n not in params]
    if unknown or missing:
        raise ValueError(
            f"{name} takes parameters {', '.join(expected)}; "
            f"unknown: {unknown or 'none'}, missing: {missing or 'none'}"
        )
    return model.function(freqs, **params, fluid=fluid)
