"""Diagnosis: compare the model with measurements, see where it fails, learn which
physical effect is missing, add it and watch the error fall.

The workflow: build a :class:`Problem` (a CRE functional, the diagnosis
frequencies, the measurements) and the user's :class:`ModelState`; look at
:func:`compare` and :func:`localize`; call :func:`suggest`, which screens every
effect on every plausible target cheaply, fits the best and ranks them by
what remains of ``e²`` relative to the noise floor; add the winner to a
:class:`RevisionHistory` and plot the error falling.
"""

from cre.diagnosis.basis_choice import CostEstimate, choose, estimate
from cre.diagnosis.buildups import BuildUp, build_ups
from cre.diagnosis.compare import Comparison, compare, model_frf
from cre.diagnosis.effects import (
    EFFECT_KINDS,
    BulkDamping,
    Effect,
    EffectParameter,
    SoundSpeed,
    SourceGain,
    StateDerivative,
)
from cre.diagnosis.fitting import Fit, fit_effect, objective
from cre.diagnosis.free_wall import FreeWall, free_admittance
from cre.diagnosis.leak import hole_impedance, leak_admittance
from cre.diagnosis.leak_effect import Leak
from cre.diagnosis.localize import Localization, all_walls_functional, localize
from cre.diagnosis.pairs import Combined
from cre.diagnosis.position import SensorPosition, SourcePosition
from cre.diagnosis.problem import Evaluation, ModelState, Problem
from cre.diagnosis.ranking import Candidate
from cre.diagnosis.render import export_vtu, residual_figure, wall_figure, wall_views
from cre.diagnosis.revisions import Revision, RevisionHistory
from cre.diagnosis.screening import Screen, screen_effect, screen_smooth, screen_walls
from cre.diagnosis.suggest import Suggestion, suggest
from cre.diagnosis.walls import Absorber, AdmittanceModelFor, Panel, SpreadLeak, wall_candidates

__all__ = [
    "Comparison",
    "Localization",
    "Revision",
    "RevisionHistory",
    "all_walls_functional",
    "compare",
    "export_vtu",
    "localize",
    "model_frf",
    "wall_figure",
    "wall_views",
    "residual_figure",
    "BuildUp",
    "Combined",
    "CostEstimate",
    "SensorPosition",
    "SourcePosition",
    "build_ups",
    "choose",
    "estimate",
    "screen_smooth",
    "EFFECT_KINDS",
    "Absorber",
    "AdmittanceModelFor",
    "BulkDamping",
    "Candidate",
    "Effect",
    "EffectParameter",
    "Evaluation",
    "Fit",
    "FreeWall",
    "Leak",
    "ModelState",
    "Panel",
    "Problem",
    "Screen",
    "SoundSpeed",
    "SpreadLeak",
    "SourceGain",
    "StateDerivative",
    "Suggestion",
    "fit_effect",
    "free_admittance",
    "hole_impedance",
    "leak_admittance",
    "objective",
    "screen_effect",
    "screen_walls",
    "suggest",
    "wall_candidates",
]
