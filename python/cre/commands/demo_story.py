"""The full ``cre demo``: a cabin whose measurements hide an effect the model
lacks, found and added, with the error falling across revisions.

Steps (each a function of :class:`cre.commands.demo_run.DemoRun`):

1. :func:`write_study` — the built-in 3D cabin with its driver's seat as the
   user's model (``study.toml``: the seat as a two-layer Wilson build-up at the
   paper's initial guess), and synthetic measurements (CSV pair with noise
   levels) from a reference cabin whose seat has the paper's Table 3
   properties *and* whose roof carries a headliner the model does not know;
2. :func:`update_revision` — ``cre update`` of the study (revision 1);
3. :func:`diagnose_revision` — ``cre diagnose``: where it fails, what is missing;
4. :func:`add_suggestion` — the suggested effect written into revision 2 of the
   study (``study-rev2.toml``, as ``cre diagnose --revise`` writes it), and
   ``cre update`` again (revision 2);
5. :func:`write_report` — the HTML report of the whole folder.
"""

from __future__ import annotations

import json

import numpy as np

from cre.admittance import (
    BACKREST_THICKNESS,
    CUSHION_THICKNESS,
    SEAT_TOP_THICKNESS,
    get_model,
    seat_model,
)
from cre.commands.demo_run import DemoRun
from cre.commands.diagnose import diagnose
from cre.commands.report import report
from cre.commands.revise import revision_path, write_revision
from cre.commands.update import UpdateOptions, update
from cre.commands.updated_materials import read_updated_materials
from cre.fem.forward import frequency_response
from cre.fem.geometry import cabin_3d, cabin_3d_microphones, driver_ear
from cre.fem.mesh_io import write_mesh
from cre.fem.model import AcousticModel
from cre.io.csv_pair import write_csv_pair
from cre.io.measurements import Measurements
from cre.study import load_study

#: The reference seat (paper Table 3, "measured") and the hidden headliner.
SEAT_TRUTH = {
    "top_porosity": 0.98,
    "top_tortuosity": 1.16,
    "top_flow_resistivity": 7282.0,
    "top_shape_factor": 1.0,
    "bottom_porosity": 0.98,
    "bottom_tortuosity": 1.28,
    "bottom_flow_resistivity": 9053.0,
    "bottom_shape_factor": 1.0,
}
HIDDEN = {
    "patch": "roof",
    "model": "miki",
    "thickness": 0.025,
    "parameters": {"flow_resistivity": 12000.0},
}
NOISE = 0.01
#: (mesh size m, element order, updating step Hz) of the full and quick demo.
STORY_SETTINGS = {False: (0.22, 1, 50.0), True: (0.3, 1, 100.0)}

#: The demo's study file, to be formatted with the mesh order, the seat's
#: thicknesses (m) and the updating step (Hz).
STUDY_TEMPLATE = """\
# The user's model of the demo cabin: the driver's seat as a two-layer foam
# build-up at the paper's initial guess; everything else rigid.

[mesh]
file = "cabin.msh"
order = {order}

[fluid]
temperature = 20.0

[[excitation]]
patch = "dashboard"
normal_velocity = 1.0
reference = "1"

[[material]]
name = "seat"
patches = ["seat_cushion", "seat_backrest"]
models = ["two-layer-wilson"]
thickness = {{ seat_cushion = {cushion}, seat_backrest = {backrest} }}
top_thickness = {top}
parameters = {{ top_porosity = 1.0, top_tortuosity = 1.0, top_flow_resistivity = 10000.0, \
top_shape_factor = 1.0, bottom_porosity = 1.0, bottom_tortuosity = 1.0, \
bottom_flow_resistivity = 10000.0, bottom_shape_factor = 1.0 }}

[measurements]
sensors = "sensors.csv"
frf = "frf.csv"

[update]
frequencies = {{ start = {start:g}, stop = {stop:g}, step = {step:g} }}
r = 0.5
"""


