"""Measured FRFs: UFF and CSV readers, writers, round trips and bad input."""

import hashlib
import warnings

import numpy as np
import pytest
import pyuff

from cre.measurements import (
    InterpolationWarning,
    MeasurementError,
    Measurements,
    read_csv_pair,
    read_measurements,
    write_csv_pair,
)
from cre.uff import read_uff, write_uff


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
    return Measurements(freqs, frf * 10, ("3", "7", "12"), positions, ("1", "2"),
                        sigma=np.array([0.1, 0.2, 0.3]), source="test")  # fmt: skip


@pytest.fixture
def uff_file(tmp_path, data):
    path = tmp_path / "frf.uff"
    write_uff(path, data.freqs, data.frf, data.sensors, data.positions, data.references)
    return path


def test_uff_round_trip(uff_file, data):
    back = read_uff(uff_file)
    assert back.sensors == data.sensors and back.references == data.references
    np.testing.assert_allclose(back.freqs, data.freqs, rtol=1e-6)
    np.testing.assert_allclose(back.frf, data.frf, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(back.positions, data.positions, rtol=1e-5)
    assert back.sigma is None


def test_uff_names_that_are_not_node_numbers_are_numbered(tmp_path, data):
    path = tmp_path / "named.uff"
    write_uff(path, data.freqs, data.frf, ("ear", "b", "c"), data.positions[:, :2], ("dash", "x"))
    back = read_uff(path)
    assert back.sensors == ("1", "2", "3") and back.references == ("1", "2")
    np.testing.assert_allclose(back.positions[:, 2], 0.0)
    np.testing.assert_allclose(back.frf, data.frf, rtol=1e-10, atol=1e-10)


def test_csv_round_trip_is_exact(tmp_path, data):
    write_csv_pair(data, tmp_path / "s.csv", tmp_path / "f.csv")
    back = read_measurements(sensors=tmp_path / "s.csv", frf=tmp_path / "f.csv")
    assert np.array_equal(back.frf, data.frf) and np.array_equal(back.freqs, data.freqs)
    assert np.array_equal(back.positions, data.positions)
    assert np.array_equal(back.sigma, data.sigma)
    assert back.sensors == data.sensors and back.references == data.references


def split_coordinates(uff_file):
    """Move the dataset 15 of a file written by write_uff into its own file."""
    text = uff_file.read_text()
    end = text.index("    -1\n", 7) + len("    -1\n")
    nodes = uff_file.with_name("nodes.uff")
    nodes.write_text(text[:end])
    uff_file.write_text(text[end:])
    return nodes


def test_coordinates_from_a_separate_file(uff_file, data):
    nodes = split_coordinates(uff_file)
    back = read_uff(uff_file, coordinates=nodes)
    np.testing.assert_allclose(back.positions, data.positions, rtol=1e-5)


def test_coordinates_from_dataset_2411_in_mm(uff_file, data):
    split_coordinates(uff_file)
    nodes = uff_file.with_name("nodes2411.uff")
    n = len(data.sensors)
    sets = [
        pyuff.prepare_164(units_code=5, units_description="mm", temp_mode=1, length=1000.0,
                          force=1.0, temp=1.0, temp_offset=273.15),
        pyuff.prepare_2411(node_nums=np.array([int(s) for s in data.sensors]),
                           def_cs=np.zeros(n, int), disp_cs=np.zeros(n, int),
                           color=np.zeros(n, int), x=data.positions[:, 0] * 1000,
                           y=data.positions[:, 1] * 1000, z=data.positions[:, 2] * 1000),
    ]  # fmt: skip
    pyuff.UFF(str(nodes)).write_sets(sets, mode="overwrite")
    back = read_uff(uff_file, coordinates=nodes)
    np.testing.assert_allclose(back.positions, data.positions, rtol=1e-12)


def check_error(path, pattern, *args, **kwargs):
    """The reader raises MeasurementError matching ``pattern`` and leaves the folder as it was."""
    before = digest(path.parent)
    with pytest.raises(MeasurementError, match=pattern) as info:
        read_uff(path, *args, **kwargs)
    assert digest(path.parent) == before
    assert str(path) in str(info.value)
    return str(info.value)


def test_sensor_without_coordinates(uff_file):
    split_coordinates(uff_file)
    message = check_error(uff_file, r"response node 3 \(dataset #1\) has no coordinates")
    assert "15 or 2411" in message


def test_truncated_uff(uff_file):
    text = uff_file.read_text()
    uff_file.write_text(text[: int(len(text) * 0.6)])
    check_error(uff_file, "truncated")


def test_truncated_inside_values_with_closing_delimiter(uff_file):
    lines = uff_file.read_text().splitlines(keepends=True)
    last_header = max(i for i, line in enumerate(lines) if line.startswith("    58"))
    del lines[last_header + 14 : last_header + 20]  # values lost, closing -1 kept
    uff_file.write_text("".join(lines))
    check_error(uff_file, r"header says 29 values, the file holds 23")


def test_binary_garbage(tmp_path):
    path = tmp_path / "garbage.uff"
    path.write_bytes(np.random.default_rng(0).bytes(5000))
    check_error(path, "not a Universal File")


def test_missing_file(tmp_path):
    with pytest.raises(MeasurementError, match=r"missing\.uff: measurement file not found"):
        read_uff(tmp_path / "missing.uff")


def replace_in_58(path, old, new, count=1):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, count))


