"""Tests for ocmsweep.core.delay: delay margins of the asymptotic OCM loop (Eqs. 22-28)."""

import numpy as np
import pytest

from ocmsweep.core.delay import (DelayedLoop, delay_margin, delay_margin_curve, delay_margin_ocm,
                            delayed_closed_loop, scalar_delay_margin)
from ocmsweep.errors import DesignError
from ocmsweep.models.linear_model import LinearModel, perturb
from ocmsweep.core.lqg import lqr
from ocmsweep.core.ocm import asymptotic_closed_loop, design_ocm

# One tolerance per quantity.
TAU_TOL = 1e-6        # delay margin [s], absolute (brief: literature cases and agreement)
OMEGA_TOL = 1e-6      # crossing frequency [rad/s], relative
LIMIT_RTOL = 1e-6     # relative gap of t_d(nu -> inf) to the baseline LQG margin

# Verified scalar delay margin at nu_x = nu_y = 1 (Section III.A): computed here by the
# closed form (corrected Eq. 27), the Chen-Gu-Nett pencil and the broken-loop method, and
# bracketed by simulation in test_simulation_brackets_margin.  The paper prints 0.160 s,
# which is what the sign-misprinted Eq. (27), arccos(a/(b k*))/omega, gives.
SCALAR_TD_NU1 = 0.14132456613485841
SCALAR_OMEGA_NU1 = 10.439045260990598


# ----------------------------------------------------------------------------- fixtures

@pytest.fixture(scope="module")
def scalar():
    """Scalar system of Eqs. (19)-(20), q = r = 1 (k_lqr = 1.3874, l = 2.4142 in the paper)."""
    mdl = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])
    des = design_ocm(mdl, Q_lqr=np.eye(1), R_lqr=np.eye(1), Q_est=np.eye(1),
                     R_est=np.eye(1), Q_lyap=np.eye(1))
    return des, mdl


