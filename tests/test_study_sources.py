"""``[[excitation]]``: vibrating patches, point sources, uncalibrated loudspeakers."""

import shutil

import numpy as np
import pytest

from cre.fem.sources import PatchVelocity, PointSource
from cre.study import StudyError, load_study
from cre.study._examples import write_example_study

HEAD = """\
[mesh]
file = "cabin.msh"
order = 1

"""
TAIL = """
[update]
frequencies = [50, 100]
"""


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    folder = tmp_path_factory.mktemp("example")
    return write_example_study(folder, mesh_size=0.15, order=1, freqs=np.arange(40.0, 401, 10))


@pytest.fixture
def study(tmp_path, example):
    shutil.copy(example.parent / "cabin.msh", tmp_path / "cabin.msh")

    def load(excitation: str):
        path = tmp_path / "study.toml"
        path.write_text(HEAD + excitation + TAIL)
        return load_study(path)

    return load


def test_patch_and_point_sources_make_load_cases(study):
    s = study(
        """
[[excitation]]
patch = "dashboard"
normal_velocity = [0.5, 0.1]
reference = 1

[[excitation]]
point = [1.2, 0.5]
volume_velocity = 2e-3
reference = "front"
name = "Q-source"

[[excitation]]
patch = "roof"
volume_velocity = 1e-3
reference = "front"
"""
    )
    assert s.references == ("1", "front")
    first, second = s.load_cases()
    assert first == (PatchVelocity("dashboard", 0.5 + 0.1j),)
    assert second == (
        PointSource((1.2, 0.5), 2e-3, name="Q-source"),
        PatchVelocity("roof", volume_velocity=1e-3),
    )
    assert [e.denominator for e in s.excitation] == [
        "velocity",
        "volume_velocity",
        "volume_velocity",
    ]
    assert s.free_gains() == [False, False]


def test_an_uncalibrated_source_has_a_free_gain(study):
    s = study(
        """
[[excitation]]
point = [1.2, 0.5]
source = "uncalibrated"
reference = 7
"""
    )
    assert s.free_gains() == [True]
    assert s.excitation[0].denominator == "voltage"
    assert s.load_cases() == [(PointSource((1.2, 0.5), 1.0),)]


@pytest.mark.parametrize(
    "text, match",
    [
        ('patch = "dashboard"\npoint = [1, 0.5]', r"line 5: \[excitation 1\]: give either patch"),
        ("reference = 1", "give either patch"),
        ("point = [1, 0.5, 0.2]", r"point: must be a position \[x, y\] in m"),
        ('point = [1, "a"]', "point: must be a position"),
        ("point = [1, 0.5]\nnormal_velocity = 1", "a point source has a volume_velocity"),
        ('patch = "roof"\nnormal_velocity = 1\nvolume_velocity = 1', "not both"),
        ("point = [1, 0.5]\nvolume_velocity = 0", r"must not be zero \(a source that does not"),
        ('point = [1, 0.5]\nsource = "maybe"', "source: must be one of calibrated, uncalibrated"),
        ("point = [1, 0.5]\nstrength = 1", "unknown key"),
    ],
)
def test_a_bad_excitation_is_named_with_its_line(study, text, match):
    with pytest.raises(StudyError, match=match):
        study("[[excitation]]\n" + text + "\n")


def test_one_reference_has_one_kind_of_frf(study):
    with pytest.raises(StudyError, match="reference '1' are given in different quantities"):
        study(
            """
[[excitation]]
patch = "dashboard"
reference = 1

[[excitation]]
point = [1.2, 0.5]
reference = 1
"""
        )
