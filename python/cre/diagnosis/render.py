"""Pictures of where a model fails (PNG, headless) and VTU files of the same data.

- :func:`wall_views`: the walls ranked by what a wall law on each could explain
  (bars, named) beside three views of the cavity coloured by it, the best
  walls numbered as in the bars (no names on the views, where they would
  overlap);
- :func:`wall_figure`: one view coloured by any per-facet value (the
  constitutive-error density);
- :func:`residual_figure`: the misfit per frequency and per microphone;
- :func:`export_vtu`: the boundary facets with per-facet fields for ParaView.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

#: Views of the 3D cavity: (elevation, azimuth) in degrees.
VIEWS = ((25, -60), (25, 120), (70, -90))


def _norm(values, log: bool):
    allv = np.concatenate([np.asarray(v, float).ravel() for v in values]) if values else np.zeros(1)
    positive = allv[allv > 0]
    if log and positive.size:
        lo = max(positive.min(), positive.max() * 1e-4)
        return matplotlib.colors.LogNorm(lo, max(allv.max(), lo * 10)), lo
    return matplotlib.colors.Normalize(allv.min(), max(allv.max(), allv.min() + 1e-300)), None


def _draw(ax, model, values, norm, lo, cmap):
    mesh = model.mesh
    pts = mesh.points[:, : mesh.dim]
    for p, v in values.items():
        v = np.asarray(v, float)
        shown = np.maximum(v, lo) if lo is not None else v
        if mesh.dim == 3:
            tri = pts[np.asarray(mesh.patches[p])[:, :3]]
            ax.add_collection3d(
                Poly3DCollection(tri, facecolors=cmap(norm(shown)), edgecolor="none")
            )
        else:
            seg = pts[np.asarray(mesh.patches[p])[:, :2]]
            ax.add_collection(LineCollection(seg, colors=cmap(norm(shown)), lw=4))
    if mesh.dim == 3:
        lo_b, hi_b = pts.min(axis=0), pts.max(axis=0)
        ax.set(xlim=(lo_b[0], hi_b[0]), ylim=(lo_b[1], hi_b[1]), zlim=(lo_b[2], hi_b[2]))
        ax.set_box_aspect(hi_b - lo_b)
        ax.set_xticks([]), ax.set_yticks([]), ax.set_zticks([])
    else:
        ax.autoscale()
        ax.set(aspect="equal", xlabel="x (m)", ylabel="y (m)")


def patch_normal(model, patch: str) -> np.ndarray:
    """Mean outward normal of a 3D patch (away from the cavity's centre)."""
    mesh = model.mesh
    pts = mesh.points[:, :3]
    tri = pts[np.asarray(mesh.patches[patch])[:, :3]]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]).sum(axis=0)
    out = patch_centroid(model, patch) - pts.mean(axis=0)
    n = n if n @ out >= 0 else -n
    return n / max(np.linalg.norm(n), 1e-300)


def _facing(model, patch: str, elev: float, azim: float) -> bool:
    """Whether a patch faces the eye of a view (its number is drawn only then)."""
    e, a = np.deg2rad(elev), np.deg2rad(azim)
    eye = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    return bool(patch_normal(model, patch) @ eye > 0.05)


def patch_centroid(model, patch: str) -> np.ndarray:
    """Area-weighted centre of a patch, m."""
    mesh = model.mesh
    pts = mesh.points[:, : mesh.dim]
    facets = np.asarray(mesh.patches[patch])[:, : mesh.dim]
    centres = pts[facets].mean(axis=1)
    areas = model.facet_areas(patch)
    return centres.T @ areas / max(areas.sum(), 1e-300)


def wall_figure(
    model,
    values: Mapping[str, np.ndarray],
    title: str = "",
    label: str = "error density (e² per m²)",
    log: bool = True,
):
    """A figure of the walls, one colour per boundary facet.

    Parameters
    ----------
    model : AcousticModel
    values : mapping of str to ndarray
        Per patch, one value per facet (e.g. ``Localization.facet_density``).
    title, label : str
    log : bool
        Logarithmic colour scale (densities span decades).
    """
    norm, lo = _norm(list(values.values()), log)
    cmap = plt.get_cmap("magma")
    fig = plt.figure(figsize=(7, 5))
    ax = fig.add_subplot(projection="3d") if model.mesh.dim == 3 else fig.add_subplot()
    _draw(ax, model, values, norm, lo, cmap)
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, label=label, shrink=0.7)
    ax.set_title(title)
    return fig


