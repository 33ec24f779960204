"""What can the data tell? Parameter identification against microphone count
and noise level (the seed paper's section 3 question, asked systematically).

The 2D cabin with an absorbing roof (Wilson's 4-parameter model, 4 cm) is
updated by the two-stage method from synthetic measurements at 3, 6 or 12
microphones with 1 %, 3 % or 5 % noise, over several noise draws. For each
setting the script reports, per parameter, how often the 95 % confidence
interval of stage 2 covers the truth and the median relative width of the
interval: a parameter whose interval spans its whole physical range is not
identified by such data, whatever the point estimate says.

Run ``python examples/identifiability.py [--quick] [--out FOLDER]``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from cre.admittance import get_model
from cre.fem.forward import frequency_response
from cre.fem.geometry import cabin_2d
from cre.fem.model import AcousticModel
from cre.functional import CreFunctional
from cre.update import OperatingPoint, fit_stage2, stage1

TRUTH = {"porosity": 0.95, "tortuosity": 1.2, "flow_resistivity": 1.2e4, "shape_factor": 1.0}
THICKNESS = 0.04  # m


def study(model, wall, sensors, freqs, noise, seed):
    """One noisy data set, stage 1 and stage 2; the fit of the roof."""
    adm = {"roof": lambda f: wall.admittance(f, **TRUTH)}
    clean = frequency_response(model, freqs, sensors, {"dashboard": 1.0}, adm).values
    rng = np.random.default_rng(seed)
    sigma = noise * np.sqrt(np.mean(np.abs(clean) ** 2, axis=(0, 1)))
    shape = clean.shape
    noisy = clean + sigma * (
        rng.standard_normal(shape) + 1j * rng.standard_normal(shape)
    ) / np.sqrt(2)
    functional = CreFunctional(model, sensors, {"dashboard": 1.0}, {"roof": ["roof"]}, sigma=sigma)
    start = {"roof": wall.admittance(np.array([freqs[0]]), flow_resistivity=2e4)[0]}
    s1 = stage1(functional, OperatingPoint(freqs, noisy, start))
    return fit_stage2(s1, {"roof": wall}, n_starts=4, seed=seed)


def run(
    mics: tuple[int, ...] = (3, 6, 12),
    noises: tuple[float, ...] = (0.01, 0.03, 0.05),
    repeats: int = 8,
    mesh_size: float = 0.1,
    freqs: np.ndarray | None = None,
    out: Path | None = None,
) -> dict:
    """Coverage and width of the 95 % intervals for every (microphones, noise) pair."""
    freqs = np.arange(50.0, 501.0, 50.0) if freqs is None else np.asarray(freqs, dtype=float)
    model = AcousticModel(cabin_2d(mesh_size=mesh_size), order=2)
    wall = get_model("wilson").fix(thickness=THICKNESS)
    pts = model.dof_coordinates
    table = []
    for n_mics in mics:
        for noise in noises:
            covered = {k: 0 for k in TRUTH}
            widths = {k: [] for k in TRUTH}
            for rep in range(repeats):
                rng = np.random.default_rng(1000 * n_mics + rep)
                sensors = pts[rng.choice(len(pts), n_mics, replace=False)]
                fit = study(model, wall, sensors, freqs, noise, seed=rep)
                for k, v in TRUTH.items():
                    lo, hi = fit.ci95[f"roof.{k}"]
                    covered[k] += lo <= v <= hi
                    widths[k].append((hi - lo) / v)
            table.append(
                {
                    "microphones": n_mics,
                    "noise": noise,
                    "coverage": {k: covered[k] / repeats for k in TRUTH},
                    "median_relative_width": {k: float(np.median(widths[k])) for k in TRUTH},
                }
            )
    result = {"truth": TRUTH, "repeats": repeats, "table": table}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "identifiability.json").write_text(json.dumps(result, indent=2))
        (out / "identifiability.md").write_text(markdown(result))
    return result


def markdown(result: dict) -> str:
    """The table as Markdown: coverage / median relative 95 % width per parameter."""
    names = list(result["truth"])
    head = "| mics | noise | " + " | ".join(names) + " |"
    lines = [head, "|" + "---|" * (len(names) + 2)]
    for row in result["table"]:
        cells = [f"{row['coverage'][k]:.0%} / {row['median_relative_width'][k]:.2g}" for k in names]
        lines.append(f"| {row['microphones']} | {row['noise']:.0%} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


#: Settings for tests and smoke runs.
QUICK = dict(
    mics=(4,), noises=(0.02,), repeats=2, mesh_size=0.15, freqs=np.arange(60.0, 501.0, 110.0)
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=Path("results/identifiability"))
    args = parser.parse_args()
    result = run(out=args.out, **(QUICK if args.quick else {}))
    print("coverage of the 95 % interval / its median width relative to the truth")
    print(markdown(result))


if __name__ == "__main__":
    main()
