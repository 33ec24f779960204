"""Results folder: refusal to overwrite, atomic writes, checkpoints, unwritable paths."""

import numpy as np
import pytest

from cre.io.results import FILE_MODE, ResultsError, ResultsFolder, from_json, to_json


def test_new_folder_and_atomic_files(tmp_path):
    folder = ResultsFolder(tmp_path / "a" / "b")
    path = folder.write_json("update.json", {"misfit": np.float64(0.25), "x": np.arange(3)})
    assert from_json(path.read_text()) == {"misfit": 0.25, "x": [0, 1, 2]}
    folder.write_csv("table.csv", ["f", "e"], [(50.0, 0.1), (75.0, 0.2)])
    assert (tmp_path / "a/b/table.csv").read_text() == "f,e\n50.0,0.1\n75.0,0.2\n"
    assert sorted(p.name for p in (tmp_path / "a/b").iterdir()) == ["table.csv", "update.json"]


def test_non_empty_folder_needs_force(tmp_path):
    (tmp_path / "old.json").write_text("{}")
    with pytest.raises(ResultsError, match=r"not empty .*--force .*another folder with -o"):
        ResultsFolder(tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == ["old.json"]
    ResultsFolder(tmp_path, force=True).write_text("old.json", "new")
    assert (tmp_path / "old.json").read_text() == "new"


def test_folder_under_a_regular_file_is_not_writable(tmp_path):
    # chmod does not stop root: a path below a regular file cannot be created by anyone.
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(ResultsError, match=r"cannot write to results folder .*file.txt/sub"):
        ResultsFolder(tmp_path / "file.txt" / "sub")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]
    assert (tmp_path / "file.txt").read_text() == "x"


def test_folder_that_is_a_file(tmp_path):
    (tmp_path / "out").write_text("x")
    with pytest.raises(ResultsError, match="is a file, not a folder"):
        ResultsFolder(tmp_path / "out", force=True)


def test_failed_write_leaves_old_file_and_no_temporary(tmp_path):
    folder = ResultsFolder(tmp_path)
    folder.write_text("a.txt", "old")
    with pytest.raises(RuntimeError), folder.atomic("a.txt") as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed")
    assert (tmp_path / "a.txt").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]
    with pytest.raises(TypeError):
        folder.write_json("b.json", {"x": object()})
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_inputs_are_protected(tmp_path):
    study = tmp_path / "study.toml"
    study.write_text("[mesh]")
    folder = ResultsFolder(tmp_path, force=True, protected=[study])
    with pytest.raises(ResultsError, match="refusing to overwrite the input file"):
        folder.write_text("study.toml", "oops")
    assert study.read_text() == "[mesh]"


def test_checkpoints_round_trip_exactly(tmp_path):
    folder = ResultsFolder(tmp_path / "run")
    value = {"frequency": 125.0, "a": np.array([1 / 3 + 2j / 7, -1e-300j]), "n": np.int64(3)}
    folder.save_checkpoint("stage1-f0125.0", value)
    folder.save_checkpoint("stage1-f0150.0", {"frequency": 150.0})
    folder.save_checkpoint("stage2-seat", {"x": [0.1]})
    loaded = folder.load_checkpoints("stage1-")
    assert list(loaded) == ["stage1-f0125.0", "stage1-f0150.0"]
    assert loaded["stage1-f0125.0"]["a"] == [1 / 3 + 2j / 7, -1e-300j]
    assert loaded["stage1-f0125.0"]["n"] == 3
    assert folder.has_checkpoint("stage2-seat") and not folder.has_checkpoint("stage2-x")
    with pytest.raises(ValueError, match="checkpoint key '../x'"):
        folder.save_checkpoint("../x", {})


def test_resume_keeps_checkpoints_and_force_drops_them(tmp_path):
    ResultsFolder(tmp_path).save_checkpoint("f1", {"x": 1})
    assert list(ResultsFolder(tmp_path, resume=True).load_checkpoints()) == ["f1"]
    assert ResultsFolder(tmp_path, force=True).load_checkpoints() == {}


def test_json_refuses_nan():
    with pytest.raises(ValueError):
        to_json({"x": float("nan")})


