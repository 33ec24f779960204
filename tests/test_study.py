"""Study files: the example loads; every mistake names file, line and key; nothing changes."""

import hashlib
import shutil

import numpy as np
import pytest

from cre.fem.sources import PatchVelocity
from cre.io.measurements import MeasurementNote
from cre.study import StudyError, load_study
from cre.study._examples import write_example_study

BASE = """\
[mesh]
file = "cabin.msh"
order = 1

[[excitation]]
patch = "dashboard"
reference = 3

[[material]]
name = "headliner"
patches = ["roof"]
models = ["wilson"]
thickness = 0.02

[[material]]
name = "seat"
patches = ["rear_shelf", "rear"]
models = ["two-layer-wilson", "delany-bazley"]
thickness = { rear_shelf = 0.055, rear = 0.06 }
top_thickness = 0.00825
parameters = { top_flow_resistivity = 20000.0 }

[update]
frequencies = [50, 75.5, 100]
r = 0.4
"""


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    folder = tmp_path_factory.mktemp("example")
    return write_example_study(folder, mesh_size=0.15, order=1, freqs=np.arange(40.0, 401, 10))


@pytest.fixture
def case(tmp_path, example):
    """A folder with the example mesh and a function writing a study text into it."""
    shutil.copy(example.parent / "cabin.msh", tmp_path / "cabin.msh")

    def write(text):
        path = tmp_path / "study.toml"
        path.write_text(text)
        return path

    return write


def digest(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}


def fails(path, *patterns):
    """load_study fails with a message matching every pattern; the folder is unchanged."""
    before = digest(path.parent)
    with pytest.raises(StudyError) as info:
        load_study(path)
    message = str(info.value)
    for pattern in patterns:
        assert pattern in message, message
    assert digest(path.parent) == before
    return message


def test_example_study_loads(example):
    study = load_study(example)
    assert study.mesh_file == example.parent / "cabin.msh" and study.order == 1
    assert study.update.frequencies == tuple(np.arange(50.0, 351, 25)) and study.update.r == 0.5
    assert study.references == ("1",)
    assert study.load_cases() == [(PatchVelocity("dashboard", 1.0),)]
    assert [m.name for m in study.materials] == ["headliner", "carpet"]
    assert dict(study.materials[1].thickness) == {"floor": 0.015}
    assert study.output == example.parent / "study-results"
    m = study.read_measurements()
    assert m.frf.shape == (37, 1, 6) and m.references == ("1",)
    csv = load_study(example.parent / "study_csv.toml").read_measurements()
    np.testing.assert_allclose(csv.frf, m.frf, rtol=1e-10)


def test_fields_paths_and_build_ups(case, tmp_path):
    study = load_study(case(BASE.replace('"cabin.msh"', '"./cabin.msh"')))
    assert study.mesh_file.resolve() == tmp_path / "cabin.msh"
    assert study.excitation[0].reference == "3" and study.update.frequencies == (50, 75.5, 100)
    seat = study.materials[1]
    fixed = seat.fixed_parameters("two-layer-wilson", "rear")
    assert fixed["top_thickness"] == 0.00825
    assert fixed["bottom_thickness"] == pytest.approx(0.06 - 0.00825)
    assert seat.parameters["top_flow_resistivity"] == 20000.0
    assert seat.model("delany-bazley", "rear_shelf").fixed == {"thickness": 0.055}
    assert study.fluid.sound_speed == pytest.approx(343.2, abs=0.1)
    a = study.nominal_admittance()["rear"](np.array([100.0]))
    assert a.shape == (1,) and a[0].real > 0


