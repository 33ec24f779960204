"""Fitted parameters that end on a bound, and what that says.

A least-squares fit that stops on a parameter's bound has not found a minimum
in that parameter: either the data do not identify it (the misfit hardly
changes along it, and the optimizer drifts to the edge), or the data want a
value beyond the bound (the bound is too tight for this material, or, for a
bound set by passivity, the model would have to stop being physical to follow
them). The fit's ``converged`` flag says nothing of this; :func:`bounds_hit`
does, and its notes go to ``update.json``, the console and the report.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from cre.update.layout import ParameterLayout

#: How close to a bound (relative to the span of the internal variable, at least 1)
#: a fitted value counts as on it: the optimizer's step tolerance is 1e-14 and
#: bounded variables land within a few ulps of their bound.
ON_BOUND = 1e-8

#: Which end of its range a parameter is on.
BoundSide = Literal["lower", "upper"]


@dataclass(frozen=True)
class BoundHit:
    """A fitted parameter on one of its bounds.

    Attributes
    ----------
    parameter : str
        Key ``material.parameter``.
    value : float
        The fitted value, in its unit.
    side : {"lower", "upper"}
    limit : float
        The bound.
    unit : str
    passive : str
        Empty for a physical bound; for a passivity bound, the model and band
        it comes from (:meth:`cre.admittance.passivity.PassiveBound.describe`).
    """

    parameter: str
    value: float
    side: BoundSide
    limit: float
    unit: str = ""
    passive: str = ""

    def describe(self) -> str:
        """One sentence for a user: where the parameter ended and what it means."""
        unit = f" {self.unit}" if self.unit else ""
        where = f"{self.parameter} = {self.value:.6g}{unit} is on its {self.side} bound"
        if self.passive:
            return (
                f"{where}, where the model stops being passive ({self.passive}): the data "
                "ask for values where the model is not physical; prefer a model that is "
                "passive over the band (miki, jca, wilson)"
            )
        return (
            f"{where} ({self.limit:g}{unit}): the data do not identify it, or the bound is "
            "too tight for this material; its value and interval are not an estimate"
        )

    def to_dict(self) -> dict:
        return {
            "parameter": self.parameter,
            "value": self.value,
            "side": self.side,
            "limit": self.limit,
            "unit": self.unit,
            "passivity": self.passive or None,
            "note": self.describe(),
        }


def bounds_hit(layout: ParameterLayout, u: np.ndarray) -> list[BoundHit]:
    """The parameters of a fit (internal variables ``u``) that lie on a bound."""
    lo, hi = layout.internal_bounds()
    x = layout.to_physical(np.asarray(u, dtype=float))
    out = []
    for i, p in enumerate(layout.parameters):
        tol = ON_BOUND * max(1.0, float(hi[i] - lo[i]))
        ends: tuple[tuple[BoundSide, float, float], ...] = (
            ("lower", lo[i], p.lower),
            ("upper", hi[i], p.upper),
        )
        for side, edge, limit in ends:
            if abs(u[i] - edge) <= tol:
                passive = p.passive.describe() if side == "upper" and p.passive else ""
                out.append(BoundHit(p.key, float(x[i]), side, float(limit), p.unit, passive))
    return out
