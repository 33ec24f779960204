"""A leak is a hole at a place: the :class:`Leak` effect.

The hole's load is concentrated where it is: a point admittance
``Y = S_h/Z_h`` (m³/(Pa·s), :func:`cre.admittance.hole.hole_admittance`) at
``x₀`` on its patch, ``jωρ Y N(x₀)N(x₀)ᵀ`` in the system matrix. A fit first
finds the place (:meth:`Leak.locate`): ``Σe²`` of a hole at candidate points
spread over the patch about :data:`SCAN_POINTS` apart and at a range of areas,
all from one factorization per frequency (:mod:`cre.diagnosis.leak_scan`),
then twice again on finer lattices of points around the best; the area is
then fitted at that place by the exact gradient. The spread form (the mean
admittance over the patch, :class:`cre.diagnosis.walls.SpreadLeak`) stays for
leaks along seams.
"""

from __future__ import annotations

import numpy as np

from cre.admittance.hole import hole_admittance_and_derivative
from cre.diagnosis.effects import Effect, EffectParameter, StateDerivative
from cre.diagnosis.forms import edit_lines, leak_edit
from cre.diagnosis.leak_scan import scan_holes
from cre.diagnosis.problem import ModelState, Problem
from cre.fem.patch_geometry import grid_points, points_near

#: About this many candidate points on the patch in the first scan.
SCAN_POINTS = 150
#: Hole areas of the scans, m²: log-spaced over the area parameter's bounds.
SCAN_AREAS = np.geomspace(1e-6, 0.05, 36)
#: Lattice steps per facet edge of the two refining scans.
REFINE_LEVELS = (2, 5)


class Leak(Effect):
    """An opening in a patch: one circular hole of area ``area`` at a place.

    Parameters
    ----------
    patch : str
    length : float
        Wall thickness at the hole, m (default 1 mm of sheet metal).
    position : sequence of float, optional
        Where the hole is, m (on the patch); by default it is found by
        :meth:`locate` when the effect is fitted.
    """

    kind = "leak"

    def __init__(self, patch: str, length: float = 1e-3, position=None):
        self.target = patch
        self.length = float(length)
        self.position = None if position is None else tuple(float(x) for x in position)
        #: What the scans found (points, Σe² at the best area of each), for plots.
        self.scan: dict | None = None
        self.parameters = (
            EffectParameter(
                "area", "m²", 1e-3, 1e-6, 0.05, log=True, description="area of the hole"
            ),
        )
        self._area_start: float | None = None

    @property
    def n_counted(self) -> int:
        # The area and the place on the patch (two coordinates on a wall).
        n_place = 2 if self.position is None or len(self.position) == 3 else 1
        return 1 + n_place

    def applicable(self, problem, state):
        # A hole belongs in a wall the model holds rigid and that does not move.
        m = problem.patch_names.index(self.target)
        rigid = bool(np.all(state.admittance[:, m] == 0))
        return rigid and self.target not in problem.driven_patches()

    def located(self, position, area_start: float | None = None) -> Leak:
        """This leak at ``position`` (m)."""
        out = Leak(self.target, self.length, position)
        out._area_start = area_start
        out.scan = self.scan
        return out

    def locate(self, problem: Problem, state: ModelState) -> Leak:
        """The leak at the place on its patch where a hole fits the data best
        (:func:`locate_leaks`; found once per state, then kept)."""
        if self.position is not None:
            return self
        return locate_leaks(problem, state, [self])[0]

    def hole_points(self, problem):
        if self.position is None:
            return np.zeros((0, problem.model.dim))
        return np.array([self.position[: problem.model.dim]], dtype=float)

    def _check_located(self):
        if self.position is None:
            raise ValueError(
                f"the leak on {self.target!r} has no position yet: fit it (which locates it) "
                "or give position="
            )

    def apply(self, problem, state, x):
        self._check_located()
        y, dy = hole_admittance_and_derivative(
            problem.freqs, x[0], self.length, problem.model.fluid
        )
        # After a temperature change the hole carries the density ratio too.
        g = state.density_ratio
        new = state.with_point(self.position[: problem.model.dim], y * g)
        d = np.zeros(new.point_admittance.shape + (1,), dtype=complex)
        d[:, -1, 0] = dy * g
        return new, StateDerivative(point_admittance=d)

    def starts(self, problem, state):
        found = [] if self._area_start is None else [np.array([self._area_start])]
        return found + [np.array([a]) for a in (1e-4, 1e-3, 1e-2)]

    def _where(self) -> str:
        return "(" + ", ".join(f"{v:.4g}" for v in self.position) + ") m"

    @property
    def label(self) -> str:
        return f"leak on {self.target}"

    def describe(self, values):
        area = values["area"]
        radius = np.sqrt(area / np.pi) * 1e3
        where = f" at {self._where()}" if self.position is not None else ""
        return (
            f"{self.label}{where} (area = {area:.4g} m², one hole of radius {radius:.3g} mm "
            f"through {self.length * 1e3:g} mm of wall)"
        )

    def study_edits(self, values) -> list[dict]:
        self._check_located()
        return [leak_edit(self.target, values["area"], self.length, self.position)]

    def how_to_add(self, values):
        return edit_lines(self.study_edits(values)) + "\n# or: " + self.api_call(values)

    def api_call(self, values):
        where = (
            ""
            if self.position is None
            else f", position={tuple(round(v, 5) for v in self.position)}"
        )
        return (
            f"history.add(cre.diagnosis.Leak({self.target!r}, length={self.length:g}{where}), "
            f"{{'area': {values['area']:.6g}}})"
        )


