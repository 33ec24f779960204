"""Stage 2: fitting admittance models to stage-1 values (no FE solve)."""

import numpy as np
import pytest

from cre.admittance import get_model, seat_model
from cre.fem.fluid import Fluid
from cre.update import Stage1Point, Stage1Result, compare_models, fit_stage2
from cre.update.layout import ParameterLayout

FLUID = Fluid()
RHO_C = FLUID.density * FLUID.sound_speed
FREQS = np.arange(50.0, 501.0, 40.0)


def synthetic_stage1(models, values, noise=0.0, seed=0):
    """Stage-1 points from known models, with complex noise of relative std ``noise``."""
    rng = np.random.default_rng(seed)
    points = []
    for f in FREQS:
        adm, unc = {}, {}
        for m, model in models.items():
            a = model.admittance(np.array([f]), FLUID, **values[m])[0]
            s = noise * abs(a)
            adm[m] = a + s * (rng.standard_normal() + 1j * rng.standard_normal()) / np.sqrt(2)
            unc[m] = complex(s, s) / np.sqrt(2) if noise else complex(np.nan, np.nan)
        points.append(Stage1Point(f, adm, unc, 0.0, 1.0, 1.0, 1, 1, 0.0, True, ""))
    return Stage1Result(points, list(models))


WILSON = {"porosity": 0.95, "tortuosity": 1.0, "flow_resistivity": 1e4, "shape_factor": 1.0}


def test_exact_values_give_back_the_parameters():
    """Parameters inside their bounds (tortuosity 1 sits on one; the paper's
    case is checked to 1 % in the examples) are recovered to the optimizer's
    tolerance."""
    truth = {"porosity": 0.9, "tortuosity": 1.25, "flow_resistivity": 1.5e4, "shape_factor": 1.4}
    models = {"roof": get_model("wilson").fix(thickness=0.03)}
    s1 = synthetic_stage1(models, {"roof": truth})
    fit = fit_stage2(s1, models, start={"roof.flow_resistivity": 3e4, "roof.porosity": 0.7})
    for k, v in truth.items():
        assert abs(fit.values[f"roof.{k}"] - v) / v < 1e-6
    assert fit.rss < 1e-16
    assert fit.n_data == 2 * len(FREQS) and fit.n_params == 4


def test_tied_seat_group_shares_parameters():
    """Backrest and cushion: same foams, different thickness, one parameter set."""
    models = {"backrest": seat_model(0.060), "cushion": seat_model(0.055)}
    truth = {
        "top_flow_resistivity": 7282.0,
        "bottom_flow_resistivity": 9053.0,
        "top_tortuosity": 1.16,
        "bottom_tortuosity": 1.28,
        "top_porosity": 0.98,
        "bottom_porosity": 0.98,
    }
    s1 = synthetic_stage1(models, {"backrest": truth, "cushion": truth})
    layout = ParameterLayout(models, tie=[["backrest", "cushion"]])
    assert layout.size == 8 and all(k.startswith("backrest+cushion.") for k in layout.names)
    fit = fit_stage2(s1, models, tie=[["backrest", "cushion"]], n_starts=4)
    assert fit.rss < 1e-10
    f = np.linspace(40, 600, 7)
    for m in models:
        exact = models[m].admittance(f, FLUID, **truth)
        assert np.allclose(fit.admittance(f, m), exact, rtol=1e-5)


@pytest.fixture(scope="module")
def seat_fit():
    """The tied two-layer Wilson seat fitted to noisy stage-1 values: models,
    stage 1, tie and fit, which the parameter-shift tests move."""
    models = {"backrest": seat_model(0.060), "cushion": seat_model(0.055)}
    truth = {
        "top_flow_resistivity": 7282.0,
        "bottom_flow_resistivity": 9053.0,
        "top_tortuosity": 1.16,
        "bottom_tortuosity": 1.28,
        "top_porosity": 0.98,
        "bottom_porosity": 0.98,
    }
    s1 = synthetic_stage1(models, {"backrest": truth, "cushion": truth}, noise=0.02)
    tie = [["backrest", "cushion"]]
    fit = fit_stage2(s1, models, tie=tie, n_starts=4)
    return models, s1, tie, fit


def test_parameter_shift_predicts_the_refit(seat_fit):
    """The first-order move of a two-layer tied fit to noisy values equals the
    move of a refit to slightly moved values. At a relative move of 1e-5 the
    parameters move by up to 5e-4 of their value, and the second-order part
    measured at 1e-4 and 1e-3 (2 % and 10 %) puts it near 0.5 % here: 5 % leaves
    a factor ten."""
    import dataclasses

    from cre.update import parameter_shift

    models, s1, tie, fit = seat_fit
    rng = np.random.default_rng(1)
    n = len(FREQS)
    shift = {
        m: 1e-5 * s1.admittance(m) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
        for m in models
    }
    points = [
        dataclasses.replace(p, admittance={m: p.admittance[m] + shift[m][i] for m in models})
        for i, p in enumerate(s1.points)
    ]
    refit = fit_stage2(
        Stage1Result(points, s1.materials), models, tie=tie, n_starts=1, start=fit.values
    )
    predicted = parameter_shift(fit, s1, shift)
    moved = {k: refit.values[k] - v for k, v in fit.values.items()}
    scale = max(abs(v) / abs(fit.values[k]) for k, v in predicted.items())
    assert scale > 1e-5  # the fit amplifies the move: not a trivial check
    for k, v in fit.values.items():
        assert abs(moved[k] - predicted[k]) <= 0.05 * scale * abs(v), k
    # Parameters held at a bound (here top porosity and bottom tortuosity, 1) do not move.
    held = [k for k, v in fit.values.items() if abs(v - 1.0) < 1e-12]
    assert len(held) == 2 and all(predicted[k] == 0.0 for k in held)
    parts = parameter_shift(fit, s1, shift, by_frequency=True)
    eps = np.finfo(float).eps
    for k, v in predicted.items():
        # The same parts summed in another order: within n ε of their absolute sum.
        assert parts[k].shape == (n,)
        assert abs(parts[k].sum() - v) <= n * eps * np.abs(parts[k]).sum()
    # A shift at one frequency has a part there only, and the map is linear:
    # twice the shift gives exactly twice the change (scaling by 2 is exact).
    one = {m: np.where(np.arange(n) == 3, shift[m], 0.0) for m in models}
    alone = parameter_shift(fit, s1, one, by_frequency=True)
    assert all(np.all(np.delete(v, 3) == 0.0) for v in alone.values())
    doubled = parameter_shift(fit, s1, {m: 2 * v for m, v in shift.items()})
    assert all(doubled[k] == 2 * v for k, v in predicted.items())
    with pytest.raises(ValueError, match="no admittance shift for material.*cushion"):
        parameter_shift(fit, s1, {"backrest": shift["backrest"]})


