"""The cre command: help, forward end to end, demo, errors as one line with nothing written."""

import hashlib
import json
import re
import subprocess
import sys

import numpy as np
import pytest
from helpers.cmd_cases import UFF_RTOL

from cre.cli import main
from cre.fem.forward import frequency_response
from cre.fem.model import AcousticModel
from cre.io.csv_pair import read_csv_pair
from cre.io.uff import read_uff
from cre.study import load_study
from cre.study._examples import write_example_study


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    folder = tmp_path_factory.mktemp("example")
    return write_example_study(folder, mesh_size=0.15, order=2, freqs=np.arange(40.0, 401, 20))


def digest(folder):
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(capsys, *argv):
    code, out, err = run(capsys, *argv)
    assert code == 1
    assert err.count("\n") == 1 and err.startswith("cre: error: "), err
    return err


def test_help_everywhere(capsys):
    for argv in ([], ["demo"], ["forward"], ["update"], ["diagnose"], ["report"]):
        with pytest.raises(SystemExit) as exit_:
            main([*argv, "--help"])
        assert exit_.value.code == 0
        out = capsys.readouterr().out
        assert out.startswith("usage: cre")
    result = subprocess.run(
        [sys.executable, "-m", "cre.cli", "--help"], capture_output=True, text=True, check=True
    )
    for command in ("demo", "forward", "update", "diagnose", "report"):
        assert command in result.stdout


def test_forward_end_to_end(capsys, example, tmp_path):
    out_dir = tmp_path / "fw"
    inputs = digest(example.parent)
    code, out, err = run(capsys, "forward", example, "-o", out_dir)
    assert code == 0, err
    assert "model_frf.csv" in out and str(out_dir) in out
    assert digest(example.parent) == inputs  # inputs never modified
    names = {p.name for p in out_dir.iterdir()}
    assert names == {
        "model_frf.csv",
        "model_frf.uff",
        "model_frf.png",
        "sensors.csv",
        "forward.json",
    }
    # The numbers are those of the Python API with the study's nominal materials.
    study = load_study(example)
    measured = study.read_measurements()
    model = AcousticModel(study.mesh, order=study.order, fluid=study.fluid)
    freqs = np.array(study.forward.frequencies)
    api = frequency_response(
        model,
        freqs,
        measured.positions_in(2),
        study.load_cases(),
        study.nominal_admittance(),
        measured.sensors,
    )
    table = read_csv_pair(out_dir / "sensors.csv", out_dir / "model_frf.csv")
    np.testing.assert_array_equal(table.freqs, freqs)
    # The CSV writes repr(float): every digit of the same computation.
    np.testing.assert_array_equal(table.frf, api.values)
    assert table.sensors == measured.sensors and table.references == ("1",)
    uff = read_uff(out_dir / "model_frf.uff")
    np.testing.assert_allclose(uff.frf, api.values, rtol=UFF_RTOL)
    np.testing.assert_allclose(uff.positions, measured.positions, atol=1e-6)
    summary = json.loads((out_dir / "forward.json").read_text())
    assert summary["files"]["plot"] == "model_frf.png" and len(summary["frequencies_hz"]) == 19
    assert (out_dir / "model_frf.png").read_bytes()[:4] == b"\x89PNG"


def forward_only(example, tmp_path):
    """The example study without [update] and [[material]]: all it has is for cre forward."""
    text = example.read_text()
    text = text[: text.index("[[material]]")] + text[text.index("[measurements]") :]
    text = text[: text.index("[update]")] + text[text.index("[forward]") :]
    for name in ("cabin.msh", "frf.uff"):
        text = text.replace(f'"{name}"', f'"{example.parent / name}"')
    study = tmp_path / "forward_only.toml"
    study.write_text(text)
    return study


def test_forward_on_workers_gives_the_serial_numbers(capsys, example, tmp_path):
    study = forward_only(example, tmp_path)
    code, out, err = run(capsys, "forward", study, "-o", tmp_path / "serial")
    assert code == 0, err
    assert "serial" in out
    code, out, err = run(capsys, "forward", study, "-o", tmp_path / "w2", "--workers", 2)
    assert code == 0, err
    assert "2 local processes" in out
    for name in ("model_frf.csv", "model_frf.uff"):
        assert (tmp_path / "w2" / name).read_bytes() == (tmp_path / "serial" / name).read_bytes()


