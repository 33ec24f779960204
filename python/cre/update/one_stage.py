"""The paper's former one-stage CRE updating, the baseline of the two-stage one.

``Σ_f e²(f, a(f; θ))`` is minimized over the physical parameters ``θ`` of
every material's admittance model directly, on a fine frequency grid; the
gradient is the chain rule through ``∂a/∂θ`` of the CRE gradient with
respect to ``Re a`` and ``Im a``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize as so

from cre.admittance import AdmittanceModel
from cre.functional import CreFunctional
from cre.update.layout import ParameterLayout


@dataclass
class OneStageResult:
    """Parameters found by the one-stage method.

    Attributes
    ----------
    layout : ParameterLayout
    values : dict of str to float
        Keys ``material.parameter``.
    e2 : float
        ``Σ_f e²`` at the solution.
    e2_start : float
    iterations, evaluations : int
        Optimizer iterations; CRE evaluations (each a factorization).
    seconds : float
    converged : bool
    message : str
    """

    layout: ParameterLayout
    values: dict[str, float]
    e2: float
    e2_start: float
    iterations: int
    evaluations: int
    seconds: float
    converged: bool
    message: str

    def to_dict(self) -> dict:
        return {
            k: getattr(self, k)
            for k in (
                "values",
                "e2",
                "e2_start",
                "iterations",
                "evaluations",
                "seconds",
                "converged",
                "message",
            )
        }


def one_stage(
    functional: CreFunctional,
    freqs: np.ndarray,
    measured: np.ndarray,
    models: Mapping[str, AdmittanceModel],
    start: Mapping[str, float],
    tie: Sequence[Sequence[str]] = (),
    fixed: Mapping[str, complex] | None = None,
    gtol: float = 1e-10,
    ftol: float = 1e-14,
    max_iterations: int = 500,
) -> OneStageResult:
    """Fit the model parameters of every material to the CRE over all frequencies.

    Parameters
    ----------
    functional : CreFunctional
        The CRE; its materials must all have a model.
    freqs : array_like, shape (n_freqs,)
        Frequencies, Hz (the paper's fine grid).
    measured : array_like, shape (n_freqs, n_loads, n_sensors)
        Measured FRFs.
    models : mapping of str to AdmittanceModel
        Model of each material.
    start : mapping
        Starting values (keys ``material.parameter``, or ``{material: {name: value}}``).
    tie : sequence of sequences of str
        Materials that share their parameters of the same name.
    fixed : mapping, optional
        Admittances of the other patches.
    gtol, ftol, max_iterations :
        L-BFGS-B convergence criterion on ``Σe²/Σe²_start`` in internal variables.
    """
    missing = [m for m in functional.materials if m not in models]
    if missing:
        raise ValueError(f"no admittance model for material(s) {', '.join(missing)}")
    layout = ParameterLayout(models, tie)
    freqs = np.asarray(freqs, dtype=float)
    measured = np.asarray(measured, dtype=complex)
    fluid = functional.model.fluid
    count = {"n": 0}
    t0 = time.perf_counter()

    def total(u):
        x = layout.to_physical(u)
        dx = layout.dphys_dinternal(x)
        per = {m: layout.admittance_and_jacobian(x, m, freqs, fluid) for m in models}
        value, grad = 0.0, np.zeros(layout.size)
        for i, f in enumerate(freqs):
            count["n"] += 1
            res = functional.evaluate(f, measured[i], {m: per[m][0][i] for m in models}, fixed)
            value += res.total
            for m in models:
                g = res.grad_material[m]
                j = per[m][1][i]
                grad += g[0] * j.real + g[1] * j.imag
        return value, grad * dx

    u0 = layout.to_internal(layout.vector(start))
    first, _ = total(u0)
    scale = first if first > 0 else 1.0
    lo, hi = layout.internal_bounds()
    sol = so.minimize(
        lambda u: tuple(v / scale for v in total(u)),
        u0,
        jac=True,
        method="L-BFGS-B",
        bounds=list(zip(lo, hi, strict=True)),
        options={"gtol": gtol, "ftol": ftol, "maxiter": max_iterations},
    )
    x = layout.to_physical(sol.x)
    return OneStageResult(
        layout=layout,
        values=layout.as_dict(x),
        e2=float(sol.fun * scale),
        e2_start=first,
        iterations=int(sol.nit),
        evaluations=count["n"],
        seconds=time.perf_counter() - t0,
        converged=bool(sol.success),
        message=str(sol.message),
    )
