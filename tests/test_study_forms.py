"""Every effect the diagnosis suggests has a study-file form, and it round-trips:
its edits (what ``how_to_add`` prints, what ``cre diagnose --revise`` writes)
applied to a study give the model state of its Python form, to rounding."""

import warnings

import numpy as np
import pytest

from cre.commands.diagnose_study import problem_from_study
from cre.commands.revise import revision_path, write_revision
from cre.diagnosis.effects import BulkDamping, SoundSpeed, SourceGain
from cre.diagnosis.forms import edit_lines, number, sensor_offset_edit, sensor_offset_lines
from cre.diagnosis.leak_effect import Leak
from cre.diagnosis.walls import Absorber, AdmittanceModelFor, SpreadLeak
from cre.fem.geometry import box
from cre.fem.mesh_io import write_mesh
from cre.io.csv_pair import write_csv_pair
from cre.io.measurements import Measurements
from cre.study import StudyError, load_study
from cre.study.revise import revise_text

STUDY = """\
# A box with an absorbing floor: the round trips of the study forms.

[mesh]
file = "box.msh"   # gmsh
order = 1

[fluid]
{fluid}

[[excitation]]
patch = "x0"
normal_velocity = 1.0
reference = "1"

[[excitation]]
patch = "y0"
normal_velocity = [0.0, 0.5]
reference = "2"

[[material]]
name = "floor"
patches = ["z0"]
models = [{models}]
thickness = 0.05
{parameters}

[measurements]
sensors = "sensors.csv"
frf = "frf.csv"

[update]
frequencies = [70.0, 130.0, 190.0]
"""

MIKI = "parameters = { flow_resistivity = 15000.0 }"
PANEL = "parameters = { mass = 2.0, resistance = 300.0, stiffness = 1e5 }"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    path = tmp_path_factory.mktemp("forms")
    write_mesh(box(1.0, 0.8, 0.6, mesh_size=0.2), path / "box.msh")
    rng = np.random.default_rng(5)
    sensors = rng.uniform([0.1, 0.1, 0.1], [0.9, 0.7, 0.5], (6, 3))
    names = tuple(str(i + 1) for i in range(6))
    freqs = np.array([70.0, 130.0, 190.0])
    frf = rng.standard_normal((3, 2, 6)) + 1j * rng.standard_normal((3, 2, 6))
    data = Measurements(freqs, frf, names, sensors, ("1", "2"), sigma=np.full(6, 0.1))
    write_csv_pair(data, path / "sensors.csv", path / "frf.csv")
    return path


def write(
    folder,
    name,
    fluid="temperature = 20.0",
    models='"miki", "delany-bazley"',
    parameters=MIKI,
    extra="",
):
    path = folder / name
    path.write_text(STUDY.format(fluid=fluid, models=models, parameters=parameters) + extra)
    return path


