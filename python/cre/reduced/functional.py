"""Path (C) of the CRE on a reduced basis, behind the interface of :class:`CreFunctional`.

With ``P = V x`` and ``Λ = V λ`` and the equations tested with ``V``, the
CRE becomes the same saddle-point problem on the reduced operators, so path
(C) and the envelope-theorem gradients of theory §5 carry over exactly:
``Z_r = K_r − (ω/c)² M_r + jωρ Σ a_m B_{m,r}`` (complex symmetric, r × r),
``G_r = Z_r⁻ᴴ Π_rᵀ = conj(Z_r⁻¹ Π_rᵀ)``, ``S = G_rᴴ B_{L,r} G_r`` and
``e² = β dᴴ (W⁻¹ + βS)⁻¹ d``. One dense factorization of ``Z_r`` per evaluation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import cached_property

import numpy as np

from cre import _core
from cre.fem.model import AcousticModel
from cre.fem.sources import PatchVelocity, point_sources
from cre.functional import CreFunctional, CrePath, CreResult
from cre.reduced.basis import ReducedBasis
from cre.reduced.blas import one_blas_thread
from cre.reduced.curvature import reduced_hessian
from cre.reduced.pathc import (
    DenseSolver,
    ReducedOperators,
    check_dense_solver,
    real_times,
    solve_path_c,
)


class ReducedCreFunctional(CreFunctional):
    """The CRE of :class:`cre.functional.CreFunctional`, evaluated on a reduced basis.

    Same parameters as :class:`CreFunctional`, plus ``basis``. The basis is
    completed here with the static corrections of these sensors and of every
    patch that carries a material, a load or the less reliable wall law (it
    is shared: other functionals on the same basis see the extra columns).

    Parameters
    ----------
    basis : ReducedBasis
        Built for ``model`` by :func:`cre.reduced.build_basis`.
    dense_solver : {"ldlt", "lu"}
        The factorization of ``Z_r``: the complex-symmetric LDLᵀ (default,
        with a fallback to the LU where it would be less accurate) or always
        the LU with partial pivoting.
    """

    def __init__(
        self,
        model: AcousticModel,
        sensors: np.ndarray,
        excitation,
        materials: Mapping[str, Sequence[str]],
        sigma: float | np.ndarray | None = None,
        r: float = 0.5,
        less_reliable: Sequence[str] | str = "materials",
        sensor_names: Sequence[str] | None = None,
        free_gain: Sequence[bool] | None = None,
        openings=(),
        *,
        basis: ReducedBasis,
        dense_solver: DenseSolver = "ldlt",
    ):
        super().__init__(
            model,
            sensors,
            excitation,
            materials,
            sigma,
            r,
            less_reliable,
            sensor_names,
            free_gain,
            openings,
        )
        if basis.model is not model:
            raise ValueError("the reduced basis was built for another model")
        check_dense_solver(dense_solver)
        self.dense_solver = dense_solver
        self.basis = basis
        names = model.patch_names
        needed = [p for ps in self.materials.values() for p in ps]
        needed += [names[m] for m in range(len(names)) if self.less_reliable[m]]
        needed += self.driven_patches
        needed += [o.patch for o in self.openings if o.spread]
        basis.add_patches(needed)
        basis.add_sensors(self.sampled_points)
        self._cache_size = -1
        self._rows_r: dict[bytes, np.ndarray] = {}

    @cached_property
    def source_points(self) -> np.ndarray:
        """Positions of the point sources, (n_points, dim), m."""
        points = [s.position[: self.model.dim] for s in point_sources(self.load_cases)]
        return np.array(points, dtype=float).reshape(-1, self.model.dim)

    @cached_property
    def sampled_points(self) -> np.ndarray:
        """Sensors, point sources, then holes at a position: the points whose
        rows ``N(x) V`` the evaluation needs. A point source's static correction
        ``(K − σM₀)⁻¹ N(x₀)`` is the one of a sensor at ``x₀``, and so is a
        hole's (its load is ``−Y p(x₀) N(x₀)``)."""
        holes = [o.position for o in self.openings if not o.spread]
        holes = np.array(holes, dtype=float).reshape(-1, self.model.dim)
        return np.vstack([self.sensors, self.source_points, holes])

    def point_rows_r(self, points: np.ndarray) -> np.ndarray:
        """``N(x_k) V`` (n_points × r) of points the basis covers, kept for the next call."""
        key = np.ascontiguousarray(points, dtype=float).tobytes()
        rows = self._rows_r.get(key)
        if rows is None or rows.shape[1] != self.basis.size:
            rows = self.basis.sensor_operator_r(points)
            if len(self._rows_r) >= 64:
                self._rows_r.clear()
            self._rows_r[key] = rows
        return rows

    @property
    def full_unit_loads(self) -> np.ndarray:
        """The loads without ``jωρ`` over every dof, (n_dofs, n_loads), m³/s."""
        return self.loads.T

    def _reduced_loads(self) -> np.ndarray:
        """``Vᵀ f_l`` of every load case, (r, n_loads), from the projected
        patch loads and the rows ``N(x₀) V`` of the point sources."""
        b = self.basis
        out = np.zeros((b.size, self.n_loads), dtype=complex)
        rows = b.sensor_operator_r(self.source_points) if len(self.source_points) else None
        k = 0
        for case_index, case in enumerate(self.load_cases):
            for s in case:
                if isinstance(s, PatchVelocity):
                    out[:, case_index] += s.velocity(self.model) * b.boundary_load_r[s.patch]
                else:
                    out[:, case_index] += complex(s.volume_velocity) * rows[k]
                    k += 1
        return out

    @property
    def operators(self) -> ReducedOperators:
        """The reduced operators of this functional, rebuilt when the basis grows."""
        b = self.basis
        if self._cache_size != b.size:
            names = self.model.patch_names
            bl = np.zeros((b.size, b.size))
            for m in range(len(names)):
                if self.less_reliable[m]:
                    bl += b.boundary_mass_r[names[m]]
            self._ops = ReducedOperators(
                stiffness=b.stiffness_r,
                mass=b.mass_r,
                boundary_mass={m: b.boundary_mass_r[p] for m, p in enumerate(names)},
                less_reliable=bl,
                unit_loads=self._reduced_loads(),
                sensors=b.sensor_operator_r(self.sensors),
            )
            # The matrices of the gradients' forms: the mass (sound speed) and
            # each material's summed boundary mass.
            summed = self._summed_materials()
            forms = [self._ops.mass]
            forms += [self._ops.summed_boundary_mass(index) for index in summed.values()]
            self._forms = (summed, forms)
            self._cache_size = b.size
        return self._ops

    def evaluate(
        self,
        frequency: float,
        measured: np.ndarray,
        admittance: Mapping[str, complex],
        fixed: Mapping[str, complex] | None = None,
        sound_speed: complex | None = None,
        load_gain: np.ndarray | None = None,
        path: CrePath = "C",
        fields: bool = False,
        densities: bool = False,
        hessian: bool = False,
        fit_gain: bool = True,
        points: np.ndarray | None = None,
        point_admittance: np.ndarray | None = None,
    ) -> CreResult:
        """``e²`` and its gradients at one frequency on the reduced basis.

        Parameters are those of :meth:`CreFunctional.evaluate`; ``path`` must be
        "C" (the reduced model has no enlarged system). ``grad_patch`` is NaN
        for patches without static corrections in the basis (their first-order
        effect would not be certified); add them with ``basis.add_patches``.
        Points of point admittances that the basis does not cover get their
        static corrections here (the basis grows; see :meth:`sampled_points`).
        """
        if path != "C":
            raise ValueError(f"the reduced CRE solves path 'C' only, got {path!r}")
        meas = self.checked_measured(frequency, measured)
        meas, load_gain = self.levelled(frequency, meas, load_gain)
        weights = self.measurement_weights(frequency)
        fixed, points, y = self.opening_terms(frequency, fixed, points, point_admittance)
        a = self.admittance_vector(admittance, fixed)
        self.check_patches(a)
        point_terms = None
        if points is not None and len(points):
            if not self.basis.covers_sensors(points):
                self.basis.add_sensors(points)
            point_terms = (self.point_rows_r(points), y)
        c = complex(self.model.fluid.wave_speed if sound_speed is None else sound_speed)
        gain = np.ones(self.n_loads) if load_gain is None else np.asarray(load_gain, complex)
        ops = self.operators
        summed, forms = self._forms
        free = self.free_gain if fit_gain else None
        out = solve_path_c(
            ops,
            float(frequency),
            a,
            c,
            self.model.fluid.density,
            gain,
            meas,
            self.beta,
            weights,
            self.dense_solver,
            forms,
            free,
            point_terms,
        )
        out.meas = meas
        out.point_terms = point_terms
        out.material_forms = dict(zip(summed, out.forms[1:], strict=True))
        res = self._result(out, fields, densities)
        if hessian:
            groups = [tuple(g) for g in self.material_groups()]
            with one_blas_thread():
                res.hessian = reduced_hessian(
                    self.operators, out, groups, self.model.fluid.density, self.beta
                )
        return res

    def _result(self, out: dict, fields: bool, densities: bool) -> CreResult:
        b, names = self.basis, self.model.patch_names
        x, lam, omega, c = out.x, out.lam, out.omega, out.c
        rho = self.model.fluid.density
        ops = self.operators
        wall = np.real(np.einsum("il,il->l", lam.conj(), out.bl_lam))
        resid = ops.sensors @ x - out.meas.T
        weights = self.measurement_weights(out.frequency)
        meas_part = self.beta * (weights @ (resid.real**2 + resid.imag**2))
        # ∂e²/∂a_p = −2ωρ λᴴ B_p x: one product of B_p with x per patch, made
        # only for the patches a caller asks for (a fit needs one or two of twelve);
        # a material's from the sum of its patches' B_p, which Z_r's terms share.
        grad_patch = PatchGradients(names, b, lam, x, omega * rho)
        forms = out.material_forms
        grad_material = {
            name: form_gradient(forms[name], omega * rho)
            if name in forms
            else sum(grad_patch[p] for p in patches)
            for name, patches in self.materials.items()
        }
        mass_form = out.forms[0]
        dz = 2 * omega**2 / c**3 * mass_form
        lf = np.sum(lam.conj() * out.f_r, axis=0)
        grad_load = np.empty((len(lf), 2))  # [−2 Re(λᴴf), −2 Re(j λᴴf)] per load
        grad_load[:, 0], grad_load[:, 1] = -2 * lf.real, 2 * lf.imag
        res = CreResult(
            frequency=out.frequency,
            e2=wall + meas_part,
            measurement_part=meas_part,
            wall_part=wall,
            # As the full path: no floor without real noise levels (W = I).
            noise_floor=out.noise_floor if getattr(self, "noise_known", True) else np.nan,
            grad_material=grad_material,
            grad_patch=grad_patch,
            grad_sound_speed=np.array([2 * dz.real, 2 * (1j * dz).real]),
            grad_load=grad_load,
            gain=out.gain,
        )
        if out.point_terms is not None:
            rows = out.point_terms[0]
            # ∂e²/∂Y_k = −2ωρ Σ_l conj(r_k λ_l)(r_k x_l), r_k = N(x_k)V.
            forms = np.sum(np.conj(rows @ lam) * (rows @ x), axis=1)
            res.grad_point = np.array([form_gradient(f, omega * rho) for f in forms])
        if fields or densities:
            lam_full = b.vectors @ lam
            if fields:
                res.pressure = b.vectors @ x
                res.multiplier = lam_full
            if densities:
                core = self.model._core
                lam_c = np.ascontiguousarray(lam_full, dtype=complex)
                res.facet_density = {
                    names[m]: _core.facet_densities(core, lam_c, m)
                    for m in range(len(names))
                    if self.less_reliable[m]
                }
        return res

    def _summed_materials(self) -> dict[str, tuple[int, ...]]:
        """The sorted patch indices of each material whose patches all have
        static corrections (the others' gradients are NaN, patch by patch)."""
        names, patches = self.model.patch_names, self.basis.patches
        return {
            name: tuple(sorted(names.index(p) for p in ps))
            for name, ps in self.materials.items()
            if all(p in patches for p in ps)
        }

    # -- input checks ----------------------------------------------------------
    def check_patches(self, a: np.ndarray) -> None:
        names = self.model.patch_names
        missing = [names[m] for m in np.flatnonzero(a) if names[m] not in self.basis.patches]
        if missing:
            raise ValueError(
                f"patch(es) {', '.join(map(repr, missing))} carry an admittance but have no "
                "static correction in the reduced basis, so the reduced CRE would not be "
                "certified there; build the basis with patches=[...] including them or call "
                "basis.add_patches([...])"
            )


