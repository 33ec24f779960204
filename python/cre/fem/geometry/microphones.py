"""Listening positions in the 3D cabin: the driver's ear and spread-out microphones."""

from __future__ import annotations

import numpy as np
from matplotlib.path import Path as Polygon

from cre.fem.geometry.cabin import (
    CABIN_SECTION,
    CABIN_WIDTH,
    DRIVER_EAR,
    SEAT_BACKREST,
    SEAT_CUSHION,
)


def driver_ear() -> np.ndarray:
    """Position (m) of the driver's head at ear height in :func:`cabin_3d`.

    Returns
    -------
    ndarray, shape (3,)
        A fresh array, so callers may modify it.
    """
    return np.array(DRIVER_EAR, dtype=float)


def _distance_to_segments(points: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Distance (m) from each 2D point to the nearest of the segments."""
    edge = ends - starts
    rel = points[:, None, :] - starts[None, :, :]
    t = np.clip(np.sum(rel * edge, axis=2) / np.sum(edge * edge, axis=1), 0.0, 1.0)
    return np.linalg.norm(rel - t[..., None] * edge, axis=2).min(axis=1)


def _distance_to_box(points: np.ndarray, box) -> np.ndarray:
    """Distance (m) from each 3D point to an axis-aligned box (0 inside)."""
    low, high = np.asarray(box)
    gap = np.maximum(np.maximum(low - points, points - high), 0.0)
    return np.linalg.norm(gap, axis=1)


def clearance_3d(points: np.ndarray) -> np.ndarray:
    """Signed distance (m) from points to the walls and the seat of :func:`cabin_3d`.

    Parameters
    ----------
    points : array_like, shape (n, 3)
        Positions in metres.

    Returns
    -------
    ndarray, shape (n,)
        Distance to the nearest wall or seat surface for points in the air,
        negative (or zero) for points outside the air volume.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    corners = np.array([vertex for vertex, _ in CABIN_SECTION])
    xz = points[:, [0, 2]]
    section = _distance_to_segments(xz, corners, np.roll(corners, -1, axis=0))
    section = np.where(Polygon(corners).contains_points(xz), section, -section)
    sides = np.minimum(points[:, 1], CABIN_WIDTH - points[:, 1])
    seat = np.minimum(
        _distance_to_box(points, SEAT_CUSHION), _distance_to_box(points, SEAT_BACKREST)
    )
    return np.minimum(np.minimum(section, sides), np.where(seat > 0, seat, -1.0))


def cabin_3d_microphones(n: int = 8, seed: int = 0, clearance: float = 0.1) -> np.ndarray:
    """Random microphone positions in the air of :func:`cabin_3d`, away from the walls.

    Positions are drawn uniformly in the air volume (rejection sampling), so the
    same ``(n, seed, clearance)`` always gives the same microphones.

    Parameters
    ----------
    n : int
        Number of microphones.
    seed : int
        Seed of the random generator.
    clearance : float
        Smallest distance (m) from every wall and from the seat.

    Returns
    -------
    ndarray, shape (n, 3)
        Positions in metres.
    """
    rng = np.random.default_rng(seed)
    corners = np.array([vertex for vertex, _ in CABIN_SECTION])
    low = [corners[:, 0].min(), 0.0, corners[:, 1].min()]
    high = [corners[:, 0].max(), CABIN_WIDTH, corners[:, 1].max()]
    found = np.empty((0, 3))
    for _ in range(100):
        trial = rng.uniform(low, high, size=(4 * n + 16, 3))
        found = np.vstack([found, trial[clearance_3d(trial) >= clearance]])
        if len(found) >= n:
            return found[:n]
    raise ValueError(f"no room for {n} microphones at {clearance} m from the walls")
