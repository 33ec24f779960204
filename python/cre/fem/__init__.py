"""The finite-element model of a cavity: mesh, fluid, sources and the forward solve.

- :mod:`cre.fem.mesh_data`, :mod:`cre.fem.mesh_io`, :mod:`cre.fem.mesh_check`:
  the mesh, read, written and checked;
- :mod:`cre.fem.geometry`: the meshes of the built-in cavities;
- :mod:`cre.fem.fluid`: the air;
- :mod:`cre.fem.model`: the assembled acoustic model (:class:`~cre.fem.model.AcousticModel`);
- :mod:`cre.fem.sources`: the excitations;
- :mod:`cre.fem.forward`: the forward frequency response.

This package does not import its modules, so that :mod:`cre.fem.fluid` (pure
physics) is used without the compiled core.
"""