def e2(study_path, state_of=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pb, state, _ = problem_from_study(load_study(study_path), reduced=False)
        if state_of is not None:
            state = state_of(pb, state)
        return pb.evaluate(state).total, pb, state


def revised(path, edits, name):
    out = path.with_name(name)
    out.write_text(revise_text(path.read_text(), edits))
    return out


def python_form(effect, values):
    """The state of the effect's Python form at the values its study form carries."""

    def apply(pb, state):
        located = effect.locate(pb, state)
        new, _ = located.apply(pb, state, located.vector(values))
        return new

    return apply


CASES = [
    (
        "hole",
        lambda: Leak("x1", position=(1.0, 0.43, 0.31), length=2e-3),
        {"area": 3.3e-3},
        "temperature = 20.0",
        MIKI,
    ),
    ("spread leak", lambda: SpreadLeak("y1"), {"area": 2.1e-3}, "temperature = 20.0", MIKI),
    ("bulk damping", BulkDamping, {"loss_factor": 0.0234}, "temperature = 20.0", MIKI),
    # The panel's admittance does not depend on the air, so the temperature's
    # study form (new air everywhere) and its Python form (new air in the cavity)
    # are the same model.
    ("temperature", SoundSpeed, {"temperature_change": 4.5}, "temperature = 20.0", PANEL),
    (
        "temperature, density and speed",
        SoundSpeed,
        {"temperature_change": -3.25},
        "density = 1.2\nsound_speed = 340.0",
        PANEL,
    ),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_study_form_gives_the_python_form(folder, case):
    name, make, values, fluid, parameters = case
    models = '"panel"' if parameters is PANEL else '"miki", "delany-bazley"'
    base = write(
        folder,
        f"{name.replace(' ', '_').replace(',', '')}.toml",
        fluid=fluid,
        models=models,
        parameters=parameters,
    )
    effect = make()
    values = {k: number(v) for k, v in values.items()}
    e_py, _, _ = e2(base, python_form(effect, values))
    e_nominal, _, _ = e2(base)
    study2 = revised(base, effect.study_edits(values), f"{base.stem}-form.toml")
    e_study, _, _ = e2(study2)
    assert abs(e_py - e_nominal) > 1e-5 * e_nominal  # the effect changes the model
    # Same model: e² to rounding (the sums of the assembly, 1e-12 relative).
    assert e_study == pytest.approx(e_py, rel=1e-10)


def test_source_gain_form_is_the_gain_on_every_source_of_its_reference(folder):
    base = write(folder, "gain.toml")
    g = [1.0, 1.0]
    gains = [number(0.93), number(7.5), number(1.12), number(-12.0)]  # |g|, deg per load
    effect = SourceGain(2)
    values = dict(zip([p.name for p in effect.parameters], gains, strict=True))
    edits = effect.study_edits(values)
    study2 = revised(base, edits, "gain-form.toml")
    # The Python form at the gains the form prints (re, im to 7 digits).
    g = [complex(*e["value"]) for e in edits]
    printed = {}
    for k, gk in enumerate(g):
        printed[f"magnitude_{k}"] = abs(gk)
        printed[f"phase_{k}"] = float(np.degrees(np.angle(gk)))
    e_py, _, _ = e2(base, python_form(effect, printed))
    assert e2(study2)[0] == pytest.approx(e_py, rel=1e-10)
    assert load_study(study2).excitation[1].gain == pytest.approx(g[1])


def test_absorber_and_model_forms_give_the_same_walls(folder):
    """An absorber becomes a material (its wall law then less reliable, so its
    e² is that of the same walls in the study's problem); another model of a
    material becomes its first model with the fitted values."""
    base = write(folder, "walls.toml")
    effect = Absorber("z1")
    values = {"flow_resistivity": number(9100.0), "thickness": number(0.032)}
    study2 = revised(base, effect.study_edits(values), "walls-absorber.toml")
    e_study, pb2, state2 = e2(study2)
    _, pb, state = e2(base)
    new, _ = effect.apply(pb, state, effect.vector(values))
    assert np.allclose(state2.admittance, new.admittance, rtol=1e-12, atol=0)
    assert pb2.evaluate(new).total == pytest.approx(e_study, rel=1e-12)
    # Delany–Bazley for the floor, with its values.
    from cre.admittance import get_model

    other = AdmittanceModelFor("floor", {"z0": get_model("delany-bazley").fix(thickness=0.05)})
    values = {"flow_resistivity": number(4000.0)}  # passive from 70 Hz (Delany–Bazley)
    study3 = revised(base, other.study_edits(values), "walls-model.toml")
    assert load_study(study3).materials[0].models == ("delany-bazley", "miki")
    e_study3, _, state3 = e2(study3)
    new3, _ = other.apply(pb, state, other.vector(values))
    assert np.allclose(state3.admittance, new3.admittance, rtol=1e-12, atol=0)
    assert e_study3 == pytest.approx(pb.evaluate(new3).total, rel=1e-10)


def test_sensor_offsets_move_the_sensors(folder):
    base = write(folder, "offsets.toml")
    offset = [0.012, -0.004, 0.0075]
    study2 = revised(base, [sensor_offset_edit("3", offset)], "offsets-form.toml")
    moved = load_study(study2).read_measurements()
    plain = load_study(base).read_measurements()
    assert np.allclose(moved.positions[2] - plain.positions[2], offset, rtol=0, atol=1e-15)
    assert np.array_equal(np.delete(moved.positions, 2, 0), np.delete(plain.positions, 2, 0))
    # Twice adds up; the lines of the form name the table.
    study3 = revised(study2, [sensor_offset_edit("3", offset)], "offsets-twice.toml")
    again = load_study(study3).read_measurements()
    assert np.allclose(again.positions[2] - plain.positions[2], 2 * np.array(offset))
    assert sensor_offset_lines("3", offset).startswith("[sensor_offsets]")
    bad = write(folder, "offsets-bad.toml", extra="\n[sensor_offsets]\nmic9 = [0.0, 0.0, 0.0]\n")
    with pytest.raises(StudyError, match=r"line \d+: \[sensor_offsets\] mic9: no sensor 'mic9'"):
        load_study(bad).read_measurements()


def test_what_how_to_add_prints_can_be_pasted(folder):
    """The lines ``how_to_add`` prints for a table (a hole), pasted at the end of
    the study, are the study form."""
    base = write(folder, "paste.toml")
    effect = Leak("x1", position=(1.0, 0.43, 0.31))
    values = {"area": 3.3e-3}
    text = effect.how_to_add(values)
    lines = text.split("\n# or:")[0]
    assert lines == edit_lines(effect.study_edits(values))
    pasted = base.with_name("paste-pasted.toml")
    pasted.write_text(base.read_text() + "\n" + lines + "\n")
    assert e2(pasted)[0] == pytest.approx(e2(base, python_form(effect, values))[0], rel=1e-10)
    assert "history.add(cre.diagnosis.Leak('x1'" in text


def test_study_keys_are_checked_with_their_line(folder):
    cases = [
        (
            '[[leak]]\npatch = "x1"\nposition = [0.9, 0.4, 0.3]\narea = 1e-3\n',
            r"line \d+: \[leak 1\] position: the position is 0.1 m from patch 'x1'",
        ),
        (
            '[[leak]]\npatch = "z0"\nposition = "spread"\narea = 1e-3\n',
            r"\[leak 1\] position: a leak spread over patch 'z0' cannot share it",
        ),
        (
            '[[leak]]\npatch = "x0"\nposition = "spread"\narea = 1e-3\n',
            r"\[leak 1\] patch: patch 'x0' is driven",
        ),
        (
            '[[leak]]\npatch = "x1"\nposition = "spread"\narea = -1\n',
            r"\[leak 1\] area: must be > 0",
        ),
        ('[[leak]]\npatch = "x9"\nposition = "spread"\narea = 1e-3\n', r"\[leak 1\] patch: .*x9"),
        (
            '[[leak]]\npatch = "x1"\nposition = [1, 2]\narea = 1e-3\n',
            r'position: must be a position \[x, y, z\] in m on the patch or "spread"',
        ),
        ("[revision]\nnumber = 0\n", r"\[revision\] number: must be a whole number >= 1"),
    ]
    for k, (extra, message) in enumerate(cases):
        with pytest.raises(StudyError, match=message):
            load_study(write(folder, f"bad{k}.toml", extra="\n" + extra))
    with pytest.raises(StudyError, match=r"\[fluid\] loss_factor: -0.1 is outside"):
        load_study(write(folder, "bad-eta.toml", fluid="temperature = 20.0\nloss_factor = -0.1"))
    text = STUDY.format(fluid="temperature = 20.0", models='"miki"', parameters=MIKI)
    text = text.replace('reference = "2"', 'reference = "2"\nsource = "uncalibrated"\ngain = 2.0')
    (folder / "bad-gain.toml").write_text(text)
    with pytest.raises(StudyError, match=r"\[excitation 2\] gain: an uncalibrated source's gain"):
        load_study(folder / "bad-gain.toml")


def test_a_revision_keeps_comments_and_never_overwrites(folder):
    base = write(folder, "keep.toml")
    study = load_study(base)
    candidate = {
        "effect": "leak",
        "target": "x1",
        "how_to_add": "",
        "description": "a hole",
        "study_edits": Leak("x1", position=(1.0, 0.4, 0.3)).study_edits({"area": 2e-3}),
    }
    path = write_revision(study, candidate)
    assert path == revision_path(study) == folder / "keep-rev2.toml"
    text = path.read_text()
    assert "# A box with an absorbing floor" in text and 'file = "box.msh"   # gmsh' in text
    rev = load_study(path)
    assert rev.revision.number == 2 and rev.revision.of == "keep.toml"
    assert rev.output == study.output / "rev2-leak-x1"
    assert rev.openings[0].position == (1.0, 0.4, 0.3)
    with pytest.raises(StudyError, match="keep-rev2.toml already exists"):
        write_revision(study, candidate)
    # Revision 3 of revision 2: next to it, its results beside revision 2's.
    path3 = write_revision(
        rev,
        {**candidate, "target": "y1", "study_edits": SpreadLeak("y1").study_edits({"area": 1e-3})},
    )
    assert path3.name == "keep-rev3.toml"
    assert load_study(path3).output == study.output / "rev3-leak-y1"
    assert len(load_study(path3).openings) == 2
