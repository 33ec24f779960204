"""Two-stage CRE updating of wall admittances, and the one-stage baseline.

- :class:`OperatingPoint`: the frequencies, the measurements and the model state there;
- :func:`stage1`: one complex admittance per material per frequency;
- :func:`fit_stage2`: an admittance model's physical parameters fitted to them
  (single materials or tied groups), with confidence intervals and AIC/BIC;
- :func:`parameter_shift`: how far those parameters move when the stage-1 values do;
- :func:`compare_models`: several models on the same stage-1 data, ranked;
- :func:`one_stage`: the paper's former method, for comparison;
- :func:`accumulated_error`: the frequency-accumulated FRF error;
- on a reduced basis (:mod:`cre.reduced`): :func:`certify` a stage-1 result,
  :func:`enrich` the basis until the tolerance holds over the band, compare
  with the full order where the certificate is weakest with :func:`verify`;
  :func:`certified_stage1` runs stage 1 and certifies the basis at its result,
  :func:`certified_fit` runs both stages and enriches until the fitted
  parameters are certified too.
"""

from cre.update.certificate import Certificate, certify
from cre.update.certified_fit import (
    PARAMETER_TOLERANCE,
    CertifiedFit,
    CertifiedFitOptions,
    FitRound,
    certified_fit,
)
from cre.update.certified_functional import certified_functional
from cre.update.certified_stage1 import certified_stage1
from cre.update.compare import compare_models, comparison_table, plot_comparison
from cre.update.enrich import Enrichment, EnrichmentError, EnrichmentRound, EnrichOptions, enrich
from cre.update.forward_check import accumulated_error
from cre.update.layout import ParameterLayout
from cre.update.one_stage import OneStageResult, one_stage
from cre.update.operating_point import OperatingPoint
from cre.update.stage1 import Stage1Options, Stage1Point, Stage1Result, stage1
from cre.update.stage2 import ModelFit, NotPassive, fit_stage2, parameter_shift
from cre.update.verify import Verification, verify

__all__ = [
    "PARAMETER_TOLERANCE",
    "Certificate",
    "CertifiedFit",
    "CertifiedFitOptions",
    "EnrichOptions",
    "EnrichmentRound",
    "FitRound",
    "Enrichment",
    "EnrichmentError",
    "Verification",
    "certified_fit",
    "certified_functional",
    "certified_stage1",
    "certify",
    "enrich",
    "verify",
    "ModelFit",
    "NotPassive",
    "OneStageResult",
    "OperatingPoint",
    "ParameterLayout",
    "Stage1Options",
    "Stage1Point",
    "Stage1Result",
    "accumulated_error",
    "compare_models",
    "comparison_table",
    "fit_stage2",
    "parameter_shift",
    "one_stage",
    "plot_comparison",
    "stage1",
]
