"""Blind hidden-effect cases: FRFs from the independent scikit-fem truth, a study for cre.

The truth (:class:`Truth`) is what made the data: wall admittances per patch,
the air's temperature and losses, where the microphones and the source really
were, the source's gain. :func:`measure` computes its FRFs with
:class:`skfem_truth.BoxTruth` on a structured mesh and adds complex Gaussian
noise; :func:`write_study` writes what a user would have: the gmsh mesh of
:func:`truth_box.split_box`, the measurements as a CSV pair (at the positions
the user *thinks* the microphones are), and a study file declaring the carpet
with its nominal Miki model. Nothing of the diagnosis is used to make the data.

The cre model (P2, 0.12 m, about 3,000 unknowns) and the truth (P2 on
10 × 8 × 6 cells, 4,641 unknowns) differ by χ² ≈ 0.02 per datum at 2 % noise
over 50–250 Hz (measured: a misfit of 1.02 × the noise floor from the
discretizations alone), well below the noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from cre.admittance import get_model
from cre.fem.fluid import Fluid
from cre.fem.mesh_io import write_mesh
from cre.io.csv_pair import write_csv_pair
from cre.io.measurements import Measurements
from helpers.skfem_truth import BoxTruth, halves
from helpers.truth_box import LENGTHS, split_box

FREQS = np.linspace(50.0, 250.0, 8)
CELLS = (10, 8, 6)
MESH_SIZE = 0.12
SENSORS = np.random.default_rng(7).uniform([0.1, 0.1, 0.1], [0.9, 0.7, 0.5], (12, 3))
SOURCE = (0.17, 0.23, 0.19)
FLOOR = ("z0_front", "z0_back")
#: The carpet as the study declares it (Miki, 30 mm, nominal flow resistivity) and the
#: carpet the data have (its flow resistivity differs: something for an update to do).
CARPET_THICKNESS = 0.03
CARPET_NOMINAL = 12000.0
CARPET_TRUE = 16000.0
#: Walls that may carry a hidden absorber or panel (not the floor, which has the carpet).
WALLS = ("x0", "x1", "y0_front", "y0_back", "y1_front", "y1_back", "z1_front", "z1_back")

_TRUTH: dict = {}


def miki(flow_resistivity: float, thickness: float, fluid: Fluid):
    m = get_model("miki")
    return lambda f: m.admittance(f, fluid, flow_resistivity=flow_resistivity, thickness=thickness)


@dataclass(frozen=True)
class Truth:
    """What made the data.

    Attributes
    ----------
    walls : tuple of (patch, model name, parameters)
        Hidden wall laws (cre.admittance registry models, fluid of the truth).
    temperature : float
        Air temperature, °C (the model's is 20 °C).
    loss_factor : float
        Bulk loss factor η: ``c' = c √(1 + jη)``.
    carpet : (model name, parameters)
        The floor's build-up.
    sensors : ndarray or None
        Where the microphones were (default :data:`SENSORS`, where the file says).
    source : tuple
        Where the point source was, m.
    gain : complex
        The source's true volume velocity per unit the data are divided by.
    """

    walls: tuple = ()
    temperature: float = 20.0
    loss_factor: float = 0.0
    carpet: tuple = ("miki", (("flow_resistivity", CARPET_TRUE), ("thickness", CARPET_THICKNESS)))
    sensors: tuple | None = None
    source: tuple = SOURCE
    gain: complex = 1.0

    def fluid(self) -> Fluid:
        return Fluid.air(self.temperature)

    def admittance(self) -> dict:
        fluid = self.fluid()
        out = {}
        name, params = self.carpet
        carpet = get_model(name)
        for p in FLOOR:
            out[p] = lambda f, m=carpet, kw=dict(params): m.admittance(f, fluid, **kw)
        for patch, model, params in self.walls:
            m = get_model(model)
            out[patch] = lambda f, m=m, kw=dict(params): m.admittance(f, fluid, **kw)
        return out


def truth_box() -> BoxTruth:
    if "box" not in _TRUTH:
        _TRUTH["box"] = BoxTruth(LENGTHS, CELLS, halves(LENGTHS[0]))
    return _TRUTH["box"]


def frfs(truth: Truth, freqs=FREQS) -> np.ndarray:
    """Noise-free FRFs of ``truth`` (n_freqs, 1, 12), Pa/(m³/s), computed once per process."""
    key = (truth, tuple(np.round(freqs, 9)))
    if key not in _TRUTH:
        fluid = truth.fluid()
        c = fluid.sound_speed * np.sqrt(1 + 1j * truth.loss_factor)
        sensors = SENSORS if truth.sensors is None else np.asarray(truth.sensors)
        _TRUTH[key] = truth_box().pressures(
            freqs, sensors, [(truth.source, truth.gain)], truth.admittance(), fluid.density, c
        )
    return _TRUTH[key]


def measure(truth: Truth, noise: float = 0.02, seed: int = 0, freqs=FREQS) -> Measurements:
    """The truth's FRFs with complex Gaussian noise of ``noise`` × each sensor's RMS level."""
    h = frfs(truth, freqs)
    sigma = noise * np.sqrt(np.mean(np.abs(h) ** 2, axis=(0, 1)))
    rng = np.random.default_rng(1000 + seed)
    n = (rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)) / np.sqrt(2)
    names = tuple(f"m{i + 1}" for i in range(h.shape[2]))
    return Measurements(
        freqs,
        h + sigma * n,
        names,
        SENSORS,
        ("1",),
        sigma=sigma,
        source="skfem truth",
        denominators=("volume_velocity",),
    )


@dataclass
class StudyFiles:
    """A written study: its file and folder."""

    path: Path
    folder: Path
    extra: dict = field(default_factory=dict)


_STUDY = """\
[mesh]
file = "box.msh"
order = 2

[fluid]
temperature = 20.0

[[excitation]]
point = [{x:.6g}, {y:.6g}, {z:.6g}]
volume_velocity = 1.0
reference = "1"

[[material]]
name = "carpet"
patches = ["z0_front", "z0_back"]
models = ["miki"]
thickness = {thickness}
parameters = {{ flow_resistivity = {sigma} }}

[measurements]
sensors = "sensors.csv"
frf = "frf.csv"
frf_unit = "Pa/(m^3/s)"

[update]
frequencies = [{freqs}]
{extra}"""

_MESHES: dict = {}


def write_study(
    folder: Path, data: Measurements, extra: str = "", source=SOURCE, mesh_size: float = MESH_SIZE
) -> StudyFiles:
    """The study a user would write for ``data``: mesh, CSV pair and study.toml.

    ``extra``: more study-file text (e.g. a ``[diagnosis]`` section); ``source``:
    where the study says the source is.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if mesh_size not in _MESHES:
        _MESHES[mesh_size] = split_box(mesh_size)
    write_mesh(_MESHES[mesh_size], folder / "box.msh", binary=True)
    write_csv_pair(data, folder / "sensors.csv", folder / "frf.csv")
    text = _STUDY.format(
        x=source[0],
        y=source[1],
        z=source[2],
        thickness=CARPET_THICKNESS,
        sigma=CARPET_NOMINAL,
        freqs=", ".join(f"{f:g}" for f in data.freqs),
        extra=extra,
    )
    path = folder / "study.toml"
    path.write_text(text, encoding="utf-8")
    return StudyFiles(path, folder)


def with_walls(truth: Truth, *walls) -> Truth:
    return replace(truth, walls=tuple(walls))
