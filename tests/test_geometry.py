"""Built-in geometries: names, measures and mesh size against the geometry's own numbers."""

import gmsh
import numpy as np
import pytest

from cre.fem import geometry
from cre.fem.mesh_check import boundary_facets

SECTION_NAMES = [
    "floor",
    "rear",
    "rear_shelf",
    "rear_window",
    "roof",
    "windshield",
    "dashboard",
    "firewall",
]


def cell_measures(mesh):
    vertices = mesh.points[mesh.cells[:, : mesh.dim + 1]]
    return np.linalg.det(vertices[:, 1:] - vertices[:, :1]) / (2 if mesh.dim == 2 else 6)


def facet_measure(mesh, facets):
    """Total length (2D) or area (3D) of facets, in m or m²."""
    p = mesh.points[facets]
    if mesh.dim == 2:
        return np.linalg.norm(p[:, 1] - p[:, 0], axis=1).sum()
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()


def assert_patches_partition_boundary(mesh):
    """Every boundary facet of the volume mesh is in exactly one patch."""
    boundary = boundary_facets(mesh.cells, mesh.dim)
    tagged = np.vstack([np.sort(f, axis=1) for f in mesh.patches.values()])
    rows, counts = np.unique(tagged, axis=0, return_counts=True)
    assert np.all(counts == 1), "a facet is in two patches"
    assert np.array_equal(rows, boundary)


def edge_lengths(mesh):
    corners = mesh.cells[:, : mesh.dim + 1]
    pairs = [(a, b) for a in range(mesh.dim + 1) for b in range(a + 1, mesh.dim + 1)]
    return np.concatenate(
        [
            np.linalg.norm(mesh.points[corners[:, a]] - mesh.points[corners[:, b]], axis=1)
            for a, b in pairs
        ]
    )


def shoelace(vertices):
    x, y = np.asarray(vertices).T
    return 0.5 * (x @ np.roll(y, -1) - y @ np.roll(x, -1))


@pytest.mark.parametrize("order", [1, 2])
def test_box(order):
    lx, ly, lz = 1.0, 0.8, 0.6
    mesh = geometry.box(lx, ly, lz, mesh_size=0.25, order=order)
    assert mesh.dim == 3 and mesh.geometric_order == order and mesh.volume_name == "air"
    assert sorted(mesh.patches) == ["x0", "x1", "y0", "y1", "z0", "z1"]
    assert_patches_partition_boundary(mesh)
    assert cell_measures(mesh).sum() == pytest.approx(lx * ly * lz, rel=1e-12)
    lengths = {"x": lx, "y": ly, "z": lz}
    for name, facets in mesh.patches.items():
        axis = "xyz".index(name[0])
        assert np.allclose(mesh.points[facets, axis], 0.0 if name[1] == "0" else lengths[name[0]])
        others = [lengths[a] for a in "xyz" if a != name[0]]
        assert facet_measure(mesh, facets) == pytest.approx(np.prod(others), rel=1e-12)
    assert "box(lx=1.0" in mesh.source


def test_duct_is_a_long_box():
    mesh = geometry.duct(length=0.5, width=0.05, height=0.04, mesh_size=0.05)
    assert cell_measures(mesh).sum() == pytest.approx(0.5 * 0.05 * 0.04, rel=1e-12)
    assert facet_measure(mesh, mesh.patches["x0"]) == pytest.approx(0.05 * 0.04, rel=1e-12)
    assert np.ptp(mesh.points, axis=0) == pytest.approx([0.5, 0.05, 0.04])
    assert mesh.source.startswith("cre.fem.geometry.duct(")


@pytest.mark.parametrize("order", [1, 2])
def test_rectangle(order):
    mesh = geometry.rectangle(1.2, 0.1, mesh_size=0.05, order=order)
    assert mesh.points.shape[1] == 2 and mesh.cells.shape[1] == (3 if order == 1 else 6)
    assert sorted(mesh.patches) == ["x0", "x1", "y0", "y1"]
    assert_patches_partition_boundary(mesh)
    assert cell_measures(mesh).sum() == pytest.approx(0.12, rel=1e-12)
    assert facet_measure(mesh, mesh.patches["y0"]) == pytest.approx(1.2, rel=1e-12)
    assert facet_measure(mesh, mesh.patches["x1"]) == pytest.approx(0.1, rel=1e-12)
    assert np.allclose(mesh.points[mesh.patches["x1"], 0], 1.2)


