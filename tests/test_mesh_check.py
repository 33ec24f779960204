"""Every bad mesh gets an error that names the source and the problem."""

import re

import gmsh
import numpy as np
import pytest

from cre.fem.mesh_check import MeshError, boundary_facets, check_mesh, check_patch_names
from cre.fem.mesh_data import MeshData
from cre.fem.mesh_io import read_mesh, write_mesh

# Two tetrahedra sharing the face (1, 2, 3); both positively oriented.
TET_POINTS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
TET_CELLS = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])
P2_EDGES = [(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)]


def two_tets(**patches):
    return MeshData(
        points=TET_POINTS.copy(),
        cells=TET_CELLS.copy(),
        patches={k: np.asarray(v) for k, v in patches.items()},
        source="two-tets",
    )


def quadratic(mesh):
    """The same mesh with a midside node added on every edge of every cell (VTK order)."""
    points, cells = list(mesh.points), []
    index = {}
    for cell in mesh.cells:
        row = list(cell)
        for a, b in P2_EDGES:
            key = tuple(sorted((cell[a], cell[b])))
            if key not in index:
                index[key] = len(points)
                points.append(0.5 * (mesh.points[cell[a]] + mesh.points[cell[b]]))
            row.append(index[key])
        cells.append(row)
    return MeshData(np.array(points), np.array(cells), mesh.patches, source=mesh.source)


def msh22(path, nodes, elements, names=()):
    """Write a Gmsh 2.2 ASCII file: elements are (gmsh type, physical tag, node tags)."""
    lines = ["$MeshFormat", "2.2 0 8", "$EndMeshFormat"]
    if names:
        lines += ["$PhysicalNames", str(len(names))]
        lines += [f'{dim} {tag} "{name}"' for dim, tag, name in names]
        lines += ["$EndPhysicalNames"]
    lines += ["$Nodes", str(len(nodes))]
    lines += [f"{i + 1} {' '.join(map(str, p))}" for i, p in enumerate(nodes)]
    lines += ["$EndNodes", "$Elements", str(len(elements))]
    lines += [
        f"{i + 1} {etype} 2 {tag} 1 {' '.join(map(str, members))}"
        for i, (etype, tag, members) in enumerate(elements)
    ]
    lines += ["$EndElements"]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_good_mesh_passes_and_boundary_is_found():
    mesh = two_tets(bottom=[[0, 1, 2]], slanted=[[4, 2, 1], [1, 3, 4]])
    check_mesh(mesh)
    boundary = {tuple(f) for f in boundary_facets(mesh.cells, 3)}
    assert boundary == {(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 4), (1, 3, 4), (2, 3, 4)}


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere" / "cabin.msh"
    with pytest.raises(MeshError, match=re.escape(f"{path}: mesh file not found")):
        read_mesh(path)


def test_directory_is_not_a_mesh(tmp_path):
    with pytest.raises(MeshError, match="not a file"):
        read_mesh(tmp_path)


def test_unreadable_file(tmp_path):
    path = tmp_path / "garbage.msh"
    path.write_text("this is not a mesh\n")
    with pytest.raises(MeshError, match=f"{re.escape(str(path))}: cannot read"):
        read_mesh(path)


def test_truncated_file(tmp_path):
    path = tmp_path / "cut.msh"
    write_mesh(two_tets(bottom=[[0, 1, 2]]), path, version="4.1", binary=True)
    path.write_bytes(path.read_bytes()[:-200])
    with pytest.raises(MeshError, match=f"{re.escape(str(path))}: cannot read"):
        read_mesh(path)


def test_unsupported_cell_type(tmp_path):
    cube = [(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)]
    path = msh22(tmp_path / "hex.msh", cube, [(5, 1, [1, 2, 4, 3, 5, 6, 8, 7])])
    with pytest.raises(MeshError) as err:
        read_mesh(path)
    message = str(err.value)
    assert str(path) in message and "'hexahedron'" in message
    assert "tetra10" in message and "triangle6" in message


