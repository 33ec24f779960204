"""One BLAS thread for the small dense algebra of a reduced evaluation.

A reduced evaluation is an LU of a few hundred unknowns and some products of
that size. Measured on this 2-core machine, OpenBLAS's threads make such work
several times slower (the reduced ``suggest`` of benches/diagnosis_perf.py
on the 2.2k-dof cabin: 109 s with two threads, 24 s with this limit), and
more so when other processes share the cores. The N × r products of the
basis and the certificate keep their threads.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from functools import lru_cache

from threadpoolctl import ThreadpoolController


@lru_cache(maxsize=1)
def _controller() -> ThreadpoolController:
    return ThreadpoolController()


def one_blas_thread() -> AbstractContextManager:
    """A context in which BLAS runs on one thread (a few µs to enter)."""
    return _controller().limit(limits=1, user_api="blas")
