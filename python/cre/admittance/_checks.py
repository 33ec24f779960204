"""Validation of frequencies and material parameters, with messages in the user's words."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ValidityRangeWarning", "as_frequencies", "check_range", "interval"]


class ValidityRangeWarning(UserWarning):
    """An empirical model is evaluated outside the range it was fitted on."""


def interval(lower: float, upper: float, lower_open: bool = False, upper_open: bool = False) -> str:
    """Format an interval such as ``(0, 1]``."""
    left = "(" if lower_open or lower == -math.inf else "["
    right = ")" if upper_open or upper == math.inf else "]"
    return f"{left}{lower:g}, {upper:g}{right}"


def check_range(
    name: str,
    value: object,
    lower: float,
    upper: float = math.inf,
    *,
    lower_open: bool = False,
    upper_open: bool = False,
    unit: str = "",
) -> float:
    """Return ``value`` as a float if it lies in the interval, else raise.

    Parameters
    ----------
    name : str
        Parameter name used in the message.
    value : float
        Value to check; NaN and infinities are rejected.
    lower, upper : float
        Interval ends.
    lower_open, upper_open : bool
        Whether the ends are excluded.
    unit : str
        Unit appended to the range in the message.

    Raises
    ------
    ValueError
        ``"<name> = <value> is outside the allowed range <interval> <unit>"``.
    """
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    below = x <= lower if lower_open else x < lower
    above = x >= upper if upper_open else x > upper
    if math.isnan(x) or math.isinf(x) or below or above:
        rng = interval(lower, upper, lower_open, upper_open)
        raise ValueError(f"{name} = {x!r} is outside the allowed range {rng} {unit}".rstrip())
    return x


def as_frequencies(freqs: object) -> np.ndarray:
    """Frequencies in Hz as a float array; every entry must be finite and > 0.

    Raises
    ------
    ValueError
        Naming the first offending value and the allowed range (0, inf) Hz.
    """
    f = np.asarray(freqs, dtype=float)
    if f.size == 0:
        raise ValueError("freqs is empty; give at least one frequency in (0, inf) Hz")
    bad = ~(np.isfinite(f) & (f > 0.0))
    if bad.any():
        first = float(f[bad].flat[0])
        raise ValueError(
            f"freqs = {first!r} (one of the frequencies) is outside the allowed range (0, inf) Hz"
        )
    return f