def test_mixed_linear_and_quadratic_cells(tmp_path):
    p2 = quadratic(two_tets())
    elements = [(4, 1, [n + 1 for n in p2.cells[0, :4]]), (11, 1, list(p2.cells[1] + 1))]
    path = msh22(tmp_path / "mixed.msh", p2.points, elements)
    with pytest.raises(MeshError, match=r"mixed volume cells \(1 tetra, 1 tetra10\)") as err:
        read_mesh(path)
    assert str(path) in str(err.value)


def test_no_volume_cells(tmp_path):
    path = msh22(tmp_path / "lines.msh", [(0, 0, 0), (1, 0, 0)], [(1, 1, [1, 2])])
    with pytest.raises(MeshError, match="no volume cells") as err:
        read_mesh(path)
    assert str(path) in str(err.value)


def test_surface_mesh_in_3d_is_not_a_2d_mesh(tmp_path):
    path = msh22(tmp_path / "surface.msh", [(0, 0, 0), (1, 0, 0), (0, 0, 1)], [(2, 1, [1, 2, 3])])
    with pytest.raises(MeshError, match="plane z = 0"):
        read_mesh(path)


@pytest.mark.parametrize("order", [1, 2])
def test_inverted_cells_are_reoriented(order):
    mesh = two_tets(bottom=[[0, 1, 2]])
    if order == 2:
        mesh = quadratic(mesh)
    flipped = mesh.cells.copy()
    flipped[1] = flipped[1][[1, 0, 2, 3, 4, 6, 5, 8, 7, 9] if order == 2 else [1, 0, 2, 3]]
    mesh.cells = flipped
    check_mesh(mesh)
    vertices = mesh.points[mesh.cells[:, :4]]
    assert np.all(np.linalg.det(vertices[:, 1:] - vertices[:, :1]) > 0)
    assert np.array_equal(mesh.cells[0], flipped[0])
    assert set(mesh.cells[1]) == set(flipped[1])
    if order == 2:
        for k, (a, b) in enumerate(P2_EDGES):
            mid = 0.5 * (mesh.points[mesh.cells[:, a]] + mesh.points[mesh.cells[:, b]])
            assert np.allclose(mesh.points[mesh.cells[:, 4 + k]], mid)


def test_inverted_triangles_in_file_are_reoriented(tmp_path):
    square = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    path = msh22(tmp_path / "cw.msh", square, [(2, 1, [1, 3, 2]), (2, 1, [1, 3, 4])])
    mesh = read_mesh(path)
    vertices = mesh.points[mesh.cells]
    assert np.all(np.linalg.det(vertices[:, 1:] - vertices[:, :1]) > 0)


def test_zero_volume_cells_say_how_many_and_where(tmp_path):
    points = np.vstack([TET_POINTS, [[0.5, 0.5, 0.0]]])  # node 5 lies in the plane z = 0
    cells = np.vstack([TET_CELLS, [[0, 1, 2, 5]]])
    mesh = MeshData(points, cells, source="flat.msh")
    with pytest.raises(MeshError) as err:
        check_mesh(mesh)
    message = str(err.value)
    assert message.startswith("flat.msh: 1 of 3 cells have zero or near-zero volume")
    assert "first cells 2 " in message and "(0.375, 0.375, 0)" in message

    elements = [(4, 1, [n + 1 for n in cell]) for cell in cells]
    path = msh22(tmp_path / "flat.msh", points, elements)
    with pytest.raises(MeshError, match=re.escape(f"{path}: 1 of 3 cells have zero")):
        read_mesh(path)


def test_unused_nodes_in_memory():
    points = np.vstack([TET_POINTS, [[3, 3, 3], [4, 4, 4]]])
    with pytest.raises(MeshError) as err:
        check_mesh(MeshData(points, TET_CELLS.copy(), source="loose"))
    assert str(err.value).startswith("loose: 2 of 7 nodes are used by no cell (first nodes: 5, 6)")


