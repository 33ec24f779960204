"""Other build-ups of a material: when stage 1 fits and stage 2 does not, the model is wrong.

Stage 1 gives each material a free admittance per frequency; stage 2 fits the
material's model to those values. When stage 1 brings the misfit down to the
noise and the fitted model does not, the cavity is right and the material's
*model* is what fails (a carpet laid on an air gap declared as a plain layer).
:func:`suspects` reads that from ``update.json``; :func:`build_ups` makes the
other build-ups of a material, each a candidate ranked with the rest: the same
layer on an air gap, two layers of it, a JCA layer, a panel in front of a
cavity, with the study's thicknesses fixed and what the build-up adds free.
"""

from __future__ import annotations

from dataclasses import dataclass

from cre.admittance import get_model
from cre.diagnosis.walls import AdmittanceModelFor

#: Bounds of what a build-up adds, m: an air gap, a cavity behind a panel.
AIR_GAP = (1e-3, 0.15)
CAVITY = (5e-3, 0.3)
_PANEL = {"mass": (0.05, 50.0), "resistance": (1.0, 1e5), "stiffness": (1e2, 1e9)}
#: Stage 1 within this many noise floors and stage 2 this many times worse: suspect.
STAGE1_FITS = 2.0
STAGE2_WORSE = 3.0


class BuildUp(AdmittanceModelFor):
    """A material given another build-up (``description``: "miki on an air gap")."""

    def __init__(
        self,
        material: str,
        models,
        description: str,
        overrides=None,
        study_keys: dict | None = None,
    ):
        super().__init__(material, models, overrides=overrides)
        self.description = description
        self.study_keys = dict(study_keys or {})

    @property
    def label(self):
        return f"{self.target}: {self.description}"

    def describe(self, values):
        text = ", ".join(
            f"{k} = {v:.4g} {p.unit}".rstrip()
            for (k, v), p in zip(values.items(), self.parameters, strict=True)
        )
        return f"{self.label} ({text})"

    def how_to_add(self, values):
        lines = [
            f"[[material]]  # {self.target!r}, replacing its declaration",
            f'name = "{self.target}"',
            "patches = [" + ", ".join(f'"{p}"' for p in self.patches) + "]",
            f'models = ["{self.model_name}"]',
        ]
        lines += [f"{k} = {v:.4g}" for k, v in self.study_keys.items()]
        if "air_gap_thickness" in values:
            lines.append(f"air_gap = {values['air_gap_thickness']:.4g}")
        free = {k: v for k, v in values.items() if k != "air_gap_thickness"}
        if free:
            lines.append(
                "parameters = { " + ", ".join(f"{k} = {v:.4g}" for k, v in free.items()) + " }"
            )
        return "\n".join(lines)


def _medium(model_name: str) -> str | None:
    """The equivalent-fluid medium of a one-layer model (with or without an air gap)."""
    model = get_model(model_name)
    if len(model.layers) != 1:
        return None
    return model.layers[0][0]


def build_ups(material, current: str, skip=()) -> list[BuildUp]:
    """The other build-ups of a study material whose current model is ``current``.

    Parameters
    ----------
    material : cre.study.Material
        Its patches and thicknesses.
    current : str
        Its model now (registry name): the build-ups are variations of it.
    skip : sequence of str
        Registry names not to make (the study's own alternatives, tried already).
    """
    medium = _medium(current)
    thick = dict(material.thickness)
    if medium is None or set(thick) != set(material.patches):
        return []
    out = []
    gap = current.endswith("-air-gap")
    options = []
    if gap:
        options.append((medium, {}, f"{medium} without its air gap", {}))
    else:
        options.append(
            (f"{medium}-air-gap", {}, f"{medium} on an air gap", {"air_gap_thickness": AIR_GAP})
        )
    if len(get_model(medium).parameters) <= 2:  # two layers of a two-parameter medium
        options.append((f"two-layer-{medium}", {"half": True}, f"two layers of {medium}", {}))
    if medium != "jca":
        options.append(("jca", {}, "a JCA layer", {}))
    options.append(
        (
            "panel-cavity",
            {"panel": True},
            "a panel in front of a cavity",
            {**_PANEL, "cavity_depth": CAVITY},
        )
    )
    for name, rule, description, bounds in options:
        if name == current or name in skip:
            continue
        base = get_model(name)
        models, keys = {}, {}
        for patch in material.patches:
            d = thick[patch]
            if rule.get("panel"):
                models[patch] = base
            elif rule.get("half"):
                models[patch] = base.fix(top_thickness=d / 2, bottom_thickness=d / 2)
                keys = {"thickness": d, "top_thickness": d / 2}
            else:
                fixed = {"thickness": d}
                if "air_gap_thickness" in base.parameter_names and gap:
                    fixed["air_gap_thickness"] = material.air_gap
                models[patch] = base.fix(**fixed)
                keys = {"thickness": d}
        if len(set(thick.values())) > 1:
            keys.pop("thickness", None)  # per patch: the study's own table stays
        out.append(BuildUp(material.name, models, description, bounds, keys))
    return out


@dataclass(frozen=True)
class MaterialCheck:
    """How far stage 1 and stage 2 of an update got for one material.

    Attributes
    ----------
    material : str
    stage1 : float
        Misfit with every material's free admittance (× noise floor).
    updated : float
        Misfit with the fitted models (× noise floor).
    stage2_chi2 : float
        The material's best stage-2 fit: weighted residual sum over its degrees
        of freedom (about 1 when the model follows stage 1 within its uncertainty).
    model : str
        Its best model.
    """

    material: str
    stage1: float
    updated: float
    stage2_chi2: float
    model: str

    @property
    def suspect(self) -> bool:
        """Stage 1 explains the data, the fitted model does not, and this material's
        model cannot follow its stage-1 values."""
        return (
            self.stage1 < STAGE1_FITS
            and self.updated > STAGE2_WORSE * self.stage1
            and self.stage2_chi2 > STAGE2_WORSE
        )

    def text(self) -> str:
        return (
            f"{self.material}: stage 1 (free admittances) reaches {self.stage1:.3g} × the "
            f"noise floor, its {self.model} fit leaves {self.updated:.3g} × (its stage-2 "
            f"χ² per degree of freedom {self.stage2_chi2:.3g}): its model is suspect"
        )


def suspects(update: dict) -> list[MaterialCheck]:
    """One :class:`MaterialCheck` per material of an ``update.json``."""
    misfit = update.get("misfit", {})
    s1 = (misfit.get("stage1") or {}).get("normalized")
    up = (misfit.get("updated") or {}).get("normalized")
    if s1 is None or up is None:
        return []
    out = []
    for material, entry in update.get("stage2", {}).items():
        best = next((f for f in entry.get("fits", []) if f["label"] == entry.get("best")), None)
        if best is None:
            continue
        dof = max(int(best["n_data"]) - int(best["n_params"]), 1)
        out.append(
            MaterialCheck(material, float(s1), float(up), float(best["rss"]) / dof, best["label"])
        )
    return out
