"""The car cabin of the paper: its 2D side section and a 3D cabin with a driver's seat.

Axes: x runs from the firewall (x = 0) to the rear of the cabin (x = 2.6 m), z is
vertical (the floor is at z = 0.1 m) and, in 3D, y runs across the car from the
left side (y = 0) to the right side (y = ``CABIN_WIDTH``). The occupants face
the dashboard, towards -x, so their left is at small y. The driver sits on the
left (left-hand drive).

The 2D section lies in the (x, y) plane with the section's height as y.
"""

from __future__ import annotations

import numpy as np

from cre.fem.geometry._generate import GEOMETRY_TOL, add_named_groups, bounding_box, generate
from cre.fem.mesh_data import MeshData

#: Vertices (x, height) in metres of the cabin side section, counter-clockwise,
#: each with the name of the segment from it to the next vertex.
CABIN_SECTION = (
    ((0.0, 0.1), "floor"),
    ((2.6, 0.1), "rear"),
    ((2.6, 0.65), "rear_shelf"),
    ((2.2, 0.7), "rear_window"),
    ((1.9, 1.15), "roof"),
    ((0.95, 1.2), "windshield"),
    ((0.3, 0.8), "dashboard"),
    ((0.0, 0.65), "firewall"),
)

#: Inner width of the 3D cabin, from side_left to side_right (m).
CABIN_WIDTH = 1.4
#: Driver's seat blocks as ((xmin, ymin, zmin), (xmax, ymax, zmax)) in metres.
#: Both stand on the floor; the backrest is behind the cushion (larger x).
SEAT_CUSHION = ((1.00, 0.15, 0.10), (1.50, 0.65, 0.40))
SEAT_BACKREST = ((1.50, 0.15, 0.10), (1.65, 0.65, 0.95))
#: Centre of the driver's head at ear height (m): above the cushion, in front of
#: the backrest, 0.18 m below the roof.
DRIVER_EAR = (1.40, 0.40, 1.00)


def _section_loop(gmsh, to_3d) -> tuple[int, dict[int, str]]:
    """Closed curve loop of the section; returns its tag and the name of each line."""
    occ = gmsh.model.occ
    points = [occ.addPoint(*to_3d(x, h)) for (x, h), _ in CABIN_SECTION]
    lines = {}
    for i, (_, name) in enumerate(CABIN_SECTION):
        lines[occ.addLine(points[i], points[(i + 1) % len(points)])] = name
    return occ.addCurveLoop(list(lines)), lines


def cabin_2d(mesh_size: float = 0.05, order: int = 1) -> MeshData:
    """Triangle mesh of the paper's 2D car-cabin side section.

    Parameters
    ----------
    mesh_size : float
        Element size (m).
    order : int
        Geometric order, 1 (triangle) or 2 (triangle6).

    Returns
    -------
    MeshData
        Volume ``cabin``; one patch per segment of :data:`CABIN_SECTION`
        (``floor``, ``rear``, ``rear_shelf``, ``rear_window``, ``roof``,
        ``windshield``, ``dashboard``, ``firewall``).
    """

    def build(gmsh):
        loop, lines = _section_loop(gmsh, lambda x, h: (x, h, 0.0))
        surface = gmsh.model.occ.addPlaneSurface([loop])
        gmsh.model.occ.synchronize()
        add_named_groups(gmsh, 1, lines)
        gmsh.model.addPhysicalGroup(2, [surface], name="cabin")

    source = f"cre.fem.geometry.cabin_2d(mesh_size={mesh_size}, order={order})"
    return generate(build, dim=2, mesh_size=mesh_size, order=order, source=source)


def _inside(box_min, box_max, low, high, tol) -> bool:
    return bool(np.all(low >= np.subtract(box_min, tol)) and np.all(high <= np.add(box_max, tol)))


