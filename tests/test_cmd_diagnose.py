"""``cre diagnose`` on workers: serial, --workers 2 and a Dask cluster give the same
diagnosis, on the full-order CRE and on a reduced basis shipped to the workers."""

import json
import warnings

import numpy as np
import pytest

from cre._examples import write_example_study
from cre.cli import main


@pytest.fixture(scope="module")
def hidden_carpet(tmp_path_factory):
    """The example study without its carpet: the data have an absorber on the floor
    that the study does not know about."""
    folder = tmp_path_factory.mktemp("hidden")
    study = write_example_study(folder, mesh_size=0.25, order=1,
                                freqs=np.arange(50.0, 351.0, 25.0))  # fmt: skip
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


def test_dask_cluster_gives_the_serial_diagnosis(serial, hidden_carpet, tmp_path, capsys):
    pytest.importorskip("distributed", reason='needs dask.distributed: pip install '
                        '"dask[distributed]" (in the test extras)')  # fmt: skip
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster:  # fmt: skip
        run(capsys, "diagnose", hidden_carpet, "-o", tmp_path / "dask", "--scheduler",
            cluster.scheduler_address)  # fmt: skip
    timing, data = diagnosis(tmp_path / "dask")
    assert timing["executor"].startswith("Dask cluster")
    assert data == serial[1]


def test_workers_get_the_reduced_basis_and_give_the_serial_numbers(
    hidden_carpet, tmp_path, capsys, monkeypatch
):
    import cre.diagnosis.command

    # Any size is "large": the diagnosis runs on a certified reduced basis, which the
    # workers receive as projected operators (they do not build one of their own).
    monkeypatch.setattr(cre.diagnosis.command, "REDUCED_ABOVE", 0)
    run(capsys, "diagnose", hidden_carpet, "-o", tmp_path / "serial")
    run(capsys, "diagnose", hidden_carpet, "-o", tmp_path / "w2", "--workers", 2)
    (_, serial), (timing, data) = diagnosis(tmp_path / "serial"), diagnosis(tmp_path / "w2")
    assert "Reduced model checked against the full-order CRE" in serial["summary"]
    assert timing["executor"].startswith("2 local processes")
    assert data == serial
