"""Microphones and point sources somewhere else than the study says.

A microphone recorded a few centimetres from where the file puts it samples
the field at ``x_i + δ``: its row of the sensor operator is ``N(x_i + δ)``.
A point source put elsewhere drives with ``N(x₀ + δ)``. :func:`moved_functional`
gives the CRE functional that samples and drives there (a shallow copy of the
user's, sharing its operators and its reduced basis);
:func:`position_gradient` gives ``∂e²/∂δ`` from the fields of one evaluation
(the envelope theorem of theory §5: the sensor operator enters only the
measurement term, the source only the load), and :func:`shape_gradient` the
derivative ``∂N/∂x`` it needs, by central differences of the sensor operator
(exact to rounding inside an element: ``N`` is a polynomial there).
"""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import scipy.sparse as sp

from cre.fem.sources import PointSource, load_distribution, point_sources

#: Step of the central differences of ``N(x)``, m (``N`` is a polynomial of degree
#: ≤ 2 inside an element, so the difference is exact up to rounding, ~1e-16/h).
SHAPE_STEP = 1e-6


def source_positions(functional) -> np.ndarray:
    """Positions of the functional's point sources, (n_points, dim), m."""
    dim = functional.model.dim
    pts = [s.position[:dim] for s in point_sources(functional.load_cases)]
    return np.array(pts, dtype=float).reshape(-1, dim)


def moved_functional(
    functional, sensor_offset: np.ndarray | None, source_offset: np.ndarray | None
):
    """The functional with its sensors and point sources moved by the offsets (m).

    A shallow copy: the model, the weights, the data levels and a reduced
    basis are shared; the sensor operator, the loads (and the reduced
    operators, rebuilt on first use) are the copy's own.
    """
    fx = copy.copy(functional)
    model = functional.model
    if sensor_offset is not None and np.any(sensor_offset):
        fx.place_sensors(functional.sensors + np.asarray(sensor_offset, dtype=float))
    if source_offset is not None and np.any(source_offset):
        offsets = iter(np.asarray(source_offset, dtype=float))
        cases = []
        for case in functional.load_cases:
            moved = []
            for s in case:
                if isinstance(s, PointSource):
                    d = next(offsets)
                    pos = np.array(s.position, dtype=float)
                    pos[: len(d)] += d
                    s = replace(s, position=tuple(pos))
                moved.append(s)
            cases.append(tuple(moved))
        fx.load_cases = cases
        fx.loads = load_distribution(model, cases)
    # A reduced functional rebuilds its projected operators for the new rows.
    for cached in ("source_points", "sampled_points"):
        fx.__dict__.pop(cached, None)
    if hasattr(fx, "_cache_size"):
        fx._cache_size = -1
    return fx


