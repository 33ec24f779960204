"""Universal Files written by other tools: each is read, or refused in one line that says
which dataset, what it holds and what cre needs; coordinates, units, coordinate systems,
signs and references of files as labs write them."""

import re
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
import pyuff

from cre.io.measurements import LengthUnitWarning, MeasurementError, MeasurementNote
from cre.io.uff import read_datasets, read_uff, write_uff

#: The real files, next to the repository (CI has them; a missing folder fails the tests).
REAL = Path(__file__).parents[2] / "shared" / "data" / "real-uff"
NEEDS = r"cre needs pressure per volume velocity \(Pa/\(m\^3/s\)\), per velocity"

#: Every file of the folder and the start of what read_uff says about it (all are refused:
#: none holds pressure FRFs; the coordinate files are used below with FRFs of their nodes).
REFUSED = {
    "pyuff-58-psd.uff": r"dataset #1 \(58, .*\): function type 9 \(power spectral density\); "
    r"cre needs frequency response functions",
    "pyuff-58-time-history.uff": r"dataset #1 \(58, .*\): function type 1 \(time response\)",
    "pyuff-58b-binary-8byte.uff": r"dataset #1 \(58, .*\): function type 1 \(time response\)",
    "pyuff-sample-58b-binary.uff": r"dataset #1 \(58, .*\): function type 1 \(time response\)",
    "pyuff-non-ascii-header.uff": r"dataset #1 \(58, .*\): ordinate units '\(1/N\)\*\(m/s\ufffd\)' "
    r"cannot be read as a unit .*; " + NEEDS,
    "pyuff-testlab-geometry-15-18-82-164.uff": r"no FRFs \(dataset 58\) in the file; it holds "
    r"\[15, 18, 82, 151, 164\]",
    "uff-dam0-coords.unv": r"no FRFs \(dataset 58\) in the file; it holds \[15, 82, 734\]",
    "uff-dam0-frf-accel-per-force.unv": r"dataset #1 \(58, response node 1, reference node 3\): "
    r"holds acceleration per force \(data type 12 \(acceleration\) / data type 13 \(excitation "
    r"force\)\); " + NEEDS + r".*cre has no structural model: measure p/Q with a "
    r"volume-velocity source or p/V of a loudspeaker",
}


def test_the_folder_of_real_files_is_there_and_every_file_is_covered():
    assert REAL.is_dir(), f"{REAL} is missing: the real Universal Files are part of the tests"
    files = {p.name for p in REAL.iterdir() if p.suffix in (".uff", ".unv")}
    assert files == set(REFUSED)


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_each_real_file_is_refused_in_one_line_saying_what_it_holds(name):
    with pytest.raises(MeasurementError) as info:
        read_uff(REAL / name)
    message = str(info.value)
    assert message.startswith(f"{REAL / name}: ") and "\n" not in message
    assert re.search(REFUSED[name], message), message


