"""The cheap score of a candidate: the first-order drop of ``e²`` along its gradient.

For a new wall law on patch (or material) ``k`` the gradient at the current
state is the sensitivity ``s_k = Λᴴ B_k P`` of theory §6, which every CRE
evaluation already returns (``grad_patch``). Along the steepest-descent
direction ``d`` in normalized admittance ``ρc·a``, ``e²(t) ≈ e₀ − |g|² t + q t²``;
one more evaluation at a trial step gives ``q``, and the predicted drop is the
minimum of that parabola. For effects on the whole cavity, the same is done in
the effect's own (scaled) parameters. One extra pass over the frequencies per
candidate, against the tens of passes a fit costs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cre.diagnosis.budget import fit_in_rounds
from cre.diagnosis.effects import Effect
from cre.diagnosis.fitting import objective
from cre.diagnosis.free_wall import smooth_key
from cre.diagnosis.problem import Evaluation, ModelState, Problem
from cre.diagnosis.tasks import FitTask, serial_fits
from cre.diagnosis.walls import SmoothWall

#: First-round iterations of the smooth wall laws (:mod:`cre.diagnosis.budget`): six
#: parameters from one start, where a candidate with the materials has about ten
#: from two groups of starts.
SCREEN_FIRST_ITERATIONS = 10


@dataclass
class Screen:
    """Predicted drop of ``Σe²`` for a patch set or an effect.

    Attributes
    ----------
    name : str
        A patch, a material or an effect label.
    patches : tuple of str
        Patches of a wall family (empty for a cavity effect).
    sensitivity : float
        ``Σ_f |∂e²/∂(ρc a)|`` (wall families) or ``|∂Σe²/∂u|`` (effects).
    predicted_drop : float
        Predicted decrease of ``Σe²``.
    """

    name: str
    patches: tuple[str, ...]
    sensitivity: float
    predicted_drop: float


def _parabola_drop(e0: float, slope2: float, e_t: float, t: float) -> float:
    """Drop at the minimum of ``e0 − slope2·t' + q t'²`` through ``(t, e_t)``."""
    q = (e_t - e0 + slope2 * t) / t**2
    linear = e0 - e_t
    if q <= 0:
        return max(linear, 0.0)
    return float(min(max(slope2**2 / (4 * q), linear), e0))


def screen_walls(
    problem: Problem, state: ModelState, base: Evaluation, families: dict[str, Sequence[str]]
) -> list[Screen]:
    """Predicted drop for a free admittance on each family of patches (per frequency)."""
    rho_c = problem.rho_c
    out = []
    for name, patches in families.items():
        idx = [problem.patch_names.index(p) for p in patches]
        trial = state.copy()
        drop, sens = 0.0, 0.0
        for i, r in enumerate(base.results):
            g = sum(r.grad_patch[p] for p in patches) / rho_c  # per unit ρc·a
            x0 = state.admittance[i, idx[0]] * rho_c
            d = -g.copy()
            if x0.real <= 0 and d[0] < 0:
                d[0] = 0.0  # Re a ≥ 0: a rigid wall can only start absorbing
            slope2 = float(-(g @ d))
            sens += float(np.hypot(*g))
            if slope2 <= 0:
                continue
            t = 0.5 * r.total / slope2
            if d[0] < 0:
                t = min(t, -0.999 * x0.real / d[0])
            trial.admittance[i, idx] = (x0 + t * (d[0] + 1j * d[1])) / rho_c
            e_t = problem.evaluate_at(i, trial).total
            trial.admittance[i, idx] = state.admittance[i, idx]
            drop += _parabola_drop(r.total, slope2, e_t, t)
        out.append(Screen(name, tuple(patches), sens, drop))
    return out


def screen_effect(problem: Problem, state: ModelState, effect: Effect) -> Screen:
    """Predicted drop for an effect on the whole cavity, from its default parameters."""
    params = effect.parameters
    x0 = effect.default()
    e0, grad, _, _ = objective(problem, state, effect, x0)
    gu = grad * np.array([p.dphys(v) for p, v in zip(params, x0, strict=True)])
    u0 = np.array([p.to_internal(v) for p, v in zip(params, x0, strict=True)])
    lo = np.array([p.internal_bounds()[0] for p in params])
    hi = np.array([p.internal_bounds()[1] for p in params])
    d = -gu.copy()
    d[(u0 <= lo) & (d < 0)] = 0.0
    d[(u0 >= hi) & (d > 0)] = 0.0
    slope2 = float(-(gu @ d))
    if slope2 <= 0:
        return Screen(effect.label, (), float(np.linalg.norm(gu)), 0.0)
    t = 0.5 * e0 / slope2
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(d > 0, (hi - u0) / d, np.where(d < 0, (lo - u0) / d, np.inf))
    t = float(min(t, 0.999 * np.min(room)))
    u = u0 + t * d
    x = np.array([p.to_physical(v) for p, v in zip(params, u, strict=True)])
    e_t = objective(problem, state, effect, x)[0]
    return Screen(effect.label, (), float(np.linalg.norm(gu)), _parabola_drop(e0, slope2, e_t, t))


def screen_smooth(
    problem: Problem,
    state: ModelState,
    base: Evaluation,
    patches: Sequence[str],
    max_iterations: int = 25,
    fits=None,
    seeds: dict | None = None,
) -> list[Screen]:
    """Fit the generic :class:`~cre.diagnosis.walls.SmoothWall` to each patch alone; the
    drop of ``Σe²`` it achieves is what a wall law there can explain.

    A rigid patch gets the smooth law; a patch with an admittance (a
    material's) gets a smooth correction of it. Each rigid patch's fitted
    smooth admittance is kept in the problem's cache (and in ``seeds``, by
    patch group) as the start of its free-wall fit (:mod:`cre.diagnosis.free_wall`).
    ``fits``: the runner of the fits (default serial, see :mod:`cre.diagnosis.tasks`).
    """
    f_c = float(np.sqrt(problem.freqs.min() * problem.freqs.max()))
    walls = []
    for p in patches:
        m = problem.patch_names.index(p)
        a = state.admittance[:, m]
        walls.append(SmoothWall([p], f_c, a / state.density_ratio if np.any(a) else None))
    tasks = [FitTask(w, starts=[w.default()], max_iterations=max_iterations) for w in walls]
    out = []
    for p, wall, fit in zip(
        patches,
        walls,
        fit_in_rounds(fits or serial_fits, problem, state, tasks, first=SCREEN_FIRST_ITERATIONS),
        strict=True,
    ):
        if wall.base is None:
            a = wall.admittance(problem, wall.vector(fit.values))[0][:, 0]
            problem.cache[smooth_key((p,), state)] = a
            if seeds is not None:
                seeds[(p,)] = a
        sens = sum(float(np.hypot(*r.grad_patch[p])) for r in base.results) / problem.rho_c
        out.append(Screen(p, (p,), sens, max(base.total - fit.total, 0.0)))
    return out
