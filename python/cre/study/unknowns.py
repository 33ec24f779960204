"""The stage-1 unknowns of a study.

The stage-1 unknowns are one complex admittance per *build-up*: a material
whose patches all have the same fixed parameters (thicknesses) for every one
of its models has one unknown; a material whose patches differ (the seat's
55 mm cushion and 60 mm backrest) has one unknown per patch, named
``material:patch``, and stage 2 ties them so that they share the material's
intrinsic parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

from cre.study import Material, Study

__all__ = ["Unknown", "unknowns_of"]


@dataclass(frozen=True)
class Unknown:
    """One stage-1 unknown: a material's admittance on some of its patches."""

    name: str
    material: str
    patches: tuple[str, ...]


def unknowns_of(study: Study) -> dict[str, Unknown]:
    """The stage-1 unknowns of a study, by name, in the order of its materials."""
    out = {}
    for material in study.materials:
        if _same_build_up(material):
            out[material.name] = Unknown(material.name, material.name, material.patches)
        else:
            for patch in material.patches:
                name = f"{material.name}:{patch}"
                out[name] = Unknown(name, material.name, (patch,))
    return out


def _same_build_up(material: Material) -> bool:
    first = material.patches[0]
    return all(
        material.fixed_parameters(model, patch) == material.fixed_parameters(model, first)
        for model in material.models
        for patch in material.patches[1:]
    )
