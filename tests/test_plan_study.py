"""The [plan] table of a study file: read, and every mistake named by file, line and key."""

import shutil

import numpy as np
import pytest

from cre.study import StudyError, load_study
from cre.study._examples import write_example_study
from cre.study.plan import DEFAULT_CLEARANCE, DEFAULT_SPACING, Exclusion

BASE = """\
[mesh]
file = "cabin.msh"
order = 1

[[excitation]]
patch = "dashboard"

[update]
frequencies = [50, 100]
"""


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    folder = tmp_path_factory.mktemp("example")
    return write_example_study(folder, mesh_size=0.15, order=1, freqs=np.arange(40.0, 401, 10))


@pytest.fixture
def write(tmp_path, example):
    shutil.copy(example.parent / "cabin.msh", tmp_path / "cabin.msh")

    def write(text):
        path = tmp_path / "study.toml"
        path.write_text(BASE + text)
        return path

    return write


def test_defaults_without_a_plan_table(write):
    plan = load_study(write("")).plan
    assert (plan.spacing, plan.clearance) == (DEFAULT_SPACING, DEFAULT_CLEARANCE)
    assert plan.exclude == () and plan.noise is None and plan.candidates is None


def test_a_full_plan_table(write, tmp_path):
    (tmp_path / "feasible.csv").write_text("sensor,x,y,z\na,0.5,0.5,0\n")
    plan = load_study(
        write("""
[plan]
spacing = 0.05
clearance = 0.08
candidates = "feasible.csv"
length_unit = "mm"
exclude = [{ box = [[0.5, 0.8], [0.2, 0.3]] }, { patches = ["roof"], distance = 0.1 }]
noise = 0.02
frequencies = { start = 50, stop = 150, step = 50 }
microphones = 4
""")
    ).plan
    assert plan.spacing == 0.05 and plan.clearance == 0.08 and plan.noise == 0.02
    assert plan.candidates == tmp_path / "feasible.csv" and plan.length_unit == "mm"
    assert plan.exclude == (
        Exclusion(box=((0.2, 0.3), (0.5, 0.8))),
        Exclusion(patches=("roof",), distance=0.1),
    )
    assert plan.frequencies == (50.0, 100.0, 150.0) and plan.microphones == 4


@pytest.mark.parametrize(
    "text, message",
    [
        ("spacing = -1", r"line 12: \[plan\] spacing: must be > 0 m"),
        ("spcing = 0.1", r"line 12: \[plan\] spcing: unknown key; did you mean 'spacing'"),
        ("noise = 0.01\nsigma = 0.1", r"\[plan\] sigma: give noise \(relative\) or sigma"),
        ("noise = 2", r"\[plan\] noise: is a fraction of the FRF's level"),
        (
            "exclude = [{ patches = ['rooof'], distance = 0.1 }]",
            r"\[plan\] exclude: entry 1: the mesh has no patch 'rooof'",
        ),
        (
            "exclude = [{ box = [[0, 0, 0], [1, 1, 1]] }]",
            r"entry 1: box must be two corners \[\[x0, y0\], \[x1, y1\]\] in m",
        ),
        ("exclude = [{ patches = ['roof'] }]", r"\[plan\] exclude: missing key 'distance'"),
        ("exclude = [{ box = [[0, 0], [1, 1]], patches = ['roof'] }]", r"entry 1: give either box"),
        ("candidates = 'nowhere.csv'", r"candidate positions file .*nowhere.csv' not found"),
        ("length_unit = 'mm'", r"length_unit: only goes with candidates"),
        ("microphones = 0", r"microphones: must be a whole number >= 1"),
    ],
)
def test_mistakes_name_the_line_and_key(write, text, message):
    with pytest.raises(StudyError, match=message) as err:
        load_study(write("\n[plan]\n" + text + "\n"))
    assert "study.toml" in str(err.value) and "\n" not in str(err.value)
