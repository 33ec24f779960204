"""The seed paper's 2D validation (section 2.3, Table 1, Fig. 4), reproduced.

A 2D car-cabin section driven by its dashboard, with four absorbing segments
(roof, floor, rear, rear shelf; 3, 4, 5, 6 cm thick) described by Wilson's
4-parameter model with Ω = 0.95, q² = 1, σ = 10 000 N·s·m⁻⁴, s_B = 1. The
finite-element field of that reference model replaces measurements; the
update starts from values biased by about 30 %. The two-stage method (stage 1
every 40 Hz, stage 2 per material) and the one-stage method (every 10 Hz)
must both find every parameter within 1 %, and the two-stage one is timed
against the one-stage one in the same run.

Run ``python examples/paper_2d_validation.py [--quick] [--out FOLDER]``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from cre.admittance import get_model
from cre.fem.forward import frequency_response
from cre.fem.geometry import cabin_2d
from cre.fem.model import AcousticModel
from cre.functional import CreFunctional
from cre.update import OperatingPoint, fit_stage2, one_stage, stage1

THICKNESS = {"roof": 0.03, "floor": 0.04, "rear": 0.05, "rear_shelf": 0.06}  # m
TRUTH = {"porosity": 0.95, "tortuosity": 1.0, "flow_resistivity": 1.0e4, "shape_factor": 1.0}
# About 30 % off, inside the physical bounds (porosity ≤ 1, tortuosity ≥ 1).
START = {"porosity": 0.95 * 0.7, "tortuosity": 1.3, "flow_resistivity": 1.3e4, "shape_factor": 1.3}


def interior_sensors(model: AcousticModel, n: int, seed: int) -> np.ndarray:
    """``n`` distinct dof positions, as the FE reference field at nodes."""
    rng = np.random.default_rng(seed)
    pts = model.dof_coordinates
    return pts[rng.choice(len(pts), n, replace=False)]


def run(
    mesh_size: float = 0.06,
    n_sensors: int = 40,
    two_stage_step: float = 40.0,
    one_stage_step: float = 10.0,
    f_min: float = 50.0,
    f_max: float = 500.0,
    materials: tuple[str, ...] = tuple(THICKNESS),
    seed: int = 1,
    out: Path | None = None,
) -> dict:
    """Run both methods; return parameters, errors and timings (and write plots to ``out``)."""
    model = AcousticModel(cabin_2d(mesh_size=mesh_size), order=2)
    models = {p: get_model("wilson").fix(thickness=THICKNESS[p]) for p in materials}
    truth_adm = {p: (lambda f, m=models[p]: m.admittance(f, **TRUTH)) for p in materials}
    sensors = interior_sensors(model, n_sensors, seed)
    fine = np.arange(f_min, f_max + 1e-9, one_stage_step)
    coarse = np.arange(f_min, f_max + 1e-9, two_stage_step)
    excitation = {"dashboard": 1.0}
    allf = np.union1d(fine, coarse)
    measured_all = frequency_response(model, allf, sensors, excitation, truth_adm).values
    pick = lambda f: measured_all[np.searchsorted(allf, f)]  # noqa: E731
    functional = CreFunctional(model, sensors, excitation, {p: [p] for p in materials})

    t0 = time.perf_counter()
    start_adm = {p: models[p].admittance(np.array([coarse[0]]), **START)[0] for p in materials}
    s1 = stage1(functional, OperatingPoint(coarse, pick(coarse), start_adm))
    t1 = time.perf_counter()
    fits = {
        p: fit_stage2(s1, {p: models[p]}, start={f"{p}.{k}": v for k, v in START.items()})
        for p in materials
    }
    t2 = time.perf_counter()
    one = one_stage(
        functional,
        fine,
        pick(fine),
        models,
        start={p: dict(START) for p in materials},
    )
    t3 = time.perf_counter()

    def errors(values):
        return {
            key: abs(values[key] - TRUTH[key.split(".")[1]]) / TRUTH[key.split(".")[1]]
            for key in values
        }

    two_values = {k: v for fit in fits.values() for k, v in fit.values.items()}
    result = {
        "n_dofs": model.n_dofs,
        "n_sensors": n_sensors,
        "two_stage": {
            "values": two_values,
            "errors": errors(two_values),
            "stage1_seconds": t1 - t0,
            "stage2_seconds": t2 - t1,
            "seconds": t2 - t0,
            "evaluations": sum(p.evaluations for p in s1.points),
            "n_freqs": len(coarse),
        },
        "one_stage": {
            "values": one.values,
            "errors": errors(one.values),
            "seconds": t3 - t2,
            "evaluations": one.evaluations,
            "iterations": one.iterations,
            "converged": one.converged,
            "n_freqs": len(fine),
        },
    }
    result["speedup"] = result["one_stage"]["seconds"] / result["two_stage"]["seconds"]
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "paper_2d_validation.json").write_text(json.dumps(result, indent=2))
        plot_admittances(models, fits, one, fine, model.fluid, out / "fig4_admittances.png")
    return result


def plot_admittances(models, fits, one, fine, fluid, path) -> None:
    """Fig. 4 analogue: one-stage values on the fine grid (ticks), two-stage curves (lines)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rho_c = fluid.density * fluid.sound_speed
    styles = ["-", "--", ":", "-."]
    smooth = np.linspace(fine.min(), fine.max(), 300)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    x_one = one.layout.vector(one.values)
    for k, p in enumerate(models):
        a1 = one.layout.admittance(x_one, p, fine, fluid) * rho_c
        a2 = fits[p].admittance(smooth, p) * rho_c
        for ax, part in ((axes[0], np.real), (axes[1], np.imag)):
            ax.plot(smooth, part(a2), "k" + styles[k % 4], label=f"{p} (two-stage)")
            ax.plot(fine, part(a1), "|", color=f"C{k}", ms=10, label=f"{p} (one-stage)")
    for ax, title in zip(axes, ("Re ρc·A", "Im ρc·A"), strict=True):
        ax.set_title(title)
        ax.set_xlabel("frequency (Hz)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse mesh, few frequencies")
    parser.add_argument("--out", type=Path, default=Path("results/paper_2d_validation"))
    args = parser.parse_args()
    kwargs = QUICK if args.quick else {}
    result = run(out=args.out, **kwargs)
    for method in ("two_stage", "one_stage"):
        worst = max(result[method]["errors"].values())
        print(f"{method}: {result[method]['seconds']:.1f} s, worst parameter error {worst:.2e}")
    print(f"two-stage speed-up over one-stage: {result['speedup']:.1f}x (paper: 15x)")


#: Settings for tests and smoke runs.
QUICK = dict(
    mesh_size=0.15,
    n_sensors=25,
    two_stage_step=90.0,
    one_stage_step=30.0,
    materials=("roof", "floor"),
)

if __name__ == "__main__":
    main()
