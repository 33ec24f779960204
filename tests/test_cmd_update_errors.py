"""The inputs that once ended in an internal error, a hang or a mixed folder: each is now
a run that works or one line naming the file, key and value, with nothing written."""

import json
import shutil
import time

import pytest
from helpers.cmd_cases import digest, run_cli, small_study

FREQS = [60, 120, 180]


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    return small_study(tmp_path_factory.mktemp("example"), FREQS, mesh_size=0.2)


@pytest.fixture
def study(example, tmp_path):
    """A private copy of the example (the CSV-pair study), to spoil."""
    folder = tmp_path / "study"
    shutil.copytree(example.parent, folder)
    return folder / "study_csv.toml"


def _one_line_error(capsys, *argv):
    code, _, err = run_cli(capsys, *argv)
    lines = [ln for ln in err.splitlines() if not ln.startswith("cre: note: ")]
    assert code == 1 and len(lines) == 1 and lines[0].startswith("cre: error: "), err
    assert "internal error" not in err and "Traceback" not in err
    return lines[0]


def _spoil_frf(study, edit):
    path = study.parent / "frf.csv"
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], *edit(lines[1:])]) + "\n")


def test_a_point_without_uncertainty_is_written_not_an_internal_error(study, tmp_path, capsys):
    # One updating frequency's rows removed: it is interpolated from its neighbours.
    _spoil_frf(study, lambda rows: [r for r in rows if not r.startswith("120.0,")])
    code, _, err = run_cli(capsys, "update", study, "-o", tmp_path / "out")
    assert code == 0, err
    assert "interpolated" in err


def test_all_zero_frfs_are_one_line(study, tmp_path, capsys):
    _spoil_frf(study, lambda rows: [",".join(r.split(",")[:3] + ["0.0", "0.0"]) for r in rows])
    line = _one_line_error(capsys, "update", study, "-o", tmp_path / "out")
    assert "frf.csv: every measured FRF is zero" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study"]


def test_an_overflowing_frf_names_its_sensor_frequency_and_value(study, tmp_path, capsys):
    def big(rows):
        parts = rows[3].split(",")
        parts[3] = "1e300"
        return [*rows[:3], ",".join(parts), *rows[4:]]

    _spoil_frf(study, big)
    line = _one_line_error(capsys, "update", study, "-o", tmp_path / "out")
    assert "frf.csv: the FRF of sensor" in line and "1e+300" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study"]


def test_a_tiny_frequency_step_is_refused_at_once(study, tmp_path, capsys):
    text = study.read_text()
    listed = "frequencies = [" + ", ".join(str(f) for f in FREQS) + "]"
    study.write_text(text.replace(listed, "frequencies = { start = 50, stop = 350, step = 1e-9 }"))
    t0 = time.perf_counter()
    line = _one_line_error(capsys, "update", study, "-o", tmp_path / "out")
    assert time.perf_counter() - t0 < 10
    assert "[update] frequencies.step: 1e-09 Hz" in line and "20,000" in line


def test_output_holding_the_inputs_is_refused_before_any_work(study, capsys):
    before = digest(study.parent)
    line = _one_line_error(capsys, "update", study, "-o", study.parent)
    assert "holds the input file" in line
    assert digest(study.parent) == before


def test_resume_into_a_missing_folder_is_refused(study, tmp_path, capsys):
    line = _one_line_error(capsys, "update", study, "-o", tmp_path / "none", "--resume")
    assert "nothing to resume" in line and "does not exist" in line


def test_resume_after_a_changed_input_names_it(study, tmp_path, capsys):
    out = tmp_path / "out"
    assert run_cli(capsys, "update", study, "-o", out)[0] == 0
    _spoil_frf(study, lambda rows: [*rows[:-1], rows[-1].replace(",1,", ",1,", 1) + "0"])
    line = _one_line_error(capsys, "update", study, "-o", out, "--resume")
    assert "cannot resume" in line and "contents of frf.csv" in line


def test_report_refuses_a_folder_mixing_two_runs(study, tmp_path, capsys):
    out = tmp_path / "out"
    assert run_cli(capsys, "update", study, "-o", out)[0] == 0
    (out / "stage2.csv").write_text((out / "stage2.csv").read_text().replace("1", "2", 1))
    line = _one_line_error(capsys, "report", out)
    assert "mixed results: stage2.csv" in line
    assert not (out / "report.html").exists()
    summary = json.loads((out / "update.json").read_text())
    assert "stage2.csv" in summary["sha256"]


def test_a_point_with_unknown_uncertainty_is_checkpointed_and_read_back():
    import math

    from cre.commands.stage1_records import point_from_record, point_record
    from cre.io.results import from_json, to_json
    from cre.update import Stage1Point

    p = Stage1Point(
        100.0,
        {"m": 1e-4 + 2e-4j},
        {"m": complex(math.nan, math.inf)},
        1.0,
        2.0,
        math.nan,
        3,
        4,
        0.1,
        True,
        "ok",
    )
    back = point_from_record(from_json(to_json(point_record(p))))
    assert back.admittance == p.admittance and math.isnan(back.uncertainty["m"].real)
    assert math.isnan(back.uncertainty["m"].imag) and math.isnan(back.noise_floor)
