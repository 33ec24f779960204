"""The reduced basis ``V`` of a frequency band and the reduced operators on it.

``V`` (N × r, real, M₀-orthonormal) holds the rigid-cavity modes up to a
cut-off above the band, completed by static corrections ``(K − σM₀)⁻¹ b``
of everything that drives or samples the field: each patch's load vector,
a sketch of each patch's boundary mass acting on the modes of the band, and
each sensor (so that the adjoint fields of path (C) are representable).
The reduced operators ``K_r = VᵀKV``, ``M_r = VᵀM₀V``, ``B_{m,r} = VᵀB_mV``,
``b_{m,r} = Vᵀ∫_{Γ_m}N`` are kept up to date when the basis grows.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from cre.fem.model import AcousticModel
from cre.reduced.modes import cavity_modes
from cre.reduced.orthonormal import m_orthonormalize
from cre.reduced.shift import ShiftedSolver


class ReducedBasis:
    """A Galerkin basis for one model and band, grown by :meth:`add`.

    Build it with :func:`build_basis`. Attributes: ``vectors`` (N × r),
    ``labels`` (what each column is), ``eigenvalues`` of the modal columns
    (1/m²), ``patches`` with static corrections, ``sensor_points`` covered,
    ``band`` (Hz), ``solver`` (the shifted factor), ``timings`` (s per step).
    """

    def __init__(self, model: AcousticModel, band: tuple[float, float], solver: ShiftedSolver):
        self.model = model
        self.band = (float(band[0]), float(band[1]))
        self.solver = solver
        self.vectors = np.zeros((model.n_dofs, 0))
        self.labels: list[str] = []
        self.eigenvalues = np.zeros(0)
        self.patches: list[str] = []
        self.sensor_points = np.zeros((0, model.dim))
        self.timings: dict[str, float] = {}
        # K and M₀ multiply blocks of many vectors: the core's parallel product.
        self._k, self._m0 = model.stiffness_operator(), model.unit_mass_operator()
        self._bm = {p: model.boundary_mass(p) for p in model.patch_names}
        self._loads = {p: model.boundary_load(p) for p in model.patch_names}
        self._rows: dict[str, np.ndarray] = {}
        self.stiffness_r = np.zeros((0, 0))
        self.mass_r = np.zeros((0, 0))
        self.boundary_mass_r = {p: np.zeros((0, 0)) for p in model.patch_names}
        self.boundary_load_r = {p: np.zeros(0) for p in model.patch_names}

    @property
    def size(self) -> int:
        """Number of columns ``r``."""
        return self.vectors.shape[1]

    @property
    def n_modes(self) -> int:
        return len(self.eigenvalues)

    @property
    def stiffness(self):
        """The full-order stiffness ``K`` (N × N), applied to blocks of vectors by the core."""
        return self._k

    @property
    def unit_mass(self):
        """The full-order unit mass ``M₀`` (N × N), the basis' metric, applied as ``K`` is."""
        return self._m0

    def boundary_mass(self, patch: str):
        """The full-order boundary mass ``B_m`` of ``patch`` (N × N, sparse)."""
        return self._bm[patch]

    def add(self, directions: np.ndarray, label: str, tol: float = 1e-6) -> int:
        """M₀-orthonormalize new real directions against ``V`` and append them.

        Returns the number of columns added (dependent directions are deflated).
        """
        w = m_orthonormalize(self.vectors, np.real(directions), self._m0, tol)
        if w.shape[1]:
            self._extend_operators(w)
            self.vectors = np.hstack([self.vectors, w])
            self.labels += [label] * w.shape[1]
        return w.shape[1]

    def add_modes(self, eigenvalues: np.ndarray, modes: np.ndarray) -> None:
        """Append M₀-orthonormal modes as they are (no rotation among them)."""
        if self.size:
            raise ValueError("the modes must be the first columns of the basis")
        gram = modes.T @ (self._m0 @ modes)
        err = np.abs(gram - np.eye(len(gram))).max() if len(gram) else 0.0
        if err > 1e-8:
            # Cholesky keeps column j in the span of columns ≤ j, so nearly
            # orthonormal modes stay nearly themselves.
            chol = np.linalg.cholesky(0.5 * (gram + gram.T))
            modes = np.linalg.solve(chol, modes.T).T
        self._extend_operators(modes)
        self.vectors = np.array(modes, dtype=np.float64)
        self.labels = ["mode"] * modes.shape[1]
        self.eigenvalues = np.asarray(eigenvalues, dtype=float)

    def boundary_rows(self, patch: str) -> np.ndarray:
        """The dofs on ``patch`` (the rows where its boundary mass is not zero)."""
        if patch not in self._rows:
            self._rows[patch] = np.unique(sp.csr_matrix(self._bm[patch]).nonzero()[0])
        return self._rows[patch]

    def _extend_operators(self, w: np.ndarray) -> None:
        v = self.vectors
        self.stiffness_r = grown(self.stiffness_r, self._k, v, w)
        self.mass_r = grown(self.mass_r, self._m0, v, w)
        for p, b in self._bm.items():
            self.boundary_mass_r[p] = grown(self.boundary_mass_r[p], b, v, w, self.boundary_rows(p))
            self.boundary_load_r[p] = np.concatenate(
                [self.boundary_load_r[p], w.T @ self._loads[p]]
            )

    def add_patches(self, patches: Sequence[str], patch_vectors: int = 16, seed: int = 0) -> None:
        """Static corrections for the boundary of each patch (admittance carriers).

        For patch ``m``: ``(K − σM₀)⁻¹ ∫_{Γ_m}N`` (a uniform wall velocity) and
        ``patch_vectors`` random combinations of ``(K − σM₀)⁻¹ B_m φ_i`` over the
        modes ``φ_i`` of the band (a sketch of the wall's coupling of the modes).
        """
        rng = np.random.default_rng(seed)
        new = [self.model.patch_names[self.model.patch_index(p)] for p in patches]
        new = [p for p in dict.fromkeys(new) if p not in self.patches]
        if not new:
            return
        k_hi = 2 * np.pi * self.band[1] / self.model.fluid.sound_speed
        band_modes = self.vectors[:, : self.n_modes][:, self.eigenvalues <= (1.2 * k_hi) ** 2]
        cols = []
        for p in new:
            cols.append(self._loads[p][:, None])
            if patch_vectors and band_modes.shape[1]:
                omega = rng.standard_normal((band_modes.shape[1], patch_vectors))
                cols.append(self._bm[p] @ (band_modes @ omega))
        self.add(self.solver.solve(np.hstack(cols)), "patch")
        self.patches += new

    def add_sensors(self, points: np.ndarray) -> None:
        """Static corrections ``(K − σM₀)⁻¹ Πᵀ`` for sensors not yet covered."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        covered = [
            any(np.allclose(q, s, rtol=0, atol=1e-12) for s in self.sensor_points) for q in pts
        ]
        fresh = pts[~np.asarray(covered, dtype=bool)]
        if not len(fresh):
            return
        pi = self.model.sensor_operator(fresh)
        self.add(self.solver.solve(pi.T.toarray()), "sensor")
        self.sensor_points = np.vstack([self.sensor_points, fresh])

    def covers_sensors(self, points: np.ndarray) -> bool:
        pts = np.atleast_2d(points)
        return all(
            any(np.allclose(q, s, rtol=0, atol=1e-12) for s in self.sensor_points) for q in pts
        )

    def sensor_operator_r(self, points: np.ndarray) -> np.ndarray:
        """``Π_r = Π V`` (n_sensors × r)."""
        return np.asarray(self.model.sensor_operator(points) @ self.vectors)


def grown(
    old: np.ndarray, op, v: np.ndarray, w: np.ndarray, rows: np.ndarray | None = None
) -> np.ndarray:
    """``[V W]ᵀ A [V W]`` from ``old = VᵀAV`` for a symmetric operator ``A``.

    ``rows``: the only rows where ``A`` has entries (a boundary mass lives on
    its patch's dofs, a few percent of them), so that the cross terms are
    products over those rows only.
    """
    ow = op @ w
    if rows is None:
        cross, new = v.T @ ow, w.T @ ow
    else:
        ow = ow[rows]
        cross, new = v[rows].T @ ow, w[rows].T @ ow
    return extended(old, cross, new)


def extended(old: np.ndarray, cross: np.ndarray, new: np.ndarray) -> np.ndarray:
    """``[[VᵀAV, VᵀAW], [WᵀAV, WᵀAW]]`` from its blocks (``new`` symmetrized)."""
    return np.block([[old, cross], [cross.T, 0.5 * (new + new.T)]])


def build_basis(
    model: AcousticModel,
    band: tuple[float, float],
    sensors: np.ndarray | None = None,
    patches: Sequence[str] | None = None,
    cutoff: float = 1.5,
    patch_vectors: int = 16,
    min_modes: int = 6,
    seed: int = 0,
) -> ReducedBasis:
    """Modes up to ``cutoff × band[1]`` plus static corrections.

    Parameters
    ----------
    model : AcousticModel
    band : (float, float)
        Lowest and highest frequency (Hz) the basis must serve.
    sensors : array_like, shape (n_sensors, dim), optional
        Microphones whose adjoint fields the basis must represent (more can be
        added later by :meth:`ReducedBasis.add_sensors`).
    patches : sequence of str, optional
        Patches that may carry an admittance or a load, candidates for the
        diagnosis included. Default: every patch.
    cutoff : float
        Modal cut-off as a multiple of the highest band frequency (> 1).
    patch_vectors : int
        Sketch size of each patch's boundary-mass correction.
    min_modes : int
        Least number of modes (a band below the first non-zero mode).
    seed : int
        Seed of the sketches.
    """
    f_lo, f_hi = float(band[0]), float(band[1])
    if not (np.isfinite(f_lo) and np.isfinite(f_hi) and 0 < f_lo <= f_hi):
        raise ValueError(f"the band must satisfy 0 < f_lo <= f_hi (Hz), got {band!r}")
    if not cutoff > 1:
        raise ValueError(f"the modal cut-off factor must be > 1, got {cutoff!r}")
    c = model.fluid.sound_speed
    k_cut = 2 * np.pi * cutoff * f_hi / c
    # A shift just below zero: positive definite, and close to the static
    # limit, so the corrections are the classical residual flexibilities.
    sigma = -((0.1 * 2 * np.pi * f_hi / c) ** 2)
    t0 = time.perf_counter()
    solver = ShiftedSolver(model, sigma)
    basis = ReducedBasis(model, (f_lo, f_hi), solver)
    t1 = time.perf_counter()
    vals, modes = cavity_modes(model, solver, k_cut, min_modes=min_modes)
    t2 = time.perf_counter()
    basis.add_modes(vals, modes)
    t3 = time.perf_counter()
    basis.add_patches(model.patch_names if patches is None else patches, patch_vectors, seed)
    if sensors is not None:
        basis.add_sensors(sensors)
    t4 = time.perf_counter()
    basis.timings = {
        "factorization": t1 - t0,
        "modes": t2 - t1,
        "mode_operators": t3 - t2,
        "static_corrections": t4 - t3,
    }
    return basis
