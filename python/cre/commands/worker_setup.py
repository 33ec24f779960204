"""What every worker process copies from the run's parent: the arithmetic and its life.

Same numbers everywhere. The Rust core's dense kernels (faer) split their work
by the *parallelism degree* they are given (``cre._core.set_num_threads``):
on one thread they run sequential kernels, on several the threaded ones, and
the two sum in another order, a rounding-level difference that stage 2's
fits amplify (the stage-1 uncertainties weight them). So every process gets
the parent's degree, whatever its share of the cores. How many threads
actually run is a separate setting, the size of the core's thread pool
(``RAYON_NUM_THREADS``), which does not change the arithmetic: a worker with
one core runs the parent's split on one thread. BLAS (numpy's) gets the
parent's thread count too, since a threaded BLAS may also split a reduction.

Workers die with their parent: on Linux the kernel sends them SIGKILL when it
ends (``prctl(PR_SET_PDEATHSIG)``), elsewhere (and as a second line) a thread
polls the parent's pid and ends the worker when it is gone.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass

from cre import _core

#: Seconds between two looks of a worker's watchdog at its parent.
WATCH_INTERVAL = 0.5

_PR_SET_PDEATHSIG = 1
_limits = []  # threadpoolctl limits kept alive for the worker's life


@dataclass(frozen=True)
class Numerics:
    """The arithmetic settings of a run, the same in every process.

    Attributes
    ----------
    split : int
        Parallelism degree of the Rust core's kernels (decides how they sum).
    blas : int or None
        numpy's BLAS threads (None: unknown, left alone).
    """

    split: int
    blas: int | None

    def label(self) -> str:
        blas = f", BLAS {self.blas}" if self.blas else ""
        return f"core split {self.split}{blas}"


def parent_numerics() -> Numerics:
    """The settings of this process, for the workers to copy."""
    blas = None
    try:
        from threadpoolctl import threadpool_info

        counts = [i["num_threads"] for i in threadpool_info() if i.get("user_api") == "blas"]
        blas = max(counts) if counts else None
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        pass
    return Numerics(max(1, _core.num_threads()), blas)


def apply_numerics(numerics: Numerics, threads: int | None = None) -> None:
    """Give this process the parent's arithmetic, running on ``threads`` threads.

    ``threads`` sizes the core's thread pool (``RAYON_NUM_THREADS``); it takes
    effect if the pool has not started yet, as in a new worker process.
    """
    if threads is not None:
        os.environ["RAYON_NUM_THREADS"] = str(max(1, int(threads)))
    _core.set_num_threads(numerics.split)
    if numerics.blas:
        from threadpoolctl import threadpool_limits

        _limits.append(threadpool_limits(limits=numerics.blas, user_api="blas"))


def die_with_parent(parent: int) -> None:
    """End this process when the process ``parent`` ends (see the module notes)."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the watchdog stays
            pass
    if os.getppid() != parent:  # the parent ended before the signal was asked for
        os._exit(1)
    threading.Thread(target=_watch, args=(parent,), name="cre-parent-watch", daemon=True).start()


def _watch(parent: int) -> None:
    while True:
        time.sleep(WATCH_INTERVAL)
        if os.getppid() != parent:
            os._exit(1)
