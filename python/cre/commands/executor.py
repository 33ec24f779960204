"""Frequency loops run serially, on local processes or on a Dask cluster.

Every mode calls the same task functions on the same inputs, so the numbers
do not depend on where they ran:

- serial (the default): in this process, with a checkpoint after every point;
- ``workers=N``: a :class:`concurrent.futures.ProcessPoolExecutor` whose
  initializer builds each worker's model and CRE functional once, gives it
  the parent's arithmetic (:mod:`cre.commands.worker_setup`: the core's
  parallelism degree and BLAS threads, which decide how sums are ordered) on
  ``cores // N`` threads, so N workers do not oversubscribe the machine, and
  makes it die with the parent;
- ``scheduler=ADDRESS``: a :mod:`dask.distributed` cluster through
  :meth:`Client.get_executor`, with a worker plugin doing the same set-up
  (the study and its files must be readable at the same path on the workers).

Each worker builds the study's model once (its first task, or the pool's
initializer) and the update's CRE functional on its first stage-1 chain, so
a forward sweep runs on any study with a mesh, and an update's workers do
not assemble twice.

The stage-1 start rule (:func:`chains`) is what makes a parallel run equal to
a serial one: the updating frequencies are cut into consecutive chains of a
fixed length that does not depend on the executor; the first frequency of a
chain starts from the study's nominal admittance at that frequency and the
others from the previous frequency's solution. With the default length 1,
every frequency starts from the nominal model and all are independent.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

from cre.commands.context import UpdateContext
from cre.commands.diagnose_study import projected_basis
from cre.commands.worker_setup import parent_numerics
from cre.commands.workers import (
    fit_task,
    forward_task,
    init_process,
    remember,
    solve_chain,
    stage1_task,
    worker_context,
    worker_model,
)
from cre.diagnosis.tasks import serial_fits
from cre.fem.model import AcousticModel
from cre.io.sweep import CHUNK, forward_sweep
from cre.study import Study
from cre.update import Stage1Point

#: Seconds to wait for a Dask scheduler before giving up.
DASK_CONNECT_TIMEOUT = 10


def chains(freqs: Sequence[float], length: int) -> list[list[float]]:
    """The stage-1 chains: consecutive runs of ``length`` frequencies, in order."""
    if length < 1:
        raise ValueError(f"the chain length must be at least 1, got {length}")
    freqs = [float(f) for f in freqs]
    return [freqs[i : i + length] for i in range(0, len(freqs), length)]


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


class FrequencyLoops:
    """Where the frequency loops of one run go; use :func:`open_loops`.

    Attributes
    ----------
    study : str
        Path of the study file (what the workers read).
    label : str
        "serial", "2 local processes" or "Dask cluster at ADDRESS".
    executor : concurrent.futures.Executor or None
        None when serial.
    """

    def __init__(self, study: str, executor: cf.Executor | None, label: str):
        self.study, self.executor, self.label = study, executor, label
        self._shipped = None  # (problem key, projected basis) sent with the fits

    def stage1(
        self,
        groups: Sequence[Sequence[float]],
        done: Mapping[float, Stage1Point],
        on_point: Callable[[Stage1Point], None],
    ) -> dict[float, Stage1Point]:
        """Solve every chain; ``on_point`` sees each new point (in completion order)."""
        points = dict(done)
        todo = [list(g) for g in groups if any(f not in done for f in g)]
        if self.executor is None:
            ctx = worker_context(self.study)
            for g in todo:
                sub = {f: done[f] for f in g if f in done}
                for p in solve_chain(ctx, g, sub, on_point):
                    points[p.frequency] = p
            return points
        futures = [
            self.executor.submit(stage1_task, self.study, g, {f: done[f] for f in g if f in done})
            for g in todo
        ]
        for fut in cf.as_completed(futures):
            for p in fut.result():
                if p.frequency not in points:
                    points[p.frequency] = p
                    on_point(p)
        return points

    def forward(
        self,
        freqs: np.ndarray,
        admittance: Mapping[str, np.ndarray],
        positions: np.ndarray,
        names: Sequence[str],
        chunk: int = CHUNK,
        advance: Callable[[int], None] | None = None,
    ) -> np.ndarray:
        """Model FRFs (n_freqs, n_loads, n_sensors) at ``freqs`` (Hz) and ``positions`` (m)
        with per-patch admittance arrays (m/(Pa·s), one value per frequency), chunk by chunk;
        the study's openings (its ``[[leak]]`` tables) are added to them."""
        freqs = np.asarray(freqs, dtype=float)
        if self.executor is None:
            loaded, model = worker_model(self.study)
            sweep = forward_sweep(
                model,
                freqs,
                positions,
                loaded.load_cases(),
                admittance,
                names,
                advance,
                chunk,
                openings=loaded.openings,
            )
            return sweep.values
        blocks = [slice(i, i + chunk) for i in range(0, len(freqs), chunk)]

        def args(b):
            values = {p: np.asarray(v)[b] for p, v in admittance.items()}
            return self.study, freqs[b], values, np.asarray(positions), list(names)

        futures = {self.executor.submit(forward_task, *args(b)): b for b in blocks}
        for fut in cf.as_completed(futures):
            if advance:
                advance(len(freqs[futures[fut]]))
        return np.concatenate([f.result() for f in futures])

    def fits(self, problem, state, tasks, done=None) -> list:
        """The diagnosis fits of ``tasks`` (a :data:`cre.diagnosis.tasks.FitRunner`).

        Workers rebuild ``problem`` from the study, on the projected operators
        of its reduced basis if it has one, so ``problem`` must be the study's
        (:func:`cre.commands.diagnose_study.problem_from_study`).
        """
        if self.executor is None:
            return serial_fits(problem, state, tasks, done)
        # One projected basis per problem, basis size and covered points (the basis may
        # grow, and a point whose correction is already in its span adds a row, no column).
        fx = problem.functional
        key = (id(fx), (fx.basis.size, len(fx.basis.sensor_points)) if problem.is_reduced else None)
        if self._shipped is None or self._shipped[0] != key:
            self._shipped = (key, projected_basis(problem))
        projected = self._shipped[1]
        futures = {
            self.executor.submit(fit_task, self.study, projected, state, t): i
            for i, t in enumerate(tasks)
        }
        out: list = [None] * len(tasks)
        for fut in cf.as_completed(futures):
            i = futures[fut]
            out[i] = fut.result()
            if done is not None:
                done(i, out[i])
        return out


