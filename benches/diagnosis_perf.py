"""Time the full ``suggest`` on the 3D cabin with a hidden absorber.

    python benches/diagnosis_perf.py [--mesh-size 0.12] [--order 1] [--freqs 13] [--reduced]
                                     [--data FILE.npz]

Prints the size, the time of each step and the answer. The target
is about 60k unknowns and 13 frequencies in under 2 minutes.
"""

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

from cre.admittance import get_model
from cre.diagnosis.problem import Problem
from cre.diagnosis.suggest import suggest
from cre.fem.fluid import Fluid
from cre.fem.forward import frequency_response
from cre.fem.geometry import cabin_3d, cabin_3d_microphones
from cre.fem.model import AcousticModel
from cre.functional import CreFunctional
from cre.reduced import build_basis
from cre.update import certified_functional


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mesh-size", type=float, default=0.12)
    ap.add_argument("--order", type=int, default=1)
    ap.add_argument("--freqs", type=int, default=13)
    ap.add_argument("--sensors", type=int, default=12)
    ap.add_argument(
        "--reduced",
        action="store_true",
        help="suggest on a certified reduced basis (every patch a candidate)",
    )
    ap.add_argument(
        "--candidate-vectors",
        type=int,
        default=16,
        help="sketch vectors of the patches that are candidates only",
    )
    ap.add_argument(
        "--data",
        metavar="FILE.npz",
        help="keep the noise-free synthetic FRFs here and reuse them when the "
        "file matches the size (at 59k they take 13 full solves)",
    )
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    fluid = Fluid.air(20.0)
    t0 = time.perf_counter()
    model = AcousticModel(cabin_3d(mesh_size=args.mesh_size), order=args.order, fluid=fluid)
    print(
        f"cabin: {model.n_dofs} dofs (P{args.order}, h = {args.mesh_size} m), "
        f"built in {time.perf_counter() - t0:.1f} s"
    )
    sensors = cabin_3d_microphones(args.sensors, seed=1)
    freqs = np.linspace(50.0, 250.0, args.freqs)
    seat = get_model("miki").fix(thickness=0.05)
    nominal = {
        p: (lambda f: seat.admittance(f, fluid, flow_resistivity=15e3))
        for p in ("seat_cushion", "seat_backrest")
    }
    miki = get_model("miki")
    truth = dict(
        nominal, roof=lambda f: miki.admittance(f, fluid, flow_resistivity=9e3, thickness=0.04)
    )
    h = _synthetic(args.data, model, freqs, sensors, truth)
    sigma = 0.02 * np.sqrt(np.mean(np.abs(h) ** 2, axis=(0, 1)))
    rng = np.random.default_rng(0)
    h = h + sigma * (rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)) / 2**0.5
    args_fx = (model, sensors, {"dashboard": 1.0}, {"seat": ["seat_cushion", "seat_backrest"]})
    t = time.perf_counter()
    if args.reduced:
        # Every patch is a candidate target, so every patch gets static corrections.
        seat_patches = ["seat_cushion", "seat_backrest"]
        basis = build_basis(model, (freqs[0], freqs[-1]), sensors=sensors, patches=seat_patches)
        basis.add_patches(model.patch_names, patch_vectors=args.candidate_vectors)
        tb = time.perf_counter() - t
        fx, done = certified_functional(*args_fx, freqs, h, fixed=nominal, basis=basis, sigma=sigma)
        steps = ", ".join(f"{k} {v:.1f}" for k, v in basis.timings.items())
        te = time.perf_counter() - t - tb
        print(
            f"reduced basis: r = {basis.size} ({basis.n_modes} modes), built in {tb:.1f} s "
            f"({steps}), enriched in {te:.1f} s ({done.rounds} rounds)"
        )
    else:
        fx = CreFunctional(*args_fx, sigma=sigma)
    t_basis = time.perf_counter() - t
    pb = Problem(fx, freqs, h)
    state = pb.nominal_state(nominal)
    t = time.perf_counter()
    r = pb.evaluate_at(0, state)
    print(f"one CRE evaluation: {time.perf_counter() - t:.3f} s (e2/floor {r.normalized:.3g})")
    t = time.perf_counter()
    steps = []
    res = suggest(pb, state, progress=lambda s, d, n: steps.append((s, time.perf_counter() - t)))
    total = time.perf_counter() - t
    for (s, at), (_, nxt) in zip(steps, steps[1:] + [("end", total)], strict=True):
        print(f"  {s:<32} {nxt - at:6.1f} s")
    print(
        f"suggest: {total:.1f} s for {len(freqs)} frequencies"
        + (f"; with the basis {total + t_basis:.1f} s" if args.reduced else "")
    )
    for f, er, ef in res.full_order_check:
        print(
            f"  full-order check at {f:g} Hz: e² reduced {er:.6g}, full {ef:.6g} "
            f"(rel. {abs(er - ef) / abs(ef):.1e})"
        )
    print(res.text.split("To add it")[0])


def _synthetic(path, model, freqs, sensors, truth):
    """The reference model's FRFs, from ``path`` when it holds the same problem."""
    key = np.array([model.n_dofs, len(freqs), len(sensors)], dtype=float)
    if path and Path(path).is_file():
        saved = np.load(path)
        if np.array_equal(saved["key"], key) and np.array_equal(saved["freqs"], freqs):
            print(f"synthetic FRFs read from {path}")
            return saved["h"]
    t = time.perf_counter()
    h = frequency_response(model, freqs, sensors, {"dashboard": 1.0}, truth).values
    print(f"synthetic FRFs computed in {time.perf_counter() - t:.1f} s")
    if path:
        np.savez(path, key=key, freqs=freqs, h=h)
    return h


if __name__ == "__main__":
    main()
