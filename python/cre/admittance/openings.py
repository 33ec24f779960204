"""Openings in the walls: a hole at a place, or a leak spread along a patch's seams.

An :class:`Opening` is one circular hole of area ``S_h`` through a wall of
thickness ``ℓ``; its volume-velocity admittance is ``Y = S_h/Z_h``
(:func:`cre.admittance.hole.hole_admittance`, m³/(Pa·s)).

- At a position ``x₀`` on its patch, the hole adds ``jωρ Y N(x₀)N(x₀)ᵀ`` to the
  system matrix (the core's point admittances): its load is concentrated
  where it is, through the shape functions at that point.
- Spread over the patch (``position=None``), it is the mean admittance
  ``A = Y/S`` of the patch of area ``S``: the form of leaks along seams.

The study file's ``[[leak]]`` tables are openings (see :mod:`cre.study`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cre.admittance.hole import hole_admittance
from cre.fem.fluid import Fluid
from cre.fem.model import AcousticModel
from cre.fem.patch_geometry import distance_to_patch, patch_size

__all__ = ["Opening", "check_openings", "opening_walls", "point_openings", "position_problem"]

#: Largest distance (m) of a hole's position from its patch, as a fraction of
#: the patch's size (√area in 3D, length in 2D): a position is on the patch
#: up to rounding of its coordinates, not a few centimetres off.
ON_PATCH = 1e-3


@dataclass(frozen=True)
class Opening:
    """One circular hole through a wall.

    Attributes
    ----------
    patch : str
        The wall it goes through.
    area : float
        Area of the hole ``S_h``, m² (> 0).
    thickness : float
        Wall thickness at the hole (neck length), m (≥ 0; default 1 mm sheet metal).
    position : tuple of float or None
        Where it is on the patch, m; None: spread over the patch.
    name : str
        For tables and messages.
    """

    patch: str
    area: float
    thickness: float = 1e-3
    position: tuple[float, ...] | None = None
    name: str = ""

    def __post_init__(self):
        if not (np.isfinite(self.area) and self.area > 0):
            raise ValueError(f"the area of a hole must be > 0 m², got {self.area!r}")
        if not (np.isfinite(self.thickness) and self.thickness >= 0):
            raise ValueError(f"the wall thickness must be >= 0 m, got {self.thickness!r}")
        if self.position is not None:
            object.__setattr__(self, "position", tuple(float(x) for x in self.position))

    @property
    def spread(self) -> bool:
        """Whether the hole is spread over its patch (no position)."""
        return self.position is None

    @property
    def label(self) -> str:
        where = (
            "spread" if self.spread else "(" + ", ".join(f"{x:.4g}" for x in self.position) + ")"
        )
        return self.name or f"leak on {self.patch} {where}"

    def admittance(self, freqs, fluid: Fluid) -> np.ndarray:
        """Volume-velocity admittance ``Y`` of the hole at ``freqs`` (Hz), m³/(Pa·s)."""
        return hole_admittance(
            np.atleast_1d(np.asarray(freqs, dtype=float)), self.area, self.thickness, fluid
        )


def position_problem(mesh, opening: Opening) -> str | None:
    """What is wrong with the position of ``opening`` on ``mesh`` (a MeshData), or None."""
    if opening.position is None:
        return None
    if len(opening.position) != mesh.dim:
        return f"the position must have {mesh.dim} coordinates, got {len(opening.position)}"
    gap = distance_to_patch(mesh, opening.patch, opening.position)
    if gap > ON_PATCH * patch_size(mesh, opening.patch):
        return (
            f"the position is {gap:.3g} m from patch {opening.patch!r}; a hole must be on its patch"
        )
    return None


def check_openings(
    model: AcousticModel, openings: Sequence[Opening], forbidden: Sequence[str] = ()
) -> None:
    """Raise ValueError for an opening on an unknown patch, on one of ``forbidden``
    (patches whose admittance is fitted, where a spread leak cannot be told
    apart), or at a position off its patch."""
    for o in openings:
        model.patch_index(o.patch)
        if o.spread and o.patch in forbidden:
            raise ValueError(
                f"{o.label}: a leak spread over patch {o.patch!r} cannot share it with a "
                "material whose admittance is fitted; give the hole a position"
            )
        problem = position_problem(model.mesh, o)
        if problem:
            raise ValueError(f"{o.label}: {problem}")


def opening_walls(model: AcousticModel, openings: Sequence[Opening], freqs) -> dict:
    """The admittance (m/(Pa·s)) that the spread openings give their patches,
    patch -> values at ``freqs`` (Hz); several on one patch add up."""
    out: dict[str, np.ndarray] = {}
    for o in openings:
        if o.spread:
            a = o.admittance(freqs, model.fluid) / model.patch_area(o.patch)
            out[o.patch] = out.get(o.patch, 0.0) + a
    return out


def point_openings(
    model: AcousticModel, openings: Sequence[Opening], freqs
) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n, dim) and admittances ``Y`` (n_freqs, n; m³/(Pa·s)) of the
    openings at a position."""
    at = [o for o in openings if not o.spread]
    f = np.atleast_1d(np.asarray(freqs, dtype=float))
    positions = np.array([o.position for o in at], dtype=float).reshape(-1, model.dim)
    values = np.zeros((len(f), len(at)), dtype=complex)
    for k, o in enumerate(at):
        values[:, k] = o.admittance(f, model.fluid)
    return positions, values
