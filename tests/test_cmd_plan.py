"""``cre plan``: the files it writes, what they predict, and one line for bad input."""

import csv
import json
import re

import numpy as np
import pytest

from cre.cli import main
from cre.fem.mesh_io import read_mesh
from cre.plan.candidates import read_positions
from cre.plan.cavity import inside, wall_distance
from cre.study._examples import write_example_study


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The 2D example cabin, coarse, with a relative noise model for the plan."""
    folder = tmp_path_factory.mktemp("plan_cmd")
    path = write_example_study(folder, mesh_size=0.15, order=1, freqs=np.arange(40.0, 401, 20))
    path.write_text(path.read_text() + "\n[plan]\nnoise = 0.02\nspacing = 0.1\n")
    return path


@pytest.fixture(scope="module")
def planned(study):
    out = study.parent / "planned"
    assert main(["plan", str(study), "--microphones", "3", "--random", "6", "-o", str(out)]) == 0
    return out


def test_plan_csv_holds_the_positions_in_the_sensor_format(study, planned):
    got = read_positions(planned / "plan.csv", 2)
    assert got.names == ("plan1", "plan2", "plan3") and (got.sigma > 0).all()
    mesh = read_mesh(study.parent / "cabin.msh")
    assert inside(mesh, got.points).all()
    # Grid points in the air at the default clearance from every wall.
    assert wall_distance(mesh, got.points).min() >= 0.1 - 1e-12
    summary = json.loads((planned / "plan.json").read_text())
    assert summary["kind"] == "identification" and len(summary["plan"]) == 3
    assert (planned / "plan.png").stat().st_size > 10_000


def test_the_plan_predicts_narrower_stage1_intervals_than_random_layouts(planned):
    with open(planned / "intervals.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    keys = {"plan_relative_width", "current_relative_width", "random_relative_width"}
    assert keys <= set(rows[0])
    stage1 = [r for r in rows if "stage 1" in r["parameter"]]
    assert len(stage1) == 2  # headliner and carpet
    for r in stage1:
        assert float(r["plan_relative_width"]) < float(r["random_relative_width"])
    stage2 = [r for r in rows if "stage 1" not in r["parameter"]]
    assert {r["parameter"] for r in stage2} >= {"carpet: carpet.flow_resistivity"}


def test_discrimination_writes_the_separations(study, tmp_path):
    out = tmp_path / "disc"
    args = [
        "plan",
        str(study),
        "-n",
        "2",
        "--random",
        "4",
        "-o",
        str(out),
        "--discriminate",
        "absorber:rear_window,panel:rear_window",
    ]
    assert main(args) == 0
    with open(out / "separation.csv", newline="") as fh:
        rows = {r["pair"]: r for r in csv.DictReader(fh)}
    assert set(rows) == {
        "absorber on rear_window | panel on rear_window",
        "panel on rear_window | absorber on rear_window",
        "minimum",
    }
    # The planned microphones add to the measured ones: the separation only grows.
    assert float(rows["minimum"]["plan"]) >= float(rows["minimum"]["kept"])
    assert len(read_positions(out / "plan.csv", 2)) == 2


@pytest.mark.parametrize(
    "extra, message",
    [
        ([], r"how many microphones\? give --microphones N"),
        (["-n", "2", "--keep", "nowhere.csv"], r"nowhere.csv: file not found"),
        (["-n", "500"], r"--microphones 500: only \d+ candidate positions"),
        (
            ["-n", "2", "--discriminate", "absorber:attic,panel:roof"],
            r"the mesh has no patch 'attic'",
        ),
        (["-n", "2", "--discriminate", "absorber:roof"], r"name at least two candidate effects"),
        (["-n", "2", "--target", "stage2", "--model", "biot"], r"--model 'biot' is not a model"),
    ],
)
def test_bad_input_is_one_line(study, tmp_path, capsys, extra, message):
    rc = main(["plan", str(study), "-o", str(tmp_path / "out"), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert err[-1].startswith("cre: error: ") and not err[-1].startswith("cre: internal")
    assert re.search(message, err[-1]), err[-1]
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_keep_adds_to_an_existing_layout(study, tmp_path):
    keep = tmp_path / "existing.csv"
    keep.write_text("sensor,x,y,z\nold1,0.6,0.4,0\nold2,1.8,0.5,0\n")
    out = tmp_path / "kept"
    assert (
        main(["plan", str(study), "-n", "2", "--random", "3", "--keep", str(keep), "-o", str(out)])
        == 0
    )
    new = read_positions(out / "plan.csv", 2)
    assert len(new) == 2
    assert json.loads((out / "plan.json").read_text())["kept"] == ["old1", "old2"]
    old = np.array([[0.6, 0.4], [1.8, 0.5]])
    assert np.linalg.norm(new.points[:, None] - old[None], axis=-1).min() > 1e-9


def test_a_kept_position_outside_the_cavity_is_one_line(study, tmp_path, capsys):
    keep = tmp_path / "existing.csv"
    keep.write_text("sensor,x,y,z\nold1,0.6,0.4,0\nfar,9.0,0.5,0\n")
    rc = main(["plan", str(study), "-n", "2", "--keep", str(keep), "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and err[-1].startswith("cre: error: ") and "'far'" in err[-1], err[-1]
