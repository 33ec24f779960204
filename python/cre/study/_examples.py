"""A small complete example study, written to a folder: for tests and documentation.

The case is the 2D cabin section (:func:`cre.fem.geometry.cabin_2d`) driven by
the dashboard, with a headliner on the roof and a carpet on the floor whose
"true" parameters are known. Its "measurements" are the forward model's FRFs
with those materials plus complex Gaussian noise, written both as a Universal
File (datasets 15 and 58) and as a CSV pair, so that every reader and the
``cre`` command can be tried on data whose answer is known.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from cre.admittance import get_model
from cre.fem.fluid import Fluid
from cre.fem.forward import frequency_response
from cre.fem.geometry import cabin_2d
from cre.fem.mesh_io import write_mesh
from cre.fem.model import AcousticModel
from cre.io.csv_pair import write_csv_pair
from cre.io.measurements import Measurements
from cre.io.results import to_json
from cre.io.uff import write_uff

#: Microphones in the 2D section (x, height), m, at least 0.1 m from every wall.
EXAMPLE_SENSORS = ((0.6, 0.5), (1.0, 0.85), (1.4, 0.6), (1.8, 0.9), (2.2, 0.4), (1.2, 0.3))

#: The hidden truth: per material, its patch, model, thickness (m) and parameters.
EXAMPLE_MATERIALS = {
    "headliner": {
        "patch": "roof",
        "model": "wilson",
        "thickness": 0.02,
        "parameters": {"flow_resistivity": 15000.0, "porosity": 0.97},
    },
    "carpet": {
        "patch": "floor",
        "model": "miki",
        "thickness": 0.015,
        "parameters": {"flow_resistivity": 25000.0},
    },
}

_STUDY = """\
# Example study written by cre.study._examples.write_example_study: the 2D cabin
# section with a headliner (roof) and a carpet (floor) of known parameters.

[mesh]
file = "cabin.msh"
order = {order}

[fluid]
temperature = 20.0

[[excitation]]
patch = "dashboard"
normal_velocity = 1.0
reference = 1

{materials}
[measurements]
{measurements}

[update]
frequencies = {{ start = 50, stop = 350, step = 25 }}
r = 0.5

[forward]
frequencies = {{ start = {fmin:g}, stop = {fmax:g}, step = {fstep:g} }}
"""

_MATERIAL = """\
[[material]]
name = "{name}"
patches = ["{patch}"]
models = ["{model}"]
thickness = {thickness}
"""


def example_measurements(
    model: AcousticModel,
    freqs: np.ndarray,
    materials: Mapping[str, Mapping] = EXAMPLE_MATERIALS,
    sensors: Sequence[Sequence[float]] = EXAMPLE_SENSORS,
    noise: float = 0.02,
    seed: int = 0,
    fluid: Fluid | None = None,
) -> Measurements:
    """Synthetic measurements: forward FRFs with the given materials plus noise.

    Parameters
    ----------
    model : AcousticModel
        The cavity (2D cabin section).
    freqs : ndarray
        Measured frequencies, Hz.
    materials : mapping
        Per material: ``patch``, ``model`` (registry name), ``thickness`` (m)
        and ``parameters`` (the truth).
    sensors : sequence of positions
        Microphone positions, m.
    noise : float
        Noise standard deviation relative to the RMS magnitude of each
        sensor's FRF (complex Gaussian, seeded); also written as ``sigma``.
    seed : int
        Seed of the noise.
    fluid : Fluid, optional
        Fluid of the admittance models (default: the model's).
    """
    fluid = fluid or model.fluid
    admittance = {}
    for spec in materials.values():
        law = get_model(spec["model"]).fix(thickness=spec["thickness"])
        params = dict(spec["parameters"])
        admittance[spec["patch"]] = lambda f, m=law, p=params: m.admittance(f, fluid=fluid, **p)
    names = [str(i + 1) for i in range(len(sensors))]
    positions = np.asarray(sensors, dtype=float)
    h = frequency_response(model, freqs, positions, {"dashboard": 1.0}, admittance, names)
    rng = np.random.default_rng(seed)
    sigma = noise * np.sqrt(np.mean(np.abs(h.values) ** 2, axis=(0, 1)))
    shape = h.values.shape
    noisy = h.values + sigma * (rng.normal(size=shape) + 1j * rng.normal(size=shape)) / np.sqrt(2)
    full = np.zeros((len(names), 3))
    full[:, : positions.shape[1]] = positions
    return Measurements(
        h.freqs,
        noisy,
        tuple(names),
        full,
        ("1",),
        sigma=sigma if noise > 0 else None,
        source="cre.study._examples (synthetic)",
    )


def write_example_study(
    folder: str | Path,
    *,
    mesh_size: float = 0.1,
    order: int = 2,
    freqs: Sequence[float] | np.ndarray | None = None,
    noise: float = 0.02,
    seed: int = 0,
) -> Path:
    """Write the example study into ``folder`` (created if needed).

    Files: ``cabin.msh`` (2D cabin section), ``frf.uff`` (datasets 15 + 58),
    ``sensors.csv`` + ``frf.csv`` (the same data), ``study.toml`` (reads the
    UFF), ``study_csv.toml`` (reads the CSV pair) and ``truth.json`` (the
    materials that made the data).

    Parameters
    ----------
    folder : str or Path
        Where to write.
    mesh_size : float
        Element size of the mesh, m.
    order : int
        Finite-element order written in the study (the data are computed with it).
    freqs : array_like, optional
        Measured frequencies, Hz (default 40 to 400 Hz in 5 Hz steps).
    noise, seed : float, int
        Relative noise level and its seed (see :func:`example_measurements`).

    Returns
    -------
    Path
        The study file ``study.toml``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    freqs = np.arange(40.0, 400.1, 5.0) if freqs is None else np.asarray(freqs, dtype=float)
    mesh = cabin_2d(mesh_size=mesh_size)
    write_mesh(mesh, folder / "cabin.msh")
    fluid = Fluid.air(20.0)
    model = AcousticModel(mesh, order=order, fluid=fluid)
    data = example_measurements(model, freqs, noise=noise, seed=seed)
    write_uff(
        folder / "frf.uff",
        data.freqs,
        data.frf,
        data.sensors,
        data.positions,
        data.references,
        description="cre example: synthetic measurement",
    )
    write_csv_pair(data, folder / "sensors.csv", folder / "frf.csv")
    materials = "\n".join(
        _MATERIAL.format(name=name, **{k: spec[k] for k in ("patch", "model", "thickness")})
        for name, spec in EXAMPLE_MATERIALS.items()
    )
    steps = np.diff(freqs)
    fstep = float(steps[0]) if len(steps) and np.allclose(steps, steps[0]) else 5.0
    common = {
        "order": order,
        "materials": materials,
        "fmin": freqs[0],
        "fmax": freqs[-1],
        "fstep": fstep,
    }
    (folder / "study.toml").write_text(
        _STUDY.format(measurements='file = "frf.uff"', **common), encoding="utf-8"
    )
    (folder / "study_csv.toml").write_text(
        _STUDY.format(measurements='sensors = "sensors.csv"\nfrf = "frf.csv"', **common),
        encoding="utf-8",
    )
    truth = {
        "materials": EXAMPLE_MATERIALS,
        "noise": noise,
        "seed": seed,
        "mesh_size": mesh_size,
        "order": order,
    }
    (folder / "truth.json").write_text(to_json(truth), encoding="utf-8")
    return folder / "study.toml"
