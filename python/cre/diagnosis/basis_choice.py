"""Full order or reduced basis: the cheaper one for this model and these frequencies.

A diagnosis (and an update) makes a known order of passes over its
frequencies, each one CRE evaluation per frequency. On the full order an
evaluation is one sparse factorization of ``Z``; on a reduced basis it is a
dense ``r × r`` one, after the basis is built (the cavity's modes and the
static corrections, each a solve with one real factorization of
``K − σM₀``) and enriched. :func:`estimate` puts numbers on both from the
model's size, the band, the number of frequencies and, when the choice is
close, a timed factorization of each kind on this model and this machine;
:func:`choose` takes the cheaper.

The constants below were measured with ``benches/basis_choice.py`` (3D box
and cabin, P2, 2k to 60k unknowns, 2 cores).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from cre import _core
from cre.diagnosis.problem import Problem
from cre.reduced.shift import ShiftedSolver
from cre.util.limits import solve_cost

#: Passes over the frequencies of a diagnosis: screening (a smooth wall law per
#: wall, the scans, the microphones) and the candidate fits in two rounds
#: (:mod:`cre.diagnosis.budget`). Measured 485-533 on the cabin (12 walls, one
#: material of one free parameter) on both paths. A material of many free
#: parameters, re-fitted with every candidate, makes more (1,449 on the demo's
#: two-layer seat, 8 parameters); as both paths make the same passes, that
#: moves both estimates and hardly the choice.
PASSES_FIXED = 200
PASSES_PER_WALL = 25
#: Passes of an update: stage 1 (L-BFGS per frequency, measured 9-35 evaluations),
#: the forward check and the misfits.
UPDATE_PASSES = 30
#: A reduced evaluation in the core, s: the dense LDLᵀ of ``Z_r`` and its
#: solves (``r³``). Measured 2.8 ms on average over the cabin's diagnosis at
#: r = 315-405 (2 cores).
REDUCED_AT_300 = 2.0e-3
#: The Python around the core's reduced path C (the result's gradients, the
#: problem's bookkeeping), as a share of the core's time: measured 0.15 on the
#: demo (``benches/evaluation_breakdown.py``: the functional and problem layers).
REDUCED_PYTHON_SHARE = 0.15
#: The optimizer's side of one evaluation in a fit, s, on either path: measured
#: 0.99 ms on the full order and 1.09 ms on the reduced basis (the same
#: benchmark's fit layer).
FIT_OVERHEAD = 1.0e-3
#: Full-order evaluations a reduced diagnosis still makes, in units of one
#: evaluation: the hole scans' solves, the full-order checks of the leading
#: states, the located leaks. Measured 150-270 on the cabin at 9k-53k unknowns.
REDUCED_FULL_EVALUATIONS = 200
#: The same for an update: its full-order check at the weakest frequencies.
UPDATE_FULL_EVALUATIONS = 6
#: The reduced evaluation is timed at most at this order; larger ones scale as ``r³``.
TIMED_ORDER_MAX = 600
#: Building a basis, s: the Lanczos' dense work per mode, and solves per mode.
BASIS_FIXED = 1.0
BASIS_PER_MODE = 0.04
SOLVES_PER_MODE = 3.0
#: Static corrections per patch (its load and its sketch) and enrichment columns
#: (certificate rounds, the full-order check), in solves.
SOLVES_PER_PATCH = 17
ENRICH_SOLVES = 150
#: Above this ratio of the estimates the choice is clear without timing anything.
CLEAR_RATIO = 5.0


@dataclass(frozen=True)
class CostEstimate:
    """Estimated seconds of one run on each path.

    Attributes
    ----------
    full, reduced : float
        s.
    n_dofs, n_freqs, n_modes, basis_size : int
    evaluation_full, evaluation_reduced : float
        One CRE evaluation, s (the full one timed when ``timed``).
    timed : bool
        Whether a factorization was timed on this machine.
    """

    full: float
    reduced: float
    n_dofs: int
    n_freqs: int
    n_modes: int
    basis_size: int
    evaluation_full: float
    evaluation_reduced: float
    timed: bool

    @property
    def reduced_is_cheaper(self) -> bool:
        # A basis as large as the model has nothing to gain, whatever the estimates.
        return self.basis_size < self.n_dofs and self.reduced < self.full

    def to_dict(self) -> dict:
        return asdict(self)


def mode_count(model, band_high: float, cutoff: float = 1.5) -> int:
    """Weyl's estimate of the rigid-cavity modes below ``cutoff × band_high`` (Hz)."""
    k = 2 * np.pi * cutoff * band_high / model.fluid.sound_speed
    pts = model.mesh.points[:, : model.dim]
    size = np.ptp(pts, axis=0)
    measure = float(np.prod(size))  # the bounding box: a cabin is close to its box
    if model.dim == 3:
        return int(measure * k**3 / (6 * np.pi**2) + 1)
    return int(measure * k**2 / (4 * np.pi) + 1)


