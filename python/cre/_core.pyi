"""Type stubs of the compiled core (``rust/python/``)."""

from typing import Literal

import numpy as np
import numpy.typing as npt

#: The CSR arrays (indptr, indices, data) of the rows N(x_k) of point admittances.
_Csr = tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]

class CoreError(ValueError): ...
class MeshError(CoreError): ...
class SensorOutsideError(CoreError): ...
class SingularSystemError(CoreError): ...

def set_num_threads(n: int) -> None: ...
def num_threads() -> int: ...

class SensorRows:
    """A sensor operator ``Π`` kept in the core (``Discretization.sensor_rows``)."""

    @property
    def n_sensors(self) -> int: ...

class CreEvaluation:
    """One CRE evaluation (``Discretization.cre_evaluate``); gradients of the
    total ``Σ_l e²_l``, as ``[∂/∂Re, ∂/∂Im]`` pairs."""

    @property
    def e2(self) -> npt.NDArray[np.float64]: ...
    @property
    def measurement_part(self) -> npt.NDArray[np.float64]: ...
    @property
    def wall_part(self) -> npt.NDArray[np.float64]: ...
    @property
    def noise_floor(self) -> float: ...
    @property
    def gain(self) -> npt.NDArray[np.complex128]: ...
    @property
    def grad_admittance(self) -> npt.NDArray[np.float64]: ...
    @property
    def grad_point(self) -> npt.NDArray[np.float64]: ...
    @property
    def grad_sound_speed(self) -> npt.NDArray[np.float64]: ...
    @property
    def grad_load(self) -> npt.NDArray[np.float64]: ...
    @property
    def pressure(self) -> npt.NDArray[np.complex128] | None: ...
    @property
    def multiplier(self) -> npt.NDArray[np.complex128] | None: ...
    @property
    def hessian(self) -> npt.NDArray[np.float64] | None: ...
    @property
    def facet_density(self) -> list[npt.NDArray[np.float64]] | None: ...

class Discretization:
    def __init__(
        self,
        points: npt.NDArray[np.float64],
        cells: npt.NDArray[np.int64],
        patches: list[npt.NDArray[np.int64]],
        order: int,
    ) -> None: ...
    @property
    def n_dofs(self) -> int: ...
    @property
    def n_vertices(self) -> int: ...
    @property
    def dim(self) -> int: ...
    @property
    def order(self) -> int: ...
    @property
    def nnz(self) -> int: ...
    def ldlt_factor_entries(self) -> int | None: ...
    def calls_on_one_thread(self) -> bool: ...
    def dof_coordinates(self) -> npt.NDArray[np.float64]: ...
    def cells(self) -> npt.NDArray[np.int64]: ...
    def pattern(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]: ...
    def stiffness(self) -> npt.NDArray[np.float64]: ...
    def unit_mass(self) -> npt.NDArray[np.float64]: ...
    def product_real(
        self, values: npt.NDArray[np.float64], x: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]: ...
    def product_complex(
        self, values: npt.NDArray[np.complex128], x: npt.NDArray[np.complex128]
    ) -> npt.NDArray[np.complex128]: ...
    def boundary_mass(self, m: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]: ...
    def boundary_load(self, m: int) -> npt.NDArray[np.float64]: ...
    def patch_facets(self, m: int) -> npt.NDArray[np.int64]: ...
    def facet_measures(self, m: int) -> npt.NDArray[np.float64]: ...
    def sensor_operator(
        self, points: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]: ...
    def sensor_rows(
        self,
        indptr: npt.NDArray[np.int64],
        indices: npt.NDArray[np.int64],
        data: npt.NDArray[np.float64],
    ) -> SensorRows: ...
    def analyze(self) -> None: ...
    def set_fill_ordering(self, order: npt.NDArray[np.int64]) -> None: ...
    @property
    def has_fill_ordering(self) -> bool: ...
    def set_factorization(self, kind: Literal["ldlt", "lu"]) -> None:
        """``"ldlt"`` (the default, with its fallback to LU) or ``"lu"`` for every
        later factorization of ``Z`` on this discretization."""
    @property
    def factorization(self) -> Literal["ldlt", "lu"]: ...
    def sensor_pressures(
        self,
        frequencies: npt.NDArray[np.float64],
        density: float,
        sound_speed: complex,
        admittances: npt.NDArray[np.complex128],
        loads: npt.NDArray[np.complex128],
        sensors: SensorRows,
        points: _Csr | None = None,
        point_admittances: npt.NDArray[np.complex128] | None = None,
    ) -> npt.NDArray[np.complex128]:
        """Sensor pressures (n_freqs, n_loads, n_sensors) for ``loads``, the
        volume-velocity distribution of each load case (n_loads × n_dofs, m³/s
        per shape function; the load vector is ``jωρ`` times a row)."""
    def solve(
        self,
        frequency: float,
        density: float,
        sound_speed: complex,
        admittances: npt.NDArray[np.complex128],
        rhs: npt.NDArray[np.complex128],
        op: str = "N",
        points: _Csr | None = None,
        point_admittances: npt.NDArray[np.complex128] | None = None,
    ) -> npt.NDArray[np.complex128]: ...
    def cre_evaluate(
        self,
        sensors: SensorRows,
        frequency: float,
        density: float,
        sound_speed: complex,
        admittances: npt.NDArray[np.complex128],
        less_reliable: list[bool],
        loads: npt.NDArray[np.complex128],
        measured: npt.NDArray[np.complex128],
        weights: npt.NDArray[np.float64],
        beta: float,
        path: Literal["A", "B", "C"] = "C",
        fields: bool = False,
        densities: bool = False,
        hessian_groups: list[list[int]] | None = None,
        free_gain: list[bool] | None = None,
        points: _Csr | None = None,
        point_admittances: npt.NDArray[np.complex128] | None = None,
    ) -> CreEvaluation:
        """One CRE evaluation; ``free_gain`` flags loads whose gain is fitted
        (path "C" only; the result's ``gain`` holds the factor applied to each);
        ``points`` and ``point_admittances`` (m³/(Pa·s)) add ``jωρ Y n nᵀ`` to
        ``Z``, and ``grad_point`` is the gradient in each ``Y``."""

