"""Units of measured data as labs write them, parsed with pint and converted to SI.

Labels such as ``kPa``, ``N/m^2``, ``mm/s``, ``m3/s``, ``l/s``, ``mV`` or
``Pa/(m^3/s)`` are parsed by pint, not matched against a list, so any
spelling pint understands is accepted. Before pint sees a label, three habits
of measurement software are read the way they are meant: a bare ``g`` is the
standard acceleration of gravity (not the gram), a digit right after a unit
is an exponent (``m2`` is m², ``m3/s`` is m³/s), and ``·`` is a product.
Levels in dB are refused: cre needs complex FRFs in linear units.

Every function raises :class:`UnitError` (a ``ValueError``) with a message
that names the label and what was expected; callers add the file and place.
"""

from __future__ import annotations

import functools
import re

#: The quantities measured data may hold, with their SI unit.
QUANTITIES = {
    "pressure": "Pa",
    "velocity": "m/s",
    "volume_velocity": "m^3/s",
    "voltage": "V",
    "force": "N",
    "acceleration": "m/s^2",
    "displacement": "m",
}
#: The FRF kinds cre compares with its model: pressure per one of these.
FRF_DENOMINATORS = ("velocity", "volume_velocity", "voltage")
#: SI unit of the FRF of each denominator.
FRF_SI = {"velocity": "Pa/(m/s)", "volume_velocity": "Pa/(m^3/s)", "voltage": "Pa/V"}
#: What cre needs, for messages.
NEEDS = "pressure per volume velocity (Pa/(m^3/s)), per velocity (Pa/(m/s)) or per voltage (Pa/V)"

# Characters a units label may hold; anything else (a byte the writer's encoding lost,
# shown as U+FFFD, for instance) makes the label unreadable rather than silently dropped.
_ALLOWED = re.compile(r"^[A-Za-z0-9µμ²³^/*·.()_ +-]*$")
_BARE_G = re.compile(r"(?<![A-Za-z_])g(?![A-Za-z_0-9])")
_DIGIT_EXPONENT = re.compile(r"(?<=[A-Za-z])([23])(?![0-9.])")
_DB = re.compile(r"(?<![A-Za-z])dB", re.IGNORECASE)


class UnitError(ValueError):
    """A units label that cannot be used; the message names the label."""


@functools.lru_cache(maxsize=1)
def registry():
    """The one pint unit registry of cre (built on first use, about 0.5 s)."""
    import pint

    return pint.UnitRegistry()


def name(quantity: str) -> str:
    """A quantity as written in messages: ``volume_velocity`` -> ``volume velocity``."""
    return quantity.replace("_", " ")


@functools.lru_cache(maxsize=256)
def parse(label: str):
    """A units label as a pint quantity (magnitude and units).

    Raises
    ------
    UnitError
        For a level in dB, characters that are no part of a unit, or a unit
        pint does not know.
    """
    text = str(label).strip()
    if not text:
        raise UnitError("empty units label")
    if _DB.search(text):
        raise UnitError(
            f"{text!r} is a level in dB; cre needs complex FRFs in linear units ({NEEDS})"
        )
    bad = next((c for c in text if not _ALLOWED.match(c)), None)
    if bad is not None:
        raise UnitError(f"{text!r} cannot be read as a unit (character {bad!r})")
    spelled = _DIGIT_EXPONENT.sub(r"^\1", _BARE_G.sub("g_0", text)).replace("·", "*")
    ureg = registry()
    for attempt in (spelled, spelled.lower()):
        try:
            return ureg.parse_expression(attempt) * 1  # a Quantity, also for plain units
        except Exception:  # pint raises several kinds of error for a bad expression
            continue
    raise UnitError(f"{text!r} is not a unit cre can read")


def _si(quantity: str):
    return registry().parse_expression(QUANTITIES[quantity])


def quantity_of(label: str) -> tuple[str, float]:
    """The quantity a label measures and the factor of its unit to SI.

    Returns
    -------
    quantity : str
        A key of :data:`QUANTITIES`.
    factor : float
        Multiply values in ``label`` by it to get SI values.

    Raises
    ------
    UnitError
        If the label is unreadable or none of :data:`QUANTITIES`.
    """
    value = parse(label)
    for quantity in QUANTITIES:
        si = _si(quantity)
        if value.dimensionality == si.dimensionality:
            return quantity, float(value.to(si.units).magnitude / si.magnitude)
    raise UnitError(f"{label!r} is none of {', '.join(name(q) for q in QUANTITIES)}")


def ratio_of(label: str) -> tuple[str, str, float]:
    """The quantities of a ratio label (``Pa/(m/s)``, ``Pa s/m^3``, ``(m/s^2)/N``).

    Pressure numerators are tried first, so ``Pa/N`` reads as pressure per
    force (velocity per volume velocity has the same dimension).

    Returns
    -------
    numerator, denominator : str
        Keys of :data:`QUANTITIES`.
    factor : float
        Multiply values in ``label`` by it to get SI values.
    """
    value = parse(label)
    for num in QUANTITIES:
        for den in QUANTITIES:
            si = _si(num) / _si(den)
            if value.dimensionality == si.dimensionality:
                return num, den, float(value.to(si.units).magnitude / si.magnitude)
    raise UnitError(f"{label!r} is no ratio of {', '.join(name(q) for q in QUANTITIES)}")


def length_factor(label: str) -> float:
    """Metres per unit of a length label (``"mm"`` -> 0.001, ``"in"`` -> 0.0254)."""
    value = parse(label)
    metre = registry().metre
    if value.dimensionality != metre.dimensionality:
        raise UnitError(f"{label!r} is not a length unit (m, mm, cm, in, ...)")
    factor = float(value.to(metre).magnitude)
    if not factor > 0:
        raise UnitError(f"{label!r} is not a length unit > 0")
    return factor


def frf_unit(label: str) -> tuple[str, float]:
    """The denominator and the SI factor of an FRF unit such as ``"Pa/(m/s)"`` or ``"mPa/V"``.

    Returns
    -------
    denominator : str
        One of :data:`FRF_DENOMINATORS`.
    factor : float
        Multiply FRFs in ``label`` by it to get the SI unit of :data:`FRF_SI`.

    Raises
    ------
    UnitError
        For anything but pressure per velocity, volume velocity or voltage.
    """
    try:
        num, den, factor = ratio_of(label)
    except UnitError as exc:
        raise UnitError(f"{exc}; cre needs {NEEDS}") from None
    if num != "pressure" or den not in FRF_DENOMINATORS:
        raise UnitError(f"{label!r} is {name(num)} per {name(den)}; cre needs {NEEDS}")
    return den, factor


def frequency_factor(label: str) -> float:
    """Hz per unit of a frequency label (``"Hz"`` -> 1, ``"kHz"`` -> 1000).

    Angular frequencies (rad/s), rpm and orders are refused: cre needs Hz.
    """
    value = parse(label)
    units = str(value.units)
    if not units.endswith("hertz") or " " in units:
        raise UnitError(f"{label!r}; frequencies must be in Hz")
    return float(value.to(registry().hertz).magnitude)