@pytest.mark.parametrize(
    "old, new, expected",
    [
        ('file = "cabin.msh"', 'fiel = "cabin.msh"', ["line 2", "[mesh] fiel", "'file'"]),
        ("[update]", "[updte]", ["line 23", "unknown key", "did you mean 'update'?"]),
        (
            "top_thickness =",
            "top_thicknes =",
            ["line 20", "[material 2] top_thicknes", "did you mean 'top_thickness'?"],
        ),
        (
            "{ top_flow_resistivity",
            "{ top_flow_resistivty",
            [
                "line 21",
                "[material 2] parameters.top_flow_resistivty",
                "did you mean 'top_flow_resistivity'",
            ],
        ),
        ("r = 0.4", "r = 1.4", ["line 25", "[update] r", "outside the allowed range"]),
        ("order = 1", "order = 3", ["line 3", "[mesh] order: must be 1 or 2"]),
        ("[50, 75.5, 100]", "[50, 40]", ["line 24", "strictly increasing"]),
    ],
)
def test_mistakes_name_line_and_key(case, old, new, expected):
    assert old in BASE
    message = fails(case(BASE.replace(old, new, 1)), *expected)
    assert "study.toml, line " in message


def test_missing_mesh_file(case, tmp_path):
    message = fails(case(BASE.replace("cabin.msh", "nope.msh")), "line 2", "[mesh] file")
    assert f"mesh file '{tmp_path / 'nope.msh'}' not found" in message


def test_unknown_patch_lists_the_known_ones(case):
    message = fails(
        case(BASE.replace('"dashboard"', '"dashbord"')),
        "line 6",
        "[excitation 1] patch",
        "did you mean 'dashboard'?",
    )
    assert "known patches: floor, rear, rear_shelf" in message
    fails(case(BASE.replace('["roof"]', '["roof", "seat"]')), "line 11", "unknown patch 'seat'")


def test_unknown_model_lists_the_known_ones(case):
    message = fails(
        case(BASE.replace('["wilson"]', '["wilsn"]')),
        "line 12",
        "unknown admittance model 'wilsn'",
        "did you mean 'wilson'?",
    )
    assert "known models: delany-bazley, delany-bazley-air-gap" in message


def test_build_up_checks(case):
    fails(case(BASE.replace("thickness = 0.02\n", "")), "line 9", "model 'wilson' needs thickness")
    fails(
        case(BASE.replace("top_thickness = 0.00825", "top_thickness = 0.07")),
        "line 20",
        "not less than the thickness 0.055 m of patch 'rear_shelf'",
    )
    fails(
        case(BASE.replace("rear = 0.06 }", "rearr = 0.06 }")),
        "line 19",
        "thickness.rearr",
        "patches lists 'rear': is one of the two misspelt?",
    )
    third = '[[material]]\nname = "x"\npatches = ["roof"]\nmodels = ["miki"]\nthickness = 0.01\n'
    fails(
        case(BASE + third),
        "line 28",
        "[material 3] patches",
        "patch 'roof' is already in material 'headliner'",
    )


def test_fluid_and_measurements_sections(case, example):
    fails(
        case(BASE + "[fluid]\ntemperature = 20\ndensity = 1.2\n"),
        "line 26",
        "[fluid]",
        "either temperature or density",
    )
    study = load_study(case(BASE + "[fluid]\ndensity = 1.2\nsound_speed = 340.0\n"))
    assert (study.fluid.density, study.fluid.sound_speed) == (1.2, 340.0)
    fails(
        case(BASE + '[measurements]\nfile = "frf.uff"\n'),
        "line 27",
        "[measurements] file: measurement file",
        "not found",
    )
    fails(case(BASE + '[measurements]\nsensors = "s.csv"\n'), "line 26", "both sensors and frf")


def test_syntax_error_and_missing_file(case, tmp_path):
    fails(case(BASE.replace("order = 1", "order = = 1")), "not valid TOML", "line 3")
    with pytest.raises(StudyError, match="study file not found"):
        load_study(tmp_path / "missing.toml")


def test_mesh_unit(case, tmp_path):
    metres = load_study(case(BASE))
    mm = tmp_path / "mm.msh"
    from cre.fem.mesh_data import MeshData
    from cre.fem.mesh_io import write_mesh

    m = metres.mesh
    write_mesh(
        MeshData(
            points=m.points * 1000, cells=m.cells, patches=m.patches, volume_name=m.volume_name
        ),
        mm,
        binary=True,
    )
    study = load_study(case(BASE.replace('file = "cabin.msh"', 'file = "mm.msh"\nunit = "mm"')))
    np.testing.assert_allclose(study.mesh.points, m.points, rtol=0, atol=4.5e-16)  # 2 roundings
    fails(
        case(BASE.replace("order = 1", 'order = 1\nunit = "km"')),
        "line 4",
        "[mesh] unit: must be 'm', 'mm', 'cm', 'in', got 'km'",
    )