def _name_cabin_face(low: np.ndarray, high: np.ndarray) -> str:
    """Patch name of a boundary face of the 3D cabin, from its bounding box (m)."""
    tol = GEOMETRY_TOL
    if high[1] < tol:
        return "side_left"
    if low[1] > CABIN_WIDTH - tol:
        return "side_right"
    for name, (box_min, box_max) in (
        ("seat_cushion", SEAT_CUSHION),
        ("seat_backrest", SEAT_BACKREST),
    ):
        if _inside(box_min, box_max, low, high, tol):
            return name
    # A wall of the extruded section spans the width; match its (x, z) extent
    # with the segment it was extruded from.
    for i, ((x0, h0), name) in enumerate(CABIN_SECTION):
        x1, h1 = CABIN_SECTION[(i + 1) % len(CABIN_SECTION)][0]
        segment = np.array([[min(x0, x1), min(h0, h1)], [max(x0, x1), max(h0, h1)]])
        if np.allclose(segment, [low[[0, 2]], high[[0, 2]]], atol=tol):
            return name
    raise RuntimeError(f"cabin_3d: cannot name the boundary face spanning {low} to {high}")


def cabin_3d(mesh_size: float = 0.1, order: int = 1) -> MeshData:
    """Tetrahedral mesh of a simplified car cabin with the driver's seat.

    The cabin is the side section :data:`CABIN_SECTION` (x, z) extruded over the
    width :data:`CABIN_WIDTH` (y, 1.4 m). The driver's seat, a cushion block
    :data:`SEAT_CUSHION` (0.5 × 0.5 × 0.3 m) and a backrest block
    :data:`SEAT_BACKREST` (0.15 × 0.5 × 0.85 m) standing on the floor on the
    left, is cut out of the air. Air volume: 3.180 m³ - 0.139 m³ = 3.041 m³.

    Parameters
    ----------
    mesh_size : float
        Element size (m); see the table below for what it gives.
    order : int
        Geometric order, 1 (tetra) or 2 (tetra10).

    Returns
    -------
    MeshData
        Volume ``cabin``; patches ``floor``, ``rear``, ``rear_shelf``,
        ``rear_window``, ``roof``, ``windshield``, ``dashboard``, ``firewall``
        (the walls of the section), ``side_left`` (y = 0), ``side_right``
        (y = 1.4 m), ``seat_cushion`` and ``seat_backrest``.

    Notes
    -----
    Measured sizes (linear mesh; P2 unknowns = vertices + edges = nodes of the
    ``order=2`` mesh; wall time of one call with ``order=1``, one thread):

    =========  ========  =======  ===========  ========
    mesh_size  vertices  tetra    P2 unknowns  time (s)
    =========  ========  =======  ===========  ========
    0.105      3 081     13 243   21 213       0.3
    0.072      8 173     39 131   59 157       1.0
    0.052      19 525    100 257  146 117      2.6
    =========  ========  =======  ===========  ========
    """

    def build(gmsh):
        occ = gmsh.model.occ
        loop, _ = _section_loop(gmsh, lambda x, h: (x, 0.0, h))
        section = occ.addPlaneSurface([loop])
        extruded = occ.extrude([(2, section)], 0.0, CABIN_WIDTH, 0.0)
        air = [dt for dt in extruded if dt[0] == 3]
        seat = [
            (3, occ.addBox(*lo, *np.subtract(hi, lo))) for lo, hi in (SEAT_CUSHION, SEAT_BACKREST)
        ]
        (volume,), _ = occ.cut(air, seat)
        occ.synchronize()
        faces = gmsh.model.getBoundary([volume], oriented=False)
        names = {tag: _name_cabin_face(*bounding_box(gmsh, 2, tag)) for _, tag in faces}
        add_named_groups(gmsh, 2, names)
        gmsh.model.addPhysicalGroup(3, [volume[1]], name="cabin")

    source = f"cre.fem.geometry.cabin_3d(mesh_size={mesh_size}, order={order})"
    return generate(build, dim=3, mesh_size=mesh_size, order=order, source=source)
