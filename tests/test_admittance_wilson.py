"""Wilson's relaxation model: convention, limits, match to JCA, and the one-parameter form."""

import numpy as np
import pytest

import cre.admittance as ad
from cre.fem.fluid import Fluid

# ρc² = γP₀ exactly, so that Wilson's (ρc² based) and JCA's (γP₀ based) bulk
# moduli have the same limits.
FLUID = Fluid(density=1.2, sound_speed=float(np.sqrt(1.4 * 101325.0 / 1.2)))
FOAM = dict(porosity=0.9, tortuosity=1.6, flow_resistivity=3e4, shape_factor=1.7)


def _tau_vor(p=FOAM, fluid=FLUID):
    return 2 * fluid.density * p["tortuosity"] / (p["porosity"] * p["flow_resistivity"])


def _freq_for(omega_tau):
    return np.atleast_1d(omega_tau / _tau_vor() / (2 * np.pi))


def _printed(freqs, p, fluid, tau_vor, tau_ent):
    """The paper's (8)–(9) exactly as printed, i.e. for e^{-iωt}."""
    w, g, q = 2 * np.pi * freqs, fluid.gamma, np.sqrt(p["tortuosity"])
    ent = 1 + (g - 1) / np.sqrt(1 - 1j * w * tau_ent)
    vor = 1 - 1 / np.sqrt(1 - 1j * w * tau_vor)
    zc = fluid.impedance * q / p["porosity"] * (ent * vor) ** -0.5
    gamma = w / fluid.sound_speed * q * (ent / vor) ** 0.5
    return zc, gamma


def test_e_plus_j_omega_t_is_the_conjugate_of_the_printed_formulas():
    freqs = np.geomspace(10.0, 10000.0, 50)
    tau_v, tau_e = ad.wilson_relaxation_times(**FOAM, fluid=FLUID)
    zc, gamma = _printed(freqs, FOAM, FLUID, tau_v, tau_e)
    ours = ad.wilson(freqs, **FOAM, fluid=FLUID)
    np.testing.assert_allclose(ours.characteristic_impedance, np.conj(zc), rtol=1e-13)
    np.testing.assert_allclose(ours.propagation_constant, np.conj(gamma), rtol=1e-13)
    # As printed and combined with (7) (an e^{+jωt} formula) the layer is active.
    printed_layer = -1j * zc / np.tan(gamma * 0.05)
    assert np.all(printed_layer.real < 0)
    assert np.all(ad.rigid_backed_impedance(ours, 0.05).real > 0)


def test_relaxation_times_are_paper_12_13():
    tau_v, tau_e = ad.wilson_relaxation_times(**FOAM, fluid=FLUID)
    assert tau_v == pytest.approx(2 * 1.2 * 1.6 / (0.9 * 3e4), rel=1e-15)
    assert tau_e == pytest.approx(FLUID.prandtl * 1.7**2 * tau_v, rel=1e-15)
    # The general relaxation form with these times is the 4-parameter model.
    f = np.geomspace(20.0, 5000.0, 10)
    general = ad.wilson_relaxation(f, 0.9, 1.6, tau_v, tau_e, FLUID)
    four = ad.wilson(f, **FOAM, fluid=FLUID)
    np.testing.assert_allclose(
        general.characteristic_impedance, four.characteristic_impedance, rtol=1e-15
    )
    with pytest.raises(
        ValueError, match="tau_vor = 0.0 is outside the allowed range \\(0, inf\\) s"
    ):
        ad.wilson_relaxation(f, 0.9, 1.6, 0.0, tau_e, FLUID)


@pytest.mark.parametrize("omega_tau", [1e-3, 1e-4, 1e-5])
def test_low_frequency_density_tends_to_sigma_over_j_omega(omega_tau):
    f = _freq_for(omega_tau)
    rho = ad.wilson(f, **FOAM, fluid=FLUID).density
    limit = FOAM["flow_resistivity"] / (1j * 2 * np.pi * f)
    assert limit.imag < 0  # e^{+jωt}: a resistive density is −jσ/ω
    # 1 − (1 + jx)^(-1/2) = (jx/2)(1 − 3jx/4 + …), so ρ̃ jω/σ = 1 + (3/4) j x + O(x²):
    # the leading error term is known, including its phase.
    error = rho / limit - 1
    np.testing.assert_allclose(error, 0.75j * omega_tau, rtol=2 * omega_tau)


def test_high_frequency_limits_are_the_inviscid_adiabatic_fluid():
    f = _freq_for(1e8)
    medium = ad.wilson(f, **FOAM, fluid=FLUID)
    # Corrections decay like (ωτ)^(-1/2) = 1e-4.
    np.testing.assert_allclose(
        medium.density, FLUID.density * FOAM["tortuosity"] / FOAM["porosity"], rtol=2e-4
    )
    np.testing.assert_allclose(
        medium.bulk_modulus, FLUID.bulk_modulus / FOAM["porosity"], rtol=2e-4
    )
    # Low frequency: isothermal compressibility, K̃ → ρc²/(γΩ).
    low = ad.wilson(_freq_for(1e-6), **FOAM, fluid=FLUID)
    np.testing.assert_allclose(
        low.bulk_modulus, FLUID.bulk_modulus / (FLUID.gamma * FOAM["porosity"]), rtol=1e-5
    )