@pytest.mark.parametrize("order", [1, 2])
def test_cabin_2d_matches_the_polygon(order):
    mesh = geometry.cabin_2d(mesh_size=0.1, order=order)
    vertices = [v for v, _ in geometry.CABIN_SECTION]
    assert mesh.volume_name == "cabin"
    assert list(mesh.patches) == SECTION_NAMES
    assert [name for _, name in geometry.CABIN_SECTION] == SECTION_NAMES
    assert_patches_partition_boundary(mesh)
    assert cell_measures(mesh).sum() == pytest.approx(shoelace(vertices), rel=1e-12)
    for i, name in enumerate(SECTION_NAMES):
        a, b = np.array(vertices[i]), np.array(vertices[(i + 1) % len(vertices)])
        facets = mesh.patches[name]
        assert facet_measure(mesh, facets) == pytest.approx(np.linalg.norm(b - a), rel=1e-12)
        # Every node of the patch lies on the segment from a to b.
        d, t = mesh.points[facets.ravel()] - a, b - a
        assert np.allclose(d[:, 0] * t[1] - d[:, 1] * t[0], 0.0, atol=1e-12)
    assert facet_measure(mesh, mesh.patches["floor"]) == pytest.approx(2.6)


@pytest.mark.parametrize("order", [1, 2])
def test_cabin_3d(order):
    mesh = geometry.cabin_3d(mesh_size=0.25, order=order)
    width = geometry.CABIN_WIDTH
    seat = [np.array(b) for b in (geometry.SEAT_CUSHION, geometry.SEAT_BACKREST)]
    required = {"dashboard", "windshield", "roof", "floor", "side_left", "side_right", "rear"}
    assert required | {"seat_cushion", "seat_backrest"} <= set(mesh.patches)
    assert set(mesh.patches) == set(SECTION_NAMES) | {
        "side_left",
        "side_right",
        "seat_cushion",
        "seat_backrest",
    }
    assert mesh.volume_name == "cabin"
    assert_patches_partition_boundary(mesh)

    vertices = [v for v, _ in geometry.CABIN_SECTION]
    seat_volume = sum(np.prod(hi - lo) for lo, hi in seat)
    expected = shoelace(vertices) * width - seat_volume
    assert cell_measures(mesh).sum() == pytest.approx(expected, rel=1e-12)

    area = {name: facet_measure(mesh, f) for name, f in mesh.patches.items()}
    assert area["side_left"] == pytest.approx(shoelace(vertices), rel=1e-12)
    assert area["side_right"] == pytest.approx(shoelace(vertices), rel=1e-12)
    footprint = sum(np.prod((hi - lo)[:2]) for lo, hi in seat)
    assert area["floor"] == pytest.approx(2.6 * width - footprint, rel=1e-12)
    roof = np.subtract(vertices[4], vertices[5])
    assert area["roof"] == pytest.approx(np.linalg.norm(roof) * width, rel=1e-12)
    (c0, c1), (b0, b1) = seat
    dx, dy, dz = c1 - c0
    cushion = dx * dy + dy * dz + 2 * dx * dz  # top, front, two sides
    bx, by, bz = b1 - b0
    backrest = bx * by + by * bz + by * (b1[2] - c1[2]) + 2 * bx * bz  # top, back, front, sides
    assert area["seat_cushion"] == pytest.approx(cushion, rel=1e-12)
    assert area["seat_backrest"] == pytest.approx(backrest, rel=1e-12)
    assert np.allclose(mesh.points[mesh.patches["side_left"], 1], 0.0)
    assert np.allclose(mesh.points[mesh.patches["side_right"], 1], width)


