"""Universal File Format: measured FRFs in, model FRFs out.

Reading and writing go through :mod:`pyuff`. FRFs are datasets 58 (function at
nodal DOF); the microphone of a function is its response node, the excitation
its reference node. Coordinates come from datasets 15 or 2411, in the same file
or in a second one, in the length unit of dataset 164 when there is one (metres
otherwise).

What the file says about its data is checked: the function type must be a
frequency response function (or unknown), the ordinate complex, the abscissa a
frequency in Hz, and the ordinate units pressure per velocity, the same in
every dataset.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyuff

from cre.measurements import MeasurementError, Measurements

#: Function types of dataset 58 record 6 field 1 that cre accepts: unknown, FRF.
FRF_TYPES = {0: "general or unknown", 4: "frequency response function"}
#: Names of the other function types, for messages.
FUNCTION_TYPES = {1: "time response", 2: "auto spectrum", 3: "cross spectrum",
                  5: "transmissibility", 6: "coherence", 9: "power spectral density",
                  12: "spectrum"}  # fmt: skip
#: Specific data types (records 8-10, field 1) that cre understands.
DATA_TYPES = {0: "unknown", 1: "general", 11: "velocity", 12: "acceleration", 13: "force",
              15: "pressure", 17: "time", 18: "frequency", 8: "displacement"}  # fmt: skip
#: Spellings of the FRF unit Pa/(m/s), without blanks, lower case.
FRF_UNITS = {"pa/(m/s)", "pa/m/s", "pas/m", "pa*s/m", "pa.s/m", "pa·s/m", "(pa)/(m/s)"}
PRESSURE_UNITS = {"pa", "n/m^2", "n/m2"}
VELOCITY_UNITS = {"m/s"}
#: The fixed fields of the datasets 58 that :func:`write_uff` writes: complex double FRFs,
#: uneven abscissa (each frequency written, no accumulated increment), frequency in Hz
#: over pressure (Pa) per velocity (m/s), with the UFF unit exponents of those types.
FRF_HEADER = {
    "type": 58, "binary": 0, "id3": "NONE", "id4": "NONE", "id5": "NONE", "func_type": 4,
    "ver_num": 0, "load_case_id": 0, "rsp_ent_name": "NONE", "rsp_dir": 0,
    "ref_ent_name": "NONE", "ref_dir": 0, "ord_data_type": 6, "abscissa_spacing": 0,
    "abscissa_spec_data_type": 18, "abscissa_axis_units_lab": "Hz",
    "ordinate_spec_data_type": 15, "ordinate_len_unit_exp": -2, "ordinate_force_unit_exp": 1,
    "ordinate_axis_units_lab": "Pa", "orddenom_spec_data_type": 11,
    "orddenom_len_unit_exp": 1, "orddenom_axis_units_lab": "m/s", "z_axis_spec_data_type": 0,
}  # fmt: skip
#: A dataset delimiter: "    -1" alone on its line (trailing blanks allowed).
_DELIMITER = re.compile(rb"^    -1 *\r?$", re.MULTILINE)


def _label(value) -> str:
    """A units label as written, '' when the file leaves it out ('NONE')."""
    text = str(value or "").strip()
    return "" if text.upper() == "NONE" else text


def _norm(label: str) -> str:
    return label.replace(" ", "").lower()


def _read_sets(path: Path, role: str) -> list[dict]:
    """Every dataset of a Universal File, with errors naming the file."""
    if not path.is_file():
        raise MeasurementError(f"{path}: {role} file not found")
    data = path.read_bytes()
    n_delimiters = len(_DELIMITER.findall(data))
    if n_delimiters == 0:
        raise MeasurementError(
            f"{path}: not a Universal File (no '    -1' dataset delimiters found)"
        )
    if n_delimiters % 2:
        raise MeasurementError(
            f"{path}: truncated Universal File: the last dataset has no closing '    -1' "
            f"({n_delimiters} delimiters, an even number is needed)"
        )
    try:
        uff = pyuff.UFF(str(path))
        types = list(uff.get_set_types())
    except Exception as exc:  # pyuff raises bare Exceptions
        raise MeasurementError(f"{path}: cannot read as a Universal File: {exc}") from None
    sets = []
    for k, kind in enumerate(types):
        try:
            sets.append(uff.read_sets(k))
        except Exception:
            raise MeasurementError(
                f"{path}: dataset #{k + 1} (type {kind}) is malformed or truncated"
            ) from None
    return sets


def _length_factor(path: Path, sets: list[dict]) -> float:
    """Universal-file length units per metre, from dataset 164 (1 without one)."""
    units = [s for s in sets if s.get("type") == 164]
    if not units:
        return 1.0
    factor = float(units[0]["length"])
    if not np.isfinite(factor) or factor <= 0:
        raise MeasurementError(f"{path}: dataset 164 has length unit factor {factor!r}")
    return factor


def _coordinates(path: Path, sets: list[dict]) -> dict[int, np.ndarray]:
    """Node label -> position, m, from datasets 15 and 2411."""
    factor = _length_factor(path, sets)
    nodes = {}
    for s in sets:
        if s.get("type") in (15, 2411):
            xyz = np.column_stack([s["x"], s["y"], s["z"]]) / factor
            for label, position in zip(s["node_nums"], xyz, strict=True):
                if not (np.isfinite(label) and float(label).is_integer()):
                    raise MeasurementError(
                        f"{path}: dataset {s['type']} has node label {float(label):g}; node "
                        "labels are whole numbers"
                    )
                nodes[int(label)] = position
    return nodes


def _check_units(path: Path, k: int, s: dict) -> tuple[str, str]:
    """Check one dataset 58; returns its ordinate (numerator, denominator) units."""
    where = f"{path}: dataset #{k + 1} (58, response node {s['rsp_node']})"
    ftype = int(s["func_type"])
    if ftype not in FRF_TYPES:
        name = FUNCTION_TYPES.get(ftype, "unsupported")
        raise MeasurementError(
            f"{where}: function type {ftype} ({name}); cre needs frequency response functions "
            "(type 4)"
        )
    if int(s["ord_data_type"]) not in (5, 6):
        raise MeasurementError(
            f"{where}: ordinate data type {s['ord_data_type']} is real; FRFs must be complex "
            "(type 5 or 6)"
        )
    abscissa = int(s["abscissa_spec_data_type"])
    unit = _label(s.get("abscissa_axis_units_lab"))
    if abscissa not in (0, 1, 18):
        raise MeasurementError(
            f"{where}: abscissa is {DATA_TYPES.get(abscissa, f'data type {abscissa}')}, "
            "not frequency"
        )
    if unit and _norm(unit) != "hz":
        raise MeasurementError(f"{where}: abscissa units {unit!r}; frequencies must be in Hz")
    for field, expected in (("ordinate", (0, 1, 15)), ("orddenom", (0, 1, 11))):
        kind = int(s[f"{field}_spec_data_type"])
        if kind not in expected:
            what = "numerator" if field == "ordinate" else "denominator"
            raise MeasurementError(
                f"{where}: ordinate {what} is {DATA_TYPES.get(kind, f'data type {kind}')}; cre "
                "needs pressure per velocity (Pa/(m/s))"
            )
    num = _label(s.get("ordinate_axis_units_lab"))
    den = _label(s.get("orddenom_axis_units_lab"))
    ok_num = not num or _norm(num) in PRESSURE_UNITS or (not den and _norm(num) in FRF_UNITS)
    if not ok_num or (den and _norm(den) not in VELOCITY_UNITS):
        shown = f"{num or '?'}" + (f" / {den}" if den else "")
        raise MeasurementError(
            f"{where}: ordinate units {shown!r}; cre needs pressure per velocity, Pa/(m/s)"
        )
    return num, den


def read_uff(path: str | Path, coordinates: str | Path | None = None) -> Measurements:
    """Read measured FRFs from a Universal File (datasets 58 with 15 or 2411).

    Parameters
    ----------
    path : str or Path
        File with the datasets 58: complex FRFs, Pa/(m/s), abscissa in Hz,
        all on one frequency grid. Response nodes are the sensors, reference
        nodes the references.
    coordinates : str or Path, optional
        A second file with the node coordinates (datasets 15 or 2411); nodes
        of ``path`` itself are used too.

    Returns
    -------
    Measurements
        Sensor and reference names are the node labels as strings, sensors
        sorted by node label, references in order of first appearance.
    """
    path = Path(path)
    sets = _read_sets(path, "measurement")
    nodes = _coordinates(path, sets)
    source = str(path)
    if coordinates is not None:
        coordinates = Path(coordinates)
        nodes = {**nodes, **_coordinates(coordinates, _read_sets(coordinates, "coordinates"))}
        source += f" + {coordinates}"
    frfs = [(k, s) for k, s in enumerate(sets) if s.get("type") == 58]
    if not frfs:
        kinds = sorted({int(s.get("type", 0)) for s in sets})
        raise MeasurementError(f"{path}: no FRFs (dataset 58) in the file; it holds {kinds}")
    first_k, first = frfs[0]
    first_units = _check_units(path, first_k, first)
    grid = np.asarray(first["x"], dtype=float)
    table: dict[tuple[int, int], np.ndarray] = {}
    refs: list[int] = []
    for k, s in frfs:
        where = f"{path}: dataset #{k + 1} (58, response node {s['rsp_node']})"
        units = _check_units(path, k, s)
        if units != first_units:
            raise MeasurementError(
                f"{where}: ordinate units {' / '.join(u or '?' for u in units)!r} differ from "
                f"{' / '.join(u or '?' for u in first_units)!r} of dataset #{first_k + 1}"
            )
        x, data = np.asarray(s["x"], dtype=float), np.asarray(s["data"], dtype=complex)
        if len(x) != int(s["num_pts"]) or len(data) != len(x):
            raise MeasurementError(
                f"{where}: header says {s['num_pts']} values, the file holds {len(data)} "
                "(truncated?)"
            )
        if len(x) != len(grid) or not np.allclose(x, grid, rtol=1e-6, atol=0):
            raise MeasurementError(
                f"{where}: frequency grid ({x[0]:g}-{x[-1]:g} Hz, {len(x)} values) differs from "
                f"dataset #{first_k + 1} ({grid[0]:g}-{grid[-1]:g} Hz, {len(grid)} values)"
            )
        bad = ~np.isfinite(data)
        if bad.any():
            raise MeasurementError(
                f"{where}: value at {x[bad][0]:g} Hz is {data[bad][0]} (not a finite number)"
            )
        key = (int(s["rsp_node"]), int(s["ref_node"]))
        if key in table:
            raise MeasurementError(f"{where}: a second FRF for reference node {key[1]}")
        table[key] = data
        if key[1] not in refs:
            refs.append(key[1])
    sensors = sorted({rsp for rsp, _ in table})
    for node in sensors:
        if node not in nodes:
            k = next(k for k, s in frfs if int(s["rsp_node"]) == node)
            places = str(path) + (f" or {coordinates}" if coordinates is not None else "")
            raise MeasurementError(
                f"{path}: response node {node} (dataset #{k + 1}) has no coordinates: no "
                f"dataset 15 or 2411 in {places} lists node {node}"
            )
    frf = np.empty((len(grid), len(refs), len(sensors)), dtype=complex)
    for r, ref in enumerate(refs):
        for j, node in enumerate(sensors):
            if (node, ref) not in table:
                raise MeasurementError(
                    f"{path}: no FRF for response node {node} and reference node {ref} "
                    "(every sensor needs every reference)"
                )
            frf[:, r, j] = table[(node, ref)]
    return Measurements(
        grid,
        frf,
        tuple(str(n) for n in sensors),
        np.array([nodes[n] for n in sensors]),
        tuple(str(r) for r in refs),
        source=source,
    )


def _node_numbers(names: Sequence[str]) -> list[int]:
    """Node labels for names: the names themselves when all are distinct integers > 0."""
    try:
        numbers = [int(n) for n in names]
    except ValueError:
        numbers = []
    if len(numbers) == len(names) and len(set(numbers)) == len(numbers) and min(numbers) > 0:
        return numbers
    return list(range(1, len(names) + 1))


def write_uff(
    path: str | Path,
    freqs: np.ndarray,
    frf: np.ndarray,
    sensors: Sequence[str],
    positions: np.ndarray,
    references: Sequence[str],
    *,
    description: str = "cre model FRF",
) -> None:
    """Write FRFs as a Universal File: one dataset 15 of the sensors, then datasets 58.

    Parameters
    ----------
    path : str or Path
        Output file (overwritten).
    freqs : ndarray, shape (n_freqs,)
        Frequencies, Hz; written with 6 significant digits (the UFF format).
    frf : ndarray of complex, shape (n_freqs, n_refs, n_sensors)
        Pressure per velocity, Pa·s/m; written with 12 significant digits.
    sensors, references : sequence of str
        Names; integer names are the node labels, other names are numbered
        1, 2, … in order and written in ID line 2 of each dataset.
    positions : ndarray, shape (n_sensors, 2 or 3)
        Sensor positions, m (z = 0 when 2D).
    description : str
        ID line 1 of each dataset.
    """
    freqs = np.asarray(freqs, dtype=float)
    frf = np.asarray(frf, dtype=complex)
    pos = np.zeros((len(sensors), 3))
    pos[:, : np.shape(positions)[1]] = positions
    nodes, ref_nodes = _node_numbers(sensors), _node_numbers(references)
    zeros = [0] * len(nodes)
    coords = {"node_nums": nodes, "def_cs": zeros, "disp_cs": zeros, "color": zeros}
    sets = [pyuff.prepare_15(**coords, x=pos[:, 0], y=pos[:, 1], z=pos[:, 2])]
    for r, ref in enumerate(references):
        for j, name in enumerate(sensors):
            header = {
                "id1": description[:80],
                "id2": f"sensor {name}, reference {ref}"[:80],
                "rsp_node": nodes[j],
                "ref_node": ref_nodes[r],
                "num_pts": len(freqs),
            }
            sets.append({**FRF_HEADER, **header, "data": frf[:, r, j].copy(), "x": freqs.copy()})
    Path(path).unlink(missing_ok=True)
    pyuff.UFF(str(path)).write_sets(sets, mode="overwrite")
