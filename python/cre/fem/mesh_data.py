"""The mesh as the Python layer hands it to the Rust core."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Nodes per cell for each (dimension, geometric order).
CELL_NODES = {(2, 1): 3, (2, 2): 6, (3, 1): 4, (3, 2): 10}


@dataclass
class MeshData:
    """A simplex mesh with named boundary patches.

    Node order inside cells follows meshio (VTK): vertices first, then the
    midside nodes of edges (0,1), (1,2), (2,0) for triangles and (0,1), (1,2),
    (0,2), (0,3), (1,3), (2,3) for tetrahedra.

    Parameters
    ----------
    points : ndarray, shape (n_nodes, dim)
        Node coordinates in metres, ``dim`` is 2 or 3.
    cells : ndarray of int64, shape (n_cells, k)
        Volume cells: triangles (k = 3, 6) in 2D, tetrahedra (k = 4, 10) in 3D.
    patches : dict of str to ndarray of int64, shape (n_facets, dim)
        Boundary facets of each named patch, given by their vertex nodes only
        (edges in 2D, triangles in 3D).
    volume_name : str or None
        Name of the physical group of the volume, if the file had one.
    source : str
        Where the mesh came from (a file path or a generator), used in errors.
    """

    points: np.ndarray
    cells: np.ndarray
    patches: dict[str, np.ndarray] = field(default_factory=dict)
    volume_name: str | None = None
    source: str = "<memory>"

    @property
    def dim(self) -> int:
        """Spatial dimension (2 or 3)."""
        return int(self.points.shape[1])

    @property
    def geometric_order(self) -> int:
        """1 for straight-sided cells, 2 for cells with midside nodes."""
        return 2 if self.cells.shape[1] == CELL_NODES[(self.dim, 2)] else 1

    @property
    def n_vertices_per_cell(self) -> int:
        """Vertices of one simplex: dim + 1."""
        return self.dim + 1
