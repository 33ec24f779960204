"""Where a point lies in the cavity: inside the air or not, and how far from the walls.

Both work on the mesh's straight simplices (a curved P2 mesh is taken by its
vertices; its midside nodes move walls by far less than any clearance one
would ask of a microphone). Point location searches the cells whose
centroids lie within the largest cell radius of the point, which always
includes the cell that holds it; wall distances are exact point-to-facet
distances to the facets a k-d tree finds near the point.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from cre.fem.mesh_check import SIMPLEX_FACETS
from cre.fem.mesh_data import MeshData

#: Relative tolerance of the barycentric test of point location.
_INSIDE_TOL = 1e-9


def boundary_facets(mesh: MeshData) -> np.ndarray:
    """The facets of the volume that belong to one cell only, by their vertices, (n, dim)."""
    cells = np.asarray(mesh.cells)[:, : mesh.dim + 1]
    faces = np.concatenate([cells[:, f] for f in SIMPLEX_FACETS[mesh.dim]])
    key = np.sort(faces, axis=1)
    _, first, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
    return faces[first[counts == 1]]


def inside(mesh: MeshData, points: np.ndarray) -> np.ndarray:
    """Whether each point lies in the air volume (in a cell, boundary included).

    Parameters
    ----------
    mesh : MeshData
    points : array_like, shape (n, dim)
        Positions, m.

    Returns
    -------
    ndarray of bool, shape (n,)
    """
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    dim = mesh.dim
    verts = mesh.points[:, :dim][np.asarray(mesh.cells)[:, : dim + 1]]  # (n_cells, dim+1, dim)
    centroids = verts.mean(axis=1)
    radius = float(np.linalg.norm(verts - centroids[:, None, :], axis=2).max())
    # Affine maps x = v0 + T λ of every cell, inverted once.
    transform = np.transpose(verts[:, 1:] - verts[:, :1], (0, 2, 1))
    inverse = np.linalg.inv(transform)
    tree = cKDTree(centroids)
    found = np.zeros(len(pts), dtype=bool)
    for i, near in enumerate(tree.query_ball_point(pts, radius * (1 + 1e-9))):
        if not near:
            continue
        near = np.asarray(near)
        lam = np.einsum("cij,cj->ci", inverse[near], pts[i] - verts[near, 0])
        lam = np.column_stack([1.0 - lam.sum(axis=1), lam])
        found[i] = bool(np.any(np.all(lam >= -_INSIDE_TOL, axis=1)))
    return found


def wall_distance(
    mesh: MeshData, points: np.ndarray, facets: np.ndarray | None = None, limit: float | None = None
) -> np.ndarray:
    """Distance (m) from each point to the nearest of ``facets`` (default: every
    boundary facet of the volume).

    Parameters
    ----------
    mesh : MeshData
    points : array_like, shape (n, dim)
        Positions, m.
    facets : ndarray of int, shape (n_facets, dim), optional
        Facets by their vertex indices (a patch's, say).
    limit : float, optional
        Only distances below this matter: a point farther than ``limit`` from
        every facet gets ``inf`` (much faster on large meshes).

    Returns
    -------
    ndarray, shape (n,)
    """
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    dim = mesh.dim
    facets = boundary_facets(mesh) if facets is None else np.asarray(facets)[:, :dim]
    corners = mesh.points[:, :dim][facets]  # (n_facets, dim, dim)
    centres = corners.mean(axis=1)
    reach = float(np.linalg.norm(corners - centres[:, None, :], axis=2).max())
    tree = cKDTree(centres)
    out = np.full(len(pts), np.inf)
    if limit is None:
        # The nearest centre bounds the distance; every facet that can be nearer
        # has its centre within that bound plus the largest facet radius.
        nearest, _ = tree.query(pts)
        radii = nearest + reach
    else:
        radii = np.full(len(pts), float(limit) + reach)
    for i, near in enumerate(tree.query_ball_point(pts, radii)):
        if near:
            out[i] = _simplex_distance(pts[i], corners[np.asarray(near)]).min()
    if limit is not None:
        out[out >= limit] = np.inf
    return out


def _simplex_distance(p: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Distance from one point to each segment (2D) or triangle (3D) of ``corners``."""
    if corners.shape[1] == 2:
        return _segment_distance(p, corners[:, 0], corners[:, 1])
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    normal = np.cross(b - a, c - a)
    length = np.linalg.norm(normal, axis=1)
    normal = normal / np.where(length > 0, length, 1.0)[:, None]
    height = np.einsum("ij,ij->i", p - a, normal)
    foot = p - height[:, None] * normal
    # The foot of the perpendicular lies in the triangle when it is on the inner
    # side of all three edges; otherwise the nearest point is on an edge.
    inner = np.ones(len(a), dtype=bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inner &= np.einsum("ij,ij->i", np.cross(v - u, foot - u), normal) >= 0
    edges = np.minimum.reduce(
        [_segment_distance(p, a, b), _segment_distance(p, b, c), _segment_distance(p, c, a)]
    )
    return np.where(inner & (length > 0), np.abs(height), edges)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    edge = b - a
    span = np.einsum("ij,ij->i", edge, edge)
    t = np.clip(np.einsum("ij,ij->i", p - a, edge) / np.where(span > 0, span, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * edge), axis=1)