@contextlib.contextmanager
def open_loops(
    study: Study,
    model: AcousticModel,
    workers: int | None = None,
    scheduler: str | None = None,
    ctx: UpdateContext | None = None,
) -> Iterator[FrequencyLoops]:
    """The frequency loops of a run: serial, ``workers`` local processes or a Dask cluster.

    Parameters
    ----------
    study : Study
    model : AcousticModel
        The study's model already built in this process (used by the serial mode).
    workers : int, optional
        Local worker processes (1 or None: serial).
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``).
    ctx : UpdateContext, optional
        The update context already built in this process on ``model``.
    """
    path = str(study.path)
    remember(path, study, model, ctx)
    if scheduler:
        with _dask_executor(path, scheduler) as (executor, label):
            yield FrequencyLoops(path, executor, label)
        return
    if not workers or workers <= 1:
        yield FrequencyLoops(path, None, "serial")
        return
    threads = max(1, _cores() // workers)
    numerics = parent_numerics()
    # "spawn": a forked child would inherit the parent's thread pools half alive.
    setup = (path, numerics, threads, os.getpid())
    spawn = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(
        workers, mp_context=spawn, initializer=init_process, initargs=setup
    ) as pool:
        yield FrequencyLoops(path, pool, f"{workers} local processes, {threads} thread(s) each")


@contextlib.contextmanager
def _dask_executor(study: str, address: str):
    try:
        from distributed import Client
    except ImportError:
        raise ValueError(
            '--scheduler needs Dask distributed: pip install "dask[distributed]"'
        ) from None
    # Dask is optional: its plugin is imported only when a cluster is used.
    from cre.commands.dask_plugin import CreWorkerSetup, threads_per_worker

    try:
        client = Client(address, timeout=DASK_CONNECT_TIMEOUT)
    except OSError as exc:
        raise ValueError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    with client:
        plugin = CreWorkerSetup(study, threads_per_worker(client), parent_numerics())
        register = getattr(client, "register_plugin", None) or client.register_worker_plugin
        register(plugin, name=f"cre-setup-{Path(study).stem}")
        n = len(client.scheduler_info()["workers"])
        with client.get_executor(pure=False) as executor:
            yield executor, f"Dask cluster at {address} ({n} workers)"
