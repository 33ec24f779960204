"""Boxes, ducts and rectangles with one patch per face."""

from __future__ import annotations

import numpy as np

from cre.fem.geometry._generate import add_named_groups, bounding_box, generate
from cre.fem.mesh_data import MeshData


def _name_axis_faces(gmsh, dim: int, lengths: tuple[float, ...]) -> None:
    """Name each boundary entity ``x0``, ``x1``, ``y0``... after the plane it lies in."""
    names = {}
    for _, tag in gmsh.model.getEntities(dim - 1):
        # OpenCASCADE pads bounding boxes by its tolerance: compare centres, not bounds.
        low, high = bounding_box(gmsh, dim - 1, tag)[:, :dim]
        axis = int(np.argmin(high - low))
        side = "0" if low[axis] + high[axis] < lengths[axis] else "1"
        names[tag] = "xyz"[axis] + side
    add_named_groups(gmsh, dim - 1, names)
    gmsh.model.addPhysicalGroup(dim, [1], name="air")


def box(
    lx: float = 1.0,
    ly: float = 0.8,
    lz: float = 0.6,
    mesh_size: float = 0.1,
    order: int = 1,
) -> MeshData:
    """Tetrahedral mesh of the box [0, lx] × [0, ly] × [0, lz].

    Parameters
    ----------
    lx, ly, lz : float
        Edge lengths (m).
    mesh_size : float
        Element size (m).
    order : int
        Geometric order, 1 (tetra) or 2 (tetra10).

    Returns
    -------
    MeshData
        Volume ``air``; patches ``x0``, ``x1``, ``y0``, ``y1``, ``z0``, ``z1``,
        the faces at x = 0, x = lx, y = 0, and so on.
    """

    def build(gmsh):
        gmsh.model.occ.addBox(0.0, 0.0, 0.0, lx, ly, lz)
        gmsh.model.occ.synchronize()
        _name_axis_faces(gmsh, 3, (lx, ly, lz))

    source = (
        f"cre.fem.geometry.box(lx={lx}, ly={ly}, lz={lz}, mesh_size={mesh_size}, order={order})"
    )
    return generate(build, dim=3, mesh_size=mesh_size, order=order, source=source)


def duct(
    length: float = 1.0,
    width: float = 0.1,
    height: float = 0.1,
    mesh_size: float = 0.05,
    order: int = 1,
) -> MeshData:
    """A rectangular duct along x: :func:`box` with lengths (length, width, height).

    The piston is patch ``x0`` (x = 0), the termination patch ``x1`` (x = length).
    """
    mesh = box(length, width, height, mesh_size=mesh_size, order=order)
    mesh.source = (
        f"cre.fem.geometry.duct(length={length}, width={width}, height={height}, "
        f"mesh_size={mesh_size}, order={order})"
    )
    return mesh


def rectangle(
    lx: float = 1.0, ly: float = 0.1, mesh_size: float = 0.05, order: int = 1
) -> MeshData:
    """Triangle mesh of the rectangle [0, lx] × [0, ly] (a 2D duct along x).

    Parameters
    ----------
    lx, ly : float
        Side lengths (m).
    mesh_size : float
        Element size (m).
    order : int
        Geometric order, 1 (triangle) or 2 (triangle6).

    Returns
    -------
    MeshData
        Volume ``air``; patches ``x0``, ``x1``, ``y0``, ``y1`` (edges at x = 0,
        x = lx, y = 0, y = ly).
    """

    def build(gmsh):
        gmsh.model.occ.addRectangle(0.0, 0.0, 0.0, lx, ly)
        gmsh.model.occ.synchronize()
        _name_axis_faces(gmsh, 2, (lx, ly))

    source = f"cre.fem.geometry.rectangle(lx={lx}, ly={ly}, mesh_size={mesh_size}, order={order})"
    return generate(build, dim=2, mesh_size=mesh_size, order=order, source=source)