def _timed_full(functional, freqs: np.ndarray) -> float:
    """Seconds of one full-order CRE evaluation within a pass over the
    frequencies: a pass as the diagnosis makes it (on a small model its
    frequencies run side by side, one per core), over the top few
    frequencies, the best of three (the first includes the symbolic
    analysis), divided by the frequencies it evaluated."""
    k = min(len(freqs), 2 * max(_core.num_threads(), 1))
    top = np.sort(freqs)[-k:]
    meas = np.ones((k, functional.n_loads, functional.n_sensors), dtype=complex)
    pb = Problem(functional, top, meas)
    state = pb.nominal_state()
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        pb.evaluate(state)
        times.append(time.perf_counter() - t0)
    return min(times) / k


def _timed_solve(model) -> float:
    """Seconds of one solve with the real shifted factor (factorization amortized
    over the basis' solves: it is one of them)."""
    t0 = time.perf_counter()
    solver = ShiftedSolver(model, -1.0)
    t_factor = time.perf_counter() - t0
    b = np.ones((model.n_dofs, 16))
    t0 = time.perf_counter()
    solver.solve(b)
    return (time.perf_counter() - t0) / 16 + t_factor / 200


def _timed_reduced(r: int, n_terms: int, n_sensors: int, n_loads: int) -> float:
    """Seconds of one reduced CRE evaluation of order ``r``: the core's path C on
    dense operators of that order (well-conditioned synthetic ones, as the
    flops do not depend on the values), the best of three calls, with the
    Python around it (:data:`REDUCED_PYTHON_SHARE`; the optimizer's share,
    :data:`FIT_OVERHEAD`, is added by :func:`estimate`).

    ``n_terms`` operators make ``Z_r``: a real evaluation sums ``K_r − k²M_r``
    as one and the walls of one admittance as one
    (:meth:`cre.reduced.pathc.ReducedOperators.terms`), so a diagnosis has one
    per material and one for the candidate's wall. Each
    costs a pass over ``r²`` entries: at r = 315, 14 of them took 3.5 ms
    where 3 took 2.5 ms.
    """
    order = min(r, TIMED_ORDER_MAX)
    rng = np.random.default_rng(0)

    def symmetric(scale: float) -> np.ndarray:
        a = rng.standard_normal((order, order)) * (scale / order)
        return np.ascontiguousarray(a + a.T)

    matrices = [np.eye(order) + symmetric(0.1)] + [symmetric(0.1) for _ in range(n_terms - 1)]
    coefficients = np.full(len(matrices), 0.1 + 0.05j)
    coefficients[0] = 1.0
    # B_L is a boundary mass: positive semi-definite, so that W⁻¹ + βS is definite.
    half = rng.standard_normal((order, order)) / order
    less_reliable = np.ascontiguousarray(0.1 * half @ half.T)
    loads = np.ascontiguousarray(rng.standard_normal((order, n_loads)) + 0j)
    sensors = np.ascontiguousarray(rng.standard_normal((n_sensors, order)))
    measured = np.ascontiguousarray(rng.standard_normal((n_loads, n_sensors)) + 0j)
    forms = [symmetric(0.1) for _ in range(2)]  # a candidate's two parameters
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        _core.reduced_path_c(
            matrices,
            coefficients,
            loads,
            sensors,
            less_reliable,
            measured,
            np.ones(n_sensors),
            1.0,
            forms,
            float(order),
            100.0,
        )
        times.append(time.perf_counter() - t0)
    return min(times) * (r / order) ** 3 * (1 + REDUCED_PYTHON_SHARE)


