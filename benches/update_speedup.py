"""The TRICARMO-like two-stage update on the reduced basis and on the full order, in one run.

This measures the speed-up of the reduced two-stage update over the
full-order path (C), and its accuracy, in the same run. This
script runs ``examples/tricarmo_3d.py``'s update twice on the same mesh, the
same synthetic measurements and the same start: first on the certified
reduced basis (basis, enrichment and certification included), once per
certificate tolerance asked for, then on the full-order CRE. It reports the
times with their split, the largest relative difference of the stage-1
admittances (every frequency and material) and of the two-layer Wilson
parameters of stage 2 from the full-order answer, and beside the latter the
difference each reduced run estimates without the full order (the
certificate's admittance shift carried through the fit).

    python benches/update_speedup.py --mesh-size 0.072    # 59k P2 dofs, 15-40 minutes
    python benches/update_speedup.py --tolerances 0.01:1e-3:1e-3,0.01:1e-3:1,1e-3:1e-4:1
    python benches/update_speedup.py --quick              # coarse P1 mesh, seconds

Nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import time
from pathlib import Path

import numpy as np

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "tricarmo_3d.py"


def tricarmo_example():
    """``examples/tricarmo_3d.py`` as a module."""
    spec = importlib.util.spec_from_file_location("tricarmo_3d", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _admittances(result: dict) -> np.ndarray:
    """Stage-1 admittances as an array (frequency × material), in the result's order."""
    return np.array(
        [
            [complex(*v) if isinstance(v, list) else complex(v) for v in p["admittance"].values()]
            for p in result["stage1"]
        ]
    )


def compare(reduced: dict, full: dict) -> dict:
    """Largest relative differences between the two runs' answers."""
    ar, af = _admittances(reduced), _admittances(full)
    wr, wf = reduced["fits"]["wilson"]["values"], full["fits"]["wilson"]["values"]
    out = {
        "stage1_admittance": float(np.max(np.abs(ar - af) / np.abs(af))),
        "wilson_parameters": {k: abs(wr[k] - wf[k]) / abs(wf[k]) for k in wf},
        # Signed, full minus reduced: what the reduced run's own estimate predicts.
        "wilson_full_minus_reduced": {k: (wf[k] - wr[k]) / abs(wr[k]) for k in wf},
    }
    estimate = reduced["fits"]["wilson"].get("basis_error")
    if estimate is not None:
        out["wilson_estimated"] = {k: estimate[k] / abs(wr[k]) for k in wf}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mesh-size", type=float, default=0.072, help="element size, m")
    parser.add_argument("--quick", action="store_true", help="coarse P1 mesh, 50 Hz steps")
    parser.add_argument(
        "--tolerances",
        default="0.01:1e-3:1e-3",
        help="certificate tolerances of the reduced runs, "
        "e²:pressure:parameters, comma-separated (default: the "
        "library's 0.01:1e-3:1e-3; 1 as the last turns the parameters' "
        "certificate off)",
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args()
    example = tricarmo_example()
    kwargs = dict(example.QUICK) if args.quick else {"mesh_size": args.mesh_size}
    tolerances = [tuple(float(t) for t in group.split(":")) for group in args.tolerances.split(",")]
    bad = [t for t in tolerances if len(t) != 3]
    if bad:
        parser.error(f"--tolerances takes e²:pressure:parameters groups, got {args.tolerances!r}")
    plan = [
        (
            f"reduced, tol {t[0]:g}/{t[1]:g}/{t[2]:g}",
            dict(reduced=True, tol_e2=t[0], tol_pressure=t[1], tol_parameters=t[2]),
        )
        for t in tolerances
    ] + [("full order", dict(reduced=False))]
    runs, wall = {}, {}
    for name, options in plan:
        t = time.perf_counter()
        runs[name] = example.run(**options, **kwargs)
        wall[name] = time.perf_counter() - t
    full = runs["full order"]
    totals = {}
    for name, res in runs.items():
        totals[name] = sum(v for k, v in res["seconds"].items())
    print(f"### Two-stage update, reduced against full order ({full['n_dofs']:,} dofs)\n")
    print(
        "| path | stage 1 (s) | stage 2 (s) | update (s) | speed-up | stage-1 evaluations "
        "| r | stage-1 admittances | Wilson parameters |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    diffs = {}
    for name, res in runs.items():
        stage1 = res["seconds"]["stage1"]
        evaluations = sum(p["evaluations"] for p in res["stage1"])
        r = res["reduced_basis"]["size"] if res["reduced_basis"] else "—"
        diff = diffs[name] = compare(res, full)
        worst = max(diff["wilson_parameters"].values())
        print(
            f"| {name} | {stage1:.1f} | {totals[name] - stage1:.1f} | {totals[name]:.1f} "
            f"| {totals['full order'] / totals[name]:.1f}× | {evaluations} | {r} "
            f"| {diff['stage1_admittance']:.1e} | {worst:.1e} |"
        )
    print("\nLast two columns: largest relative difference from the full-order answer.")
    for name, diff in diffs.items():
        if name != "full order":
            print(
                f"\n{name}, two-layer Wilson parameters, (full − reduced) / reduced, "
                "measured and as the reduced run estimates it from its certificate:"
            )
            for k, v in diff["wilson_full_minus_reduced"].items():
                print(f"  {k:40s} {v: .2e}  {diff['wilson_estimated'][k]: .2e}")
    print(
        "\nscript wall time including the synthetic measurements: "
        + ", ".join(f"{name} {t:.0f} s" for name, t in wall.items())
    )
    if args.json:
        args.json.write_text(
            json.dumps(
                {"totals": totals, "difference": diffs, "runs": runs}, indent=2, default=float
            )
        )


if __name__ == "__main__":
    main()
