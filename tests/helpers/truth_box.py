"""The box of the blind hidden-effect tests, as the user's model sees it: gmsh, ten walls.

A box ``[0, lx] × [0, ly] × [0, lz]`` whose four long faces are cut in two at
``x = lx/2`` (``y0_front`` ... ``z1_back``) and whose end faces ``x0``, ``x1``
are whole: ten patches, so that a wall map has something to choose from. The
independent truth (:mod:`skfem_truth`, :func:`skfem_truth.halves`) has the same
patches on its own structured mesh.
"""

from __future__ import annotations

import numpy as np

from cre.fem.geometry._generate import add_named_groups, bounding_box, generate
from cre.fem.mesh_data import MeshData

LENGTHS = (1.0, 0.8, 0.6)


def split_box(mesh_size: float, lengths=LENGTHS) -> MeshData:
    """The ten-patch box meshed by gmsh with linear tetrahedra (P2 is the model's order)."""
    lx, ly, lz = lengths

    def build(gmsh):
        occ = gmsh.model.occ
        a = occ.addBox(0.0, 0.0, 0.0, lx / 2, ly, lz)
        b = occ.addBox(lx / 2, 0.0, 0.0, lx / 2, ly, lz)
        occ.fragment([(3, a)], [(3, b)])
        occ.synchronize()
        names = {}
        for _, tag in gmsh.model.getEntities(2):
            low, high = bounding_box(gmsh, 2, tag)
            axis = int(np.argmin(high - low))
            centre = 0.5 * (low + high)
            if axis == 0 and 1e-3 < centre[0] < lx - 1e-3:
                continue  # the cut inside the air, not a wall
            side = "0" if centre[axis] < 0.5 * lengths[axis] else "1"
            name = "xyz"[axis] + side
            if axis != 0:
                name += "_front" if centre[0] < lx / 2 else "_back"
            names[tag] = name
        add_named_groups(gmsh, 2, names)
        gmsh.model.addPhysicalGroup(3, [t for _, t in gmsh.model.getEntities(3)], name="air")

    return generate(
        build, dim=3, mesh_size=mesh_size, order=1, source=f"tests.truth_box.split_box({mesh_size})"
    )
