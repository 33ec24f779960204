"""The files of ``cre update``: ``update.json``, CSV tables, UFF 58 FRFs, PNG plots."""

from __future__ import annotations

import math
import re
import tempfile
from pathlib import Path

import numpy as np

from cre import __version__
from cre.commands.context import UpdateContext
from cre.commands.stage1_records import point_record
from cre.io.manifest import sha256_of
from cre.io.measurements import Measurements
from cre.io.results import ResultsFolder
from cre.io.sweep import plot_levels, write_frfs
from cre.update import ModelFit, Stage1Result, accumulated_error, comparison_table, plot_comparison

START_RULE = (
    "frequencies in consecutive chains of {chain}; the first of each chain starts from the "
    "nominal admittance at that frequency, the others from the previous frequency's solution"
)


def finite(value):
    """``value`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    return value


def _totals(rows: list[dict]) -> dict:
    e2 = sum(r["e2"] for r in rows)
    floor = sum(r["noise_floor"] for r in rows)
    return {
        "e2": e2,
        "noise_floor": floor,
        "normalized": e2 / floor if floor > 0 else None,
        "per_frequency": rows,
    }


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name)


def _as_measurements(ctx: UpdateContext, freqs, values, source: str) -> Measurements:
    raw = ctx.raw
    return Measurements(
        freqs,
        values,
        raw.sensors,
        raw.positions,
        raw.references,
        source=source,
        denominators=raw.denominators,
    )


def _plot_to(folder: ResultsFolder, name: str, draw) -> Path:
    """Run ``draw(path)`` (which saves a figure to ``path``), then store it atomically."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / name
        draw(path)
        return folder.write_bytes(name, path.read_bytes())


def summary_of(ctx, s1: Stage1Result, fits: dict[str, list[ModelFit]], check, misfit, chain):
    """The content of ``update.json`` (without files and timing)."""
    stage1_rows = [
        {"frequency": p.frequency, "e2": p.e2, "noise_floor": p.noise_floor} for p in s1.points
    ]
    stage2 = {}
    for material, ranked in fits.items():
        best = ranked[0].aic
        names = [u.name for u in ctx.unknowns.values() if u.material == material]
        stage2[material] = {
            "unknowns": names,
            "tied": len(names) > 1,
            "best": ranked[0].label,
            "fits": [{**f.to_dict(), "delta_aic": f.aic - best} for f in ranked],
            "table": comparison_table(ranked),
        }
    fwd = None if check is None else _forward_summary(ctx, check)
    return {
        "cre_version": __version__,
        "study": str(ctx.study.path),
        "frequencies_hz": ctx.freqs,
        "r": ctx.study.update.r,
        "fluid": {
            "density": ctx.study.fluid.density,
            "sound_speed": ctx.study.fluid.sound_speed,
            "loss_factor": ctx.study.fluid.loss_factor,
        },
        "revision": {
            "number": ctx.study.revision.number,
            "of": ctx.study.revision.of,
            "added": ctx.study.revision.added,
        },
        "openings": [
            {
                "label": o.label,
                "patch": o.patch,
                "area": o.area,
                "thickness": o.thickness,
                "position": o.position,
            }
            for o in ctx.study.openings
        ],
        "start_rule": {"chain": chain, "description": START_RULE.format(chain=chain)},
        "unknowns": {
            u.name: {"material": u.material, "patches": list(u.patches)}
            for u in ctx.unknowns.values()
        },
        "notes": list(ctx.measured.notes),
        "stage1": [point_record(p) for p in s1.points],
        "stage2": stage2,
        "misfit": {
            "nominal": _totals(misfit["nominal"]),
            "stage1": _totals(stage1_rows),
            "updated": _totals(misfit["updated"]),
        },
        "forward_check": fwd,
    }


def _forward_summary(ctx, check) -> dict:
    """The forward check's relative and accumulated errors before and after."""
    measured = check["measured"]
    scale = np.linalg.norm(measured)
    fwd = {"frequencies_hz": check["freqs"], "relative_error": {}, "accumulated_error": {}}
    for label in ("before", "after"):
        fwd["relative_error"][label] = float(np.linalg.norm(check[label] - measured) / scale)
        acc = accumulated_error(check["freqs"], measured, check[label])[-1]
        fwd["accumulated_error"][label] = {
            f"{s}/{r}": float(acc[i, j])
            for i, r in enumerate(ctx.raw.references)
            for j, s in enumerate(ctx.raw.sensors)
        }
    return fwd