def binary_values(path: Path) -> np.ndarray:
    """The values of the only dataset 58b of a file, unpacked here from its header fields."""
    data = path.read_bytes()
    lines = data.splitlines(keepends=True)
    # Record 1 (line 2 of the dataset): "    58b" + byte order, format, ASCII lines, bytes.
    head = lines[1].decode()
    order, fmt, n_bytes = int(head[7:13]), int(head[13:19]), int(head[31:43])
    assert fmt == 2  # IEEE floating point
    ordinate_type = int(lines[8].decode()[:10])  # record 7, field 1
    start = len(b"".join(lines[:13]))
    size = 4 if ordinate_type in (2, 5) else 8
    code = ("<" if order == 1 else ">") + {4: "f", 8: "d"}[size] * (n_bytes // size)
    return np.array(struct.unpack(code, data[start : start + n_bytes]))


@pytest.mark.parametrize("name", ["pyuff-sample-58b-binary.uff", "pyuff-58b-binary-8byte.uff"])
def test_binary_58b_files_read_to_the_values_pyuff_gives(name):
    # The closing -1 follows the binary block without a newline: read, not "truncated".
    (dataset,) = read_datasets(REAL / name)
    pyuff_set = pyuff.UFF(str(REAL / name)).read_sets(0)
    assert dataset.type == 58 and dataset.fields["binary"] == 1
    assert np.array_equal(dataset.fields["data"], pyuff_set["data"])
    # An independent unpacking of the block gives the same values (real data, even spacing).
    values = binary_values(REAL / name)
    assert len(values) == dataset.fields["num_pts"]
    assert np.array_equal(dataset.fields["data"], values)


def test_truncated_copies_of_a_real_binary_file_are_refused(tmp_path):
    data = (REAL / "pyuff-sample-58b-binary.uff").read_bytes()
    for cut in (500, len(data) // 2, len(data) - 10):
        copy = tmp_path / f"cut{cut}.uff"
        copy.write_bytes(data[:cut])
        with pytest.raises(
            MeasurementError,
            match=r"cut\d+\.uff: dataset #1 \(58\) has no "
            r"closing '    -1': the file is truncated",
        ):
            read_uff(copy)


def pressure_frfs(tmp_path, nodes, refs=("1",), denominators=None, freqs=None):
    """A file with only datasets 58 (pressure FRFs at ``nodes``), no coordinates; and its data."""
    freqs = np.arange(10.0, 100.1, 10.0) if freqs is None else freqs
    rng = np.random.default_rng(3)
    frf = rng.normal(size=(len(freqs), len(refs), len(nodes))) * (1 + 1j)
    path = tmp_path / "frf.uff"
    write_uff(
        path,
        freqs,
        frf,
        [str(n) for n in nodes],
        np.zeros((len(nodes), 3)),
        refs,
        denominators=denominators,
    )
    data = path.read_bytes()
    end = data.index(b"\n    -1\n", data.index(b"  2411")) + len(b"\n    -1\n")
    path.write_bytes(data[end:])
    return path, frf


def test_testlab_geometry_gives_coordinates_in_metres_through_dataset_164(tmp_path):
    # Its dataset 164 (USER_DEFINED) has the length factor 1.0: file units are metres,
    # and the structure spans 9.4 m. Node 7..12 of dataset 15, as written:
    frf_file, _ = pressure_frfs(tmp_path, [7, 8, 12, 36])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # units given: nothing to note
        data = read_uff(frf_file, coordinates=REAL / "pyuff-testlab-geometry-15-18-82-164.uff")
    expected = [[-1.75, 0.0, 0.1], [-1.75, 0.0, 0.8], [-0.4, 0.0, 2.35], [1.2, 8.4, 0.0]]
    assert np.array_equal(data.positions, np.array(expected))
    assert data.notes == ()


def edited_testlab(tmp_path, edits, name="geometry.uff"):
    """A copy of the Test.Lab geometry with text edits (old -> new, each found once)."""
    text = (REAL / "pyuff-testlab-geometry-15-18-82-164.uff").read_text()
    for old, new in edits:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text)
    return path


# Node 7 of dataset 15 as Test.Lab wrote it, and the same line with the node defined in
# coordinate system 7 (its dataset 18 SYS7) at local (1, 2, 3).
NODE_7 = "         7         0         7         8 -1.75000e+00  0.00000e+00  1.00000e-01"
NODE_7_IN = "         7         {cs:>1}         7         8  1.00000e+00  2.00000e+00  3.00000e+00"


def test_nodes_in_the_testlab_coordinate_systems_are_moved_to_global_axes(tmp_path):
    # SYS7: origin (-1.75, 0, 0.1), +x point (-1.75, ~0, 1.1), +xz point (-1.75, -1, 1.1):
    # x = +Z, z = -Y, y = z × x = -X, so local (a, b, c) is (-1.75 - b, -c, 0.1 + a).
    frf_file, _ = pressure_frfs(tmp_path, [7])
    geometry = edited_testlab(tmp_path, [(NODE_7, NODE_7_IN.format(cs=7))])
    data = read_uff(frf_file, coordinates=geometry)
    # The +x point's y of -4.37114e-08 (cos 90° in single precision) tilts the axes by
    # 4.4e-8 rad: at 3.7 m from the origin, a few 1e-7 m.
    np.testing.assert_allclose(data.positions[0], [-3.75, -3.0, 1.1], atol=5e-7, rtol=0)


def test_a_coordinate_system_defined_in_another_one(tmp_path):
    # SYS8 given in SYS7: its origin (-1.75, 0, 0.8) is global (-1.75, -0.8, -1.65), its
    # x axis global -Y, z axis global +X, y = z × x = -Z: local (1, 2, 3) is global
    # (-1.75 + 3, -0.8 - 1, -1.65 - 2).
    node_8 = "         8         0         8         8 -1.75000e+00  0.00000e+00  8.00000e-01"
    node_8_in = "         8         8         8         8  1.00000e+00  2.00000e+00  3.00000e+00"
    frf_file, _ = pressure_frfs(tmp_path, [8])
    geometry = edited_testlab(
        tmp_path,
        [
            (node_8, node_8_in),
            (
                "         8         0         0         8         1",
                "         8         0         7         8         1",
            ),
        ],
    )
    data = read_uff(frf_file, coordinates=geometry)
    np.testing.assert_allclose(data.positions[0], [1.25, -1.8, -3.65], atol=5e-7, rtol=0)


def test_coordinate_systems_cre_cannot_use_are_refused_naming_node_and_system(tmp_path):
    frf_file, _ = pressure_frfs(tmp_path, [7])
    cylindrical = edited_testlab(
        tmp_path,
        [
            (NODE_7, NODE_7_IN.format(cs=7)),
            (
                "         7         0         0         8         1",
                "         7         1         0         8         1",
            ),
        ],
        "cyl.uff",
    )
    with pytest.raises(
        MeasurementError,
        match=r"cyl\.uff: dataset #3 \(18\): node 7 is defined "
        r"in coordinate system 7, which is cylindrical",
    ):
        read_uff(frf_file, coordinates=cylindrical)
    undefined = edited_testlab(
        tmp_path,
        [(NODE_7, NODE_7_IN.format(cs=9).replace("         9         7", "        99         7"))],
        "undefined.uff",
    )
    with pytest.raises(
        MeasurementError,
        match=r"dataset #4 \(15\): node 7 is defined in "
        r"coordinate system 99, which no dataset 18 or "
        r"2420 of .*undefined\.uff defines",
    ):
        read_uff(frf_file, coordinates=undefined)


def test_coordinate_system_origins_are_in_the_length_unit_of_dataset_164(tmp_path):
    frf_file, _ = pressure_frfs(tmp_path, [7])
    one = "  1.00000000000000000D+00"  # dataset 164: length, force, temperature factors
    edits = [(NODE_7, NODE_7_IN.format(cs=7)), (one * 3, "  1.00000000000000000D+03" + one * 2)]
    geometry = edited_testlab(tmp_path, edits)
    data = read_uff(frf_file, coordinates=geometry)  # the same numbers, now in mm
    np.testing.assert_allclose(data.positions[0], [-3.75e-3, -3.0e-3, 1.1e-3], atol=5e-10, rtol=0)


def test_dataset_2420_matrix_rows_are_the_local_axes(tmp_path):
    frf_file, _ = pressure_frfs(tmp_path, [1, 2])
    # Local x = global +Y, local y = global -X, origin (1, 2, 3).
    matrix = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 2.0, 3.0]])
    nodes = tmp_path / "nodes.uff"
    sets = [
        pyuff.prepare_2420(
            Part_UID=1,
            Part_Name="part",
            CS_sys_labels=[50],
            CS_types=[0],
            CS_colors=[8],
            CS_names=["turned"],
            CS_matrices=[matrix],
        ),
        pyuff.prepare_2411(
            node_nums=np.array([1, 2]),
            def_cs=np.array([50, 50]),
            disp_cs=np.array([0, 0]),
            color=np.array([1, 1]),
            x=np.array([1.0, 0.0]),
            y=np.array([0.0, 1.0]),
            z=np.zeros(2),
        ),
    ]
    pyuff.UFF(str(nodes)).write_sets(sets, mode="overwrite")
    with pytest.warns(MeasurementNote, match="no dataset 164: node coordinates taken as metres"):
        data = read_uff(frf_file, coordinates=nodes)
    assert np.array_equal(data.positions, [[1.0, 3.0, 3.0], [0.0, 2.0, 3.0]])


