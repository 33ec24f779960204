"""Wall admittance models: equivalent fluids, layered absorbers and panels.

Time dependence ``e^{+jωt}``; frequencies in Hz; SI units throughout. The
admittance ``A_n = 1/Z_s`` (m/(Pa·s)) is the ratio of the normal particle
velocity into the wall to the pressure, so a passive wall has ``Re A_n ≥ 0``.

Three levels:

- formulas: :func:`delany_bazley`, :func:`miki`, :func:`wilson`,
  :func:`wilson_one_parameter`, :func:`wilson_relaxation`, :func:`jca` return
  an :class:`EquivalentFluid` (``Z_c``, ``Γ``, ``ρ̃``, ``K̃``);
- build-ups: :func:`rigid_backed_impedance` (paper (7)), :func:`layer_impedance`
  (paper (6)), :func:`surface_impedance` / :func:`surface_admittance` for
  stacks of :class:`PorousLayer`, :class:`AirGap` and :class:`Panel`;
  :func:`absorption_coefficient`;
- model objects for fitting: :func:`get_model` / :func:`available_models`,
  :class:`AdmittanceModel` (named bounded parameters, ``admittance``,
  ``admittance_gradient``, ``fix``), :func:`layered_model`, :func:`seat_model`.
"""

from ._checks import ValidityRangeWarning
from .absorption import (
    absorption_coefficient,
    absorption_from_admittance,
    normalized_admittance,
    reflection_coefficient,
)
from .delany_bazley import delany_bazley
from .equivalent_fluid import EquivalentFluid
from .factories import (
    BACKREST_THICKNESS,
    CUSHION_THICKNESS,
    SEAT_TOP_THICKNESS,
    layered_model,
    panel_cavity_model,
    panel_model,
    seat_model,
)
from .hole import hole_admittance, hole_impedance
from .jca import jca
from .layers import (
    AirGap,
    Panel,
    PorousLayer,
    layer_admittance,
    layer_impedance,
    rigid_backed_impedance,
    surface_admittance,
    surface_impedance,
)
from .media import FLUID_MODELS, FluidModel, equivalent_fluid, get_fluid_model
from .miki import miki
from .model import AdmittanceModel
from .panel import panel_impedance
from .parameters import Parameter
from .registry import available_models, get_model, register_model
from .wilson import wilson, wilson_one_parameter, wilson_relaxation, wilson_relaxation_times

__all__ = [
    "AdmittanceModel",
    "AirGap",
    "BACKREST_THICKNESS",
    "CUSHION_THICKNESS",
    "EquivalentFluid",
    "FLUID_MODELS",
    "FluidModel",
    "Panel",
    "Parameter",
    "PorousLayer",
    "SEAT_TOP_THICKNESS",
    "ValidityRangeWarning",
    "absorption_coefficient",
    "absorption_from_admittance",
    "available_models",
    "delany_bazley",
    "equivalent_fluid",
    "get_fluid_model",
    "get_model",
    "hole_admittance",
    "hole_impedance",
    "jca",
    "layer_admittance",
    "layer_impedance",
    "layered_model",
    "miki",
    "normalized_admittance",
    "panel_cavity_model",
    "panel_impedance",
    "panel_model",
    "reflection_coefficient",
    "register_model",
    "rigid_backed_impedance",
    "seat_model",
    "surface_admittance",
    "surface_impedance",
    "wilson",
    "wilson_one_parameter",
    "wilson_relaxation",
    "wilson_relaxation_times",
]
