"""Draw the admittance plots of docs/admittance.md (one figure per model family).

Run from the repository root::

    PYTHONPATH=python python docs/make_admittance_plots.py

Writes ``docs/img/admittance_<family>.png``: the real and imaginary parts of
the normalized surface admittance ρc·A_n and the normal-incidence absorption
coefficient α, 50 Hz–5 kHz (``--out DIR`` writes elsewhere). With ``--table``
it prints the Markdown table of registered models and their parameters instead.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

try:
    import cre.admittance as ad
except ImportError:  # run without PYTHONPATH: use the checkout's package
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))
    import cre.admittance as ad
from cre.fem.fluid import Fluid  # noqa: E402

FLUID = Fluid()
FREQS = np.geomspace(50.0, 5000.0, 400)
OUT = Path(__file__).resolve().parent / "img"
FOAM = dict(porosity=0.98, tortuosity=1.1, flow_resistivity=1.5e4, shape_factor=1.2)
SKIN = dict(porosity=0.9, tortuosity=1.6, flow_resistivity=8e4, shape_factor=0.8)
JCA_FOAM = dict(
    porosity=0.98, tortuosity=1.1, flow_resistivity=1.5e4, viscous_length=1e-4, thermal_length=3e-4
)


def _curves(model_name, cases):
    """(label, admittance, mask of the model's validity) for each parameter set."""
    model = ad.get_model(model_name)
    out = []
    for label, params in cases:
        with warnings.catch_warnings():
            # Delany-Bazley is drawn outside its range on purpose (dotted there).
            warnings.simplefilter("ignore", ad.ValidityRangeWarning)
            a = model.admittance(FREQS, FLUID, **params)
        valid = np.ones(FREQS.shape, dtype=bool)
        if model_name == "delany-bazley":
            x = FLUID.density * FREQS / params["flow_resistivity"]
            valid = (x > 0.01) & (x < 1.0)
        out.append((label, a, valid))
    return out


def _figure(family, title, curves, out=OUT):
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True)
    for (label, a, valid), color in zip(
        curves, plt.cm.viridis(np.linspace(0, 0.85, len(curves))), strict=True
    ):
        beta = ad.normalized_admittance(a, FLUID)
        alpha = ad.absorption_from_admittance(a, FLUID)
        for ax, y in zip(axes, (beta.real, beta.imag, alpha), strict=True):
            ax.plot(FREQS, np.where(valid, y, np.nan), color=color, label=label)
            if not valid.all():
                ax.plot(FREQS, np.where(valid, np.nan, y), color=color, ls=":", lw=1)
    for ax, ylabel in zip(axes, ("Re ρc·A_n", "Im ρc·A_n", "α (normal incidence)"), strict=True):
        ax.set_xscale("log")
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
    axes[2].set_ylim(0, 1)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"admittance_{family}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


FAMILIES = {
    "delany_bazley": (
        "Delany–Bazley, 50 mm on a rigid wall (dotted: outside 0.01 < ρf/σ < 1)",
        "delany-bazley",
        [(f"σ = {s:g}", dict(flow_resistivity=s, thickness=0.05)) for s in (5e3, 2e4, 1e5)],
    ),
    "miki": (
        "Miki, 50 mm on a rigid wall",
        "miki",
        [(f"σ = {s:g}", dict(flow_resistivity=s, thickness=0.05)) for s in (5e3, 2e4, 1e5)],
    ),
    "wilson": (
        "Wilson (4 parameters), Ω = 0.98, q² = 1.1, σ = 15 000, 50 mm",
        "wilson",
        [(f"s_B = {sb:g}", dict(FOAM, shape_factor=sb, thickness=0.05)) for sb in (0.3, 1.0, 3.0)],
    ),
    "wilson_1": (
        "Wilson, one-parameter (Delany–Bazley equivalent), 50 mm",
        "wilson-1",
        [(f"σ = {s:g}", dict(flow_resistivity=s, thickness=0.05)) for s in (5e3, 2e4, 1e5)],
    ),
    "jca": (
        "Johnson–Champoux–Allard, φ = 0.98, α∞ = 1.1, σ = 15 000, Λ' = 3Λ",
        "jca",
        [
            (
                f"Λ = {lv * 1e6:g} μm",
                dict(JCA_FOAM, viscous_length=lv, thermal_length=3 * lv, thickness=0.05),
            )
            for lv in (3e-5, 1e-4, 3e-4)
        ],
    ),
    "seat": (
        "Seat: Wilson foam under an 8.25 mm foam-and-fabric layer (paper §3.2)",
        "two-layer-wilson",
        [
            (
                f"total {total * 1e3:g} mm",
                {
                    **{f"top_{k}": v for k, v in SKIN.items()},
                    **{f"bottom_{k}": v for k, v in FOAM.items()},
                    "top_thickness": ad.SEAT_TOP_THICKNESS,
                    "bottom_thickness": total - ad.SEAT_TOP_THICKNESS,
                },
            )
            for total in (ad.CUSHION_THICKNESS, ad.BACKREST_THICKNESS, 0.1)
        ],
    ),
    "panel": (
        "Panel on a 50 mm air cavity: m = 0.5 kg/m², k = 0",
        "panel-cavity",
        [
            (f"r = {r:g} Pa·s/m", dict(mass=0.5, resistance=r, stiffness=0.0, cavity_depth=0.05))
            for r in (100.0, 400.0, 1600.0)
        ],
    ),
}


def markdown_table() -> str:
    """The registered models with their free parameters, units and bounds."""
    rows = ["| model | parameters (unit, bounds; * = log scale) | description |", "|---|---|---|"]
    for name in ad.available_models():
        model = ad.get_model(name)
        params = "; ".join(
            f"{p.name} ({p.unit or '–'}, {p.range_text}{' *' if p.log_scale else ''})"
            for p in model.parameters
        )
        rows.append(f"| `{name}` | {params} | {model.description} |")
    return "\n".join(rows)


def main(argv: list[str]) -> None:
    if "--table" in argv:
        print(markdown_table())
        return
    out = Path(argv[argv.index("--out") + 1]) if "--out" in argv else OUT
    for family, (title, model_name, cases) in FAMILIES.items():
        print(_figure(family, title, _curves(model_name, cases), out))


if __name__ == "__main__":
    main(sys.argv[1:])
