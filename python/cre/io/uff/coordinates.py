"""Node coordinates of a Universal File (datasets 15 and 2411), in metres, global axes.

Each file's coordinates are in its own length unit: the one of its dataset
164, else the ``length_unit`` given by the caller (the study's
``[measurements] length_unit``), else metres (said in a note, and warned
about when the sensors span more than 50 m, which looks like millimetres).

A node defined in a coordinate system other than the global one (its
``def_cs`` field) is moved to global axes with that system: dataset 18
(origin, a point on the +x axis and a point in the +xz half-plane, given in
its reference system, which may itself be local) or dataset 2420 (rows 1-3 of
its matrix are the local axes in global coordinates, row 4 the origin).
Cylindrical and spherical systems are refused, as are systems that a node
names but no dataset defines.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cre.io.measurements import MeasurementError
from cre.io.uff.files import Dataset
from cre.io.uff.functions import unit_system
from cre.util import units

#: Sensors spanning more than this (m) in a file without units look like millimetres.
PLAUSIBLE_EXTENT = 50.0
#: Coordinate system types of datasets 18 and 2420.
CS_TYPES = {0: "cartesian", 1: "cylindrical", 2: "spherical"}


@dataclass(frozen=True)
class Frame:
    """A cartesian coordinate system: global = origin + local @ axes (file length units)."""

    origin: np.ndarray
    axes: np.ndarray  # rows: the local unit axes in global coordinates


@dataclass(eq=False)
class NodeTable:
    """The nodes and coordinate systems of one file, in its length unit."""

    path: Path
    metres_per_unit: float
    unit_text: str
    conflict: str = ""  # a length_unit that disagrees with dataset 164, said when a node is used
    nodes: dict[int, tuple[np.ndarray, int, Dataset]] = field(default_factory=dict)
    systems: dict[int, tuple[str, object, Dataset]] = field(default_factory=dict)

    def position(self, label: int) -> np.ndarray:
        """Global position of a node, m."""
        if self.conflict:
            raise MeasurementError(self.conflict)
        xyz, cs, dataset = self.nodes[label]
        return self._to_global(label, xyz, cs, dataset, ()) * self.metres_per_unit

    def _frame(self, label: int, cs: int, dataset: Dataset, seen: tuple) -> Frame:
        if cs not in self.systems:
            raise MeasurementError(
                f"{dataset.where}: node {label} is defined in coordinate system {cs}, which no "
                f"dataset 18 or 2420 of {self.path} defines"
            )
        if cs in seen:
            raise MeasurementError(
                f"{self.systems[cs][2].where}: coordinate system {cs} is defined through itself"
            )
        kind, spec, where = self.systems[cs]
        if kind != "cartesian":
            raise MeasurementError(
                f"{where.where}: node {label} is defined in coordinate system {cs}, which is "
                f"{kind}; cre reads nodes in cartesian systems only (export global coordinates)"
            )
        if isinstance(spec, Frame):
            return spec
        ref, origin, x_point, xz_point = spec  # dataset 18: three points in system ref
        o, px, pxz = (
            self._to_global(label, p, ref, where, (*seen, cs)) for p in (origin, x_point, xz_point)
        )
        ex = px - o
        ez = (pxz - o) - np.dot(pxz - o, ex) / np.dot(ex, ex) * ex
        if np.linalg.norm(ex) == 0 or np.linalg.norm(ez) <= 1e-9 * np.linalg.norm(ex):
            raise MeasurementError(
                f"{where.where}: coordinate system {cs}: its origin, +x point and +xz point "
                "do not span a plane"
            )
        ex, ez = ex / np.linalg.norm(ex), ez / np.linalg.norm(ez)
        return Frame(o, np.array([ex, np.cross(ez, ex), ez]))

    def _to_global(self, label, xyz, cs: int, dataset: Dataset, seen: tuple) -> np.ndarray:
        xyz = np.asarray(xyz, dtype=float)
        if cs == 0:
            return xyz
        frame = self._frame(label, cs, dataset, seen)
        return frame.origin + xyz @ frame.axes


def read_nodes(sets: list[Dataset], path: Path, length_unit: str | None) -> NodeTable:
    """The nodes and coordinate systems of a file's datasets 15, 2411, 18 and 2420.

    Parameters
    ----------
    sets : list of Dataset
        Every dataset of the file.
    path : Path
        The file, for messages.
    length_unit : str, optional
        Unit of the coordinates when the file has no dataset 164 (e.g.
        ``"mm"``); with a dataset 164 it must agree with it.
    """
    system = unit_system(sets)
    conflict = ""
    if system.given:
        metres, text = 1.0 / system.length, f"dataset 164 ({system.description or 'units'})"
        if length_unit is not None:
            given = _length_factor(path, length_unit)
            if not np.isclose(given, metres, rtol=1e-9, atol=0):
                conflict = (
                    f"{path}: length_unit = {length_unit!r} conflicts with the file's dataset 164 "
                    f"({metres:g} m per unit); the file's own units win: remove length_unit"
                )
    elif length_unit is not None:
        metres, text = _length_factor(path, length_unit), f"length_unit = {length_unit!r}"
    else:
        metres, text = 1.0, ""
    table = NodeTable(path, metres, text, conflict)
    for s in sets:
        if s.type in (15, 2411):
            _add_nodes(table, s)
        elif s.type == 18:
            _add_systems_18(table, s)
        elif s.type == 2420:
            _add_systems_2420(table, s)
    return table


def _length_factor(path: Path, label: str) -> float:
    try:
        return units.length_factor(label)
    except units.UnitError as exc:
        raise MeasurementError(f"{path}: length_unit {exc}") from None


def _integers(s: Dataset, values, what: str) -> list[int]:
    array = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(array) & (array == np.round(array)) & (array >= 0)):
        raise MeasurementError(f"{s.where}: {what} must be whole numbers >= 0 (malformed?)")
    return [int(v) for v in array]


def _add_nodes(table: NodeTable, s: Dataset) -> None:
    f = s.fields
    columns = [f.get(k, ()) for k in ("node_nums", "def_cs", "x", "y", "z")]
    if len({len(c) for c in columns}) != 1:
        raise MeasurementError(
            f"{s.where}: node records of unequal length (malformed or truncated)"
        )
    labels = _integers(s, columns[0], "node labels")
    systems = _integers(s, columns[1], "coordinate system numbers")
    xyz = np.column_stack([np.asarray(c, dtype=float) for c in columns[2:]])
    if not np.all(np.isfinite(xyz)):
        raise MeasurementError(f"{s.where}: a node coordinate is not a finite number")
    for label, cs, position in zip(labels, systems, xyz, strict=True):
        table.nodes[label] = (position, cs, s)


def _add_systems_18(table: NodeTable, s: Dataset) -> None:
    f = s.fields
    numbers = _integers(s, f.get("cs_num", ()), "coordinate system numbers")
    kinds = _integers(s, f.get("cs_type", ()), "coordinate system types")
    refs = _integers(s, f.get("ref_cs_num", ()), "reference systems")
    methods = _integers(s, f.get("method", ()), "methods of definition")
    points = [
        np.atleast_2d(np.asarray(f.get(k, ()), dtype=float))
        for k in ("ref_o", "x_point", "xz_point")
    ]
    if len({len(numbers), len(kinds), len(refs), len(methods), *(len(p) for p in points)}) != 1:
        raise MeasurementError(f"{s.where}: records of unequal length (malformed or truncated)")
    for k, cs in enumerate(numbers):
        if methods[k] != 1:
            kind = f"defined by method {methods[k]} (cre reads method 1: origin, +x, +xz)"
        else:
            kind = CS_TYPES.get(kinds[k], f"of type {kinds[k]}")
        spec = (refs[k], points[0][k], points[1][k], points[2][k])
        table.systems[cs] = (kind, spec, s)


def _add_systems_2420(table: NodeTable, s: Dataset) -> None:
    f = s.fields
    labels, kinds = f.get("CS_sys_labels", ()), f.get("CS_types", ())
    matrices = f.get("CS_matrices", ())
    if not (len(labels) == len(kinds) == len(matrices)):
        raise MeasurementError(f"{s.where}: records of unequal length (malformed or truncated)")
    for label, kind, matrix in zip(labels, kinds, matrices, strict=True):
        matrix = np.asarray(matrix, dtype=float)
        if matrix.shape != (4, 3) or not np.all(np.isfinite(matrix)):
            raise MeasurementError(f"{s.where}: coordinate system {label}: malformed matrix")
        axes = matrix[:3]
        if not np.allclose(axes @ axes.T, np.eye(3), atol=1e-6):
            raise MeasurementError(
                f"{s.where}: coordinate system {label}: rows 1-3 of its matrix are not "
                "orthonormal axes"
            )
        name = CS_TYPES.get(int(kind), f"of type {kind}")
        table.systems[int(label)] = (name, Frame(matrix[3], axes), s)


def sensor_positions(
    tables: list[NodeTable], labels: list[int], where_used: dict[int, str]
) -> tuple[np.ndarray, list[str], list[str]]:
    """Positions (m) of the sensor nodes, the later tables winning, and notes and warnings.

    Parameters
    ----------
    tables : list of NodeTable
        Node tables of the files, in order of precedence (last wins).
    labels : list of int
        Sensor node labels.
    where_used : dict
        Node label -> where it is used, for the message of a node without coordinates.

    Returns
    -------
    positions : ndarray, shape (n, 3)
    notes : list of str
        What was assumed about units.
    suspicious : list of str
        Warnings of coordinates that look like millimetres.
    """
    positions, used = [], []
    for label in labels:
        table = next((t for t in reversed(tables) if label in t.nodes), None)
        if table is None:
            places = " or ".join(str(t.path) for t in tables)
            raise MeasurementError(
                f"{where_used[label]} has no coordinates: no dataset 15 or 2411 in {places} "
                f"lists node {label}"
            )
        positions.append(table.position(label))
        used.append(table)
    positions = np.array(positions).reshape(-1, 3)
    notes, suspicious = [], []
    for table in dict.fromkeys(used):
        if table.unit_text:
            continue
        mine = positions[[t is table for t in used]]
        extent = float(np.ptp(mine, axis=0).max()) if len(mine) else 0.0
        if extent > PLAUSIBLE_EXTENT:
            suspicious.append(
                f"{table.path}: no dataset 164 gives the length unit and the sensors span "
                f"{extent:g} m when taken as metres; if the coordinates are in mm, set "
                '[measurements] length_unit = "mm"'
            )
        else:
            notes.append(f"{table.path}: no dataset 164: node coordinates taken as metres")
    return positions, notes, suspicious