def test_quadratic_nodes_are_edge_midpoints():
    linear = geometry.cabin_3d(mesh_size=0.3)
    mesh = geometry.cabin_3d(mesh_size=0.3, order=2)
    assert np.array_equal(mesh.cells[:, :4].shape, linear.cells.shape)
    edges = [(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)]
    for k, (a, b) in enumerate(edges):
        mid = 0.5 * (mesh.points[mesh.cells[:, a]] + mesh.points[mesh.cells[:, b]])
        assert np.allclose(mesh.points[mesh.cells[:, 4 + k]], mid, atol=1e-12)
    # P2 nodes = vertices + distinct edges of the linear mesh.
    pairs = np.sort(linear.cells[:, edges].reshape(-1, 2), axis=1)
    assert len(mesh.points) == len(linear.points) + len(np.unique(pairs, axis=0))


@pytest.mark.parametrize(
    "make",
    [
        lambda mesh_size: geometry.rectangle(1.0, 0.8, mesh_size=mesh_size),
        geometry.cabin_2d,
        geometry.box,
    ],
    ids=["rectangle", "cabin_2d", "box"],
)
def test_mesh_size_controls_the_size(make):
    coarse, fine = make(mesh_size=0.2), make(mesh_size=0.1)
    for mesh, h in ((coarse, 0.2), (fine, 0.1)):
        lengths = edge_lengths(mesh)
        assert 0.7 * h < np.median(lengths) < 1.4 * h
        assert lengths.max() < 2.0 * h
    ratio = len(fine.cells) / len(coarse.cells)
    expected = 2.0**coarse.dim
    assert 0.6 * expected < ratio < 1.5 * expected


def test_meshing_is_deterministic():
    a, b = geometry.cabin_3d(mesh_size=0.3), geometry.cabin_3d(mesh_size=0.3)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.cells, b.cells)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mesh_size": 0}, "mesh_size"),
        ({"mesh_size": -1.0}, "mesh_size"),
        ({"mesh_size": "fine"}, "mesh_size"),
        ({"mesh_size": float("nan")}, "mesh_size"),
        ({"order": 3}, "order"),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        geometry.cabin_2d(**kwargs)


def test_running_gmsh_session_is_left_alone():
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("mine")
        gmsh.model.occ.addDisk(0, 0, 0, 1, 1)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.77)
        geometry.rectangle(mesh_size=0.05)
        assert gmsh.isInitialized()
        assert gmsh.model.getCurrent() == "mine"
        assert gmsh.model.getEntities(2) == [(2, 1)]
        assert gmsh.option.getNumber("Mesh.MeshSizeMax") == 0.77
    finally:
        gmsh.finalize()


def locate(mesh, point):
    """Barycentric coordinates of a point in every tetrahedron; the containing cell's row."""
    v = mesh.points[mesh.cells[:, :4]]
    jacobian = np.transpose(v[:, 1:] - v[:, :1], (0, 2, 1))
    t = np.linalg.solve(jacobian, (point - v[:, 0])[..., None])[..., 0]
    bary = np.column_stack([1 - t.sum(axis=1), t])
    return np.flatnonzero(np.all(bary >= -1e-12, axis=1))


def test_microphones_and_driver_ear_are_in_the_air():
    mesh = geometry.cabin_3d(mesh_size=0.2)
    boundary_nodes = np.unique(np.concatenate([f.ravel() for f in mesh.patches.values()]))
    mics = geometry.cabin_3d_microphones(6, seed=3, clearance=0.12)
    assert mics.shape == (6, 3)
    assert np.array_equal(mics, geometry.cabin_3d_microphones(6, seed=3, clearance=0.12))
    assert not np.allclose(mics, geometry.cabin_3d_microphones(6, seed=4, clearance=0.12))
    for point in [*mics, geometry.driver_ear()]:
        assert len(locate(mesh, point)) >= 1
    distance = np.linalg.norm(mesh.points[boundary_nodes][None] - mics[:, None], axis=2)
    assert distance.min() >= 0.12
    assert np.all(geometry.clearance_3d(mics) >= 0.12)
    outside = [[1.2, 0.4, 0.3], [0.1, 0.7, 1.1], [1.0, -0.1, 0.5]]  # seat, above windshield, side
    assert np.all(geometry.clearance_3d(outside) <= 0)
