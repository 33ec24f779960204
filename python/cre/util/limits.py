"""What a run will cost, said before it starts: too many frequencies, memory, time.

The estimates come from measurements of one factorization and solve of the
cavity's system (``benches/forward_perf.py`` and ``benches/peak_memory.py``): in 3D the sparse
LDLᵀ's factor grows as about ``N^1.4`` and its time as ``N^2`` with the
number of unknowns ``N`` (165 MiB and 0.6 s at 21,213 P2 unknowns; 2.9 GiB
and 31 s at 146,117), in 2D about linearly (260 MiB and 0.46 s at 106,108
unknowns). They are rough (a factor of two either way), enough to tell a run
of minutes from one of days, or one that fits in memory from one that does
not.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass

#: The most frequencies a study may list or a grid may give (each is at least one
#: finite-element solve; a grid with a tiny step would otherwise fill the memory
#: before anything is checked).
MAX_FREQUENCIES = 20_000

#: Estimated run time above which ``cre`` warns before starting, s.
WARN_SECONDS = 4 * 3600.0

#: CRE evaluations per stage-1 frequency (L-BFGS iterations, measured 9-16 on the
#: demo and the example study), and solves per forward-check frequency.
EVALUATIONS_PER_FREQUENCY = 15
SOLVES_PER_CHECK_FREQUENCY = 2
#: What a reduced basis saves per evaluation against the full order (measured 25-31x
#: at 59k unknowns), taken low.
REDUCED_SPEED_UP = 20.0


@dataclass(frozen=True)
class Workload:
    """The estimated cost of a run.

    Attributes
    ----------
    memory_bytes : float
        Peak memory of one factorization, in each process that solves.
    solve_seconds : float
        One factorization and solve.
    seconds : float
        The whole run on one process.
    """

    memory_bytes: float
    solve_seconds: float
    seconds: float


def solve_cost(n_dofs: int, dim: int) -> tuple[float, float]:
    """Estimated (bytes, seconds) of one factorization and solve of ``n_dofs`` unknowns."""
    if dim == 3:
        ratio = n_dofs / 21_213
        return 165 * 2**20 * ratio**1.4, 0.6 * ratio**2
    ratio = n_dofs / 106_108
    return 260 * 2**20 * ratio, 0.46 * ratio**1.2


def available_memory() -> float | None:
    """Bytes of memory available to a new process (Linux: MemAvailable), None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return None


def _size(n: float) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{n / 2**20:.0f} MiB"


def _duration(s: float) -> str:
    if s < 120:
        return f"{s:.0f} s"
    if s < 2 * 3600:
        return f"{s / 60:.0f} min"
    if s < 3 * 86400:
        return f"{s / 3600:.1f} h"
    return f"{s / 86400:.0f} days"


def check_workload(
    model,
    n_freqs: int,
    kind: str = "update",
    reduced: bool = False,
    processes: int = 1,
    n_check: int | None = None,
    echo: Callable[[str], None] | None = None,
) -> Workload:
    """Refuse a run that cannot fit in memory; warn about one that will take hours.

    Parameters
    ----------
    model : AcousticModel
        The cavity (its ``n_dofs`` and mesh dimension).
    n_freqs : int
        Frequencies of the run (stage 1's for an update).
    kind : {"update", "forward", "diagnose"}
    reduced : bool
        Whether an update runs on a reduced basis.
    processes : int
        Processes that factorize at the same time (``--workers``).
    n_check : int, optional
        Frequencies of an update's forward check (default ``n_freqs``).
    echo : callable, optional
        Receives the warning (default: :func:`warnings.warn`).

    Raises
    ------
    ValueError
        If the frequencies exceed :data:`MAX_FREQUENCIES` or the memory the
        factorizations need exceeds what the machine has available.
    """
    if n_freqs > MAX_FREQUENCIES:
        raise ValueError(
            f"{n_freqs:,} frequencies: at most {MAX_FREQUENCIES:,} are allowed (each is at "
            "least one finite-element solve); use a coarser step"
        )
    dim = model.mesh.dim if hasattr(model, "mesh") else 3
    memory, seconds = solve_cost(model.n_dofs, dim)
    solves = float(n_freqs)
    if kind in ("update", "diagnose"):
        per = EVALUATIONS_PER_FREQUENCY / (REDUCED_SPEED_UP if reduced else 1.0)
        solves = n_freqs * per + SOLVES_PER_CHECK_FREQUENCY * (n_check or n_freqs)
    total = solves * seconds / max(processes, 1)
    work = Workload(memory, seconds, total)
    free = available_memory()
    need = memory * max(processes, 1)
    if free is not None and need > free:
        raise ValueError(
            f"{model.n_dofs:,} unknowns need about {_size(need)} of memory for "
            f"{max(processes, 1)} factorization(s) at once, and this machine has "
            f"{_size(free)} available: use a coarser mesh, P1 elements or fewer --workers"
        )
    if total > WARN_SECONDS:
        text = (
            f"{model.n_dofs:,} unknowns and {n_freqs:,} frequencies: this {kind} will take "
            f"about {_duration(total)} (about {_duration(seconds)} per solve); a coarser "
            "mesh or frequency step would shorten it"
        )
        if echo is None:
            import warnings

            warnings.warn(text, stacklevel=2)
        else:
            echo(f"note: {text}")
    return work


def grid_size(start: float, stop: float, step: float) -> int:
    """Frequencies of ``{start, stop, step}`` (stop included when on the grid), without
    making them; :data:`MAX_FREQUENCIES` + 1 when there would be more."""
    n = (stop - start) / step * (1 + 1e-12) + 1e-9
    if not math.isfinite(n) or n >= MAX_FREQUENCIES:
        return MAX_FREQUENCIES + 1
    return int(math.floor(n)) + 1
