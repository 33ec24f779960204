"""The discrimination case of the planning benchmark, with a truth independent of cre.

``write_box_study`` writes a box with a known carpet on its floor, a monopole
near a corner and four microphones in its lower half; its measurements come
from scikit-fem's P2 on its own mesh (tests/helpers/skfem_truth.py) with a hidden
absorber on the ceiling, plus complex Gaussian noise of a fixed fraction of
each microphone's RMS level.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cre.admittance import get_model
from cre.fem.mesh_io import write_mesh
from cre.io.csv_pair import write_csv_pair
from cre.io.measurements import Measurements


def measure(truth, points, names, seed: int, clean: np.ndarray | None = None) -> Measurements:
    """Measurements of ``truth`` at ``points``: its FRFs plus complex Gaussian noise of
    ``truth.noise`` × each microphone's RMS level."""
    h = truth.frf(points) if clean is None else clean
    sigma = truth.noise * np.sqrt(np.mean(np.abs(h) ** 2, axis=(0, 1)))
    rng = np.random.default_rng(seed)
    noisy = h + sigma * (
        rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)
    ) / np.sqrt(2)
    pos = np.zeros((len(names), 3))
    pos[:, : np.shape(points)[1]] = points
    return Measurements(
        truth.freqs,
        noisy,
        tuple(names),
        pos,
        tuple(str(i + 1) for i in range(h.shape[1])),
        sigma=sigma,
        source="benches/plan_cases.py (independent truth)",
    )


def write_layout(
    folder: Path,
    truth,
    points,
    names,
    seed: int,
    sensors: str,
    frf: str,
    clean: np.ndarray | None = None,
) -> Measurements:
    """Measurements of a layout as a CSV pair in ``folder``."""
    data = measure(truth, np.asarray(points, dtype=float), names, seed, clean)
    write_csv_pair(data, folder / sensors, folder / frf)
    return data


_BOX_STUDY = """\
# The discrimination case of the planning benchmark (benches/plan_cases.py): a box
# with a known carpet on its floor and a monopole near a corner.

[mesh]
file = "box.msh"
order = {order}

[fluid]
temperature = 20.0

[[excitation]]
point = [{source}]
volume_velocity = 1e-3
reference = "1"

[[material]]
name = "carpet"
patches = ["z0"]
models = ["miki"]
thickness = 0.015
parameters = {{ flow_resistivity = 25000.0 }}

[measurements]
sensors = "{sensors}"
frf = "{frf}"
frf_unit = "Pa/(m^3/s)"

[update]
frequencies = {freqs}
r = 0.5

[plan]
clearance = 0.1
spacing = {spacing}
"""

#: The box, its source, its carpet, the hidden ceiling absorber and the microphones
#: of the discrimination case: with these four microphones (all in the lower half)
#: an absorber and a panel on the ceiling explain the data equally well.
BOX = {
    "lengths": (1.0, 0.8, 0.6),
    "source": (0.12, 0.15, 0.1),
    "carpet": 25000.0,
    "hidden": {"thickness": 0.01, "flow_resistivity": 20000.0},
}


@dataclass
class BoxTruthCase:
    """scikit-fem's box (tests/helpers/skfem_truth.py) with the carpet and the hidden absorber."""

    truth: object
    freqs: np.ndarray
    noise: float = 0.01

    def frf(self, points) -> np.ndarray:
        from threadpoolctl import threadpool_limits

        from cre.fem.fluid import Fluid

        fluid = Fluid.air(20.0)
        carpet = get_model("miki").fix(thickness=0.015)
        hidden = get_model("miki").fix(thickness=BOX["hidden"]["thickness"])
        adm = {
            "z0": lambda f: carpet.admittance(f, fluid, flow_resistivity=BOX["carpet"]),
            "z1": lambda f: hidden.admittance(
                f, fluid, flow_resistivity=BOX["hidden"]["flow_resistivity"]
            ),
        }
        # SuperLU is sequential; idle OpenBLAS threads slow it down 25 times here.
        with threadpool_limits(1):
            return self.truth.pressures(
                self.freqs,
                np.asarray(points, dtype=float),
                [(BOX["source"], 1e-3)],
                adm,
                fluid.density,
                fluid.sound_speed,
            )

    measure = measure


def box_truth(freqs, cells=(10, 8, 6)) -> BoxTruthCase:
    """The independent truth of the discrimination case (scikit-fem P2, structured mesh)."""
    from helpers.skfem_truth import BoxTruth

    return BoxTruthCase(BoxTruth(BOX["lengths"], cells), np.asarray(freqs, dtype=float))


def box_microphones(n: int = 4, seed: int = 1) -> np.ndarray:
    """The original layout: ``n`` microphones in the lower half of the box."""
    rng = np.random.default_rng(seed)
    return rng.uniform([0.15, 0.15, 0.1], [0.85, 0.65, 0.3], (n, 3))


def write_box_study(
    folder: Path,
    truth: BoxTruthCase,
    mesh_size: float = 0.12,
    order: int = 2,
    n_mics: int = 4,
    seed: int = 1,
    spacing: float = 0.1,
) -> Path:
    """Write the box study (mesh, measurements of ``truth``, ``study.toml``) into ``folder``."""
    from cre.fem.geometry import box

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_mesh(box(*BOX["lengths"], mesh_size=mesh_size), folder / "box.msh")
    points = box_microphones(n_mics, seed)
    names = [f"mic{i + 1}" for i in range(n_mics)]
    write_layout(folder, truth, points, names, seed + 10, "sensors.csv", "frf.csv")
    write_box_study_file(
        folder / "study.toml", order, "sensors.csv", "frf.csv", truth.freqs, spacing
    )
    return folder / "study.toml"


def write_box_study_file(
    path: Path, order: int, sensors: str, frf: str, freqs, spacing: float = 0.1
) -> Path:
    listed = "[" + ", ".join(f"{f:g}" for f in freqs) + "]"
    path.write_text(
        _BOX_STUDY.format(
            order=order,
            source=", ".join(map(str, BOX["source"])),
            sensors=sensors,
            frf=frf,
            freqs=listed,
            spacing=spacing,
        ),
        encoding="utf-8",
    )
    return path
