"""Model comparison on the same stage-1 data: the paper's "comparing several
admittance models is fast" (no finite-element solve), ranked by AIC."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from cre.admittance import AdmittanceModel
from cre.fem.fluid import Fluid
from cre.update.stage1 import Stage1Result
from cre.update.stage2 import ModelFit, fit_stage2

#: Builds the model of each material of a group for one model name.
ModelBuilder = Callable[[str], Mapping[str, AdmittanceModel]]


def compare_models(
    stage1: Stage1Result,
    builder: ModelBuilder,
    names: Sequence[str],
    tie: Sequence[Sequence[str]] = (),
    fluid: Fluid | None = None,
    n_starts: int = 8,
) -> list[ModelFit]:
    """Stage 2 for several models, best (lowest AIC) first.

    Parameters
    ----------
    stage1 : Stage1Result
    builder : callable
        ``builder(name)`` returns ``{material: AdmittanceModel}`` for the model
        called ``name`` (e.g. a single layer of the right thickness, or the
        two-layer seat build-up).
    names : sequence of str
        Model names to compare.
    tie, fluid, n_starts :
        As for :func:`fit_stage2`.
    """
    fits = [
        fit_stage2(stage1, builder(n), tie=tie, fluid=fluid, n_starts=n_starts, label=n)
        for n in names
    ]
    return sorted(fits, key=lambda f: f.aic)


def comparison_table(fits: Sequence[ModelFit]) -> str:
    """Markdown table: model, parameters, RSS, AIC, BIC, ΔAIC."""
    best = min(f.aic for f in fits)
    lines = [
        "| model | parameters | RSS | AIC | BIC | ΔAIC |",
        "|---|---|---|---|---|---|",
    ]
    for f in fits:
        lines.append(
            f"| {f.label} | {f.n_params} | {f.rss:.4g} | {f.aic:.1f} | {f.bic:.1f} | "
            f"{f.aic - best:.1f} |"
        )
    return "\n".join(lines)


def plot_comparison(stage1: Stage1Result, fits: Sequence[ModelFit], material: str, path) -> None:
    """Stage-1 points with uncertainty bars and each model's curve (ρc·A), PNG/SVG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fluid = fits[0].fluid
    rho_c = fluid.density * fluid.sound_speed
    f = stage1.freqs
    a = stage1.admittance(material) * rho_c
    s = stage1.uncertainty(material) * rho_c
    fine = np.linspace(f.min(), f.max(), 300)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
    for ax, part, err, title in (
        (axes[0], a.real, s.real, "Re ρc·A"),
        (axes[1], a.imag, s.imag, "Im ρc·A"),
    ):
        ax.errorbar(f, part, yerr=np.nan_to_num(err), fmt="ko", ms=4, label="stage 1")
        for fit in fits:
            curve = fit.admittance(fine, material) * rho_c
            ax.plot(fine, curve.real if "Re" in title else curve.imag, label=fit.label)
        ax.set_title(f"{material}: {title}")
        ax.set_xlabel("frequency (Hz)")
        ax.grid(True, alpha=0.3)
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