@pytest.fixture(scope="module")
def two_state():
    """Two-state system of Eq. (29), perturbed by dA = 0.05, dB = -0.05, dC = -0.05 (Fig. 3)."""
    mdl = LinearModel.from_matrices([[1.0, 2.0], [1.0, 0.5]], [[1.0], [0.0]], [[0.0, 1.0]])
    des = design_ocm(mdl, Q_lqr=np.eye(2), R_lqr=np.eye(1), Q_est=np.eye(2),
                     R_est=np.eye(1), Q_lyap=np.eye(2))
    plant = perturb(mdl, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
    return des, plant, mdl


def k_star(des, nu):
    """Scalar asymptotic gain k* = k_lqr + (1/nu_x + 1/nu_y) a_ref / b (Section III.A)."""
    return float(des.K_lqr[0, 0] - (2.0 / nu) * des.K_unit[0, 0])


def scalar_dde_margin(a, b):
    """Closed form for x' = a x + b x(t - tau), |b| > |a| (stable at tau = 0).

    A root at j omega needs j omega - a = b e^{-j omega tau}: the moduli give
    omega = sqrt(b^2 - a^2) and the phases omega tau = -arg((j omega - a) / b) mod 2 pi.
    """
    omega = np.sqrt(b * b - a * a)
    return (-np.angle((1j * omega - a) / b)) % (2 * np.pi) / omega, omega


LITERATURE = [
    # x' = -x(t - tau): the classical tau* = pi/2 at omega = 1.
    pytest.param([[0.0]], [[-1.0]], *scalar_dde_margin(0.0, -1.0), id="minus_x_delayed"),
    # x' = -x - 2 x(t - tau): tau* = 2 pi / (3 sqrt 3) at omega = sqrt 3.
    pytest.param([[-1.0]], [[-2.0]], *scalar_dde_margin(-1.0, -2.0), id="scalar_a_b"),
    # The 2-state example used with the Chen-Gu-Nett pencil (tau* ~ 6.1726 in the
    # literature, docs/delay_margins.md Sec. 5).  A_0 diagonal and A_1 lower triangular: the
    # characteristic function factors into x' = -2 x - x(t - tau) (|b| < |a|: stable for
    # every delay) and x' = -0.9 x - x(t - tau), whose closed form gives tau* and
    # omega = sqrt(0.19).
    pytest.param([[-2.0, 0.0], [0.0, -0.9]], [[-1.0, 0.0], [-1.0, -1.0]],
                 *scalar_dde_margin(-0.9, -1.0), id="chen_gu_nett"),
]


# ----------------------------------------------------------------------------- simulator

def simulate_delay(A0, A1, tau, t_end, x0, n_per_tau=40):
    """Fixed-step RK4 for x' = A0 x + A1 x(t - tau) with constant history x0 (method of steps).

    The step is h = tau / n_per_tau so the delayed state sits on the grid; at RK4 half steps
    it is linearly interpolated.  Returns t and x (rows).
    """
    h = tau / n_per_tau
    steps = int(np.ceil(t_end / h))
    N = n_per_tau
    X = np.empty((steps + N + 1, len(x0)))
    X[:N + 1] = x0                                  # history on [-tau, 0]
    for k in range(N, N + steps):
        x, d0, d1 = X[k], X[k - N], X[k - N + 1]
        dm = 0.5 * (d0 + d1)
        k1 = A0 @ x + A1 @ d0
        k2 = A0 @ (x + 0.5 * h * k1) + A1 @ dm
        k3 = A0 @ (x + 0.5 * h * k2) + A1 @ dm
        k4 = A0 @ (x + h * k3) + A1 @ d1
        X[k + 1] = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    t = h * np.arange(-N, steps + 1)
    return t, X


def envelope_ratio(A0, A1, tau, omega):
    """max|x| over the last quarter of the run / max|x| over the second quarter."""
    t_end = 80 * 2 * np.pi / omega
    t, X = simulate_delay(A0, A1, tau, t_end, np.ones(A0.shape[0]))
    amp = np.abs(X).max(axis=1)
    q = t_end / 4
    return amp[t >= 3 * q].max() / amp[(t >= q) & (t < 2 * q)].max()


# ----------------------------------------------------------------------------- literature

@pytest.mark.parametrize("A0, A1, tau_ref, omega_ref", LITERATURE)
@pytest.mark.parametrize("method", ["pencil", "frequency"])
def test_literature_cases(A0, A1, tau_ref, omega_ref, method):
    dm = delay_margin(A0, A1, method=method)
    assert dm.status == "finite" and dm.method == method
    assert abs(dm.tau - tau_ref) < TAU_TOL
    assert dm.omega == pytest.approx(omega_ref, rel=OMEGA_TOL)


def test_closed_form_gives_the_published_margins():
    """The closed form above reproduces the printed values: pi/2, 2 pi/(3 sqrt 3) and the
    literature's 6.1726 (4 digits printed)."""
    assert scalar_dde_margin(0.0, -1.0) == pytest.approx((np.pi / 2, 1.0), rel=1e-15)
    assert scalar_dde_margin(-1.0, -2.0) == pytest.approx(
        (2 * np.pi / (3 * np.sqrt(3)), np.sqrt(3)), rel=1e-15)
    assert scalar_dde_margin(-0.9, -1.0)[0] == pytest.approx(6.1726, abs=5e-5)


def test_delay_independent_and_unstable_at_zero():
    # x' = -2x - x(t - tau): |b| < a, stable for every delay (classical small-gain case).
    for method in ("pencil", "frequency"):
        dm = delay_margin([[-2.0]], [[-1.0]], method=method)
        assert dm.status == "delay_independent" and dm.tau == np.inf
        dm = delay_margin([[1.0]], [[-0.5]], method=method)        # a + b > 0
        assert dm.status == "unstable_at_zero" and dm.tau == 0.0


# ----------------------------------------------------------------------------- scalar system

def test_scalar_gains_match_paper(scalar):
    des, _ = scalar
    # Section III.A prints k_lqr = 1.3874, l = 2.4142.
    assert des.K_lqr[0, 0] == pytest.approx(1.3874, abs=1e-4)
    assert des.L[0, 0] == pytest.approx(2.4142, abs=1e-4)


@pytest.mark.parametrize("nu", [0.01, 0.1, 0.5, 1.0, 3.0, 30.0])
def test_scalar_closed_form_matches_exact_methods(scalar, nu):
    des, mdl = scalar
    cf = scalar_delay_margin(1.0, -3.0, 1.0, k_star(des, nu), des.L[0, 0])
    for method in ("pencil", "frequency"):
        dm = delay_margin_ocm(des, mdl, nu, nu, method=method)
        assert dm.status == cf.status == "finite"
        assert abs(dm.tau - cf.tau) < TAU_TOL
        assert dm.omega == pytest.approx(cf.omega, rel=OMEGA_TOL)


def test_scalar_margin_at_nu_one(scalar):
    des, mdl = scalar
    ks = k_star(des, 1.0)
    cf = scalar_delay_margin(1.0, -3.0, 1.0, ks, des.L[0, 0])
    pen = delay_margin_ocm(des, mdl, 1.0, 1.0, method="pencil")
    frq = delay_margin_ocm(des, mdl, 1.0, 1.0, method="frequency")
    for dm in (cf, pen, frq):
        assert abs(dm.tau - SCALAR_TD_NU1) < TAU_TOL
        assert dm.omega == pytest.approx(SCALAR_OMEGA_NU1, rel=OMEGA_TOL)
    # The printed 0.160 s (Fig. 1, Section III.A.2) is reproduced by Eq. (27) as printed,
    # arccos(a/(b k*))/omega, whose argument has the wrong sign; it is not the margin.
    misprint = np.arccos(1.0 / (-3.0 * ks)) / cf.omega
    assert misprint == pytest.approx(0.160, abs=5e-4)
    assert misprint - cf.tau > 0.015


def test_scalar_small_nu_limit(scalar):
    """Eq. (28): omega_gc -> inf and t_d -> 0 as nu -> 0; exactly t_d |b k*| -> pi/2."""
    des, mdl = scalar
    nus = np.array([1.0, 1e-1, 1e-2, 1e-3, 1e-4])
    curve = delay_margin_curve(des, mdl, nus, method="frequency")
    assert np.all(np.diff(curve.tau) < 0) and np.all(np.diff(curve.omega) > 0)
    beta = np.array([-3.0 * k_star(des, nu) for nu in nus])
    assert curve.tau[-1] * abs(beta[-1]) == pytest.approx(np.pi / 2, rel=1e-3)


def baseline_margin(des, plant, method):
    """Delay margin of the baseline LQG loop u = K_lqr x̂, built from F_0 directly."""
    acl = asymptotic_closed_loop(des, plant)
    n_p = plant.n_states
    K_u = np.hstack([np.zeros((des.K_lqr.shape[0], n_p)), des.K_lqr])
    A0 = acl.F_0 - acl.U @ K_u                     # U = [B_p; B_c + L dD]
    return delay_margin(A0, B_u=acl.U, K_u=K_u, method=method)


def test_large_nu_limit_is_baseline(scalar, two_state):
    des_s, mdl_s = scalar
    des_2, _, mdl_2 = two_state
    for des, plant in ((des_s, mdl_s), (des_2, mdl_2)):
        for method in ("pencil", "frequency"):
            base = baseline_margin(des, plant, method)
            far = delay_margin_ocm(des, plant, 1e8, 1e8, method=method)
            assert base.status == far.status == "finite"
            assert far.tau == pytest.approx(base.tau, rel=LIMIT_RTOL)
    # The perturbed two-state baseline is unstable (Fig. 3): so is OCM at large nu.
    des, plant, _ = two_state
    assert baseline_margin(des, plant, "pencil").status == "unstable_at_zero"
    assert delay_margin_ocm(des, plant, 1e8, 1e8).status == "unstable_at_zero"


# ----------------------------------------------------------------------------- two-state system

@pytest.mark.parametrize("nu", [0.01, 0.1, 0.5, 1.0, 1.1])
@pytest.mark.parametrize("at", ["both", "plant"])
def test_two_state_methods_agree(two_state, nu, at):
    des, plant, _ = two_state
    pen = delay_margin_ocm(des, plant, nu, nu, at=at, method="pencil")
    frq = delay_margin_ocm(des, plant, nu, nu, at=at, method="frequency")
    assert pen.status == frq.status
    if pen.status == "finite":
        assert abs(pen.tau - frq.tau) < TAU_TOL
        assert pen.omega == pytest.approx(frq.omega, rel=OMEGA_TOL)


def test_two_state_unstable_region(two_state):
    # Fig. 5: nu = 1.175 neutrally stable, nu = 1.5 unstable without delay.
    des, plant, _ = two_state
    assert delay_margin_ocm(des, plant, 1.1, 1.1).status == "finite"
    assert delay_margin_ocm(des, plant, 1.5, 1.5).status == "unstable_at_zero"


def test_two_state_small_nu_trend(two_state):
    des, plant, _ = two_state
    curve = delay_margin_curve(des, plant, [1.0, 0.3, 0.1, 0.03, 0.01, 0.003])
    assert np.all(curve.status == "finite")
    assert np.all(np.diff(curve.tau) < 0)


def test_curve_matches_pointwise(two_state):
    des, plant, _ = two_state
    nus = np.array([0.02, 0.2, 0.9, 1.4])
    curve = delay_margin_curve(des, plant, nus, method="frequency")
    for i, nu in enumerate(nus):
        dm = delay_margin_ocm(des, plant, nu, nu, method="pencil")
        assert curve.status[i] == dm.status
        if dm.status == "finite":
            assert abs(curve.tau[i] - dm.tau) < TAU_TOL


def test_reference_states_do_not_change_margin(two_state):
    des, plant, _ = two_state
    s = 2.0 / 0.5
    full = delayed_closed_loop(des, plant, s, include_reference=True)
    red = delayed_closed_loop(des, plant, s, include_reference=False)
    dm_full = delay_margin(full.A0, B_u=full.B_u, K_u=full.K_u, method="pencil")
    dm_red = delay_margin(red.A0, B_u=red.B_u, K_u=red.K_u, method="pencil")
    assert abs(dm_full.tau - dm_red.tau) < TAU_TOL


@pytest.mark.parametrize("at", ["both", "plant"])
def test_split_reassembles_acl(two_state, at):
    """A0 + B_u K_u = A_cl∞ (Eq. 18), also with D_p ≠ D_c (observer row B_c + L dD)."""
    des, _, mdl = two_state
    plant = LinearModel(1.05 * mdl.A, 0.95 * mdl.B, 0.95 * mdl.C, np.array([[0.2]]))
    s = 1.7
    loop = delayed_closed_loop(des, plant, s, at=at)
    acl = asymptotic_closed_loop(des, plant)
    np.testing.assert_allclose(loop.undelayed(), acl.A_0 + s * acl.A_1, atol=1e-12)
    n_p, n_c = plant.n_states, mdl.n_states
    expected = (np.vstack([plant.B, mdl.B + des.L @ plant.D, np.zeros((n_c, 1))]) if at == "both"
                else np.vstack([plant.B, des.L @ plant.D, np.zeros((n_c, 1))]))
    np.testing.assert_allclose(loop.B_u, expected, atol=1e-12)
    assert np.all(loop.A1[n_p + n_c:] == 0)


# ----------------------------------------------------------------------------- random systems

def random_cases():
    rng = np.random.default_rng(20240601)
    cases = []
    for i in range(24):
        n = int(rng.integers(2, 6))
        m = int(rng.integers(1, min(n, 3) + 1))
        A = rng.standard_normal((n, n))
        B = rng.standard_normal((n, m))
        K = lqr(A, B, np.eye(n), np.eye(m)).K * rng.uniform(0.7, 2.5)
        cases.append(pytest.param(A, B, K, id=f"n{n}_m{m}_{i}"))
    return cases


@pytest.mark.parametrize("A0, B, K", random_cases())
def test_random_systems_methods_agree(A0, B, K):
    pen = delay_margin(A0, B_u=B, K_u=K, method="pencil")
    frq = delay_margin(A0, B_u=B, K_u=K, method="frequency")
    via_a1 = delay_margin(A0, B @ K, method="frequency")         # SVD factorization path
    assert pen.status == frq.status == via_a1.status
    if pen.status == "finite":
        assert abs(pen.tau - frq.tau) < TAU_TOL
        assert abs(pen.tau - via_a1.tau) < TAU_TOL
        # At t_d, jω is a root: jωI - A0 - A1 e^{-jω t_d} is singular.
        n = A0.shape[0]
        M = 1j * pen.omega * np.eye(n) - A0 - B @ K * np.exp(-1j * pen.omega * pen.tau)
        assert np.linalg.svd(M, compute_uv=False)[-1] < 1e-8 * max(1.0, np.linalg.norm(M, 2))


def test_loop_gain_unit_modulus_at_crossing():
    A0 = np.array([[-2.0, 0.0], [0.0, -0.9]])
    A1 = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    dm = delay_margin(A0, A1)
    U, sv, Vt = np.linalg.svd(A1)
    loop = DelayedLoop(A0, U * sv, Vt)
    mu = np.linalg.eigvals(loop.loop_gain(dm.omega)[0])
    assert np.min(np.abs(np.exp(-1j * dm.omega * dm.tau) * mu - 1.0)) < 1e-8


# ----------------------------------------------------------------------------- simulation

SIM_CASES = [
    pytest.param("scalar", 0.3, id="scalar_nu0.3"),
    pytest.param("scalar", 1.0, id="scalar_nu1"),
    pytest.param("scalar", 10.0, id="scalar_nu10"),
    pytest.param("two_state", 0.1, id="two_state_nu0.1"),
    pytest.param("two_state", 0.5, id="two_state_nu0.5"),
    pytest.param("two_state", 1.0, id="two_state_nu1"),
]


@pytest.mark.parametrize("system, nu", SIM_CASES)
def test_simulation_brackets_margin(request, system, nu):
    """Below t_d (0.95 t_d) the delayed loop decays, above (1.05 t_d) it grows."""
    if system == "scalar":
        des, plant = request.getfixturevalue("scalar")
    else:
        des, plant, _ = request.getfixturevalue("two_state")
    dm = delay_margin_ocm(des, plant, nu, nu)
    loop = delayed_closed_loop(des, plant, 2.0 / nu, include_reference=False)
    assert envelope_ratio(loop.A0, loop.A1, 0.95 * dm.tau, dm.omega) < 1.0
    assert envelope_ratio(loop.A0, loop.A1, 1.05 * dm.tau, dm.omega) > 1.0


# ----------------------------------------------------------------------------- bad input

@pytest.mark.parametrize("nu_x, nu_y", [(0.0, 1.0), (-1.0, 1.0), (1.0, 0.0), (np.nan, 1.0)])
def test_bad_nu(scalar, nu_x, nu_y):
    des, mdl = scalar
    with pytest.raises(DesignError):
        delay_margin_ocm(des, mdl, nu_x, nu_y)
    with pytest.raises(DesignError):
        delay_margin_curve(des, mdl, [1.0, nu_x], nu_y)


def test_pencil_refuses_large_system():
    rng = np.random.default_rng(1)
    A0 = rng.standard_normal((21, 21)) - 10 * np.eye(21)
    A1 = 0.1 * np.outer(rng.standard_normal(21), rng.standard_normal(21))
    with pytest.raises(DesignError, match="pencil"):
        delay_margin(A0, A1, method="pencil")
    assert delay_margin(A0, A1).method == "frequency"                 # auto switches
    with pytest.raises(DesignError):
        delay_margin(np.eye(3), np.eye(3), method="pencil", max_pencil_states=2)


def test_bad_arguments(scalar):
    des, mdl = scalar
    with pytest.raises(DesignError):
        delay_margin_ocm(des, mdl, 1.0, 1.0, at="observer")
    with pytest.raises(DesignError):
        delay_margin_ocm(des, mdl, 1.0, 1.0, method="magic")
    with pytest.raises(DesignError):
        delay_margin([[1.0, 0.0]], [[1.0]])
    with pytest.raises(DesignError):
        delay_margin([[-1.0]], [[0.5]], B_u=[[1.0]], K_u=[[0.5]])