def test_dam_coordinates_in_mm_without_dataset_164(tmp_path):
    # Nodes 1-13 and 101-113 of a dam, up to z = 5080 (mm): taken as metres they would
    # span 5 km, so cre warns; with length_unit = "mm" they are right.
    frf_file, _ = pressure_frfs(tmp_path, [1, 2, 113])
    coords = REAL / "uff-dam0-coords.unv"
    with pytest.warns(
        LengthUnitWarning,
        match=r"uff-dam0-coords\.unv: no dataset 164 gives the "
        r"length unit and the sensors span 5080 m .*"
        r'length_unit = "mm"',
    ):
        as_metres = read_uff(frf_file, coordinates=coords)
    assert as_metres.positions[1, 2] == 390.0 and len(as_metres.notes) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        data = read_uff(frf_file, coordinates=coords, length_unit="mm")
    assert np.array_equal(data.positions, [[0, 0, 0], [0, 0, 0.39], [0, 0.36, 5.08]])
    assert data.notes == ()


def other_writer(tmp_path, datasets, name="lab.uff"):
    """A file written by pyuff itself (ASCII, single precision, even abscissa from 0 Hz), as
    analysers do."""
    path = tmp_path / name
    pyuff.UFF(str(path)).write_sets(datasets, mode="overwrite", force_double=False)
    return path


