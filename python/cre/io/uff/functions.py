"""What a dataset 58 holds: an FRF of pressure per velocity, volume velocity or voltage.

Record 6 gives the function type and the response and reference DOFs,
records 8-11 the data types and units of abscissa, numerator and denominator.
Units labels take precedence over data types, as the UFF specification says;
labels are parsed by pint (:mod:`cre.util.units`). Without a label a side's unit
follows from its data type, the unit exponents of the UFF table (or of the
file, for data type "general") and the unit factors of the file's dataset 164;
without a dataset 164 the file is taken to be in SI units, and a note says so.

Universal Files have no data type for voltage or volume velocity: writers
mark such a denominator "unknown" (0) or "general" (1) and say what it is in
its units label (``V``, ``m^3/s``); a denominator without a label is refused
when its data type does not tell velocity, volume velocity and voltage apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cre.io.measurements import MeasurementError
from cre.io.uff.files import Dataset
from cre.util import units

#: Function types (record 6, field 1) cre accepts: general or unknown, FRF.
FRF_TYPES = (0, 4)
#: Names of function types, for messages.
FUNCTION_TYPES = {
    0: "general or unknown",
    1: "time response",
    2: "auto spectrum",
    3: "cross spectrum",
    4: "frequency response function",
    5: "transmissibility",
    6: "coherence",
    7: "auto correlation",
    8: "cross correlation",
    9: "power spectral density",
    10: "energy spectral density",
    11: "probability density function",
    12: "spectrum",
    18: "mode indicator function",
    27: "order function",
}
#: Specific data types (records 8-11, field 1).
DATA_TYPES = {
    0: "unknown",
    1: "general",
    2: "stress",
    3: "strain",
    5: "temperature",
    6: "heat flux",
    8: "displacement",
    9: "reaction force",
    11: "velocity",
    12: "acceleration",
    13: "excitation force",
    15: "pressure",
    16: "mass",
    17: "time",
    18: "frequency",
    19: "rpm",
    20: "order",
    21: "sound pressure",
    22: "sound intensity",
    23: "sound power",
}
#: The quantity (a key of cre.util.units.QUANTITIES) of the data types cre can convert.
QUANTITY_OF_TYPE = {
    8: "displacement",
    9: "force",
    11: "velocity",
    12: "acceleration",
    13: "force",
    15: "pressure",
    21: "pressure",
}
#: Length and force unit exponents of those data types in translational directions
#: (the UFF table of dataset 58, addendum A; sound pressure as pressure).
EXPONENTS = {8: (1, 0), 9: (0, 1), 11: (1, 0), 12: (1, 0), 13: (0, 1), 15: (-2, 1), 21: (-2, 1)}
#: Direction codes of record 6 (0: scalar); cre reads translations and scalars.
DIRECTIONS = {0: "scalar", 1: "+X", -1: "-X", 2: "+Y", -2: "-Y", 3: "+Z", -3: "-Z"}
STRUCTURAL = (
    "cre has no structural model: measure p/Q with a volume-velocity source or p/V of a loudspeaker"
)


@dataclass(frozen=True)
class UnitSystem:
    """Dataset 164 of a file: its length and force unit factors (SI value = file value / factor)."""

    length: float = 1.0
    force: float = 1.0
    given: bool = False
    description: str = "SI"


@dataclass(frozen=True)
class Frf:
    """One FRF dataset, checked: its DOFs, frequencies and values in SI units.

    Attributes
    ----------
    dataset : Dataset
    freqs : ndarray
        Hz, as in the file.
    values : ndarray of complex
        Pressure per ``denominator`` in SI units, the signs of the file's
        directions still in (see :attr:`sign`).
    denominator : str
        ``"velocity"``, ``"volume_velocity"`` or ``"voltage"``.
    units : str
        The units as the file gives them, for notes.
    factor : float
        The factor applied to reach SI units.
    by_type : bool
        True when a side's unit came from its data type (no units label).
    """

    dataset: Dataset
    rsp_node: int
    rsp_dir: int
    ref_node: int
    ref_dir: int
    freqs: np.ndarray
    values: np.ndarray
    denominator: str
    units: str
    factor: float
    by_type: bool

    @property
    def sign(self) -> int:
        """sign(rsp_dir)·sign(ref_dir), 0 counting as +: the factor to the positive directions."""
        return (-1 if self.rsp_dir < 0 else 1) * (-1 if self.ref_dir < 0 else 1)

    @property
    def where(self) -> str:
        return (
            f"{self.dataset.where[:-1]}, response node {self.rsp_node}, reference node "
            f"{self.ref_node})"
        )


def unit_system(sets: list[Dataset]) -> UnitSystem:
    """The units of a file from its dataset 164 (SI without one)."""
    found = [s for s in sets if s.type == 164]
    if not found:
        return UnitSystem()
    f = found[0].fields
    length, force = float(f.get("length", np.nan)), float(f.get("force", np.nan))
    for what, value in (("length", length), ("force", force)):
        if not (np.isfinite(value) and value > 0):
            raise MeasurementError(
                f"{found[0].where}: {what} unit factor {value!r}; it must be a number > 0"
            )
    return UnitSystem(length, force, True, str(f.get("units_description", "")).strip())


def _label(value) -> str:
    """A units label as written, '' when the file leaves it out ('NONE')."""
    text = str(value or "").strip()
    return "" if text.upper() == "NONE" else text


def _int(fields: dict, key: str) -> int:
    return int(fields.get(key) or 0)


def read_frf(dataset: Dataset, system: UnitSystem) -> Frf:
    """Check one dataset 58 and convert it to SI units.

    Raises
    ------
    MeasurementError
        Naming the dataset, what it holds and what cre needs, for anything
        but a complex FRF over frequency in Hz of pressure per velocity,
        volume velocity or voltage.
    """
    f = dataset.fields
    rsp, ref = _int(f, "rsp_node"), _int(f, "ref_node")
    where = f"{dataset.where[:-1]}, response node {rsp}, reference node {ref})"
    ftype = _int(f, "func_type")
    if ftype not in FRF_TYPES:
        name = FUNCTION_TYPES.get(ftype, "unsupported")
        raise MeasurementError(
            f"{where}: function type {ftype} ({name}); cre needs frequency response functions "
            "(type 4)"
        )
    if _int(f, "ord_data_type") not in (5, 6):
        raise MeasurementError(
            f"{where}: ordinate data type {f.get('ord_data_type')} is real; FRFs must be "
            "complex (type 5 or 6)"
        )
    hz = _abscissa_factor(where, f)
    rsp_dir, ref_dir = _int(f, "rsp_dir"), _int(f, "ref_dir")
    for role, code in (("response", rsp_dir), ("reference", ref_dir)):
        if code not in DIRECTIONS:
            what = "a rotation" if abs(code) in (4, 5, 6) else "no UFF direction"
            raise MeasurementError(
                f"{where}: {role} direction {code} is {what}; cre reads scalar (0) and "
                "translational (±1, ±2, ±3) DOFs"
            )
    num, den, factor, shown, by_type = _ordinate(where, f, system)
    if num != "pressure" or den not in units.FRF_DENOMINATORS:
        raise MeasurementError(
            f"{where}: holds {_what(num)} per {_what(den)} ({shown}); cre needs {units.NEEDS} "
            f"({STRUCTURAL})"
        )
    x = np.asarray(f.get("x", ()), dtype=float) * hz
    data = np.asarray(f.get("data", ()), dtype=complex)
    n = _int(f, "num_pts")
    if len(x) != n or len(data) != n:
        raise MeasurementError(
            f"{where}: header says {n} values, the file holds {len(data)} (truncated?)"
        )
    bad = ~np.isfinite(data)
    if bad.any():
        raise MeasurementError(
            f"{where}: value at {x[bad][0]:g} Hz is {data[bad][0]} (not a finite number)"
        )
    return Frf(
        dataset,
        rsp,
        rsp_dir,
        ref,
        ref_dir,
        x,
        data * factor,
        den,
        shown,
        factor,
        by_type,
    )


def _what(quantity: str | None) -> str:
    return "an unknown quantity" if quantity is None else units.name(quantity)


def _abscissa_factor(where: str, f: dict) -> float:
    kind = _int(f, "abscissa_spec_data_type")
    label = _label(f.get("abscissa_axis_units_lab"))
    if kind not in (0, 1, 18):
        raise MeasurementError(
            f"{where}: abscissa is {DATA_TYPES.get(kind, f'data type {kind}')}, not frequency"
        )
    if not label:
        return 1.0
    try:
        return units.frequency_factor(label)
    except units.UnitError as exc:
        raise MeasurementError(f"{where}: abscissa units {exc}") from None


def _side(f: dict, field: str, system: UnitSystem):
    """(quantity or None, factor, label) of the numerator or denominator from its label or type."""
    label = _label(f.get(f"{field}_axis_units_lab"))
    kind = _int(f, f"{field}_spec_data_type")
    if label:
        return None, None, label  # resolved by the caller, which may read a ratio
    if kind in QUANTITY_OF_TYPE:
        length, force = EXPONENTS[kind]
    elif kind == 1:  # general: the file's exponents say what it is, if anything
        length, force = _int(f, f"{field}_len_unit_exp"), _int(f, f"{field}_force_unit_exp")
        if (length, force) != (-2, 1) or field != "ordinate":
            return None, 1.0, ""
    else:
        return None, 1.0, ""
    quantity = QUANTITY_OF_TYPE.get(kind, "pressure")
    return quantity, system.length ** (-length) * system.force ** (-force), ""


def _ordinate(where: str, f: dict, system: UnitSystem):
    """Numerator, denominator, SI factor, units shown in messages, and whether a unit came
    from a data type rather than a label."""
    num_q, num_factor, num_label = _side(f, "ordinate", system)
    den_q, den_factor, den_label = _side(f, "orddenom", system)
    try:
        if num_label and not den_label:
            units.parse(num_label)  # an unreadable label is said as such
            try:
                num_q, num_factor = units.quantity_of(num_label)
            except units.UnitError:
                try:
                    num_q, den_q, factor = units.ratio_of(num_label)
                except units.UnitError:
                    raise units.UnitError(
                        f"{num_label!r} are no units of a quantity cre knows nor a ratio of two"
                    ) from None
                return num_q, den_q, factor, num_label, False
        elif num_label:
            num_q, num_factor = units.quantity_of(num_label)
        if den_label:
            den_q, den_factor = units.quantity_of(den_label)
    except units.UnitError as exc:
        needs = "" if "cre needs" in str(exc) else f"; cre needs {units.NEEDS} ({STRUCTURAL})"
        raise MeasurementError(f"{where}: ordinate units {exc}{needs}") from None
    names = []
    for label, field in ((num_label, "ordinate"), (den_label, "orddenom")):
        kind = _int(f, f"{field}_spec_data_type")
        names.append(label or f"data type {kind} ({DATA_TYPES.get(kind, '?')})")
    shown = f"{names[0]} / {names[1]}"
    by_type = not (num_label and den_label)
    if num_q is None or den_q is None:
        return num_q, den_q, 1.0, shown, by_type
    return num_q, den_q, num_factor / den_factor, shown, by_type
