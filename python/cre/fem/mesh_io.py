"""Reading and writing Gmsh ``.msh`` meshes (formats 2.2 and 4.1, ASCII or binary).

Reading goes through meshio; writing goes through the ``gmsh`` package itself,
so that written files are genuine Gmsh files with physical names in either
format. Physical groups of dimension ``dim - 1`` become patches, the physical
group of the volume cells gives ``volume_name``. Coordinates are read in a
length unit (metres unless told) and scaled to metres; a cavity whose
largest extent in metres is outside 1 cm to 50 m is warned about
(:class:`MeshUnitWarning`): it was probably drawn in another unit.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import threading
import warnings
from collections.abc import Iterator
from pathlib import Path

import meshio
import numpy as np

from cre.fem.mesh_check import MeshError, check_mesh
from cre.fem.mesh_data import MeshData
from cre.util.units import UnitError, length_factor

#: Volume cell types (meshio names) read for each dimension.
VOLUME_TYPES = {3: ("tetra", "tetra10"), 2: ("triangle", "triangle6")}
#: Facet cell types read as patches for each dimension of the volume.
FACET_TYPES = {3: ("triangle", "triangle6"), 2: ("line", "line3")}
#: Gmsh element type numbers, keyed by (dimension of the element, nodes).
GMSH_TYPE = {(1, 2): 1, (2, 3): 2, (2, 6): 9, (3, 4): 4, (3, 10): 11}
#: Gmsh numbers the last two midside nodes of a 10-node tetrahedron (edges 23
#: and 13) the other way round from meshio/VTK (13 and 23).
TO_GMSH_ORDER = {10: [0, 1, 2, 3, 4, 5, 6, 7, 9, 8]}

#: Length units of Gmsh files that studies name (``[mesh] unit``); read_mesh takes any.
MESH_UNITS = ("m", "mm", "cm", "in")
#: Largest extent (m) of a plausible cavity, from a shoe box to a hall.
PLAUSIBLE_EXTENT = (0.01, 50.0)

_SUPPORTED = "tetra (4 nodes) and tetra10 (10 nodes) in 3D, triangle (3) and triangle6 (6) in 2D"


class MeshUnitWarning(UserWarning):
    """A mesh whose size in metres is implausible for a cavity: probably the wrong unit."""


# gmsh keeps one global state: sessions must not overlap between threads.
_GMSH_LOCK = threading.RLock()
_model_ids = itertools.count()


@contextlib.contextmanager
def gmsh_session(options: dict[str, float] | None = None) -> Iterator[object]:
    """A quiet, single-threaded gmsh session on a fresh model.

    If gmsh is not initialized yet, it is initialized here and finalized on
    exit. If the caller already runs gmsh, a temporary model is added and
    removed again, and the options set here are restored.

    Parameters
    ----------
    options : dict of str to float, optional
        Extra numeric gmsh options for this session.

    Yields
    ------
    module
        The ``gmsh`` module, with the temporary model current.
    """
    import gmsh

    settings = {
        "General.Terminal": 0,
        "General.Verbosity": 1,
        "General.NumThreads": 1,
        "Mesh.MaxNumThreads1D": 1,
        "Mesh.MaxNumThreads2D": 1,
        "Mesh.MaxNumThreads3D": 1,
        "Mesh.RandomSeed": 1,
        **(options or {}),
    }
    with _GMSH_LOCK:
        owner = not gmsh.isInitialized()
        if owner:
            # interruptible=False: gmsh would otherwise install a SIGINT handler,
            # which fails outside the main thread.
            gmsh.initialize(readConfigFiles=False, interruptible=False)
            saved, previous = {}, None
        else:
            saved = {name: gmsh.option.getNumber(name) for name in settings}
            previous = gmsh.model.getCurrent()
        try:
            for name, value in settings.items():
                gmsh.option.setNumber(name, value)
            gmsh.model.add(f"cre-{next(_model_ids)}")
            yield gmsh
        finally:
            if owner:
                gmsh.finalize()
            else:
                gmsh.model.remove()
                for name, value in saved.items():
                    gmsh.option.setNumber(name, value)
                if previous:
                    gmsh.model.setCurrent(previous)


def _volume_blocks(mesh: meshio.Mesh, source: str) -> tuple[int, list[int]]:
    """Dimension of the mesh and the indices of its volume cell blocks."""
    blocks = mesh.cells
    dim = max((block.dim for block in blocks), default=0)
    if dim < 2:
        raise MeshError(
            f"{source}: the file has no volume cells (no tetrahedra or triangles). If Gmsh "
            "wrote it with physical groups, add the volume to a physical group too"
        )
    volume = [i for i, block in enumerate(blocks) if block.dim == dim]
    for block in blocks:
        allowed = VOLUME_TYPES[dim] if block.dim == dim else FACET_TYPES[dim]
        if block.dim >= dim - 1 and block.type not in allowed:
            raise MeshError(
                f"{source}: unsupported cell type '{block.type}' ({len(block.data)} cells); "
                f"cre reads {_SUPPORTED}, with line/line3 or triangle/triangle6 boundary facets"
            )
    types = {blocks[i].type for i in volume}
    if len(types) > 1:
        counts = ", ".join(
            f"{sum(len(blocks[i].data) for i in volume if blocks[i].type == t)} {t}"
            for t in sorted(types)
        )
        raise MeshError(
            f"{source}: mixed volume cells ({counts}); all cells must have the same "
            "geometric order (set the order for the whole mesh in Gmsh)"
        )
    return dim, volume


def _physical_names(mesh: meshio.Mesh) -> dict[tuple[int, int], str]:
    """Map (dimension, physical tag) to the physical name."""
    return {(int(dim), int(tag)): name for name, (tag, dim) in mesh.field_data.items()}


def mesh_from_meshio(mesh: meshio.Mesh, source: str) -> MeshData:
    """Convert a meshio mesh read from a Gmsh file, before any check.

    Nodes that no volume cell uses (Gmsh writes the nodes of geometry points,
    for instance) are dropped and the rest renumbered; facets of quadratic
    elements are reduced to their vertices.

    Parameters
    ----------
    mesh : meshio.Mesh
        As returned by ``meshio.read`` for a Gmsh file.
    source : str
        Named in error messages.

    Returns
    -------
    MeshData
        Not yet checked: see :func:`cre.fem.mesh_check.check_mesh`.
    """
    dim, volume = _volume_blocks(mesh, source)
    blocks = mesh.cells
    physical = mesh.cell_data.get("gmsh:physical", [None] * len(blocks))
    names = _physical_names(mesh)
    cells = np.concatenate([blocks[i].data for i in volume]).astype(np.int64)

    volume_tags = sorted(
        {int(t) for i in volume if physical[i] is not None for t in np.unique(physical[i])}
    )
    volume_names = [names[(dim, t)] for t in volume_tags if (dim, t) in names]
    # Several volume groups (regions) share one cell array; keep all their names.
    volume_name = "+".join(volume_names) if volume_names else None

    facets_by_tag: dict[int, list[np.ndarray]] = {}
    for i, block in enumerate(blocks):
        if block.dim != dim - 1 or physical[i] is None:
            continue
        tags = np.asarray(physical[i])
        for tag in np.unique(tags):
            if tag > 0:  # tag 0 means "in no physical group" in format 2.2
                facets_by_tag.setdefault(int(tag), []).append(block.data[tags == tag, :dim])
    # A named boundary group without elements stays, empty, for check_mesh to report
    # (Gmsh writes no physical tags at all when saving format 2.2 with Mesh.SaveAll).
    for (group_dim, tag), _ in sorted(names.items()):
        if group_dim == dim - 1:
            facets_by_tag.setdefault(tag, [np.empty((0, dim), dtype=np.int64)])
    patches = {
        names.get((dim - 1, tag), str(tag)): np.concatenate(parts).astype(np.int64)
        for tag, parts in sorted(facets_by_tag.items())
    }

    points = np.asarray(mesh.points, dtype=np.float64)
    if dim == 2:
        if np.any(points[:, 2] != 0.0):
            raise MeshError(
                f"{source}: a triangle mesh must lie in the plane z = 0, but z ranges from "
                f"{points[:, 2].min():.4g} to {points[:, 2].max():.4g} m"
            )
        points = points[:, :2]

    used = np.unique(cells)
    renumber = np.full(len(points), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    # A facet node outside the volume cells maps to -1, which check_mesh reports.
    patches = {name: renumber[facets] for name, facets in patches.items()}
    return MeshData(
        points=np.ascontiguousarray(points[used]),
        cells=renumber[cells],
        patches=patches,
        volume_name=volume_name,
        source=source,
    )


def read_mesh(path: str | Path, unit: str = "m") -> MeshData:
    """Read and check a Gmsh ``.msh`` mesh (format 2.2 or 4.1, ASCII or binary).

    Parameters
    ----------
    path : str or Path
        The mesh file.
    unit : str
        Length unit of its coordinates (``"m"``, ``"mm"``, ``"cm"``, ``"in"``
        or any length pint reads); they are scaled to metres. A
        :class:`MeshUnitWarning` says when the cavity's largest extent is
        outside 1 cm to 50 m in metres, with the unit that would fit.

    Returns
    -------
    MeshData
        Checked mesh: cells positively oriented, every node used.

    Raises
    ------
    MeshError
        If the file is missing or unreadable, or the mesh cannot be used.
    """
    path = Path(path)
    source = str(path)
    scale = _metres_per(unit, source)
    if not path.exists():
        raise MeshError(f"{source}: mesh file not found")
    if not path.is_file():
        raise MeshError(f"{source}: not a file (a Gmsh .msh mesh file was expected)")
    try:
        # The gmsh reader itself: meshio.read would print and sys.exit on a bad file.
        raw = meshio.gmsh.read(path)
    except Exception as exc:  # a malformed file raises many kinds of error
        detail = str(exc).strip() or type(exc).__name__
        if "Incompatible cell data" in detail:
            detail += (
                " (physical groups cover only part of the mesh and the file was saved with"
                " Mesh.SaveAll; put the volume and the boundary in physical groups and save"
                " without SaveAll)"
            )
        raise MeshError(
            f"{source}: cannot read the file as a Gmsh .msh mesh (format 2.2 or 4.1): {detail}"
        ) from exc
    if scale != 1.0:
        raw.points = np.asarray(raw.points, dtype=np.float64) * scale
    mesh = mesh_from_meshio(raw, source)
    _check_extent(mesh, unit, scale)
    check_mesh(mesh)
    return mesh


def _metres_per(unit: str, source: str) -> float:
    if unit == "m":  # the default: no need to build pint's registry
        return 1.0
    try:
        return length_factor(unit)
    except UnitError as exc:
        raise MeshError(f"{source}: mesh unit {exc}") from None


def _check_extent(mesh: MeshData, unit: str, scale: float) -> None:
    """Warn when the cavity is smaller than 1 cm or larger than 50 m: a unit mistaken."""
    extent = float(np.ptp(mesh.points, axis=0).max()) if len(mesh.points) else 0.0
    low, high = PLAUSIBLE_EXTENT
    if low <= extent <= high or extent == 0.0:
        return
    raw = extent / scale

    def distance(candidate: str) -> float:  # from a cabin of about 2 m, on a log scale
        return abs(math.log(raw * _metres_per(candidate, mesh.source) / 2.0))

    fits = [u for u in MESH_UNITS if u != unit and low <= raw * _metres_per(u, "") <= high]
    hint = f'; did you mean unit = "{min(fits, key=distance)}"?' if fits else ""
    warnings.warn(
        f"{mesh.source}: the cavity spans {extent:.4g} m (its largest extent, read with "
        f'[mesh] unit = "{unit}"), outside the 1 cm to 50 m of a cavity{hint}',
        MeshUnitWarning,
        stacklevel=3,
    )


def write_mesh(
    mesh: MeshData, path: str | Path, *, version: str = "4.1", binary: bool = False
) -> None:
    """Write a mesh as a Gmsh ``.msh`` file with named physical groups.

    The volume cells form physical group 1 (named ``mesh.volume_name`` if set);
    each patch is a physical group of dimension ``dim - 1`` named after it, its
    facets written as straight (vertex-only) lines or triangles. Reading the
    file back with :func:`read_mesh` gives the same mesh; in ASCII, gmsh
    writes 16 significant digits, so coordinates may move by one unit in the
    last place (binary files are exact).

    Parameters
    ----------
    mesh : MeshData
        The mesh to write.
    path : str or Path
        Output file.
    version : {"4.1", "2.2"}, optional
        Gmsh file format version.
    binary : bool, optional
        Binary instead of ASCII.
    """
    if version not in ("2.2", "4.1"):
        raise ValueError(f"version must be '2.2' or '4.1', got {version!r}")
    dim, n_nodes = mesh.dim, len(mesh.points)
    points = np.zeros((n_nodes, 3))
    points[:, :dim] = mesh.points
    cells = mesh.cells[:, TO_GMSH_ORDER.get(mesh.cells.shape[1], slice(None))]
    options = {"Mesh.MshFileVersion": float(version), "Mesh.Binary": int(binary)}
    with gmsh_session({**options, "Mesh.SaveAll": 0}) as gmsh:
        gmsh.model.addDiscreteEntity(dim, 1)
        gmsh.model.mesh.addNodes(dim, 1, np.arange(1, n_nodes + 1), points.ravel())
        etype = GMSH_TYPE[(dim, cells.shape[1])]
        gmsh.model.mesh.addElementsByType(1, etype, [], (cells + 1).ravel())
        gmsh.model.addPhysicalGroup(dim, [1], 1, mesh.volume_name or "")
        for tag, (name, facets) in enumerate(mesh.patches.items(), start=1):
            gmsh.model.addDiscreteEntity(dim - 1, tag)
            etype = GMSH_TYPE[(dim - 1, dim)]
            gmsh.model.mesh.addElementsByType(tag, etype, [], (np.asarray(facets) + 1).ravel())
            gmsh.model.addPhysicalGroup(dim - 1, [tag], tag, name)
        gmsh.write(str(path))