def frf_58(rsp, rsp_dir, ref, ref_dir, values, num="Pa", den="m/s", den_type=11, inc=2.5):
    """A dataset 58 as an analyser writes it: ASCII, even abscissa from 0 Hz, sound pressure
    (data type 21, which pyuff's prepare_58 does not know, so the dict is written out)."""
    return {
        "type": 58,
        "binary": 0,
        "func_type": 4,
        "rsp_node": rsp,
        "rsp_dir": rsp_dir,
        "ref_node": ref,
        "ref_dir": ref_dir,
        "data": np.asarray(values, dtype=complex),
        "x": np.arange(len(values)) * inc,
        "abscissa_spacing": 1,
        "abscissa_spec_data_type": 18,
        "abscissa_axis_units_lab": "Hz",
        "ordinate_spec_data_type": 21,
        "ordinate_axis_units_lab": num,
        "orddenom_spec_data_type": den_type,
        "orddenom_axis_units_lab": den,
        "id1": "measured FRF",
        "ord_data_type": 5,
    }


def nodes_15(labels, xyz):
    n = len(labels)
    return pyuff.prepare_15(
        node_nums=list(labels),
        def_cs=[0] * n,
        disp_cs=[0] * n,
        color=[1] * n,
        x=list(xyz[:, 0]),
        y=list(xyz[:, 1]),
        z=list(xyz[:, 2]),
    )


