"""Planning for discrimination: the microphones whose data decide between explanations.

If hypothesis ``H`` is true, a microphone measures ``p_H`` plus noise, and a
rival ``O`` fitted to those data can move its own parameters to follow. What
it cannot follow is the separation, in noise units (linearized about ``O``'s
fitted state):

    λ_HO(T) = min_δ ‖A^(-1/2) (p_H − p_O − J_O δ)‖²   over the data of layout T

with ``A`` the covariance of the data (the noise alone, or the CRE's with its
model error, :mod:`cre.plan.information`): the expected rise of the misfit
``χ²`` of ``O`` above that of ``H``, the log-likelihood difference the
measurement is expected to show. The plan maximizes the smallest ``λ`` over
every ordered pair, so that whichever explanation is true, the rival is
rejected. The prediction is checked by the CRE itself: the rival fitted by
:func:`cre.diagnosis.fit_effect` to noise-free data of each hypothesis at the
planned layout (:func:`cre_separation`, ``Σe²/β``: the same generalized
least-squares misfit, theory §4). A rival fitted to the measurements may sit
far from where it would go to follow the other hypothesis' data at new
positions, so the rivals are then linearized again where the CRE fitted them
and the selection is repeated, until the layout stays (at most
:data:`ROUNDS` rounds).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from cre.diagnosis.fitting import fit_effect
from cre.diagnosis.problem import Problem
from cre.plan.candidates import Positions
from cre.plan.hypotheses import Hypothesis, make_hypothesis
from cre.plan.identification import layout_functional
from cre.plan.information import PRIOR, whiten
from cre.plan.intervals import state_pressures
from cre.plan.problem import PlanProblem
from cre.plan.selection import Selection, select
from cre.reduced.blas import one_blas_thread

#: Rounds of selection and refitting of the rivals at most.
ROUNDS = 3


@dataclass
class DiscriminationPlan:
    """A plan for discrimination and what it predicts.

    Attributes
    ----------
    new : Positions
        The planned microphones (``plan1``, …).
    kept : Positions
    hypotheses : list of str
    selection : Selection
    information : str
    separation : dict of str to dict
        Per layout (``plan``, ``kept``, ``random``: the median of the random
        layouts), the linearized separation of every ordered pair
        ``"H | O"`` (H true, O fitted) and their minimum, in χ² units.
    cre_separation : dict of str to float
        The same for the plan, from the CRE: the rival's ``Σe²/β`` after fitting
        it to noise-free data of each hypothesis.
    random : list of float
        The minimum separation of each random layout.
    rounds : list of dict
        Each round's positions, predicted and CRE separations.
    seconds : dict of str to float
    """

    new: Positions
    kept: Positions
    hypotheses: list[str]
    selection: Selection
    information: str
    separation: dict[str, dict[str, float]]
    cre_separation: dict[str, float] = field(default_factory=dict)
    random: list[float] = field(default_factory=list)
    rounds: list[dict] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)


class _Pair:
    """One ordered pair: data of ``truth``, rival ``fitted`` (its covariance, its Jacobian)."""

    def __init__(self, truth, fitted, sigma, beta):
        sf = fitted
        resid = (truth.pressure - sf.pressure)[..., None]
        self.vectors = np.concatenate([resid, sf.sensitivity], axis=-1)
        variance = np.array(np.broadcast_to(sigma**2, (len(sf.freqs), len(sigma))))
        if beta and sf.model_error is not None:
            variance = variance + beta * sf.model_error.diagonal
        self.variance, self.sigma, self.beta, self.error = variance, sigma, beta, sf.model_error

    def separations(self, chosen: list[int]) -> tuple[float, np.ndarray]:
        """``λ`` of the set and of the set with each point added."""
        vt, inn = whiten(self.vectors, self.variance, self.sigma, self.beta, self.error, chosen)
        k = self.vectors.shape[-1] - 1

        def parts(v):  # Σ over frequencies, loads and points of the quadratic forms
            r, j = v[..., 0], v[..., 1:]
            q = np.sum(np.abs(r) ** 2, axis=(0, 1))
            b = np.real(np.einsum("flpk,flp->pk", j.conj(), r))
            g = np.real(np.einsum("flpk,flpj->pkj", j.conj(), j))
            return q, b, g

        q_t, b_t, g_t = (
            (x.sum(axis=0) for x in parts(vt)) if chosen else (0.0, np.zeros(k), np.zeros((k, k)))
        )
        q_c, b_c, g_c = parts(inn)
        reg = PRIOR * np.eye(k)
        base = float(q_t - b_t @ np.linalg.solve(g_t + reg, b_t))
        b_all, g_all = b_t + b_c, g_t + g_c + reg
        lam = (
            q_t
            + q_c
            - np.einsum("pk,pk->p", b_all, np.linalg.solve(g_all, b_all[..., None])[..., 0])
        )
        return base, lam


def plan_discrimination(
    problem: PlanProblem,
    hypotheses: list[Hypothesis],
    n: int,
    information: str = "cre",
    n_random: int = 20,
    seed: int = 0,
    check: bool = True,
) -> DiscriminationPlan:
    """Choose ``n`` microphones, beside the kept ones, that tell ``hypotheses`` apart.

    Parameters
    ----------
    problem : PlanProblem
    hypotheses : list of Hypothesis
        At least two, on the problem's frequencies.
    n : int
    information : {"cre", "fisher"}
        The covariance of the data: the CRE's (noise and model error, reduced
        basis) or the noise alone.
    n_random : int
        Random layouts of the same size scored for comparison.
    check : bool
        Predict the plan's separation with the CRE too (two fits per pair).
    """
    if len(hypotheses) < 2:
        raise ValueError("at least two hypotheses are needed to tell them apart")
    if information == "cre" and not problem.is_reduced:
        raise ValueError("the CRE's model error at every candidate needs the reduced basis")
    with one_blas_thread():
        return _plan(problem, hypotheses, n, information, n_random, seed, check)


def _plan(problem, hypotheses, n, information, n_random, seed, check):
    t0 = time.perf_counter()
    seconds = {}
    freqs = problem.freqs
    cre = information == "cre"
    truths = [problem.response.sample(freqs, h.state, h.derivative) for h in hypotheses]
    sigma = problem.sigma(truths[0].rms_level())
    beta = problem.beta if cre else 0.0
    order = [(a, b) for a in range(len(hypotheses)) for b in range(len(hypotheses)) if a != b]
    names = {(a, b): f"{hypotheses[a].label} | {hypotheses[b].label}" for a, b in order}
    # Each rival starts linearized where it was fitted to the measurements; after a
    # selection it is fitted by the CRE to the data of the other hypothesis at the
    # chosen layout and linearized there, and the selection is made again, until
    # the layout stays (local T-optimality, made global over the rival's moves).
    rivals = {pair: hypotheses[pair[1]] for pair in order}
    rounds, cre_sep, chosen_before = [], {}, None
    seconds["sensitivities"] = time.perf_counter() - t0
    for _ in range(ROUNDS if check else 1):
        t1 = time.perf_counter()
        sampled = {}
        for pair, rival in rivals.items():
            sampled[pair] = problem.response.sample(
                freqs, rival.state, rival.derivative, model_error=cre
            )
        pairs = {names[p]: _Pair(truths[p[0]], sampled[p], sigma, beta) for p in order}
        seconds["sensitivities"] += time.perf_counter() - t1
        evaluate, value_of, gains_of = _criterion(pairs)
        t1 = time.perf_counter()
        sel = select(n, list(problem.kept_index), list(problem.candidate_index), value_of, gains_of)
        seconds["selection"] = seconds.get("selection", 0.0) + time.perf_counter() - t1
        rows = [*problem.kept_index, *sel.chosen]
        rounds.append({"positions": [int(i) for i in sel.chosen], "predicted": value_of(rows)})
        if not check:
            break
        t2 = time.perf_counter()
        cre_sep, fits = cre_separation(problem, hypotheses, rows, sigma, rivals, order)
        seconds["CRE check"] = seconds.get("CRE check", 0.0) + time.perf_counter() - t2
        rounds[-1]["cre"] = cre_sep["minimum"]
        if chosen_before is not None and sorted(sel.chosen) == chosen_before:
            break
        chosen_before = sorted(sel.chosen)
        pb = problem.diagnosis_problem()
        rivals = {p: make_hypothesis(pb, problem.state, rivals[p].effect, fits[p]) for p in order}

    def table(rows):
        found = {name: float(v[0]) for name, v in evaluate(rows).items()}
        return found | {"minimum": min(found.values())}

    separation = {"plan": table(rows), "kept": table(list(problem.kept_index))}
    rng = np.random.default_rng(seed)
    random, tables = [], []
    for _ in range(n_random):
        pick = rng.choice(problem.candidate_index, size=n, replace=False)
        tables.append(table([*problem.kept_index, *pick]))
        random.append(tables[-1]["minimum"])
    if tables:
        separation["random"] = {k: float(np.median([t[k] for t in tables])) for k in tables[0]}
    new = Positions(
        tuple(f"plan{i + 1}" for i in range(n)),
        problem.points[sel.chosen],
        sigma[sel.chosen],
        "cre plan",
    )
    out = DiscriminationPlan(
        new,
        problem.kept,
        [h.label for h in hypotheses],
        sel,
        information,
        separation,
        cre_sep,
        random,
        rounds,
        seconds,
    )
    seconds["total"] = time.perf_counter() - t0
    return out


def _criterion(pairs: dict[str, _Pair]):
    """``evaluate(rows)``, ``value_of(rows)`` and ``gains_of(rows)`` of the smallest
    separation over the pairs, sharing one conditioning per set."""
    memo = {}

    def evaluate(rows):
        key = tuple(rows)
        if key not in memo:
            memo.clear()
            memo[key] = {name: p.separations(list(rows)) for name, p in pairs.items()}
        return memo[key]

    def value_of(rows):
        return min(v[0] for v in evaluate(rows).values())

    def gains_of(rows):
        done = evaluate(rows)
        return np.min([v[1] for v in done.values()], axis=0) - value_of(rows)

    return evaluate, value_of, gains_of


def cre_separation(
    problem: PlanProblem,
    hypotheses: list[Hypothesis],
    rows,
    sigma: np.ndarray,
    rivals: dict | None = None,
    order=None,
) -> tuple[dict[str, float], dict]:
    """Per ordered pair ``"H | O"``, the misfit ``Σe²/β`` (the generalized least-squares
    χ² of theory §4, in the units of the linearized separation) of ``O`` fitted by the
    CRE to noise-free data of ``H`` at the layout ``rows``, and the fitted values.

    Parameters
    ----------
    rivals : dict of (int, int) to Hypothesis, optional
        Where each pair's rival starts (default: the hypothesis itself).
    order : list of (int, int), optional
        The ordered pairs (default: all).
    """
    n = len(hypotheses)
    order = order or [(a, b) for a in range(n) for b in range(n) if a != b]
    rivals = rivals or {p: hypotheses[p[1]] for p in order}
    fx = layout_functional(problem, rows, sigma)
    data = {a: state_pressures(fx, problem.freqs, hypotheses[a].state) for a in range(n)}
    out, values = {}, {}
    for a, b in order:
        pb = Problem(fx, problem.freqs, data[a], noise_known=True)
        start = rivals[(a, b)]
        fit = fit_effect(
            pb,
            problem.state.copy(),
            start.effect,
            starts=[start.effect.vector(start.values)],
            uncertainty=False,
        )
        out[f"{hypotheses[a].label} | {hypotheses[b].label}"] = float(fit.total / fx.beta)
        values[(a, b)] = fit.values
    out["minimum"] = min(out.values())
    return out, values
