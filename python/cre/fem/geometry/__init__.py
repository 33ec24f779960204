"""Built-in parametric geometries, meshed with gmsh.

Every generator returns a checked :class:`cre.fem.mesh_data.MeshData` with named
patches; ``mesh_size`` (m) sets a uniform element size and ``order`` the
geometric order (1: straight cells, 2: cells with midside nodes). Meshing is
quiet, single-threaded and seeded, so the same arguments give the same mesh.
"""

from cre.fem.geometry.cabin import (
    CABIN_SECTION,
    CABIN_WIDTH,
    SEAT_BACKREST,
    SEAT_CUSHION,
    cabin_2d,
    cabin_3d,
)
from cre.fem.geometry.microphones import cabin_3d_microphones, clearance_3d, driver_ear
from cre.fem.geometry.simple import box, duct, rectangle

__all__ = [
    "CABIN_SECTION",
    "CABIN_WIDTH",
    "SEAT_BACKREST",
    "SEAT_CUSHION",
    "box",
    "cabin_2d",
    "cabin_3d",
    "cabin_3d_microphones",
    "clearance_3d",
    "driver_ear",
    "duct",
    "rectangle",
]