def test_measurement_units_and_convention(case, example, tmp_path):
    for name in ("sensors.csv", "frf.csv"):
        shutil.copy(example.parent / name, tmp_path / name)
    pair = '[measurements]\nsensors = "sensors.csv"\nfrf = "frf.csv"\n'
    base = BASE.replace("reference = 3", "reference = 1")  # the example's reference
    plain = load_study(case(base + pair)).read_measurements()
    keys = 'convention = "e-jwt"\nlength_unit = "mm"\nfrf_unit = "Pa/(l/s)"\n'
    # FRFs per volume velocity: the patch's source is given as one.
    per_q = base.replace("reference = 1", "reference = 1\nvolume_velocity = 1.0")
    study = load_study(case(per_q + pair + keys))
    assert (
        study.measurements.convention,
        study.measurements.length_unit,
        study.measurements.frf_unit,
    ) == ("e-jwt", "mm", "Pa/(l/s)")
    with pytest.warns(MeasurementNote) as notes:
        data = study.read_measurements()
    assert len(notes) == 3 and "conjugated" in str(notes[2].message)  # and two conversions
    # 1 mm = 1e-3 m, 1 Pa/(l/s) = 1e3 Pa/(m³/s): one rounding each.
    np.testing.assert_allclose(data.positions, plain.positions * 1e-3, rtol=2.3e-16)
    np.testing.assert_allclose(data.frf, np.conj(plain.frf) * 1e3, rtol=2.3e-16)
    assert data.denominators == ("volume_velocity",)
    # Given as a normal velocity, the same FRFs do not fit the source.
    with pytest.raises(
        StudyError,
        match=r"line 5: \[excitation\] 'dashboard' \(reference '1'\) "
        r"is given as velocity, but its FRFs in .* are per volume velocity "
        r"\(Pa/\(m\^3/s\)\): give its volume_velocity",
    ):
        load_study(case(base + pair + keys)).read_measurements()
    for key, value, message in [
        ("convention", '"e+iwt"', "[measurements] convention: must be 'e+jwt' or 'e-jwt'"),
        ("length_unit", '"s"', "[measurements] length_unit: 's' is not a length unit"),
        (
            "frf_unit",
            '"Pa/N"',
            "[measurements] frf_unit: 'Pa/N' is pressure per force; cre "
            "needs pressure per volume velocity",
        ),
    ]:
        fails(case(base + pair + f"{key} = {value}\n"), "line 29", message)


def test_diagnosis_section_defaults_and_overrides(case):
    from cre.diagnosis.settings import Resolution

    assert load_study(case(BASE)).diagnosis.resolution == Resolution()
    study = load_study(
        case(
            BASE + "\n[diagnosis]\nresolution = { temperature_change = 1.5, "
            "position = 0.02 }\ncheck_rounds = 5\n"
        )
    )
    r = study.diagnosis.resolution
    assert (r.temperature_change, r.position, r.loss_factor) == (1.5, 0.02, 1e-3)
    assert study.diagnosis.check_rounds == 5


@pytest.mark.parametrize(
    "section, expected",
    [
        ("resolution = { temperature = 1.0 }", ["line 28", "temperature", "temperature_change"]),
        ("resolution = { position = -0.01 }", ["line 28", "position", "must be ≥ 0"]),
        ("check_rounds = 2.5", ["line 28", "check_rounds", "whole number"]),
        ("check_rounds = 50", ["line 28", "check_rounds", "outside the allowed range"]),
        ("rounds = 2", ["line 28", "[diagnosis] rounds", "check_rounds"]),
    ],
)
def test_diagnosis_section_mistakes(case, section, expected):
    message = fails(case(BASE + f"\n[diagnosis]\n{section}\n"), *expected)
    assert message.count("\n") == 0
