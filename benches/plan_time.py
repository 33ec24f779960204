"""The time of ``cre plan`` on the TRICARMO-like cabin at the sizes users model.

    python benches/plan_time.py                       # 21k and 59k P2 unknowns
    python benches/plan_time.py --sizes 0.105         # cabin mesh sizes, m
    python benches/plan_time.py --microphones 11 --random 20

For each size the demo's cabin is meshed (P2), its seat given the paper's
two-layer build-up at the initial guess, and measured at the demo's 12
microphones with 1 % noise (the layout the plan is compared with). ``cre plan
--microphones N`` then chooses N positions from the candidate grid (10 cm
from every wall, 10 cm step, the seat's neighbourhood excluded) on the
reduced basis, and scores ``--random`` random layouts beside it. The table
gives the model's size, the candidate positions, the time of ``cre plan`` as a
whole (study read, reduced basis, planning, files) and of the planning's
phases (the sensitivities on the basis, the greedy selection with its
exchanges, the random layouts, the CRE intervals, the full-order check).
The goal is under a minute at 59k unknowns. (``benches/plan_measured.py``
measures what the plans are worth.)
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from cre.admittance import BACKREST_THICKNESS, CUSHION_THICKNESS, SEAT_TOP_THICKNESS, seat_model
from cre.commands.demo_story import SEAT_TRUTH, STUDY_TEMPLATE
from cre.commands.plan import PlanOptions, plan
from cre.fem.forward import frequency_response
from cre.fem.geometry import cabin_3d, cabin_3d_microphones, driver_ear
from cre.fem.mesh_io import write_mesh
from cre.fem.model import AcousticModel
from cre.io.csv_pair import write_csv_pair
from cre.io.measurements import Measurements

#: Mesh sizes of the 3D cabin giving about 21k and 59k P2 unknowns.
SIZES = (0.105, 0.072)
FREQS = np.arange(50.0, 351.0, 50.0)

#: The planning's part of the study: a 10 cm grid, 10 cm from the walls and the seat.
PLAN_TABLE = """
[plan]
spacing = 0.1
clearance = 0.1
exclude = [{ patches = ["seat_cushion", "seat_backrest"], distance = 0.1 }]
noise = 0.01
"""


def write_study(folder: Path, mesh_size: float, freqs: np.ndarray = FREQS) -> int:
    """The study at this mesh size in ``folder``, measured and updated at ``freqs``
    (Hz, evenly spaced); returns its number of unknowns."""
    mesh = cabin_3d(mesh_size=mesh_size)
    write_mesh(mesh, folder / "cabin.msh")
    model = AcousticModel(mesh, order=2)
    fluid = model.fluid
    seats = {
        "seat_cushion": seat_model(CUSHION_THICKNESS),
        "seat_backrest": seat_model(BACKREST_THICKNESS),
    }
    truth = {p: (lambda f, m=m: m.admittance(f, fluid, **SEAT_TRUTH)) for p, m in seats.items()}
    sensors = np.vstack([cabin_3d_microphones(11, seed=3), driver_ear()])
    names = [str(i + 1) for i in range(len(sensors))]
    h = frequency_response(model, freqs, sensors, {"dashboard": 1.0}, truth, names).values
    rng = np.random.default_rng(7)
    sigma = 0.01 * np.sqrt(np.mean(np.abs(h) ** 2, axis=(0, 1)))
    noise = rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)
    data = Measurements(
        freqs,
        h + sigma * noise / np.sqrt(2),
        tuple(names),
        sensors,
        ("1",),
        sigma=sigma,
        source="synthetic, the paper's seat",
    )
    write_csv_pair(data, folder / "sensors.csv", folder / "frf.csv")
    text = STUDY_TEMPLATE.format(
        order=2,
        cushion=CUSHION_THICKNESS,
        backrest=BACKREST_THICKNESS,
        top=SEAT_TOP_THICKNESS,
        start=float(freqs[0]),
        stop=float(freqs[-1]),
        step=float(freqs[1] - freqs[0]),
    )
    text += PLAN_TABLE
    (folder / "study.toml").write_text(text, encoding="utf-8")
    return model.n_dofs


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--sizes",
        default=",".join(str(s) for s in SIZES),
        help="cabin mesh sizes, m, comma-separated",
    )
    parser.add_argument("--microphones", type=int, default=11)
    parser.add_argument("--random", type=int, default=20)
    args = parser.parse_args(argv)
    rows = []
    for size in (float(s) for s in args.sizes.split(",")):
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            n = write_study(folder, size)
            t0 = time.perf_counter()
            out = plan(
                folder / "study.toml",
                PlanOptions(microphones=args.microphones, n_random=args.random),
            )
            seconds = time.perf_counter() - t0
            summary = json.loads((out / "plan.json").read_text())
        rows.append((size, n, summary, seconds))
    print(
        f"cre plan --microphones {args.microphones}, {args.random} random layouts, "
        f"{len(FREQS)} frequencies, on the reduced basis\n"
    )
    phases = ("sensitivities", "selection", "random layouts", "CRE intervals", "full-order check")
    print(
        "| mesh size, m | P2 unknowns | candidates | cre plan, s | "
        + " | ".join(f"{p}, s" for p in phases)
        + " | goal, s |"
    )
    print("|---" * (5 + len(phases)) + "|")
    for size, n, summary, seconds in rows:
        cells = [f"{summary['seconds'].get(p, float('nan')):.1f}" for p in phases]
        print(
            f"| {size:g} | {n:,} | {summary['n_candidates']} | {seconds:.1f} | "
            + " | ".join(cells)
            + " | 60 at 59k |"
        )


if __name__ == "__main__":
    main()
