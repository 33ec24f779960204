"""Both stages on a reduced basis, enriched until the fitted parameters are certified."""

from dataclasses import replace

import numpy as np
import pytest
from helpers.reduced_cases import band_case

from cre.admittance import get_model
from cre.update import (
    CertifiedFitOptions,
    EnrichmentError,
    OperatingPoint,
    certified_fit,
    enrich,
    fit_stage2,
    stage1,
)
from cre.update.certified_fit import covering_frequencies

MODELS = {
    "roof": get_model("delany-bazley").fix(thickness=0.03),
    "floor": get_model("miki").fix(thickness=0.05),
}


def _fit(s1, previous=None):
    if previous is None:
        return {"walls": fit_stage2(s1, MODELS, n_starts=4)}
    return {"walls": fit_stage2(s1, MODELS, n_starts=1, start=previous["walls"].values)}


@pytest.fixture(scope="module")
def full_order_fit():
    case = band_case("cabin_2d", n_freqs=6)
    return _fit(stage1(case.full, OperatingPoint(case.freqs, case.measured, case.start)))["walls"]


def _relative(full, reduced):
    return {k: (full.values[k] - v) / v for k, v in reduced.values.items()}


def test_estimated_parameter_error_tracks_the_full_order_within_2x(full_order_fit):
    """With the certificate's default tolerances the parameters are 1e-4 off;
    the largest error is estimated within a factor 2 without the full order."""
    case = band_case("cabin_2d", n_freqs=6)
    point = OperatingPoint(case.freqs, case.measured, case.start)
    enrich(case.reduced, point)
    done = certified_fit(case.reduced, point, _fit, CertifiedFitOptions(tol_parameters=1.0))
    fit = done.fits["walls"]
    true = _relative(full_order_fit, fit)
    est = {k: v / fit.values[k] for k, v in done.basis_error["walls"].items()}
    worst = max(true, key=lambda k: abs(true[k]))
    assert abs(true[worst]) > 1e-5  # above the optimizers' floor
    assert 0.5 <= est[worst] / true[worst] <= 2.0


def test_parameters_are_enriched_to_their_tolerance(full_order_fit):
    case = band_case("cabin_2d", n_freqs=6)
    point = OperatingPoint(case.freqs, case.measured, case.start)
    enrich(case.reduced, point)
    r_start = case.reduced.basis.size
    done = certified_fit(case.reduced, point, _fit, CertifiedFitOptions(tol_parameters=1e-5))
    assert done.converged and len(done.history) >= 2  # it had to enrich for them
    assert done.history[0].parameter_error > 1e-5 >= done.history[-1].parameter_error
    assert case.reduced.basis.size > r_start
    assert done.certifications[-1].converged  # e² and pressures still certified
    true = _relative(full_order_fit, done.fits["walls"])
    assert max(abs(v) for v in true.values()) <= 1e-5  # and it holds in truth


def test_unreachable_parameter_tolerance_is_an_error():
    case = band_case("cabin_2d", n_freqs=6)
    point = OperatingPoint(case.freqs, case.measured, case.start)
    enrich(case.reduced, point)
    strict = CertifiedFitOptions(tol_parameters=1e-15, max_rounds=1)
    with pytest.raises(EnrichmentError, match="fitted parameters did not reach .* within 1e-15"):
        certified_fit(case.reduced, point, _fit, strict)
    out = certified_fit(case.reduced, point, _fit, replace(strict, strict=False))
    assert not out.converged and np.isfinite(out.history[-1].parameter_error)


def test_covering_frequencies_leaves_no_room_for_cancelling_parts():
    """The 59k seat fit's parts (units of the tolerance): the two largest picks
    leave 300 and 325 Hz, which 350 Hz had cancelled, above the tolerance."""
    parts = np.array([[0.05, 0.05, 0.05, 0.2, 0.2, 0.2, 0.2, 1.7, 1.6, 1.3, -1.7]])
    picked = covering_frequencies(parts)
    assert sorted(picked) == [7, 8, 9, 10]
    assert picked[0] in (7, 10)  # largest first
    assert covering_frequencies(parts, limit=2) == picked[:2]
    assert covering_frequencies(0.1 * parts) == []  # Σ|parts| = 0.73: nothing to do


def test_covering_frequencies_is_the_fewest_for_one_parameter_and_covers_each():
    """Against every subset: for one parameter, no fewer frequencies leave the
    rest's absolute sum within 1; for several, every row is covered."""
    from itertools import combinations

    rng = np.random.default_rng(7)
    for _ in range(200):
        parts = rng.standard_normal((1, 7)) * rng.uniform(0.05, 1.5)
        picked = covering_frequencies(parts)
        left = np.delete(np.abs(parts), picked, axis=1)
        assert left.sum() <= 1.0
        fewest = next(
            k
            for k in range(8)
            if any(
                np.delete(np.abs(parts), list(c), axis=1).sum() <= 1.0
                for c in combinations(range(7), k)
            )
        )
        assert len(picked) == fewest
        several = rng.standard_normal((3, 7))
        picked = covering_frequencies(several)
        assert len(set(picked)) == len(picked)
        assert np.all(np.delete(np.abs(several), picked, axis=1).sum(axis=1) <= 1.0)
