"""Serial, --workers 2 and a Dask cluster write the same files to the bit, on the demo
study (3D, where the Rust core's threaded and sequential kernels sum differently)
and on a reduced-basis update; the workers of a killed run die with it."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from helpers.cmd_cases import digest, numbers, run_cli

from cre.commands.demo import DemoRun
from cre.commands.demo_story import write_study
from cre.io.results import ResultsFolder


@pytest.fixture(scope="module")
def demo_study(tmp_path_factory):
    """The demo's study (3D cabin, P1, seat as a two-layer Wilson build-up)."""
    root = tmp_path_factory.mktemp("demo")
    run = DemoRun(ResultsFolder(root / "demo"), quick=False, echo=lambda s: None)
    write_study(run)
    return run.files["study"]


def _same_files(a, b):
    """Every file of two result folders equal byte for byte, update.json and the
    checkpoints up to their timing (wall-clock seconds)."""
    da, db = digest(a), digest(b)
    assert sorted(da) == sorted(db)
    timed = [k for k in da if k.endswith(".json")]
    assert [k for k in da if da[k] != db[k] and k not in timed] == []
    for k in timed:
        if k != "update.json":
            assert numbers(json.loads((a / k).read_text())) == numbers(
                json.loads((b / k).read_text())
            ), k
    ua, ub = (json.loads((f / "update.json").read_text()) for f in (a, b))
    ua.pop("sha256"), ub.pop("sha256")  # hold the digests compared above
    assert numbers(ua) == numbers(ub)


@pytest.fixture(scope="module")
def serial(demo_study, tmp_path_factory):
    from cre.cli import main

    out = tmp_path_factory.mktemp("serial") / "out"
    assert main(["update", str(demo_study), "-o", str(out)]) == 0
    return out


def test_two_workers_write_the_serial_files(demo_study, serial, tmp_path, capsys):
    code, _, err = run_cli(capsys, "update", demo_study, "-o", tmp_path / "w2", "--workers", 2)
    assert code == 0, err
    _same_files(serial, tmp_path / "w2")


def test_dask_cluster_writes_the_serial_files(demo_study, serial, tmp_path, capsys, local_cluster):
    code, _, err = run_cli(
        capsys,
        "update",
        demo_study,
        "-o",
        tmp_path / "dask",
        "--scheduler",
        local_cluster.scheduler_address,
    )
    assert code == 0, err
    _same_files(serial, tmp_path / "dask")


def test_reduced_update_writes_the_same_files_on_two_workers(demo_study, tmp_path, capsys):
    for name, extra in (("serial", ()), ("w2", ("--workers", 2))):
        code, _, err = run_cli(
            capsys, "update", demo_study, "-o", tmp_path / name, "--reduced", *extra
        )
        assert code == 0, err
    _same_files(tmp_path / "serial", tmp_path / "w2")


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_die_within_seconds_of_a_killed_parent(demo_study, tmp_path):
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "cre.cli",
        "update",
        str(demo_study),
        "-o",
        str(out),
        "--workers",
        "2",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    checkpoints = tmp_path / ".killed.staging" / "checkpoints"
    try:
        # Both workers busy: the first stage-1 points are in.
        while len(list(checkpoints.glob("stage1-*.json"))) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.02)
        children = subprocess.run(
            ["ps", "-o", "pid=", "--ppid", str(proc.pid)], capture_output=True, text=True
        ).stdout.split()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    children = [int(c) for c in children]
    assert len(children) >= 2
    t0 = time.perf_counter()
    while any(_alive(c) for c in children) and time.perf_counter() - t0 < 5.0:
        time.sleep(0.01)
    assert not any(_alive(c) for c in children)
