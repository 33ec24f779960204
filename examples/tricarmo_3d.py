"""A TRICARMO-like 3D study (the seed paper's section 3), on synthetic data.

The built-in 3D cabin with a driver's seat, a loudspeaker on the dashboard,
ten microphones and one at the driver's ear. The reference seat has the
paper's Table 3 "measured" properties: thick foam (tortuosity 1.28,
σ = 9053 N·s·m⁻⁴) under an 8.25 mm top layer (tortuosity 1.16, σ = 7282),
porosity 0.98 and s_B = 1 for both; backrest 60 mm, cushion 55 mm. 1 % noise
is added. The two-stage update runs 50–350 Hz every 25 Hz from the paper's
initial guess (Ω = 1, q² = 1, σ = 10⁴, s_B = 1); stage 2 fits the backrest
and cushion together (intrinsic properties tied) with a two-layer
Delany–Bazley and a two-layer Wilson build-up, and compares them.

Outputs the analogues of the paper's Fig. 7/9 (FRF at the driver's ear and
accumulated error), Fig. 8 (admittances of both cushions), Table 2 (time
share of the stages) and Table 3 (true vs updated parameters).

Run ``python examples/tricarmo_3d.py [--quick] [--out FOLDER]``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from cre.admittance import BACKREST_THICKNESS, CUSHION_THICKNESS, seat_model
from cre.fem.forward import frequency_response
from cre.fem.geometry import cabin_3d, cabin_3d_microphones, driver_ear
from cre.fem.model import AcousticModel
from cre.functional import CreFunctional
from cre.reduced import ReducedCreFunctional, build_basis
from cre.update import (
    PARAMETER_TOLERANCE,
    CertifiedFitOptions,
    EnrichOptions,
    OperatingPoint,
    accumulated_error,
    certified_fit,
    comparison_table,
    enrich,
    fit_stage2,
    one_stage,
    plot_comparison,
    stage1,
    verify,
)
from cre.update.certificate import E2_TOLERANCE, PRESSURE_TOLERANCE

MATERIALS = {"cushion": ["seat_cushion"], "backrest": ["seat_backrest"]}
TOTAL = {"cushion": CUSHION_THICKNESS, "backrest": BACKREST_THICKNESS}
# Table 3, "measured" rows (tortuosity is Wilson's q²).
TRUTH = {
    "bottom_porosity": 0.98,
    "bottom_tortuosity": 1.28,
    "bottom_flow_resistivity": 9053.0,
    "bottom_shape_factor": 1.0,
    "top_porosity": 0.98,
    "top_tortuosity": 1.16,
    "top_flow_resistivity": 7282.0,
    "top_shape_factor": 1.0,
}
# The paper's initial guess, for both layers.
INITIAL = {
    f"{layer}_{k}": v
    for layer in ("top", "bottom")
    for k, v in {
        "porosity": 1.0,
        "tortuosity": 1.0,
        "flow_resistivity": 1e4,
        "shape_factor": 1.0,
    }.items()
}
GROUP = "cushion+backrest"


def seat_models(fluid_model: str) -> dict:
    """The two seat patches' build-ups for one equivalent-fluid model."""
    return {m: seat_model(TOTAL[m], fluid_model=fluid_model) for m in MATERIALS}


