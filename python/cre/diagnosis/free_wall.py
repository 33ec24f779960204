"""A free admittance per frequency on a set of patches (stage-1 style, theory §8).

What a wall law on these patches could do at best: at each frequency the
complex admittance (shared by the patches) that minimizes ``e²``, with
``Re a ≥ 0``, warm-started from the neighbouring frequency. It is the data that
the wall effects fit their models to for a starting point, and the
"any wall law here" bound in the screening table. Results are cached on the
problem per patch set and state, because absorber, panel and leak candidates
on one patch share them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize as so

from cre.diagnosis.problem import ModelState, Problem
from cre.reduced.blas import one_blas_thread


@dataclass
class FreeWall:
    """Per-frequency admittance of a patch set and what remains of ``e²``.

    Attributes
    ----------
    patches : tuple of str
    admittance : ndarray of complex, shape (n_freqs,)
        m/(Pa·s).
    e2, e2_start : ndarray, shape (n_freqs,)
        ``Σ_l e²`` with the free admittance and with the state's own.
    evaluations : int
    """

    patches: tuple[str, ...]
    admittance: np.ndarray
    e2: np.ndarray
    e2_start: np.ndarray
    evaluations: int


def smooth_key(patches: Sequence[str], state: ModelState) -> tuple:
    """Cache key of a patch group's smooth screening admittance for ``state``
    (set by :func:`cre.diagnosis.suggest.screen_smooth`)."""
    return ("smooth", tuple(patches), id(state))


def free_admittance(problem: Problem, state: ModelState, patches: Sequence[str]) -> FreeWall:
    """Fit one free complex admittance per frequency to ``patches`` (shared).

    Parameters
    ----------
    problem : Problem
    state : ModelState
        The model; its admittance of ``patches`` is replaced.
    patches : sequence of str
    """
    key = ("free", tuple(patches), id(state))
    if key in problem.cache:
        return problem.cache[key]
    idx = [problem.patch_names.index(p) for p in patches]
    rho_c = problem.rho_c
    n_f = len(problem.freqs)
    out = np.zeros(n_f, dtype=complex)
    e2 = np.zeros(n_f)
    e2_start = np.zeros(n_f)
    count = 0
    warm = None
    for i in range(n_f):
        trial = state.copy()

        def fun(x, i=i, trial=trial):
            nonlocal count
            count += 1
            trial.admittance[i, idx] = (x[0] + 1j * x[1]) / rho_c
            r = problem.evaluate_at(i, trial)
            g = sum(r.grad_patch[p] for p in patches) / rho_c
            return r.total, g

        own = state.admittance[i, idx[0]] * rho_c
        e2_start[i] = fun(np.array([own.real, own.imag]))[0]
        # One start per frequency: the smooth screening fit where there is one,
        # else the neighbour's solution; the state's own value as a fallback.
        smooth = problem.cache.get(smooth_key(patches, state))
        if smooth is not None:
            guess = smooth[i] * rho_c
            x0 = np.array([max(guess.real, 0.0), guess.imag])
        elif warm is not None:
            x0 = warm
        else:
            x0 = np.array([max(own.real, 0.0), own.imag])
        scale = max(fun(x0)[0], 1e-300)
        with one_blas_thread():  # two parameters: threads only slow it
            sol = so.minimize(
                lambda x, s=scale: tuple(v / s for v in fun(x)),
                x0,
                jac=True,
                method="L-BFGS-B",
                bounds=[(0.0, None), (None, None)],
                options={"maxiter": 40, "gtol": 1e-9, "ftol": 1e-12},
            )
        best = (sol.fun * scale, sol.x)
        e2[i], warm = best
        out[i] = (warm[0] + 1j * warm[1]) / rho_c
    result = FreeWall(tuple(patches), out, e2, e2_start, count)
    problem.cache[key] = result
    return result