def contract(matrix: np.ndarray, lam: np.ndarray, x: np.ndarray) -> complex:
    """``Σ_l λ_lᴴ B x_l`` for a real ``B`` (r × r) and complex ``λ``, ``x`` (r × n_loads)."""
    return complex(np.sum(lam.conj() * real_times(matrix, x)))


def admittance_gradient(
    matrix: np.ndarray, lam: np.ndarray, x: np.ndarray, omega_rho: float
) -> np.ndarray:
    """``[∂e²/∂Re a, ∂e²/∂Im a]`` for one admittance on the boundary mass ``matrix``:
    ``∂e²/∂a = −2ωρ λᴴ B x`` split into its real and imaginary directions."""
    return form_gradient(contract(matrix, lam, x), omega_rho)


def form_gradient(form: complex, omega_rho: float) -> np.ndarray:
    """:func:`admittance_gradient` from the form ``λᴴ B x`` (summed over loads)."""
    return np.array([-2 * omega_rho * form.imag, -2 * omega_rho * form.real])


class PatchGradients(Mapping):
    """``grad_patch`` of a reduced evaluation: ``[∂e²/∂Re a, ∂e²/∂Im a]`` per patch,
    computed on first access (NaN for patches without static corrections).

    Pickles as the plain dict of every patch's gradient.
    """

    def __init__(self, names, basis, lam: np.ndarray, x: np.ndarray, omega_rho: float):
        self._names, self._basis, self._wr = list(names), basis, omega_rho
        self._lam, self._x = lam, x
        self._done: dict[str, np.ndarray] = {}

    def __getitem__(self, p: str) -> np.ndarray:
        if p not in self._done:
            if p not in self._names:
                raise KeyError(p)
            if p in self._basis.patches:
                self._done[p] = self._gradient(self._basis.boundary_mass_r[p])
            else:
                self._done[p] = np.full(2, np.nan)
        return self._done[p]

    def _gradient(self, matrix: np.ndarray) -> np.ndarray:
        return admittance_gradient(matrix, self._lam, self._x, self._wr)

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __reduce__(self):
        return (dict, (dict(self.items()),))
