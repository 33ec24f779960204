"""``cre update --reduced``: both stages on a certified reduced basis.

When estimated cheaper (:mod:`cre.diagnosis.basis_choice`) or when asked,
stage 1 runs on a reduced basis for the band of the updating frequencies (the
cavity's modes and static corrections for the study's loads, sensors and
material patches), enriched once at the nominal state, then certified at
every stage-1 result and enriched until the ``e²``, the sensor pressures and
the fitted parameters of every listed model hold to their tolerances
(:func:`cre.update.certified_fit`). The result is then re-evaluated with the
full-order CRE at the frequencies where the certificate is weakest and the
difference is reported (``update.json``, key ``reduced``).

The reduced stage 1 takes seconds to a minute where the full order takes
minutes to hours, so it is not checkpointed point by point: ``--resume``
runs it again, with the same numbers (the basis is seeded).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping

import numpy as np

from cre.commands.context import UpdateContext
from cre.commands.executor import chains
from cre.reduced import ReducedCreFunctional, build_basis
from cre.update import (
    PARAMETER_TOLERANCE,
    CertifiedFitOptions,
    EnrichmentError,
    EnrichOptions,
    ModelFit,
    OperatingPoint,
    Stage1Result,
    certified_fit,
    enrich,
    verify,
)
from cre.update.certificate import E2_TOLERANCE, PRESSURE_TOLERANCE

#: Key separating a material from a model's label in the flat names of the fits.
_SEP = " / "

Fits = dict[str, list[ModelFit]]


def reduced_functional(ctx: UpdateContext) -> ReducedCreFunctional:
    """The study's CRE on a basis for the band of its updating frequencies, with
    static corrections for every patch of its materials."""
    fx = ctx.functional
    patches = [p for u in ctx.unknowns.values() for p in u.patches]
    basis = build_basis(
        ctx.model,
        (float(ctx.freqs.min()), float(ctx.freqs.max())),
        sensors=fx.sensors,
        patches=patches,
    )
    return ReducedCreFunctional(
        ctx.model,
        fx.sensors,
        ctx.study.load_cases(),
        {u.name: list(u.patches) for u in ctx.unknowns.values()},
        sigma=ctx.measured.sigma,
        r=ctx.study.update.r,
        sensor_names=ctx.measured.sensors,
        free_gain=fx.free_gain,
        openings=fx.openings,
        basis=basis,
    )


def reduced_update(
    ctx: UpdateContext,
    chain: int,
    fit_all: Callable[[Stage1Result, Fits | None], Fits],
    tol_e2: float = E2_TOLERANCE,
    tol_pressure: float = PRESSURE_TOLERANCE,
    tol_parameters: float = PARAMETER_TOLERANCE,
    echo: Callable[[str], None] = print,
) -> tuple[Stage1Result, Fits, dict]:
    """Stage 1 and stage 2 on a certified reduced basis, then the full-order check.

    Parameters
    ----------
    ctx : UpdateContext
    chain : int
        Stage 1's chains, as in ``cre update --chain``: the first frequency of
        each chain starts from the nominal model, the others from their
        neighbour's solution.
    fit_all : callable
        ``fit_all(stage1, previous)``: every listed model of every material,
        by material, best first (``previous``: the fits of the round before,
        or None), as :func:`cre.commands.update.run_stage2`.
    tol_e2, tol_pressure, tol_parameters : float
        Relative errors allowed on ``e²``, on the sensor pressures and on every
        fitted parameter of every model.
    echo : callable

    Returns
    -------
    stage1 : Stage1Result
    fits : dict of str to list of ModelFit
    info : dict
        What ``update.json`` reports under ``reduced``: the basis, the
        estimated errors, and the full-order check.
    """
    t0 = time.perf_counter()
    functional = reduced_functional(ctx)
    basis = functional.basis
    built = {"size": basis.size, "modes": basis.n_modes, "seconds": time.perf_counter() - t0}
    freqs, measured = ctx.freqs, ctx.measured.frf
    nominal = {u: (lambda f, u=u: ctx.nominal_start(f)[u]) for u in ctx.unknowns}
    # One round at the nominal state so that stage 1 starts on a basis that has
    # seen the band's residuals; the certificates that decide come later, at
    # the stage-1 results.
    point = OperatingPoint(freqs, measured, nominal)
    once = EnrichOptions(tol_e2=tol_e2, tol_pressure=tol_pressure, max_rounds=1, strict=False)
    enrich(functional, point, once)
    firsts = [g[0] for g in chains(freqs, chain)]

    def fit_flat(s1: Stage1Result, previous: Mapping[str, ModelFit] | None):
        by_material = fit_all(s1, None if previous is None else _unflatten(previous))
        return {f"{m}{_SEP}{f.label}": f for m, fs in by_material.items() for f in fs}

    try:
        done = certified_fit(
            functional,
            point.with_admittance(ctx.nominal_start(freqs[0])),
            fit_flat,
            CertifiedFitOptions(
                tol_e2=tol_e2,
                tol_pressure=tol_pressure,
                tol_parameters=tol_parameters,
                strict=False,
            ),
            starts={float(f): ctx.nominal_start(f) for f in firsts},
        )
    except EnrichmentError as exc:
        # Not a tolerance missed (that is reported, strict=False) but an
        # estimate that cannot be made: the full order is the way on.
        raise ValueError(
            f"{ctx.study.path}: the reduced update cannot be certified ({exc}); "
            "run cre update with --full-order"
        ) from None
    s1 = done.stage1
    found = {p.frequency: p.admittance for p in s1.points}
    final = {u: (lambda f, u=u: found[float(f)][u]) for u in ctx.unknowns}
    seconds = time.perf_counter() - t0
    check = verify(
        functional, point.with_admittance(final), certificate=done.certifications[-1].certificate
    )
    cert = done.certifications[-1].certificate
    info = {
        "basis": built | {"final_size": basis.size},
        "tolerances": {"e2": tol_e2, "pressure": tol_pressure, "parameters": tol_parameters},
        "seconds": seconds,
        "certified": bool(done.converged and done.certifications[-1].converged),
        "estimated_e2_error": float(cert.e2_error.max()),
        "estimated_pressure_error": float(cert.pressure_error.max()),
        # Per material and model: the estimated full-order minus reduced value
        # of every parameter, in its unit.
        "estimated_parameter_error": _nested(done.basis_error),
        "rounds": [
            {"basis_size": r, "worst_parameter_error": w, "enriched_at_hz": at}
            for r, w, at in done.history
        ],
        "full_order_check": {
            "freqs": check.freqs.tolist(),
            "e2_reduced": check.e2_reduced.tolist(),
            "e2_full": check.e2_full.tolist(),
            "e2_error": check.e2_error.tolist(),
            "e2_estimate": check.e2_estimate.tolist(),
            "pressure_error": check.pressure_error.tolist(),
        },
    }
    worst = float(np.max(check.e2_error))
    echo(
        f"reduced basis: r = {basis.size} ({basis.n_modes} modes), "
        f"{'certified' if info['certified'] else 'NOT certified'} to e² {tol_e2:g}, "
        f"pressures {tol_pressure:g}, parameters {tol_parameters:g}; full-order check at "
        f"{', '.join(f'{f:g}' for f in check.freqs)} Hz: e² within {worst:.1e}"
    )
    return s1, _unflatten(done.fits), info


def _unflatten(flat: Mapping[str, ModelFit]) -> Fits:
    out: Fits = {}
    for key, fit in flat.items():
        out.setdefault(key.split(_SEP, 1)[0], []).append(fit)
    return {m: sorted(fs, key=lambda f: f.aic) for m, fs in out.items()}


def _nested(flat: Mapping[str, Mapping[str, float]]) -> dict:
    out: dict = {}
    for key, errors in flat.items():
        material, label = key.split(_SEP, 1)
        out.setdefault(material, {})[label] = dict(errors)
    return out
