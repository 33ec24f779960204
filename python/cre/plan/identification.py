"""Planning for identification: the microphones that tell the most about the materials.

The criterion is D-optimality (the log-determinant of the information: the
volume of the confidence region) or A-optimality (the sum of the variances)
of the stage-1 admittances at every frequency, or of one stage-2 model's
parameters (:mod:`cre.plan.target`). The information that drives the search
is the CRE's (:mod:`cre.plan.information`, on the reduced basis) or the
forward model's Fisher information; the intervals reported for the plan and
the study's current layout are computed again by the CRE functional itself
(:func:`cre.plan.intervals.cre_stage1`), and random layouts of the same size
are scored for comparison.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from cre.functional import CreFunctional
from cre.plan.candidates import Positions
from cre.plan.information import INFORMATION_KINDS, Design, condition, criterion, gains
from cre.plan.intervals import (
    LayoutPrediction,
    cre_stage1,
    stage1_from_information,
    stage2_intervals,
)
from cre.plan.problem import PlanProblem
from cre.plan.response import FullOrderResponse, unknown_derivative
from cre.plan.selection import Selection, select
from cre.plan.target import TARGETS, material_models, model_derivative, nominal_fits
from cre.reduced import ReducedCreFunctional
from cre.reduced.blas import one_blas_thread

CRITERIA = ("D", "A")


@dataclass
class IdentificationPlan:
    """A plan for identification and what it predicts.

    Attributes
    ----------
    new : Positions
        The planned microphones (named ``plan1``, ``plan2``, …, with their σ).
    kept : Positions
    selection : Selection
    criterion, information, target : str
    models : dict of str to str
        The stage-2 model of each material.
    predictions : dict of str to LayoutPrediction
        ``plan`` and ``current`` (the CRE's own intervals), ``plan (fast)``
        (the information that drove the search), ``plan (fisher)``, and
        ``random`` (the median of the random layouts).
    random : list of LayoutPrediction
    frequencies : list of float or None
        The frequencies chosen, if asked.
    frequency_prediction : dict of str to Stage2Interval
        Stage 2's intervals from the chosen frequencies alone.
    agreement : dict
        How close the predictions are to each other and to the full order.
    seconds : dict of str to float
    """

    new: Positions
    kept: Positions
    selection: Selection
    criterion: str
    information: str
    target: str
    models: dict[str, str]
    predictions: dict[str, LayoutPrediction]
    random: list[LayoutPrediction] = field(default_factory=list)
    frequencies: list[float] | None = None
    frequency_prediction: dict = field(default_factory=dict)
    agreement: dict = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)


def plan_identification(
    problem: PlanProblem,
    n: int,
    criterion_kind: str = "D",
    information: str = "cre",
    target: str = "stage1",
    model: str | None = None,
    n_random: int = 20,
    seed: int = 0,
    n_frequencies: int | None = None,
    check: bool = True,
) -> IdentificationPlan:
    """Choose ``n`` microphones that identify the study's materials best.

    Parameters
    ----------
    problem : PlanProblem
    n : int
        New microphones (beside the kept ones).
    criterion_kind : {"D", "A"}
    information : {"cre", "fisher"}
        What drives the search: the CRE's information (needs the reduced basis)
        or the forward model's Fisher information.
    target : {"stage1", "stage2"}
        The stage-1 admittances, or the parameters of each material's stage-2
        model (``model`` where listed, else its first).
    n_random : int
        Random layouts of the same size scored for comparison.
    seed : int
        Seed of the random layouts.
    n_frequencies : int, optional
        Also choose this many of the frequencies for stage 2.
    check : bool
        Compare the reduced sensitivities at the plan with the full order.
    """
    if criterion_kind not in CRITERIA:
        raise ValueError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion_kind!r}")
    if information not in INFORMATION_KINDS:
        raise ValueError(
            f"information must be one of {', '.join(INFORMATION_KINDS)}, got {information!r}"
        )
    if target not in TARGETS:
        raise ValueError(f"target must be one of {', '.join(TARGETS)}, got {target!r}")
    if information == "cre" and not problem.is_reduced:
        raise ValueError(
            "the CRE's information at every candidate needs the reduced basis; "
            "use the Fisher information on the full order"
        )
    if not problem.unknowns:
        raise ValueError(f"{problem.study.path}: no [[material]] to identify")
    # Small dense algebra throughout, which OpenBLAS's threads slow down by 100×
    # on two cores (a 11 × 470 triangular solve: 15 ms against 0.1 ms).
    with one_blas_thread():
        return _plan(
            problem,
            n,
            criterion_kind,
            information,
            target,
            model,
            n_random,
            seed,
            n_frequencies,
            check,
        )


def _plan(
    problem, n, criterion_kind, information, target, model, n_random, seed, n_frequencies, check
) -> IdentificationPlan:
    seconds = {}
    t0 = time.perf_counter()
    study, freqs, fluid = problem.study, problem.freqs, problem.model.fluid
    nominal = problem.nominal()
    models = material_models(study, problem.unknowns, model)
    nominal_fits(models, freqs, nominal, fluid)
    unknowns = {u.name: u.patches for u in problem.unknowns.values()}
    d1 = unknown_derivative(problem.model.patch_names, freqs, unknowns, problem.rho_c)
    s1 = problem.response.sample(freqs, problem.state, d1, model_error=problem.is_reduced)
    sigma = problem.sigma(s1.rms_level())
    beta = problem.beta if information == "cre" else 0.0
    shared = target == "stage2"
    s2 = None
    if shared or n_frequencies:
        d2 = model_derivative(models, problem.model.patch_names, freqs, problem.unknowns, fluid)
        s2 = problem.response.sample(freqs, problem.state, d2)
        s2.model_error = s1.model_error
    seconds["sensitivities"] = time.perf_counter() - t0

    design = Design(s2 if shared else s1, sigma, beta, shared)
    value_of, gains_of = _criterion_functions(design, criterion_kind)
    t1 = time.perf_counter()
    sel = select(n, list(problem.kept_index), list(problem.candidate_index), value_of, gains_of)
    seconds["selection"] = time.perf_counter() - t1
    rows = [*problem.kept_index, *sel.chosen]
    new = _new_positions(problem, sel.chosen, sigma)

    t2 = time.perf_counter()

    def fast(rows, name, beta_used, method):
        info = condition(Design(s1, sigma, beta_used, False), list(rows)).information
        s = stage1_from_information(info, list(unknowns), problem.rho_c)
        return LayoutPrediction(
            name, len(rows), method, s, stage2_intervals(freqs, nominal, s, models, fluid)
        )

    predictions = {
        "plan (fast)": fast(rows, "plan", beta, _method(information, problem)),
        "plan (fisher)": fast(rows, "plan", 0.0, "Fisher information of the forward model"),
    }
    rng = np.random.default_rng(seed)
    random = []
    for k in range(n_random):
        pick = rng.choice(problem.candidate_index, size=n, replace=False)
        random.append(
            fast(
                [*problem.kept_index, *pick], f"random {k + 1}", beta, _method(information, problem)
            )
        )
    if random:
        predictions["random"] = median_prediction(random, f"median of {n_random} random layouts")
    seconds["random layouts"] = time.perf_counter() - t2

    t3 = time.perf_counter()
    layouts = [("plan", rows)]
    if problem.current is not None and len(problem.current):
        layouts.append(("current", list(problem.current_index)))
    for name, layout_rows in layouts:
        fx = layout_functional(problem, layout_rows, sigma)
        s = cre_stage1(fx, freqs, nominal)
        predictions[name] = LayoutPrediction(
            name,
            len(layout_rows),
            f"the CRE's exact Hessian ({_order(fx)})",
            s,
            stage2_intervals(freqs, nominal, s, models, fluid),
        )
    seconds["CRE intervals"] = time.perf_counter() - t3
    agreement = {
        "fast_vs_cre": _ratio_spread(predictions["plan (fast)"], predictions["plan"]),
        "fisher_vs_cre": _ratio_spread(predictions["plan (fisher)"], predictions["plan"]),
    }
    if check and problem.is_reduced:
        t4 = time.perf_counter()
        agreement["reduced_vs_full_order"] = _full_order_check(problem, rows, d1, s1)
        seconds["full-order check"] = time.perf_counter() - t4

    chosen_freqs, freq_pred = None, {}
    if n_frequencies:
        t5 = time.perf_counter()
        chosen_freqs, freq_pred = _frequencies(
            problem,
            s2,
            sigma,
            beta,
            rows,
            n_frequencies,
            criterion_kind,
            predictions["plan"],
            models,
        )
        seconds["frequencies"] = time.perf_counter() - t5
    seconds["total"] = time.perf_counter() - t0
    return IdentificationPlan(
        new,
        problem.kept,
        sel,
        criterion_kind,
        information,
        target,
        {mm.material: mm.label for mm in models},
        predictions,
        random,
        chosen_freqs,
        freq_pred,
        agreement,
        seconds,
    )


def _criterion_functions(design: Design, kind: str):
    """``value_of(set)`` and ``gains_of(set)`` sharing one conditioning per set."""
    memo: dict[tuple, object] = {}

    def conditioned(rows):
        key = tuple(rows)
        if key not in memo:
            memo.clear()
            memo[key] = condition(design, list(rows))
        return memo[key]

    def value_of(rows):
        return criterion(conditioned(rows).information, kind, design.shared)

    def gains_of(rows):
        return gains(conditioned(rows), kind, design.shared)

    return value_of, gains_of


def _method(information: str, problem: PlanProblem) -> str:
    if information == "fisher":
        return "Fisher information of the forward model"
    return "the CRE's information on the reduced basis"


def _order(fx) -> str:
    return "reduced basis" if hasattr(fx, "basis") else "full order"


def _new_positions(problem: PlanProblem, chosen, sigma) -> Positions:
    points = problem.points[np.asarray(chosen, dtype=int)]
    names = tuple(f"plan{i + 1}" for i in range(len(chosen)))
    return Positions(names, points, sigma[np.asarray(chosen, dtype=int)], "cre plan")


def layout_functional(problem: PlanProblem, rows, sigma):
    """The CRE functional of a layout (points ``rows``): on the plan's reduced basis
    when the plan runs on one, else on the full order."""
    rows = np.asarray(rows, dtype=int)
    args = (
        problem.model,
        problem.points[rows],
        problem.study.load_cases(),
        {u.name: list(u.patches) for u in problem.unknowns.values()},
    )
    r = problem.beta / (1 + problem.beta)
    if problem.is_reduced:
        return ReducedCreFunctional(*args, sigma=sigma[rows], r=r, basis=problem.functional.basis)
    return CreFunctional(*args, sigma=sigma[rows], r=r)


def median_prediction(layouts: list[LayoutPrediction], name: str) -> LayoutPrediction:
    """Per unknown, frequency and parameter, the median over the layouts."""
    first = layouts[0]
    s1 = {}
    for u in first.stage1_sigma:
        stack = np.array([p.stage1_sigma[u] for p in layouts])
        s1[u] = np.median(stack.real, axis=0) + 1j * np.median(stack.imag, axis=0)
    s2 = {}
    for key in first.stage2:
        widths = [p.stage2[key].relative_width for p in layouts]
        k = int(np.argsort(widths)[len(widths) // 2])
        s2[key] = layouts[k].stage2[key]
    return LayoutPrediction(name, first.n_microphones, first.method, s1, s2)


def _ratio_spread(a: LayoutPrediction, b: LayoutPrediction) -> dict:
    """The ratios of ``a``'s stage-1 deviations to ``b``'s, over every unknown and frequency."""
    ratios = np.concatenate(
        [
            np.concatenate(
                [
                    a.stage1_sigma[u].real / b.stage1_sigma[u].real,
                    a.stage1_sigma[u].imag / b.stage1_sigma[u].imag,
                ]
            )
            for u in b.stage1_sigma
        ]
    )
    ratios = ratios[np.isfinite(ratios)]
    if not len(ratios):
        return {"min": None, "median": None, "max": None}
    return {
        "min": float(ratios.min()),
        "median": float(np.median(ratios)),
        "max": float(ratios.max()),
    }


def _full_order_check(problem: PlanProblem, rows, derivative, sampled) -> dict:
    """The reduced pressures and sensitivities at the plan's points against the full order."""
    pts = problem.points[np.asarray(rows, dtype=int)]
    full = FullOrderResponse(problem.model, problem.study.load_cases(), pts).sample(
        problem.freqs, problem.state, derivative
    )
    red_p = sampled.pressure[:, :, rows]
    red_j = sampled.sensitivity[:, :, rows]

    def rel(a, b):
        scale = np.max(np.abs(b), axis=tuple(range(1, b.ndim)), keepdims=True)
        return float(np.max(np.abs(a - b) / scale))

    return {"pressure": rel(red_p, full.pressure), "sensitivity": rel(red_j, full.sensitivity)}


def _frequencies(problem, s2, sigma, beta, rows, k, kind, plan_prediction, models):
    """``k`` of the frequencies that inform the stage-2 parameters most, with the plan."""
    n_f = len(problem.freqs)
    if k > n_f:
        raise ValueError(f"--frequencies {k}: only {n_f} frequencies to choose from")
    info = condition(Design(s2, sigma, beta, True), list(rows)).information

    def value_of(chosen):
        return (
            criterion(info[list(chosen)], kind, True)
            if chosen
            else criterion(np.zeros((1, *info.shape[1:])), kind, True)
        )

    def gains_of(chosen):
        base = value_of(chosen)
        return np.array(
            [value_of([*chosen, i]) - base if i not in chosen else -np.inf for i in range(n_f)]
        )

    sel = select(k, [], list(range(n_f)), value_of, gains_of)
    index = sorted(sel.chosen)
    nominal = {u: a[index] for u, a in problem.nominal().items()}
    sigma1 = {u: s[index] for u, s in plan_prediction.stage1_sigma.items()}
    pred = stage2_intervals(problem.freqs[index], nominal, sigma1, models, problem.model.fluid)
    return [float(problem.freqs[i]) for i in index], pred