def estimate(functional, freqs, kind: str = "diagnose", timed: bool | None = None) -> CostEstimate:
    """Estimated seconds of a diagnosis (or an update) on the full order and reduced.

    Parameters
    ----------
    functional : CreFunctional
        The study's full-order CRE (its model, sensors, loads, materials).
    freqs : array_like
        The frequencies, Hz.
    kind : {"diagnose", "update"}
    timed : bool, optional
        Time one full-order evaluation and one shifted solve on this machine
        (default: only when the untimed estimates are within :data:`CLEAR_RATIO`).
    """
    model = functional.model
    freqs = np.asarray(freqs, dtype=float)
    n_f, n = len(freqs), model.n_dofs
    n_patches = len(model.patch_names)
    n_modes = mode_count(model, float(freqs.max()))
    r = n_modes + SOLVES_PER_PATCH * n_patches + 4 * functional.n_sensors + 60
    t_red = REDUCED_AT_300 * (r / 300.0) ** 3 * (1 + REDUCED_PYTHON_SHARE) + FIT_OVERHEAD
    _, t_full = solve_cost(n, model.dim)
    t_full *= 1.5  # a CRE evaluation: the factorization and 1 + n_sensors solves
    t_solve = t_full / 30.0

    def costs(t_full, t_solve):
        if kind == "update":
            passes, checks = UPDATE_PASSES, UPDATE_FULL_EVALUATIONS
        else:
            passes = PASSES_FIXED + PASSES_PER_WALL * n_patches
            checks = REDUCED_FULL_EVALUATIONS
        solves = SOLVES_PER_MODE * n_modes + SOLVES_PER_PATCH * n_patches + ENRICH_SOLVES
        basis = BASIS_FIXED + BASIS_PER_MODE * n_modes + solves * t_solve
        full = passes * n_f * (t_full + FIT_OVERHEAD)
        reduced = basis + passes * n_f * t_red + checks * t_full
        return full, reduced

    full, reduced = costs(t_full, t_solve)
    clear = max(full, reduced) > CLEAR_RATIO * min(full, reduced)
    do_time = (not clear) if timed is None else timed
    if r >= n:
        do_time = False  # no basis smaller than the model: nothing to time
    if do_time:
        t_full = _timed_full(functional, freqs)
        t_solve = _timed_solve(model)
        n_terms = 2 + len(functional.materials)
        t_red = _timed_reduced(r, n_terms, functional.n_sensors, functional.n_loads)
        t_red += FIT_OVERHEAD
        full, reduced = costs(t_full, t_solve)
    return CostEstimate(
        float(full), float(reduced), n, n_f, n_modes, r, float(t_full), float(t_red), bool(do_time)
    )


def choose(
    functional, freqs, kind: str = "diagnose", reduced: bool | None = None
) -> tuple[bool, CostEstimate | None]:
    """Whether to run on a reduced basis, and the estimate that decided (None when
    the user chose with ``reduced``)."""
    if reduced is not None:
        return bool(reduced), None
    est = estimate(functional, freqs, kind)
    return est.reduced_is_cheaper, est
