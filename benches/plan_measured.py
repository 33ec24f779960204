"""Planned microphones against random ones, measured: synthetic data, updated, compared.

A box (1.0 × 0.8 × 0.6 m) with a monopole near a corner, a carpet on the
floor (Miki) and an absorber on the far wall (Miki), both of unknown flow
resistivity: the study's nominal values are off the truth by 1.7 and 2.5
times. The truth is scikit-fem's P2 on its own structured mesh
(tests/helpers/skfem_truth.py), never cre's model; the noise is complex Gaussian of
1 % of each microphone's RMS level, as the study declares.

``cre plan --microphones N`` chooses N positions from the candidate grid;
the truth is measured there and at ``--random`` random layouts of N grid
positions (each with its own noise), and each layout is updated with
``cre update``. The figures are the widths of the 95 % intervals that
``cre update`` reports: stage 2's flow resistivity of each material (``2tσ``
of ``ln θ``, before the parameter's bounds cut the interval) and stage 1's
median 95 % half-width of ``|ρc·a|`` of each material, for the plan, for the
median random layout, and as ``cre plan`` predicted them; and the widths of
the study's own layout (``--current`` microphones), updated the same way.

Run: ``PYTHONPATH=python python benches/plan_measured.py [--microphones 4]
[--random 10] [--target stage1|stage2] [--mesh-size 0.12]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.stats as st

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

LENGTHS = (1.0, 0.8, 0.6)
SOURCE = (0.12, 0.15, 0.1)
Q = 1e-3
#: The materials: patch, thickness (m), true and nominal flow resistivity (N·s·m⁻⁴).
MATERIALS = {
    "carpet": ("z0", 0.015, 15000.0, 25000.0),
    "wall": ("x1", 0.04, 8000.0, 20000.0),
}
NOISE = 0.01
FREQS = [100.0, 140.0, 180.0, 220.0, 260.0, 300.0]

STUDY = """\
# benches/plan_measured.py: a box with two absorbing walls of unknown flow resistivity.

[mesh]
file = "{mesh}"
order = 2

[fluid]
temperature = 20.0

[[excitation]]
point = [{source}]
volume_velocity = {q}
reference = "1"

{materials}
[measurements]
sensors = "{sensors}"
frf = "{frf}"
frf_unit = "Pa/(m^3/s)"

[update]
frequencies = {freqs}
r = 0.5

[plan]
spacing = 0.1
clearance = 0.1
noise = {noise}
"""


def material_lines() -> str:
    """The study's materials at their nominal flow resistivity."""
    out = []
    for name, (patch, thick, _, start) in MATERIALS.items():
        out.append(
            f'[[material]]\nname = "{name}"\npatches = ["{patch}"]\nmodels = ["miki"]\n'
            f"thickness = {thick}\nparameters = {{ flow_resistivity = {start} }}\n"
        )
    return "\n".join(out)


def write_study(folder: Path, mesh: str, sensors: str, frf: str) -> Path:
    path = folder / "study.toml"
    path.write_text(
        STUDY.format(
            mesh=mesh,
            source=", ".join(map(str, SOURCE)),
            q=Q,
            materials=material_lines(),
            sensors=sensors,
            frf=frf,
            freqs="[" + ", ".join(f"{f:g}" for f in FREQS) + "]",
            noise=NOISE,
        )
    )
    return path


def truth_frf(points: np.ndarray, cells) -> np.ndarray:
    """scikit-fem's P2 FRFs at ``points`` with the true materials, (n_f, 1, n_points)."""
    from helpers.skfem_truth import BoxTruth
    from threadpoolctl import threadpool_limits

    from cre.admittance import get_model
    from cre.fem.fluid import Fluid

    fluid = Fluid.air(20.0)
    adm = {}
    for patch, thick, true, _ in MATERIALS.values():
        model = get_model("miki").fix(thickness=thick)
        adm[patch] = lambda f, m=model, s=true: m.admittance(f, fluid, flow_resistivity=s)
    truth = BoxTruth(LENGTHS, cells)
    with threadpool_limits(1):  # SuperLU is sequential; idle BLAS threads slow it down
        return truth.pressures(FREQS, points, [(SOURCE, Q)], adm, fluid.density, fluid.sound_speed)


