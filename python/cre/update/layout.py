"""The vector of physical parameters that a fit works on.

Several materials can each have an admittance model; materials in a tie group
(the paper's backrest and cushion: same foam, different thickness) share the
values of their parameters of the same name. A fitter works in internal
variables: ``log θ`` for parameters spanning decades (σ, lengths), ``θ``
otherwise, and :class:`ParameterLayout` converts both ways, with bounds and
the chain rule for Jacobians.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from cre.admittance import AdmittanceModel
from cre.admittance.passivity import PassiveBound
from cre.fem.fluid import Fluid

#: How far inside an open bound a fitter may go (relative to the span).
_OPEN_MARGIN = 1e-9


@dataclass(frozen=True)
class GlobalParameter:
    """One entry of the fitted vector: a name, the (material, parameter) pairs
    it sets, bounds and scaling."""

    key: str
    targets: tuple[tuple[str, str], ...]
    lower: float
    upper: float
    log_scale: bool
    unit: str
    #: Set when ``upper`` is where a model stops being passive in the fitted band
    #: (:func:`cre.admittance.passivity.passive_bounds`), not a physical limit.
    passive: PassiveBound | None = None


class ParameterLayout:
    """Maps a flat parameter vector onto per-material admittance models.

    Parameters
    ----------
    models : mapping of str to AdmittanceModel
        The model of each material.
    tie : sequence of sequences of str
        Groups of materials whose parameters of the same name are shared.
    passive : mapping of str to mapping of str to PassiveBound, optional
        Per material, upper bounds that keep its model passive over the
        fitted band (they replace the physical upper bounds they undercut).
    """

    def __init__(
        self,
        models: Mapping[str, AdmittanceModel],
        tie: Sequence[Sequence[str]] = (),
        passive: Mapping[str, Mapping[str, PassiveBound]] | None = None,
    ):
        self.models = dict(models)
        group_of: dict[str, str] = {}
        for group in tie:
            for m in group:
                if m not in self.models:
                    raise ValueError(
                        f"tied material {m!r} has no model; materials: {', '.join(self.models)}"
                    )
                group_of[m] = "+".join(group)
        entries: dict[str, dict] = {}
        for material, model in self.models.items():
            prefix = group_of.get(material, material)
            lower, upper = model.bounds
            for i, p in enumerate(model.parameters):
                key = f"{prefix}.{p.name}"
                lo = lower[i] + (
                    _OPEN_MARGIN * max(1.0, abs(upper[i] - lower[i])) if p.lower_open else 0.0
                )
                hi = upper[i]
                bound = (passive or {}).get(material, {}).get(p.name)
                if bound is not None and bound.upper < hi:
                    hi = bound.upper
                else:
                    bound = None
                if key in entries:
                    e = entries[key]
                    e["targets"].append((material, p.name))
                    e["lower"] = max(e["lower"], lo)
                    if hi < e["upper"]:
                        e["upper"], e["passive"] = hi, bound
                else:
                    entries[key] = dict(
                        targets=[(material, p.name)],
                        lower=lo,
                        upper=hi,
                        log_scale=bool(p.log_scale),
                        unit=p.unit,
                        default=p.default,
                        passive=bound,
                    )
        self.parameters = [
            GlobalParameter(
                k,
                tuple(e["targets"]),
                e["lower"],
                e["upper"],
                e["log_scale"],
                e["unit"],
                e["passive"],
            )
            for k, e in entries.items()
        ]
        self._defaults = np.array([entries[p.key]["default"] for p in self.parameters])
        self._index = {p.key: i for i, p in enumerate(self.parameters)}

    # -- vectors ---------------------------------------------------------------
    @property
    def names(self) -> list[str]:
        """Keys ``material.parameter`` (or ``a+b.parameter`` for tied groups)."""
        return [p.key for p in self.parameters]

    @property
    def size(self) -> int:
        return len(self.parameters)

    @property
    def defaults(self) -> np.ndarray:
        return self._defaults.copy()

    @property
    def log_scale(self) -> np.ndarray:
        return np.array([p.log_scale for p in self.parameters])

    @property
    def lower(self) -> np.ndarray:
        return np.array([p.lower for p in self.parameters])

    @property
    def upper(self) -> np.ndarray:
        return np.array([p.upper for p in self.parameters])

    def vector(self, values: Mapping[str, float], check: bool = True) -> np.ndarray:
        """Physical vector from ``{key: value}`` (or ``{material: {name: value}}``),
        defaults for what is missing; checked against the bounds unless ``check`` is
        False."""
        x = self.defaults
        for key, v in values.items():
            if isinstance(v, Mapping):
                for name, w in v.items():
                    for i, p in enumerate(self.parameters):
                        if (key, name) in p.targets:
                            x[i] = w
            elif key in self._index:
                x[self._index[key]] = v
            else:
                raise ValueError(f"unknown parameter {key!r}; known: {', '.join(self.names)}")
        if check:
            self.check(x)
        return x

    def start(self, values: Mapping[str, float]) -> np.ndarray:
        """Like :meth:`vector`, but a value beyond a passivity bound only (a nominal
        value where the model is active in the band) is moved onto it instead of
        refused; a value outside the physical range is still refused."""
        x = self.vector(values, check=False)
        moved = x.copy()
        for i, p in enumerate(self.parameters):
            if p.passive is not None and x[i] > p.upper:
                moved[i] = p.upper
        self.check(moved)
        return moved

    def check(self, x: np.ndarray) -> None:
        """Raise ValueError if a value lies outside its bounds."""
        for p, v in zip(self.parameters, x, strict=True):
            if not (np.isfinite(v) and p.lower <= v <= p.upper):
                unit = f" {p.unit}" if p.unit else ""
                raise ValueError(
                    f"parameter {p.key} = {float(v):g}{unit} is outside its bounds "
                    f"[{p.lower:g}, {p.upper:g}]{unit}"
                )

    def as_dict(self, x: np.ndarray) -> dict[str, float]:
        return {p.key: float(v) for p, v in zip(self.parameters, x, strict=True)}

    def to_internal(self, x: np.ndarray) -> np.ndarray:
        return np.where(self.log_scale, np.log(np.maximum(x, 1e-300)), x)

    def to_physical(self, u: np.ndarray) -> np.ndarray:
        # exp only where the variable is a logarithm: the linear ones (a panel
        # stiffness of 1e9, say) would overflow it.
        x = np.array(u, dtype=float)
        log = self.log_scale
        x[log] = np.exp(x[log])
        return np.clip(x, self.lower, self.upper)

    def internal_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.where(self.log_scale, np.log(np.maximum(self.lower, 1e-300)), self.lower)
        hi = np.where(self.log_scale, np.log(self.upper), self.upper)
        return lo, hi

    def dphys_dinternal(self, x: np.ndarray) -> np.ndarray:
        """``∂θ/∂u`` per parameter: θ for log-scaled ones, 1 otherwise."""
        return np.where(self.log_scale, x, 1.0)

    # -- models ----------------------------------------------------------------
    def member_values(self, x: np.ndarray, material: str) -> dict[str, float]:
        """Free parameter values of one material's model."""
        out = {}
        for p, v in zip(self.parameters, x, strict=True):
            for m, name in p.targets:
                if m == material:
                    out[name] = float(v)
        return out

    def admittance(
        self, x: np.ndarray, material: str, freqs: np.ndarray, fluid: Fluid
    ) -> np.ndarray:
        """Admittance (m/(Pa·s)) of one material at the frequencies."""
        return self.models[material].admittance(freqs, fluid, **self.member_values(x, material))

    def admittance_and_jacobian(
        self, x: np.ndarray, material: str, freqs: np.ndarray, fluid: Fluid
    ) -> tuple[np.ndarray, np.ndarray]:
        """Admittance and ``∂A/∂x`` (n_freqs × size) with respect to the physical vector."""
        model = self.models[material]
        a, jm = model.admittance_and_gradient(freqs, fluid, **self.member_values(x, material))
        jac = np.zeros((len(np.atleast_1d(freqs)), self.size), dtype=complex)
        names = model.parameter_names  # built on each access: once per call, not per entry
        jm = jm.reshape(-1, len(names))
        for i, p in enumerate(self.parameters):
            for m, name in p.targets:
                if m == material:
                    jac[:, i] += jm[:, names.index(name)]
        return np.atleast_1d(a), jac