class ShiftedFactor:
    """Sparse Cholesky of ``K − σ M₀`` (σ < 0), for the reduced basis."""

    @property
    def sigma(self) -> float: ...
    def solve(self, rhs: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...

def complex_combination(
    matrices: list[npt.NDArray[np.float64]], coefficients: npt.NDArray[np.complex128]
) -> npt.NDArray[np.complex128]: ...

#: Order from which ``symmetric_factor`` runs on the core's threads.
DENSE_THREADED_FROM: int

class SymmetricFactor:
    """``Z = L D Lᵀ`` of a dense complex-symmetric matrix, without pivoting."""

    @property
    def growth(self) -> float:
        """``max (|L||D||Lᵀ|) / max |Z|``: bounds the backward error of a solve."""
    def solve(self, rhs: npt.NDArray[np.complex128]) -> npt.NDArray[np.complex128]: ...

class DenseBuffers:
    """Storage a dense ``LDLᵀ`` leaves for the next one of its order."""

    def __init__(self) -> None: ...

def symmetric_factor(
    matrices: list[npt.NDArray[np.float64]],
    coefficients: npt.NDArray[np.complex128],
    buffers: DenseBuffers | None = None,
) -> SymmetricFactor | None:
    """``LDLᵀ`` of ``Σ c_t A_t`` for real symmetric ``A_t`` (lower triangles
    read); ``None`` if a pivot is zero or not finite. With ``buffers`` its
    storage is taken from them and given back when the factor is dropped."""

class ReducedPathC:
    """What :func:`reduced_path_c` returns (r × n_loads unless said)."""

    x0: npt.NDArray[np.complex128]  # the plain forward field of the scaled loads
    g_plain: npt.NDArray[np.complex128]  # Z_r⁻¹ Π_rᵀ, r × n_sensors
    blg: npt.NDArray[np.complex128]  # B_{L,r} G_r, r × n_sensors
    chol_lower: npt.NDArray[np.complex128]  # lower Cholesky factor of W⁻¹ + βS
    p0: npt.NDArray[np.complex128]  # forward sensor pressures, n_sensors × n_loads
    y: npt.NDArray[np.complex128]  # Λ = β G_r y, n_sensors × n_loads
    lam: npt.NDArray[np.complex128]  # the multiplier Λ
    bl_lam: npt.NDArray[np.complex128]  # B_{L,r} Λ
    x: npt.NDArray[np.complex128]  # the pressure P
    e2: npt.NDArray[np.float64]  # e² per load
    noise_floor: float  # expected e² of a right model
    gain: npt.NDArray[np.complex128]  # factor on each load (best for free gains, else 1)
    forms: npt.NDArray[np.complex128]  # Σ_l λ_lᴴ B x_l per form matrix
    factor: SymmetricFactor  # the LDLᵀ of Z_r

def reduced_path_c(
    matrices: list[npt.NDArray[np.float64]],
    coefficients: npt.NDArray[np.complex128],
    loads: npt.NDArray[np.complex128],
    sensors: npt.NDArray[np.float64],
    less_reliable: npt.NDArray[np.float64],
    measured: npt.NDArray[np.complex128],
    weights: npt.NDArray[np.float64],
    beta: float,
    forms: list[npt.NDArray[np.float64]],
    growth_limit: float,
    frequency: float,
    free_gain: list[bool] | None = None,
    buffers: DenseBuffers | None = None,
) -> ReducedPathC | None:
    """Path (C) on dense reduced operators in one call: ``Z_r = Σ c_t A_t``
    factorized (``LDLᵀ``), ``loads`` ``F_r`` (r × n_loads), ``sensors`` ``Π_r``
    (n_sensors × r), ``less_reliable`` ``B_{L,r}`` and the ``forms`` matrices
    symmetric r × r, ``measured`` (n_loads × n_sensors, Pa), ``weights`` the
    diagonal of ``W`` (1/Pa²); all C-contiguous. ``None`` when the ``LDLᵀ`` has a
    zero pivot or a growth above ``growth_limit``; else its
    :class:`ReducedPathC`. Raises ``SingularSystemError``
    (message, frequency in Hz) when ``Z_r`` or ``W⁻¹ + βS`` is singular."""

def factor_shifted(disc: Discretization, sigma: float) -> ShiftedFactor: ...
def facet_densities(
    disc: Discretization, multiplier: npt.NDArray[np.complex128], m: int
) -> npt.NDArray[np.float64]: ...
