"""Choosing points one at a time, then exchanging them while the criterion improves.

A greedy selection adds, at each step, the point whose addition raises the
criterion most (every point's gain from one conditioning of the set and a
small determinant or trace per point, :func:`cre.plan.information.gains`).
The exchange pass then takes each chosen point out in turn and puts back the
best point given the others, until a whole pass changes nothing: greedy
choices made early, before the later points were known, are revised.
Points kept from an existing layout are never taken out.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

#: Relative improvement below which an exchange is not worth making.
EXCHANGE_TOL = 1e-9
#: Most exchange passes (each visits every chosen point once).
MAX_PASSES = 8


@dataclass
class Selection:
    """The chosen points and how the criterion grew.

    Attributes
    ----------
    chosen : list of int
        The new points, in the order of the final layout (kept points excluded).
    value : float
        The criterion of kept plus chosen points.
    greedy : list of float
        The criterion after each greedy step.
    exchanges : int
        Points replaced by the exchange passes.
    passes : int
    """

    chosen: list[int]
    value: float
    greedy: list[float] = field(default_factory=list)
    exchanges: int = 0
    passes: int = 0


def select(
    n: int,
    kept: Sequence[int],
    available: Sequence[int],
    value_of: Callable[[list[int]], float],
    gains_of: Callable[[list[int]], np.ndarray],
    exchange: bool = True,
) -> Selection:
    """Choose ``n`` points of ``available`` to add to ``kept``.

    Parameters
    ----------
    n : int
    kept : sequence of int
        Points always in the set.
    available : sequence of int
        The points that may be chosen.
    value_of : callable
        The criterion of a set (list of points), higher is better.
    gains_of : callable
        The gain of adding each point to a set, (n_points,) (points of the set
        may have any value: they are never chosen again).
    exchange : bool
        Run the exchange passes after the greedy selection.
    """
    available = np.asarray(sorted(set(available) - set(kept)), dtype=int)
    if n > len(available):
        raise ValueError(f"{n} positions wanted but only {len(available)} candidates are free")
    kept = list(kept)
    chosen: list[int] = []
    trace = []
    for _ in range(n):
        best = _best(gains_of(kept + chosen), available, kept + chosen)
        chosen.append(best)
        trace.append(value_of(kept + chosen))
    value = value_of(kept + chosen) if chosen else value_of(kept)
    out = Selection(chosen, value, trace)
    if not exchange:
        return out
    for _ in range(MAX_PASSES):
        out.passes += 1
        changed = False
        for slot in range(len(chosen)):
            others = kept + chosen[:slot] + chosen[slot + 1 :]
            best = _best(gains_of(others), available, others)
            if best == chosen[slot]:
                continue
            trial = value_of(others + [best])
            if trial > value + EXCHANGE_TOL * max(1.0, abs(value)):
                chosen[slot], value = best, trial
                out.exchanges += 1
                changed = True
        if not changed:
            break
    out.chosen, out.value = chosen, value
    return out


def _best(gain: np.ndarray, available: np.ndarray, taken: list[int]) -> int:
    g = np.asarray(gain, dtype=float)[available].copy()
    g[np.isin(available, taken)] = -np.inf
    g[~np.isfinite(g)] = -np.inf
    if not np.isfinite(g).any():
        raise ValueError("no candidate position adds anything (all gains are undefined)")
    return int(available[int(np.argmax(g))])
