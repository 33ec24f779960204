"""The discrete acoustic model of a cavity: mesh, dofs and operators.

:class:`AcousticModel` builds the finite-element operators of
``docs/theory.md`` §2 once in the Rust core and hands them out as scipy
sparse matrices; every solve goes back to the core, which keeps the symbolic
LU analysis of the (fixed) sparsity pattern.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import scipy.sparse as sp

from cre import _core
from cre.fem.fill_ordering import nested_dissection, wants_nested_dissection
from cre.fem.fluid import Fluid
from cre.fem.mesh_data import MeshData
from cre.fem.pattern_operator import PatternOperator

#: A patch admittance: a constant (m/(Pa·s)) or a function of frequency (Hz).
AdmittanceSpec = complex | Callable[[np.ndarray], np.ndarray]


class AcousticModel:
    """Helmholtz finite elements on a mesh with named boundary patches.

    Parameters
    ----------
    mesh : MeshData
        The cavity mesh (see :func:`cre.fem.mesh_io.read_mesh` and
        :mod:`cre.fem.geometry`).
    order : {1, 2}
        Polynomial order of the elements. P2 on a linear mesh creates midside
        nodes; on a quadratic (curved) mesh it follows the curved cells.
    fluid : Fluid
        The fluid in the cavity (density and sound speed are used here).
    fill_ordering : {"auto", "nested-dissection", "amd"}
        The fill-reducing order of the sparse factorizations: METIS's nested
        dissection (computed once, about 2 s at 59k dofs) or the core's AMD.
        ``"auto"`` takes the nested dissection from
        :data:`cre.fem.fill_ordering.NESTED_DISSECTION_FROM` dofs on.
    """

    def __init__(
        self,
        mesh: MeshData,
        order: int = 2,
        fluid: Fluid | None = None,
        fill_ordering: str = "auto",
    ):
        if order not in (1, 2):
            raise ValueError(f"element order must be 1 or 2, got {order!r}")
        self.mesh = mesh
        self.fluid = fluid if fluid is not None else Fluid()
        self.patch_names: list[str] = list(mesh.patches)
        facets = [np.ascontiguousarray(mesh.patches[n], dtype=np.int64) for n in self.patch_names]
        try:
            self._core = _core.Discretization(
                np.ascontiguousarray(mesh.points, dtype=np.float64),
                np.ascontiguousarray(mesh.cells, dtype=np.int64),
                facets,
                order,
            )
        except _core.MeshError as err:
            raise ValueError(_mesh_message(mesh, self.patch_names, err)) from None
        indptr, indices = self._core.pattern()
        self._indptr, self._indices = indptr, indices
        if wants_nested_dissection(fill_ordering, self.n_dofs):
            self._core.set_fill_ordering(nested_dissection(indptr, indices))

    # -- sizes -------------------------------------------------------------
    @property
    def n_dofs(self) -> int:
        """Number of pressure unknowns."""
        return self._core.n_dofs

    @property
    def dim(self) -> int:
        """Spatial dimension (2 or 3)."""
        return self._core.dim

    @property
    def order(self) -> int:
        """Polynomial order of the elements."""
        return self._core.order

    @property
    def dof_coordinates(self) -> np.ndarray:
        """Coordinates of the dofs, shape (n_dofs, dim), m."""
        return self._core.dof_coordinates()[:, : self.dim]

    def patch_index(self, name: str) -> int:
        """Index of the patch called ``name``; an unknown name lists the known ones."""
        try:
            return self.patch_names.index(name)
        except ValueError:
            close = difflib.get_close_matches(name, self.patch_names, n=1, cutoff=0.5)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise ValueError(
                f"mesh {self.mesh.source!r} has no patch {name!r}; its patches are "
                f"{', '.join(self.patch_names)}.{hint}"
            ) from None

    # -- operators ---------------------------------------------------------
    def _on_pattern(self, values: np.ndarray) -> sp.csc_matrix:
        n = self.n_dofs
        return sp.csc_matrix((values, self._indices, self._indptr), shape=(n, n))

    def stiffness(self) -> sp.csc_matrix:
        """Stiffness ``K = ∫∇Nᵀ∇N`` (m in 3D, dimensionless in 2D)."""
        return self._on_pattern(self._core.stiffness())

    def unit_mass(self) -> sp.csc_matrix:
        """``M₀ = ∫NᵀN``; the mass matrix of theory §2 is ``M₀/c²``."""
        return self._on_pattern(self._core.unit_mass())

    def stiffness_operator(self) -> PatternOperator:
        """``K`` applied to blocks of vectors by the core (in parallel)."""
        return PatternOperator(self._core, self._core.stiffness())

    def unit_mass_operator(self) -> PatternOperator:
        """``M₀`` applied to blocks of vectors by the core (in parallel)."""
        return PatternOperator(self._core, self._core.unit_mass())

    def mass(self, sound_speed: complex | None = None) -> sp.csc_matrix:
        """Mass matrix ``M = M₀/c²`` for the fluid's (or the given) sound speed."""
        c = self.fluid.wave_speed if sound_speed is None else sound_speed
        return self.unit_mass() / c**2

    def boundary_mass(self, patch: str) -> sp.csc_matrix:
        """Boundary mass ``B_m = ∫_{Γ_m} NᵀN dΓ`` of a patch, on the full pattern."""
        pos, val = self._core.boundary_mass(self.patch_index(patch))
        values = np.zeros(len(self._indices))
        values[pos] = val
        matrix = self._on_pattern(values)
        matrix.eliminate_zeros()
        return matrix

    def boundary_load(self, patch: str) -> np.ndarray:
        """``∫_{Γ_m} N dΓ`` of a patch (m² in 3D, m in 2D), one entry per dof."""
        return self._core.boundary_load(self.patch_index(patch))

    def patch_dofs(self, patch: str) -> np.ndarray:
        """The dofs of a patch, taken from its facets."""
        return np.unique(self._core.patch_facets(self.patch_index(patch)))

    def facet_areas(self, patch: str) -> np.ndarray:
        """Area (3D, m²) or length (2D, m) of every facet of a patch."""
        return self._core.facet_measures(self.patch_index(patch))

    def patch_area(self, patch: str) -> float:
        """Area (3D, m²) or length (2D, m) of a patch."""
        return float(self.facet_areas(patch).sum())

    def sensor_operator(
        self, points: np.ndarray, names: Sequence[str] | None = None, what: str = "sensor"
    ) -> sp.csr_matrix:
        """Interpolation ``Π`` of nodal pressures at sensor positions.

        Row ``i`` holds the shape functions ``N(x_i)``: the same row is the
        load of a point source at ``x_i`` (see :mod:`cre.fem.sources`).

        Parameters
        ----------
        points : array_like, shape (n_sensors, dim)
            Sensor coordinates, m.
        names : sequence of str, optional
            Sensor names, used in the error for a sensor outside the mesh.
        what : str
            What the points are, in messages ("sensor", "point source").
        """
        pts = np.ascontiguousarray(np.atleast_2d(points), dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != self.dim:
            raise ValueError(
                f"{what} positions must have shape (n, {self.dim}) for this {self.dim}D "
                f"mesh, got {np.shape(points)}"
            )
        if not np.all(np.isfinite(pts)):
            bad = int(np.flatnonzero(~np.isfinite(pts).all(axis=1))[0])
            raise ValueError(f"{what} {_sensor_name(names, bad)} has a non-finite position")
        try:
            indptr, indices, data = self._core.sensor_operator(pts)
        except _core.SensorOutsideError as err:
            s = err.args[1]
            raise ValueError(
                f"{what} {_sensor_name(names, s)} at {tuple(float(x) for x in np.round(pts[s], 6))}"
                f" m lies outside the mesh {self.mesh.source!r}"
            ) from None
        return sp.csr_matrix((data, indices, indptr), shape=(len(pts), self.n_dofs))

    def sensor_rows(self, pi: sp.csr_matrix) -> _core.SensorRows:
        """The core's own copy of a sensor operator ``pi`` (as :meth:`sensor_operator`
        gives it), checked once for every later evaluation with it."""
        return self._core.sensor_rows(
            pi.indptr.astype(np.int64),
            pi.indices.astype(np.int64),
            np.ascontiguousarray(pi.data, dtype=np.float64),
        )

    def system_matrix(
        self,
        frequency: float,
        admittance: Mapping[str, AdmittanceSpec] | None = None,
        sound_speed: complex | None = None,
    ) -> sp.csc_matrix:
        """``Z(ω, a) = K − ω²M + jωρ Σ a_m B_m`` at one frequency (Hz), as scipy CSC."""
        omega = 2 * np.pi * frequency
        z = self.stiffness() - omega**2 * self.mass(sound_speed)
        a = self.admittance_table(np.array([frequency]), admittance)[0]
        for m, name in enumerate(self.patch_names):
            if a[m] != 0:
                z = z + 1j * omega * self.fluid.density * a[m] * self.boundary_mass(name)
        return z.tocsc()

    def admittance_table(
        self, freqs: np.ndarray, admittance: Mapping[str, AdmittanceSpec] | None
    ) -> np.ndarray:
        """Admittance (m/(Pa·s)) of every patch at every frequency, (n_freqs, n_patches)."""
        freqs = np.asarray(freqs, dtype=float)
        table = np.zeros((len(freqs), len(self.patch_names)), dtype=complex)
        for name, spec in (admittance or {}).items():
            m = self.patch_index(name)
            values = spec(freqs) if callable(spec) else spec
            values = np.broadcast_to(np.asarray(values, dtype=complex), freqs.shape)
            if not np.all(np.isfinite(values)):
                raise ValueError(f"the admittance of patch {name!r} is not finite")
            if np.any(values.real < 0):
                f = freqs[np.flatnonzero(values.real < 0)[0]]
                raise ValueError(
                    f"the admittance of patch {name!r} has a negative real part at {f:g} Hz "
                    "(an active wall); passive walls have Re a >= 0"
                )
            table[:, m] = values
        return table

    def point_arguments(self, points, point_admittance, n_freqs: int) -> dict:
        """The core's ``points`` (CSR rows ``N(x_k)``) and ``point_admittances``
        (n_freqs × n_points, m³/(Pa·s)) arguments, or none without points (m)."""
        if points is None or not len(points):
            return {}
        pts = np.asarray(points, dtype=float).reshape(-1, self.dim)
        y = np.asarray(point_admittance, dtype=complex).reshape(n_freqs, len(pts))
        if not np.all(np.isfinite(y)):
            raise ValueError("a point admittance is not finite")
        pi = self.sensor_operator(pts, what="hole")
        rows = (pi.indptr.astype(np.int64), pi.indices.astype(np.int64), pi.data)
        return {"points": rows, "point_admittances": np.ascontiguousarray(y)}

    def solve(
        self,
        frequency: float,
        rhs: np.ndarray,
        admittance: Mapping[str, AdmittanceSpec] | None = None,
        op: str = "N",
        sound_speed: complex | None = None,
        points: np.ndarray | None = None,
        point_admittance: np.ndarray | None = None,
    ) -> np.ndarray:
        """Solve ``Z x = b`` (op 'N'), ``Zᵀ x = b`` ('T') or ``Zᴴ x = b`` ('H').

        ``rhs`` has shape (n_dofs,) or (n_dofs, k); the factorization is made
        once for all columns. ``points`` (n, dim, m) and ``point_admittance``
        (n, m³/(Pa·s)) add point admittances ``jωρ Y N(x)N(x)ᵀ`` to ``Z``.
        """
        _check_frequencies(np.array([frequency]))
        b = np.asarray(rhs, dtype=complex)
        cols = b.reshape(self.n_dofs, -1) if b.ndim == 1 else b
        a = self.admittance_table(np.array([frequency]), admittance)[0]
        c = complex(self.fluid.wave_speed if sound_speed is None else sound_speed)
        kw = self.point_arguments(points, point_admittance, 1)
        if kw:
            kw["point_admittances"] = kw["point_admittances"][0]
        try:
            x = self._core.solve(
                float(frequency), self.fluid.density, c, a, np.ascontiguousarray(cols), op, **kw
            )
        except _core.SingularSystemError as err:
            raise SingularSystemError(err.args[0], err.args[1]) from None
        return x.reshape(b.shape)


class SingularSystemError(ValueError):
    """The acoustic system is singular at a frequency (``frequency`` attribute, Hz)."""

    def __init__(self, message: str, frequency: float):
        super().__init__(message)
        self.frequency = frequency


def _check_frequencies(freqs: np.ndarray) -> None:
    if freqs.ndim != 1 or len(freqs) == 0:
        raise ValueError("frequencies must be a non-empty 1D array (Hz)")
    bad = ~np.isfinite(freqs) | (freqs <= 0)
    if bad.any():
        raise ValueError(
            f"frequencies must be finite and > 0 Hz, got {float(freqs[np.flatnonzero(bad)[0]])!r}"
        )


def _sensor_name(names: Sequence[str] | None, index: int) -> str:
    return repr(names[index]) if names is not None else f"#{index}"


def _mesh_message(mesh: MeshData, patch_names: list[str], err: Exception) -> str:
    args = err.args
    if len(args) == 3:
        return (
            f"mesh {mesh.source!r}: facet {args[2]} of patch {patch_names[args[1]]!r} is not "
            "on the boundary of the volume mesh"
        )
    if len(args) == 2:
        cell = args[1]
        centre = mesh.points[mesh.cells[cell, : mesh.dim + 1]].mean(axis=0)
        at = ", ".join(f"{c:.6g}" for c in centre)
        return f"mesh {mesh.source!r}: cell {cell} (centroid ({at})) has zero volume"
    return f"mesh {mesh.source!r}: {args[0]}"
