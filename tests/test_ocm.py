"""Reference model, asymptotic OCM gain (Eq. 17) and A_cl∞ (Eq. 18)."""

import numpy as np
import pytest
from conftest import unit_design

from ocmsweep.errors import DesignError
from ocmsweep.models.linear_model import LinearModel, perturb
from ocmsweep.core.ocm import asymptotic_closed_loop, design_ocm, s_from_nu
from ocmsweep.core.stability import spectral_abscissa

TOL = 1e-10   # identical algebra by two routes


def test_scalar_matches_eq21(scalar_model):
    """Section III.A: k* = k_lqr + (1/nu_x + 1/nu_y) a_ref / b, A_cl∞ of Eq. (21)."""
    d = unit_design(scalar_model)
    a, b, c = 1.0, -3.0, 1.0
    k, l, a_ref = d.K_lqr[0, 0], d.L[0, 0], d.A_ref[0, 0]
    assert a_ref == pytest.approx(a + b * k, abs=TOL)
    cl = asymptotic_closed_loop(d, scalar_model)
    for nu_x, nu_y in [(1.0, 1.0), (0.1, 3.0), (50.0, 0.02)]:
        s = 1 / nu_x + 1 / nu_y
        k_star = k + s * a_ref / b
        eq21 = np.array([[a, b * k_star], [l * c, a - l * c + b * k_star]])
        np.testing.assert_allclose(cl.reduced(s), eq21, atol=TOL)
        full = cl.matrix(nu_x, nu_y)
        np.testing.assert_allclose(full[:2, :2], eq21, atol=TOL)
        assert full[2, 2] == pytest.approx(a_ref, abs=TOL)


def _closed_loop_by_simulation_rhs(design, plant, s):
    """Independent route to Eq. (18): linearise the right-hand side of Eqs. (1), (2), (4), (17).

    Evaluates d/dt [x, x̂, x_ref] on unit vectors, computing u, y and ŷ explicitly.
    """
    mdl = design.model
    n_p, n_c = plant.n_states, mdl.n_states
    M = mdl.B.T @ np.linalg.inv(design.A_ref).T @ design.P @ mdl.B
    K_ad = -np.linalg.solve(M, mdl.B.T @ design.P) * s

    def rhs(z):
        x, xh, xr = z[:n_p], z[n_p:n_p + n_c], z[n_p + n_c:]
        e = xr - xh
        u = design.K_lqr @ xh + K_ad @ e
        y = plant.C @ x + plant.D @ u
        yh = mdl.C @ xh + mdl.D @ u
        return np.concatenate([plant.A @ x + plant.B @ u,
                               mdl.A @ xh + mdl.B @ u + design.L @ (y - yh),
                               design.A_ref @ xr])

    N = n_p + 2 * n_c
    return np.column_stack([rhs(col) for col in np.eye(N)])


def test_eq18_against_independent_linearisation():
    """n_c < n_p, C_p ≠ C_c and D_p ≠ D_c ≠ 0 (Section II.B allows all three)."""
    rng = np.random.default_rng(3)
    model = LinearModel.from_matrices([[1, 2], [1, 0.5]], [[1, 0.2], [0, 1]], [[0, 1], [1, 0]],
                                      [[0.1, 0.0], [0.0, 0.2]])
    A_p = np.zeros((3, 3))
    A_p[:2, :2] = 1.05 * model.A
    A_p[2, 2] = -5.0
    A_p[0, 2] = 0.3
    plant = LinearModel(A_p, np.vstack([0.95 * model.B, [[0.5, 0.1]]]),
                        np.hstack([0.9 * model.C, rng.standard_normal((2, 1))]),
                        model.D + np.array([[0.05, 0.0], [0.01, -0.03]]))
    d = unit_design(model)
    cl = asymptotic_closed_loop(d, plant)
    for s in (0.0, 0.7, 13.0):
        np.testing.assert_allclose(cl.A_0 + s * cl.A_1, _closed_loop_by_simulation_rhs(d, plant, s),
                                   atol=TOL * 100)


@pytest.mark.parametrize("perturbation, rho, stable", [
    ({}, None, True),                                                           # Fig. 3, unperturbed
    ({"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}, None, False),       # Fig. 3, perturbed
    ({"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}, 1e-4, True),        # Fig. 8, LTR
])
def test_baseline_lqg_stability(two_state_model, perturbation, rho, stable):
    """Baseline (nu → ∞, s = 0) LQG loop of Eq. (29): Figs. 3 and 8."""
    cl = asymptotic_closed_loop(unit_design(two_state_model, rho=rho),
                                perturb(two_state_model, **perturbation))
    assert (spectral_abscissa(cl.F_0) < 0) == stable


def test_adapt_mask_zeroes_columns(two_state_model):
    """Eq. (50): K_ad∞ ∝ B^T P G_x; masked states get zero asymptotic gain."""
    d = unit_design(two_state_model, G_x=[1.0, 0.0])
    full = unit_design(two_state_model)
    assert d.K_unit[0, 1] == 0.0
    assert d.K_unit[0, 0] == pytest.approx(full.K_unit[0, 0], abs=TOL)


def test_s_from_nu():
    assert s_from_nu(2.0, 4.0) == pytest.approx(0.75)
    assert s_from_nu(2.0, adapt_y=False) == pytest.approx(0.5)


def test_singular_asymptotic_gain_matrix_raises():
    model = LinearModel.from_matrices([[-1, 0], [0, -2]], [[1, 0], [0, 0]], [[1, 1]])
    with pytest.raises(DesignError) as exc:
        unit_design(model)
    assert exc.value.key == "model.B"


def test_explicit_reference_must_be_hurwitz(two_state_model):
    with pytest.raises(DesignError, match="Hurwitz"):
        design_ocm(two_state_model, Q_lqr=np.eye(2), R_lqr=np.eye(1), Q_est=np.eye(2),
                   R_est=np.eye(1), Q_lyap=np.eye(2), A_ref=np.diag([-1.0, 0.5]))


def test_mismatched_plant_io_raises(two_state_model):
    plant = LinearModel.from_matrices(two_state_model.A, [[1, 0], [0, 1]], two_state_model.C)
    with pytest.raises(DesignError):
        asymptotic_closed_loop(unit_design(two_state_model), plant)
