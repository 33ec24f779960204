"""Reading Gmsh files written by gmsh itself, and writing them back."""

import warnings

import gmsh
import numpy as np
import pytest

from cre.fem.mesh_check import MeshError
from cre.fem.mesh_data import MeshData
from cre.fem.mesh_io import MeshUnitWarning, read_mesh, write_mesh

FORMATS = [("2.2", 0), ("2.2", 1), ("4.1", 0), ("4.1", 1)]
EDGES = {
    3: [(0, 1), (1, 2), (2, 0)],
    4: [(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)],
}


def gmsh_file(path, dim, order, version, binary, size=0.4, name_surfaces=True):
    """Mesh the box 1 x 0.8 x 0.6 (or the rectangle 1 x 0.8) with gmsh and write it."""
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.option.setNumber("Mesh.MshFileVersion", float(version))
        gmsh.option.setNumber("Mesh.Binary", binary)
        if dim == 3:
            gmsh.model.occ.addBox(0, 0, 0, 1.0, 0.8, 0.6)
        else:
            gmsh.model.occ.addRectangle(0, 0, 0, 1.0, 0.8)
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(dim, [1], 7, "air")
        for _, tag in gmsh.model.getEntities(dim - 1):
            name = f"wall{tag}" if name_surfaces else ""
            gmsh.model.addPhysicalGroup(dim - 1, [tag], 10 + tag, name)
        gmsh.model.mesh.generate(dim)
        gmsh.model.mesh.setOrder(order)
        gmsh_type = {(2, 1): 2, (2, 2): 9, (3, 1): 4, (3, 2): 11}[dim, order]
        n_cells = len(gmsh.model.mesh.getElementsByType(gmsh_type)[0])
        facet_tags = {
            f"wall{tag}": len(gmsh.model.mesh.getElements(dim - 1, tag)[1][0])
            for _, tag in gmsh.model.getEntities(dim - 1)
        }
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    return n_cells, facet_tags


def measure(mesh):
    dim = mesh.dim
    vertices = mesh.points[mesh.cells[:, : dim + 1]]
    det = np.linalg.det(vertices[:, 1:] - vertices[:, :1])
    return det / (2 if dim == 2 else 6)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize(("version", "binary"), FORMATS)
