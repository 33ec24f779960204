"""Results folder: refusal to overwrite, atomic writes, checkpoints, unwritable paths."""

import numpy as np
import pytest

from cre.results import ResultsError, ResultsFolder, from_json, to_json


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
