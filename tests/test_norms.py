"""Tests of the H_σ-2 norm (Eq. 30) in ``ocmsweep.core.norms``."""

import control
import numpy as np
import pytest
from scipy.integrate import quad

from ocmsweep.errors import DesignError
from ocmsweep.models.linear_model import LinearModel, perturb
from ocmsweep.core.norms import (DEFAULT_SIGMA_MARGIN, default_sigma, difference_model,
                            mismatch_norm, sigma_h2_norm)

TWO_STATE = LinearModel.from_matrices([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])  # Eq. (29)


def first_order(a, k=1.0):
    """k / (s + a)."""
    return LinearModel.from_matrices([[-a]], [[1.0]], [[k]])


def random_model(rng, n, m, p, shift=0.0):
    return LinearModel.from_matrices(rng.standard_normal((n, n)) + shift * np.eye(n),
                                     rng.standard_normal((n, m)), rng.standard_normal((p, n)))


def freq_domain_norm(plant, model, sigma):
    """sqrt(1/π ∫_0^∞ trace(G^H G) dω), G = G_p(jω + σ) - G_c(jω + σ), by quadrature."""
    def G(sys, s):
        return sys.C @ np.linalg.solve(s * np.eye(sys.n_states) - sys.A, sys.B) + sys.D

    def f(w):
        E = G(plant, 1j * w + sigma) - G(model, 1j * w + sigma)
        return float(np.real(np.trace(E.conj().T @ E)))

    val, _ = quad(f, 0, np.inf, limit=500, epsabs=1e-13, epsrel=1e-11)
    return np.sqrt(val / np.pi)


# --- hand-computable cases -------------------------------------------------------------

@pytest.mark.parametrize("a", [0.5, 2.0, 7.0])
def test_first_order_h2_is_one_over_sqrt_2a(a):
    res = sigma_h2_norm(first_order(a), sigma=0.0)
    assert res.value == pytest.approx(1 / np.sqrt(2 * a), rel=1e-12)
    assert res.finite and not res.sigma_auto and res.sigma == 0.0


def test_first_order_shift_and_default_sigma_for_unstable_pole():
    # 1/(s - 1): α = 1, σ = 1 + margin = 2, shifted pole at -1 → 1/sqrt(2).
    res = sigma_h2_norm(first_order(-1.0))
    assert res.sigma_auto and res.abscissa == pytest.approx(1.0)
    assert res.sigma == pytest.approx(1.0 + DEFAULT_SIGMA_MARGIN)
    assert res.value == pytest.approx(1 / np.sqrt(2 * (-1.0 + res.sigma)), rel=1e-12)
    # stable model: σ = 0 + margin (the paper requires σ > 0)
    assert sigma_h2_norm(first_order(3.0)).sigma == pytest.approx(DEFAULT_SIGMA_MARGIN)


def test_two_first_order_difference_by_hand():
    # 1/(s+a) - 1/(s+b) = (b-a)/((s+a)(s+b)); H2^2 of k/((s+a)(s+b)) is k^2/(2ab(a+b)).
    a, b, sigma = -0.5, 2.0, 1.25
    res = mismatch_norm(first_order(a), first_order(b), sigma=sigma)
    A, Bb = a + sigma, b + sigma
    assert res.value == pytest.approx(abs(b - a) / np.sqrt(2 * A * Bb * (A + Bb)), rel=1e-12)


def test_identical_models_give_zero():
    res = mismatch_norm(TWO_STATE, TWO_STATE)
    assert res.value == 0.0 and res.finite
    # different state counts: plant = model plus a decoupled unstable state
    model = TWO_STATE
    plant = LinearModel.from_matrices(
        [[1, 2, 0], [1, 0.5, 0], [0, 0, 3.0]], [[1], [0], [1]], [[0, 1, 0]])
    res = mismatch_norm(plant, model)
    assert res.abscissa == pytest.approx(3.0) and res.sigma == pytest.approx(4.0)
    assert res.value == pytest.approx(0.0, abs=1e-7)   # sqrt of round-off at most


def test_feedthrough_mismatch_is_inf_not_nan():
    p = LinearModel.from_matrices([[1.0]], [[1.0]], [[1.0]], [[0.1]])
    c = LinearModel.from_matrices([[1.0]], [[1.0]], [[1.0]], [[0.0]])
    res = mismatch_norm(p, c)
    assert res.value == np.inf and not res.finite and not np.isnan(res.value)
    assert res.sigma == pytest.approx(1.0 + DEFAULT_SIGMA_MARGIN)
    # equal nonzero feed-through cancels: finite
    p2 = LinearModel.from_matrices([[-1.0]], [[1.0]], [[2.0]], [[0.1]])
    c2 = LinearModel.from_matrices([[-1.0]], [[1.0]], [[1.0]], [[0.1]])
    assert mismatch_norm(p2, c2, sigma=0.0).value == pytest.approx(1 / np.sqrt(2))


