"""``cre update`` and ``cre diagnose`` on data measured with a loudspeaker of unknown gain.

The FRFs are per volt (a CSV pair with frf_unit = "Pa/V"), made on another mesh of
the 2D cabin section (finer, so not the study's own discretization) with the
example's materials and a loudspeaker gain that varies with frequency. The
study declares the source ``uncalibrated``: stage 1 fits its gain at every
frequency, update.json reports the gains and their smooth model, the forward
check compares through the smooth gain, and the diagnosis finds nothing to add.
"""

import json

import numpy as np
import pytest
from helpers.cmd_cases import run_cli

from cre.admittance import get_model
from cre.fem.fluid import Fluid
from cre.fem.forward import frequency_response
from cre.fem.geometry import cabin_2d
from cre.fem.model import AcousticModel
from cre.fem.sources import PointSource
from cre.io.csv_pair import write_csv_pair
from cre.io.measurements import Measurements
from cre.io.uff import read_uff
from cre.study._examples import EXAMPLE_MATERIALS, write_example_study

SOURCE = (0.55, 0.45)
SENSORS = np.array(
    [
        [1.4, 0.6],
        [1.8, 0.9],
        [2.2, 0.4],
        [1.2, 0.3],
        [1.0, 0.85],
        [1.6, 0.35],
        [2.0, 0.7],
        [1.3, 0.95],
    ]
)
FREQS = np.arange(60.0, 241.0, 30.0)
FLUID = Fluid.air(20.0)


def speaker(f):
    s = 1j * f / 80.0
    return 2e-4 * s / (1 + s / 0.8 + s**2) * np.exp(-2j * np.pi * f * 2e-4)


STUDY = """\
[mesh]
file = "cabin.msh"
order = 2

[[excitation]]
point = [{x}, {y}]
source = "uncalibrated"
reference = "1"
name = "loudspeaker"

[[material]]
name = "headliner"
patches = ["roof"]
models = ["wilson"]
thickness = 0.02

[[material]]
name = "carpet"
patches = ["floor"]
models = ["miki"]
thickness = 0.015

[measurements]
sensors = "sensors_v.csv"
frf = "frf_v.csv"
frf_unit = "Pa/V"

[update]
frequencies = {freqs}
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    folder = tmp_path_factory.mktemp("speaker")
    write_example_study(folder, mesh_size=0.1, order=2, freqs=FREQS)  # writes cabin.msh
    truth = AcousticModel(cabin_2d(mesh_size=0.07), order=2, fluid=FLUID)
    adm = {}
    for spec in EXAMPLE_MATERIALS.values():
        m = get_model(spec["model"]).fix(thickness=spec["thickness"])
        adm[spec["patch"]] = lambda f, m=m, p=spec["parameters"]: m.admittance(f, FLUID, **p)
    h = frequency_response(truth, FREQS, SENSORS, PointSource(SOURCE), adm).values
    h = h * speaker(FREQS)[:, None, None]
    rng = np.random.default_rng(4)
    sigma = 0.02 * np.sqrt(np.mean(np.abs(h) ** 2, axis=(0, 1)))
    h = h + sigma * (rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)) / 2**0.5
    positions = np.column_stack([SENSORS, np.zeros(len(SENSORS))])
    names = tuple(str(i + 1) for i in range(len(SENSORS)))
    data = Measurements(FREQS, h, names, positions, ("1",), sigma=sigma, denominators=("voltage",))
    write_csv_pair(data, folder / "sensors_v.csv", folder / "frf_v.csv")
    path = folder / "study_speaker.toml"
    path.write_text(STUDY.format(x=SOURCE[0], y=SOURCE[1], freqs=[float(f) for f in FREQS]))
    return path


def test_update_fits_the_loudspeaker_gain(study, capsys):
    out = study.parent / "upd"
    code, stdout, err = run_cli(capsys, "update", study, "-o", out)
    assert code == 0, err
    summary = json.loads((out / "update.json").read_text())
    gains = summary["source_gains"]["1"]
    g = np.array([complex(*v) for v in gains["gain"]])
    z = np.log(g / speaker(FREQS))
    zr = z.real / np.array(gains["sigma_ln_magnitude"])
    zi = z.imag / np.array(gains["sigma_phase_rad"])
    # 14 values: Σz² below the 99.9 % quantile of χ²(14), 36.1.
    assert np.sum(zr**2 + zi**2) < 36.1, (zr, zi)
    assert (out / "source_gains.csv").is_file()
    # The forward check compares the model with FRFs per volt through the smooth gain,
    # and the updated materials fit them better than the nominal ones.
    fwd = summary["forward_check"]["relative_error"]
    assert fwd["after"] < fwd["before"], fwd
    code, stdout, err = run_cli(capsys, "diagnose", study, "-o", out / "diag")
    assert code == 0, err
    diag = json.loads((out / "diag" / "diagnosis.json").read_text())
    assert diag["misfit"]["normalized"] < 2.0, diag["summary"]


def test_a_point_source_with_frfs_per_velocity_is_refused(study, capsys, tmp_path):
    text = study.read_text().replace('source = "uncalibrated"\n', "")
    bad = study.parent / "study_bad.toml"
    bad.write_text(text)
    code, _, err = run_cli(capsys, "update", bad, "-o", tmp_path / "x")
    assert code == 1
    assert "is given as volume velocity, but its FRFs in" in err and "are per voltage" in err
    assert 'declare the source source = "uncalibrated"' in err


def test_forward_writes_frfs_per_unit_source_and_says_the_gain_is_fitted_elsewhere(
    study, capsys, tmp_path
):
    code, _, err = run_cli(capsys, "forward", study, "-o", tmp_path / "fwd")
    assert code == 0, err
    assert "are per volt and the model's per unit volume velocity" in err
    model = read_uff(tmp_path / "fwd" / "model_frf.uff")
    assert model.denominators == ("volume_velocity",)
