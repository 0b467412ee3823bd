"""LQR / Kalman / LTR against the paper's printed gains, closed forms and python-control."""

import control
import numpy as np
import pytest

from ocmsweep.errors import DesignError
from ocmsweep.core.lqg import kalman, lqr, ltr_process_noise

TOL_PRINTED_4DP = 5e-5   # the paper prints 4 decimals
TOL_MATCH = 1e-9         # two solvers of the same Riccati equation


@pytest.mark.parametrize("quantity, printed", [
    ("k_lqr", 1.3874),   # Section III.A, Eqs. (19)-(20), q = r = 1
    ("l", 2.4142),       # Section III.A, q_est = r_est = 1
])
def test_scalar_gains_match_paper(quantity, printed):
    a, b, c = 1.0, -3.0, 1.0
    if quantity == "k_lqr":
        value = lqr([[a]], [[b]], [[1.0]], [[1.0]]).K[0, 0]
        # Closed form of the scalar Riccati equation 2ap - b²p² + 1 = 0: p = (a + √(a²+b²))/b²,
        # u = -b p x.
        closed = -b * (a + np.hypot(a, b)) / b**2
    else:
        value = kalman([[a]], [[c]], [[1.0]], [[1.0]]).L[0, 0]
        closed = (a + np.hypot(a, c)) / c    # 1 + √2
    assert value == pytest.approx(closed, abs=TOL_MATCH)
    assert value == pytest.approx(printed, abs=TOL_PRINTED_4DP)


@pytest.mark.parametrize("rho, printed, tol", [
    (None, [8.3, 4.7], 0.05),     # Section III.B.3, no LTR (1 decimal printed)
    (1e-4, [117.0, 16.0], 0.5),   # Section III.B.3, LTR rho = 1e-4 (integers printed)
])
def test_two_state_observer_gain_matches_paper(two_state_model, rho, printed, tol):
    m = two_state_model
    L = kalman(m.A, m.C, ltr_process_noise(np.eye(2), m.B, rho), np.eye(1)).L.ravel()
    np.testing.assert_allclose(L, printed, atol=tol)


@pytest.mark.parametrize("seed", range(5))
def test_lqr_and_kalman_match_python_control(seed):
    rng = np.random.default_rng(seed)
    n, m, p = 4, 2, 2
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    Q, R = np.eye(n), np.diag([1.0, 2.0])
    K_ctrl, _, _ = control.lqr(A, B, Q, R)          # u = -K x in python-control
    np.testing.assert_allclose(lqr(A, B, Q, R).K, -K_ctrl, rtol=TOL_MATCH * 1e3, atol=TOL_MATCH)
    L_ctrl, _, _ = control.lqe(A, np.eye(n), C, Q, R)
    np.testing.assert_allclose(kalman(A, C, Q, R).L, L_ctrl, rtol=TOL_MATCH * 1e3, atol=TOL_MATCH)


def test_ltr_adds_b_bt_over_rho():
    B = np.array([[1.0], [2.0]])
    np.testing.assert_allclose(ltr_process_noise(np.eye(2), B, 0.5), np.eye(2) + 2 * B @ B.T)
    np.testing.assert_allclose(ltr_process_noise(np.eye(2), B, None), np.eye(2))


def test_lqr_reference_model_hurwitz(two_state_model):
    m = two_state_model
    res = lqr(m.A, m.B, np.eye(2), np.eye(1))
    assert np.all(np.linalg.eigvals(m.A + m.B @ res.K).real < 0)


def test_not_stabilizable_raises():
    with pytest.raises(DesignError, match="stabiliz"):
        lqr(np.diag([1.0, 2.0]), [[1.0], [0.0]], np.eye(2), np.eye(1))


def test_not_detectable_raises():
    with pytest.raises(DesignError, match="detectab"):
        kalman(np.diag([1.0, 2.0]), [[1.0, 0.0]], np.eye(2), np.eye(1))


def test_nonpositive_rho_raises():
    with pytest.raises(DesignError, match="rho"):
        ltr_process_noise(np.eye(1), np.eye(1), 0.0)
