"""The contract of ``diagnosis.json``: the keys every diagnosis answer has.

``cre diagnose`` checks its answer against it before writing the file, and
``cre report`` checks a file it reads.
"""

from __future__ import annotations

__all__ = ["CONTRACT", "check_contract"]

#: Top-level keys of diagnosis.json and the keys of each candidate.
CONTRACT = {
    "misfit": ("normalized", "noise_floor"),
    "localization": ("patch", "share"),
    "candidates": (
        "effect",
        "target",
        "misfit_after",
        "drop",
        "n_params",
        "parameters",
        "how_to_add",
    ),
}


def check_contract(result) -> None:
    """Raise ValueError if ``result`` lacks a key of the ``diagnosis.json`` contract."""
    if not isinstance(result, dict):
        raise ValueError(f"the diagnosis returned {type(result).__name__}, not a dict")
    for key, fields in CONTRACT.items():
        if key not in result:
            raise ValueError(f"the diagnosis has no {key!r}")
        items = [result[key]] if key == "misfit" else result[key]
        if not isinstance(items, list):
            raise ValueError(f"the diagnosis's {key!r} is not a list")
        for item in items:
            if not isinstance(item, dict):
                raise ValueError(f"a {key!r} entry of the diagnosis is not an object")
            missing = [f for f in fields if f not in item]
            if missing:
                raise ValueError(f"a {key} entry of the diagnosis lacks {', '.join(missing)}")
