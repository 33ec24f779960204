"""Shared fixtures: small meshes made once per test session."""

import pytest

from cre.geometry import box, rectangle


@pytest.fixture(scope="session")
def box_coarse():
    """Box 1.0 × 0.8 × 0.6 m, coarse linear tetrahedra."""
    return box(mesh_size=0.25)


@pytest.fixture(scope="session")
def rectangle_coarse():
    """Rectangle 1.0 × 0.5 m, coarse linear triangles."""
    return rectangle(lx=1.0, ly=0.5, mesh_size=0.15)
