"""The ``[plan]`` table of a study file: where microphones may go for ``cre plan``.

.. code-block:: toml

    [plan]
    spacing = 0.1                 # m, step of the grid of candidate positions
    clearance = 0.1               # m, least distance from every wall
    # candidates = "feasible.csv" # or: the feasible positions (sensors.csv format)
    # length_unit = "mm"          # of that file (default m)
    exclude = [                   # regions the microphones must stay out of
      { box = [[1.0, 0.15, 0.1], [1.65, 0.65, 1.25]] },          # m, two corners
      { patches = ["seat_cushion", "seat_backrest"], distance = 0.2 },   # m
    ]
    noise = 0.01                  # σ = 1 % of the FRF's RMS level at each position
    # sigma = 0.05                # or one σ for every microphone, in the FRFs' unit
    # frequencies = { start = 50, stop = 350, step = 10 }   # Hz, default [update]'s
    # microphones = 6             # default of --microphones

Without ``noise`` or ``sigma`` the noise model is the measurements' own: the
``sigma`` of their sensors relative to their measured level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from cre.study.schema import Document, Table, frequencies
from cre.util import units

PLAN_KEYS = (
    "spacing",
    "clearance",
    "candidates",
    "length_unit",
    "exclude",
    "noise",
    "sigma",
    "frequencies",
    "microphones",
)

#: Defaults of the candidate grid, m.
DEFAULT_SPACING = 0.1
DEFAULT_CLEARANCE = 0.1


@dataclass(frozen=True)
class Exclusion:
    """A region microphones must stay out of: a box, or the air within ``distance``
    of some patches.

    Attributes
    ----------
    box : tuple of two tuples of float, or None
        Two opposite corners, m.
    patches : tuple of str
        Patches whose neighbourhood is excluded.
    distance : float
        Width of that neighbourhood, m.
    """

    box: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    patches: tuple[str, ...] = ()
    distance: float = 0.0

    def describe(self) -> str:
        if self.box is not None:
            lo, hi = self.box
            return (
                "box "
                + " to ".join("(" + ", ".join(f"{x:g}" for x in c) + ")" for c in (lo, hi))
                + " m"
            )
        return f"within {self.distance:g} m of {', '.join(self.patches)}"


@dataclass(frozen=True)
class PlanSettings:
    """The ``[plan]`` table (see the module documentation); defaults when absent.

    Attributes
    ----------
    spacing, clearance : float
        Grid step of the candidate positions and their least distance from the walls, m.
    candidates : Path or None
        A CSV of feasible positions (``sensor,x,y,z[,sigma]``) instead of the grid.
    length_unit : str
        Unit of that file's positions.
    exclude : tuple of Exclusion
    noise : float or None
        Relative noise: σ is this fraction of the RMS level of the FRF at a position.
    sigma : float or None
        One σ for every microphone, in the unit of the FRFs.
    frequencies : tuple of float or None
        Frequencies to plan for (Hz); default the ``[update]`` frequencies.
    microphones : int or None
        Default number of microphones to plan.
    """

    spacing: float = DEFAULT_SPACING
    clearance: float = DEFAULT_CLEARANCE
    candidates: Path | None = None
    length_unit: str = "m"
    exclude: tuple[Exclusion, ...] = ()
    noise: float | None = None
    sigma: float | None = None
    frequencies: tuple[float, ...] | None = None
    microphones: int | None = None


def read_plan(doc: Document, value, dim: int, patches) -> PlanSettings:
    """Validate the ``[plan]`` table (None: the defaults).

    Parameters
    ----------
    doc : Document
    value : dict or None
        The table as parsed.
    dim : int
        The mesh's dimension (a box corner has ``dim`` coordinates).
    patches : collection of str
        The mesh's patches.
    """
    if value is None:
        return PlanSettings()
    t = doc.table(("plan",), value, PLAN_KEYS)
    spacing = t.positive("spacing", default=DEFAULT_SPACING, unit="m")
    clearance = t.number("clearance", default=DEFAULT_CLEARANCE, low=0.0, unit="m")
    if "noise" in t and "sigma" in t:
        raise t.error("sigma", "give noise (relative) or sigma (absolute), not both")
    noise = t.positive("noise")
    if noise is not None and noise >= 1:
        raise t.error("noise", f"is a fraction of the FRF's level (0.01 for 1 %), got {noise!r}")
    sigma = t.positive("sigma")
    length_unit = t.string("length_unit", default="m")
    if "length_unit" in t and "candidates" not in t:
        raise t.error("length_unit", "only goes with candidates (a CSV of positions)")
    if length_unit != "m":
        try:
            units.length_factor(length_unit)
        except units.UnitError as exc:
            raise t.error("length_unit", str(exc)) from None
    microphones = t.raw("microphones")
    if microphones is not None and (
        isinstance(microphones, bool) or not isinstance(microphones, int) or microphones < 1
    ):
        raise t.error("microphones", f"must be a whole number >= 1, got {microphones!r}")
    return PlanSettings(
        spacing=spacing,
        clearance=clearance,
        candidates=t.path("candidates", what="candidate positions file"),
        length_unit=length_unit,
        exclude=_exclusions(t, dim, set(patches)),
        noise=noise,
        sigma=sigma,
        frequencies=frequencies(t, "frequencies", required=False),
        microphones=microphones,
    )


def _exclusions(t: Table, dim: int, patches: set[str]) -> tuple[Exclusion, ...]:
    raw = t.raw("exclude")
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise t.error(
            "exclude",
            "must be a list of { box = [...] } or { patches = [...], distance = ... } tables",
        )
    out = []
    for i, item in enumerate(raw):
        e = t.doc.table(("plan", "exclude"), item, ("box", "patches", "distance"))
        if ("box" in e) == ("patches" in e):
            raise t.error(
                "exclude",
                f"entry {i + 1}: give either box = [[x0, y0, ...], "
                "[x1, y1, ...]] or patches = [...] with a distance",
            )
        if "box" in e:
            if "distance" in e:
                raise t.error("exclude", f"entry {i + 1}: distance goes with patches, not box")
            out.append(Exclusion(box=_box(t, i, e.raw("box"), dim)))
            continue
        names = e.strings("patches", required=True)
        unknown = [p for p in names if p not in patches]
        if unknown:
            raise t.error(
                "exclude",
                f"entry {i + 1}: the mesh has no patch {unknown[0]!r}; its "
                f"patches are {', '.join(sorted(patches))}",
            )
        distance = e.positive("distance", required=True, unit="m")
        out.append(Exclusion(patches=names, distance=distance))
    return tuple(out)


def _box(t: Table, i: int, raw, dim: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    def corner(c) -> bool:
        return (
            isinstance(c, list)
            and len(c) == dim
            and all(
                isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                for x in c
            )
        )

    if not (isinstance(raw, list) and len(raw) == 2 and all(corner(c) for c in raw)):
        raise t.error(
            "exclude",
            f"entry {i + 1}: box must be two corners "
            f"[[x0, y0{', z0' if dim == 3 else ''}], [x1, y1"
            f"{', z1' if dim == 3 else ''}]] in m, got {raw!r}",
        )
    lo = tuple(float(min(a, b)) for a, b in zip(*raw, strict=True))
    hi = tuple(float(max(a, b)) for a, b in zip(*raw, strict=True))
    return lo, hi