def write_tables(folder: ResultsFolder, ctx, s1: Stage1Result, fits, check, misfit) -> dict:
    """CSV tables: stage 1, stage 2, misfit per frequency, accumulated error."""
    files = {}
    rows = []
    for p in s1.points:
        for u in ctx.unknowns:
            a, s = p.admittance[u], p.uncertainty[u]
            rows.append(
                [
                    p.frequency,
                    u,
                    a.real,
                    a.imag,
                    s.real,
                    s.imag,
                    p.e2,
                    p.e2_start,
                    p.noise_floor,
                    p.iterations,
                    p.evaluations,
                    p.converged,
                ]
            )
    files["stage 1 table"] = folder.write_csv(
        "stage1.csv",
        [
            "frequency_hz",
            "unknown",
            "re_admittance",
            "im_admittance",
            "sigma_re",
            "sigma_im",
            "e2",
            "e2_start",
            "noise_floor",
            "iterations",
            "evaluations",
            "converged",
        ],
        rows,
    )
    rows = []
    for material, ranked in fits.items():
        for rank, f in enumerate(ranked, start=1):
            for key, value in f.values.items():
                lo, hi = f.ci95[key]
                rows.append(
                    [
                        material,
                        f.label,
                        rank,
                        key,
                        value,
                        lo,
                        hi,
                        f.stderr[key],
                        f.rss,
                        f.aic,
                        f.bic,
                        f.aic - ranked[0].aic,
                        f.converged,
                    ]
                )
    files["stage 2 table"] = folder.write_csv(
        "stage2.csv",
        [
            "material",
            "model",
            "rank",
            "parameter",
            "value",
            "ci95_low",
            "ci95_high",
            "stderr",
            "rss",
            "aic",
            "bic",
            "delta_aic",
            "converged",
        ],
        rows,
    )
    files["misfit table"] = folder.write_csv(
        "misfit.csv",
        ["frequency_hz", "e2_nominal", "e2_stage1", "e2_updated", "noise_floor"],
        [
            [a["frequency"], a["e2"], p.e2, b["e2"], b["noise_floor"]]
            for a, p, b in zip(misfit["nominal"], s1.points, misfit["updated"], strict=True)
        ],
    )
    if check is None:
        return files
    acc = {k: _total_accumulated(check, k) for k in ("before", "after")}
    files["accumulated error table"] = folder.write_csv(
        "accumulated_error.csv",
        ["frequency_hz", "before", "after"],
        zip(check["freqs"], acc["before"], acc["after"], strict=True),
    )
    return files


def write_gain_table(folder: ResultsFolder, gains) -> Path:
    """``source_gains.csv``: each fitted gain, its uncertainty and its smooth model."""
    rows = []
    for k, ref in enumerate(gains.references):
        smooth = gains.models[ref](gains.freqs)
        for i, f in enumerate(gains.freqs):
            g, s = gains.values[i, k], gains.uncertainty[i, k]
            rows.append([f, ref, g.real, g.imag, s.real, s.imag, smooth[i].real, smooth[i].imag])
    return folder.write_csv(
        "source_gains.csv",
        [
            "frequency_hz",
            "reference",
            "re_gain",
            "im_gain",
            "sigma_ln_magnitude",
            "sigma_phase_rad",
            "re_smooth",
            "im_smooth",
        ],
        rows,
    )


