"""Degenerate cases of the reduced CRE: a band below the first non-zero mode,
repeated eigenvalues, patches outside the basis, dependent directions, and
enrichment over a band with many modes."""

import numpy as np
import pytest
from helpers.reduced_cases import band_case, true_errors

from cre.fem.forward import frequency_response
from cre.fem.geometry import box
from cre.fem.model import AcousticModel
from cre.functional import CreFunctional
from cre.reduced import ReducedCreFunctional, build_basis
from cre.reduced.orthonormal import m_orthonormalize, m_orthonormalize_blocks
from cre.update import EnrichmentError, EnrichOptions, OperatingPoint, enrich
from cre.update.certificate import E2_TOLERANCE


def test_band_below_the_first_nonzero_mode():
    # First non-zero mode of the 1.0 m box: c/2 ≈ 172 Hz; the band is 5–40 Hz.
    case = band_case("box", band=(5.0, 40.0), n_freqs=5)
    basis = case.reduced.basis
    assert basis.n_modes >= 6  # the floor on the count, the constant mode included
    assert abs(basis.eigenvalues[0]) < 1e-8
    out = enrich(case.reduced, OperatingPoint(case.freqs, case.measured, case.start))
    assert out.converged
    e2_err, p_err = true_errors(case, case.start)
    assert e2_err.max() < 0.01 and p_err.max() < 1e-3


def test_cube_repeated_eigenvalues():
    model = AcousticModel(box(0.7, 0.7, 0.7, mesh_size=0.2), order=2)
    basis = build_basis(model, (100.0, 450.0))
    lam = basis.eigenvalues
    f = np.sqrt(np.abs(lam)) * 343.2 / (2 * np.pi)
    # (1,0,0), (0,1,0), (0,0,1) at c/(2L) ≈ 245 Hz: three modes, none missing.
    near = np.abs(f - 343.2 / 1.4) < 5.0
    assert near.sum() == 3
    gram = basis.vectors.T @ (model.unit_mass() @ basis.vectors)
    assert np.abs(gram - np.eye(basis.size)).max() < 1e-9
    rng = np.random.default_rng(3)
    sensors = rng.uniform(0.1, 0.6, (6, 3))
    loads = {"x0": 1.0}
    mats = {"wall": ["y1"]}
    a = {"wall": 1 / (1.204 * 343.2 * (2 - 1j))}
    freqs = np.array([150.0, 245.0, 350.0])
    meas = frequency_response(model, freqs, sensors, loads, {"y1": a["wall"] * 1.1}).values
    rf = ReducedCreFunctional(model, sensors, loads, mats, basis=basis)
    out = enrich(rf, OperatingPoint(freqs, meas, a))
    assert out.converged
    full = CreFunctional(model, sensors, loads, mats)
    for i, fr in enumerate(freqs):
        e_full = full.evaluate(fr, meas[i], a).total
        e_red = rf.evaluate(fr, meas[i], a).total
        assert e_red == pytest.approx(e_full, rel=E2_TOLERANCE)  # what was certified


def test_patch_not_in_the_basis_is_a_clear_error_or_is_added():
    case = band_case("box", band=(60.0, 200.0), n_freqs=3, patches=["z0", "z1", "x0"])
    rf, f, meas = case.reduced, case.freqs[1], case.measured[1]
    with pytest.raises(ValueError, match="'y0'.*no static correction"):
        rf.evaluate(f, meas, case.start, fixed={"y0": 1e-4})
    # Gradients of patches without corrections are NaN, never a silent number.
    res = rf.evaluate(f, meas, case.start)
    assert np.isnan(res.grad_patch["y0"]).all() and np.isfinite(res.grad_patch["z0"]).all()
    # The constructor adds what the functional itself needs.
    extra = ReducedCreFunctional(
        case.model, case.full.sensors, {"y1": 1.0}, {"m": ["x1"]}, basis=rf.basis
    )
    assert {"y1", "x1"} <= set(extra.basis.patches)
    rf.basis.add_patches(["y0"])
    assert np.isfinite(rf.evaluate(f, meas, case.start, fixed={"y0": 1e-4}).total)