def test_read_gmsh_file(tmp_path, dim, order, version, binary):
    path = tmp_path / "mesh.msh"
    n_cells, facet_counts = gmsh_file(path, dim, order, version, binary)
    mesh = read_mesh(path)

    assert mesh.source == str(path)
    assert mesh.points.shape[1] == dim and mesh.points.dtype == np.float64
    assert mesh.cells.dtype == np.int64
    assert mesh.cells.shape == (n_cells, {(2, 1): 3, (2, 2): 6, (3, 1): 4, (3, 2): 10}[dim, order])
    assert mesh.volume_name == "air"
    assert {k: len(v) for k, v in mesh.patches.items()} == facet_counts
    # Every node is used and every cell is positively oriented.
    assert np.array_equal(np.unique(mesh.cells), np.arange(len(mesh.points)))
    volumes = measure(mesh)
    assert np.all(volumes > 0)
    assert volumes.sum() == pytest.approx(0.8 if dim == 2 else 0.48, rel=1e-12)
    # Facets are vertex-only, and lie on one side of the box each.
    for facets in mesh.patches.values():
        assert facets.shape[1] == dim
        assert np.isin(facets, mesh.cells[:, : dim + 1]).all()
        spread = np.ptp(mesh.points[facets].reshape(-1, dim), axis=0)
        assert np.min(spread) < 1e-12
    if order == 2:
        # Midside nodes in meshio/VTK order sit at the midpoints of their edges.
        for k, (a, b) in enumerate(EDGES[dim + 1]):
            mid = 0.5 * (mesh.points[mesh.cells[:, a]] + mesh.points[mesh.cells[:, b]])
            assert np.allclose(mesh.points[mesh.cells[:, dim + 1 + k]], mid, atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize(("version", "binary"), FORMATS)
def test_write_read_round_trip(tmp_path, dim, order, version, binary):
    gmsh_file(tmp_path / "a.msh", dim, order, "4.1", 1)
    mesh = read_mesh(tmp_path / "a.msh")
    write_mesh(mesh, tmp_path / "b.msh", version=version, binary=bool(binary))
    again = read_mesh(tmp_path / "b.msh")
    if binary:
        assert np.array_equal(again.points, mesh.points)
    else:  # gmsh writes 16 significant digits in ASCII: within an ulp of 1 m
        np.testing.assert_allclose(again.points, mesh.points, rtol=0, atol=3e-16)
    assert np.array_equal(again.cells, mesh.cells)
    assert again.volume_name == mesh.volume_name
    assert list(again.patches) == list(mesh.patches)
    for name, facets in mesh.patches.items():
        assert np.array_equal(again.patches[name], facets)


def test_write_in_memory_mesh_without_volume_name(tmp_path):
    points = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    mesh = MeshData(
        points=points,
        cells=np.array([[0, 1, 2], [0, 2, 3]]),
        patches={"bottom": np.array([[0, 1]]), "top and side": np.array([[2, 3], [1, 2]])},
    )
    write_mesh(mesh, tmp_path / "square.msh", version="2.2")
    again = read_mesh(tmp_path / "square.msh")
    assert again.volume_name is None
    assert list(again.patches) == ["bottom", "top and side"]
    assert np.array_equal(again.patches["top and side"], [[2, 3], [1, 2]])
    assert np.array_equal(again.points, points)


def test_unnamed_physical_groups_are_named_by_tag(tmp_path):
    gmsh_file(tmp_path / "m.msh", 2, 1, "4.1", 0, name_surfaces=False)
    mesh = read_mesh(tmp_path / "m.msh")
    assert sorted(mesh.patches) == ["11", "12", "13", "14"]


def test_write_rejects_unknown_version(tmp_path):
    mesh = MeshData(points=np.eye(3)[:, :2], cells=np.array([[0, 1, 2]]))
    with pytest.raises(ValueError, match="2.2"):
        write_mesh(mesh, tmp_path / "x.msh", version="3.0")


def test_unused_nodes_in_file_are_dropped(tmp_path):
    # Gmsh can write nodes of geometry points that no triangle uses: node 3 here.
    path = tmp_path / "extra_node.msh"
    path.write_text(
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n"
        '$PhysicalNames\n2\n1 1 "base"\n2 2 "plate"\n$EndPhysicalNames\n'
        "$Nodes\n5\n1 0 0 0\n2 1 0 0\n3 5 5 0\n4 1 1 0\n5 0 1 0\n$EndNodes\n"
        "$Elements\n4\n1 15 2 0 3 3\n2 1 2 1 1 1 2\n3 2 2 2 1 1 2 4\n4 2 2 2 1 1 4 5\n"
        "$EndElements\n"
    )
    mesh = read_mesh(path)
    assert np.array_equal(mesh.points, [[0, 0], [1, 0], [1, 1], [0, 1]])
    assert np.array_equal(mesh.cells, [[0, 1, 2], [0, 2, 3]])
    assert np.array_equal(mesh.patches["base"], [[0, 1]])
    assert mesh.volume_name == "plate"


def scaled_copy(mesh, factor, path):
    """The same mesh with its coordinates multiplied by ``factor``, written binary (exact)."""
    write_mesh(
        MeshData(
            points=mesh.points * factor,
            cells=mesh.cells,
            patches=mesh.patches,
            volume_name=mesh.volume_name,
        ),
        path,
        binary=True,
    )
    return path


def test_a_mesh_in_mm_with_its_unit_is_the_mesh_in_m(tmp_path, box_coarse):
    from cre.fem.forward import frequency_response
    from cre.fem.model import AcousticModel

    in_m = scaled_copy(box_coarse, 1.0, tmp_path / "m.msh")
    in_mm = scaled_copy(box_coarse, 1000.0, tmp_path / "mm.msh")
    metres = read_mesh(in_m)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 1 m box: plausible, no warning
        millimetres = read_mesh(in_mm, unit="mm")
    # x * 1000 * 0.001: two roundings of half an ulp, within 1 m.
    np.testing.assert_allclose(millimetres.points, metres.points, rtol=0, atol=2.3e-16)
    assert np.array_equal(millimetres.cells, metres.cells)
    models = [AcousticModel(m, order=2) for m in (metres, millimetres)]
    dofs = [m.dof_coordinates for m in models]
    np.testing.assert_allclose(dofs[1], dofs[0], rtol=0, atol=4.5e-16)
    sensors = np.array([[0.3, 0.2, 0.1], [0.8, 0.6, 0.5]])
    frf = [frequency_response(m, [60.0, 150.0], sensors, {"x0": 1.0}).values for m in models]
    # Coordinates equal to 2 ulp move the FRF by the condition number times that: below
    # the first mode of the rigid box (171.5 Hz) it is small, and 1e-12 holds.
    np.testing.assert_allclose(frf[1], frf[0], rtol=1e-12)


def test_a_mesh_of_1200_m_is_warned_about(tmp_path, box_coarse):
    in_mm = scaled_copy(box_coarse, 1200.0, tmp_path / "mm.msh")  # a 1.2 m box drawn in mm
    with pytest.warns(
        MeshUnitWarning,
        match=r"the cavity spans 1200 m .*read with \[mesh\] "
        r'unit = "m"\), outside the 1 cm to 50 m of a '
        r'cavity; did you mean unit = "mm"\?',
    ):
        read_mesh(in_mm)
    with pytest.warns(MeshUnitWarning, match=r'spans 0.0012 m .*did you mean unit = "m"\?'):
        read_mesh(scaled_copy(box_coarse, 1.2, tmp_path / "m.msh"), unit="mm")
    with pytest.raises(MeshError, match=r"mesh unit 'kg' is not a length unit"):
        read_mesh(in_mm, unit="kg")
