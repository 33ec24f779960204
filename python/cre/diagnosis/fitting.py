"""Fitting an effect's parameters to the CRE over all diagnosis frequencies.

``Σ_f e²(f; θ)`` is minimized over the effect's parameters (the one-stage
method of theory §8 applied to one effect), with the gradient from the
chain rule: for a patch admittance ``a_p``, the sound speed ``c``, a load
gain ``g_l`` and a point admittance ``Y_k``,

    ∂e²/∂θ = Σ_p ∇_a e² · ∂a_p/∂θ + ∇_c e² · ∂c/∂θ + Σ_l ∇_ε e² · (∂g_l/∂θ)/g_l
             + Σ_k ∇_Y e² · ∂Y_k/∂θ

(each ``∇`` as [∂/∂Re, ∂/∂Im] of the CRE gradients, the load one taken for a
relative scaling ``1 + ε``). The covariance of the parameters is ``β H⁻¹``
with ``H`` the Hessian of ``Σe²`` at the minimum (with ``W = 1/σ²``,
``Σe²/β`` is a generalized least-squares misfit of complex data; cf. stage 1).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.optimize as so

from cre.diagnosis.effects import Effect
from cre.diagnosis.moved import position_gradient
from cre.diagnosis.problem import Evaluation, ModelState, Problem
from cre.reduced.blas import one_blas_thread

#: A second group of starts is refined when its best start's Σe² is within this
#: factor of the best start's.
START_RATIO = 3.0


def _pair(z: np.ndarray) -> np.ndarray:
    return np.stack([np.real(z), np.imag(z)], axis=-1)


def objective(problem: Problem, state: ModelState, effect: Effect, x: np.ndarray):
    """``Σ_f e²`` of the state with the effect at ``x``, its gradient, and the evaluation.

    Returns
    -------
    total : float
    grad : ndarray, shape (k,)
        ``∂Σe²/∂θ`` in the physical units of each parameter.
    evaluation : Evaluation
    new_state : ModelState
    """
    new, d = effect.apply(problem, state, np.asarray(x, dtype=float))
    positions = [
        (w, o)
        for w, o in (("sensor", d.sensor_offset), ("source", d.source_offset))
        if o is not None
    ]
    ev = problem.evaluate(new, fields=bool(positions))
    grad = np.zeros(effect.n_params)
    names = problem.patch_names
    # Only the patches the effect moves: a reduced evaluation computes each
    # patch's gradient on demand.
    moved = [] if d.admittance is None else np.flatnonzero(np.any(d.admittance != 0, axis=(0, 2)))
    for i, r in enumerate(ev.results):
        if len(moved):
            gp = np.array([r.grad_patch[names[m]] for m in moved])  # (n_moved, 2)
            da = _pair(d.admittance[i][moved]).transpose(0, 2, 1)
            grad += np.einsum("pc,pck->k", gp, da)
        if d.sound_speed is not None:
            grad += r.grad_sound_speed @ _pair(d.sound_speed[i]).T
        if d.load_gain is not None:
            rel = d.load_gain[i] / new.load_gain[i][:, None]  # (n_l, k)
            grad += np.einsum("lc,lck->k", r.grad_load, _pair(rel).transpose(0, 2, 1))
        if d.point_admittance is not None and d.point_admittance.size:
            dy = _pair(d.point_admittance[i]).transpose(0, 2, 1)  # (n_points, 2, k)
            grad += np.einsum("pc,pck->k", r.grad_point, dy)
        for which, dx in positions:
            grad += np.einsum("pd,pdk->k", position_gradient(problem, i, new, r, which), dx)
    return ev.total, grad, ev, new


@dataclass
class Fit:
    """An effect fitted to the data.

    Attributes
    ----------
    effect : Effect
    values : dict of str to float
        Fitted parameters (physical units).
    ci95 : dict of str to tuple of float
        95 % confidence interval of each parameter (NaN when the curvature is
        singular).
    state : ModelState
        The model with the effect.
    evaluation : Evaluation
        ``e²`` and the noise floor per frequency with the effect.
    evaluations : int
        CRE evaluations spent (each one factorization per frequency).
    seconds : float
    converged : bool
    """

    effect: Effect
    values: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    state: ModelState
    evaluation: Evaluation
    evaluations: int
    seconds: float
    converged: bool
    std_internal: np.ndarray | None = None

    def interval(self, level: float = 0.95) -> dict[str, tuple[float, float]]:
        """Two-sided confidence interval of each parameter at ``level`` (normal quantile)."""
        from scipy.stats import norm

        z = float(norm.ppf(0.5 + level / 2))
        out = {}
        for j, p in enumerate(self.effect.parameters):
            s = np.nan if self.std_internal is None else self.std_internal[j]
            u = p.to_internal(self.values[p.name])
            conv = (lambda v: float(np.exp(v))) if p.log else (lambda v: float(v * p.scale))  # noqa: B023
            out[p.name] = (conv(u - z * s), conv(u + z * s)) if np.isfinite(s) else (np.nan, np.nan)
        return out

    @property
    def total(self) -> float:
        return self.evaluation.total

    @property
    def n_params(self) -> int:
        """Parameters the effect adds (see :attr:`Effect.n_counted`)."""
        return self.effect.n_counted


def fit_effect(
    problem: Problem,
    state: ModelState,
    effect: Effect,
    starts: list[np.ndarray] | None = None,
    max_iterations: int = 80,
    uncertainty: bool = True,
) -> Fit:
    """Fit ``effect`` on top of ``state`` to all diagnosis frequencies.

    Parameters
    ----------
    problem : Problem
    state : ModelState
    effect : Effect
    starts : list of ndarray, optional
        Starting points (physical); default ``effect.starts(...)``, or its
        ``start_groups`` if it has them (a joint fit with materials: the best
        start of each group is refined and the better end kept). Each start is
        evaluated once and the best is refined.
    max_iterations : int
        L-BFGS-B iterations of the refinement.
    uncertainty : bool
        Compute the confidence intervals (2k more passes over the frequencies).
    """
    # The optimizer's and the gradients' algebra is on vectors of a few to a few
    # dozen entries, which OpenBLAS's threads slow down (measured 1.4x on the
    # demo's fits); the core's factorizations do not use BLAS.
    with one_blas_thread():
        return _fit_effect(problem, state, effect, starts, max_iterations, uncertainty)


def _fit_effect(
    problem: Problem,
    state: ModelState,
    effect: Effect,
    starts: list[np.ndarray] | None,
    max_iterations: int,
    uncertainty: bool,
) -> Fit:
    t0 = time.perf_counter()
    count = {"n": 0}
    effect = effect.locate(problem, state)  # a hole's place, found by a scan (leak_effect)
    params = effect.parameters
    if starts is not None:
        groups = [starts]
    elif hasattr(effect, "start_groups"):
        groups = effect.start_groups(problem, state)
    else:
        groups = [effect.starts(problem, state)]
    to_u = lambda x: np.array([p.to_internal(v) for p, v in zip(params, x, strict=True)])  # noqa: E731
    to_x = lambda u: np.array([p.to_physical(v) for p, v in zip(params, u, strict=True)])  # noqa: E731

    def total(u):
        count["n"] += 1
        x = to_x(u)
        value, grad, _, _ = objective(problem, state, effect, x)
        return value, grad * np.array([p.dphys(v) for p, v in zip(params, x, strict=True)])

    lo, hi = [p.lower for p in params], [p.upper for p in params]
    bounds = [p.internal_bounds() for p in params]
    ends = []
    firsts = []
    for group in groups:
        if not len(group):
            continue
        scored = sorted(
            ((total(to_u(np.clip(x0, lo, hi)))[0], to_u(np.clip(x0, lo, hi))) for x0 in group),
            key=lambda t: t[0],
        )
        firsts.append(scored[0])
    best_start = min(e for e, _ in firsts)
    for e_start, u0 in firsts:
        # Another group is refined too unless it starts far worse than the best.
        if e_start > START_RATIO * best_start:
            continue
        scale = max(e_start, 1e-300)
        # ftol: relative progress of Σe² per iteration; 1e-10 of the start is far
        # below what moves a parameter within its confidence interval.
        sol = so.minimize(
            lambda u, s=scale: tuple(v / s for v in total(u)),
            u0,
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={"maxiter": max_iterations, "gtol": 1e-9, "ftol": 1e-10},
        )
        ends.append((float(sol.fun) * scale, sol))
    _, sol = min(ends, key=lambda t: t[0])
    x = to_x(sol.x)
    value, _, ev, new = objective(problem, state, effect, x)
    std = _std_internal(problem, total, sol.x, value) if uncertainty else None
    new.effects = (*state.effects, effect.describe(effect.values(x)))
    fit = Fit(
        effect,
        effect.values(x),
        {},
        new,
        ev,
        count["n"] + 1,
        time.perf_counter() - t0,
        bool(sol.success),
        std,
    )
    fit.ci95 = fit.interval(0.95)
    return fit


def reevaluate(problem: Problem, state: ModelState, fit: Fit) -> Fit:
    """The fit at the same values, evaluated again (after the reduced basis grew)."""
    x = fit.effect.vector(fit.values)
    _, _, ev, new = objective(problem, state, fit.effect, x)
    new.effects = fit.state.effects
    return Fit(
        fit.effect,
        dict(fit.values),
        dict(fit.ci95),
        new,
        ev,
        fit.evaluations + 1,
        fit.seconds,
        fit.converged,
        fit.std_internal,
    )


def add_uncertainty(problem: Problem, state: ModelState, fit: Fit) -> Fit:
    """Fill in the confidence intervals of a fit made with ``uncertainty=False``."""
    params = fit.effect.parameters

    def total(u):
        x = np.array([p.to_physical(v) for p, v in zip(params, u, strict=True)])
        _, grad, _, _ = objective(problem, state, fit.effect, x)
        return 0.0, grad * np.array([p.dphys(v) for p, v in zip(params, x, strict=True)])

    u = np.array([p.to_internal(fit.values[p.name]) for p in params])
    with one_blas_thread():  # small vectors, as in fit_effect
        fit.std_internal = _std_internal(problem, total, u, fit.total)
    fit.evaluations += 2 * len(u)
    fit.ci95 = fit.interval(0.95)
    return fit


def _std_internal(problem, total, u, value):
    """Standard deviations in internal variables from ``cov = β H⁻¹`` (Hessian by
    central differences of the exact gradient); NaN where it is singular."""
    k = len(u)
    hess = np.zeros((k, k))
    for j in range(k):
        h = 1e-4 * max(1.0, abs(u[j]))
        up, um = u.copy(), u.copy()
        up[j] += h
        um[j] -= h
        hess[:, j] = (total(up)[1] - total(um)[1]) / (2 * h)
    hess = 0.5 * (hess + hess.T)
    beta = problem.functional.beta
    try:
        cov = beta * np.linalg.inv(hess)
    except np.linalg.LinAlgError:
        return np.full(k, np.nan)
    if not problem.noise_known:
        cov *= (value / beta) / max(problem.n_data - k / 2, 1.0)
    d = np.diag(cov)
    return np.where(d > 0, np.sqrt(np.abs(d)), np.nan)
