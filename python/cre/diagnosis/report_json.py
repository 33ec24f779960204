"""``diagnosis.json`` in the contract of issue 7::

    {"misfit": {"normalized": float, "noise_floor": float|null},
     "localization": [{"patch": str, "share": float}, …],
     "candidates": [{"effect": str, "target": str|null, "misfit_after": float,
                     "drop": float, "n_params": int, "parameters": {…},
                     "how_to_add": str}, …]}

with candidates best first. ``misfit_after`` is ``Σe²/floor`` with the
effect, ``drop`` the fraction of ``Σe²`` it removes.
"""

from __future__ import annotations

import math

from cre.diagnosis.localize import Localization
from cre.diagnosis.suggest import Suggestion


def _num(x: float) -> float:
    return float(x) if math.isfinite(float(x)) else 0.0


def _study_edits(candidate) -> list[dict] | None:
    """The study form of a candidate (:mod:`cre.study_forms`), None if it has none."""
    try:
        return candidate.effect.study_edits(candidate.fit.values)
    except NotImplementedError:
        return None


def diagnosis_dict(suggestion: Suggestion, localization: Localization | None,
                   noise_known: bool = True) -> dict:  # fmt: skip
    """The contract dictionary of a suggestion and a localization."""
    floor = suggestion.baseline.total_floor
    return {
        "misfit": {
            "normalized": _num(suggestion.normalized),
            "noise_floor": _num(floor) if noise_known else None,
        },
        "localization": [
            {"patch": row["patch"], "share": _num(row["share"])}
            for row in (localization.table() if localization else [])
        ],
        "candidates": [
            {
                "effect": c.effect.kind,
                "target": c.effect.target,
                "misfit_after": _num(c.normalized),
                "drop": _num(c.drop),
                "n_params": int(c.fit.n_params),
                "parameters": {k: _num(v) for k, v in c.fit.values.items()},
                "how_to_add": c.effect.how_to_add(c.fit.values),
                "description": c.effect.describe(c.fit.values),
                "study_edits": _study_edits(c),
            }
            for c in suggestion.candidates
        ],
        # The candidate the diagnosis suggests (an index of candidates), if any.
        "suggested": 0 if suggestion.best is not None else None,
        # Empty for a full-order diagnosis; with a reduced basis, its check.
        "full_order_check": [
            {"frequency": f, "e2_reduced": _num(r), "e2_full": _num(e)}
            for f, r, e in suggestion.full_order_check
        ],
    }