def wall_views(
    model,
    facets: Mapping[str, np.ndarray],
    left: Mapping[str, float],
    title: str = "",
    n_marked: int = 3,
):
    """The walls ranked by what a wall law on each could explain (bars) and three
    views of the cavity coloured by it.

    Parameters
    ----------
    model : AcousticModel
    facets : mapping of str to ndarray
        Per patch, its value on each facet (``Localization.explained_facets("left")``;
        NaN where not screened, drawn grey).
    left : mapping of str to float
        Per patch, the misfit (× noise floor) left with a smooth wall law there:
        the lower, the more the wall explains.
    n_marked : int
        How many of the best walls are numbered on the views (names would overlap).
    """
    ranked = sorted(left.items(), key=lambda kv: kv[1])
    values = np.array([max(v, 1e-3) for _, v in ranked])
    norm = matplotlib.colors.LogNorm(max(values.min(), 1e-3), max(values.max(), values.min() * 10))
    cmap = plt.get_cmap("viridis_r").copy()
    cmap.set_bad("lightgrey")
    views = VIEWS if model.mesh.dim == 3 else VIEWS[:1]
    fig = plt.figure(figsize=(12.5, 4.8))
    grid = fig.add_gridspec(
        2, 1 + len(views), width_ratios=[1.3] + [1] * len(views), height_ratios=[1, 0.05]
    )
    bars = fig.add_subplot(grid[:, 0])
    names = [f"{k + 1}. {p}" if k < n_marked else p for k, (p, _) in enumerate(ranked)]
    y = np.arange(len(ranked))[::-1]
    bars.barh(y, values, color=[cmap(norm(v)) for v in values])
    bars.set_yticks(y, names, fontsize=8)
    bars.set_xscale("log")
    bars.set_xlabel("misfit left with a wall law there (× noise floor)")
    bars.set_title("walls, the one that explains most on top", fontsize=9)
    bars.grid(True, axis="x", alpha=0.3)
    shown = {
        p: np.where(np.isfinite(v), np.maximum(v, norm.vmin), np.nan) for p, v in facets.items()
    }
    for j, (elev, azim) in enumerate(views):
        ax = (
            fig.add_subplot(grid[0, 1 + j], projection="3d")
            if model.mesh.dim == 3
            else fig.add_subplot(grid[0, 1 + j])
        )
        _draw(ax, model, shown, norm, None, cmap)
        if model.mesh.dim == 3:
            ax.view_init(elev, azim)
            for k, (p, _) in enumerate(ranked[:n_marked]):
                if not _facing(model, p, elev, azim):
                    continue
                c = patch_centroid(model, p)
                ax.text(
                    *c,
                    str(k + 1),
                    fontsize=9,
                    weight="bold",
                    ha="center",
                    va="center",
                    color="white",
                    zorder=10,
                    bbox={"boxstyle": "circle,pad=0.2", "fc": "black", "lw": 0},
                )
    cax = fig.add_subplot(grid[1, 1:])
    fig.colorbar(
        plt.cm.ScalarMappable(norm=norm, cmap=cmap),
        cax=cax,
        orientation="horizontal",
        label="misfit left with a wall law there (× noise floor); grey: not screened",
    )
    fig.suptitle(title)
    fig.subplots_adjust(left=0.11, right=0.98, top=0.9, bottom=0.12, wspace=0.05)
    return fig


def residual_figure(problem, localization):
    """The misfit per frequency (``e²/floor``) and per microphone (``|H − H̃|²/σ²``)."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 3.8))
    f = problem.freqs
    y = localization.frequency_misfit
    a.semilogy(f, y, "o-")
    if problem.noise_known:
        a.axhline(1.0, color="grey", ls="--", label="noise floor")
        a.legend()
    a.set(
        xlabel="frequency (Hz)",
        ylabel="e² / noise floor" if problem.noise_known else "e²",
        title="misfit per frequency",
    )
    names = problem.functional.sensor_names
    m = localization.sensor_misfit
    b.bar(range(len(m)), np.maximum(m, 1e-300))
    b.set_yscale("log")
    b.axhline(1.0, color="grey", ls="--")
    b.set_xticks(range(len(m)), names, rotation=90 if len(m) > 12 else 0, fontsize=8)
    b.set(ylabel="|H − H̃|² / σ² (mean)", title="misfit per microphone")
    fig.tight_layout()
    return fig


def export_vtu(model, values: Mapping, path: str | Path, name: str = "error_density") -> Path:
    """Write the boundary facets with per-facet values (and the patch id) as VTU.

    ``values``: per patch, one value per facet (a field called ``name``), or
    field name -> such a mapping for several fields.
    """
    import meshio

    first = next(iter(values.values()))
    fields_ = dict(values) if isinstance(first, Mapping) else {name: values}
    mesh = model.mesh
    kind = "triangle" if mesh.dim == 3 else "line"
    n_nodes = 3 if mesh.dim == 3 else 2
    patches = list(next(iter(fields_.values())))
    cells = [np.asarray(mesh.patches[p])[:, :n_nodes] for p in patches]
    ids = np.concatenate([np.full(len(c), k) for k, c in enumerate(cells)])
    data = {
        f: [np.concatenate([np.asarray(v[p], float) for p in patches])] for f, v in fields_.items()
    }
    data["patch_id"] = [ids.astype(float)]
    pts = np.zeros((len(mesh.points), 3))
    pts[:, : mesh.dim] = mesh.points[:, : mesh.dim]
    out = meshio.Mesh(pts, [(kind, np.concatenate(cells))], cell_data=data)
    path = Path(path)
    out.write(path, file_format="vtu")
    return path