def test_frequency_units_must_be_hz(uff_file):
    replace_in_58(uff_file, "Hz                  ", "rad/s               ", count=-1)
    check_error(uff_file, r"abscissa units 'rad/s'; frequencies must be in Hz")


def test_abscissa_that_is_time(uff_file):
    replace_in_58(uff_file, "        18    0    0    0", "        17    0    0    0")
    check_error(uff_file, "abscissa is time, not frequency")


def test_mismatched_ordinate_units(uff_file):
    # Both spellings are pressure, but one file must use one unit throughout.
    replace_in_58(uff_file, "Pa                  ", "N/m^2               ")
    message = check_error(uff_file, r"dataset #3 .*ordinate units 'Pa / m/s' differ")
    assert "'N/m^2 / m/s' of dataset #2" in message


def test_ordinate_units_that_are_not_pressure_per_velocity(uff_file):
    replace_in_58(uff_file, "Pa                  ", "g                   ", count=-1)
    check_error(uff_file, r"ordinate units 'g / m/s'; cre needs pressure per velocity")


def test_function_type_must_be_frf(uff_file):
    replace_in_58(uff_file, "\n    4         0", "\n    1         0")
    check_error(uff_file, r"function type 1 \(time response\)")


def test_nan_in_uff(uff_file):
    lines = uff_file.read_text().splitlines(keepends=True)
    i = next(i for i, line in enumerate(lines) if line.startswith("    58")) + 12
    lines[i] = lines[i][:13] + "{:>20}".format("nan") + lines[i][33:]
    uff_file.write_text("".join(lines))
    check_error(uff_file, r"value at 50 Hz is \(?nan.*not a finite number")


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
    flat = Measurements(data.freqs, data.frf, data.sensors, data.positions * [1, 1, 0],
                        data.references)  # fmt: skip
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
    from cre.units import quantity_of

    found, value = quantity_of(label)
    # pint computes prefixed factors in floating point: one or two roundings.
    assert found == quantity and value == pytest.approx(factor, rel=4e-16)


def test_frf_units_and_their_denominators():
    from cre.units import frf_unit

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
    from cre.units import UnitError, quantity_of

    with pytest.raises(UnitError, match="level in dB; cre needs complex FRFs in linear units"):
        quantity_of(label)


def test_unreadable_labels_are_refused_not_guessed():
    from cre.units import UnitError, length_factor, quantity_of

    # A byte lost to the writer's encoding: pint alone would drop it and read m/(N s).
    with pytest.raises(UnitError, match="cannot be read as a unit \\(character '\ufffd'\\)"):
        quantity_of("(1/N)*(m/s\ufffd)")
    with pytest.raises(UnitError, match="'EU' is none of pressure"):
        quantity_of("EU")
    with pytest.raises(UnitError, match="'s' is not a length unit"):
        length_factor("s")
