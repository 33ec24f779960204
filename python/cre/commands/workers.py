"""What a worker process keeps and runs: the study's model, update context and
diagnosis problem, built once per process, and the tasks the frequency loops
(:mod:`cre.commands.executor`) send it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from cre.commands.context import UpdateContext, build_context
from cre.commands.diagnose_study import problem_from_study
from cre.commands.worker_setup import Numerics, apply_numerics, die_with_parent
from cre.diagnosis.tasks import run_fit
from cre.fem.model import AcousticModel
from cre.io.sweep import forward_sweep
from cre.study import Study, load_study
from cre.update import OperatingPoint, Stage1Point, stage1

#: Studies and their models built in this process, by study path: each worker builds
#: its own once.
_MODELS: dict[str, tuple[Study, AcousticModel]] = {}

#: Update contexts built in this process, by study path (on the models of _MODELS).
_CONTEXTS: dict[str, UpdateContext] = {}

#: Diagnosis problems built in this process, by study path and projected basis.
_PROBLEMS: dict[tuple[str, str | None], tuple] = {}


def _key(study: str) -> str:
    return str(Path(study).resolve())


def worker_model(study: str) -> tuple[Study, AcousticModel]:
    """The study and its model in this process, built on first use."""
    key = _key(study)
    if key not in _MODELS:
        loaded = load_study(key)
        _MODELS[key] = (loaded, loaded.acoustic_model())
    return _MODELS[key]


def worker_context(study: str) -> UpdateContext:
    """The update context of ``study`` in this process, built on first use."""
    key = _key(study)
    if key not in _CONTEXTS:
        loaded, model = worker_model(key)
        _CONTEXTS[key] = build_context(loaded, model=model)
    return _CONTEXTS[key]


def solve_chain(
    ctx: UpdateContext,
    freqs: Sequence[float],
    done: Mapping[float, Stage1Point] | None = None,
    on_point: Callable[[Stage1Point], None] | None = None,
) -> list[Stage1Point]:
    """Stage 1 over one chain, reusing the points in ``done`` exactly as computed."""
    idx = ctx.index(freqs)
    start = OperatingPoint(ctx.freqs[idx], ctx.measured.frf[idx], ctx.nominal_start(freqs[0]))
    result = stage1(ctx.functional, start, done=done, on_point=on_point)
    return result.points


def stage1_task(study: str, freqs: list[float], done: dict) -> list[Stage1Point]:
    """A chain of stage 1 on a worker (see :func:`solve_chain`)."""
    return solve_chain(worker_context(study), freqs, done)


def forward_task(
    study: str, freqs: np.ndarray, admittance: dict, positions: np.ndarray, names: Sequence[str]
) -> np.ndarray:
    """Model FRFs (n_freqs, n_loads, n_sensors) at ``positions`` (m) on a worker.

    ``admittance`` maps patches to their values at ``freqs`` (arrays), so that
    no function has to travel to the worker.
    """
    loaded, model = worker_model(study)
    return forward_sweep(
        model,
        freqs,
        positions,
        loaded.load_cases(),
        admittance,
        names,
        chunk=len(freqs),
        openings=loaded.openings,
    ).values


def worker_problem(study: str, projected=None):
    """The diagnosis problem of ``study`` in this process (on the projected reduced basis
    when given, else full order), with its nominal state; built on first use."""
    key = (_key(study), None if projected is None else projected.token)
    if key not in _PROBLEMS:
        loaded, model = worker_model(study)
        pb, state, _ = problem_from_study(loaded, reduced=False, model=model, projected=projected)
        _PROBLEMS[key] = (pb, state)
    return _PROBLEMS[key][0]


def fit_task(study: str, projected, state, task):
    """One candidate fit of the diagnosis on a worker (see :mod:`cre.diagnosis.tasks`)."""
    return run_fit(worker_problem(study, projected), state, task)


def init_process(study: str, numerics: Numerics, threads: int, parent: int) -> None:
    """The set-up of a local worker process: it dies with its parent, does the parent's
    arithmetic on ``threads`` threads and builds the study's model."""
    die_with_parent(parent)
    apply_numerics(numerics, threads)
    worker_model(study)


def remember(
    study_path: str, study: Study, model: AcousticModel, ctx: UpdateContext | None = None
) -> None:
    """Keep the study, its model and update context already built in this process."""
    _MODELS[_key(study_path)] = (study, model)
    if ctx is not None:
        _CONTEXTS[_key(study_path)] = ctx
