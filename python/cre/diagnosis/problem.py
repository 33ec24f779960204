"""The diagnosis problem: one model state against measurements at a set of frequencies.

A :class:`ModelState` is the user's model as the CRE sees it at each diagnosis
frequency: the admittance of every patch, the sound speed and the gain of
every load case. Effects (:mod:`cre.diagnosis.effects`) map a state and their
parameters onto a new state, so revisions compose by applying effects in turn.
Every evaluation goes through ``functional.evaluate`` with all admittances
passed as ``fixed`` patch values, so any object with the interface of
:class:`cre.functional.CreFunctional` (the reduced one included) can be used.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from cre import _core
from cre.admittance.openings import opening_walls, point_openings
from cre.diagnosis.moved import moved_functional
from cre.functional import CreFunctional, CreResult
from cre.reduced import ReducedCreFunctional


@dataclass
class ModelState:
    """The model at the diagnosis frequencies.

    Attributes
    ----------
    admittance : ndarray of complex, shape (n_freqs, n_patches)
        Wall admittance of every patch, m/(Pa·s) (0: rigid).
    sound_speed : ndarray of complex, shape (n_freqs,)
        Sound speed, m/s (complex: bulk damping).
    load_gain : ndarray of complex, shape (n_freqs, n_loads)
        Gain on each load case's sources (1: as nominal).
    density_ratio : ndarray, shape (n_freqs,)
        ``ρ'/ρ`` of an air-temperature change, which the functional (fixed
        ``ρ``) sees as a gain on loads and admittances.
    effects : tuple of str
        Descriptions of the effects applied so far.
    points : ndarray, shape (n_points, dim)
        Positions of the holes at a place (point admittances), m.
    point_admittance : ndarray of complex, shape (n_freqs, n_points)
        Their volume-velocity admittances ``Y``, m³/(Pa·s).
    sensor_offset : ndarray, shape (n_sensors, dim), optional
        Where each microphone really is, relative to where the study says, m
        (None: where it says).
    source_offset : ndarray, shape (n_point_sources, dim), optional
        The same for the point sources.
    """

    admittance: np.ndarray
    sound_speed: np.ndarray
    load_gain: np.ndarray
    density_ratio: np.ndarray | None = None
    effects: tuple[str, ...] = ()
    points: np.ndarray | None = None
    point_admittance: np.ndarray | None = None
    sensor_offset: np.ndarray | None = None
    source_offset: np.ndarray | None = None

    def __post_init__(self):
        if self.density_ratio is None:
            self.density_ratio = np.ones(len(self.sound_speed))
        if self.points is None:
            self.points = np.zeros((0, 3))
        if self.point_admittance is None:
            self.point_admittance = np.zeros((len(self.sound_speed), len(self.points)), complex)

    @property
    def moved(self) -> bool:
        """Whether a sensor or a point source is elsewhere than the study says."""
        return any(o is not None and np.any(o) for o in (self.sensor_offset, self.source_offset))

    def copy(self, **changes) -> ModelState:
        """A copy with some fields replaced (arrays are copied)."""

        def own(a):
            return None if a is None else a.copy()

        base = replace(
            self,
            admittance=self.admittance.copy(),
            sound_speed=self.sound_speed.copy(),
            load_gain=self.load_gain.copy(),
            density_ratio=self.density_ratio.copy(),
            points=self.points.copy(),
            point_admittance=self.point_admittance.copy(),
            sensor_offset=own(self.sensor_offset),
            source_offset=own(self.source_offset),
        )
        return replace(base, **changes)

    def with_point(self, position, admittance: np.ndarray) -> ModelState:
        """A copy with one more point admittance at ``position`` (m), ``Y`` per frequency."""
        pos = np.asarray(position, dtype=float).reshape(1, -1)
        points = np.vstack([self.points.reshape(-1, pos.shape[1]), pos])
        y = np.column_stack([self.point_admittance, np.asarray(admittance, dtype=complex)])
        return self.copy(points=points, point_admittance=y)


@dataclass
class Evaluation:
    """``e²`` of a state at every frequency, with the per-frequency results."""

    results: list[CreResult]

    @property
    def e2(self) -> np.ndarray:
        """``Σ_l e²_l`` per frequency."""
        return np.array([r.total for r in self.results])

    @property
    def floor(self) -> np.ndarray:
        """Noise floor of ``Σ_l e²_l`` per frequency."""
        return np.array([r.noise_floor * len(r.e2) for r in self.results])

    @property
    def total(self) -> float:
        return float(self.e2.sum())

    @property
    def total_floor(self) -> float:
        return float(self.floor.sum())


@dataclass
class Problem:
    """The functional, the diagnosis frequencies and the measurements.

    Parameters
    ----------
    functional : CreFunctional or compatible
        The CRE of the user's model (its materials are the less reliable walls).
    freqs : array_like, shape (n_freqs,)
        Diagnosis frequencies, Hz.
    measured : array_like, shape (n_freqs, n_loads, n_sensors)
        Measured FRFs, Pa·s/m.
    noise_known : bool
        Whether the functional's weights are ``1/σ²`` of the real noise; if
        not, the noise level is estimated from the best fit.
    """

    functional: CreFunctional
    freqs: np.ndarray
    measured: np.ndarray
    noise_known: bool = True
    cache: dict = field(default_factory=dict, repr=False)
    #: CRE evaluations made so far (one per frequency and state).
    evaluations: int = field(default=0, repr=False)

    def __post_init__(self):
        self.freqs = np.asarray(self.freqs, dtype=float).ravel()
        self.measured = np.asarray(self.measured, dtype=complex)
        f = self.functional
        if self.measured.shape != (len(self.freqs), f.n_loads, f.n_sensors):
            raise ValueError(
                f"measurements have shape {self.measured.shape}; expected ({len(self.freqs)} "
                f"frequencies, {f.n_loads} load cases, {f.n_sensors} sensors)"
            )

    @property
    def model(self):
        return self.functional.model

    @property
    def patch_names(self) -> list[str]:
        return list(self.functional.model.patch_names)

    @property
    def rho_c(self) -> float:
        """Characteristic impedance of the nominal fluid, Pa·s/m (normalizes admittances)."""
        return self.model.fluid.impedance

    @property
    def n_data(self) -> int:
        """Number of complex measured values."""
        return int(self.measured.size)

    def driven_patches(self) -> list[str]:
        """Patches that carry a load in some load case."""
        return self.functional.driven_patches

    def material_patches(self) -> list[str]:
        return [p for ps in self.functional.materials.values() for p in ps]

    def nominal_state(
        self,
        admittance: Mapping[str, complex | Callable] | None = None,
        sound_speed: complex | None = None,
    ) -> ModelState:
        """The state of given patch admittances (constants or functions of Hz),
        with the functional's openings (holes, :mod:`cre.admittance.openings`).

        Parameters
        ----------
        admittance : mapping of str to complex or callable, optional
            Admittance per patch, m/(Pa·s); patches not named are rigid (or
            carry their spread openings).
        sound_speed : complex, optional
            Default: the model fluid's.
        """
        fx = self.functional
        walls = opening_walls(self.model, getattr(fx, "openings", ()), self.freqs)
        table = self.model.admittance_table(self.freqs, {**walls, **(admittance or {})})
        c = self.model.fluid.wave_speed if sound_speed is None else sound_speed
        points, y = point_openings(self.model, getattr(fx, "openings", ()), self.freqs)
        return ModelState(
            admittance=table,
            sound_speed=np.full(len(self.freqs), complex(c)),
            load_gain=np.ones((len(self.freqs), fx.n_loads), dtype=complex),
            points=points,
            point_admittance=y,
        )

    def set_data_levels(self, state: ModelState) -> None:
        """With every load of unknown gain, express the measurements per unit
        source at the gains that fit ``state`` (see
        :meth:`cre.functional.CreFunctional.set_data_level`), once for the
        whole diagnosis so that every candidate is measured in the same units."""
        fx = self.functional
        if not (fx.free_gain and all(fx.free_gain)):
            return
        for i, f in enumerate(self.freqs):
            fixed = dict(zip(self.patch_names, state.admittance[i], strict=True))
            fx.set_data_level(
                f,
                self.measured[i],
                {},
                fixed=fixed,
                sound_speed=state.sound_speed[i],
                **self.point_arguments(i, state),
            )

    def _arguments(self, i: int, state: ModelState) -> dict:
        """What an evaluation of ``state`` at the ``i``-th frequency is given."""
        return dict(
            frequency=self.freqs[i],
            measured=self.measured[i],
            admittance={},
            fixed=dict(zip(self.patch_names, state.admittance[i], strict=True)),
            sound_speed=state.sound_speed[i],
            load_gain=state.load_gain[i],
            **self.point_arguments(i, state),
        )

    def evaluate_at(
        self,
        i: int,
        state: ModelState,
        fields: bool = False,
        densities: bool = False,
        functional: CreFunctional | None = None,
    ) -> CreResult:
        """The CRE of ``state`` at the ``i``-th frequency."""
        self.evaluations += 1
        fx = functional or self.functional_for(state)
        return fx.evaluate(**self._arguments(i, state), fields=fields, densities=densities)

    def evaluate_full_at(self, i: int, state: ModelState) -> CreResult:
        """The full-order CRE of ``state`` at the ``i``-th frequency.

        For a reduced functional this is the check of its answer (one sparse
        factorization); for a full-order one it is :meth:`evaluate_at`.
        """
        return CreFunctional.evaluate(self.functional_for(state), **self._arguments(i, state))

    def point_arguments(self, i: int, state: ModelState) -> dict:
        """The state's point admittances at the ``i``-th frequency, as evaluate takes them."""
        return {
            "points": state.points.reshape(-1, self.model.dim),
            "point_admittance": state.point_admittance[i],
        }

    def cover_points(self, points: np.ndarray) -> None:
        """Give a reduced basis the static corrections of holes at ``points`` (m)
        before the fits, so that every fit (here or on a worker, which receives
        the basis frozen) evaluates on the same basis; nothing for full order."""
        pts = np.asarray(points, dtype=float).reshape(-1, self.model.dim)
        if self.is_reduced and len(pts) and not self.functional.basis.covers_sensors(pts):
            self.functional.basis.add_sensors(pts)

    def functional_for(self, state: ModelState) -> CreFunctional:
        """The functional that samples and drives where ``state`` puts the sensors and
        point sources (the problem's own when nothing moved; see
        :mod:`cre.diagnosis.moved`). The last few are kept."""
        if not state.moved:
            return self.functional
        key = (
            "moved",
            _bytes(state.sensor_offset),
            _bytes(state.source_offset),
            getattr(getattr(self.functional, "basis", None), "size", None),
        )
        return self.recent(
            key,
            lambda: moved_functional(self.functional, state.sensor_offset, state.source_offset),
            keep=4,
        )

    def recent(self, key: tuple, make: Callable[[], object], keep: int):
        """``make()`` kept in :attr:`cache` under ``key``, with the last ``keep``
        values whose key starts as this one does (older ones dropped)."""
        if key not in self.cache:
            kind = key[:1]
            same = [k for k in self.cache if isinstance(k, tuple) and k[:1] == kind]
            for old in same[: max(len(same) - keep + 1, 0)]:
                del self.cache[old]
            self.cache[key] = make()
        return self.cache[key]

    @property
    def is_reduced(self) -> bool:
        """Whether the functional evaluates on a reduced basis."""
        return isinstance(self.functional, ReducedCreFunctional)

    def evaluate(self, state: ModelState, **kw) -> Evaluation:
        """The CRE of ``state`` at every frequency.

        On a small full-order model, whose core calls run on one thread each,
        the frequencies are evaluated by as many threads as the core has (the
        GIL is released inside each call); each evaluation is the same, so the
        results are the same bits as one after the other.
        """
        fx = self.functional_for(state)  # here: it may fill the cache
        n = len(self.freqs)
        self.evaluations += n
        threads = self._frequency_threads(fx)

        def one(i: int) -> CreResult:
            return fx.evaluate(**self._arguments(i, state), **kw)

        if threads < 2:
            return Evaluation([one(i) for i in range(n)])
        return Evaluation(list(_frequency_pool(os.getpid(), threads).map(one, range(n))))

    def _frequency_threads(self, fx: CreFunctional) -> int:
        """Threads for the frequencies of one evaluation (1: one after the other)."""
        if len(self.freqs) < 2 or isinstance(fx, ReducedCreFunctional):
            return 1
        threads = _core.num_threads()
        if threads < 2 or not fx.model._core.calls_on_one_thread():
            return 1
        return min(threads, len(self.freqs))


@lru_cache(maxsize=2)
def _frequency_pool(pid: int, threads: int) -> ThreadPoolExecutor:
    """The threads of :meth:`Problem.evaluate`, per process (``pid``: a forked
    worker does not inherit its parent's threads) and thread count."""
    return ThreadPoolExecutor(max_workers=threads, thread_name_prefix="cre-frequencies")


def _bytes(a) -> bytes | None:
    return None if a is None else np.ascontiguousarray(a, dtype=float).tobytes()


def chi2_scale(problem: Problem, floor: float, best_total: float | None = None) -> float:
    """Factor that turns ``Σe²`` into a complex χ²-like misfit (expectation ``n_data``).

    With known noise, ``E[Σe²] = floor`` for a correct model, so ``n_data/floor``
    makes the misfit count data points; with unknown noise, the best fit's
    ``Σe²`` stands for the floor.
    """
    ref = floor if problem.noise_known or best_total is None else best_total
    return problem.n_data / max(ref, 1e-300)
