"""The constitutive relation error (CRE) of a model against measurements.

One evaluation at one frequency gives ``e²`` (theory §3), its
measurement and wall parts, the noise floor, and the gradient with respect to
the admittance of every material and patch, the sound speed and each load
case's gain — all from the Rust core in one call with the GIL released.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from cre import _core
from cre.admittance.openings import Opening, check_openings, opening_walls, point_openings
from cre.fem.model import AcousticModel, SingularSystemError
from cre.fem.sources import driven_patches, load_cases, load_distribution, warn_near_sources

#: The solution paths of theory §4: the sensor space (fast), the eliminated 2N
#: system and the paper's enlarged system.
CrePath = Literal["A", "B", "C"]
PATHS: tuple[CrePath, ...] = get_args(CrePath)


@dataclass
class CreResult:
    """The CRE at one frequency.

    Attributes
    ----------
    frequency : float
        Hz.
    e2 : ndarray, shape (n_loads,)
        ``e²`` per load case.
    measurement_part, wall_part : ndarray, shape (n_loads,)
        ``β (ΠP − P̃)ᴴ W (ΠP − P̃)`` and ``ω²ρ² Σ ‖U_m − a_m P_m‖²`` per load case.
    noise_floor : float
        Expected ``e²`` per load case of a correct model whose measurements
        carry noise of covariance ``W⁻¹`` (NaN from paths A and B, and when
        the noise levels ``sigma`` were not given).
    grad_material : dict of str to ndarray, shape (2,)
        ``[∂e²/∂Re a, ∂e²/∂Im a]`` per material (a in m/(Pa·s)).
    grad_patch : dict of str to ndarray, shape (2,)
        The same per patch (every patch, including rigid ones).
    grad_sound_speed : ndarray, shape (2,)
        ``[∂e²/∂Re c, ∂e²/∂Im c]``.
    grad_load : ndarray, shape (n_loads, 2)
        Derivative with respect to ``Re ε, Im ε`` when load ``l`` is scaled by
        ``1 + ε``.
    grad_point : ndarray, shape (n_points, 2)
        ``[∂e²/∂Re Y, ∂e²/∂Im Y]`` of each point admittance ``Y`` (m³/(Pa·s)).
    gain : ndarray of complex, shape (n_loads,)
        The factor applied to each load on top of ``load_gain``: for a load
        of unknown gain (``free_gain``) the one that minimizes its ``e²``,
        else 1. The gradients are those at that gain, so they are the
        gradients of ``e²`` minimized over the free gains.
    pressure, multiplier : ndarray or None, shape (n_dofs, n_loads)
        The fields ``P`` and ``Λ`` when requested.
    facet_density : dict of str to ndarray
        Constitutive error density per facet (per unit area, Pa²/m²-like
        units of ``e²`` per m² in 3D), for less reliable patches, when requested.
    hessian : ndarray or None, shape (2 n_materials, 2 n_materials)
        When requested: the exact second derivatives of ``Σ_l e²_l`` in
        ``(Re a, Im a)`` of each material, in the order of ``materials``
        ((m/(Pa·s))⁻² times the units of ``e²``).
    """

    frequency: float
    e2: np.ndarray
    measurement_part: np.ndarray
    wall_part: np.ndarray
    noise_floor: float
    grad_material: dict[str, np.ndarray]
    grad_patch: dict[str, np.ndarray]
    grad_sound_speed: np.ndarray
    grad_load: np.ndarray
    pressure: np.ndarray | None = None
    multiplier: np.ndarray | None = None
    facet_density: dict[str, np.ndarray] = field(default_factory=dict)
    hessian: np.ndarray | None = None
    gain: np.ndarray | None = None
    grad_point: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def total(self) -> float:
        """``Σ_l e²_l``."""
        return float(self.e2.sum())

    @property
    def normalized(self) -> float:
        """``e²`` divided by its noise floor: near 1 means explained down to the noise."""
        return self.total / (self.noise_floor * len(self.e2))


class CreFunctional:
    """The CRE of one model, sensor set, excitation and reliability split.

    Everything that does not change between evaluations (the sensor operator,
    the load cases, the weights) is prepared once here.

    Parameters
    ----------
    model : AcousticModel
        The discretized cavity.
    sensors : array_like, shape (n_sensors, dim)
        Microphone positions, m.
    excitation : mapping, source or sequence of those
        The load cases (see :func:`cre.fem.sources.load_cases`), e.g.
        ``{"dashboard": 1.0}`` (a patch's normal velocity, m/s, into the
        cavity) or a :class:`cre.fem.sources.PointSource` (volume velocity, m³/s).
    materials : mapping of str to sequence of str
        The patches that share one unknown admittance, by material name.
    sigma : array_like or float, optional
        Measurement noise standard deviation per sensor (Pa per unit velocity,
        the unit of the measured FRFs); ``W = diag(1/σ²)``. Default: ``W = I``
        (the paper).
    r : float
        Confidence in the measurements, ``0 ≤ r < 1``; ``β = r/(1 − r)``
        (default 0.5, ``β = 1``).
    less_reliable : sequence of str or "materials" or "all"
        Patches whose wall law is less reliable: those of the materials (the
        default), every patch (for error localization), or a list.
    sensor_names : sequence of str, optional
        Names used in error messages.
    free_gain : sequence of bool, optional
        Per load case, whether its gain is unknown (a loudspeaker of unknown
        sensitivity, FRFs per volt): every evaluation then fits it. ``e²``
        is a quadratic form in a load's gain, so the best gain is exact and
        costs no extra solve (see ``CreResult.gain``). Default: all known.
    openings : sequence of Opening, optional
        Holes the model has (:mod:`cre.admittance.openings`): those at a position are
        point admittances of every evaluation that does not give its own
        ``points``; those spread over a patch give it their admittance unless
        the evaluation's ``fixed`` names the patch.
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
        openings: Sequence[Opening] = (),
    ):
        if not (np.isfinite(r) and 0.0 <= r < 1.0):
            raise ValueError(f"r (confidence in the measurements) must be in [0, 1), got {r!r}")
        self.model = model
        self.r = float(r)
        self.beta = self.r / (1.0 - self.r)
        self.sensors = np.atleast_2d(np.asarray(sensors, dtype=float))
        ns = len(self.sensors)
        self.sensor_names = (
            list(sensor_names) if sensor_names is not None else [f"s{i}" for i in range(ns)]
        )
        self.place_sensors(self.sensors)
        #: The load cases, as sources (:mod:`cre.fem.sources`).
        self.load_cases = load_cases(excitation)
        #: Their volume-velocity distributions on the dofs, (n_loads, n_dofs), m³/s.
        self.loads = load_distribution(model, self.load_cases)
        warn_near_sources(model, self.load_cases, self.sensors, self.sensor_names)
        free = [False] * len(self.load_cases) if free_gain is None else [bool(g) for g in free_gain]
        if len(free) != len(self.load_cases):
            raise ValueError(
                f"free_gain has {len(free)} flags for {len(self.load_cases)} load cases"
            )
        #: Which load cases have an unknown gain, fitted at every evaluation.
        self.free_gain = free
        #: Per frequency (Hz), the level of the measurements (see :meth:`set_data_level`).
        self.data_level: dict[float, float] = {}
        self.materials = {name: list(patches) for name, patches in materials.items()}
        for name, patches in self.materials.items():
            if not patches:
                raise ValueError(f"material {name!r} has no patches")
            for p in patches:
                model.patch_index(p)
        self.weights = _weights(sigma, ns)
        #: Whether W holds real noise levels; without them the noise floor
        #: (and e² normalized by it) has no meaning.
        self.noise_known = sigma is not None
        if isinstance(less_reliable, str):
            if less_reliable == "materials":
                names = [p for ps in self.materials.values() for p in ps]
            elif less_reliable == "all":
                names = list(model.patch_names)
            else:
                raise ValueError(
                    f"less_reliable must be 'materials', 'all' or a list of patches, "
                    f"got {less_reliable!r}"
                )
        else:
            names = list(less_reliable)
        self.less_reliable = [False] * len(model.patch_names)
        for p in names:
            self.less_reliable[model.patch_index(p)] = True
        fitted = [p for ps in self.materials.values() for p in ps]
        check_openings(model, openings, forbidden=fitted)
        #: The model's holes (see :mod:`cre.admittance.openings`).
        self.openings = tuple(openings)
        self._rows: dict[bytes, tuple] = {}

    def opening_terms(self, frequency: float, fixed, points, point_admittance):
        """The patch admittances and point admittances of an evaluation: the
        spread openings under ``fixed``, the openings at a position unless
        ``points`` is given. Returns (fixed, points, point_admittance)."""
        if self.openings:
            walls = {
                p: complex(v[0])
                for p, v in opening_walls(self.model, self.openings, [frequency]).items()
            }
            fixed = {**walls, **(fixed or {})}
        if points is None:
            if not any(not o.spread for o in self.openings):
                return fixed, None, None
            points, values = point_openings(self.model, self.openings, [frequency])
            return fixed, points, values[0]
        points = np.asarray(points, dtype=float).reshape(-1, self.model.dim)
        y = np.asarray(point_admittance, dtype=complex).reshape(-1)
        if len(y) != len(points):
            raise ValueError(f"{len(y)} point admittances for {len(points)} points")
        if not np.all(np.isfinite(y)):
            raise ValueError("a point admittance is not finite")
        return fixed, points, y

    def point_rows(self, points: np.ndarray) -> tuple:
        """The CSR arrays of the rows ``N(x_k)`` at ``points``, kept for the next call."""
        key = np.ascontiguousarray(points, dtype=float).tobytes()
        rows = self._rows.get(key)
        if rows is None:
            pi = self.model.sensor_operator(points, what="hole")
            rows = (pi.indptr.astype(np.int64), pi.indices.astype(np.int64), pi.data)
            if len(self._rows) >= 64:
                self._rows.clear()
            self._rows[key] = rows
        return rows

    @property
    def n_loads(self) -> int:
        return len(self.load_cases)

    @property
    def driven_patches(self) -> list[str]:
        """The patches that move in some load case."""
        return driven_patches(self.load_cases)

    @property
    def n_sensors(self) -> int:
        return len(self.sensors)

    def set_data_level(
        self,
        frequency: float,
        measured: np.ndarray,
        admittance,
        fixed=None,
        sound_speed: complex | None = None,
        points=None,
        point_admittance=None,
    ) -> float:
        """Express the measurements at ``frequency`` per unit of the model's sources.

        When every load case has an unknown gain (FRFs per volt), the data's
        level is set by the loudspeakers' sensitivity, not by the model's unit
        sources; and the balance of the CRE's two terms is not unit-free (the
        wall term scales with the loads squared, the weighted measurement
        term does not). So the measurements are divided by the level
        ``s = (Π_l |g_l|)^(1/n)`` of the gains that fit this state, and their
        weights multiplied by ``s²``: the data are then per unit source, as
        calibrated FRFs per volume velocity would be, and the CRE weighs them
        the same way. Gains, gradients and ``e²`` of later evaluations at this
        frequency are of the data so expressed.

        Returns the level (1 when some gain is known: nothing is changed).
        """
        level = 1.0
        if self.free_gain and all(self.free_gain):
            self.data_level.pop(float(frequency), None)
            res = self.evaluate(
                frequency,
                measured,
                admittance,
                fixed=fixed,
                sound_speed=sound_speed,
                points=points,
                point_admittance=point_admittance,
            )
            mags = np.abs(res.gain)
            if np.all(np.isfinite(mags) & (mags > 0)):
                level = float(np.exp(np.mean(np.log(mags))))
            self.data_level[float(frequency)] = level
        return level

    def place_sensors(self, positions: np.ndarray) -> None:
        """Put the microphones at ``positions`` (n_sensors × dim, m): the sensor
        operator ``Π`` (:attr:`sensor_matrix`, sparse n_sensors × n_dofs) and its
        rows registered with the core are made again."""
        self.sensors = np.atleast_2d(np.asarray(positions, dtype=float))
        #: ``Π``: the pressure at each sensor from the dofs (sparse, n_sensors × n_dofs).
        self.sensor_matrix = self.model.sensor_operator(self.sensors, self.sensor_names)
        self._sensor_rows = self.model.sensor_rows(self.sensor_matrix)

    def measurement_weights(self, frequency: float) -> np.ndarray:
        """The diagonal of ``W`` at ``frequency``: ``1/σ²`` times the data level squared."""
        s = self.data_level.get(float(frequency), 1.0)
        return self.weights if s == 1.0 else self.weights * s**2

    def levelled(self, frequency: float, meas: np.ndarray, load_gain):
        """The measurements and load gains of an evaluation in the units of the data level."""
        s = self.data_level.get(float(frequency), 1.0)
        gain = None if load_gain is None else np.asarray(load_gain, dtype=complex)
        if s == 1.0:
            return meas, gain
        return meas / s, (np.ones(self.n_loads, dtype=complex) if gain is None else gain) / s

    def admittance_vector(
        self,
        admittance: Mapping[str, complex],
        fixed: Mapping[str, complex] | None = None,
    ) -> np.ndarray:
        """Admittance of every patch from per-material values and fixed patch values."""
        a = np.zeros(len(self.model.patch_names), dtype=complex)
        for p, value in (fixed or {}).items():
            a[self.model.patch_index(p)] = value
        for name, value in admittance.items():
            if name not in self.materials:
                raise ValueError(
                    f"unknown material {name!r}; the materials are {', '.join(self.materials)}"
                )
            for p in self.materials[name]:
                a[self.model.patch_index(p)] = value
        if not np.all(np.isfinite(a)):
            raise ValueError("an admittance is not finite")
        return a

    def checked_measured(self, frequency: float, measured: np.ndarray) -> np.ndarray:
        """The measurements as (n_loads, n_sensors), or a ValueError naming what is wrong."""
        if not (np.isfinite(frequency) and frequency > 0):
            raise ValueError(f"the frequency must be finite and > 0 Hz, got {frequency!r}")
        meas = np.asarray(measured, dtype=complex)
        meas = meas.reshape(1, -1) if meas.ndim == 1 else meas
        if meas.shape != (self.n_loads, self.n_sensors):
            raise ValueError(
                f"measurements at {frequency:g} Hz have shape {np.shape(measured)}; expected "
                f"({self.n_loads} load cases, {self.n_sensors} sensors)"
            )
        bad = ~np.isfinite(meas)
        if bad.any():
            case, s = np.argwhere(bad)[0]
            raise ValueError(
                f"the measurement of sensor {self.sensor_names[s]!r} (load case {case}) at "
                f"{frequency:g} Hz is not finite"
            )
        return meas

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
        """``e²`` and its gradients at one frequency.

        Parameters
        ----------
        frequency : float
            Hz, > 0.
        measured : array_like, shape (n_loads, n_sensors) or (n_sensors,)
            Measured FRFs ``P̃`` (Pa per m/s of the driving panel).
        admittance : mapping of str to complex
            Admittance (m/(Pa·s)) of each material.
        fixed : mapping of str to complex, optional
            Admittance of other patches (not updated).
        sound_speed : complex, optional
            Overrides the fluid's (complex: bulk damping).
        load_gain : array_like, shape (n_loads,), optional
            Complex gain on each load case's sources (source calibration).
        path : {"C", "B", "A"}
            Solution path of theory §4: sensor space (fast), eliminated 2N
            system, or the paper's enlarged system.
        fields, densities : bool
            Also return ``P``, ``Λ`` / the facet error densities.
        hessian : bool
            Also return the exact Hessian in the materials' admittances, from
            the factor of ``Z`` already made (path "C" only): a few solves per
            material instead of four evaluations for central differences.
            With free gains it is the Hessian at the fitted gains held fixed.
        fit_gain : bool
            Fit the free gains (default); False keeps every load as given
            (``load_gain``), e.g. to differentiate with respect to the gains.
        points : array_like, shape (n_points, dim), optional
            Positions of point admittances (holes), m, on the walls; default
            the functional's openings at a position.
        point_admittance : array_like, shape (n_points,), optional
            Their volume-velocity admittances ``Y``, m³/(Pa·s): ``jωρ Y N(x)N(x)ᵀ``
            enters the system matrix.
        """
        if path not in PATHS:
            raise ValueError(f"path must be one of {PATHS}, got {path!r}")
        if hessian and path != "C":
            raise ValueError(f"the Hessian is computed on path 'C' only, got path {path!r}")
        meas = self.checked_measured(frequency, measured)
        meas, load_gain = self.levelled(frequency, meas, load_gain)
        fixed, points, y = self.opening_terms(frequency, fixed, points, point_admittance)
        a = self.admittance_vector(admittance, fixed)
        point_kw = {}
        if points is not None and len(points):
            point_kw = dict(points=self.point_rows(points), point_admittances=y)
        loads = self.loads
        if load_gain is not None:
            loads = loads * np.asarray(load_gain, dtype=complex).reshape(-1, 1)
        c = complex(self.model.fluid.wave_speed if sound_speed is None else sound_speed)
        try:
            out = self.model._core.cre_evaluate(
                self._sensor_rows,
                float(frequency),
                self.model.fluid.density,
                c,
                a,
                self.less_reliable,
                np.ascontiguousarray(loads),
                np.ascontiguousarray(meas),
                self.measurement_weights(frequency),
                self.beta,
                path=path,
                fields=fields,
                densities=densities,
                hessian_groups=self.material_groups() if hessian else None,
                free_gain=self.free_gain if fit_gain and any(self.free_gain) else None,
                **point_kw,
            )
        except _core.SingularSystemError as err:
            raise SingularSystemError(err.args[0], err.args[1]) from None
        except _core.CoreError as err:
            raise ValueError(str(err)) from None
        names = self.model.patch_names
        grad_patch = {p: out.grad_admittance[m] for m, p in enumerate(names)}
        grad_material = {
            name: sum(grad_patch[p] for p in patches) for name, patches in self.materials.items()
        }
        dens = {}
        if densities:
            dens = {p: d for p, d in zip(names, out.facet_density, strict=True) if len(d)}
        return CreResult(
            frequency=float(frequency),
            e2=out.e2,
            measurement_part=out.measurement_part,
            wall_part=out.wall_part,
            noise_floor=out.noise_floor if self.noise_known else float("nan"),
            grad_material=grad_material,
            grad_patch=grad_patch,
            grad_sound_speed=out.grad_sound_speed,
            grad_load=out.grad_load,
            pressure=out.pressure,
            multiplier=out.multiplier,
            facet_density=dens,
            hessian=out.hessian,
            gain=out.gain,
            grad_point=out.grad_point,
        )

    def material_groups(self) -> list[list[int]]:
        """The patch indices of each material, in the order of ``materials``."""
        return [sorted(self.model.patch_index(p) for p in ps) for ps in self.materials.values()]


def _weights(sigma: float | np.ndarray | None, n_sensors: int) -> np.ndarray:
    if sigma is None:
        return np.ones(n_sensors)
    s = np.broadcast_to(np.asarray(sigma, dtype=float), (n_sensors,))
    bad = ~(np.isfinite(s) & (s > 0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"the noise level sigma of sensor {i} must be finite and > 0, got {s[i]!r}"
        )
    return np.ascontiguousarray(1.0 / s**2)
