"""Two planned microphones against two random ones, measured: do they tell an absorber
from a panel on the same wall?

The case of benches/plan_cases.py: a box with a known carpet and a hidden
absorber on its ceiling, four microphones in its lower half, where an
absorber and a panel on the ceiling explain the data about equally well.
The truth is scikit-fem's P2 on its own mesh (tests/helpers/skfem_truth.py).

``cre plan --microphones 2 --discriminate absorber:z1,panel:z1`` adds two
microphones to the four. The truth is then measured there and at
``--random`` random pairs of candidate positions (each with its own noise),
and on the six microphones both explanations are fitted by the CRE
(:func:`cre.diagnosis.fit_effect`); the figure is the log-likelihood
difference ``Δ = Σe²/β`` of the panel minus that of the absorber (the
generalized least-squares misfit of theory §4, in noise units), before
(four microphones) and after, for the plan and the median random pair; and
the same difference as the diagnosis counts it (``n_data Σe²/floor``).
The goal: Δ ≥ 10 for the plan and not for the median random pair.

Run: ``PYTHONPATH=python python benches/plan_discriminate.py [--random 10]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

FREQS = [100.0, 140.0, 180.0, 220.0, 260.0, 300.0]
GOAL = 10.0


def misfits(study_path: Path) -> dict[str, float]:
    """``Σe²/β`` of the absorber and of the panel on the ceiling, each fitted by the
    CRE to the study's measurements on its model."""
    from cre.diagnosis.fitting import fit_effect
    from cre.diagnosis.problem import Problem
    from cre.diagnosis.walls import Absorber, Panel
    from cre.functional import CreFunctional
    from cre.study import load_study

    study = load_study(study_path)
    model = study.acoustic_model()
    m = study.read_measurements().at_frequencies(study.update.frequencies)
    fx = CreFunctional(
        model,
        m.positions_in(3),
        study.load_cases(),
        {x.name: list(x.patches) for x in study.materials},
        sigma=m.sigma,
        r=study.update.r,
    )
    pb = Problem(fx, np.asarray(study.update.frequencies), m.frf, noise_known=True)
    base = pb.nominal_state(study.nominal_admittance())
    out = {}
    for effect in (Absorber("z1"), Panel("z1")):
        fit = fit_effect(pb, base, effect, uncertainty=False)
        out[effect.kind] = fit.total / fx.beta
        # The diagnosis' count: Σe² over its noise floor, times the number of data.
        out[f"{effect.kind} χ²"] = fit.total * pb.n_data / fit.evaluation.total_floor
    return out


def run(args) -> None:
    import warnings

    from plan_cases import box_truth, write_box_study, write_box_study_file

    from cre.cli import main
    from cre.io.csv_pair import write_csv_pair
    from cre.io.results import from_json
    from cre.plan.candidates import read_positions
    from cre.plan.problem import plan_problem
    from cre.study import load_study

    warnings.simplefilter("ignore")  # the near-source notes of every fit
    root = Path(tempfile.mkdtemp(prefix="plan_discriminate_"))
    t0 = time.perf_counter()
    truth = box_truth(FREQS)
    study = write_box_study(root / "case", truth)
    original = read_positions(root / "case" / "sensors.csv", 3)
    print(
        f"case in {root / 'case'}: {len(original)} microphones, {len(FREQS)} frequencies "
        f"({time.perf_counter() - t0:.1f} s)"
    )
    before = misfits(study)
    print(
        f"  four microphones: Σe²/β absorber {before['absorber']:.3g}, panel "
        f"{before['panel']:.3g}, Δ = {before['panel'] - before['absorber']:.3g}; Δχ² = "
        f"{before['panel χ²'] - before['absorber χ²']:.3g}"
    )

    t1 = time.perf_counter()
    assert (
        main(
            [
                "plan",
                str(study),
                "-n",
                "2",
                "--random",
                str(args.random),
                "--discriminate",
                "absorber:z1,panel:z1",
                "-o",
                str(root / "planning"),
            ]
        )
        == 0
    )
    plan_seconds = time.perf_counter() - t1
    planned = read_positions(root / "planning" / "plan.csv", 3)
    summary = from_json((root / "planning" / "plan.json").read_text())

    grid = plan_problem(load_study(study), reduced=False).candidates.points
    rng = np.random.default_rng(args.seed)
    layouts = {"plan": planned.points}
    for k in range(args.random):
        layouts[f"random{k + 1}"] = grid[rng.choice(len(grid), 2, replace=False)]
    clean_new = truth.frf(np.vstack(list(layouts.values())))
    clean_old = truth.frf(original.points)
    delta, chi2 = {}, {}
    start = 0
    for k, (name, pts) in enumerate(layouts.items()):
        case = root / "case"
        points = np.vstack([original.points, pts])
        names = [*original.names, f"{name}_1", f"{name}_2"]
        clean = np.concatenate([clean_old, clean_new[:, :, start : start + 2]], axis=2)
        start += 2
        # New noise at every microphone: a new measurement campaign of six.
        data = truth.measure(points, names, 200 + k, clean=clean)
        write_csv_pair(data, case / f"sensors_{name}.csv", case / f"frf_{name}.csv")
        path = write_box_study_file(
            case / f"study_{name}.toml", 2, f"sensors_{name}.csv", f"frf_{name}.csv", FREQS
        )
        got = misfits(path)
        delta[name] = got["panel"] - got["absorber"]
        chi2[name] = got["panel χ²"] - got["absorber χ²"]
        print(
            f"  {name}: Σe²/β absorber {got['absorber']:.3g}, panel {got['panel']:.3g}, "
            f"Δ = {delta[name]:.3g}; χ² absorber {got['absorber χ²']:.3g}, panel "
            f"{got['panel χ²']:.3g}, Δχ² = {chi2[name]:.3g}"
        )
    rand = [v for k, v in delta.items() if k.startswith("random")]
    predicted = summary["separation"]
    print()
    print(f"cre plan: 2 microphones in {plan_seconds:.1f} s")
    print(f"{'Δ = Σe²/β panel − absorber':<34}{'measured':>10}{'goal':>8}{'predicted':>11}")
    pair = "absorber on z1 | panel on z1"
    print(
        f"{'four microphones':<34}{before['panel'] - before['absorber']:>10.3g}{'':>8}"
        f"{predicted['kept'][pair]:>11.3g}"
    )
    print(f"{'plan (4 + 2)':<34}{delta['plan']:>10.3g}{'>= 10':>8}{predicted['plan'][pair]:>11.3g}")
    print(
        f"{'median random (4 + 2)':<34}{np.median(rand):>10.3g}{'< 10':>8}"
        f"{predicted['random'][pair]:>11.3g}"
    )
    print(f"random pairs reaching {GOAL:g}: {sum(v >= GOAL for v in rand)} of {len(rand)}")
    rand2 = [v for k, v in chi2.items() if k.startswith("random")]
    print(
        f"the diagnosis' Δχ² (n_data Σe²/floor): plan {chi2['plan']:.3g}, median random "
        f"{np.median(rand2):.3g}, random pairs reaching {GOAL:g}: "
        f"{sum(v >= GOAL for v in rand2)} of {len(rand2)}"
    )
    print(f"CRE separation at the plan (noise-free, rivals refitted): {summary['cre_separation']}")


def main_bench(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--random", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    run(p.parse_args(argv))


if __name__ == "__main__":
    main_bench()
