"""The Dask worker set-up of ``cre`` (imported only when Dask is used)."""

from __future__ import annotations

import os
from collections import Counter

from distributed import Client, WorkerPlugin

from cre.commands.worker_setup import apply_numerics
from cre.commands.workers import worker_model


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def threads_per_worker(client: Client) -> dict[str, int]:
    """Rust-core threads of each worker: its host's cores over the Dask threads on that host,
    so that the workers of one machine do not oversubscribe its cores."""
    workers = client.scheduler_info()["workers"]
    cores = client.run(_cores)
    per_host = Counter()
    for info in workers.values():
        per_host[info["host"]] += info["nthreads"]
    return {
        addr: max(1, cores.get(addr, 1) // max(per_host[info["host"]], 1))
        for addr, info in workers.items()
    }


class CreWorkerSetup(WorkerPlugin):
    """Gives each worker the client's arithmetic (:mod:`cre.commands.worker_setup`) on its
    share of its host's cores, and builds the study's model once per worker."""

    def __init__(self, study: str, threads: dict[str, int], numerics):
        self.study, self.threads, self.numerics = study, dict(threads), numerics

    def setup(self, worker) -> None:
        apply_numerics(self.numerics, self.threads.get(worker.address, 1))
        worker_model(self.study)