def write_study(run: DemoRun) -> None:
    """Mesh, synthetic measurements and ``study.toml`` in ``<folder>/study``."""
    mesh_size, order, step = STORY_SETTINGS[run.quick]
    folder = run.folder.path / "study"
    folder.mkdir(parents=True, exist_ok=True)
    mesh = cabin_3d(mesh_size=mesh_size)
    write_mesh(mesh, folder / "cabin.msh")
    model = AcousticModel(mesh, order=order)
    fluid = model.fluid
    seats = {
        "seat_cushion": seat_model(CUSHION_THICKNESS),
        "seat_backrest": seat_model(BACKREST_THICKNESS),
    }
    truth = {p: (lambda f, m=m: m.admittance(f, fluid, **SEAT_TRUTH)) for p, m in seats.items()}
    hidden = get_model(HIDDEN["model"]).fix(thickness=HIDDEN["thickness"])
    truth[HIDDEN["patch"]] = lambda f: hidden.admittance(f, fluid, **HIDDEN["parameters"])
    sensors = np.vstack([cabin_3d_microphones(11, seed=3), driver_ear()])
    names = [str(i + 1) for i in range(len(sensors))]
    freqs = np.arange(50.0, 350.0 + step / 2, step)
    h = frequency_response(model, freqs, sensors, {"dashboard": 1.0}, truth, names).values
    rng = np.random.default_rng(7)
    sigma = NOISE * np.sqrt(np.mean(np.abs(h) ** 2, axis=(0, 1)))
    noisy = h + sigma * (
        rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)
    ) / np.sqrt(2)
    data = Measurements(
        freqs,
        noisy,
        tuple(names),
        sensors,
        ("1",),
        sigma=sigma,
        source="cre demo (synthetic, hidden headliner)",
    )
    write_csv_pair(data, folder / "sensors.csv", folder / "frf.csv")
    text = STUDY_TEMPLATE.format(
        order=order,
        cushion=CUSHION_THICKNESS,
        backrest=BACKREST_THICKNESS,
        top=SEAT_TOP_THICKNESS,
        start=freqs[0],
        stop=freqs[-1],
        step=step,
    )
    (folder / "study.toml").write_text(text, encoding="utf-8")
    (folder / "truth.json").write_text(
        json.dumps({"seat": SEAT_TRUTH, "hidden": HIDDEN, "noise": NOISE}, indent=2)
    )
    run.files["study"] = folder / "study.toml"
    run.echo(
        f"wrote the demo study ({model.n_dofs} unknowns, {len(freqs)} updating frequencies, "
        f"{len(names)} microphones): {folder / 'study.toml'}"
    )


def _update(run: DemoRun, study, name: str) -> dict:
    out = run.folder.path / name
    options = UpdateOptions(output=out, progress=run.progress, force=run.force)
    data = update(study, options, echo=lambda s: None)
    run.files[f"update ({name})"] = out / "update.json"
    return data


def update_revision(run: DemoRun) -> None:
    """``cre update`` of the user's model: revision 1."""
    _update(run, run.files["study"], "rev1-nominal")
    run.echo("revision 1 (the user's model) updated")


def diagnose_revision(run: DemoRun) -> None:
    """``cre diagnose`` beside revision 1."""
    out = run.folder.path / "rev1-nominal"
    data = diagnose(run.files["study"], output=out, progress=None, force=run.force)
    run.files["diagnosis"] = out / "diagnosis.json"
    best = data["candidates"][0] if data["candidates"] else None
    if best is None:
        run.echo("diagnosis: the model explains the data to the noise; nothing to add")
    else:
        run.echo(
            f"diagnosis: missing {best['effect']} on {best['target']} "
            f"(misfit {data['misfit']['normalized']:.3g} -> {best['misfit_after']:.3g} "
            "x the noise floor)"
        )


def add_suggestion(run: DemoRun) -> None:
    """Write the suggested effect into revision 2 of the study (as ``cre diagnose
    --revise`` does, with the update's material values) and update it again."""
    data = json.loads(run.files["diagnosis"].read_text())
    if data.get("suggested") is None:
        return
    best = data["candidates"][data["suggested"]]
    study = load_study(run.files["study"])
    updated = read_updated_materials(study, run.files["diagnosis"].parent / "update.json")
    if run.force:  # the demo's own file from an earlier run
        revision_path(study).unlink(missing_ok=True)
    path = write_revision(study, best, updated)
    run.files["revised study"] = path
    name = f"rev2-{best['effect']}-{best['target']}"
    _update(run, path, name)
    run.echo(f"revision 2 ({best['effect']} on {best['target']}) updated")


def write_report(run: DemoRun) -> None:
    """The HTML report of every revision."""
    run.files["report"] = report(run.folder.path)
    run.echo(f"report: {run.files['report']}")


STORY_STEPS = [write_study, update_revision, diagnose_revision, add_suggestion, write_report]
