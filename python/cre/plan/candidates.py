"""The positions a plan chooses from: a grid in the air, or a file of feasible positions.

The grid runs over the mesh's bounding box at a given spacing, keeps the
points in the air at least ``clearance`` from every wall, and drops the
excluded regions of the study's ``[plan]`` table (boxes, the neighbourhood
of patches such as the seats). A file of feasible positions is in the
``sensors.csv`` format of :mod:`cre.io.csv_pair` (``sensor,x,y,z[,sigma]``).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cre.fem.mesh_data import MeshData
from cre.io.csv_pair import SENSOR_COLUMNS, number_field
from cre.plan.cavity import inside, wall_distance
from cre.study.plan import Exclusion
from cre.util import units

#: More candidates than this make the plan slow for nothing (a denser grid than
#: a microphone's own size); the message asks for a larger spacing.
MAX_CANDIDATES = 20_000


class CandidateError(ValueError):
    """Candidate positions that cannot be used; the message says why and what to change."""


@dataclass(frozen=True)
class Positions:
    """Named positions (m) with an optional noise level each.

    Attributes
    ----------
    names : tuple of str
    points : ndarray, shape (n, dim)
        m.
    sigma : ndarray, shape (n,), or None
        Noise level (standard deviation of the FRF) of each, in the FRFs' unit.
    source : str
        Where they came from, in words.
    """

    names: tuple[str, ...]
    points: np.ndarray
    sigma: np.ndarray | None = None
    source: str = ""

    def __len__(self) -> int:
        return len(self.names)

    def subset(self, index: Sequence[int]) -> Positions:
        index = np.asarray(index, dtype=int)
        return Positions(
            tuple(self.names[i] for i in index),
            self.points[index],
            None if self.sigma is None else self.sigma[index],
            self.source,
        )


def grid_candidates(
    mesh: MeshData, spacing: float, clearance: float, exclude: Sequence[Exclusion] = ()
) -> Positions:
    """Grid points in the air, ``clearance`` (m) from every wall, outside ``exclude``.

    The grid of step ``spacing`` (m) is centred in the bounding box shrunk by
    the clearance, so that a symmetric cavity gets a symmetric grid.

    Raises
    ------
    CandidateError
        If no point is left, or too many.
    """
    dim = mesh.dim
    lo = mesh.points[:, :dim].min(axis=0) + clearance
    hi = mesh.points[:, :dim].max(axis=0) - clearance
    if np.any(hi < lo):
        raise CandidateError(f"{mesh.source}: no room {clearance:g} m from the walls")
    axes = []
    for a, b in zip(lo, hi, strict=True):
        n = int(math.floor((b - a) / spacing + 1e-9))
        start = 0.5 * (a + b - n * spacing)
        axes.append(start + spacing * np.arange(n + 1))
    count = math.prod(len(x) for x in axes)
    if count > 20 * MAX_CANDIDATES:
        raise CandidateError(
            f"a grid of {spacing:g} m gives {count:,} points in the bounding "
            f"box; give [plan] spacing a larger value"
        )
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    keep = inside(mesh, grid)
    grid = grid[keep]
    if clearance > 0 and len(grid):
        grid = grid[np.isinf(wall_distance(mesh, grid, limit=clearance))]
    grid = grid[~excluded(mesh, grid, exclude)]
    if not len(grid):
        raise CandidateError(
            f"{mesh.source}: no grid point of spacing {spacing:g} m lies in the "
            f"air {clearance:g} m from every wall and outside the excluded "
            "regions; use a smaller [plan] spacing or clearance"
        )
    if len(grid) > MAX_CANDIDATES:
        raise CandidateError(
            f"a grid of {spacing:g} m gives {len(grid):,} candidate positions "
            f"(at most {MAX_CANDIDATES:,}); give [plan] spacing a larger "
            "value"
        )
    names = tuple(f"c{i + 1}" for i in range(len(grid)))
    text = f"grid of {spacing:g} m, {clearance:g} m from the walls"
    if exclude:
        text += ", outside " + "; ".join(e.describe() for e in exclude)
    return Positions(names, grid, None, text)


def excluded(mesh: MeshData, points: np.ndarray, exclude: Sequence[Exclusion]) -> np.ndarray:
    """Whether each point lies in one of the excluded regions."""
    out = np.zeros(len(points), dtype=bool)
    for e in exclude:
        if e.box is not None:
            lo, hi = (np.asarray(c)[: points.shape[1]] for c in e.box)
            out |= np.all((points >= lo) & (points <= hi), axis=1)
        else:
            facets = np.concatenate([mesh.patches[p] for p in e.patches])
            out |= np.isfinite(wall_distance(mesh, points, facets, limit=e.distance))
    return out


def read_positions(path: str | Path, dim: int, length_unit: str = "m") -> Positions:
    """Positions from a ``sensors.csv`` file (``sensor,x,y,z[,sigma]``).

    Parameters
    ----------
    path : str or Path
    dim : int
        Dimension of the model (2D positions must have z = 0).
    length_unit : str
        Unit of the coordinates.

    Raises
    ------
    CandidateError
        Naming the file, the line and the column.
    """
    path = Path(path)
    if not path.is_file():
        raise CandidateError(f"{path}: file not found")
    try:
        metres = units.length_factor(length_unit)
    except units.UnitError as exc:
        raise CandidateError(f"{path}: {exc}") from None
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise CandidateError(f"{path}: cannot read the file as text: {exc}") from None
    rows = csv.reader(text.splitlines())
    header = [h.strip().lower() for h in next(rows, [])]
    if header not in (list(SENSOR_COLUMNS), [*SENSOR_COLUMNS, "sigma"]):
        raise CandidateError(
            f"{path}, line 1: header {','.join(header) or '(empty)'!r} must "
            f"be {','.join(SENSOR_COLUMNS)}[,sigma]"
        )
    names, points, sigma = [], [], []
    for line, values in enumerate(rows, start=2):
        if not values or all(not v.strip() for v in values):
            continue
        if len(values) != len(header):
            raise CandidateError(
                f"{path}, line {line}: {len(values)} fields, the header has {len(header)}"
            )
        row = dict(zip(header, (v.strip() for v in values), strict=True))
        if not row["sensor"] or row["sensor"] in names:
            what = "empty name" if not row["sensor"] else f"sensor {row['sensor']!r} repeated"
            raise CandidateError(f"{path}, line {line}: {what}")
        names.append(row["sensor"])
        points.append([_number(path, line, c, row[c]) for c in "xyz"])
        if "sigma" in row:
            s = _number(path, line, "sigma", row["sigma"])
            if s <= 0:
                raise CandidateError(
                    f"{path}, line {line}, column 'sigma': must be > 0, got {row['sigma']!r}"
                )
            sigma.append(s)
    if not names:
        raise CandidateError(f"{path}: no positions")
    xyz = np.array(points) * metres
    if dim == 2:
        off = np.flatnonzero(np.abs(xyz[:, 2]) > 1e-9)
        if len(off):
            raise CandidateError(
                f"{path}: position {names[off[0]]!r} has z = {xyz[off[0], 2]:g} "
                "m; a 2D model's positions have z = 0"
            )
    return Positions(tuple(names), xyz[:, :dim], np.array(sigma) if sigma else None, str(path))


def file_candidates(
    mesh: MeshData, path: Path, length_unit: str = "m", exclude: Sequence[Exclusion] = ()
) -> Positions:
    """Feasible positions from a file, all of which must lie in the air.

    Raises
    ------
    CandidateError
        For a position outside the mesh, or when the exclusions leave none.
    """
    found = read_positions(path, mesh.dim, length_unit)
    outside = np.flatnonzero(~inside(mesh, found.points))
    if len(outside):
        i = outside[0]
        at = ", ".join(f"{x:.4g}" for x in found.points[i])
        raise CandidateError(
            f"{path}: position {found.names[i]!r} at ({at}) m lies outside the mesh {mesh.source!r}"
        )
    keep = np.flatnonzero(~excluded(mesh, found.points, exclude))
    if not len(keep):
        raise CandidateError(f"{path}: every position lies in an excluded region of [plan]")
    return found.subset(keep)


def _number(path: Path, line: int, column: str, text: str) -> float:
    return number_field(path, line, column, text, CandidateError)