def _matched_jca(freqs):
    """JCA with the lengths that make (12)–(13) its exact low/high-frequency match:
    Λ = sqrt(8ηq²/(σΩ)) and Λ' = s_B Λ."""
    p = FOAM
    lam = np.sqrt(8 * FLUID.viscosity * p["tortuosity"] / (p["flow_resistivity"] * p["porosity"]))
    return ad.jca(
        freqs,
        porosity=p["porosity"],
        tortuosity=p["tortuosity"],
        flow_resistivity=p["flow_resistivity"],
        viscous_length=lam,
        thermal_length=p["shape_factor"] * lam,
        fluid=FLUID,
    )


def test_wilson_matches_jca_at_low_frequency():
    errors = []
    for omega_tau in (1e-3, 1e-5):
        f = _freq_for(omega_tau)
        w, j = ad.wilson(f, **FOAM, fluid=FLUID), _matched_jca(f)
        err = np.abs(w.density / j.density - 1)[0]
        assert err <= omega_tau  # both are σ/(jω)(1 + O(ωτ))
        assert np.abs(w.bulk_modulus / j.bulk_modulus - 1)[0] <= omega_tau
        errors.append(err)
    assert errors[0] / errors[1] == pytest.approx(100.0, rel=0.05)  # first order in ωτ


def test_wilson_matches_jca_at_high_frequency():
    rho_inf = FLUID.density * FOAM["tortuosity"] / FOAM["porosity"]
    k_inf = FLUID.bulk_modulus / FOAM["porosity"]
    errors = []
    for omega_tau in (1e6, 1e8):
        f = _freq_for(omega_tau)
        w, j = ad.wilson(f, **FOAM, fluid=FLUID), _matched_jca(f)
        # The first correction, ∝ (jωτ)^(-1/2), is what (12)–(13) match; what is
        # left differs at the next order, (ωτ)^(-1/2) relative to it.
        bound = 2 / np.sqrt(omega_tau)
        err_rho = np.abs((w.density - rho_inf) / (j.density - rho_inf) - 1)[0]
        err_k = np.abs((w.bulk_modulus - k_inf) / (j.bulk_modulus - k_inf) - 1)[0]
        assert err_rho <= bound and err_k <= bound
        errors.append(err_rho)
    assert errors[0] / errors[1] == pytest.approx(10.0, rel=0.05)


def test_one_parameter_form_is_paper_10_11_conjugated():
    fluid = Fluid()
    f, sigma = np.geomspace(20.0, 8000.0, 30), 1.5e4
    x = fluid.density * f / sigma
    ent = 1 + (fluid.gamma - 1) / np.sqrt(1 + 19j * x)
    vor = 1 - 1 / np.sqrt(1 + 13j * x)
    medium = ad.wilson_one_parameter(f, sigma, fluid)
    np.testing.assert_allclose(
        medium.characteristic_impedance, fluid.impedance * (ent * vor) ** -0.5, rtol=1e-13
    )
    np.testing.assert_allclose(
        medium.propagation_constant,
        2 * np.pi * f / fluid.sound_speed * (ent / vor) ** 0.5,
        rtol=1e-13,
    )


@pytest.mark.parametrize("sigma", [5e3, 2e4, 1e5])
def test_one_parameter_form_stays_close_to_delany_bazley(sigma):
    """Measured over 0.01 ≤ ρf/σ ≤ 1 (any σ: both depend on ρf/σ only):
    |Z_c,W/Z_c,DB − 1| ≤ 0.125 (largest at ρf/σ = 0.01; 0.062 at 0.1),
    |Γ_W/Γ_DB − 1| ≤ 0.072, and |α_W − α_DB| ≤ 0.058 for rigid-backed layers
    of 1–10 cm. Two relaxation constants cannot follow the DB power laws
    over two decades: the least-squares best pair (ωτ = 12.7 X and 34.5 X
    instead of 13 X and 19 X) still leaves a misfit of 0.11 somewhere, so
    "a few percent" holds only for X ≳ 0.1. The bounds below are the
    measured maxima plus about 5 %: they catch a wrong constant or sign.
    """
    fluid = Fluid()
    f = np.geomspace(0.01, 1.0, 400) * sigma / fluid.density
    with pytest.warns(ad.ValidityRangeWarning):  # f hits the ends of the range
        db = ad.delany_bazley(f, sigma, fluid)
    w1 = ad.wilson_one_parameter(f, sigma, fluid)
    assert np.max(np.abs(w1.characteristic_impedance / db.characteristic_impedance - 1)) <= 0.13
    assert np.max(np.abs(w1.propagation_constant / db.propagation_constant - 1)) <= 0.076
    mid = f * fluid.density / sigma >= 0.1
    assert (
        np.max(np.abs(w1.characteristic_impedance / db.characteristic_impedance - 1)[mid]) <= 0.065
    )
    for d in (0.01, 0.025, 0.05, 0.1):
        a_db = ad.absorption_coefficient(ad.rigid_backed_impedance(db, d), fluid)
        a_w1 = ad.absorption_coefficient(ad.rigid_backed_impedance(w1, d), fluid)
        assert np.max(np.abs(a_db - a_w1)) <= 0.061