# --- independent methods ----------------------------------------------------------------

@pytest.mark.parametrize("seed,n_p,n_c,m,p", [(0, 3, 3, 1, 1), (1, 4, 2, 2, 3), (2, 5, 5, 2, 2)])
def test_agrees_with_python_control_on_shifted_system(seed, n_p, n_c, m, p):
    rng = np.random.default_rng(seed)
    plant = random_model(rng, n_p, m, p, shift=0.5)
    model = random_model(rng, n_c, m, p)
    res = mismatch_norm(plant, model)
    assert res.sigma > res.abscissa
    shifted = control.ss(
        np.block([[plant.A - res.sigma * np.eye(n_p), np.zeros((n_p, n_c))],
                  [np.zeros((n_c, n_p)), model.A - res.sigma * np.eye(n_c)]]),
        np.vstack([plant.B, model.B]), np.hstack([plant.C, -model.C]), np.zeros((p, m)))
    assert res.value == pytest.approx(control.norm(shifted, 2), rel=1e-9)


@pytest.mark.parametrize("seed,n_p,n_c", [(3, 2, 2), (4, 3, 1)])
def test_agrees_with_frequency_domain_integral(seed, n_p, n_c):
    rng = np.random.default_rng(seed)
    plant = random_model(rng, n_p, 1, 2, shift=0.3)
    model = random_model(rng, n_c, 1, 2)
    res = mismatch_norm(plant, model, sigma=default_sigma(plant, model, margin=0.7))
    assert res.value == pytest.approx(freq_domain_norm(plant, model, res.sigma), rel=1e-7)


def test_difference_realization_has_the_right_transfer_function():
    rng = np.random.default_rng(5)
    for n_c in (3, 2):
        plant, model = random_model(rng, 3, 2, 2), random_model(rng, n_c, 2, 2)
        diff = difference_model(plant, model)
        for s in (0.3 + 1.1j, 2.0, -0.7j):
            G = lambda m: m.C @ np.linalg.solve(s * np.eye(m.n_states) - m.A, m.B) + m.D
            np.testing.assert_allclose(G(diff), G(plant) - G(model), rtol=1e-10, atol=1e-12)


# --- the two-state system of Eq. (29), Fig. 7 ------------------------------------------

def test_two_state_delta_B_sweep_increases_monotonically():
    dBs = np.linspace(0.0, -0.2, 21)
    res = [mismatch_norm(perturb(TWO_STATE, delta_B=d), TWO_STATE) for d in dBs]
    vals = np.array([r.value for r in res])
    assert vals[0] == 0.0
    assert np.all(np.diff(vals) > 0)
    # A_p = A_c along the sweep, so σ is one value: λ_max = (1.5 + sqrt(8.25))/2, + margin
    sig = {r.sigma for r in res}
    assert len(sig) == 1 and sig.pop() == pytest.approx((1.5 + np.sqrt(8.25)) / 2 + 1.0)
    # G_p - G_c = δ_B G_c exactly, so the norm is |δ_B| ||G_c||_σ-2
    g_c = sigma_h2_norm(TWO_STATE, sigma=res[0].sigma).value
    np.testing.assert_allclose(vals, np.abs(dBs) * g_c, rtol=1e-12)


def test_small_perturbations_are_accurate():
    # error coordinates avoid the sqrt(eps) cancellation of the block-diagonal form
    # (relative to the δ_B actually stored: (1 - 1e-10) - 1 is not exactly -1e-10)
    ratios = []
    for d in (-1e-6, -1e-10):
        plant = perturb(TWO_STATE, delta_B=d)
        realized = abs(plant.B[0, 0] - TWO_STATE.B[0, 0])
        ratios.append(mismatch_norm(plant, TWO_STATE).value / realized)
    assert ratios[1] == pytest.approx(ratios[0], rel=1e-9)


# --- bad input ---------------------------------------------------------------------------

def test_sigma_not_above_eigenvalues_is_design_error():
    lam = (1.5 + np.sqrt(8.25)) / 2
    with pytest.raises(DesignError, match="not above"):
        mismatch_norm(perturb(TWO_STATE, delta_B=-0.1), TWO_STATE, sigma=lam - 0.1)
    with pytest.raises(DesignError, match="not above"):
        mismatch_norm(perturb(TWO_STATE, delta_A=0.1), TWO_STATE, sigma=lam + 0.1)  # A_p's λ
    with pytest.raises(DesignError):
        sigma_h2_norm(first_order(2.0), sigma=-0.5)
    with pytest.raises(DesignError):
        sigma_h2_norm(first_order(2.0), margin=0.0)


def test_io_mismatch_is_design_error():
    two_in = LinearModel.from_matrices([[1.0]], [[1.0, 1.0]], [[1.0]])
    with pytest.raises(DesignError, match="inputs"):
        mismatch_norm(two_in, first_order(1.0))