def locate_leaks(problem: Problem, state: ModelState, leaks: list[Leak]) -> list[Leak]:
    """Each leak at the place on its patch where a hole fits the data best.

    A first scan over points about √(S/:data:`SCAN_POINTS`) apart on each patch
    of area ``S``, then two on finer lattices of points within 1.5 and 0.6 of
    that spacing of each patch's best point so far (see
    :func:`cre.fem.patch_geometry.points_near`); each scan takes every candidate
    at every area of :data:`SCAN_AREAS`. The leaks are scanned side by side,
    the points of all their patches in one solve per frequency and stage: the
    factorization of the state is the same for all of them. A leak already
    placed is returned as it is; a place found is kept for the same state.
    """
    out = list(leaks)
    todo = []
    for k, leak in enumerate(leaks):
        if leak.position is None:
            entry = problem.cache.get(_located_key(state, leak))
            if entry is None:
                todo.append(k)
            else:
                out[k] = entry[1]
    for k, located in zip(
        todo, _scan_together(problem, state, [leaks[k] for k in todo]), strict=True
    ):
        out[k] = located
        problem.cache[_located_key(state, leaks[k])] = (state, located)
    return out


def _scan_together(problem: Problem, state: ModelState, leaks: list[Leak]) -> list[Leak]:
    """The scans of :func:`locate_leaks`, all leaks in each stage's one solve."""
    if not leaks:
        return []
    model = problem.model
    spacing = [
        (model.patch_area(leak.target) / SCAN_POINTS) ** (1.0 / max(model.dim - 1, 1))
        for leak in leaks
    ]
    points = [
        grid_points(model.mesh, leak.target, h) for leak, h in zip(leaks, spacing, strict=True)
    ]
    best = [(None, np.inf, None)] * len(leaks)  # (point, Σe², area)
    history: list[list] = [[] for _ in leaks]
    for stage, radius in enumerate((None, 1.5, 0.6)):
        if radius is not None:
            points = [
                points_near(model.mesh, leak.target, b[0], radius * h, REFINE_LEVELS[stage - 1])
                for leak, b, h in zip(leaks, best, spacing, strict=True)
            ]
        lengths = [np.full(len(x), leak.length) for leak, x in zip(leaks, points, strict=True)]
        e2_all = scan_holes(problem, state, np.vstack(points), SCAN_AREAS, np.concatenate(lengths))
        parts = np.split(e2_all, np.cumsum([len(x) for x in points])[:-1])
        for k, (x, e2) in enumerate(zip(points, parts, strict=True)):
            i, j = np.unravel_index(int(np.argmin(e2)), e2.shape)
            history[k].append((x, e2.min(axis=1)))
            if e2[i, j] < best[k][1]:
                best[k] = (x[i], float(e2[i, j]), float(SCAN_AREAS[j]))
    for leak, h, hist in zip(leaks, spacing, history, strict=True):
        leak.scan = {"points": [x for x, _ in hist], "e2": [e for _, e in hist], "spacing": h}
    return [leak.located(b[0], b[2]) for leak, b in zip(leaks, best, strict=True)]


def _located_key(state: ModelState, leak: Leak) -> tuple:
    # The state is kept with the entry, so its id is not reused while the entry lives.
    return ("leak located", id(state), leak.target, leak.length)


def unplaced_leaks(effects) -> list[Leak]:
    """The leaks without a place among ``effects`` (also inside a candidate fitted
    with the materials, :class:`cre.diagnosis.joint.WithMaterials`)."""
    inner = (getattr(e, "effect", e) for e in effects)
    return [e for e in inner if isinstance(e, Leak) and e.position is None]