def run(
    mesh_size: float = 0.105,
    order: int = 2,
    n_microphones: int = 10,
    noise: float = 0.01,
    freqs: np.ndarray | None = None,
    seed: int = 0,
    reduced: bool = False,
    out: Path | None = None,
    one_stage_baseline: bool = False,
    tol_e2: float = E2_TOLERANCE,
    tol_pressure: float = PRESSURE_TOLERANCE,
    tol_parameters: float = PARAMETER_TOLERANCE,
) -> dict:
    """Synthetic measurements, the two-stage update, the comparison and the figures.

    With ``reduced=True`` both stages run on a reduced basis (built for the
    band, enriched once at the starting point), certified at every stage-1
    result and enriched until the fitted parameters are certified too
    (:func:`cre.update.certified_fit`); the result is checked against the
    full-order CRE at the frequencies where the certificate is weakest. With
    ``one_stage_baseline=True`` the paper's former one-stage method fits the
    same two-layer Wilson model to the same frequencies on the same
    functional, from the same start, and both are
    timed (``result["one_stage"]``). ``tol_e2`` and ``tol_pressure`` are the
    certificate's tolerances (relative error of ``e²`` and of the forward
    sensor pressures) for the reduced path, and ``tol_parameters`` the
    relative error its fitted parameters are certified to.
    """
    freqs = np.arange(50.0, 351.0, 25.0) if freqs is None else np.asarray(freqs, dtype=float)
    model = AcousticModel(cabin_3d(mesh_size=mesh_size), order=order)
    fluid = model.fluid
    sensors = np.vstack([cabin_3d_microphones(n_microphones, seed=seed), driver_ear()])
    names = [f"mic{i + 1}" for i in range(n_microphones)] + ["driver_ear"]
    excitation = {"dashboard": 1.0}
    wilson = seat_models("wilson")

    def seat_admittance(values):
        return {
            MATERIALS[m][0]: (lambda f, m=m: wilson[m].admittance(f, fluid, **values))
            for m in MATERIALS
        }

    clean = frequency_response(model, freqs, sensors, excitation, seat_admittance(TRUTH)).values
    rng = np.random.default_rng(seed + 1)
    sigma = noise * np.sqrt(np.mean(np.abs(clean) ** 2, axis=(0, 1)))  # per sensor
    shape = clean.shape
    measured = clean + sigma * (
        rng.standard_normal(shape) + 1j * rng.standard_normal(shape)
    ) / np.sqrt(2)

    args = (model, sensors, excitation, MATERIALS)
    start = {m: wilson[m].admittance(np.array([freqs[0]]), fluid, **INITIAL)[0] for m in MATERIALS}
    t0 = time.perf_counter()
    basis_info = None
    if reduced:
        basis = build_basis(
            model,
            (freqs[0], freqs[-1]),
            sensors=sensors,
            patches=[p for ps in MATERIALS.values() for p in ps],
        )
        functional = ReducedCreFunctional(*args, sigma=sigma, sensor_names=names, basis=basis)
        initial = {
            m: (lambda f, m=m: wilson[m].admittance(np.array([f]), fluid, **INITIAL)[0])
            for m in MATERIALS
        }
        # One round at the starting state, so that stage 1 begins on a basis
        # that has seen the band's residuals. Whether it holds there is not
        # checked: the certificates that decide are those at the stage-1
        # results (certified_fit), and one confirmation here cost 3 s at 59k.
        once = EnrichOptions(tol_e2=tol_e2, tol_pressure=tol_pressure, max_rounds=1, strict=False)
        enriched = enrich(functional, OperatingPoint(freqs, measured, initial), once)
        basis_info = {
            "size": basis.size,
            "modes": basis.n_modes,
            "seconds": time.perf_counter() - t0,
            "timings": dict(basis.timings),
            # Per certification: (r, worst e² error, worst pressure error, Hz enriched at).
            "enrichment": enriched.history,
        }
    else:
        functional = CreFunctional(*args, sigma=sigma, sensor_names=names)
    seconds: dict[str, float] = {}

    def fit_models(result, previous=None):
        out = {}
        for name in ("delany-bazley", "wilson"):
            ts = time.perf_counter()
            out[name] = fit_seat(name, result, fluid, None if previous is None else previous[name])
            seconds[name] = seconds.get(name, 0.0) + time.perf_counter() - ts
        return out

    basis_error = {}
    if reduced:
        # Certified at the stage-1 result (the basis was enriched at the start)
        # and enriched further until the fitted parameters are certified.
        tolerances = CertifiedFitOptions(
            tol_e2=tol_e2, tol_pressure=tol_pressure, tol_parameters=tol_parameters
        )
        done = certified_fit(
            functional, OperatingPoint(freqs, measured, start), fit_models, tolerances
        )
        s1, fits, basis_error = done.stage1, done.fits, done.basis_error
        t1 = time.perf_counter() - sum(seconds.values())
        basis_info["size"] = basis.size
        basis_info["stage1_runs"] = len(done.certifications)
        basis_info["enrichment_at_result"] = [r.history for r in done.certifications]
        # Per fit of the models: (r, worst estimated parameter error, Hz enriched at).
        basis_info["parameter_enrichment"] = done.history
        found = {p.frequency: p.admittance for p in s1.points}
        final = {m: (lambda f, m=m: found[float(f)][m]) for m in MATERIALS}
        # The last certification was made at this state.
        check = verify(
            functional,
            OperatingPoint(freqs, measured, final),
            certificate=done.certifications[-1].certificate,
        )
    else:
        s1 = stage1(functional, OperatingPoint(freqs, measured, start))
        t1 = time.perf_counter()
        fits = fit_models(s1)
        check = None
    stage1_time = t1 - t0
    total = stage1_time + sum(seconds.values())
    baseline = None
    if one_stage_baseline:
        ts = time.perf_counter()
        wilson_start = {f"{GROUP}.{k}": v for k, v in INITIAL.items()}
        one = one_stage(
            functional, freqs, measured, wilson, start=wilson_start, tie=[list(MATERIALS)]
        )
        t_one = time.perf_counter() - ts
        # Like with like: the CRE evaluations of each method on the same functional,
        # from the same start. The two-stage side is the stage-1 solves (without the
        # basis and its certificates, which neither method's own work needs twice)
        # plus the Wilson fit; the Delany-Bazley fit is the model comparison.
        two = sum(p.seconds for p in s1.points) + seconds["wilson"]
        # Σe² of the two-stage Wilson result on the same functional: the
        # one-stage method minimizes exactly this, so it can only be lower.
        two_e2 = sum(
            functional.evaluate(
                f,
                measured[i],
                {m: fits["wilson"].admittance(np.array([f]), m)[0] for m in MATERIALS},
            ).total
            for i, f in enumerate(freqs)
        )
        baseline = {
            "values": {k.split(".", 1)[1]: v for k, v in one.values.items()},
            "seconds": t_one,
            "evaluations": one.evaluations,
            "iterations": one.iterations,
            "converged": one.converged,
            "e2": float(one.e2),
            "two_stage_e2": float(two_e2),
            "two_stage_seconds": two,
            "two_stage_evaluations": sum(p.evaluations for p in s1.points),
            "speed_up": t_one / two,
        }
    best = min(fits.values(), key=lambda f: f.aic)
    updated = {k.split(".", 1)[1]: v for k, v in fits["wilson"].values.items()}

    result = {
        "n_dofs": model.n_dofs,
        "freqs": freqs.tolist(),
        "stage1": [p.to_dict() for p in s1.points],
        "fits": {
            k: f.to_dict() | ({"basis_error": basis_error[k]} if reduced else {})
            for k, f in fits.items()
        },
        "best_model": best.label,
        "table2_time_share_percent": {
            "stage 1": 100 * stage1_time / total,
            "stage 2 (Delany-Bazley)": 100 * seconds["delany-bazley"] / total,
            "stage 2 (Wilson)": 100 * seconds["wilson"] / total,
        },
        "table3": {
            k: {
                "true": TRUTH[k],
                "updated": updated[k],
                "ci95": fits["wilson"].ci95[f"{GROUP}.{k}"],
            }
            for k in TRUTH
        },
        "comparison": comparison_table(list(fits.values())),
        "seconds": {"stage1": stage1_time, **{f"stage2 {k}": v for k, v in seconds.items()}},
        "reduced_basis": basis_info,
        "one_stage": baseline,
        "full_order_check": None
        if check is None
        else {
            "freqs": check.freqs.tolist(),
            "e2_error": check.e2_error.tolist(),
            "e2_estimate": check.e2_estimate.tolist(),
        },
    }
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        dense = np.linspace(freqs[0], freqs[-1], 4 * (len(freqs) - 1) + 1)
        frf = {
            "undamped": frequency_response(model, dense, sensors[-1:], excitation, {}).values,
            "initial": frequency_response(
                model, dense, sensors[-1:], excitation, seat_admittance(INITIAL)
            ).values,
            "updated": frequency_response(
                model,
                dense,
                sensors[-1:],
                excitation,
                {MATERIALS[m][0]: (lambda f, m=m: best.admittance(f, m)) for m in MATERIALS},
            ).values,
            "measured (no noise)": frequency_response(
                model, dense, sensors[-1:], excitation, seat_admittance(TRUTH)
            ).values,
        }
        acc = {
            k: accumulated_error(dense, frf["measured (no noise)"], v)[-1, 0, 0]
            for k, v in frf.items()
            if k != "measured (no noise)"
        }
        result["accumulated_error_at_350Hz"] = {k: float(v) for k, v in acc.items()}
        plot_figures(dense, frf, s1, wilson, best, fluid, out)
        for m in MATERIALS:
            plot_comparison(s1, list(fits.values()), m, out / f"stage2_{m}.png")
        (out / "tricarmo_3d.json").write_text(json.dumps(result, indent=2, default=float))
    return result