def test_patch_without_facets():
    mesh = two_tets(bottom=[[0, 1, 2]], roof=np.empty((0, 3), dtype=np.int64))
    with pytest.raises(MeshError, match="two-tets: patch 'roof' has no facets"):
        check_mesh(mesh)


def test_named_group_without_elements_in_file(tmp_path):
    elements = [(4, 1, [n + 1 for n in c]) for c in TET_CELLS] + [(2, 2, [1, 2, 3])]
    names = [(2, 2, "floor"), (2, 3, "roof"), (3, 1, "air")]
    path = msh22(tmp_path / "empty.msh", TET_POINTS, elements, names=names)
    with pytest.raises(MeshError, match=re.escape(f"{path}: patch 'roof' has no facets")):
        read_mesh(path)


def test_partial_physical_groups_saved_with_save_all(tmp_path):
    path = tmp_path / "partial.msh"
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("Mesh.SaveAll", 1)
        gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(2, [1], name="floor")
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.6)
        gmsh.model.mesh.generate(3)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    with pytest.raises(MeshError, match="Mesh.SaveAll") as err:
        read_mesh(path)
    assert str(path) in str(err.value)


def test_facet_inside_the_volume():
    mesh = two_tets(bottom=[[0, 1, 2]], baffle=[[0, 1, 2], [3, 2, 1]])
    with pytest.raises(MeshError) as err:
        check_mesh(mesh)
    message = str(err.value)
    assert "two-tets: patch 'baffle': 1 of 2 facets are not on the boundary" in message
    assert "first facets 1 with centroids at (0.3333, 0.3333, 0.3333)" in message


def test_facet_on_nodes_outside_the_volume_in_file(tmp_path):
    # The facet uses node 6, which no tetrahedron uses.
    nodes = [*TET_POINTS, (5, 5, 5)]
    elements = [(4, 1, [n + 1 for n in c]) for c in TET_CELLS] + [(2, 2, [1, 2, 6])]
    path = msh22(tmp_path / "stray.msh", nodes, elements, names=[(2, 2, "floor"), (3, 1, "air")])
    with pytest.raises(MeshError) as err:
        read_mesh(path)
    message = str(err.value)
    assert message.startswith(f"{path}: patch 'floor': 1 of 1 facets use nodes")
    assert "not on the boundary" in message


@pytest.mark.parametrize(
    ("points", "cells", "expected"),
    [
        (TET_POINTS[:, 0], TET_CELLS, "points must have shape"),
        (np.where(TET_POINTS == 1, np.nan, TET_POINTS), TET_CELLS, "non-finite coordinates"),
        (TET_POINTS, TET_CELLS[:, :3], "tetrahedra of 4 or 10 nodes"),
        (TET_POINTS, np.empty((0, 4), dtype=int), "tetrahedra of 4 or 10 nodes"),
        (TET_POINTS, TET_CELLS.astype(float), "integer node indices"),
        (TET_POINTS, TET_CELLS + 1, "1 cells refer to nodes that do not exist"),
    ],
)
def test_malformed_arrays(points, cells, expected):
    with pytest.raises(MeshError, match=f"arrays: .*{expected}"):
        check_mesh(MeshData(points, cells, source="arrays"))


def test_unknown_patch_name_suggests_and_lists():
    mesh = two_tets(floor=[[0, 1, 2]], roof=[[2, 3, 4]])
    check_patch_names(mesh, ["roof", "floor"])
    with pytest.raises(MeshError) as err:
        check_patch_names(mesh, ["roof", "flor", "xyz"])
    message = str(err.value)
    assert "two-tets: unknown patch 'flor' (did you mean 'floor'?), 'xyz'" in message
    assert message.endswith("known patches: floor, roof")


def test_unknown_patch_name_without_patches():
    with pytest.raises(MeshError, match="the mesh has no named patches"):
        check_patch_names(two_tets(), ["floor"])
