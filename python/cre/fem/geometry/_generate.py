"""Meshing a gmsh model built in a temporary session, and naming its boundary."""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from cre.fem.mesh_data import MeshData
from cre.fem.mesh_io import gmsh_session, read_mesh

#: Tolerance (m) for matching faces to planes and boxes; OpenCASCADE pads
#: bounding boxes by about 1e-7 m, and every feature here is far larger.
GEOMETRY_TOL = 1e-4


def check_size(mesh_size: float, order: int) -> None:
    """Reject a mesh size or geometric order the generators cannot use."""
    try:
        size = float(mesh_size)
    except (TypeError, ValueError):
        size = math.nan
    if not (math.isfinite(size) and size > 0):
        raise ValueError(f"mesh_size must be a positive length in metres, got {mesh_size!r}")
    if order not in (1, 2):
        raise ValueError(f"order must be 1 (straight cells) or 2 (midside nodes), got {order!r}")


def generate(
    build: Callable[[object], None], *, dim: int, mesh_size: float, order: int, source: str
) -> MeshData:
    """Build a model with ``build(gmsh)``, mesh it uniformly and read it back.

    Parameters
    ----------
    build : callable
        Called with the ``gmsh`` module on a fresh model; creates the geometry,
        synchronizes it and defines the named physical groups.
    dim : int
        Dimension of the volume, 2 or 3.
    mesh_size : float
        Target element size (m), the same everywhere.
    order : int
        Geometric order, 1 or 2. Midside nodes are put at edge midpoints, which
        is exact for these polygonal geometries.
    source : str
        Becomes ``MeshData.source``.

    Returns
    -------
    MeshData
        Checked mesh.
    """
    check_size(mesh_size, order)
    options = {
        # A uniform size: only MeshSizeMax acts, nothing refines near points or curvature.
        "Mesh.MeshSizeMax": float(mesh_size),
        "Mesh.MeshSizeMin": 0.0,
        "Mesh.MeshSizeFromPoints": 0,
        "Mesh.MeshSizeFromCurvature": 0,
        "Mesh.MeshSizeExtendFromBoundary": 0,
        "Mesh.SecondOrderLinear": 1,
        "Mesh.MshFileVersion": 4.1,
        "Mesh.Binary": 1,
        "Mesh.SaveAll": 0,
    }
    with gmsh_session(options) as gmsh, tempfile.TemporaryDirectory() as tmp:
        build(gmsh)
        gmsh.model.mesh.generate(dim)
        if order == 2:
            gmsh.model.mesh.setOrder(2)
        path = Path(tmp) / "mesh.msh"
        gmsh.write(str(path))
        mesh = read_mesh(path)
    mesh.source = source
    return mesh


def bounding_box(gmsh, dim: int, tag: int) -> np.ndarray:
    """Bounding box of an entity as [[xmin, ymin, zmin], [xmax, ymax, zmax]] (m)."""
    return np.reshape(gmsh.model.getBoundingBox(dim, tag), (2, 3))


def add_named_groups(gmsh, dim: int, names: dict[int, str]) -> None:
    """One physical group per distinct name, holding the entities given that name."""
    by_name: dict[str, list[int]] = {}
    for tag, name in names.items():
        by_name.setdefault(name, []).append(tag)
    for name, tags in by_name.items():
        gmsh.model.addPhysicalGroup(dim, sorted(tags), name=name)