def test_staged_folder_replaces_the_old_one_only_when_published(tmp_path):
    final = tmp_path / "out"
    with ResultsFolder(final) as first:
        first.write_text("a.csv", "old")
    folder = ResultsFolder(final, force=True, staged=True)
    folder.write_text("b.csv", "new")
    # Until published the old results stay, whole, and nothing new is visible.
    assert [p.name for p in final.iterdir()] == ["a.csv"]
    assert folder.publish() == final
    assert [p.name for p in final.iterdir()] == ["b.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging, no lock


def test_staged_results_files_have_the_umask_mode(tmp_path):
    with ResultsFolder(tmp_path / "out", staged=True) as folder:
        folder.write_text("a.csv", "x")
        with folder.atomic("b.uff") as tmp:
            tmp.write_text("y")
    for name in ("a.csv", "b.uff"):
        assert (tmp_path / "out" / name).stat().st_mode & 0o777 == FILE_MODE


def test_a_second_run_into_a_locked_folder_fails_at_once_naming_the_first(tmp_path):
    import subprocess
    import sys

    final = tmp_path / "out"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from cre.io.results import ResultsFolder; "
            f"f = ResultsFolder({str(final)!r}, staged=True); print('held', flush=True); "
            "time.sleep(30)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(ResultsError, match=rf"being written by another run \(pid {holder.pid}"):
            ResultsFolder(final, force=True, staged=True)
    finally:
        holder.kill()
        holder.wait()
    # The kernel released the killed holder's lock: the folder is free again.
    ResultsFolder(final, force=True, staged=True).publish()


def test_an_interrupted_staging_folder_is_resumed_and_cleaned(tmp_path):
    final = tmp_path / "out"
    folder = ResultsFolder(final, staged=True)
    folder.save_checkpoint("f1", {"x": 1})
    folder.write_text("half.csv", "x")
    (folder.path / "checkpoints" / ".f2.json.abc.tmp").write_text("{")
    (folder.path / ".stage1.csv.xyz.tmp").write_text("1,")
    folder.close()  # killed: the staging folder keeps its checkpoints
    with pytest.raises(ResultsError, match="interrupted run left its checkpoints.*--resume"):
        ResultsFolder(final, staged=True)
    resumed = ResultsFolder(final, resume=True, staged=True)
    assert list(resumed.load_checkpoints()) == ["f1"]
    assert sorted(p.name for p in resumed.path.rglob("*")) == ["checkpoints", "f1.json"]
    resumed.publish()
    assert not list(tmp_path.rglob("*.tmp"))


def test_a_failed_run_beside_kept_results_leaves_no_staging_behind(tmp_path):
    """A run that adds to a folder (``keep``, as ``cre diagnose`` beside an update)
    starts with that folder's checkpoints; when it fails they are not its own, so
    nothing is left to resume and the next run starts without being refused."""
    final = tmp_path / "out"
    with ResultsFolder(final, staged=True) as update:
        update.save_checkpoint("f1", {"x": 1})
        update.write_text("update.json", "{}")
    with pytest.raises(RuntimeError):
        with ResultsFolder(final, staged=True, keep=True) as folder:
            folder.write_text("diagnosis.json", "{")
            raise RuntimeError("the diagnosis failed")
    assert not (tmp_path / ".out.staging").exists()
    assert sorted(p.name for p in final.rglob("*")) == ["checkpoints", "f1.json", "update.json"]
    with ResultsFolder(final, staged=True, keep=True) as again:
        again.write_text("diagnosis.json", "{}")
    assert (final / "diagnosis.json").read_text() == "{}"
    # A checkpoint of the failed run's own is kept for --resume.
    folder = ResultsFolder(final, staged=True, keep=True)
    folder.save_checkpoint("f2", {"x": 2})
    folder.close()
    with pytest.raises(ResultsError, match="interrupted run left its checkpoints"):
        ResultsFolder(final, staged=True, keep=True)


def test_resume_needs_something_to_resume(tmp_path):
    with pytest.raises(ResultsError, match="nothing to resume in .*does not exist"):
        ResultsFolder(tmp_path / "missing", resume=True, staged=True)
    assert list(tmp_path.iterdir()) == []


def test_a_staged_run_refuses_a_folder_holding_its_inputs(tmp_path):
    study = tmp_path / "study.toml"
    study.write_text("[mesh]")
    with pytest.raises(ResultsError, match="holds the input file .*study.toml"):
        ResultsFolder(tmp_path, force=True, protected=[study], staged=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.toml"]


def test_a_damaged_checkpoint_is_named(tmp_path):
    folder = ResultsFolder(tmp_path / "run")
    folder.save_checkpoint("f1", {"x": 1})
    (folder.path / "checkpoints" / "f1.json").write_text('{"x": ')
    with pytest.raises(ResultsError, match=r"f1.json: damaged checkpoint .*delete it"):
        folder.load_checkpoints()


def test_unknown_values_are_empty_cells(tmp_path):
    folder = ResultsFolder(tmp_path)
    folder.write_csv("t.csv", ["f", "noise"], [(50.0, float("nan")), (60.0, np.float64(0.5))])
    assert (tmp_path / "t.csv").read_text() == "f,noise\n50.0,\n60.0,0.5\n"
