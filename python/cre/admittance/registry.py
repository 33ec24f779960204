"""Admittance models by name, so that a study file can say ``model = "wilson"``."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from .factories import layered_model, panel_cavity_model, panel_model
from .media import FLUID_MODELS
from .model import AdmittanceModel

__all__ = ["available_models", "get_model", "register_model"]

_FACTORIES: dict[str, Callable[[], AdmittanceModel]] = {}
_CACHE: dict[str, AdmittanceModel] = {}


def register_model(name: str, factory: Callable[[], AdmittanceModel]) -> None:
    """Make ``get_model(name)`` return ``factory()`` (built once, then shared).

    Raises
    ------
    ValueError
        If the name is already taken.
    """
    if name in _FACTORIES:
        raise ValueError(f"an admittance model called {name!r} is already registered")
    _FACTORIES[name] = factory


for _fluid in FLUID_MODELS:
    # One layer of the material on a rigid wall (parameters + thickness) ...
    register_model(_fluid, partial(layered_model, _fluid))
    # ... the same behind an air gap ...
    register_model(f"{_fluid}-air-gap", partial(layered_model, _fluid, air_gap=True))
    # ... and two layers, each with its own material, or with a shared one.
    register_model(f"two-layer-{_fluid}", partial(layered_model, (_fluid, _fluid)))
    register_model(f"two-layer-{_fluid}-tied", partial(layered_model, (_fluid, _fluid), tied=True))
register_model("panel", panel_model)
register_model("panel-cavity", panel_cavity_model)


def available_models() -> tuple[str, ...]:
    """Names accepted by :func:`get_model`, sorted."""
    return tuple(sorted(_FACTORIES))


def get_model(name: str) -> AdmittanceModel:
    """The admittance model called ``name``.

    Models are immutable in use (:meth:`AdmittanceModel.fix` returns a new
    one), so the same object is returned on every call.

    Raises
    ------
    ValueError
        For an unknown name, listing the known ones.
    """
    if not isinstance(name, str) or name not in _FACTORIES:
        raise ValueError(
            f"unknown admittance model {name!r}; known models: {', '.join(available_models())}"
        )
    if name not in _CACHE:
        _CACHE[name] = _FACTORIES[name]()
    return _CACHE[name]
