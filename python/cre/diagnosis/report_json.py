"""``diagnosis.json`` in the contract of ``cre diagnose``::

    {"misfit": {"normalized": float, "noise_floor": float|null, ...},
     "localization": [{"patch": str, "share": float, "explained": float|null}, …],
     "candidates": [{"effect": str, "target": str|null, "misfit_after": float,
                     "drop": float, "n_params": int, "parameters": {…},
                     "how_to_add": str, ...}, …]}

with candidates best first. Misfits are ``Σe²/floor`` (× the noise floor)
throughout: ``misfit_after`` with the effect, ``explained`` (localization) the
drop a wall law on that wall achieves. ``parameters`` are the candidate's own;
the materials re-fitted with it are under ``materials``. A pair of effects has
``effects``, each part with its own kind, target and parameters.

:func:`map_dict` is ``diagnosis-map.json``: the boundary as triangles (3D) or
segments (2D) with what each wall explains, for the report's 3D viewer.
"""

from __future__ import annotations

import math

import numpy as np

from cre.diagnosis.localize import Localization
from cre.diagnosis.suggest import Suggestion


def _num(x: float) -> float:
    return float(x) if math.isfinite(float(x)) else 0.0


def _study_edits(candidate) -> list[dict] | None:
    """The study form of a candidate (:mod:`cre.diagnosis.forms`), None if it has none."""
    try:
        return candidate.effect.study_edits(candidate.fit.values)
    except NotImplementedError:
        return None


def _maybe(x) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def _parts(effect, values: dict) -> list[dict] | None:
    """Each effect of a pair with its own parameters (None for a single effect)."""
    inner = getattr(effect, "effect", effect)
    parts = getattr(inner, "parts", None)
    if parts is None:
        return None
    own = getattr(effect, "own_values", lambda v: v)(values)
    split = inner.split(own)
    return [
        {
            "effect": e.kind,
            "target": e.target,
            "label": e.label,
            "parameters": {k: _num(v) for k, v in vals.items()},
            "how_to_add": e.how_to_add(vals),
        }
        for e, vals in zip(parts, split, strict=True)
    ]


def _suggested(suggestion: Suggestion) -> int | None:
    """The index among the candidates of the one the diagnosis suggests adding, if any."""
    best = suggestion.best
    if best is None:
        return None
    return next((k for k, c in enumerate(suggestion.candidates) if c is best), None)


def candidate_dict(c) -> dict:
    """One candidate as JSON."""
    own = c.own_values
    materials = {k: _num(v) for k, v in c.fit.values.items() if k not in own}
    out = {
        "effect": c.effect.kind,
        "target": c.effect.target,
        "label": c.effect.label,
        "misfit_after": _num(c.normalized),
        "drop": _num(c.drop),
        "n_params": int(c.fit.n_params),
        "parameters": {k: _num(v) for k, v in own.items()},
        "ci95": {k: [_maybe(a), _maybe(b)] for k, (a, b) in c.fit.ci95.items() if k in own},
        "materials": materials,
        "evidence": _num(c.evidence),
        "probability": _num(c.probability),
        "size": _maybe(c.size) if math.isfinite(c.size) else None,
        "negligible": bool(c.negligible),
        "describe": c.effect.describe(c.fit.values),
        "how_to_add": c.effect.how_to_add(c.fit.values),
        "description": c.effect.describe(c.fit.values),
        "study_edits": _study_edits(c),
    }
    parts = _parts(c.effect, c.fit.values)
    if parts is not None:
        out["effects"] = parts
    return out


def diagnosis_dict(
    suggestion: Suggestion, localization: Localization | None, noise_known: bool = True
) -> dict:
    """The contract dictionary of a suggestion and a localization."""
    floor = suggestion.baseline.total_floor
    loc = localization
    misfit = {
        "normalized": _num(suggestion.normalized),
        "noise_floor": _num(floor) if noise_known else None,
        "noise_quantile_99": suggestion.noise_quantile,
    }
    if loc is not None and loc.frequency_misfit is not None:
        misfit["per_frequency"] = [float(v) for v in loc.frequency_misfit]
        misfit["per_sensor"] = [float(v) for v in loc.sensor_misfit]
    best = suggestion.best
    return {
        "misfit": misfit,
        "answer": {
            "found": best is not None,
            "label": best.effect.label if best else None,
            # Detectable but physically negligible (not: nothing detectable at all).
            "negligible": bool(suggestion.negligible),
        },
        "localization": [
            {
                "patch": row["patch"],
                "share": _num(row["share"]),
                "explained": _maybe(row["explained"]),
                "density": _num(row["density"]),
            }
            for row in (loc.table() if loc else [])
        ],
        "candidates": [candidate_dict(c) for c in suggestion.candidates],
        # The candidate the diagnosis suggests (an index of candidates), if any.
        "suggested": _suggested(suggestion),
        # Empty for a full-order diagnosis; with a reduced basis, its check.
        "full_order_check": [
            {"frequency": f, "e2_reduced": _num(r), "e2_full": _num(e)}
            for f, r, e in suggestion.full_order_check
        ],
        "check_rounds": [
            {
                "basis_size": r.basis_size,
                "worst": _num(r.worst),
                "agrees": r.agrees,
                "rows": [
                    {"candidate": n, "frequency": f, "e2_reduced": _num(a), "e2_full": _num(b)}
                    for n, f, a, b in r.rows
                ],
            }
            for r in suggestion.check_rounds
        ],
    }


def map_dict(model, explained_facets: dict, loc: Localization) -> dict:
    """The boundary and what each wall explains, for the report's viewer.

    ``points`` (boundary vertices, m), ``cells`` (vertex indices of each
    triangle or segment), ``patch`` (index into ``patches`` per cell),
    ``patches`` with ``explained`` (× floor) and the error density.
    """
    mesh = model.mesh
    n = mesh.dim
    names = list(explained_facets)
    cells = [np.asarray(mesh.patches[p])[:, :n] for p in names]
    allc = np.concatenate(cells) if cells else np.zeros((0, n), int)
    used, inverse = np.unique(allc, return_inverse=True)
    pts = mesh.points[used, :n]
    return {
        "dim": n,
        "points": np.round(pts, 6).tolist(),
        "cells": inverse.reshape(allc.shape).tolist(),
        "patch": np.concatenate([np.full(len(c), k) for k, c in enumerate(cells)]).tolist(),
        "patches": [
            {"name": p, "explained": _maybe(loc.explained.get(p)), "density": _num(loc.density[p])}
            for p in names
        ],
    }
