"""Pictures of the cavity's walls coloured by error density (PNG, headless) and VTU
files of the same data for ParaView."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402


def wall_figure(model, values: Mapping[str, np.ndarray], title: str = "",
                label: str = "error density (e² per m²)", log: bool = True):  # fmt: skip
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
    mesh = model.mesh
    pts = mesh.points[:, : mesh.dim]
    allv = np.concatenate([np.asarray(v, float) for v in values.values()])
    positive = allv[allv > 0]
    lo = positive.min() if log and positive.size else allv.min()
    norm = (matplotlib.colors.LogNorm(lo, max(allv.max(), lo * 10)) if log and positive.size
            else matplotlib.colors.Normalize(allv.min(), allv.max()))  # fmt: skip
    cmap = plt.get_cmap("magma")
    fig = plt.figure(figsize=(7, 5))
    if mesh.dim == 3:
        ax = fig.add_subplot(projection="3d")
        for p, v in values.items():
            tri = pts[np.asarray(mesh.patches[p])[:, :3]]
            ax.add_collection3d(Poly3DCollection(tri, facecolors=cmap(norm(np.maximum(v, lo))),
                                                 edgecolor="none"))  # fmt: skip
        lo_b, hi_b = pts.min(axis=0), pts.max(axis=0)
        ax.set(xlim=(lo_b[0], hi_b[0]), ylim=(lo_b[1], hi_b[1]), zlim=(lo_b[2], hi_b[2]),
               xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")  # fmt: skip
        ax.set_box_aspect(hi_b - lo_b)
    else:
        ax = fig.add_subplot()
        for p, v in values.items():
            seg = pts[np.asarray(mesh.patches[p])[:, :2]]
            ax.add_collection(LineCollection(seg, colors=cmap(norm(np.maximum(v, lo))), lw=4))
        ax.autoscale()
        ax.set(aspect="equal", xlabel="x (m)", ylabel="y (m)")
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, label=label, shrink=0.7)
    ax.set_title(title)
    return fig


def export_vtu(model, values: Mapping[str, np.ndarray], path: str | Path,
               name: str = "error_density") -> Path:  # fmt: skip
    """Write the boundary facets with one value per facet (and the patch id) as VTU."""
    import meshio

    mesh = model.mesh
    kind = "triangle" if mesh.dim == 3 else "line"
    n_nodes = 3 if mesh.dim == 3 else 2
    cells = [np.asarray(mesh.patches[p])[:, :n_nodes] for p in values]
    data = np.concatenate([np.asarray(v, float) for v in values.values()])
    ids = np.concatenate([np.full(len(c), k) for k, c in enumerate(cells)])
    pts = np.zeros((len(mesh.points), 3))
    pts[:, : mesh.dim] = mesh.points[:, : mesh.dim]
    out = meshio.Mesh(pts, [(kind, np.concatenate(cells))],
                      cell_data={name: [data], "patch_id": [ids.astype(float)]})  # fmt: skip
    path = Path(path)
    out.write(path, file_format="vtu")
    return path
