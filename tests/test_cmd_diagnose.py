"""``cre diagnose`` on workers: serial, --workers 2 and a Dask cluster give the same
diagnosis, on the full-order CRE and on a reduced basis shipped to the workers."""

import json
import warnings

import numpy as np
import pytest

from cre.cli import main
from cre.study._examples import write_example_study


@pytest.fixture(scope="module")
def hidden_carpet(tmp_path_factory):
    """The example study without its carpet: the data have an absorber on the floor
    that the study does not know about."""
    folder = tmp_path_factory.mktemp("hidden")
    study = write_example_study(folder, mesh_size=0.25, order=1, freqs=np.arange(50.0, 351.0, 25.0))
    text = study.read_text()
    start = text.index('[[material]]\nname = "carpet"')
    end = text.index("[measurements]")
    study.write_text(text[:start] + text[end:])
    return study


def run(capsys, *argv):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code == 0, err
    return out


def diagnosis(folder):
    data = json.loads((folder / "diagnosis.json").read_text())
    return data.pop("timing"), data


@pytest.fixture(scope="module")
def serial(hidden_carpet, tmp_path_factory):
    folder = tmp_path_factory.mktemp("serial") / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["diagnose", str(hidden_carpet), "-o", str(folder)]) == 0
    return diagnosis(folder)


def test_serial_diagnosis_finds_the_hidden_carpet(serial):
    timing, data = serial
    assert timing["executor"] == "serial"
    best = data["candidates"][0]
    assert (best["effect"], best["target"]) == ("absorber", "floor")


def test_two_workers_give_the_serial_diagnosis(serial, hidden_carpet, tmp_path, capsys):
    run(capsys, "diagnose", hidden_carpet, "-o", tmp_path / "w2", "--workers", 2)
    timing, data = diagnosis(tmp_path / "w2")
    assert timing["executor"].startswith("2 local processes")
    assert data == serial[1]


def test_dask_cluster_gives_the_serial_diagnosis(
    serial, hidden_carpet, tmp_path, capsys, local_cluster
):
    run(
        capsys,
        "diagnose",
        hidden_carpet,
        "-o",
        tmp_path / "dask",
        "--scheduler",
        local_cluster.scheduler_address,
    )
    timing, data = diagnosis(tmp_path / "dask")
    assert timing["executor"].startswith("Dask cluster")
    assert data == serial[1]


def test_workers_get_the_reduced_basis_and_give_the_serial_numbers(hidden_carpet, tmp_path, capsys):
    # The diagnosis runs on a certified reduced basis, which the workers receive as
    # projected operators (they do not build one of their own).
    run(capsys, "diagnose", hidden_carpet, "-o", tmp_path / "serial", "--reduced")
    run(capsys, "diagnose", hidden_carpet, "-o", tmp_path / "w2", "--workers", 2, "--reduced")
    (_, serial), (timing, data) = diagnosis(tmp_path / "serial"), diagnosis(tmp_path / "w2")
    assert "Reduced model checked against the full-order CRE" in serial["summary"]
    assert timing["executor"].startswith("2 local processes")
    assert data == serial


def test_beside_an_update_the_diagnosis_starts_from_the_updated_materials(
    hidden_carpet, tmp_path, capsys
):
    folder = tmp_path / "results"
    run(capsys, "update", hidden_carpet, "-o", folder)
    update = json.loads((folder / "update.json").read_text())
    run(capsys, "diagnose", hidden_carpet, "-o", folder)
    _, data = diagnosis(folder)
    best_model = update["stage2"]["headliner"]["best"]
    assert data["start"] == {"from": "update.json", "models": {"headliner": best_model}}
    assert data["summary"].startswith("Starting from the updated materials (headliner: wilson")
    # The starting state is the update's final one: the same e² at the same frequencies,
    # with the admittance rebuilt from update.json's stage-2 values (floats round-trip
    # exactly through JSON, the same layout code evaluates them, in the same order).
    from cre.commands.diagnose_study import problem_from_study
    from cre.commands.updated_materials import read_updated_materials
    from cre.study import load_study

    study = load_study(hidden_carpet)
    updated = read_updated_materials(study, folder / "update.json")
    pb, state, _ = problem_from_study(study, start=updated.admittance)
    # The same computation, frequency by frequency (the totals are sums in different
    # orders: numpy's pairwise one and Python's left to right).
    rows = update["misfit"]["updated"]["per_frequency"]
    assert pb.evaluate(state).e2.tolist() == [r["e2"] for r in rows]
    # Fitted with the headliner free again, the missing carpet is found.
    best = data["candidates"][0]
    assert (best["effect"], best["target"]) == ("absorber", "floor")
    # Its own parameters apart from the materials re-fitted with it.
    assert set(best["parameters"]) == {"flow_resistivity", "thickness"}
    assert "headliner.flow_resistivity" in best["materials"]


def test_an_update_of_another_study_is_refused(hidden_carpet, tmp_path, capsys):
    folder = tmp_path / "results"
    run(capsys, "update", hidden_carpet, "-o", folder)
    other = tmp_path / "other.toml"
    other.write_text(
        hidden_carpet.read_text()
        .replace('"cabin.msh"', f'"{hidden_carpet.parent / "cabin.msh"}"')
        .replace('"frf.uff"', f'"{hidden_carpet.parent / "frf.uff"}"')
    )
    before = sorted(p.name for p in folder.iterdir())
    code = main(["diagnose", str(other), "-o", str(folder)])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1
    assert "is the update of" in err and "other.toml" in err
    assert sorted(p.name for p in folder.iterdir()) == before


def test_beside_an_update_on_a_reduced_basis_on_workers(hidden_carpet, tmp_path, capsys):
    # The documented workflow with both commands on a reduced basis: the updated
    # materials' admittances are evaluated one frequency at a time by the certificate.
    folder = tmp_path / "results"
    run(capsys, "update", hidden_carpet, "-o", folder, "--reduced")
    run(capsys, "diagnose", hidden_carpet, "-o", folder, "--reduced", "--workers", 2)
    timing, data = diagnosis(folder)
    assert timing["executor"].startswith("2 local processes")
    assert data["basis"]["reduced"] and data["basis"]["chosen_by"] == "user"
    assert data["start"]["from"] == "update.json"
    assert data["check_rounds"] and data["check_rounds"][-1]["agrees"]
    best = data["candidates"][0]
    assert (best["effect"], best["target"]) == ("absorber", "floor")


def test_the_console_line_gives_the_misfit_and_what_to_add():
    from cre.commands.diagnose import answer_line

    found = {
        "misfit": {"normalized": 1270.0},
        "suggested": 1,
        "candidates": [
            {"effect": "panel", "target": "roof", "misfit_after": 1.3, "label": "panel on roof"},
            {"effect": "absorber", "target": "roof", "misfit_after": 0.71},
        ],
    }
    assert answer_line(found) == (
        "  misfit 1.27e+03 × the noise floor; missing: absorber on roof (→ 0.71 × with it)"
    )
    nothing = {"misfit": {"normalized": 1.1}, "suggested": None, "candidates": []}
    assert "nothing worth adding" in answer_line(nothing)
