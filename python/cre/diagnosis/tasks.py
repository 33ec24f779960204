"""The candidate fits of :func:`cre.diagnosis.suggest` as tasks that can run elsewhere.

Each fit of the screening and of the ranking is independent of the others
once the screening's smooth wall laws are known (they seed the free-wall
starts of the absorber, panel and leak fits, see
:mod:`cre.diagnosis.free_wall`). A :class:`FitTask` carries the effect, its
options and those seeds as plain data, so a runner may send it to another
process: :func:`serial_fits` runs them here, one after the other;
:class:`cre.commands.executor.FrequencyLoops` runs them on local processes
or a Dask cluster with the same numbers.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from cre.diagnosis.effects import Effect
from cre.diagnosis.fitting import Fit, fit_effect
from cre.diagnosis.free_wall import smooth_key
from cre.diagnosis.problem import ModelState, Problem


@dataclass
class FitTask:
    """One candidate fit: ``effect`` fitted on top of the state, without uncertainty.

    Attributes
    ----------
    effect : Effect
    starts : list of ndarray, optional
        Starting points (physical units); default: the effect's own.
    max_iterations : int
        L-BFGS-B iterations of the refinement.
    seeds : dict of tuple of str to ndarray
        Smooth screening admittance (m/(Pa·s), per diagnosis frequency) of
        each screened patch group: the free-wall fits start from it.
    """

    effect: Effect
    starts: list[np.ndarray] | None = None
    max_iterations: int = 80
    seeds: Mapping[tuple[str, ...], np.ndarray] = field(default_factory=dict)


#: ``runner(problem, state, tasks, done)``: the fits of ``tasks`` in their order,
#: calling ``done(i, fit)`` as each one finishes.
FitRunner = Callable[
    [Problem, ModelState, Sequence[FitTask], Callable[[int, Fit], None]], list[Fit]
]


def run_fit(problem: Problem, state: ModelState, task: FitTask) -> Fit:
    """Fit one task on ``problem`` (after installing its seeds in the problem's cache)."""
    for patches, a in task.seeds.items():
        problem.cache[smooth_key(patches, state)] = np.asarray(a)
    return fit_effect(
        problem,
        state,
        task.effect,
        starts=task.starts,
        max_iterations=task.max_iterations,
        uncertainty=False,
    )


def moves_points(effect: Effect) -> bool:
    """Whether an effect moves a sensor or a source: its fits need the fields and
    the basis' vectors, so they run where the problem was built."""
    inner = getattr(effect, "effect", effect)
    parts = getattr(inner, "parts", (inner,))
    return any(p.kind in ("sensor_position", "source_position") for p in parts)


def run_tasks(
    runner: FitRunner,
    problem: Problem,
    state: ModelState,
    tasks: Sequence[FitTask],
    done: Callable[[int, Fit], None] | None = None,
) -> list[Fit]:
    """The fits of ``tasks`` in their order: those that move points here (see
    :func:`moves_points`), the others with ``runner``."""
    local = [i for i, t in enumerate(tasks) if moves_points(t.effect)]
    away = [i for i in range(len(tasks)) if i not in local]
    out: list = [None] * len(tasks)

    def relay(order):
        def inner(j, fit):
            out[order[j]] = fit
            if done is not None:
                done(order[j], fit)

        return inner

    if away:
        for j, fit in enumerate(runner(problem, state, [tasks[i] for i in away], relay(away))):
            out[away[j]] = fit
    for j, fit in enumerate(serial_fits(problem, state, [tasks[i] for i in local], relay(local))):
        out[local[j]] = fit
    return out


def serial_fits(
    problem: Problem,
    state: ModelState,
    tasks: Sequence[FitTask],
    done: Callable[[int, Fit], None] | None = None,
) -> list[Fit]:
    """The fits of ``tasks`` in this process, in order."""
    out = []
    for i, task in enumerate(tasks):
        out.append(run_fit(problem, state, task))
        if done is not None:
            done(i, out[-1])
    return out
