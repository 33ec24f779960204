"""The admittance model object that a fitter works with.

A model has named parameters (units, bounds, defaults, a log-scaling hint),
evaluates the wall admittance ``A_n = 1/Z_s`` at an array of frequencies, and
its exact derivatives with respect to every free parameter (forward-mode
differentiation, see :mod:`._dual`). Parameters can be fixed at construction
(:meth:`AdmittanceModel.fix`): two seat patches that differ only in thickness
are two models with the thicknesses fixed and identical free parameters.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from cre.fem.fluid import Fluid

from ._checks import as_frequencies
from ._dual import Dual, seed
from .parameters import Parameter

__all__ = ["AdmittanceModel"]

_DEFAULT_FLUID = Fluid()

# kernel(freqs (1-D float array), values {name: float or Dual}, fluid) -> admittance
Kernel = Callable[[np.ndarray, Mapping[str, object], Fluid], object]
# check(freqs, values {name: float}, fluid) -> None; may warn
Check = Callable[[np.ndarray, Mapping[str, float], Fluid], None]


class AdmittanceModel:
    """A wall admittance model ``A_n(f; θ)`` with named, bounded parameters.

    Parameters
    ----------
    name : str
        Name (as in the registry, plus a note on fixed parameters).
    parameters : sequence of Parameter
        All parameters the kernel needs, in a fixed order.
    kernel : callable
        ``kernel(freqs, values, fluid)`` returning the admittance in
        m/(Pa·s); must use only operations that :class:`~._dual.Dual` supports.
    description : str
        One line for tables.
    references : sequence of str
        Publications the formulas come from.
    fixed : mapping, optional
        Parameters held constant (removed from the free parameters).
    check : callable, optional
        Run on real parameter values before each evaluation (e.g. to warn
        outside an empirical model's validity range).
    layers : sequence of (str, tuple of str), optional
        For a build-up of equivalent-fluid layers: each layer's medium (a
        name of :data:`~cre.admittance.FLUID_MODELS`) and the model's
        parameters that are its intrinsic ones, in the medium's order; what
        :func:`~cre.admittance.passivity.passive_bounds` reads.
    """

    def __init__(
        self,
        name: str,
        parameters: Sequence[Parameter],
        kernel: Kernel,
        *,
        description: str = "",
        references: Sequence[str] = (),
        fixed: Mapping[str, float] | None = None,
        check: Check | None = None,
        layers: Sequence[tuple[str, tuple[str, ...]]] = (),
    ) -> None:
        self.name = name
        self.layers = tuple(layers)
        self.description = description
        self.references = tuple(references)
        self._all = tuple(parameters)
        self._kernel = kernel
        self._check = check
        names = [p.name for p in self._all]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate parameter names in model {name!r}: {names}")
        by_name = {p.name: p for p in self._all}
        fixed = dict(fixed or {})
        unknown = sorted(set(fixed) - set(by_name))
        if unknown:
            raise ValueError(f"cannot fix {unknown}: model {name!r} has parameters {names}")
        self.fixed = {k: by_name[k].check(v) for k, v in fixed.items()}
        self.parameters = tuple(p for p in self._all if p.name not in self.fixed)

    #: ``(factory, args, kwargs)`` when a module-level factory made this model
    #: (see :func:`rebuildable`): what pickling sends instead of the kernel closure.
    _recipe: tuple | None = None

    def __reduce__(self):
        if self._recipe is None:
            raise TypeError(
                f"admittance model {self.name!r} cannot be sent to another process: its kernel "
                "was not made by a cre.admittance factory (wrap the factory with "
                "cre.admittance.model.rebuildable)"
            )
        return (_rebuild, (self._recipe, dict(self.fixed)))

    def __repr__(self) -> str:
        fixed = ", ".join(f"{k}={v:g}" for k, v in self.fixed.items())
        return f"AdmittanceModel({self.name!r}, parameters={list(self.parameter_names)}" + (
            f", fixed={{{fixed}}})" if fixed else ")"
        )

    # -- parameters ---------------------------------------------------------------

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Free parameter names, in the order of vectors and Jacobian columns."""
        return tuple(p.name for p in self.parameters)

    @property
    def defaults(self) -> dict[str, float]:
        """Default value of each free parameter."""
        return {p.name: p.default for p in self.parameters}

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` arrays of the free parameters (see ``Parameter.lower_open``)."""
        return (
            np.array([p.lower for p in self.parameters]),
            np.array([p.upper for p in self.parameters]),
        )

    @property
    def log_scale(self) -> np.ndarray:
        """Boolean array: True where a fitter should work with ``log θ`` (σ, lengths)."""
        return np.array([p.log_scale for p in self.parameters], dtype=bool)

    def fix(self, **values: float) -> AdmittanceModel:
        """A new model with some free parameters held at the given values.

        Examples
        --------
        >>> from cre.admittance import get_model
        >>> backrest = get_model("two-layer-wilson").fix(top_thickness=0.00825,
        ...                                              bottom_thickness=0.05175)
        """
        unknown = sorted(set(values) - set(self.parameter_names))
        if unknown:
            raise ValueError(
                f"cannot fix {unknown}: free parameters of {self.name!r} are "
                f"{list(self.parameter_names)}"
            )
        out = AdmittanceModel(
            self.name,
            self._all,
            self._kernel,
            description=self.description,
            references=self.references,
            fixed={**self.fixed, **values},
            check=self._check,
            layers=self.layers,
        )
        out._recipe = self._recipe
        return out

    def check(self, **params: float) -> dict[str, float]:
        """Validated free parameter values, defaults filled in for missing ones.

        Raises
        ------
        ValueError
            For an unknown name, or a value outside its bounds (the message
            names the parameter, its value and the allowed range).
        """
        unknown = sorted(set(params) - set(self.parameter_names))
        if unknown:
            raise ValueError(
                f"unknown parameter(s) {unknown} for model {self.name!r}; "
                f"its free parameters are {list(self.parameter_names)}"
            )
        return {p.name: p.check(params.get(p.name, p.default)) for p in self.parameters}

    def vector(self, **params: float) -> np.ndarray:
        """Free parameter values as an array in ``parameter_names`` order."""
        return np.array(list(self.check(**params).values()))

    def values(self, x: Sequence[float]) -> dict[str, float]:
        """The inverse of :meth:`vector`: a dict of free parameter values."""
        x = np.asarray(x, dtype=float).ravel()
        if x.size != len(self.parameters):
            raise ValueError(
                f"expected {len(self.parameters)} values for {list(self.parameter_names)}, "
                f"got {x.size}"
            )
        return dict(zip(self.parameter_names, x.tolist(), strict=True))

    # -- evaluation -----------------------------------------------------------------

    def _prepare(self, freqs, params, fluid):
        f = as_frequencies(freqs)
        free = self.check(**params)
        real = {**self.fixed, **free}
        if self._check is not None:
            self._check(f.ravel(), real, fluid)
        return f, free, real

    def admittance(self, freqs, fluid: Fluid = _DEFAULT_FLUID, **params: float) -> np.ndarray:
        """Wall admittance ``A_n = 1/Z_s``, m/(Pa·s), at each frequency.

        Parameters
        ----------
        freqs : array_like
            Frequencies, Hz (> 0).
        fluid : Fluid
            Fluid in the cavity and the pores.
        **params : float
            Free parameters by name; missing ones take their defaults.

        Returns
        -------
        numpy.ndarray
            Complex, shape of ``freqs``; ``Re A_n ≥ 0`` for a passive wall.
        """
        f, _, real = self._prepare(freqs, params, fluid)
        a = self._kernel(f.ravel(), real, fluid)
        return np.broadcast_to(np.asarray(a, dtype=complex), f.ravel().shape).reshape(f.shape)

    def surface_impedance(self, freqs, fluid: Fluid = _DEFAULT_FLUID, **params: float):
        """Surface impedance ``Z_s = 1/A_n``, Pa·s/m (infinite for a rigid wall)."""
        with np.errstate(divide="ignore"):
            return 1.0 / self.admittance(freqs, fluid, **params)

    def admittance_and_gradient(self, freqs, fluid: Fluid = _DEFAULT_FLUID, **params: float):
        """Admittance and its Jacobian in one evaluation.

        Returns
        -------
        admittance : numpy.ndarray
            Complex, shape of ``freqs``.
        jacobian : numpy.ndarray
            Complex, shape ``freqs.shape + (n_parameters,)``: ``∂A_n/∂θ_i``
            in m/(Pa·s) per unit of ``θ_i``, columns in ``parameter_names``
            order. For ``log θ`` multiply column i by ``θ_i``.
        """
        f, free, real = self._prepare(freqs, params, fluid)
        flat = f.ravel()
        duals = dict(zip(free, seed(list(free.values())), strict=True))
        out = self._kernel(flat, {**real, **duals}, fluid)
        n = len(free)
        if isinstance(out, Dual):
            value, deriv = out.value, out.deriv
        else:  # the admittance does not depend on the free parameters
            value, deriv = out, 0.0
        value = np.broadcast_to(np.asarray(value, dtype=complex), flat.shape)
        deriv = np.broadcast_to(np.asarray(deriv, dtype=complex), (n, flat.size))
        return value.reshape(f.shape), np.moveaxis(deriv, 0, -1).reshape(f.shape + (n,))

    def admittance_gradient(self, freqs, fluid: Fluid = _DEFAULT_FLUID, **params: float):
        """Jacobian ``∂A_n/∂θ`` (shape ``freqs.shape + (n_parameters,)``), see
        :meth:`admittance_and_gradient`."""
        return self.admittance_and_gradient(freqs, fluid, **params)[1]


def rebuildable(factory: Callable[..., AdmittanceModel]) -> Callable[..., AdmittanceModel]:
    """Make the models of a module-level ``factory`` picklable.

    A model's kernel is a closure, which pickle cannot send to a worker
    process; a model made by a wrapped factory is sent as the factory's
    arguments and its fixed values instead, and rebuilt on arrival.
    """

    @functools.wraps(factory)
    def make(*args, **kwargs) -> AdmittanceModel:
        model = factory(*args, **kwargs)
        model._recipe = (make, args, kwargs)
        return model

    return make


def _rebuild(recipe: tuple, fixed: dict[str, float]) -> AdmittanceModel:
    factory, args, kwargs = recipe
    model = factory(*args, **kwargs)
    extra = {k: v for k, v in fixed.items() if k not in model.fixed}
    return model.fix(**extra) if extra else model
