"""Named physical parameters of the admittance models: units, bounds, defaults."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ._checks import check_range, interval

__all__ = [
    "Parameter",
    "POROSITY",
    "TORTUOSITY",
    "FLOW_RESISTIVITY",
    "SHAPE_FACTOR",
    "VISCOUS_LENGTH",
    "THERMAL_LENGTH",
    "THICKNESS",
    "MASS",
    "RESISTANCE",
    "STIFFNESS",
]


@dataclass(frozen=True)
class Parameter:
    """One physical parameter of a model.

    Parameters
    ----------
    name : str
        Keyword used in ``admittance(freqs, **params)``.
    unit : str
        SI unit ("" if dimensionless).
    default : float
        A typical value (open-cell foam, where it applies), inside the bounds.
    lower, upper : float
        Physical bounds; a fitter should stay inside them.
    lower_open, upper_open : bool
        Whether an end is excluded (porosity is in (0, 1]).
    log_scale : bool
        True when the parameter spans decades (flow resistivity, lengths) and a
        fitter should work with its logarithm.
    symbol : str
        Symbol used in the literature.
    description : str
        One line for tables and messages.
    """

    name: str
    unit: str
    default: float
    lower: float
    upper: float
    lower_open: bool = False
    upper_open: bool = False
    log_scale: bool = False
    symbol: str = ""
    description: str = ""

    def check(self, value: object) -> float:
        """Return ``value`` as float, or raise ValueError naming it, its value and range."""
        return check_range(
            self.name,
            value,
            self.lower,
            self.upper,
            lower_open=self.lower_open,
            upper_open=self.upper_open,
            unit=self.unit,
        )

    @property
    def range_text(self) -> str:
        """The allowed interval as text, e.g. ``(0, 1]``."""
        return interval(self.lower, self.upper, self.lower_open, self.upper_open)

    def renamed(self, name: str, description: str | None = None) -> Parameter:
        """The same parameter under another name (e.g. ``top_porosity``)."""
        return replace(self, name=name, description=description or self.description)


POROSITY = Parameter(
    "porosity", "", 0.95, 0.0, 1.0, lower_open=True, symbol="Ω", description="open porosity"
)
TORTUOSITY = Parameter("tortuosity", "", 1.2, 1.0, 10.0, symbol="q²", description="tortuosity (α∞)")
FLOW_RESISTIVITY = Parameter(
    "flow_resistivity",
    "N·s/m⁴",
    1.0e4,
    1.0e3,
    1.0e6,
    log_scale=True,
    symbol="σ",
    description="static airflow resistivity",
)
SHAPE_FACTOR = Parameter(
    "shape_factor", "", 1.0, 0.1, 10.0, symbol="s_B", description="pore shape factor"
)
VISCOUS_LENGTH = Parameter(
    "viscous_length",
    "m",
    1.0e-4,
    1.0e-6,
    1.0e-2,
    log_scale=True,
    symbol="Λ",
    description="viscous characteristic length",
)
THERMAL_LENGTH = Parameter(
    "thermal_length",
    "m",
    3.0e-4,
    1.0e-6,
    1.0e-2,
    log_scale=True,
    symbol="Λ'",
    description="thermal characteristic length",
)
THICKNESS = Parameter(
    "thickness", "m", 0.05, 0.0, 1.0, lower_open=True, symbol="d", description="layer thickness"
)
# m > 0 keeps Z = jωm + r + k/(jω) away from zero (a pressure-release wall).
MASS = Parameter(
    "mass",
    "kg/m²",
    1.0,
    0.0,
    100.0,
    lower_open=True,
    symbol="m",
    description="surface mass density",
)
RESISTANCE = Parameter(
    "resistance", "Pa·s/m", 400.0, 0.0, 1.0e5, symbol="r", description="surface resistance"
)
STIFFNESS = Parameter(
    "stiffness", "Pa/m", 1.0e5, 0.0, 1.0e10, symbol="k", description="surface stiffness"
)

# Bounds that the plain formula functions accept (wider than the model bounds
# that a fitter uses, but still physical): positive flow resistivity, etc.
FORMULA_FLOW_RESISTIVITY = replace(FLOW_RESISTIVITY, lower=0.0, upper=math.inf, lower_open=True)
FORMULA_TORTUOSITY = replace(TORTUOSITY, upper=math.inf)
FORMULA_LENGTH = (
    replace(VISCOUS_LENGTH, lower=0.0, upper=math.inf, lower_open=True),
    replace(THERMAL_LENGTH, lower=0.0, upper=math.inf, lower_open=True),
)
FORMULA_THICKNESS = replace(THICKNESS, upper=math.inf)
