"""Checks that a mesh is fit for the finite-element core, with errors in the user's words.

Every message starts with ``mesh.source`` (the file or the generator) and says
what is wrong and where, so that a user can find the problem in Gmsh.

Orientation: Gmsh writes cells of either orientation (it depends on how the
geometry was built), and the sign of a simplex is only a matter of node order.
Cells with a negative signed volume are therefore reoriented in place by
swapping vertices 1 and 2 (and the matching midside nodes); only cells whose
volume is zero or tiny compared with the mean are an error, since no node order
can repair them.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

import numpy as np

from cre.fem.mesh_data import CELL_NODES, MeshData

#: How many offending cells, nodes or facets a message lists.
N_SHOWN = 5

#: New node order that swaps vertices 1 and 2 of a cell, keyed by nodes per cell.
#: Midside nodes follow meshio (VTK) order: triangles (01, 12, 20), tetrahedra
#: (01, 12, 02, 03, 13, 23); swapping 1 and 2 exchanges edges 01<->02 and 13<->23.
REORIENT = {
    3: [0, 2, 1],
    6: [0, 2, 1, 5, 4, 3],
    4: [0, 2, 1, 3],
    10: [0, 2, 1, 3, 6, 5, 4, 7, 9, 8],
}

#: Vertex-only facets of a simplex (edges of a triangle, faces of a tetrahedron).
SIMPLEX_FACETS = {
    2: [[0, 1], [1, 2], [2, 0]],
    3: [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]],
}


class MeshError(ValueError):
    """A mesh that cannot be used; the message names the source and the problem."""


def _first(indices: np.ndarray) -> str:
    """The first few indices of a list, for a message."""
    shown = ", ".join(str(int(i)) for i in indices[:N_SHOWN])
    return shown + (", ..." if len(indices) > N_SHOWN else "")


def _where(points: np.ndarray) -> str:
    """Coordinates (m) of the first few places, for a message."""
    rows = ["(" + ", ".join(f"{x:.4g}" for x in p) + ")" for p in points[:N_SHOWN]]
    return "; ".join(rows) + ("; ..." if len(points) > N_SHOWN else "")


def signed_volumes(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Signed volume (3D, m³) or area (2D, m²) of each cell from its vertices.

    Parameters
    ----------
    points : ndarray, shape (n_nodes, dim)
        Node coordinates in metres.
    cells : ndarray of int, shape (n_cells, k)
        Cells; only the first ``dim + 1`` (vertex) columns are used.

    Returns
    -------
    ndarray, shape (n_cells,)
        Positive for counter-clockwise triangles and right-handed tetrahedra.
    """
    dim = points.shape[1]
    vertices = points[cells[:, : dim + 1]]
    edges = vertices[:, 1:] - vertices[:, :1]
    return np.linalg.det(edges) / (2.0 if dim == 2 else 6.0)


def boundary_facets(cells: np.ndarray, dim: int) -> np.ndarray:
    """Facets that belong to exactly one cell, with sorted vertex indices.

    Parameters
    ----------
    cells : ndarray of int, shape (n_cells, k)
        Volume cells (vertices first).
    dim : int
        Spatial dimension, 2 or 3.

    Returns
    -------
    ndarray of int64, shape (n_boundary, dim)
        Rows sorted in lexicographic order.
    """
    local = np.asarray(SIMPLEX_FACETS[dim])
    facets = np.sort(cells[:, local].reshape(-1, dim), axis=1)
    unique, counts = np.unique(facets, axis=0, return_counts=True)
    return unique[counts == 1]


def _row_keys(rows: np.ndarray) -> np.ndarray:
    """One hashable scalar per row, so that rows can be compared with np.isin."""
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    return rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()


def _check_arrays(mesh: MeshData) -> None:
    src, points, cells = mesh.source, mesh.points, mesh.cells
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise MeshError(f"{src}: points must have shape (n, 2) or (n, 3), got {points.shape}")
    if not np.all(np.isfinite(points)):
        bad = np.flatnonzero(~np.all(np.isfinite(points), axis=1))
        raise MeshError(
            f"{src}: {len(bad)} nodes have non-finite coordinates (nodes {_first(bad)})"
        )
    dim = points.shape[1]
    allowed = {k for (d, _), k in CELL_NODES.items() if d == dim}
    if cells.ndim != 2 or cells.shape[1] not in allowed or len(cells) == 0:
        kinds = "triangles of 3 or 6 nodes" if dim == 2 else "tetrahedra of 4 or 10 nodes"
        raise MeshError(
            f"{src}: a {dim}D mesh needs volume cells that are {kinds}; "
            f"got a cell array of shape {cells.shape}"
        )
    if not np.issubdtype(cells.dtype, np.integer):
        raise MeshError(f"{src}: cells must hold integer node indices, got {cells.dtype}")
    out = np.flatnonzero(np.any((cells < 0) | (cells >= len(points)), axis=1))
    if len(out):
        raise MeshError(
            f"{src}: {len(out)} cells refer to nodes that do not exist "
            f"(there are {len(points)} nodes); first cells: {_first(out)}"
        )