def test_parameter_shift_predicts_the_refit_when_the_uncertainties_move(seat_fit):
    """A weighted fit moves when the stage-1 uncertainties (its weights) move: the
    first-order change from ``uncertainty_shift`` equals a refit's, and is zero
    for a fit without weights. At a relative move of 1e-4 the parameters move
    by up to 5.4e-4 of their value and the refit differs by 0.4 % of that (2e-6
    of the values: the fit's own stopping floor; at 1e-5 that floor is 4 % of the
    move, at 1e-3 the second-order part 1.4 %): 5 % leaves a factor ten."""
    import dataclasses

    from cre.update import parameter_shift

    models, s1, tie, fit = seat_fit
    rng = np.random.default_rng(2)
    n = len(FREQS)
    sigma = {m: s1.uncertainty(m) for m in models}
    dsig = {
        m: 1e-4
        * (sigma[m].real * rng.standard_normal(n) + 1j * sigma[m].imag * rng.standard_normal(n))
        for m in models
    }
    points = [
        dataclasses.replace(p, uncertainty={m: p.uncertainty[m] + dsig[m][i] for m in models})
        for i, p in enumerate(s1.points)
    ]
    refit = fit_stage2(
        Stage1Result(points, s1.materials), models, tie=tie, n_starts=1, start=fit.values
    )
    zero = {m: np.zeros(n, dtype=complex) for m in models}
    predicted = parameter_shift(fit, s1, zero, uncertainty_shift=dsig)
    moved = {k: refit.values[k] - v for k, v in fit.values.items()}
    scale = max(abs(v) / abs(fit.values[k]) for k, v in predicted.items())
    assert scale > 1e-4  # reweighting a fit to noisy values moves it: not a trivial check
    for k, v in fit.values.items():
        assert abs(moved[k] - predicted[k]) <= 0.05 * scale * abs(v), k
    unweighted = fit_stage2(s1, models, tie=tie, n_starts=1, start=fit.values, weighted=False)
    still = parameter_shift(unweighted, s1, zero, weighted=False, uncertainty_shift=dsig)
    assert all(v == 0.0 for v in still.values())
    with pytest.raises(ValueError, match="no uncertainty shift for material.*cushion"):
        parameter_shift(fit, s1, zero, uncertainty_shift={"backrest": dsig["backrest"]})


def test_confidence_intervals_cover_the_truth_under_noise():
    """With stage-1 uncertainties as weights, 95 % intervals cover the truth in
    about 95 % of repetitions (checked over 40 seeds: at least 80 %)."""
    models = {"wall": get_model("delany-bazley").fix(thickness=0.05)}
    # A truth where Delany–Bazley is passive over the band (σ ≤ 4271 N·s/m⁴ at 50 Hz):
    # stage 2 fits only there, so a truth beyond it could not be covered.
    truth = {"flow_resistivity": 2500.0}
    hits = 0
    for seed in range(40):
        s1 = synthetic_stage1(models, {"wall": truth}, noise=0.02, seed=seed)
        fit = fit_stage2(s1, models, n_starts=2)
        lo, hi = fit.ci95["wall.flow_resistivity"]
        hits += lo <= truth["flow_resistivity"] <= hi
    assert hits >= 32


def test_model_comparison_ranks_the_generating_model_first():
    truth = {"wall": WILSON}
    models = {"wall": get_model("wilson").fix(thickness=0.04)}
    s1 = synthetic_stage1(models, truth, noise=0.005, seed=2)
    fits = compare_models(
        s1,
        lambda name: {"wall": get_model(name).fix(thickness=0.04)},
        ["delany-bazley", "miki", "wilson"],
        n_starts=4,
    )
    assert fits[0].label == "wilson"
    assert fits[0].aic < fits[1].aic - 10


def test_unknown_material_and_bad_start():
    models = {"roof": get_model("wilson").fix(thickness=0.03)}
    s1 = synthetic_stage1(models, {"roof": WILSON})
    with pytest.raises(ValueError, match="stage 1 has no values for material.*floor"):
        fit_stage2(s1, {"floor": models["roof"]})
    with pytest.raises(ValueError, match=r"roof.porosity = 1.5 .*outside its bounds"):
        fit_stage2(s1, models, start={"roof.porosity": 1.5})
    with pytest.raises(ValueError, match="unknown parameter 'roof.sigma'"):
        fit_stage2(s1, models, start={"roof.sigma": 1e4})
