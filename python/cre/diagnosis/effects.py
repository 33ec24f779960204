"""Effects: physical extensions that a model can be given, and the ones on the whole cavity.

An :class:`Effect` has a name from the diagnosis contract (``absorber``,
``admittance_model``, ``panel``, ``leak``, ``sound_speed``, ``bulk_damping``,
``source_gain``, ``sensor_position``), a target (a patch, a material or None),
bounded parameters with a default start, and :meth:`Effect.apply`, which maps
a :class:`~cre.diagnosis.problem.ModelState` and parameter values onto a new
state together with the derivatives of that state, from which
:func:`cre.diagnosis.fitting.objective` builds the gradient of ``Σe²`` by the
chain rule through the CRE gradients (theory §5).

This module holds the base class and the effects on the whole cavity; the
wall effects are in :mod:`cre.diagnosis.walls`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cre.diagnosis.forms import edit_lines, gain_edit, loss_factor_edit, number, temperature_edit
from cre.diagnosis.problem import ModelState, Problem
from cre.diagnosis.settings import Resolution

#: Effect names of the diagnosis.json contract.
EFFECT_KINDS = (
    "absorber",
    "admittance_model",
    "panel",
    "leak",
    "sound_speed",
    "bulk_damping",
    "source_gain",
    "sensor_position",
)

#: Reference temperature of the ideal-gas sound speed c = 331.3 sqrt(T/273.15), K.
_KELVIN = 273.15
_C_AT_0C = 331.3


@dataclass(frozen=True)
class EffectParameter:
    """One parameter of an effect: bounds, default start and how a fitter scales it.

    ``log`` parameters are fitted as ``ln θ`` (strictly positive, spanning
    decades); the others as ``θ/scale``.
    """

    name: str
    unit: str
    default: float
    lower: float
    upper: float
    log: bool = False
    scale: float = 1.0
    description: str = ""

    def to_internal(self, x: float) -> float:
        return float(np.log(x)) if self.log else x / self.scale

    def to_physical(self, u: float) -> float:
        v = float(np.exp(u)) if self.log else u * self.scale
        return float(np.clip(v, self.lower, self.upper))

    def dphys(self, x: float) -> float:
        """``∂θ/∂u`` at ``θ = x``."""
        return x if self.log else self.scale

    def internal_bounds(self) -> tuple[float, float]:
        return (self.to_internal(self.lower), self.to_internal(self.upper))


@dataclass
class StateDerivative:
    """Derivatives of a state with respect to an effect's k parameters (None: no change).

    Attributes
    ----------
    admittance : ndarray, shape (n_freqs, n_patches, k), optional
    sound_speed : ndarray, shape (n_freqs, k), optional
    load_gain : ndarray, shape (n_freqs, n_loads, k), optional
    point_admittance : ndarray, shape (n_freqs, n_points, k), optional
        Of the new state's point admittances (m³/(Pa·s)).
    sensor_offset : ndarray, shape (n_sensors, dim, k), optional
    source_offset : ndarray, shape (n_point_sources, dim, k), optional
    """

    admittance: np.ndarray | None = None
    sound_speed: np.ndarray | None = None
    load_gain: np.ndarray | None = None
    point_admittance: np.ndarray | None = None
    sensor_offset: np.ndarray | None = None
    source_offset: np.ndarray | None = None


class Effect:
    """Base class of an effect. Subclasses set ``kind``, ``target``, ``parameters``."""

    kind: str = ""
    target: str | None = None
    parameters: tuple[EffectParameter, ...] = ()
    #: Whether :meth:`starts` scans ``e²`` (so a joint fit from other materials
    #: scans again from there).
    rescan: bool = False

    @property
    def n_params(self) -> int:
        return len(self.parameters)

    @property
    def n_counted(self) -> int:
        """Parameters the effect adds to the model: those an information criterion counts."""
        return self.n_params

    @property
    def label(self) -> str:
        """Short words for tables: ``absorber on roof``."""
        return self.kind.replace("_", " ") + (f" on {self.target}" if self.target else "")

    def default(self) -> np.ndarray:
        return np.array([p.default for p in self.parameters])

    def values(self, x: Sequence[float]) -> dict[str, float]:
        return {p.name: float(v) for p, v in zip(self.parameters, x, strict=True)}

    def vector(self, values: dict[str, float]) -> np.ndarray:
        return np.array([values.get(p.name, p.default) for p in self.parameters], dtype=float)

    def applicable(self, problem: Problem, state: ModelState) -> bool:
        """Whether the effect makes sense on this model (e.g. an absorber on a rigid patch)."""
        return True

    def apply(
        self, problem: Problem, state: ModelState, x: np.ndarray
    ) -> tuple[ModelState, StateDerivative]:
        """The state with the effect at parameters ``x``, and its derivatives."""
        raise NotImplementedError

    def starts(self, problem: Problem, state: ModelState) -> list[np.ndarray]:
        """Starting points of a fit (physical values), best guess first."""
        return [self.default()]

    def locate(self, problem: Problem, state: ModelState) -> Effect:
        """The effect with what a fit does not take by gradient settled (a hole's
        place, see :class:`cre.diagnosis.Leak`); most effects have nothing to settle."""
        return self

    def hole_points(self, problem: Problem) -> np.ndarray:
        """Positions (m) of the holes at a place this effect adds, (n, dim); none for most."""
        return np.zeros((0, problem.model.dim))

    def study_edits(self, values: dict[str, float]) -> list[dict]:
        """The study-file form of this effect at ``values`` (see :mod:`cre.diagnosis.forms`)."""
        raise NotImplementedError

    def relative_size(
        self, problem: Problem, state: ModelState, values: dict[str, float], resolution: Resolution
    ) -> float:
        """The fitted effect's size in units of its resolution (< 1: physically
        negligible, see :class:`cre.diagnosis.settings.Resolution`)."""
        return float("inf")

    def how_to_add(self, values: dict[str, float]) -> str:
        """The study-file lines and the Python call that add this effect."""
        return edit_lines(self.study_edits(values)) + "\n# or: " + self.api_call(values)

    def describe(self, values: dict[str, float]) -> str:
        """The fitted effect in words."""
        text = ", ".join(
            f"{k} = {_fmt(v)} {p.unit}".rstrip()
            for (k, v), p in zip(values.items(), self.parameters, strict=True)
        )
        return f"{self.label} ({text})"

    def api_call(self, values: dict[str, float]) -> str:
        """The Python call that adds this effect (values to the digits the study form has)."""
        args = f"{self.target!r}, " if self.target else ""
        return (
            f"history.add(cre.diagnosis.{type(self).__name__}({args.rstrip(', ')}), "
            f"{ {k: number(v) for k, v in values.items()} })"
        )


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def _ratio(size: float, resolution: float) -> float:
    """``size/resolution`` (infinite for a zero resolution unless the size is zero too)."""
    if resolution > 0:
        return float(size / resolution)
    return float("inf") if size > 0 else 0.0


def scan_minima(
    effect: Effect, problem: Problem, state: ModelState, grid: Sequence[np.ndarray], keep: int = 2
) -> list[np.ndarray]:
    """The ``keep`` deepest local minima of ``Σe²`` over a one-parameter ``grid``
    (one pass over the frequencies per point): global starts for a local fit."""
    totals = np.array([problem.evaluate(effect.apply(problem, state, x)[0]).total for x in grid])
    n = len(totals)
    minima = [
        i
        for i in range(n)
        if (i == 0 or totals[i] <= totals[i - 1]) and (i == n - 1 or totals[i] <= totals[i + 1])
    ]
    minima.sort(key=lambda i: totals[i])
    return [np.asarray(grid[i], dtype=float) for i in minima[:keep]]


class SoundSpeed(Effect):
    """Air at another temperature: the sound speed and the density both change.

    At constant static pressure an ideal gas has ``c ∝ √T`` and ``ρ ∝ 1/T``.
    The functional keeps the model's density, so a density ratio
    ``g = ρ'/ρ`` enters exactly as a gain ``g`` on every load and on every
    wall admittance (``jωρ'a = jωρ(g a)``, ``jωρ' u = jωρ (g u)``; the wall
    part of ``e²`` then scales as ``ρ'²`` as it should).
    """

    kind = "sound_speed"
    rescan = True

    #: Step of the scan that starts a fit, K: e² oscillates with the shift of each
    #: resonance (a shift by its bandwidth is 2T/Q, 6-30 K for Q of 20-100), so a
    #: local fit from the model's temperature ends in the nearest of its minima.
    SCAN_STEP = 2.0

    def __init__(self, lowest: float = -20.0, highest: float = 40.0):
        self.parameters = (
            EffectParameter(
                "temperature_change",
                "K",
                0.0,
                lowest,
                highest,
                scale=10.0,
                description="air temperature minus the model's",
            ),
        )

    def _t0(self, problem: Problem) -> float:
        c0 = problem.model.fluid.sound_speed
        return _KELVIN * (c0 / _C_AT_0C) ** 2

    def apply(self, problem, state, x):
        t0 = self._t0(problem)
        ratio = 1.0 + x[0] / t0
        rc, g = np.sqrt(ratio), 1.0 / ratio
        drc, dg = 0.5 / (t0 * rc), -(g**2) / t0
        new = state.copy(
            admittance=state.admittance * g,
            sound_speed=state.sound_speed * rc,
            load_gain=state.load_gain * g,
            density_ratio=state.density_ratio * g,
            point_admittance=state.point_admittance * g,
        )
        d = StateDerivative(
            admittance=(state.admittance * dg)[..., None],
            sound_speed=(state.sound_speed * drc)[:, None],
            load_gain=(state.load_gain * dg)[..., None],
            point_admittance=(state.point_admittance * dg)[..., None],
        )
        return new, d

    def starts(self, problem, state):
        # A scan over the physical range, then the deepest local minima of it.
        p = self.parameters[0]
        grid = np.arange(p.lower, p.upper + 1e-9, self.SCAN_STEP)
        return scan_minima(self, problem, state, [np.array([t]) for t in grid], keep=3)

    def relative_size(self, problem, state, values, resolution):
        return _ratio(abs(values["temperature_change"]), resolution.temperature_change)

    def sound_speed(self, problem: Problem, values: dict[str, float]) -> float:
        t0 = self._t0(problem)
        return problem.model.fluid.sound_speed * np.sqrt(1.0 + values["temperature_change"] / t0)

    def study_edits(self, values):
        return [temperature_edit(values["temperature_change"])]


class BulkDamping(Effect):
    """Losses in the air: a complex bulk modulus ``K(1 + jη)``, so ``c' = c √(1 + jη)``.

    With ``e^{+jωt}``, ``k = ω/c'`` then has ``Im k < 0``: waves decay.
    """

    kind = "bulk_damping"
    rescan = True

    def __init__(self):
        self.parameters = (
            EffectParameter(
                "loss_factor",
                "",
                0.0,
                0.0,
                0.5,
                scale=0.01,
                description="loss factor η of the bulk modulus",
            ),
        )

    def apply(self, problem, state, x):
        root = np.sqrt(1.0 + 1j * x[0])
        new = state.copy(sound_speed=state.sound_speed * root)
        return new, StateDerivative(sound_speed=(state.sound_speed * 0.5j / root)[:, None])

    def starts(self, problem, state):
        # Over decades: a loss factor acts on every resonance's width at once.
        grid = (0.0, 1e-4, 3e-4, 1e-3, 3e-3, 0.01, 0.02, 0.05, 0.1, 0.2, 0.4)
        return scan_minima(self, problem, state, [np.array([e]) for e in grid], keep=2)

    def relative_size(self, problem, state, values, resolution):
        return _ratio(abs(values["loss_factor"]), resolution.loss_factor)

    def study_edits(self, values):
        return [loss_factor_edit(values["loss_factor"])]


class SourceGain(Effect):
    """Source strength and phase calibration: ``u → μ e^{jφ} u`` per load case."""

    kind = "source_gain"
    rescan = True

    def __init__(self, n_loads: int = 1):
        params = []
        for load in range(n_loads):
            suffix = "" if n_loads == 1 else f"_{load}"
            params.append(EffectParameter(f"magnitude{suffix}", "", 1.0, 0.1, 10.0, log=True))
            params.append(EffectParameter(f"phase{suffix}", "deg", 0.0, -180.0, 180.0, scale=10.0))
        self.parameters = tuple(params)

    def applicable(self, problem, state):
        # A load of unknown gain is fitted at every evaluation: nothing to add.
        fx = problem.functional
        return self.n_params == 2 * fx.n_loads and not any(fx.free_gain)

    def apply(self, problem, state, x):
        mu, phi = x[0::2], np.deg2rad(x[1::2])
        rot = np.exp(1j * phi)
        n_f, n_l = state.load_gain.shape
        d = np.zeros((n_f, n_l, self.n_params), dtype=complex)
        for load in range(n_l):
            d[:, load, 2 * load] = state.load_gain[:, load] * rot[load]
            d[:, load, 2 * load + 1] = (
                state.load_gain[:, load] * mu[load] * 1j * rot[load] * np.pi / 180.0
            )
        new = state.copy(load_gain=state.load_gain * (mu * rot)[None, :])
        return new, StateDerivative(load_gain=d)

    def starts(self, problem, state):
        """The exact best constant gain of each load, and no change.

        ``e²`` of a load is a quadratic form in its gain ``g``:
        ``e²(g) = a|g|² − 2 Re(b̄ g) + c`` at every frequency, so the sum over
        frequencies is too, and two evaluations (at ``g = 1`` with the gradient,
        at ``g = 0``) give ``a`` and ``b`` and the minimum ``g = b/a`` of every
        load at once.
        """
        at_one = problem.evaluate(state).results
        at_zero = problem.evaluate(state.copy(load_gain=0 * state.load_gain)).results
        e1 = np.sum([r.e2 for r in at_one], axis=0)
        e0 = np.sum([r.e2 for r in at_zero], axis=0)
        grad = np.sum([r.grad_load for r in at_one], axis=0)  # (n_loads, 2)
        a = grad[:, 0] - (e1 - e0)
        b = 0.5 * (a - e1 + e0) - 0.5j * grad[:, 1]
        best = np.where(a > 0, b / np.where(a > 0, a, 1.0), 1.0)
        x = np.empty(self.n_params)
        x[0::2] = np.abs(best)
        x[1::2] = np.rad2deg(np.angle(best))
        lo = np.array([p.lower for p in self.parameters])
        hi = np.array([p.upper for p in self.parameters])
        return [np.clip(x, lo, hi), self.default()]

    def relative_size(self, problem, state, values, resolution):
        mags = [abs(v - 1.0) for k, v in values.items() if k.startswith("magnitude")]
        phs = [abs(v) for k, v in values.items() if k.startswith("phase")]
        return max(
            max(_ratio(m, resolution.magnitude) for m in mags),
            max(_ratio(p, resolution.phase) for p in phs),
        )

    def study_edits(self, values):
        mags = [v for k, v in values.items() if k.startswith("magnitude")]
        phs = [v for k, v in values.items() if k.startswith("phase")]
        return [
            gain_edit(i, m * np.exp(1j * np.deg2rad(p)))
            for i, (m, p) in enumerate(zip(mags, phs, strict=True))
        ]
