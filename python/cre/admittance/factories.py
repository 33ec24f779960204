"""Builders of admittance model objects: porous build-ups and panels.

Layers are named from the exposed face to the rigid backing. A two-layer
model has ``top`` (exposed) and ``bottom`` layers; with ``tied=False`` each
has its own intrinsic parameters (``top_flow_resistivity``,
``bottom_flow_resistivity``, …), with ``tied=True`` both share one set
(``flow_resistivity``, …). Thicknesses are always per layer
(``top_thickness``, ``bottom_thickness``) and are usually fixed with
:meth:`AdmittanceModel.fix`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .layers import in_series, propagate
from .media import FluidModel, get_fluid_model
from .model import AdmittanceModel, rebuildable
from .panel import panel_impedance_raw
from .parameters import MASS, RESISTANCE, STIFFNESS, THICKNESS, Parameter

__all__ = ["layered_model", "seat_model", "panel_model", "panel_cavity_model"]

# The seed paper's seat (section 3.2): 8.25 mm of foam and fabric on top.
SEAT_TOP_THICKNESS = 0.00825  # m
BACKREST_THICKNESS = 0.060  # m, total
CUSHION_THICKNESS = 0.055  # m, total

_AIR_GAP = THICKNESS.renamed("air_gap_thickness", "air gap between the last layer and the wall")


def _layer_names(count: int) -> tuple[str, ...]:
    if count == 1:
        return ("",)
    if count == 2:
        return ("top", "bottom")
    return tuple(f"layer{i + 1}" for i in range(count))


def _prefixed(prefix: str, p: Parameter) -> Parameter:
    if not prefix:
        return p
    return p.renamed(f"{prefix}_{p.name}", f"{p.description} ({prefix} layer)")


@rebuildable
def layered_model(
    fluid_models: Sequence[str] | str,
    *,
    tied: bool = False,
    air_gap: bool = False,
    name: str | None = None,
) -> AdmittanceModel:
    """Porous layers (and optionally an air gap) on a rigid wall, as a model object.

    Parameters
    ----------
    fluid_models : str or sequence of str
        Equivalent-fluid model of each layer, from the exposed face down
        (``"wilson"`` alone is a single layer).
    tied : bool
        Share the intrinsic parameters between the layers (all layers must
        then use the same model).
    air_gap : bool
        Add an air gap of thickness ``air_gap_thickness`` behind the last layer.
    name : str, optional
        Model name; built from the arguments by default.

    Returns
    -------
    AdmittanceModel
        Parameters: the intrinsic ones of each layer (prefixed by the layer
        name unless single or tied), then each layer's thickness, then the
        air gap.
    """
    names_in = [fluid_models] if isinstance(fluid_models, str) else list(fluid_models)
    if not names_in:
        raise ValueError("fluid_models is empty; give at least one equivalent-fluid model")
    media: list[FluidModel] = [get_fluid_model(n) for n in names_in]
    if tied and len({m.name for m in media}) != 1:
        raise ValueError(f"tied=True needs the same model in every layer, got {names_in}")
    labels = _layer_names(len(media))

    parameters: list[Parameter] = []
    layers = []  # (FluidModel, intrinsic parameter names, thickness name)
    if tied:
        parameters.extend(media[0].parameters)
    for label, medium in zip(labels, media, strict=True):
        own = [p if tied else _prefixed(label, p) for p in medium.parameters]
        if not tied:
            parameters.extend(own)
        layers.append((medium, tuple(p.name for p in own), _prefixed(label, THICKNESS).name))
    parameters.extend(_prefixed(label, THICKNESS) for label in labels)
    if air_gap:
        parameters.append(_AIR_GAP)

    def kernel(freqs, values, fluid):
        num, den = 0.0, 1.0  # rigid wall, A = num/den
        if air_gap:
            k0 = 2.0 * np.pi * freqs / fluid.sound_speed
            num, den = propagate(fluid.impedance, k0, values[_AIR_GAP.name], num, den)
        for medium, intrinsic, thickness in reversed(layers):
            zc, gamma = medium.properties(freqs, *(values[n] for n in intrinsic), fluid)
            num, den = propagate(zc, gamma, values[thickness], num, den)
        return num / den

    def check(freqs, values, fluid):
        for medium, intrinsic, _ in layers:
            if medium.check is not None:
                medium.check(freqs, [values[n] for n in intrinsic], fluid)

    if name is None:
        name = names_in[0] if len(media) == 1 else "-".join(["layers", *names_in])
        if len(media) == 2 and len({m.name for m in media}) == 1:
            name = f"two-layer-{names_in[0]}" + ("-tied" if tied else "")
        if air_gap:
            name += "-air-gap"
    what = " over ".join(names_in) + (" layers" if len(media) > 1 else " layer")
    description = what + (", air gap, rigid wall" if air_gap else " on a rigid wall")
    if tied and len(media) > 1:
        description += " (shared intrinsic parameters)"
    return AdmittanceModel(
        name,
        parameters,
        kernel,
        description=description,
        references=tuple(dict.fromkeys(m.reference for m in media)),
        check=check,
        layers=[(medium.name, intrinsic) for medium, intrinsic, _ in layers],
    )


@rebuildable
def seat_model(
    total_thickness: float,
    top_thickness: float = SEAT_TOP_THICKNESS,
    fluid_model: str = "wilson",
    *,
    top_model: str | None = None,
) -> AdmittanceModel:
    """A seat patch: thick foam under a foam-and-fabric top layer, thicknesses fixed.

    Two patches built with the same models but different ``total_thickness``
    (the paper's backrest, 60 mm, and cushion, 55 mm) have identical free
    parameters (``top_*`` and ``bottom_*``), so one parameter vector
    describes both.

    Parameters
    ----------
    total_thickness : float
        Total thickness of the patch, m.
    top_thickness : float
        Thickness of the top (foam + fabric) layer, m; less than the total.
    fluid_model : str
        Equivalent-fluid model of the bottom foam (and of the top layer unless
        ``top_model`` is given).
    top_model : str, optional
        Equivalent-fluid model of the top layer.

    Returns
    -------
    AdmittanceModel
    """
    total = THICKNESS.check(total_thickness)
    top = THICKNESS.check(top_thickness)
    if top >= total:
        raise ValueError(
            f"top_thickness = {top_thickness!r} must be less than total_thickness = "
            f"{total_thickness!r} (allowed range (0, {total:g}) m)"
        )
    model = layered_model([top_model or fluid_model, fluid_model])
    return model.fix(top_thickness=top, bottom_thickness=total - top)


@rebuildable
def panel_model() -> AdmittanceModel:
    """A panel as the wall itself: ``A_n = 1/(jωm + r + k/(jω))``."""

    def kernel(freqs, values, fluid):
        z = panel_impedance_raw(freqs, values["mass"], values["resistance"], values["stiffness"])
        return 1.0 / z

    return AdmittanceModel(
        "panel",
        (MASS, RESISTANCE, STIFFNESS),
        kernel,
        description="mass-spring-damper wall, Z = jωm + r + k/(jω)",
        references=("single-degree-of-freedom locally reacting wall",),
    )


@rebuildable
def panel_cavity_model() -> AdmittanceModel:
    """A panel in front of an air cavity of depth ``cavity_depth`` on a rigid wall."""
    depth = THICKNESS.renamed("cavity_depth", "depth of the air cavity behind the panel")

    def kernel(freqs, values, fluid):
        k0 = 2.0 * np.pi * freqs / fluid.sound_speed
        num, den = propagate(fluid.impedance, k0, values["cavity_depth"], 0.0, 1.0)
        z = panel_impedance_raw(freqs, values["mass"], values["resistance"], values["stiffness"])
        num, den = in_series(z, num, den)
        return num / den

    return AdmittanceModel(
        "panel-cavity",
        (MASS, RESISTANCE, STIFFNESS, depth),
        kernel,
        description="mass-spring-damper panel on an air cavity, rigid wall behind",
        references=("panel (series impedance) on an air layer, paper (6)",),
    )
