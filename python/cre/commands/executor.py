"""Frequency loops run serially, on local processes or on a Dask cluster.

Every mode calls the same task functions on the same inputs, so the numbers
do not depend on where they ran:

- serial (the default): in this process, with a checkpoint after every point;
- ``workers=N``: a :class:`concurrent.futures.ProcessPoolExecutor` whose
  initializer builds each worker's model and CRE functional once and gives
  the Rust core ``cores // N`` threads, so N workers do not oversubscribe the
  machine;
- ``scheduler=ADDRESS``: a :mod:`dask.distributed` cluster through
  :meth:`Client.get_executor`, with a worker plugin doing the same set-up
  (the study and its files must be readable at the same path on the workers).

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

from cre import _core
from cre.commands.context import UpdateContext, build_context
from cre.forward import frequency_response
from cre.update import Stage1Point, stage1

#: Seconds to wait for a Dask scheduler before giving up.
DASK_CONNECT_TIMEOUT = 10

#: Contexts built in this process, by study path: each worker builds its own once.
_CONTEXTS: dict[str, UpdateContext] = {}


def chains(freqs: Sequence[float], length: int) -> list[list[float]]:
    """The stage-1 chains: consecutive runs of ``length`` frequencies, in order."""
    if length < 1:
        raise ValueError(f"the chain length must be at least 1, got {length}")
    freqs = [float(f) for f in freqs]
    return [freqs[i : i + length] for i in range(0, len(freqs), length)]


def worker_context(study: str) -> UpdateContext:
    """The context of ``study`` in this process, built on first use."""
    key = str(Path(study).resolve())
    if key not in _CONTEXTS:
        _CONTEXTS[key] = build_context(key)
    return _CONTEXTS[key]


def solve_chain(
    ctx: UpdateContext,
    freqs: Sequence[float],
    done: Mapping[float, Stage1Point] | None = None,
    on_point: Callable[[Stage1Point], None] | None = None,
) -> list[Stage1Point]:
    """Stage 1 over one chain, reusing the points in ``done`` exactly as computed."""
    idx = ctx.index(freqs)
    result = stage1(ctx.functional, ctx.freqs[idx], ctx.measured.frf[idx],
                    ctx.nominal_start(freqs[0]), done=done, on_point=on_point)  # fmt: skip
    return result.points


def stage1_task(study: str, freqs: list[float], done: dict) -> list[Stage1Point]:
    """A chain of stage 1 on a worker (see :func:`solve_chain`)."""
    return solve_chain(worker_context(study), freqs, done)


def forward_task(study: str, freqs: np.ndarray, admittance: dict) -> np.ndarray:
    """Model FRFs (n_freqs, n_loads, n_sensors) at the measured sensors on a worker.

    ``admittance`` maps patches to their values at ``freqs`` (arrays), so that
    no function has to travel to the worker.
    """
    ctx = worker_context(study)
    f = ctx.functional
    return frequency_response(ctx.model, freqs, f.sensors, ctx.study.load_cases(), admittance,
                              f.sensor_names).values  # fmt: skip


def _init_process(study: str, threads: int) -> None:
    _core.set_num_threads(threads)
    worker_context(study)


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


class FrequencyLoops:
    """Where the frequency loops of one run go; use :func:`open_loops`.

    Attributes
    ----------
    label : str
        "serial", "2 local processes" or "Dask cluster at ADDRESS".
    executor : concurrent.futures.Executor or None
        None when serial.
    """

    def __init__(self, ctx: UpdateContext, executor: cf.Executor | None, label: str):
        self.ctx, self.executor, self.label = ctx, executor, label
        self.study = str(ctx.study.path)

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
            for g in todo:
                sub = {f: done[f] for f in g if f in done}
                for p in solve_chain(self.ctx, g, sub, on_point):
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
        chunk: int = 4,
        advance: Callable[[int], None] | None = None,
    ) -> np.ndarray:
        """Model FRFs at ``freqs`` with per-patch admittance arrays, chunk by chunk."""
        blocks = [slice(i, i + chunk) for i in range(0, len(freqs), chunk)]

        def args(b):
            return self.study, freqs[b], {p: np.asarray(v)[b] for p, v in admittance.items()}

        if self.executor is None:
            parts = []
            for b in blocks:
                parts.append(forward_task(*args(b)))
                if advance:
                    advance(len(freqs[b]))
            return np.concatenate(parts)
        futures = {self.executor.submit(forward_task, *args(b)): b for b in blocks}
        for fut in cf.as_completed(futures):
            if advance:
                advance(len(freqs[futures[fut]]))
        return np.concatenate([f.result() for f in futures])


@contextlib.contextmanager
def open_loops(
    ctx: UpdateContext, workers: int | None = None, scheduler: str | None = None
) -> Iterator[FrequencyLoops]:
    """The frequency loops of a run: serial, ``workers`` local processes or a Dask cluster.

    Parameters
    ----------
    ctx : UpdateContext
        The context already built in this process (used by the serial mode).
    workers : int, optional
        Local worker processes (1 or None: serial).
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``).
    """
    study = str(ctx.study.path)
    _CONTEXTS[str(Path(study).resolve())] = ctx
    if scheduler:
        with _dask_executor(study, scheduler) as (executor, label):
            yield FrequencyLoops(ctx, executor, label)
        return
    if not workers or workers <= 1:
        yield FrequencyLoops(ctx, None, "serial")
        return
    threads = max(1, _cores() // workers)
    # "spawn": a forked child would inherit the parent's thread pools half alive.
    with cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                initializer=_init_process,
                                initargs=(study, threads)) as pool:  # fmt: skip
        yield FrequencyLoops(ctx, pool, f"{workers} local processes, {threads} thread(s) each")


@contextlib.contextmanager
def _dask_executor(study: str, address: str):
    try:
        from distributed import Client
    except ImportError:
        raise ValueError(
            '--scheduler needs Dask distributed: pip install "dask[distributed]"'
        ) from None
    from cre.commands.dask_plugin import CreWorkerSetup, threads_per_worker

    try:
        client = Client(address, timeout=DASK_CONNECT_TIMEOUT)
    except OSError as exc:
        raise ValueError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    with client:
        plugin = CreWorkerSetup(study, threads_per_worker(client))
        register = getattr(client, "register_plugin", None) or client.register_worker_plugin
        register(plugin, name=f"cre-setup-{Path(study).stem}")
        n = len(client.scheduler_info()["workers"])
        with client.get_executor(pure=False) as executor:
            yield executor, f"Dask cluster at {address} ({n} workers)"
