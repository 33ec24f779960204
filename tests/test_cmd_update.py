"""cre update: same numbers as the Python API from UFF and CSV data, resumable after
SIGKILL with identical results, identical serial / --workers 2 / Dask runs, bad input."""

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers.cmd_cases import UFF_RTOL, api_update, digest, numbers, run_cli, small_study

from cre.io.csv_pair import read_csv_pair
from cre.io.uff import read_uff

FREQS = [60, 100, 140, 180, 220, 260, 300]
CHAIN = 3  # chains [60 100 140] [180 220 260] [300]: warm starts inside chains


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    folder = tmp_path_factory.mktemp("example")
    # Two candidate models for the headliner, so that stage 2 compares.
    return small_study(folder, FREQS, models={"wilson": ["wilson", "delany-bazley"]})


@pytest.fixture(scope="module")
def serial(example, tmp_path_factory):
    """The uninterrupted serial run every other run is compared with."""
    out = tmp_path_factory.mktemp("serial") / "out"
    from cre.cli import main

    assert main(["update", str(example), "-o", str(out), "--chain", str(CHAIN)]) == 0
    return out, json.loads((out / "update.json").read_text())


def test_uff_run_matches_the_python_api(serial, example):
    out, update = serial
    api = api_update(example, chain=CHAIN)
    for point, record in zip(api["stage1"].points, update["stage1"], strict=True):
        assert record["frequency"] == point.frequency
        for m, value in point.admittance.items():
            assert complex(*record["admittance"][m]) == value  # bit for bit
        assert record["e2"] == point.e2
    for material, fits in api["fits"].items():
        ranked = update["stage2"][material]["fits"]
        assert [f["label"] for f in ranked] == sorted(fits, key=lambda n: fits[n].aic)
        for f in ranked:
            # Stage 2 runs on the same stage-1 points (bit for bit above), and the
            # JSON keeps every double: the same numbers, not close ones.
            assert f["values"] == fits[f["label"]].values
            assert f["aic"] == fits[f["label"]].aic
    assert len(update["stage2"]["headliner"]["fits"]) == 2
    # The model FRFs in the UFF and the CSV file are the same numbers.
    uff = read_uff(out / "model_frf_after.uff")
    csv = read_csv_pair(out / "sensors.csv", out / "model_frf_after.csv")
    np.testing.assert_allclose(uff.frf, csv.frf, rtol=UFF_RTOL)  # the CSV keeps every digit
    assert uff.sensors == csv.sensors and len(csv.freqs) == len(
        update["forward_check"]["frequencies_hz"]
    )
    assert (
        update["forward_check"]["relative_error"]["after"]
        < (update["forward_check"]["relative_error"]["before"])
    )
    for name in (
        "stage1.csv",
        "stage2.csv",
        "misfit.csv",
        "frf_before_after.png",
        "errors.png",
        "stage2_headliner.png",
        "model_frf_before.uff",
    ):
        assert (out / name).is_file(), name


def test_csv_run_matches_the_python_api(capsys, example, tmp_path):
    study = example.parent / "study_csv.toml"
    inputs = digest(example.parent)
    code, out, err = run_cli(capsys, "update", study, "-o", tmp_path / "csv")
    assert code == 0, err
    assert digest(example.parent) == inputs  # inputs untouched
    update = json.loads((tmp_path / "csv" / "update.json").read_text())
    api = api_update(study, chain=1)
    for point, record in zip(api["stage1"].points, update["stage1"], strict=True):
        for m, value in point.admittance.items():
            assert complex(*record["admittance"][m]) == value
    best = update["stage2"]["carpet"]["fits"][0]
    assert best["values"] == api["fits"]["carpet"]["miki"].values  # same inputs, same numbers


