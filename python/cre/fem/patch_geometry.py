"""Points on a patch: its facets as straight simplices, distances to them, and
sample points spread over them (where a hole may be).

Facets are taken through their vertices (a curved P2 facet by its chord);
distances are exact for those straight facets: to a triangle in 3D (its
plane inside, its edges outside), to a segment in 2D.
"""

from __future__ import annotations

import numpy as np

from cre.fem.mesh_data import MeshData

__all__ = ["distance_to_patch", "facet_vertices", "grid_points", "patch_size", "points_near"]


def facet_vertices(mesh: MeshData, patch: str) -> np.ndarray:
    """Vertex coordinates of every facet of ``patch``, (n_facets, dim, dim), m."""
    if patch not in mesh.patches:
        raise ValueError(f"mesh {mesh.source!r} has no patch {patch!r}")
    facets = np.asarray(mesh.patches[patch])[:, : mesh.dim]
    return np.asarray(mesh.points, dtype=float)[facets][..., : mesh.dim]


def patch_size(mesh: MeshData, patch: str) -> float:
    """``√area`` of a 3D patch or the length of a 2D one (straight facets), m."""
    tri = facet_vertices(mesh, patch)
    if tri.shape[1] == 2:
        return float(np.linalg.norm(tri[:, 1] - tri[:, 0], axis=1).sum())
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return float(np.sqrt(0.5 * np.linalg.norm(cross, axis=1).sum()))


def _segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from ``x`` (dim,) to the segments ``a``-``b`` (n, dim)."""
    ab = b - a
    t = np.einsum("nd,nd->n", x - a, ab) / np.maximum(np.einsum("nd,nd->n", ab, ab), 1e-300)
    closest = a + np.clip(t, 0.0, 1.0)[:, None] * ab
    return np.linalg.norm(x - closest, axis=1)


def _facet_distances(x: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Distance from one point to each straight facet of ``tri`` (n, dim, dim)."""
    if tri.shape[1] == 2:  # 2D: segments
        return _segment_distance(x, tri[:, 0], tri[:, 1])
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    normal = np.cross(b - a, c - a)
    area2 = np.linalg.norm(normal, axis=1)
    unit = normal / np.maximum(area2, 1e-300)[:, None]
    height = np.einsum("nd,nd->n", x - a, unit)
    foot = x - height[:, None] * unit
    # The foot is inside when it is on the inner side of every edge.
    inside = np.ones(len(tri), dtype=bool)
    for p, q in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("nd,nd->n", np.cross(q - p, foot - p), unit) >= 0
    edges = np.min([_segment_distance(x, p, q) for p, q in ((a, b), (b, c), (c, a))], axis=0)
    return np.where(inside, np.abs(height), edges)


def distance_to_patch(mesh: MeshData, patch: str, point) -> float:
    """Distance (m) from ``point`` to the nearest facet of ``patch``."""
    x = np.asarray(point, dtype=float)[: mesh.dim]
    return float(_facet_distances(x, facet_vertices(mesh, patch)).min())


def grid_points(mesh: MeshData, patch: str, spacing: float) -> np.ndarray:
    """Points on ``patch`` about ``spacing`` (m) apart: of the facet centroids in
    each cube of a grid of that spacing, the one nearest the cube's centre
    (n, dim). Each point lies on a facet, so it is inside the mesh."""
    tri = facet_vertices(mesh, patch)
    centroids = tri.mean(axis=1)
    cell = np.floor((centroids - centroids.min(axis=0)) / spacing).astype(np.int64)
    centre = centroids.min(axis=0) + (cell + 0.5) * spacing
    gap = np.linalg.norm(centroids - centre, axis=1)
    order = np.lexsort((gap, *cell.T[::-1]))
    keys = cell[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = np.any(keys[1:] != keys[:-1], axis=1)
    return centroids[np.sort(order[first])]


def points_near(mesh: MeshData, patch: str, centre, radius: float, level: int = 3) -> np.ndarray:
    """Points on the facets of ``patch`` within ``radius`` (m) of ``centre``.

    A barycentric lattice of at least ``level`` steps per edge on every facet
    within reach (its vertices, edge points and interior points), finer where
    the facets are large for the radius (steps of at most half the radius, at
    most 24 per edge), without duplicates, and ``centre`` itself; (n, dim).
    """
    tri = facet_vertices(mesh, patch)
    x = np.asarray(centre, dtype=float)[: mesh.dim]
    tri = tri[_facet_distances(x, tri) <= radius]
    if not len(tri):
        return x[None]
    k = tri.shape[1]  # vertices per facet: 3 (triangle) or 2 (segment)
    edge = max(np.linalg.norm(tri[:, i] - tri[:, (i + 1) % k], axis=1).max() for i in range(k))
    level = int(min(max(level, np.ceil(2.0 * edge / radius)), 24))
    grid = [np.array(c) / level for c in np.ndindex(*(level + 1,) * (k - 1)) if sum(c) <= level]
    weights = np.array([np.concatenate([c, [1.0 - c.sum()]]) for c in grid])  # (m, k)
    pts = np.einsum("mk,fkd->fmd", weights, tri).reshape(-1, mesh.dim)
    pts = np.vstack([x[None], pts[np.linalg.norm(pts - x, axis=1) <= radius]])
    # Shared vertices and edges give the same point more than once.
    _, first = np.unique(np.round(pts / (1e-9 * max(radius, 1e-12))), axis=0, return_index=True)
    return pts[np.sort(first)]