def write_gain_plot(folder: ResultsFolder, gains) -> Path:
    """``source_gains.png``: magnitude and phase of each fitted gain with its 95 %
    interval, and the smooth model through them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.6))
    fine = np.linspace(gains.freqs.min(), gains.freqs.max(), 400)
    for k, ref in enumerate(gains.references):
        g, s = gains.values[:, k], gains.uncertainty[:, k]
        line = ax1.errorbar(
            gains.freqs,
            20 * np.log10(np.abs(g)),
            yerr=1.96 * 20 / np.log(10) * s.real,
            fmt="o",
            ms=4,
            label=f"reference {ref}",
        )
        color = line[0].get_color()
        smooth = gains.models[ref](fine)
        ax1.plot(fine, 20 * np.log10(np.abs(smooth)), color=color, lw=1)
        ax2.errorbar(
            gains.freqs,
            np.degrees(np.angle(g)),
            yerr=1.96 * np.degrees(s.imag),
            fmt="o",
            ms=4,
            color=color,
        )
        ax2.plot(fine, np.degrees(np.angle(smooth)), color=color, lw=1)
    ax1.set(
        xlabel="frequency (Hz)",
        ylabel="gain (dB re 1 m³/(s·V))",
        title="fitted source gains (95 % intervals) and smooth models",
    )
    ax2.set(xlabel="frequency (Hz)", ylabel="phase (°)")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    ax1.legend(fontsize=8)
    fig.tight_layout()
    path = folder.save_figure("source_gains.png", fig, dpi=100)
    plt.close(fig)
    return path


def _total_accumulated(check, label) -> np.ndarray:
    """Accumulated error over all sensors and references (root of the sum of squares)."""
    e = accumulated_error(check["freqs"], check["measured"], check[label])
    return np.sqrt(np.sum(e.reshape(len(e), -1) ** 2, axis=1))


def write_plots(folder: ResultsFolder, ctx, s1, fits, check, misfit) -> dict:
    """PNG plots: FRFs before/after, accumulated error, misfit, stage-2 comparisons."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = {}
    if check is not None:
        curves = {
            label: _as_measurements(ctx, check["freqs"], check[key], label)
            for label, key in (("nominal model", "before"), ("updated model", "after"))
        }
        measured = _as_measurements(ctx, check["freqs"], check["measured"], "measured")
        fig = plot_levels(curves, measured, title=f"{ctx.study.path.name}: model vs measurement")
        files["FRF plot"] = folder.save_figure("frf_before_after.png", fig, dpi=100)
        plt.close(fig)

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.8))
    for key, label in (("before", "nominal model"), ("after", "updated model")):
        if check is not None:
            ax1.plot(check["freqs"], _total_accumulated(check, key), label=label)
    ax1.set(
        xlabel="frequency (Hz)",
        ylabel="accumulated FRF error (Pa·s/m·Hz^½)",
        title="accumulated error, all sensors",
    )
    f = ctx.freqs
    for rows, label, style in (
        (misfit["nominal"], "nominal model", "o-"),
        (
            [{"e2": p.e2, "noise_floor": p.noise_floor} for p in s1.points],
            "stage 1 (free admittances)",
            "s--",
        ),
        (misfit["updated"], "updated model", "^-"),
    ):
        ax2.semilogy(f, [r["e2"] / r["noise_floor"] for r in rows], style, ms=4, label=label)
    ax2.axhline(1.0, color="k", lw=0.8, ls=":")
    ax2.set(xlabel="frequency (Hz)", ylabel="e² / noise floor", title="CRE misfit")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    files["error plot"] = folder.save_figure("errors.png", fig, dpi=100)
    plt.close(fig)

    for u in ctx.unknowns.values():
        name = f"stage2_{_slug(u.name)}.png"
        files[f"stage 2 plot {u.name}"] = _plot_to(
            folder, name, lambda path, u=u: plot_comparison(s1, fits[u.material], u.name, path)
        )
    return files


def write_frf_files(folder: ResultsFolder, ctx, check) -> dict:
    """Model FRFs before and after as CSV (frf.csv format) and UFF 58."""
    files = {}
    if check is None:
        return files
    for key in ("before", "after"):
        frfs = _as_measurements(ctx, check["freqs"], check[key], f"cre update, {key}")
        files.update(write_frfs(folder, frfs, f"model_frf_{key}"))
    return files


def write_outputs(
    folder, ctx, s1, fits, check, misfit, chain, timing, reduced=None, notes=(), gains=None
):
    """Write every file of ``cre update``; ``update.json`` last, with the SHA-256 of
    every other file, so that a mixed folder can be told (:func:`check_files`).
    ``check``: the forward check (None when it could not be made); ``reduced``:
    what a run on a reduced basis reports (None on the full order); ``notes``:
    added to the measurements' notes; ``gains``: the fitted source gains
    (:class:`cre.commands.source_gains.SourceGains`, None when every source is
    calibrated). Returns the summary and the files by kind."""
    files = {}
    files.update(write_tables(folder, ctx, s1, fits, check, misfit))
    if gains is not None:
        files["source gain table"] = write_gain_table(folder, gains)
        files["source gain plot"] = write_gain_plot(folder, gains)
    files.update(write_frf_files(folder, ctx, check))
    files.update(write_plots(folder, ctx, s1, fits, check, misfit))
    summary = summary_of(ctx, s1, fits, check, misfit, chain)
    summary["notes"] = [*summary["notes"], *notes]
    summary["source_gains"] = None if gains is None else gains.to_dict()
    summary["files"] = {kind: path.name for kind, path in files.items()}
    summary["sha256"] = {path.name: sha256_of(path) for path in files.values()}
    summary["timing"] = timing
    summary["reduced"] = reduced
    summary = finite(summary)
    files["summary"] = folder.write_json("update.json", summary)
    return summary, files