def test_resume_after_sigkill_gives_the_same_numbers(serial, example, tmp_path, capsys):
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "cre.cli",
        "update",
        str(example),
        "-o",
        str(out),
        "--chain",
        str(CHAIN),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    # The run writes into a staging folder beside `out`, which keeps the checkpoints.
    checkpoints = tmp_path / ".killed.staging" / "checkpoints"
    try:
        # Kill in the middle of the first chain: the point after the last checkpoint
        # is warm-started from a checkpoint when resuming.
        while len(list(checkpoints.glob("stage1-*.json"))) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    saved = len(list(checkpoints.glob("stage1-*.json")))
    assert 2 <= saved < len(FREQS) and not out.exists()  # nothing half-written in place
    code, _, err = run_cli(capsys, "update", example, "-o", out, "--chain", CHAIN, "--resume")
    assert code == 0, err
    assert not list(tmp_path.rglob("*.tmp")) and not (tmp_path / ".killed.staging").exists()
    resumed = json.loads((out / "update.json").read_text())
    assert resumed["timing"]["resumed_points"] == saved
    assert numbers(resumed) == numbers(serial[1])


def test_resume_refuses_other_inputs(serial, example, tmp_path, capsys):
    out = tmp_path / "other"
    out.mkdir()
    for p in serial[0].rglob("*"):
        if p.is_file():
            (out / p.relative_to(serial[0])).parent.mkdir(parents=True, exist_ok=True)
            (out / p.relative_to(serial[0])).write_bytes(p.read_bytes())
    before = digest(out)
    code, _, err = run_cli(capsys, "update", example, "-o", out, "--chain", 2, "--resume")
    assert code == 1 and err.count("\n") == 1
    assert "cannot resume" in err and "chain" in err
    assert digest(out) == before


def test_two_workers_give_the_serial_numbers(serial, example, tmp_path, capsys):
    code, _, err = run_cli(
        capsys, "update", example, "-o", tmp_path / "w2", "--chain", CHAIN, "--workers", 2
    )
    assert code == 0, err
    update = json.loads((tmp_path / "w2" / "update.json").read_text())
    assert update["timing"]["executor"].startswith("2 local processes")
    assert numbers(update) == numbers(serial[1])


def test_dask_cluster_gives_the_serial_numbers(serial, example, tmp_path, capsys, local_cluster):
    code, _, err = run_cli(
        capsys,
        "update",
        example,
        "-o",
        tmp_path / "dask",
        "--chain",
        CHAIN,
        "--scheduler",
        local_cluster.scheduler_address,
    )
    assert code == 0, err
    update = json.loads((tmp_path / "dask" / "update.json").read_text())
    assert update["timing"]["executor"].startswith("Dask cluster")
    assert numbers(update) == numbers(serial[1])


def test_bad_inputs_one_line_nothing_written(example, tmp_path, capsys, monkeypatch):
    import cre.commands.executor

    monkeypatch.setattr(cre.commands.executor, "DASK_CONNECT_TIMEOUT", 1)
    no_update = tmp_path / "no_update.toml"
    text = example.read_text()
    text = text[: text.index("[update]")] + text[text.index("[forward]") :]
    for name in ("cabin.msh", "frf.uff"):
        text = text.replace(f'"{name}"', f'"{example.parent / name}"')
    no_update.write_text(text)
    cases = [
        ([no_update], "no [update] section"),
        (
            [example, "--scheduler", "tcp://127.0.0.1:9"],
            "cannot reach the Dask scheduler"
            if importlib.util.find_spec("distributed")
            else "needs Dask distributed",
        ),
    ]
    for argv, expected in cases:
        out = tmp_path / "out"
        code, _, err = run_cli(capsys, "update", *argv, "-o", out)
        assert code == 1 and err.count("\n") == 1 and err.startswith("cre: error: "), err
        assert expected in err
        assert not out.exists()
    with pytest.raises(SystemExit) as exit_:
        run_cli(capsys, "update", example, "--workers", "0")
    assert exit_.value.code == 2
    assert "at least 1" in capsys.readouterr().err
