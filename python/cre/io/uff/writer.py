"""FRFs written as a Universal File that pyuff, Test.Lab and :func:`read_uff` read back.

The file holds a header (dataset 151), its units (164: SI), the sensor nodes
in double precision (2411) and one binary dataset 58b per sensor and
reference. Binary, because an ASCII dataset 58 keeps 6 significant digits of
each frequency (format E13.5) and 12 of each value; the binary form stores
frequencies and values as IEEE doubles, so a round trip is exact. The header
carries no dates, so that the same FRFs always give the same file.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyuff

from cre.io.measurements import DENOMINATORS
from cre.io.uff.names import check_name, node_numbers, reference_dofs

#: Records 8-10 of the datasets 58 written: frequency in Hz; sound pressure in Pa
#: (data type 15 with its unit exponents); the denominator per reference kind. UFF has
#: no data type for volume velocity or voltage: "general" with the exponents of m³
#: and the units label, as other writers do.
ABSCISSA = {"abscissa_spec_data_type": 18, "abscissa_axis_units_lab": "Hz"}
ORDINATE = {
    "ordinate_spec_data_type": 15,
    "ordinate_len_unit_exp": -2,
    "ordinate_force_unit_exp": 1,
    "ordinate_axis_units_lab": "Pa",
}
DENOMINATOR = {
    "velocity": {
        "orddenom_spec_data_type": 11,
        "orddenom_len_unit_exp": 1,
        "orddenom_axis_units_lab": "m/s",
    },
    "volume_velocity": {
        "orddenom_spec_data_type": 1,
        "orddenom_len_unit_exp": 3,
        "orddenom_axis_units_lab": "m^3/s",
    },
    "voltage": {
        "orddenom_spec_data_type": 1,
        "orddenom_len_unit_exp": 0,
        "orddenom_axis_units_lab": "V",
    },
}


def write_uff(
    path: str | Path,
    freqs: np.ndarray,
    frf: np.ndarray,
    sensors: Sequence[str],
    positions: np.ndarray,
    references: Sequence[str],
    *,
    denominators: Sequence[str] | None = None,
    description: str = "cre model FRF",
) -> None:
    """Write FRFs as a Universal File: datasets 151, 164, 2411, then one 58b per FRF.

    Parameters
    ----------
    path : str or Path
        Output file (overwritten).
    freqs : ndarray, shape (n_freqs,)
        Frequencies, Hz.
    frf : ndarray of complex, shape (n_freqs, n_refs, n_sensors)
        Pressure per excitation of each reference, in the SI unit of its
        denominator: Pa/(m/s), Pa/(m^3/s) or Pa/V.
    sensors, references : sequence of str
        Names, written in ID lines 2 and 4 of each dataset (``sensor NAME``,
        ``reference NAME``) and read back by :func:`cre.io.uff.read_uff`.
        Integer sensor names are also the node labels (else 1, 2, ...);
        reference names ``"3"`` or ``"3:+Z"`` give the reference node and
        direction (else 1, 2, ... scalar).
    positions : ndarray, shape (n_sensors, 2 or 3)
        Sensor positions, m (z = 0 when 2D).
    denominators : sequence of str, optional
        Per reference, ``"velocity"`` (default), ``"volume_velocity"`` or
        ``"voltage"``.
    description : str
        ID line 1 of each dataset and the model name of the header.

    Raises
    ------
    ValueError
        For values that are not finite, shapes that do not match, or names
        that an ID line cannot hold.
    """
    freqs = np.asarray(freqs, dtype=float).ravel()
    frf = np.asarray(frf, dtype=complex)
    positions = np.asarray(positions, dtype=float)
    n_sensors, n_refs = len(sensors), len(references)
    kinds = tuple(denominators) if denominators is not None else ("velocity",) * n_refs
    _check(freqs, frf, positions, sensors, references, kinds)
    pos = np.zeros((n_sensors, 3))
    pos[:, : positions.shape[1]] = positions
    nodes, ref_dofs = node_numbers(sensors), reference_dofs(references)
    zeros = np.zeros(n_sensors, dtype=int)
    sets = [
        # No dates: the same FRFs give the same file. (pyuff's prepare_151 names the
        # written date differently from its writer, so the dataset is given as a dict.)
        {
            "type": 151,
            "model_name": description[:80] or "NONE",
            "description": "NONE",
            "db_app": "cre",
            "date_db_created": "",
            "time_db_created": "",
            "version_db1": 0,
            "version_db2": 0,
            "file_type": 0,
            "date_db_saved": "",
            "time_db_saved": "",
            "program": "cre",
            "date_file_written": "",
            "time_file_written": "",
        },
        pyuff.prepare_164(
            units_code=1,
            units_description="SI",
            temp_mode=1,
            length=1.0,
            force=1.0,
            temp=1.0,
            temp_offset=273.15,
        ),
        pyuff.prepare_2411(
            node_nums=np.array(nodes),
            def_cs=zeros,
            disp_cs=zeros,
            color=zeros,
            x=pos[:, 0],
            y=pos[:, 1],
            z=pos[:, 2],
        ),
    ]
    for r, ref in enumerate(references):
        ref_node, ref_dir = ref_dofs[r]
        for j, name in enumerate(sensors):
            header = {
                "type": 58,
                "binary": 1,
                "func_type": 4,
                "ord_data_type": 6,
                "abscissa_spacing": 0,
                "id1": description[:80] or "NONE",
                "id2": f"sensor {name}",
                "id3": "NONE",
                "id4": f"reference {ref}",
                "id5": "NONE",
                "rsp_node": nodes[j],
                "rsp_dir": 0,
                "ref_node": ref_node,
                "ref_dir": ref_dir,
                "num_pts": len(freqs),
            }
            sets.append(
                {
                    **header,
                    **ABSCISSA,
                    **ORDINATE,
                    **DENOMINATOR[kinds[r]],
                    "data": frf[:, r, j].copy(),
                    "x": freqs.copy(),
                }
            )
    Path(path).unlink(missing_ok=True)
    pyuff.UFF(str(path)).write_sets(sets, mode="overwrite")


def _check(freqs, frf, positions, sensors, references, kinds) -> None:
    if frf.shape != (len(freqs), len(references), len(sensors)):
        raise ValueError(
            f"frf has shape {frf.shape}, expected (n_freqs, n_refs, n_sensors) = "
            f"{(len(freqs), len(references), len(sensors))}"
        )
    if positions.ndim != 2 or positions.shape[0] != len(sensors) or positions.shape[1] > 3:
        raise ValueError(f"positions must have shape ({len(sensors)}, 2 or 3)")
    if len(freqs) < 2:
        raise ValueError("a Universal File dataset 58 needs at least 2 frequencies")
    # pyuff would write NaN and infinity as 0 without a word.
    for what, values in (("frequencies", freqs), ("FRFs", frf), ("positions", positions)):
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{what} must be finite numbers to be written to a Universal File")
    if len(kinds) != len(references) or any(k not in DENOMINATORS for k in kinds):
        raise ValueError(
            f"denominators must be one of {', '.join(DENOMINATORS)} per reference, got {kinds!r}"
        )
    for what, names in (("sensor", sensors), ("reference", references)):
        for name in names:
            check_name(what, str(name))
        if len(set(names)) != len(names):
            raise ValueError(f"{what} names must be distinct, got {list(names)!r}")
