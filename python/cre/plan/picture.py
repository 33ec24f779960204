"""A picture of the cavity with the candidate, current, kept and planned positions.

A 3D cavity is shown in two projections, from above (x–y) and from the side
(x–z): its boundary facets projected and filled in light grey give its
silhouette, and each layout is drawn on top with its own marker. A 2D cavity
is shown as it is.
"""

from __future__ import annotations

import numpy as np

from cre.fem.mesh_data import MeshData
from cre.plan.candidates import Positions
from cre.plan.cavity import boundary_facets

#: Marker, colour and size of each layout.
STYLES = {
    "candidates": dict(marker=".", color="0.6", s=6, zorder=2),
    "current": dict(marker="^", color="tab:blue", s=36, zorder=3),
    "kept": dict(marker="s", color="black", s=36, zorder=4),
    "plan": dict(marker="o", color="tab:red", s=48, zorder=5),
}


def plan_figure(mesh: MeshData, layouts: dict[str, Positions], title: str = ""):
    """The cavity's silhouette with ``layouts`` (keys of :data:`STYLES`), as a figure.

    Parameters
    ----------
    mesh : MeshData
    layouts : dict of str to Positions
        ``candidates``, ``current``, ``kept``, ``plan`` (any may be missing).
    title : str
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    dim = mesh.dim
    views = [(0, 1, "")] if dim == 2 else [(0, 1, "from above"), (0, 2, "from the side")]
    fig, axes = plt.subplots(1, len(views), figsize=(6.5 * len(views), 4.8), squeeze=False)
    if dim == 2:
        cells = np.asarray(mesh.cells)[:, :3]
        shapes = mesh.points[:, :2][cells]
    else:
        shapes = mesh.points[:, :3][boundary_facets(mesh)]
    for ax, (i, j, name) in zip(axes[0], views, strict=True):
        ax.add_collection(PolyCollection(shapes[:, :, [i, j]], facecolor="0.92", edgecolor="none"))
        for kind, positions in layouts.items():
            if positions is None or not len(positions):
                continue
            p = positions.points
            ax.scatter(p[:, i], p[:, j], label=f"{kind} ({len(positions)})", **STYLES[kind])
            if kind == "plan":
                for k, label in enumerate(positions.names):
                    ax.annotate(
                        label,
                        (p[k, i], p[k, j]),
                        textcoords="offset points",
                        xytext=(4, 4),
                        fontsize=7,
                        color="tab:red",
                    )
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.set_xlabel("xyz"[i] + " (m)")
        ax.set_ylabel("xyz"[j] + " (m)")
        ax.set_title(name, fontsize=10)
    axes[0][0].legend(fontsize=8, loc="best")
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig
