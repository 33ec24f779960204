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

from cre.diagnosis.problem import ModelState, Problem

#: Effect names of the diagnosis.json contract.
EFFECT_KINDS = ("absorber", "admittance_model", "panel", "leak", "sound_speed", "bulk_damping",
                "source_gain", "sensor_position")  # fmt: skip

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
    """

    admittance: np.ndarray | None = None
    sound_speed: np.ndarray | None = None
    load_gain: np.ndarray | None = None
    point_admittance: np.ndarray | None = None


class Effect:
    """Base class of an effect. Subclasses set ``kind``, ``target``, ``parameters``."""

    kind: str = ""
    target: str | None = None
    parameters: tuple[EffectParameter, ...] = ()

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
        """The study-file form of this effect at ``values`` (see :mod:`cre.study_forms`)."""
        raise NotImplementedError

    def how_to_add(self, values: dict[str, float]) -> str:
        """The study-file lines and the Python call that add this effect."""
        from cre.study_forms import edit_lines

        return edit_lines(self.study_edits(values)) + "\n# or: " + self.api_call(values)

    def describe(self, values: dict[str, float]) -> str:
        """The fitted effect in words."""
        text = ", ".join(f"{k} = {_fmt(v)} {p.unit}".rstrip() for (k, v), p in
                         zip(values.items(), self.parameters, strict=True))  # fmt: skip
        return f"{self.label} ({text})"

    def api_call(self, values: dict[str, float]) -> str:
        """The Python call that adds this effect (values to the digits the study form has)."""
        from cre.study_forms import number

        args = f"{self.target!r}, " if self.target else ""
        return (f"history.add(cre.diagnosis.{type(self).__name__}({args.rstrip(', ')}), "
                f"{ {k: number(v) for k, v in values.items()} })")  # fmt: skip


def _fmt(v: float) -> str:
    return f"{v:.4g}"


class SoundSpeed(Effect):
    """Air at another temperature: the sound speed and the density both change.

    At constant static pressure an ideal gas has ``c ∝ √T`` and ``ρ ∝ 1/T``.
    The functional keeps the model's density, so a density ratio
    ``g = ρ'/ρ`` enters exactly as a gain ``g`` on every load and on every
    wall admittance (``jωρ'a = jωρ(g a)``, ``jωρ' u = jωρ (g u)``; the wall
    part of ``e²`` then scales as ``ρ'²`` as it should).
    """

    kind = "sound_speed"

    def __init__(self, max_change: float = 40.0):
        self.parameters = (
            EffectParameter("temperature_change", "K", 0.0, -max_change, max_change, scale=10.0,
                            description="air temperature minus the model's"),
        )  # fmt: skip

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
        # e² oscillates with a resonance shift: scan, then refine the best.
        return [np.array([t]) for t in (0.0, -20.0, -10.0, -5.0, 5.0, 10.0, 20.0)]

    def sound_speed(self, problem: Problem, values: dict[str, float]) -> float:
        t0 = self._t0(problem)
        return problem.model.fluid.sound_speed * np.sqrt(1.0 + values["temperature_change"] / t0)

    def study_edits(self, values):
        from cre.study_forms import temperature_edit

        return [temperature_edit(values["temperature_change"])]


class BulkDamping(Effect):
    """Losses in the air: a complex bulk modulus ``K(1 + jη)``, so ``c' = c √(1 + jη)``.

    With ``e^{+jωt}``, ``k = ω/c'`` then has ``Im k < 0``: waves decay.
    """

    kind = "bulk_damping"

    def __init__(self):
        self.parameters = (
            EffectParameter("loss_factor", "", 0.0, 0.0, 0.5, scale=0.01,
                            description="loss factor η of the bulk modulus"),
        )  # fmt: skip

    def apply(self, problem, state, x):
        root = np.sqrt(1.0 + 1j * x[0])
        new = state.copy(sound_speed=state.sound_speed * root)
        return new, StateDerivative(sound_speed=(state.sound_speed * 0.5j / root)[:, None])

    def starts(self, problem, state):
        return [np.array([e]) for e in (0.0, 0.01, 0.03, 0.1)]

    def study_edits(self, values):
        from cre.study_forms import loss_factor_edit

        return [loss_factor_edit(values["loss_factor"])]


class SourceGain(Effect):
    """Source strength and phase calibration: ``u → μ e^{jφ} u`` per load case."""

    kind = "source_gain"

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
            d[:, load, 2 * load + 1] = (state.load_gain[:, load] * mu[load] * 1j * rot[load]
                                        * np.pi / 180.0)  # fmt: skip
        new = state.copy(load_gain=state.load_gain * (mu * rot)[None, :])
        return new, StateDerivative(load_gain=d)

    def study_edits(self, values):
        from cre.study_forms import gain_edit

        mags = [v for k, v in values.items() if k.startswith("magnitude")]
        phs = [v for k, v in values.items() if k.startswith("phase")]
        return [gain_edit(i, m * np.exp(1j * np.deg2rad(p)))
                for i, (m, p) in enumerate(zip(mags, phs, strict=True))]  # fmt: skip