def _check_volumes(mesh: MeshData, volume_rtol: float) -> None:
    volumes = signed_volumes(mesh.points, mesh.cells)
    size = np.abs(volumes)
    flat = np.flatnonzero(size <= volume_rtol * size.mean())
    if len(flat):
        what = "volume" if mesh.dim == 3 else "area"
        centroids = mesh.points[mesh.cells[flat, : mesh.dim + 1]].mean(axis=1)
        raise MeshError(
            f"{mesh.source}: {len(flat)} of {len(volumes)} cells have zero or near-zero {what} "
            f"(below {volume_rtol:g} times the mean); first cells {_first(flat)} "
            f"with centroids at {_where(centroids)} m"
        )
    inverted = volumes < 0
    if np.any(inverted):
        cells = mesh.cells.copy()
        cells[inverted] = cells[inverted][:, REORIENT[cells.shape[1]]]
        mesh.cells = cells


def _check_patches(mesh: MeshData) -> None:
    src, dim, n_nodes = mesh.source, mesh.dim, len(mesh.points)
    boundary = None
    for name, facets in mesh.patches.items():
        facets = np.asarray(facets)
        if facets.size == 0:
            raise MeshError(
                f"{src}: patch '{name}' has no facets; a patch must cover at least one "
                f"{'edge' if dim == 2 else 'face'} of the boundary"
            )
        if facets.ndim != 2 or facets.shape[1] != dim:
            raise MeshError(
                f"{src}: patch '{name}' must list facets by their {dim} vertex nodes, "
                f"got an array of shape {facets.shape}"
            )
        outside = np.flatnonzero(np.any((facets < 0) | (facets >= n_nodes), axis=1))
        if len(outside):
            raise MeshError(
                f"{src}: patch '{name}': {len(outside)} of {len(facets)} facets use nodes that "
                f"belong to no volume cell, so they are not on the boundary of the volume mesh "
                f"(first facets: {_first(outside)})"
            )
        if boundary is None:
            boundary = _row_keys(boundary_facets(mesh.cells, dim))
        inside = np.flatnonzero(~np.isin(_row_keys(np.sort(facets, axis=1)), boundary))
        if len(inside):
            centroids = mesh.points[facets[inside]].mean(axis=1)
            raise MeshError(
                f"{src}: patch '{name}': {len(inside)} of {len(facets)} facets are not on the "
                f"boundary of the volume mesh (first facets {_first(inside)} with centroids "
                f"at {_where(centroids)} m)"
            )


def check_mesh(mesh: MeshData, *, volume_rtol: float = 1e-10) -> None:
    """Check a mesh and raise :class:`MeshError` on the first problem found.

    Checks array shapes, finite coordinates, node indices, nodes used by no cell,
    zero-volume cells, and that every patch is non-empty and lies on the boundary
    of the volume mesh. Cells of negative orientation are not an error: they are
    reoriented in place (``mesh.cells`` is replaced by a corrected copy).

    Parameters
    ----------
    mesh : MeshData
        The mesh; ``mesh.source`` is named in every message.
    volume_rtol : float, optional
        A cell whose volume (area in 2D) is at most ``volume_rtol`` times the
        mean cell volume counts as degenerate.

    Raises
    ------
    MeshError
        If the mesh cannot be used.
    """
    _check_arrays(mesh)
    used = np.bincount(mesh.cells.ravel(), minlength=len(mesh.points)) > 0
    unused = np.flatnonzero(~used)
    if len(unused):
        raise MeshError(
            f"{mesh.source}: {len(unused)} of {len(mesh.points)} nodes are used by no cell "
            f"(first nodes: {_first(unused)}); remove them or renumber the mesh"
        )
    _check_volumes(mesh, volume_rtol)
    _check_patches(mesh)


def check_patch_names(mesh: MeshData, names: Iterable[str]) -> None:
    """Check that every name is a patch of the mesh.

    Parameters
    ----------
    mesh : MeshData
        The mesh whose patches are known.
    names : iterable of str
        Patch names the user asked for (a vibrating patch, absorbing patches...).

    Raises
    ------
    MeshError
        Naming each unknown patch, the closest known name if there is one, and
        the list of known patches.
    """
    known = list(mesh.patches)
    unknown = [name for name in names if name not in mesh.patches]
    if not unknown:
        return
    if not known:
        raise MeshError(
            f"{mesh.source}: unknown patch {', '.join(map(repr, unknown))}: the mesh has no "
            "named patches (give boundary faces a physical group name in Gmsh)"
        )
    parts = []
    for name in unknown:
        close = difflib.get_close_matches(name, known, n=1)
        parts.append(f"'{name}'" + (f" (did you mean '{close[0]}'?)" if close else ""))
    raise MeshError(
        f"{mesh.source}: unknown patch {', '.join(parts)}; known patches: {', '.join(known)}"
    )