def measure(clean: np.ndarray, points: np.ndarray, names, seed: int):
    from cre.io.measurements import Measurements

    sigma = NOISE * np.sqrt(np.mean(np.abs(clean) ** 2, axis=(0, 1)))
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal(clean.shape) + 1j * rng.standard_normal(clean.shape)
    return Measurements(
        np.array(FREQS),
        clean + sigma * noise / np.sqrt(2),
        tuple(names),
        np.asarray(points),
        ("1",),
        sigma=sigma,
        source="benches/plan_measured.py (scikit-fem truth)",
    )


def widths(update_json: Path) -> dict[str, float]:
    """Stage 2's ``ln(high/low)`` of each flow resistivity and stage 1's median 95 %
    half-width of ``|ρc·a|`` of each material, from an update.json."""
    from cre.io.results import from_json

    data = from_json(update_json.read_text())
    rho_c = data["fluid"]["density"] * data["fluid"]["sound_speed"]
    out = {}
    for material, s2 in data["stage2"].items():
        # 2 t σ of ln θ (a flow resistivity is fitted in ln θ), before the bounds cut
        # the interval: what the data determine, as cre plan predicts it.
        fit = s2["fits"][0]
        key = next(k for k in fit["values"] if k.endswith("flow_resistivity"))
        t = st.t.ppf(0.975, max(fit["n_data"] - fit["n_params"], 1))
        se = fit["stderr"].get(key)
        out[f"{material}: flow_resistivity"] = (
            np.inf if se is None else float(2 * t * se / fit["values"][key])
        )
    for u in data["unknowns"]:
        half = []
        for p in data["stage1"]:
            # None: the frequency's admittance is not identified, an infinite width.
            re, im = (np.inf if v is None else v for v in p["uncertainty"][u])
            half.append(1.96 * abs(complex(re, im)) * rho_c)
        out[f"{u}: stage 1 |ρc·a|"] = float(np.median(half))
    return out


