"""Sources of sound in the cavity: vibrating patches and point monopoles.

A load case is a set of sources driven together; its measured FRFs are the
pressures per unit of the reference quantity. Two kinds of source:

- :class:`PatchVelocity`: a patch of the wall moving with a uniform normal
  velocity ``u_s`` (m/s) *into* the cavity, so ``v_n = −u_s`` there;
- :class:`PointSource`: a small monopole of volume velocity ``Q`` (m³/s) at
  ``x₀``, the model of a calibrated volume-velocity source or of a
  loudspeaker far smaller than the wavelength.

The right-hand side of the finite-element system
(``e^{+jωt}``, ``∂p/∂n = −jωρ v_n``). Mass conservation with a volume source
``q`` (s⁻¹) and Euler's equation give ``∇²p + k²p = −jωρ q``. Tested with a
shape function ``N_i`` and integrated by parts::

    ∫ ∇N_i·∇p − k² N_i p dΩ − ∫_Γ N_i ∂p/∂n dΓ = jωρ ∫ N_i q dΩ

so a monopole ``q = Q δ(x − x₀)`` contributes ``jωρ Q N_i(x₀)``, and a patch
moving into the cavity (``∂p/∂n = jωρ u_s``) contributes
``jωρ ∫_{Γ_v} N_i u_s dΓ``: both are a volume velocity put into the fluid, the
patch's being ``Q = u_s S`` spread over its area. :func:`load_distribution`
returns the part without ``jωρ`` (m³/s per shape function), which the core
multiplies by ``jωρ`` at each frequency.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PatchVelocity:
    """A patch vibrating with a uniform normal velocity (m/s, into the cavity).

    Given ``volume_velocity`` (m³/s) instead, the patch moves with the
    velocity ``Q/S`` that puts that volume velocity into the cavity (``S``
    the patch's area in the model): the source of FRFs per volume velocity.
    """

    patch: str
    normal_velocity: complex = 1.0 + 0j
    volume_velocity: complex | None = None

    @property
    def label(self) -> str:
        return self.patch

    def velocity(self, model) -> complex:
        """The normal velocity (m/s) of the patch in ``model``."""
        if self.volume_velocity is None:
            return complex(self.normal_velocity)
        return complex(self.volume_velocity) / model.patch_area(self.patch)


@dataclass(frozen=True)
class PointSource:
    """A monopole of volume velocity ``volume_velocity`` (m³/s) at ``position`` (m).

    ``name`` is used in tables and messages (default: the position).
    """

    position: tuple[float, ...]
    volume_velocity: complex = 1.0 + 0j
    name: str = ""

    def __post_init__(self) -> None:
        pos = tuple(float(x) for x in np.ravel(self.position))
        if len(pos) not in (2, 3) or not all(np.isfinite(pos)):
            raise ValueError(f"a point source needs a finite position [x, y(, z)] in m, got {pos}")
        object.__setattr__(self, "position", pos)

    @property
    def label(self) -> str:
        return self.name or "point(" + ", ".join(f"{x:g}" for x in self.position) + ")"


class NearSourceWarning(UserWarning):
    """A sensor is within one element of a point source, where the field is singular."""


Source = PatchVelocity | PointSource
#: The sources of one load case, driven together.
LoadCase = tuple[Source, ...]


def load_cases(excitation) -> list[LoadCase]:
    """The load cases of an excitation given in any of the accepted forms.

    Parameters
    ----------
    excitation : mapping, source, or sequence of those
        ``{"dashboard": 1.0}`` (patch -> normal velocity, m/s) or a
        :class:`PatchVelocity` / :class:`PointSource` for one load case; a
        sequence of such for several; a load case may also be a sequence of
        sources driven together.

    Returns
    -------
    list of LoadCase
    """
    if isinstance(excitation, Mapping | PatchVelocity | PointSource):
        cases = [excitation]
    else:
        cases = list(excitation)
    if not cases:
        raise ValueError("at least one load case (excitation) is needed")
    return [as_load_case(c) for c in cases]


def as_load_case(case) -> LoadCase:
    """One load case: a mapping patch -> normal velocity (m/s), a source, or a
    sequence of sources driven together."""
    if isinstance(case, Mapping):
        return tuple(PatchVelocity(str(p), complex(u)) for p, u in case.items())
    if isinstance(case, PatchVelocity | PointSource):
        return (case,)
    if isinstance(case, Sequence) and all(isinstance(s, PatchVelocity | PointSource) for s in case):
        return tuple(case)
    raise TypeError(
        "a load case is a mapping patch -> normal velocity, a PatchVelocity or PointSource, "
        f"or a sequence of those; got {case!r}"
    )


def case_label(case: LoadCase) -> str:
    """Words for a load case: the driven patches and points joined by '+'."""
    return "+".join(s.label for s in case)


def driven_patches(cases: Sequence[LoadCase]) -> list[str]:
    """The patches that move in some load case, in order of first appearance."""
    return list(dict.fromkeys(s.patch for c in cases for s in c if isinstance(s, PatchVelocity)))


def point_sources(cases: Sequence[LoadCase]) -> list[PointSource]:
    """Every point source of the load cases, in order."""
    return [s for c in cases for s in c if isinstance(s, PointSource)]


def load_distribution(model, cases: Sequence[LoadCase]) -> np.ndarray:
    """The volume-velocity distribution of each load case on the dofs.

    Parameters
    ----------
    model : AcousticModel
    cases : sequence of LoadCase

    Returns
    -------
    ndarray of complex, shape (n_loads, n_dofs)
        ``Σ u_s ∫_{Γ_v} N dΓ + Σ Q N(x₀)``, m³/s per shape function; the load
        vector at angular frequency ``ω`` is ``jωρ`` times a row.

    Raises
    ------
    ValueError
        For an unknown patch, or a point source outside the mesh or with a
        position of the wrong dimension.
    """
    out = np.zeros((len(cases), model.n_dofs), dtype=complex)
    for row, case in enumerate(cases):
        for s in case:
            if isinstance(s, PatchVelocity):
                out[row] += s.velocity(model) * model.boundary_load(s.patch)
            else:
                pi = model.sensor_operator(np.array([s.position]), [s.label], what="point source")
                out[row, pi.indices] += complex(s.volume_velocity) * pi.data
    return out


#: Distance from a point source, in diameters of the element that holds it,
#: below which the model's pressure is not converged. Measured on a rigid box
#: against the exact series (P2, three mesh sizes): 2–20 % error within one
#: diameter, 0.5–4 % between one and two, below 0.5 % beyond two.
NEAR_SOURCE_DIAMETERS = 2.0


def warn_near_sources(model, cases: Sequence[LoadCase], sensors, names=None) -> list[str]:
    """Warn about every sensor within two elements of a point source.

    The pressure of a monopole grows like ``1/r`` (``ln r`` in 2D) towards it;
    the finite elements cannot follow that near the element that holds the
    source, so a model pressure there is not converged, whatever the data.
    The element's size is the largest distance between its dofs.

    Returns
    -------
    list of str
        The messages (also issued as :class:`NearSourceWarning`).
    """
    import warnings

    points = point_sources(cases)
    if not points:
        return []
    sensors = np.atleast_2d(np.asarray(sensors, dtype=float))
    names = list(names) if names is not None else [f"#{i}" for i in range(len(sensors))]
    coords = model.dof_coordinates
    out = []
    for src in points:
        x0 = np.asarray(src.position[: model.dim])
        row = model.sensor_operator(x0[None, :], [src.label], what="point source")
        dofs = coords[row.indices]
        size = float(np.max(np.linalg.norm(dofs[:, None] - dofs[None, :], axis=-1)))
        dist = np.linalg.norm(sensors[:, : model.dim] - x0, axis=1)
        for i in np.flatnonzero(dist < NEAR_SOURCE_DIAMETERS * size):
            out.append(
                f"sensor {names[i]!r} is {dist[i]:.3g} m from point source {src.label!r}, "
                f"within two elements of it ({size:.3g} m each): the field of a monopole is "
                "singular there and the model's pressure at that sensor is off by percents; "
                "move the sensor or refine the mesh around the source"
            )
    for message in out:
        warnings.warn(message, NearSourceWarning, stacklevel=2)
    return out