def shape_gradient(model, points: np.ndarray) -> list[sp.csr_matrix]:
    """``∂N(x)/∂x_k`` at each point, one sparse matrix (n_points × n_dofs) per axis, 1/m."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    out = []
    for k in range(model.dim):
        step = np.zeros(model.dim)
        step[k] = SHAPE_STEP
        plus = model.sensor_operator(pts + step, what="point")
        minus = model.sensor_operator(pts - step, what="point")
        out.append(((plus - minus) / (2 * SHAPE_STEP)).tocsr())
    return out


#: How many points' shape gradients :func:`position_gradient` keeps: one
#: optimizer step needs those of one state at every frequency.
SHAPE_GRADIENTS_KEPT = 2


def _kept_shape_gradient(problem, points: np.ndarray) -> list[sp.csr_matrix]:
    """:func:`shape_gradient` at ``points``, kept in the problem's cache: the
    gradient of one state is needed at each of its frequencies, and each
    computation locates the points six times."""
    key = ("shape gradient", np.ascontiguousarray(points, dtype=float).tobytes())
    return problem.recent(
        key, lambda: shape_gradient(problem.model, points), keep=SHAPE_GRADIENTS_KEPT
    )


def position_gradient(problem, i: int, state, result, which: str) -> np.ndarray:
    """``∂e²/∂δ`` (n_points, dim) for the sensors or point sources of ``state`` at the
    ``i``-th frequency, from an evaluation made with ``fields=True``.

    Sensors: only the measurement term holds ``Π``, so with the residual
    ``r = ΠP − P̃`` (in the data's level) ``∂e²/∂δ_{ik} = 2β w_i Σ_l Re(r̄_il ∂_kN(x_i) P_l)``.
    Sources: only the load holds ``N(x₀)``; with ``F = jωρ g Q N(x₀)ᵀ``,
    ``∂e²/∂δ_k = −2 Re(Λᴴ ∂F/∂δ_k)`` (as for the load gains).
    """
    fx = problem.functional_for(state)
    model = fx.model
    f = float(problem.freqs[i])
    level = fx.data_level.get(f, 1.0)
    p = result.pressure  # (n_dofs, n_loads), in the data's level
    if which == "sensor":
        grads = _kept_shape_gradient(problem, fx.sensors)
        weights = fx.measurement_weights(f)
        resid = (fx.sensor_matrix @ p).T - problem.measured[i] / level  # (n_loads, n_sensors)
        out = np.zeros((fx.n_sensors, model.dim))
        for k, g in enumerate(grads):
            dp = (g @ p).T  # (n_loads, n_sensors)
            out[:, k] = 2 * fx.beta * weights * np.real(np.sum(resid.conj() * dp, axis=0))
        return out
    positions = source_positions(fx)
    grads = _kept_shape_gradient(problem, positions) if len(positions) else []
    lam = result.multiplier  # (n_dofs, n_loads)
    omega_rho = 2 * np.pi * f * model.fluid.density
    gain = np.asarray(state.load_gain[i], dtype=complex) * np.asarray(result.gain) / level
    out = np.zeros((len(positions), model.dim))
    j = 0
    for load, case in enumerate(fx.load_cases):
        for s in case:
            if not isinstance(s, PointSource):
                continue
            q = 1j * omega_rho * gain[load] * complex(s.volume_velocity)
            for k, g in enumerate(grads):
                df = q * np.asarray(g[j].toarray()).ravel()
                out[j, k] = -2 * np.real(np.vdot(lam[:, load], df))
            j += 1
    return out


def distance_to_boundary(model, points: np.ndarray) -> np.ndarray:
    """Distance (m) from each point to the nearest boundary facet of the mesh."""
    mesh = model.mesh
    pts = np.atleast_2d(np.asarray(points, dtype=float))[:, : mesh.dim]
    coords = mesh.points[:, : mesh.dim]
    best = np.full(len(pts), np.inf)
    for name in model.patch_names:
        facets = np.asarray(mesh.patches[name])[:, : mesh.dim]
        corners = coords[facets]  # (n_facets, dim, dim)
        for j, x in enumerate(pts):
            d = _point_simplex_distance(x, corners)
            best[j] = min(best[j], float(d.min()))
    return best


def _point_segment(x, a, b):
    ab = b - a
    t = np.clip(
        np.einsum("ij,ij->i", x - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300),
        0.0,
        1.0,
    )
    return np.linalg.norm(x - (a + t[:, None] * ab), axis=1)


def _point_simplex_distance(x: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Distance from ``x`` to each segment (2D) or triangle (3D) of ``corners``."""
    x = np.broadcast_to(x, corners[:, 0].shape)
    if corners.shape[1] == 2:
        return _point_segment(x, corners[:, 0], corners[:, 1])
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    n = np.cross(b - a, c - a)
    area2 = np.einsum("ij,ij->i", n, n)
    # Foot of the perpendicular, and whether it lies inside the triangle.
    h = np.einsum("ij,ij->i", x - a, n) / np.maximum(area2, 1e-300)
    foot = x - h[:, None] * n
    inside = np.ones(len(a), dtype=bool)
    for p, q in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(q - p, foot - p), n) >= 0
    plane = np.abs(h) * np.sqrt(area2)
    edges = np.minimum.reduce(
        [_point_segment(x, a, b), _point_segment(x, b, c), _point_segment(x, c, a)]
    )
    return np.where(inside, plane, edges)


def add_position_corrections(functional, points: np.ndarray) -> int:
    """Static corrections of moving each point: ``(K − σM₀)⁻¹ ∂N/∂x_kᵀ`` in the reduced
    basis of ``functional`` (what a small move of a sensor or source adds to its
    static response); returns the columns added (0 for a full-order functional)."""
    basis = getattr(functional, "basis", None)
    if basis is None or not len(points):
        return 0
    cols = np.hstack([g.T.toarray() for g in shape_gradient(functional.model, points)])
    return basis.add(basis.solver.solve(cols), "position")
