"""Effects of a microphone or a point source elsewhere than the study says.

:class:`SensorPosition` moves one microphone by ``(dx, dy(, dz))``,
:class:`SourcePosition` one point source; both are fitted with the exact
gradient of :func:`cre.diagnosis.moved.position_gradient`. Their bounds keep
the point inside the cavity: at most :data:`MAX_OFFSET` along each axis, and
less than the point's distance to the nearest wall. :func:`screen_sensors`
predicts, for every microphone, what moving it would remove from ``e²``.
"""

from __future__ import annotations

import numpy as np

from cre.diagnosis.effects import Effect, EffectParameter, StateDerivative, _ratio
from cre.diagnosis.forms import edit_lines, sensor_offset_edit
from cre.diagnosis.moved import (
    add_position_corrections,
    distance_to_boundary,
    position_gradient,
    source_positions,
)
from cre.diagnosis.problem import Evaluation, ModelState, Problem
from cre.diagnosis.screening import Screen, _parabola_drop

#: Largest move along each axis, m ("a few centimetres", with room to spare).
MAX_OFFSET = 0.1
_AXES = ("dx", "dy", "dz")


def _bounds(problem: Problem, point: np.ndarray) -> float:
    """The largest move per axis that keeps a point inside the cavity, m."""
    clearance = float(distance_to_boundary(problem.model, point[None, :])[0])
    return min(MAX_OFFSET, 0.95 * clearance / np.sqrt(problem.model.dim))


class _Moved(Effect):
    """A point (a sensor or a point source) moved by a constant offset."""

    which = "sensor"

    def __init__(self, index: int, name: str, position: np.ndarray, bound: float):
        self.index, self.name = int(index), str(name)
        self.position = np.asarray(position, dtype=float)
        self.target = self.name
        dim = len(self.position)
        self.parameters = tuple(
            EffectParameter(
                _AXES[k],
                "m",
                0.0,
                -bound,
                bound,
                scale=0.01,
                description=f"{self.which} offset along {'xyz'[k]}",
            )
            for k in range(dim)
        )

    def _offsets(self, problem: Problem, state: ModelState) -> np.ndarray:
        raise NotImplementedError

    def apply(self, problem, state, x):
        field = f"{self.which}_offset"
        base = getattr(state, field)
        offsets = self._offsets(problem, state) if base is None else base.copy()
        offsets[self.index] += np.asarray(x, dtype=float)
        d = np.zeros(offsets.shape + (self.n_params,))
        for k in range(self.n_params):
            d[self.index, k, k] = 1.0
        return state.copy(**{field: offsets}), StateDerivative(**{field: d})

    def relative_size(self, problem, state, values, resolution):
        return _ratio(float(np.linalg.norm(list(values.values()))), resolution.position)

    def corrected(self, values) -> np.ndarray:
        """Where the point really is, m."""
        return self.position + np.array([values[p.name] for p in self.parameters])

    def describe(self, values):
        moved = float(np.linalg.norm(list(values.values())))
        where = ", ".join(f"{v:.3f}" for v in self.corrected(values))
        return f"{self.label} ({100 * moved:.2g} cm away: at ({where}) m)"


class SensorPosition(_Moved):
    """Microphone ``name`` recorded somewhere else than the file says.

    Parameters
    ----------
    problem : Problem
    index : int
        The sensor's index in the functional.
    """

    kind = "sensor_position"
    which = "sensor"

    def __init__(self, problem: Problem, index: int):
        fx = problem.functional
        pos = fx.sensors[index]
        super().__init__(index, fx.sensor_names[index], pos, _bounds(problem, pos))

    @property
    def label(self):
        return f"microphone {self.name} elsewhere"

    def _offsets(self, problem, state):
        return np.zeros_like(problem.functional.sensors)

    def study_edits(self, values):
        return [sensor_offset_edit(self.name, [values[p.name] for p in self.parameters])]

    def how_to_add(self, values):
        where = ", ".join(f"{v:.4g}" for v in self.corrected(values))
        return (
            edit_lines(self.study_edits(values))
            + f"\n# microphone {self.name!r} is then at ({where}) m; or correct its position "
            "in the measurement file"
        )


class SourcePosition(_Moved):
    """Point source ``index`` (in the order of the load cases) somewhere else."""

    kind = "source_position"
    which = "source"

    def __init__(self, problem: Problem, index: int):
        pos = source_positions(problem.functional)[index]
        super().__init__(index, f"source {index + 1}", pos, _bounds(problem, pos))

    @property
    def label(self):
        return f"point {self.name} elsewhere"

    def _offsets(self, problem, state):
        return np.zeros_like(source_positions(problem.functional))

    def how_to_add(self, values):
        where = ", ".join(f"{v:.4g}" for v in self.corrected(values))
        return f"# in the [[excitation]] of {self.name}: point = [{where}]"


def source_candidates(problem: Problem) -> list[SourcePosition]:
    """One :class:`SourcePosition` per point source of the load cases."""
    n = len(source_positions(problem.functional))
    return [SourcePosition(problem, k) for k in range(n)]


def prepare_positions(problem: Problem) -> None:
    """On a reduced basis, add the static corrections of moving every sensor and
    point source, so that their moves are represented (see
    :func:`cre.diagnosis.moved.add_position_corrections`); once per basis."""
    fx = problem.functional
    if not problem.is_reduced or problem.cache.get("positions prepared") is fx.basis:
        return
    add_position_corrections(fx, np.vstack([fx.sensors, source_positions(fx)]))
    problem.cache["positions prepared"] = fx.basis


def screen_sensors(
    problem: Problem, state: ModelState, base: Evaluation
) -> list[tuple[Screen, SensorPosition]]:
    """Predicted drop of ``Σe²`` for moving each microphone alone, with its effect.

    One evaluation with the fields gives every microphone's gradient at once;
    then one trial step along it per microphone and the parabola through the
    two (as :func:`cre.diagnosis.screening.screen_effect`).
    """
    prepare_positions(problem)
    e0 = base.total
    ev = problem.evaluate(state, fields=True)
    grads = sum(position_gradient(problem, i, state, r, "sensor") for i, r in enumerate(ev.results))
    out = []
    for i, g in enumerate(grads):
        eff = SensorPosition(problem, i)
        bound = eff.parameters[0].upper
        norm = float(np.linalg.norm(g))
        if norm == 0 or bound <= 0:
            out.append((Screen(eff.label, (), norm, 0.0), eff))
            continue
        t = min(0.5 * e0 / norm**2, bound / float(np.max(np.abs(g))))
        e_t = problem.evaluate(eff.apply(problem, state, -t * g)[0]).total
        out.append((Screen(eff.label, (), norm, _parabola_drop(e0, norm**2, e_t, t)), eff))
    return out