def test_wrong_model_and_path_are_rejected():
    case = band_case("box", band=(60.0, 200.0), n_freqs=2)
    other = AcousticModel(box(1.0, 0.8, 0.6, mesh_size=0.3), order=1)
    with pytest.raises(ValueError, match="another model"):
        ReducedCreFunctional(
            other, case.full.sensors, {"x0": 1.0}, {"m": ["z1"]}, basis=case.reduced.basis
        )
    with pytest.raises(ValueError, match="path 'C' only"):
        case.reduced.evaluate(case.freqs[0], case.measured[0], case.start, path="B")
    with pytest.raises(ValueError, match="0 < f_lo <= f_hi"):
        build_basis(case.model, (300.0, 100.0))


def test_orthonormalization_deflates_dependent_directions():
    model = AcousticModel(box(1.0, 0.8, 0.6, mesh_size=0.3), order=1)
    m0 = model.unit_mass()
    rng = np.random.default_rng(0)
    v = m_orthonormalize(None, rng.standard_normal((model.n_dofs, 5)), m0)
    w = np.hstack([v @ rng.standard_normal((5, 3)), rng.standard_normal((model.n_dofs, 2))])
    w[:, 4] = w[:, 3] + 1e-12 * rng.standard_normal(model.n_dofs)
    new = m_orthonormalize(v, w, m0)
    assert new.shape[1] == 1  # three in span(V), one duplicate
    both = np.hstack([v, new])
    assert np.abs(both.T @ (m0 @ both) - np.eye(6)).max() < 1e-12


def test_blocks_are_orthonormalized_each_on_its_own():
    # The certificate orthonormalizes every frequency's corrections in one
    # call: each block must come out as m_orthonormalize makes it alone, with
    # its M product, and the deflation must stay within its block.
    model = AcousticModel(box(1.0, 0.8, 0.6, mesh_size=0.3), order=1)
    m0 = model.unit_mass()
    rng = np.random.default_rng(1)
    v = m_orthonormalize(None, rng.standard_normal((model.n_dofs, 5)), m0)
    a = rng.standard_normal((model.n_dofs, 3))
    b = np.hstack([v @ rng.standard_normal((5, 2)), rng.standard_normal((model.n_dofs, 2))])
    # Inner products of n-vectors of unit M-norm carry at most n·ε of rounding
    # (measured: a few ε on this 85-dof box).
    tol = model.n_dofs * np.finfo(float).eps
    for passes in (1, 2):
        w, mw, kept = m_orthonormalize_blocks(v, np.hstack([a, b]), [3, 4], m0, passes=passes)
        assert kept == [3, 2]  # b's two directions in span(V) are dropped
        assert np.abs(mw - m0 @ w).max() < tol * np.abs(mw).max()
        for block, cols in ((a, slice(0, 3)), (b, slice(3, 5))):
            alone = m_orthonormalize(v, block, m0, passes=passes)
            wb = w[:, cols]
            assert np.abs(wb.T @ (m0 @ wb) - np.eye(wb.shape[1])).max() < tol
            assert np.abs(v.T @ (m0 @ wb)).max() < tol
            # Same span as alone: projecting one onto the other loses nothing.
            overlap = alone.T @ (m0 @ wb)
            assert np.abs(overlap.T @ overlap - np.eye(wb.shape[1])).max() < tol


def test_enrichment_terminates_on_a_band_with_many_modes():
    case = band_case("cabin_2d", band=(50.0, 900.0), n_freqs=40, cutoff=1.2)
    n_band = int(np.sum(case.reduced.basis.eigenvalues <= (2 * np.pi * 900 / 343.2) ** 2))
    assert n_band >= 50
    point = OperatingPoint(case.freqs, case.measured, case.start)
    out = enrich(case.reduced, point, EnrichOptions(per_round=3))
    assert out.converged and out.certificate.holds()
    e2_err, _ = true_errors(case, case.start)
    assert e2_err.max() < 0.01


def test_enrichment_reports_failure():
    case = band_case("cabin_2d", band=(50.0, 400.0), n_freqs=8)
    point = OperatingPoint(case.freqs, case.measured, case.start)
    with pytest.raises(EnrichmentError, match="did not reach"):
        enrich(case.reduced, point, EnrichOptions(max_rounds=1))
    out = enrich(case.reduced, point, EnrichOptions(max_rounds=1, tol_e2=1e-14, strict=False))
    assert not out.converged