def test_a_lab_file_signs_references_units_and_the_0_hz_line(tmp_path):
    # Sound pressure (data type 21) in mbar per volume velocity in l/s from reference 3 in
    # +Z and -Z, and per voltage in mV from reference 9; microphones 5 and 6; the first
    # line at 0 Hz; one microphone written as -X.
    rng = np.random.default_rng(4)
    h = rng.normal(size=(6, 6)) + 1j * rng.normal(size=(6, 6))
    sets = [nodes_15([5, 6], np.array([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]]))]
    sets += [
        frf_58(5, 0, 3, 3, h[0], "mbar", "l/s", 1),
        frf_58(6, -1, 3, 3, h[1], "mbar", "l/s", 1),
        frf_58(5, 0, 3, -3, h[2], "mbar", "l/s", 1),
        frf_58(6, 0, 3, -3, h[3], "mbar", "l/s", 1),
        frf_58(5, 0, 9, 0, h[4], "Pa", "mV", 0),
        frf_58(6, 0, 9, 0, h[5], "Pa", "mV", 0),
    ]
    path = other_writer(tmp_path, sets)
    with pytest.warns(MeasurementNote) as notes:
        data = read_uff(path)
    texts = [str(w.message) for w in notes]
    assert data.references == ("3:+Z", "3:-Z", "9") and data.sensors == ("5", "6")
    assert data.denominators == ("volume_velocity", "volume_velocity", "voltage")
    assert np.array_equal(data.freqs, np.arange(1, 6) * 2.5)
    assert np.array_equal(data.positions, [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    # mbar/(l/s) = 100 Pa / 1e-3 m³/s = 1e5 Pa/(m³/s); Pa/mV = 1e3 Pa/V; ASCII single values.
    mbar_per_ls, pa_per_mv = 100.0 / 1e-3, 1.0 / 1e-3
    exact = np.array([h[0], -h[1], -h[2], -h[3], h[4], h[5]])[:, 1:]
    exact[:4] *= mbar_per_ls
    exact[4:] *= pa_per_mv
    rel = 6e-6  # E13.5 in the file: 6 significant digits
    np.testing.assert_allclose(data.frf[:, 0, 0], exact[0], rtol=rel)
    np.testing.assert_allclose(data.frf[:, 0, 1], exact[1], rtol=rel)  # -X microphone
    np.testing.assert_allclose(data.frf[:, 1, 0], exact[2], rtol=rel)  # -Z reference
    np.testing.assert_allclose(data.frf[:, 1, 1], exact[3], rtol=rel)
    np.testing.assert_allclose(data.frf[:, 2, :], exact[4:].T, rtol=rel)
    assert data.notes == tuple(texts)
    assert any("dropped the line(s) at 0 Hz" in t and "datasets #2-#7 (58)" in t for t in texts)
    assert any("datasets #3-#5 (58) multiplied by -1" in t for t in texts)
    assert any("in mbar / l/s converted to Pa/(m^3/s) (x 100000)" in t for t in texts)


def test_a_shaker_on_the_body_is_refused(tmp_path):
    # Pressure per force (Pa/N): a structural FRF cre cannot model.
    sets = [nodes_15([5], np.zeros((1, 3))), frf_58(5, 0, 3, 3, np.ones(4) * 1j, "Pa", "N", 13)]
    path = other_writer(tmp_path, sets)
    with pytest.raises(
        MeasurementError,
        match=r"dataset #2 \(58, response node 5, reference "
        r"node 3\): holds pressure per force \(Pa / N\); " + NEEDS,
    ):
        read_uff(path)


def test_units_from_data_types_and_dataset_164_without_labels(tmp_path):
    # No labels: pressure (15) per velocity (11) in a file in mm and mN (dataset 164):
    # 1 mN/mm² = 1000 Pa, 1 mm/s = 1e-3 m/s, so the FRF in SI is 1e6 times the file's.
    values = np.array([1.0 + 2.0j, 3.0 - 1.0j, 0.5j])
    units = pyuff.prepare_164(
        units_code=5,
        units_description="mm (milli newton)",
        temp_mode=1,
        length=1000.0,
        force=1000.0,
        temp=1.0,
        temp_offset=273.15,
    )
    sets = [
        units,
        nodes_15([5], np.array([[100.0, 200.0, 300.0]])),
        frf_58(5, 0, 1, 0, values, "NONE", "NONE", 11),
    ]
    sets[-1]["ordinate_spec_data_type"] = 15
    with pytest.warns(MeasurementNote) as notes:
        data = read_uff(other_writer(tmp_path, sets))
    assert [str(w.message).split(": ", 1)[1] for w in notes] == [
        "dropped the line(s) at 0 Hz (cre needs frequencies > 0 Hz) of dataset #3 (58)",
        "dataset #3 (58) in data type 15 (pressure) / data type 11 (velocity) converted to "
        "Pa/(m/s) (x 1e+06)",
    ]
    # The values are exact in 6 digits, the factor 1000**2 / 1000 / (1 / 1000) rounds once.
    np.testing.assert_allclose(data.frf[:, 0, 0], values[1:] * 1e6, rtol=1e-15)
    assert np.array_equal(data.positions, [[0.1, 0.2, 0.3]])
    sets.pop(0)  # no dataset 164: SI assumed, and said
    with pytest.warns(MeasurementNote) as notes:
        data = read_uff(other_writer(tmp_path, sets, "si.uff"))
    assert (
        "dataset #2 (58) give no units labels and the file has no dataset 164: their units "
        "are taken as SI (Pa and m/s)" in str(notes[1].message)
    )
    np.testing.assert_allclose(data.frf[:, 0, 0], values[1:], rtol=1e-15)


def test_a_denominator_without_label_that_could_be_anything_is_refused(tmp_path):
    sets = [nodes_15([5], np.zeros((1, 3))), frf_58(5, 0, 1, 0, np.ones(3) * 1j, "Pa", "NONE", 1)]
    with pytest.raises(
        MeasurementError,
        match=r"holds pressure per an unknown quantity "
        r"\(Pa / data type 1 \(general\)\)",
    ):
        read_uff(other_writer(tmp_path, sets))


def test_frf_unit_must_agree_with_the_file(tmp_path):
    path, frf = pressure_frfs(tmp_path, [1, 2], denominators=("volume_velocity",))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeasurementNote)  # no coordinates in this file
        with pytest.raises(
            MeasurementError,
            match=r"frf_unit = 'Pa/\(m/s\)' conflicts with the "
            r"file's units \(Pa / m\^3/s, pressure per "
            r"volume velocity\)",
        ):
            read_uff(path, frf_unit="Pa/(m/s)")


def test_band_drops_lines_with_one_note(tmp_path):
    path, frf = pressure_frfs(tmp_path, [1, 2])
    nodes = tmp_path / "nodes.uff"
    pyuff.UFF(str(nodes)).write_sets([nodes_15([1, 2], np.zeros((2, 3)))], mode="overwrite")
    with pytest.warns(MeasurementNote) as notes:
        data = read_uff(path, coordinates=nodes, band=(25.0, 65.0), length_unit="m")
    assert np.array_equal(data.freqs, [30.0, 40.0, 50.0, 60.0])
    assert np.array_equal(data.frf, frf[2:6])
    (text,) = [str(w.message) for w in notes]
    assert (
        "dropped the line(s) at 6 outside the band 25-65 Hz (10, 20, 70, 80, ... Hz) of "
        "datasets #1-#2 (58)" in text
    )
