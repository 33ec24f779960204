"""The documented workflow timed on blind data: ``cre update``, then ``cre diagnose`` into it.

    python benches/workflow_time.py                          # 3k and 10k P2 unknowns
    python benches/workflow_time.py --mesh-sizes 0.075 --cases absorber,warm_air

The data come from the independent truth of the hidden-effect tests
(scikit-fem P2 on its own structured mesh of the ten-wall box, 2 % noise,
8 frequencies 50-250 Hz, 12 microphones; tests/helpers/truth_cases.py); the
study declares the carpet at a nominal flow resistivity the update has to
correct and knows nothing of the hidden effect. For each mesh size of cre's
model and each case, the two commands run in a process of their own, as a
user runs them; the table gives the model's size, each command's time, the
basis each chose by cost, and the diagnosis' answer with the misfit it
leaves. The goal is update plus diagnosis under 2 minutes at 10k unknowns.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

#: The hidden effects timed (names of tests/test_diagnosis_blind.py's cases).
CASES = ("absorber", "warm_air")


def truth_of(name: str):
    from helpers.truth_cases import Truth, with_walls

    if name == "absorber":
        law = ("y1_back", "miki", (("flow_resistivity", 8000.0), ("thickness", 0.04)))
        return with_walls(Truth(), law)
    if name == "warm_air":
        return Truth(temperature=34.0)
    if name == "control":
        return Truth()
    raise SystemExit(f"unknown case {name!r}: absorber, warm_air or control")


def command(*argv) -> float:
    """Seconds of one ``cre`` command in a fresh process."""
    t0 = time.perf_counter()
    run = "import sys; from cre.cli import main; sys.exit(main(sys.argv[1:]))"
    subprocess.run(
        [sys.executable, "-W", "ignore", "-c", run, *map(str, argv)],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return time.perf_counter() - t0


def main() -> None:
    from helpers.truth_cases import measure, write_study

    from cre.study import load_study

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh-sizes", default="0.12,0.075", help="cre's element sizes, m")
    ap.add_argument("--cases", default=",".join(CASES))
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="workflow_time_"))
    rows = []
    for case in args.cases.split(","):
        data = measure(truth_of(case), 0.02, 0)
        for size in (float(s) for s in args.mesh_sizes.split(",")):
            folder = root / f"{case}_{size:g}"
            study = write_study(folder, data, mesh_size=size)
            out = folder / "results"
            t_update = command("update", study.path, "-o", out)
            t_diagnose = command("diagnose", study.path, "-o", out)
            update = json.loads((out / "update.json").read_text())
            diagnosis = json.loads((out / "diagnosis.json").read_text())
            best = diagnosis["candidates"][0] if diagnosis["candidates"] else None
            answer = best["label"] if diagnosis["answer"]["found"] else "nothing worth adding"
            after = best["misfit_after"] if best else diagnosis["misfit"]["normalized"]
            rows.append(
                (
                    case,
                    load_study(study.path).acoustic_model().n_dofs,
                    t_update,
                    "reduced" if update.get("reduced") else "full",
                    t_diagnose,
                    "reduced" if diagnosis["basis"]["reduced"] else "full",
                    answer,
                    diagnosis["misfit"]["normalized"],
                    after,
                )
            )
            print(f"{case}, h = {size:g}: {rows[-1][1]} unknowns, {answer}", flush=True)
    print()
    print(
        "| case | unknowns | cre update (s) | its basis | cre diagnose (s) | its basis | "
        "both (s) | answer | misfit before → after (× floor) |"
    )
    print("|---|---:|---:|---|---:|---|---:|---|---|")
    for case, n, tu, bu, td, bd, answer, before, after in rows:
        print(
            f"| {case} | {n} | {tu:.1f} | {bu} | {td:.1f} | {bd} | {tu + td:.1f} | {answer} | "
            f"{before:.3g} → {after:.3g} |"
        )


if __name__ == "__main__":
    main()
