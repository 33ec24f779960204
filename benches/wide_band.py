"""The TRICARMO-like two-stage update over a wider band at 146k P2 unknowns.

    python benches/wide_band.py                            # 146k, 50-350 and 50-500 Hz
    python benches/wide_band.py --mesh-size 0.105          # 21k, for a quick look
    python benches/wide_band.py --bands 50:500

The seed paper's 2D validation goes to 500 Hz; the 3D study of
``examples/tricarmo_3d.py`` stops at 350 Hz. Below 1.5 × 500 Hz the cabin has
about three times as many rigid-cavity modes as below 1.5 × 350 Hz, so the
reduced basis grows and its dense algebra with it (``r³``). For each band
(25 Hz steps) this runs the example's whole update on the certified reduced
basis in a process of its own: the basis (modes, static corrections,
enrichment), stage 1 certified at its result, the Delany-Bazley and
two-layer Wilson fits certified to their parameters, and the full-order check
at the frequencies where the certificate is weakest. It prints the time of
each part, the basis, the check's worst relative ``e²`` difference, how many
of the true Wilson parameters lie in the 95 % intervals of the fit, and the
process' peak resident memory
(``VmHWM``; the synthetic measurements are made first, by full-order solves,
and counted apart).

With ``--workers 1,2`` the top band is also run as a user runs it, ``cre
update`` on a study folder (mesh, CSV pair, study file), once per number of
local worker processes: the command adds the forward check, the FRFs before
and after the update at every frequency on the full order, which is what the
workers share out (on the reduced basis stage 1 runs in one process).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
STEP = 25.0


def one(mesh_size: float, low: float, high: float) -> dict:
    """One update in this process: its figures as a dict."""
    import warnings

    sys.path.insert(0, str(HERE))
    from peak_memory import reset_peak, status_kib
    from update_speedup import tricarmo_example

    warnings.simplefilter("ignore")
    example = tricarmo_example()
    freqs = np.arange(low, high + 1e-9, STEP)
    reset_peak()
    t0 = time.perf_counter()
    res = example.run(mesh_size=mesh_size, freqs=freqs, reduced=True, out=None)
    wall = time.perf_counter() - t0
    update = sum(res["seconds"].values())
    basis = res["reduced_basis"]
    table = res["table3"]
    inside = sum(v["ci95"][0] <= v["true"] <= v["ci95"][1] for v in table.values())
    return {
        "n_dofs": res["n_dofs"],
        "band": [low, high],
        "n_freqs": len(freqs),
        "wall": wall,
        "update": update,
        "measurements": wall - update,
        "basis_seconds": basis["seconds"],
        "stage1": res["seconds"]["stage1"],
        "stage2": update - res["seconds"]["stage1"],
        "r": basis["size"],
        "modes": basis["modes"],
        "check_freqs": res["full_order_check"]["freqs"],
        "check_e2": max(abs(e) for e in res["full_order_check"]["e2_error"]),
        "inside": inside,
        "n_parameters": len(table),
        "peak_mib": status_kib("VmHWM") / 1024,
    }


def cli(mesh_size: float, low: float, high: float, workers: list[int]) -> list[dict]:
    """``cre update`` on a study of the band, once per number of workers."""
    import resource
    import tempfile

    sys.path.insert(0, str(HERE))
    import plan_time

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        t0 = time.perf_counter()
        n = plan_time.write_study(folder, mesh_size, np.arange(low, high + 1e-9, STEP))
        study = folder / "study.toml"
        written = time.perf_counter() - t0
        run = "import sys; from cre.cli import main; sys.exit(main(sys.argv[1:]))"
        for w in workers:
            out = folder / f"update_{w}"
            t0 = time.perf_counter()
            subprocess.run(
                [
                    sys.executable,
                    "-W",
                    "ignore",
                    "-c",
                    run,
                    "update",
                    str(study),
                    "-o",
                    str(out),
                    "--workers",
                    str(w),
                ],
                check=True,
                stdout=subprocess.DEVNULL,
            )
            wall = time.perf_counter() - t0
            timing = json.loads((out / "update.json").read_text())["timing"]
            rows.append(
                {
                    "workers": w,
                    "n_dofs": n,
                    "wall": wall,
                    "stage1": timing["stage1_seconds"],
                    "stage2": timing["stage2_seconds"],
                    "forward": timing["forward_check_seconds"],
                    "executor": timing["executor"],
                    # The largest of the processes that have ended so far, MiB.
                    "peak_mib": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
                    "study_seconds": written,
                }
            )
            print(f"cre update --workers {w}: {wall:.0f} s", flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh-size", type=float, default=0.052, help="element size, m (146k P2)")
    ap.add_argument("--bands", default="50:350,50:500", help="bands low:high, Hz")
    ap.add_argument(
        "--workers", default="", help="also run cre update on the top band with these workers"
    )
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        low, high = (float(x) for x in args.one.split(":"))
        print(json.dumps(one(args.mesh_size, low, high)))
        return
    rows = []
    for band in args.bands.split(","):
        out = subprocess.run(
            [sys.executable, __file__, "--mesh-size", str(args.mesh_size), "--one", band],
            capture_output=True,
            text=True,
            check=True,
        )
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
        r = rows[-1]
        print(f"{band} Hz: {r['n_dofs']} unknowns, update {r['update']:.0f} s", flush=True)
    print()
    print(
        "| band (Hz) | frequencies | unknowns | modes | r | basis (s) | stage 1 (s) | "
        "stage 2 (s) | update (s) | full-order check, worst rel. e² | true Wilson "
        "parameters in their 95 % intervals | peak memory (MiB) | measurements (s) |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|")
    for r in rows:
        print(
            f"| {r['band'][0]:g}-{r['band'][1]:g} | {r['n_freqs']} | {r['n_dofs']} | "
            f"{r['modes']} | {r['r']} | {r['basis_seconds']:.1f} | {r['stage1']:.1f} | "
            f"{r['stage2']:.1f} | {r['update']:.1f} | {r['check_e2']:.1e} at "
            f"{len(r['check_freqs'])} frequencies | {r['inside']} of {r['n_parameters']} | "
            f"{r['peak_mib']:.0f} | "
            f"{r['measurements']:.0f} |"
        )
    print(
        "\nThe basis' time is part of stage 1's. Peak memory includes the synthetic "
        "measurements' full-order solves, made first in the same process."
    )
    if not args.workers:
        return
    low, high = (float(x) for x in args.bands.split(",")[-1].split(":"))
    runs = cli(args.mesh_size, low, high, [int(w) for w in args.workers.split(",")])
    print(
        f"\n`cre update` on the study of {low:g}-{high:g} Hz ({runs[0]['n_dofs']} unknowns; "
        f"writing it, with its measurements, took {runs[0]['study_seconds']:.0f} s):\n"
    )
    print(
        "| workers | executor | stage 1 (s) | stage 2 (s) | forward check (s) | whole command (s) "
        "| largest process so far (MiB) |"
    )
    print("|---:|---|---:|---:|---:|---:|---:|")
    for r in runs:
        print(
            f"| {r['workers']} | {r['executor']} | {r['stage1']:.1f} | {r['stage2']:.1f} | "
            f"{r['forward']:.1f} | {r['wall']:.1f} | {r['peak_mib']:.0f} |"
        )


if __name__ == "__main__":
    main()