def run(args) -> None:
    from cre.cli import main
    from cre.fem.geometry import box
    from cre.fem.mesh_io import write_mesh
    from cre.io.csv_pair import write_csv_pair
    from cre.io.results import from_json
    from cre.plan.candidates import read_positions

    root = Path(tempfile.mkdtemp(prefix="plan_measured_"))
    case = root / "case"
    case.mkdir()
    t0 = time.perf_counter()
    write_mesh(box(*LENGTHS, mesh_size=args.mesh_size), case / "box.msh")
    rng = np.random.default_rng(args.seed)
    current = rng.uniform([0.15, 0.15, 0.1], [0.85, 0.65, 0.5], (args.current, 3))
    cur_names = [f"mic{i + 1}" for i in range(len(current))]
    clean_current = truth_frf(current, args.cells)
    write_csv_pair(
        measure(clean_current, current, cur_names, 1), case / "sensors.csv", case / "frf.csv"
    )
    study = write_study(case, "box.msh", "sensors.csv", "frf.csv")
    print(
        f"case in {case}: truth scikit-fem P2 {args.cells}, {len(FREQS)} frequencies, "
        f"{len(current)} current microphones ({time.perf_counter() - t0:.1f} s)"
    )

    t1 = time.perf_counter()
    assert (
        main(
            [
                "plan",
                str(study),
                "-n",
                str(args.microphones),
                "--random",
                str(args.random),
                "--target",
                args.target,
                "-o",
                str(root / "planning"),
            ]
        )
        == 0
    )
    plan_seconds = time.perf_counter() - t1
    planned = read_positions(root / "planning" / "plan.csv", 3)
    predicted = from_json((root / "planning" / "plan.json").read_text())["intervals"]

    # The candidate grid the plan chose from, for the random layouts.
    from cre.plan.problem import plan_problem
    from cre.study import load_study

    grid = plan_problem(load_study(study), reduced=False).candidates.points
    layouts = {"plan": planned.points}
    for k in range(args.random):
        layouts[f"random{k + 1}"] = grid[rng.choice(len(grid), args.microphones, replace=False)]
    everything = np.vstack(list(layouts.values()))
    clean = truth_frf(everything, args.cells)
    measured = {}
    start = 0
    for k, (name, pts) in enumerate(layouts.items()):
        folder = root / name
        folder.mkdir()
        names = [f"{name}_{i + 1}" for i in range(len(pts))]
        data = measure(clean[:, :, start : start + len(pts)], pts, names, 100 + k)
        start += len(pts)
        write_csv_pair(data, folder / "sensors.csv", folder / "frf.csv")
        path = write_study(folder, "../case/box.msh", "sensors.csv", "frf.csv")
        t2 = time.perf_counter()
        rc = main(["update", str(path), "-o", str(folder / "results"), "--full-order"])
        if rc != 0:
            print(f"  {name}: cre update failed (exit {rc})")
            continue
        measured[name] = widths(folder / "results" / "update.json")
        print(
            f"  {name}: updated in {time.perf_counter() - t2:.1f} s: "
            + ", ".join(f"{k} {v:.3g}" for k, v in measured[name].items())
        )

    t3 = time.perf_counter()
    if main(["update", str(study), "-o", str(case / "results"), "--full-order"]) == 0:
        measured["current"] = widths(case / "results" / "update.json")
        print(
            f"  current ({len(current)} microphones): updated in {time.perf_counter() - t3:.1f} s"
        )
    keys = list(measured["plan"])
    rand = [measured[k] for k in measured if k.startswith("random")]
    print()
    print(
        f"cre plan --target {args.target}: {args.microphones} microphones in "
        f"{plan_seconds:.1f} s; "
        f"measured over {len(rand)} random layouts of {args.microphones}"
    )
    n_cur = len(current)
    print(
        f"{'95 % width':<32}{'plan':>10}{'random med.':>13}{'ratio':>8}"
        f"{'predicted plan':>16}{'pred. random':>14}{f'current ({n_cur})':>14}"
    )
    for key in keys:
        med = float(np.median([r[key] for r in rand]))
        pp, pr = _predicted(predicted, key)
        cur = measured.get("current", {}).get(key, np.nan)
        print(
            f"{key:<32}{measured['plan'][key]:>10.3g}{med:>13.3g}"
            f"{measured['plan'][key] / med:>8.2f}{pp:>16.3g}{pr:>14.3g}{cur:>14.3g}"
        )
    narrower = sum(measured["plan"][k] < np.median([r[k] for r in rand]) for k in keys)
    print(f"plan narrower than the median random layout for {narrower} of {len(keys)} widths")


def _predicted(predicted: dict, key: str) -> tuple[float, float]:
    """``cre plan``'s prediction of a width, for the plan and the median random layout."""
    out = []
    for layout in ("plan", "random"):
        p = predicted.get(layout)
        if p is None:
            out.append(np.nan)
        elif key.endswith("stage 1 |ρc·a|"):
            out.append(p["stage1_median_half_width"][key.split(":")[0]])
        else:
            material = key.split(":")[0]
            name = next(
                k
                for k in p["stage2"]
                if k.startswith(f"{material}: ") and k.endswith("flow_resistivity")
            )
            out.append(p["stage2"][name]["relative_width"])
    return out[0], out[1]


def main_bench(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--microphones", type=int, default=4)
    p.add_argument("--random", type=int, default=10)
    p.add_argument("--current", type=int, default=6, help="microphones of the study's layout")
    p.add_argument("--mesh-size", type=float, default=0.12, help="cre's mesh, m")
    p.add_argument("--cells", type=int, nargs=3, default=(10, 8, 6), help="the truth's mesh")
    p.add_argument(
        "--target", choices=("stage1", "stage2"), default="stage1", help="what cre plan identifies"
    )
    p.add_argument("--seed", type=int, default=0)
    run(p.parse_args(argv))


if __name__ == "__main__":
    main_bench()