def fit_seat(name: str, s1, fluid, previous=None):
    """The two-layer seat model ``name`` fitted to the tied cushion and backrest:
    from the initial values and random starts, or from ``previous`` alone (a fit
    to stage-1 values that have moved little since)."""
    models = seat_models(name)
    own = [f"{GROUP}.{p}" for p in models["cushion"].parameter_names]
    key_start = {f"{GROUP}.{k}": v for k, v in INITIAL.items() if f"{GROUP}.{k}" in own}
    if previous is not None:
        return fit_stage2(
            s1,
            models,
            tie=[list(MATERIALS)],
            fluid=fluid,
            n_starts=1,
            start=previous.values,
            label=f"two-layer {name}",
        )
    return fit_stage2(
        s1, models, tie=[list(MATERIALS)], fluid=fluid, start=key_start, label=f"two-layer {name}"
    )


def plot_figures(dense, frf, s1, wilson, best, fluid, out: Path) -> None:
    """Fig. 7/9 (FRF at the driver's ear, accumulated error) and Fig. 8 (admittances)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    reference = frf["measured (no noise)"][:, 0, 0]
    for label, values in frf.items():
        top.plot(dense, 20 * np.log10(np.abs(values[:, 0, 0])), label=label)
        if label != "measured (no noise)":
            bottom.plot(dense, accumulated_error(dense, reference, values[:, 0, 0]), label=label)
    top.set_ylabel("|p/u| at the driver's ear (dB re 1 Pa·s/m)")
    bottom.set_ylabel("accumulated L² error")
    bottom.set_xlabel("frequency (Hz)")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fig7_9_driver_ear.png", dpi=120)
    plt.close(fig)

    rho_c = fluid.density * fluid.sound_speed
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for k, m in enumerate(MATERIALS):
        true = wilson[m].admittance(dense, fluid, **TRUTH) * rho_c
        upd = best.admittance(dense, m) * rho_c
        pts = s1.admittance(m) * rho_c
        err = s1.uncertainty(m) * rho_c
        for ax, part, e in ((axes[0], np.real, err.real), (axes[1], np.imag, err.imag)):
            ax.plot(dense, part(true), color=f"C{k}", ls="--", label=f"{m}: true")
            ax.plot(dense, part(upd), color=f"C{k}", label=f"{m}: updated")
            ax.errorbar(
                s1.freqs,
                part(pts),
                yerr=np.nan_to_num(e),
                fmt="o",
                color=f"C{k}",
                ms=3,
                label=f"{m}: stage 1",
            )
    for ax, title in zip(axes, ("Re ρc·A", "Im ρc·A"), strict=True):
        ax.set_title(title)
        ax.set_xlabel("frequency (Hz)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "fig8_seat_admittance.png", dpi=120)
    plt.close(fig)


#: Settings for tests and smoke runs.
QUICK = dict(mesh_size=0.2, order=1, freqs=np.arange(50.0, 351.0, 50.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse P1 mesh, 50 Hz steps")
    parser.add_argument("--out", type=Path, default=Path("results/tricarmo_3d"))
    parser.add_argument("--mesh-size", type=float, default=None, help="element size, m")
    parser.add_argument("--full-order", action="store_true", help="no reduced basis")
    parser.add_argument(
        "--one-stage",
        action="store_true",
        help="also run the paper's one-stage baseline and time both",
    )
    parser.add_argument(
        "--tol-e2",
        type=float,
        default=E2_TOLERANCE,
        help="certified relative error of e² on the reduced path",
    )
    parser.add_argument(
        "--tol-pressure",
        type=float,
        default=PRESSURE_TOLERANCE,
        help="certified relative error of the sensor pressures",
    )
    parser.add_argument(
        "--tol-parameters",
        type=float,
        default=PARAMETER_TOLERANCE,
        help="certified relative error of the fitted parameters",
    )
    parser.add_argument(
        "--no-figures",
        action="store_true",
        help="skip the dense FRF sweeps and figures (4 × 49 full-order solves)",
    )
    args = parser.parse_args()
    kwargs = dict(QUICK) if args.quick else {}
    if args.mesh_size:
        kwargs["mesh_size"] = args.mesh_size
    out = None if args.no_figures else args.out
    result = run(
        out=out,
        reduced=not args.full_order,
        one_stage_baseline=args.one_stage,
        tol_e2=args.tol_e2,
        tol_pressure=args.tol_pressure,
        tol_parameters=args.tol_parameters,
        **kwargs,
    )
    print(result["comparison"])
    for k, v in result["table3"].items():
        print(
            f"{k:26s} true {v['true']:10.4g}  updated {v['updated']:10.4g}  "
            f"95% CI [{v['ci95'][0]:.4g}, {v['ci95'][1]:.4g}]"
        )
    print(
        "time share (%):", {k: round(v, 1) for k, v in result["table2_time_share_percent"].items()}
    )
    print("seconds:", {k: round(v, 1) for k, v in result["seconds"].items()})
    if result["one_stage"]:
        one = result["one_stage"]
        print(
            f"one-stage baseline: {one['seconds']:.2f} s, {one['evaluations']} CRE evaluations, "
            f"{one['iterations']} iterations (converged: {one['converged']}); two-stage "
            f"(stage-1 solves + Wilson fit): {one['two_stage_seconds']:.2f} s, "
            f"{one['two_stage_evaluations']} CRE evaluations: {one['speed_up']:.1f}x faster; "
            f"Σe² one-stage {one['e2']:.6g}, two-stage {one['two_stage_e2']:.6g}"
        )
        for k, v in one["values"].items():
            print(f"  one-stage {k:26s} {v:10.4g}  (true {TRUTH[k]:.4g})")
    if result["full_order_check"]:
        print("reduced basis:", result["reduced_basis"])
        print("full-order check (relative e2 error):", result["full_order_check"]["e2_error"])


if __name__ == "__main__":
    main()