def test_forward_on_a_dask_cluster_gives_the_serial_numbers(
    capsys, example, tmp_path, local_cluster
):
    code, _, err = run(capsys, "forward", example, "-o", tmp_path / "serial")
    assert code == 0, err
    code, out, err = run(
        capsys,
        "forward",
        example,
        "-o",
        tmp_path / "dask",
        "--scheduler",
        local_cluster.scheduler_address,
    )
    assert code == 0, err
    assert "Dask cluster" in out
    for name in ("model_frf.csv", "model_frf.uff"):
        assert (tmp_path / "dask" / name).read_bytes() == (tmp_path / "serial" / name).read_bytes()


def test_second_run_needs_force(capsys, example, tmp_path):
    out_dir = tmp_path / "fw"
    assert run(capsys, "forward", example, "-o", out_dir)[0] == 0
    before = digest(out_dir)
    err = one_line_error(capsys, "forward", example, "-o", out_dir)
    assert "not empty" in err and "--force" in err
    assert digest(out_dir) == before
    assert run(capsys, "forward", example, "-o", out_dir, "--force")[0] == 0


def test_default_folder_from_the_study(capsys, example, tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(
        example.read_text()
        .replace('"cabin.msh"', f'"{example.parent}/cabin.msh"')
        .replace('"frf.uff"', f'"{example.parent}/frf.uff"')
        + '\n[output]\nfolder = "out"\n'
    )
    assert run(capsys, "forward", study)[0] == 0
    assert (tmp_path / "out" / "model_frf.uff").is_file()


def bad_study(example, tmp_path, old, new):
    text = example.read_text()
    assert old in text
    study = tmp_path / "study.toml"
    study.write_text(text.replace(old, new, 1))
    for name in ("cabin.msh", "frf.uff"):
        (tmp_path / name).write_bytes((example.parent / name).read_bytes())
    return study


@pytest.mark.parametrize(
    "old, new, expected",
    [
        ("order = 2", "ordre = 2", "did you mean 'order'?"),
        ('file = "cabin.msh"', 'file = "none.msh"', "none.msh' not found"),
        ('patch = "dashboard"', 'patch = "dash"', "known patches: floor"),
    ],
)
def test_study_errors_write_nothing(capsys, example, tmp_path, old, new, expected):
    study = bad_study(example, tmp_path, old, new)
    before = digest(tmp_path)
    err = one_line_error(capsys, "forward", study, "-o", tmp_path / "out")
    assert expected in err and "study.toml, line" in err
    assert digest(tmp_path) == before and not (tmp_path / "out").exists()


def test_bad_measurement_file_writes_nothing(capsys, example, tmp_path):
    study = bad_study(example, tmp_path, "[fluid]", "[fluid]")
    (tmp_path / "frf.uff").write_bytes(np.random.default_rng(2).bytes(3000))
    before = digest(tmp_path)
    err = one_line_error(capsys, "forward", study, "-o", tmp_path / "out")
    assert "frf.uff: not a Universal File" in err
    assert digest(tmp_path) == before


def test_results_folder_not_writable(capsys, example, tmp_path):
    (tmp_path / "file.txt").write_text("x")
    err = one_line_error(capsys, "forward", example, "-o", tmp_path / "file.txt" / "sub")
    assert "cannot write to results folder" in err
    assert [p.name for p in tmp_path.iterdir()] == ["file.txt"]


def test_debug_shows_the_traceback(example, tmp_path):
    (tmp_path / "x").write_text("")
    with pytest.raises(ValueError, match="not empty"):
        main(["forward", str(example), "-o", str(tmp_path), "--debug"])


def test_demo_quick_tells_the_whole_story(capsys, tmp_path):
    """Hidden headliner: update, diagnosis finds it, revision 2, report."""
    code, out, err = run(capsys, "demo", "--quick", "-o", tmp_path / "demo")
    assert code == 0, err
    folder = tmp_path / "demo"
    diagnosis = json.loads((folder / "rev1-nominal/diagnosis.json").read_text())
    best = diagnosis["candidates"][0]
    assert (best["effect"], best["target"]) == ("absorber", "roof")
    assert best["misfit_after"] < 0.01 * diagnosis["misfit"]["normalized"]
    rev1 = json.loads((folder / "rev1-nominal/update.json").read_text())
    rev2 = json.loads((folder / "rev2-absorber-roof/update.json").read_text())
    assert rev2["misfit"]["updated"]["normalized"] < 0.01 * rev1["misfit"]["updated"]["normalized"]
    html = (folder / "report.html").read_text()
    assert "rev2-absorber-roof" in html and "data:image/png;base64," in html
    # The story's middle: the diagnosis of revision 1, shown in the report of the folder.
    assert "Where it fails, what is missing" in html and "rev1-nominal" in html
    assert "Missing: <b>absorber on roof</b>" in html
    # The walls in a view the reader can turn, drawn by the page itself: no library, no network.
    assert '<canvas id="cre-walls"' in html and "roof: misfit left with a wall law there" in html
    assert not re.search(r'(src|href)\s*=\s*["\']?\s*(https?:|//|file:)', html, re.I)
    assert "import(" not in html and "fetch(" not in html
    assert "report:" in out


def test_demo_forward_steps(tmp_path):
    """The forward part alone: seat absorbing and rigid, FRF files and plot."""
    from cre.commands.demo import FORWARD_STEPS, demo

    demo(tmp_path / "demo", quick=True, steps=FORWARD_STEPS, echo=lambda s: None, progress=False)
    names = {p.name for p in (tmp_path / "demo").iterdir()}
    assert {"frf.png", "sensors.csv", "frf_seat_absorbing.csv", "frf_seat_rigid.uff"} <= names
    absorbing = read_csv_pair(
        tmp_path / "demo/sensors.csv", tmp_path / "demo/frf_seat_absorbing.csv"
    )
    rigid = read_uff(tmp_path / "demo/frf_seat_rigid.uff")
    assert absorbing.sensors[0] == "driver_ear" and absorbing.frf.shape == (31, 1, 9)
    # The seat absorbs: its FRFs differ from the rigid seat's, most at the resonances.
    assert np.max(np.abs(rigid.frf)) > np.max(np.abs(absorbing.frf))


def test_forward_writes_pressure_fields_for_paraview(capsys, example, tmp_path):
    """--fields: the P2 field on the FE mesh, equal to a direct solve at the dofs."""
    import meshio

    from cre.fem.model import AcousticModel
    from cre.io.fields_vtu import pressure_field
    from cre.study import load_study

    code, out, err = run(capsys, "forward", example, "-o", tmp_path / "f", "--fields", "120")
    assert code == 0, err
    vtu = meshio.read(tmp_path / "f" / "pressure_120Hz.vtu")
    assert vtu.cells[0].type == "triangle6"
    study = load_study(example)
    model = AcousticModel(study.mesh, order=study.order, fluid=study.fluid)
    p = pressure_field(model, 120.0, study.load_cases()[0], study.nominal_admittance())
    assert np.allclose(vtu.point_data["load1_re"] + 1j * vtu.point_data["load1_im"], p)
    # Sampling the field at the sensors gives the FRFs written beside it.
    frfs = read_csv_pair(tmp_path / "f" / "sensors.csv", tmp_path / "f" / "model_frf.csv")
    pi = model.sensor_operator(frfs.positions_in(2))
    k = int(np.flatnonzero(np.isclose(frfs.freqs, 120.0))[0])
    # The same solution sampled by Π in two implementations (scipy here, the core
    # in the sweep): only the order of a sum of n ≤ 6 terms (a P2 triangle) may
    # differ, which moves it by at most n·ε·Σ|π_i p_i|.
    n = np.diff(pi.indptr).max()
    bound = n * np.finfo(float).eps * (abs(pi) @ np.abs(p))
    assert np.all(np.abs(pi @ p - frfs.frf[k, 0]) <= bound)


def test_forward_rejects_bad_field_frequencies(capsys, example, tmp_path):
    with pytest.raises(SystemExit):
        main(["forward", str(example), "-o", str(tmp_path / "g"), "--fields", "-5"])
    assert "frequencies must be > 0 Hz" in capsys.readouterr().err
    assert not (tmp_path / "g").exists()
