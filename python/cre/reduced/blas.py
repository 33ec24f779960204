"""One BLAS thread for the small dense algebra of a reduced evaluation.

Where a reduced evaluation runs in numpy (the pivoted LU path and the
Hessian), it is an LU of a few hundred unknowns and some products of that
size. Measured on this 2-core machine, OpenBLAS's threads make such work
several times slower (the reduced ``suggest`` of benches/diagnosis_perf.py
on the 2.2k-dof cabin: 109 s with two threads, 24 s with this limit), and
more so when other processes share the cores. Only the LU of a large basis
gains from a second thread (at r = 400: 3.3 ms against 4.2 ms; no gain below
r ≈ 300), and it gets the core's threads, which the executors set per worker
so that workers do not oversubscribe. The N × r products of the basis and
the certificate keep their threads, and so does the core's path (C), which
does not call BLAS (entering the limit cost about 20 µs per evaluation).
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from functools import lru_cache

from threadpoolctl import ThreadpoolController

from cre import _core

#: Order of the dense LU from which it runs on the core's threads (measured
#: crossover on 2 cores: equal at r = 250, 9 % faster at 300, 28 % at 400).
THREADED_LU_FROM = 320


@lru_cache(maxsize=1)
def _controller() -> ThreadpoolController:
    return ThreadpoolController()


def one_blas_thread() -> AbstractContextManager:
    """A context in which BLAS runs on one thread (a few µs to enter)."""
    return _controller().limit(limits=1, user_api="blas")


def lu_threads(n: int) -> AbstractContextManager:
    """A context for the dense LU of order ``n``: one thread below
    :data:`THREADED_LU_FROM`, the core's threads from there."""
    threads = _core.num_threads() if n >= THREADED_LU_FROM else 1
    return _controller().limit(limits=threads, user_api="blas")
