"""The study-file tables of effects beyond the materials: holes, sensor offsets
and the revision a study is.

.. code-block:: toml

    [[leak]]
    patch = "back"                # the wall it goes through
    position = [2.4, 0.8, 0.6]    # m, on the patch; or "spread" (a leak along seams)
    area = 0.0081                 # m², of one circular hole
    thickness = 0.001             # m, wall thickness at the hole (default 1 mm)
    name = "vent"                 # optional

    [sensor_offsets]              # m, added to the measured positions
    "7" = [0.01, 0.0, -0.005]

    [revision]                    # written by cre diagnose --revise
    number = 2
    of = "study.toml"
    added = "leak on back at (2.4, 0.8, 0.6) m"
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from cre.admittance.openings import Opening, position_problem
from cre.fem.mesh_check import MeshError, check_patch_names
from cre.fem.mesh_data import MeshData
from cre.study.schema import Document, Key, StudyError, Table, key_lines

__all__ = ["Revision", "read_leak", "read_revision", "read_sensor_offsets", "with_sensor_offsets"]

LEAK_KEYS = ("patch", "position", "area", "thickness", "name")


@dataclass(frozen=True)
class Revision:
    """Which revision of a model a study is (see ``cre diagnose --revise``).

    Attributes
    ----------
    number : int
        1 for the user's own study, then 2, 3, …
    of : str
        The study file it revises (relative to its folder).
    added : str
        What the revision added, in words.
    """

    number: int = 1
    of: str = ""
    added: str = ""


def _position(t: Table, dim: int) -> tuple[float, ...] | None:
    raw = t.raw("position", required=True)
    if raw == "spread":
        return None
    ok = isinstance(raw, list) and len(raw) == dim
    ok = ok and all(isinstance(x, int | float) and not isinstance(x, bool) for x in raw)
    if not ok or not all(math.isfinite(x) for x in raw):
        xyz = "[x, y, z]" if dim == 3 else "[x, y]"
        raise t.error(
            "position", f'must be a position {xyz} in m on the patch or "spread", got {raw!r}'
        )
    return tuple(float(x) for x in raw)


def read_leak(
    doc: Document, key: Key, value, mesh: MeshData, driven: Iterable[str], fitted: Iterable[str]
) -> Opening:
    """Validate one ``[[leak]]`` table: a hole through a wall that does not move.

    ``driven``: the patches of the excitation; ``fitted``: the materials'
    patches (a spread leak cannot share one).
    """
    t = doc.table(key, value, LEAK_KEYS)
    patch = t.string("patch", required=True)
    try:
        check_patch_names(mesh, [patch])
    except MeshError as exc:
        raise t.error("patch", str(exc)) from None
    if patch in set(driven):
        raise t.error(
            "patch",
            f"patch {patch!r} is driven by an [[excitation]]; a leak goes "
            "through a wall that does not move",
        )
    position = _position(t, mesh.dim)
    if position is None and patch in set(fitted):
        raise t.error(
            "position",
            f"a leak spread over patch {patch!r} cannot share it with a "
            "material whose admittance is fitted; give the hole a "
            "position",
        )
    area = t.positive("area", required=True, unit="m²")
    thickness = t.number("thickness", default=1e-3, low=0.0, unit="m")
    opening = Opening(patch, area, thickness, position, name=t.string("name", default=""))
    problem = position_problem(mesh, opening)
    if problem:
        raise t.error("position", problem)
    return opening


def read_sensor_offsets(doc: Document, value, dim: int) -> dict[str, tuple[float, ...]]:
    """``[sensor_offsets]``: sensor name -> offset (m) added to its measured position."""
    t = doc.table(("sensor_offsets",), value, tuple(value) if isinstance(value, dict) else ())
    out = {}
    for name, offset in t.data.items():
        ok = isinstance(offset, list) and len(offset) == dim
        ok = ok and all(isinstance(x, int | float) and not isinstance(x, bool) for x in offset)
        if not ok or not all(math.isfinite(x) for x in offset):
            xyz = "[dx, dy, dz]" if dim == 3 else "[dx, dy]"
            raise t.error(name, f"must be an offset {xyz} in m, got {offset!r}")
        out[str(name)] = tuple(float(x) for x in offset)
    return out


def read_revision(doc: Document, value) -> Revision:
    """``[revision]``: its number (≥ 1), the study it revises and what it added."""
    t = doc.table(("revision",), value, ("number", "of", "added"))
    number = t.raw("number", required=True)
    if isinstance(number, bool) or not isinstance(number, int) or number < 1:
        raise t.error("number", f"must be a whole number >= 1, got {number!r}")
    return Revision(number, t.string("of", default=""), t.string("added", default=""))


def with_sensor_offsets(path: Path, offsets: Mapping[str, tuple[float, ...]], data):
    """The measurements ``data`` with the sensors of ``offsets`` moved by them (m).

    Raises
    ------
    StudyError
        For an offset of a sensor the measurements do not have (with the line
        of ``path``, the study file).
    """
    if not offsets:
        return data
    positions = np.array(data.positions, dtype=float)
    for name, offset in offsets.items():
        if name not in data.sensors:
            line = key_lines(Path(path).read_text(encoding="utf-8")).get(("sensor_offsets", name))
            where = f"{path}, line {line}" if line else str(path)
            more = ", …" if len(data.sensors) > 12 else ""
            raise StudyError(
                f"{where}: [sensor_offsets] {name}: no sensor {name!r} in {data.source} (its "
                f"sensors: {', '.join(data.sensors[:12])}{more})"
            )
        positions[data.sensors.index(name), : len(offset)] += offset
    note = f"the positions of {len(offsets)} sensor(s) moved by the study's [sensor_offsets]"
    return replace(data, positions=positions, notes=(*data.notes, note))
