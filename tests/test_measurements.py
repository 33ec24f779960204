"""Measured FRFs: UFF and CSV readers, writers, round trips and bad input."""

import hashlib
import struct
import warnings

import numpy as np
import pytest
import pyuff

from cre.io.csv_pair import read_csv_pair, write_csv_pair
from cre.io.measurement_files import read_measurements
from cre.io.measurements import (
    InterpolationWarning,
    MeasurementError,
    MeasurementNote,
    Measurements,
)
from cre.io.uff import read_uff, write_uff


def digest(folder):
    """Content hash of every file under ``folder``: to check that nothing changed."""
    return {
        p.relative_to(folder): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture
def data():
    rng = np.random.default_rng(1)
    freqs = np.arange(50.0, 120.1, 2.5)
    frf = rng.normal(size=(len(freqs), 2, 3)) + 1j * rng.normal(size=(len(freqs), 2, 3))
    positions = rng.uniform(0.1, 1.0, size=(3, 3))
    return Measurements(
        freqs,
        frf * 10,
        ("3", "7", "12"),
        positions,
        ("1", "2"),
        sigma=np.array([0.1, 0.2, 0.3]),
        source="test",
    )


@pytest.fixture
def uff_file(tmp_path, data):
    path = tmp_path / "frf.uff"
    write_uff(path, data.freqs, data.frf, data.sensors, data.positions, data.references)
    return path


def test_uff_round_trip_is_exact(uff_file, data):
    # Binary 58b: frequencies and values are stored as doubles; 2411 coordinates with
    # 17 significant digits, which read back to the same double.
    back = read_uff(uff_file)
    assert back.sensors == data.sensors and back.references == data.references
    assert np.array_equal(back.freqs, data.freqs) and np.array_equal(back.frf, data.frf)
    assert np.array_equal(back.positions, data.positions)
    assert back.sigma is None and back.denominators == ("velocity", "velocity")
    assert back.notes == ()


def test_uff_names_denominators_and_directions_survive_a_round_trip(tmp_path, data):
    path = tmp_path / "named.uff"
    sensors, refs = ("driver_ear", "b 2", "rear-left"), ("3:+Z", "loudspeaker")
    write_uff(
        path,
        data.freqs,
        data.frf,
        sensors,
        data.positions[:, :2],
        refs,
        denominators=("volume_velocity", "voltage"),
    )
    back = read_uff(path)
    assert back.sensors == sensors and back.references == refs
    assert back.denominators == ("volume_velocity", "voltage")
    assert np.array_equal(back.positions[:, :2], data.positions[:, :2])
    assert np.array_equal(back.positions[:, 2], np.zeros(3))
    assert np.array_equal(back.frf, data.frf)
    sets = pyuff.UFF(str(path)).read_sets()
    frfs = [s for s in sets if s["type"] == 58]
    assert [(s["ref_node"], s["ref_dir"]) for s in frfs[:3]] == [(3, 3)] * 3  # "3:+Z"
    assert {s["orddenom_axis_units_lab"] for s in frfs} == {"m^3/s", "V"}


def test_pyuff_reads_what_cre_writes(uff_file, data):
    sets = pyuff.UFF(str(uff_file)).read_sets()
    assert [s["type"] for s in sets[:3]] == [151, 164, 2411]
    assert sets[1]["length"] == 1.0 and sets[1]["force"] == 1.0  # SI
    assert np.array_equal(np.column_stack([sets[2][c] for c in "xyz"]), data.positions)
    frfs = sets[3:]
    assert len(frfs) == 6 and all(s["type"] == 58 and s["binary"] == 1 for s in frfs)
    first = frfs[0]
    assert (first["rsp_node"], first["ref_node"], first["func_type"]) == (3, 1, 4)
    assert (first["ordinate_axis_units_lab"], first["orddenom_axis_units_lab"]) == ("Pa", "m/s")
    assert np.array_equal(first["x"], data.freqs) and np.array_equal(
        first["data"], data.frf[:, 0, 0]
    )


def test_csv_to_uff_to_read_keeps_names(tmp_path, data):
    named = Measurements(
        data.freqs, data.frf, ("driver_ear", "7", "x"), data.positions, ("dash", "roof")
    )
    write_csv_pair(named, tmp_path / "s.csv", tmp_path / "f.csv")
    csv = read_measurements(sensors=tmp_path / "s.csv", frf=tmp_path / "f.csv")
    write_uff(tmp_path / "f.uff", csv.freqs, csv.frf, csv.sensors, csv.positions, csv.references)
    back = read_uff(tmp_path / "f.uff")
    assert back.sensors == named.sensors and back.references == named.references
    assert np.array_equal(back.frf, named.frf)


def test_names_an_id_line_cannot_hold_are_refused(tmp_path, data):
    for names in (("a" * 71, "b", "c"), (" ear", "b", "c"), ("a", "a", "c")):
        with pytest.raises(ValueError, match="sensor name"):
            write_uff(
                tmp_path / "x.uff", data.freqs, data.frf, names, data.positions, data.references
            )
    assert not (tmp_path / "x.uff").exists()


def test_csv_round_trip_is_exact(tmp_path, data):
    write_csv_pair(data, tmp_path / "s.csv", tmp_path / "f.csv")
    back = read_measurements(sensors=tmp_path / "s.csv", frf=tmp_path / "f.csv")
    assert np.array_equal(back.frf, data.frf) and np.array_equal(back.freqs, data.freqs)
    assert np.array_equal(back.positions, data.positions)
    assert np.array_equal(back.sigma, data.sigma)
    assert back.sensors == data.sensors and back.references == data.references


def split_coordinates(uff_file):
    """Move header, units and nodes (151, 164, 2411) of a file by write_uff to a file."""
    data = uff_file.read_bytes()
    end = data.index(b"\n    -1\n", data.index(b"  2411")) + len(b"\n    -1\n")
    nodes = uff_file.with_name("nodes.uff")
    nodes.write_bytes(data[:end])
    uff_file.write_bytes(data[end:])
    return nodes


def test_coordinates_from_a_separate_file(uff_file, data):
    nodes = split_coordinates(uff_file)
    back = read_uff(uff_file, coordinates=nodes)
    assert np.array_equal(back.positions, data.positions) and back.notes == ()


def test_coordinates_from_dataset_2411_in_mm(uff_file, data):
    split_coordinates(uff_file)
    nodes = uff_file.with_name("nodes2411.uff")
    n = len(data.sensors)
    sets = [
        pyuff.prepare_164(
            units_code=5,
            units_description="mm",
            temp_mode=1,
            length=1000.0,
            force=1.0,
            temp=1.0,
            temp_offset=273.15,
        ),
        pyuff.prepare_2411(
            node_nums=np.array([int(s) for s in data.sensors]),
            def_cs=np.zeros(n, int),
            disp_cs=np.zeros(n, int),
            color=np.zeros(n, int),
            x=data.positions[:, 0] * 1000,
            y=data.positions[:, 1] * 1000,
            z=data.positions[:, 2] * 1000,
        ),
    ]
    pyuff.UFF(str(nodes)).write_sets(sets, mode="overwrite")
    back = read_uff(uff_file, coordinates=nodes)
    # x * 1000 / 1000: two roundings of 2**-53 each.
    np.testing.assert_allclose(back.positions, data.positions, rtol=3e-16)
    # The file's dataset 164 wins; a length_unit that disagrees is an error, one that agrees not.
    assert np.array_equal(
        read_uff(uff_file, coordinates=nodes, length_unit="mm").positions, back.positions
    )
    with pytest.raises(MeasurementError, match=r"length_unit = 'cm' conflicts with .*164"):
        read_uff(uff_file, coordinates=nodes, length_unit="cm")


def check_error(path, pattern, *args, **kwargs):
    """The reader raises a one-line MeasurementError matching ``pattern``, naming the file,
    and leaves the folder as it was."""
    before = digest(path.parent)
    with pytest.raises(MeasurementError, match=pattern) as info:
        read_uff(path, *args, **kwargs)
    assert digest(path.parent) == before
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    return str(info.value)


def test_sensor_without_coordinates(uff_file):
    split_coordinates(uff_file)
    message = check_error(uff_file, r"response node 3 \(dataset #1\) has no coordinates")
    assert "15 or 2411" in message


def test_truncated_copies_are_refused_naming_the_dataset(tmp_path, uff_file):
    data = uff_file.read_bytes()
    last = data.rindex(b"    58b")
    # Cuts in the header datasets, in a binary block's header and values, and just before
    # the closing delimiter of the last dataset.
    cuts = [50, 400, last + 200, last + 700, len(data) - 20, len(data) - 5]
    for cut in cuts:
        copy = tmp_path / f"cut{cut}.uff"
        copy.write_bytes(data[:cut])
        message = check_error(copy, r"dataset #\d+ .*(truncated|malformed)")
        assert f"cut{cut}.uff" in message


def test_binary_values_lost_with_the_closing_delimiter_kept(uff_file):
    data = uff_file.read_bytes()
    start = data.rindex(b"    58b")
    values = start + len(b"".join(data[start:].splitlines(keepends=True)[:12]))
    # One line of an uneven complex dataset: frequency, real, imaginary part, 8 bytes each.
    uff_file.write_bytes(data[:values] + data[values + 24 :])
    check_error(
        uff_file,
        r"dataset #9 \(58, response node 12, reference node 2\): header says "
        r"29 values, the file holds 28",
    )


def test_binary_garbage(tmp_path):
    path = tmp_path / "garbage.uff"
    path.write_bytes(np.random.default_rng(0).bytes(5000))
    check_error(path, "not a Universal File")


def test_missing_file(tmp_path):
    with pytest.raises(MeasurementError, match=r"missing\.uff: measurement file not found"):
        read_uff(tmp_path / "missing.uff")


def replace_in_58(path, old, new, count=1):
    data = path.read_bytes()
    assert old.encode() in data
    path.write_bytes(data.replace(old.encode(), new.encode(), count))


def test_frequency_units_must_be_hz(uff_file):
    replace_in_58(uff_file, "Hz                  ", "rad/s               ", count=-1)
    check_error(uff_file, r"abscissa units 'rad/s'; frequencies must be in Hz")


def test_frequencies_in_khz_are_converted(uff_file, data):
    replace_in_58(uff_file, "Hz                  ", "kHz                 ", count=-1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no line dropped, nothing to note
        back = read_uff(uff_file, band=(50e3, 120e3))
    np.testing.assert_allclose(back.freqs, data.freqs * 1e3, rtol=1e-15)


def test_abscissa_that_is_time(uff_file):
    replace_in_58(uff_file, "        18    0    0    0", "        17    0    0    0")
    check_error(uff_file, "abscissa is time, not frequency")


def test_ordinate_units_are_converted_dataset_by_dataset(uff_file, data):
    # One dataset in kPa, the others in Pa: each is converted, with a note.
    replace_in_58(uff_file, "Pa                  ", "kPa                 ")
    with pytest.warns(
        MeasurementNote,
        match=r"dataset #4 \(58\) in kPa / m/s converted to "
        r"Pa/\(m/s\) \(x 1000\)",
    ):
        back = read_uff(uff_file)
    np.testing.assert_allclose(back.frf[:, 0, 0], 1000 * data.frf[:, 0, 0], rtol=1e-15)
    assert np.array_equal(back.frf[:, :, 1:], data.frf[:, :, 1:])
    assert len(back.notes) == 1


def test_ordinate_units_that_are_not_pressure_per_velocity(uff_file):
    replace_in_58(uff_file, "Pa                  ", "g                   ", count=-1)
    check_error(
        uff_file,
        r"dataset #4 \(58, response node 3, reference node 1\): holds "
        r"acceleration per velocity \(g / m/s\); cre needs pressure per "
        r"volume velocity .*cre has no structural model",
    )


def test_levels_in_db_are_refused(uff_file):
    replace_in_58(uff_file, "Pa                  ", "dB                  ", count=-1)
    check_error(uff_file, r"dataset #4 .*ordinate units 'dB' is a level in dB")


def test_function_type_must_be_frf(uff_file):
    replace_in_58(uff_file, "\n    4         0", "\n    1         0")
    check_error(uff_file, r"function type 1 \(time response\)")


def test_nan_in_uff(uff_file):
    data = uff_file.read_bytes()
    start = data.index(b"    58b")
    values = start + len(b"".join(data[start:].splitlines(keepends=True)[:12]))
    # The real part of the first value, after its frequency (little-endian doubles).
    nan = struct.pack("<d", float("nan"))
    uff_file.write_bytes(data[: values + 8] + nan + data[values + 16 :])
    check_error(uff_file, r"dataset #4 .*value at 50 Hz is \(?nan.*not a finite number")


def test_csv_errors_name_file_line_and_value(tmp_path, data):
    s, f = tmp_path / "sensors.csv", tmp_path / "frf.csv"
    write_csv_pair(data, s, f)
    good = f.read_text()
    cases = [
        (good.replace(",3,1,", ",99,1,", 1), r"frf.csv, line 2, column 'sensor': '99' has no"),
        (good.replace(good.splitlines()[3].split(",")[3], "nan", 1), r"line 4, column 're'"),
        ("\n".join(good.splitlines()[:-1]) + "\n", r"no row for frequency 120 Hz"),
        (good.replace("frequency,", "freq,", 1), r"frf.csv, line 1: header"),
    ]
    for text, pattern in cases:
        f.write_text(text)
        before = digest(tmp_path)
        with pytest.raises(MeasurementError, match=pattern):
            read_csv_pair(s, f)
        assert digest(tmp_path) == before


def test_interpolation_is_said_and_extrapolation_refused(data):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        same = data.at_frequencies(data.freqs[::2])  # on the grid: no warning
    assert np.array_equal(same.frf, data.frf[::2]) and same.notes == ()
    with pytest.warns(InterpolationWarning, match="interpolated"):
        half = data.at_frequencies([51.25, 60.0])
    expected = (data.frf[0] + data.frf[1]) / 2
    np.testing.assert_allclose(half.frf[0], expected, rtol=1e-12)
    np.testing.assert_array_equal(half.frf[1], data.frf[4])
    assert "1 of 2 frequencies" in half.notes[0]
    with pytest.raises(MeasurementError, match="outside the measured range 50-120 Hz"):
        data.at_frequencies([40.0, 60.0])


def test_positions_for_a_2d_model(data):
    with pytest.raises(MeasurementError, match="mesh is 2D"):
        data.positions_in(2)
    flat = Measurements(
        data.freqs, data.frf, data.sensors, data.positions * [1, 1, 0], data.references
    )
    assert flat.positions_in(2).shape == (3, 2)


# -- units ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("label", "quantity", "factor"),
    [
        ("kPa", "pressure", 1e3),  # 1 kPa = 1000 Pa
        ("mbar", "pressure", 100.0),  # 1 mbar = 1e-3 * 1e5 Pa
        ("N/m^2", "pressure", 1.0),
        ("N/m2", "pressure", 1.0),  # a digit after a unit is an exponent
        ("mm/s", "velocity", 1e-3),
        ("m3/s", "volume_velocity", 1.0),
        ("l/s", "volume_velocity", 1e-3),  # 1 litre = 1e-3 m³
        ("mV", "voltage", 1e-3),
        ("N", "force", 1.0),
        ("g", "acceleration", 9.80665),  # standard gravity, not the gram
        ("in", "displacement", 0.0254),
    ],
)
def test_units_are_parsed_and_converted_to_si(label, quantity, factor):
    from cre.util.units import quantity_of

    found, value = quantity_of(label)
    # pint computes prefixed factors in floating point: one or two roundings.
    assert found == quantity and value == pytest.approx(factor, rel=4e-16)


def test_frf_units_and_their_denominators():
    from cre.util.units import frf_unit

    assert frf_unit("Pa/(m/s)") == ("velocity", 1.0)
    assert frf_unit("Pa s/m") == ("velocity", 1.0)
    kind, factor = frf_unit("kPa/(mm/s)")  # 1e3 Pa per 1e-3 m/s
    assert kind == "velocity" and factor == pytest.approx(1e6, rel=4e-16)
    kind, factor = frf_unit("Pa/(l/s)")  # 1 Pa per 1e-3 m³/s
    assert kind == "volume_velocity" and factor == pytest.approx(1e3, rel=4e-16)
    kind, factor = frf_unit("mPa/mV")
    assert kind == "voltage" and factor == pytest.approx(1.0, rel=4e-16)
    with pytest.raises(ValueError, match=r"'Pa/N' is pressure per force; cre needs pressure per"):
        frf_unit("Pa/N")
    with pytest.raises(ValueError, match=r"acceleration per force"):
        frf_unit("(m/s^2)/N")


@pytest.mark.parametrize("label", ["dB", "dB re 20 uPa", "dB(A)"])
def test_decibels_are_refused(label):
    from cre.util.units import UnitError, quantity_of

    with pytest.raises(UnitError, match="level in dB; cre needs complex FRFs in linear units"):
        quantity_of(label)


def test_unreadable_labels_are_refused_not_guessed():
    from cre.util.units import UnitError, length_factor, quantity_of

    # A byte lost to the writer's encoding: pint alone would drop it and read m/(N s).
    with pytest.raises(UnitError, match="cannot be read as a unit \\(character '\ufffd'\\)"):
        quantity_of("(1/N)*(m/s\ufffd)")
    with pytest.raises(UnitError, match="'EU' is none of pressure"):
        quantity_of("EU")
    with pytest.raises(UnitError, match="'s' is not a length unit"):
        length_factor("s")


# -- denominators, time convention, CSV units --------------------------------------------


def test_denominators_default_to_velocity_are_checked_and_selected(data):
    assert data.denominators == ("velocity", "velocity")
    mixed = Measurements(
        data.freqs,
        data.frf,
        data.sensors,
        data.positions,
        data.references,
        denominators=("voltage", "volume_velocity"),
    )
    assert mixed.select(references=["2"]).denominators == ("volume_velocity",)
    for bad in (("voltage",), ("velocity", "force")):
        with pytest.raises(MeasurementError, match="denominators must be one of velocity"):
            Measurements(
                data.freqs,
                data.frf,
                data.sensors,
                data.positions,
                data.references,
                denominators=bad,
            )


def test_fft_frfs_follow_e_plus_jwt():
    # An FFT analyser: H = Y/X from FFTs (kernel e^{-jωt}) of the input and of the output
    # delayed by d samples. A delay τ is e^{-jωτ} in the e^{+jωt} convention, e^{+jωτ} in
    # the other: the analyser's FRF follows e^{+jωt}.
    n, d, rate = 1024, 5, 1000.0
    x = np.random.default_rng(0).normal(size=n)
    y = np.roll(x, d)  # periodic block: the delay is exact for the FFT
    f = np.fft.rfftfreq(n, 1 / rate)[1:]
    h = (np.fft.rfft(y) / np.fft.rfft(x))[1:]
    np.testing.assert_allclose(h, np.exp(-2j * np.pi * f * d / rate), atol=1e-12)


def test_e_minus_jwt_data_are_conjugated_with_a_note(tmp_path, data):
    write_csv_pair(data, tmp_path / "s.csv", tmp_path / "f.csv")
    with pytest.warns(MeasurementNote, match="conjugated: written for e-jwt, cre uses e\\+jwt"):
        back = read_measurements(
            sensors=tmp_path / "s.csv", frf=tmp_path / "f.csv", convention="e-jwt"
        )
    assert np.array_equal(back.frf, np.conj(data.frf)) and len(back.notes) == 1
    with pytest.raises(MeasurementError, match="convention must be 'e\\+jwt' or 'e-jwt'"):
        read_measurements(sensors=tmp_path / "s.csv", frf=tmp_path / "f.csv", convention="i")


def test_csv_units_are_converted_and_give_the_denominator(tmp_path, data):
    write_csv_pair(data, tmp_path / "s.csv", tmp_path / "f.csv")
    with pytest.warns(MeasurementNote) as notes:
        back = read_measurements(
            sensors=tmp_path / "s.csv",
            frf=tmp_path / "f.csv",
            frf_unit="Pa/(l/s)",
            length_unit="mm",
        )
    # 1 Pa/(l/s) = 1 Pa / 1e-3 m³/s = 1e3 Pa/(m³/s); 1 mm = 1e-3 m: one rounding each.
    np.testing.assert_allclose(back.frf, data.frf * 1e3, rtol=2.3e-16)
    np.testing.assert_allclose(back.sigma, data.sigma * 1e3, rtol=2.3e-16)
    np.testing.assert_allclose(back.positions, data.positions * 1e-3, rtol=2.3e-16)
    assert back.denominators == ("volume_velocity", "volume_velocity")
    assert [str(w.message) for w in notes] == list(back.notes) and len(back.notes) == 2
    with pytest.raises(MeasurementError, match=r"'Pa/N' is pressure per force"):
        read_measurements(sensors=tmp_path / "s.csv", frf=tmp_path / "f.csv", frf_unit="Pa/N")


def test_csv_rows_at_0_hz_are_dropped_with_a_note(tmp_path, data):
    s, f = tmp_path / "s.csv", tmp_path / "f.csv"
    write_csv_pair(data, s, f)
    lines = f.read_text().splitlines()
    extra = [line.replace(line.split(",")[0], "0.0", 1) for line in lines[1:7]]
    f.write_text("\n".join([lines[0], *extra, *lines[1:]]) + "\n")
    with pytest.warns(MeasurementNote, match=r"f\.csv: dropped the line\(s\) at 0 Hz"):
        back = read_measurements(sensors=s, frf=f)
    assert np.array_equal(back.freqs, data.freqs) and np.array_equal(back.frf, data.frf)
