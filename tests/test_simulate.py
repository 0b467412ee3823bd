"""Tests of the OCM time simulator (ocmsweep.core.simulate).

Reference values and their sources:

* Fig. 5 / Eq. (29) two-state case (paper Section III.B): nu = 0.01 decays fast,
  nu = 1.175 is (nearly) neutral, nu = 1.5 grows.  The quantitative prediction is the
  spectral abscissa of A_cl∞ (Eq. 18) from ``ocmsweep.core.ocm.asymptotic_closed_loop``;
  its exact critical value is nu ≈ 1.1767 (Brent's method below; the paper prints 1.175).
* Baseline LQG of the perturbed plant: unstable without LTR (Fig. 3), stable with
  LTR rho = 1e-4 (Fig. 8), observer gains [8.3, 4.7] and [117, 16] (paper Section III.B.3); the
  exact rates are the eigenvalues of the baseline closed loop F_0.
* Scalar system Eqs. (19)-(20), Gamma = 1e6 (Fig. 2): MRAC regulates without delay,
  is unstable with tau = 0.001 s; OCM nu = 1 handles tau = 0.001 s (margin 0.160 s, Fig. 1).
"""

import numpy as np
import pytest
from scipy.optimize import brentq

from ocmsweep.errors import DesignError
from ocmsweep.models.linear_model import LinearModel, perturb
from ocmsweep.core.ocm import asymptotic_closed_loop, design_ocm
from ocmsweep.core.simulate import (Command, InputLimits, RelativeChain, eq33_limits,
                               frozen_gain_closed_loop, growth_rate, simulate)

I2, I1 = np.eye(2), np.eye(1)
MODEL = LinearModel.from_matrices([[1.0, 2.0], [1.0, 0.5]], [[1.0], [0.0]], [[0.0, 1.0]])  # Eq. 29
PLANT = perturb(MODEL, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)                         # Fig. 5
SCALAR = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])                              # Eqs. 19-20


def _design(rho=None):
    return design_ocm(MODEL, Q_lqr=I2, R_lqr=I1, Q_est=I2, R_est=I1, Q_lyap=I2, rho=rho)


def _fig5(nu, **kw):
    return simulate(_design(), PLANT, x0=[10.0, -1.0], gamma_x=1e4, gamma_y=1e4, nu_x=nu, **kw)


@pytest.fixture(scope="module")
def fig5_batch():
    nus = np.array([0.01, 0.1, 1.175, 1.5])
    return nus, _fig5(nus, t_final=30.0, record_every=10)


def test_step_halving_converges():
    """Strang/RK4 at the default step agrees with half the step (second order)."""
    nus = np.array([0.0, 0.01, 1.5])
    a = _fig5(nus, t_final=8.0)
    b = _fig5(nus, t_final=8.0, dt=a.dt / 2, record_every=2)
    k = len(a.t) - 1                                      # the last sample is t_final rounded up
    assert np.allclose(a.t[:k], b.t[:k])
    rel = np.abs(a.x[:, :k] - b.x[:, :k]).max(axis=(1, 2)) / np.abs(a.x).max(axis=(1, 2))
    relK = (np.abs(a.K_x[:, :k] - b.K_x[:, :k]).max(axis=(1, 2, 3))
            / np.abs(a.K_x).max(axis=(1, 2, 3)))
    # MRAC (nu = 0): undamped gain/observer exchange at ω h ≈ 1; measured 1.5e-3 (states)
    # and 6.1e-2 (gains, during the t ≈ 1 s transient).  OCM nu = 0.01, 1.5: measured
    # ≤ 1.3e-5 (states) and ≤ 3e-4 (gains).
    assert rel[0] < 5e-3 and relK[0] < 0.1
    assert np.all(rel[1:] < 1e-4) and np.all(relK[1:] < 1e-3)
    # a quarter step changes MRAC ~4x less than the half step (second order)
    c = _fig5(0.0, t_final=8.0, dt=a.dt / 4, record_every=4)
    rel2 = np.abs(b.x[0, :k] - c.x[0, :k]).max() / np.abs(a.x[0]).max()
    assert rel2 < rel[0] / 2.5


def test_linear_and_rk4_state_flows_agree():
    """The Taylor (linear) state sub-flow equals RK4 on the linear frozen-gain loop."""
    a = _fig5([0.0, 0.5], t_final=3.0, method="linear")
    b = _fig5([0.0, 0.5], t_final=3.0, method="rk4")
    assert np.allclose(a.x, b.x, rtol=1e-9, atol=1e-9 * np.abs(a.x).max())
    assert np.allclose(a.K_y, b.K_y, rtol=1e-9, atol=1e-9 * np.abs(a.K_y).max())


def test_batch_equals_single_runs(fig5_batch):
    nus, res = fig5_batch
    one = _fig5(1.5, t_final=30.0, record_every=10)
    assert np.array_equal(one.x[0], res.x[3])
    assert one.growth_rate[0] == res.growth_rate[3]


def test_fig5_large_gamma_follows_asymptotic_prediction(fig5_batch):
    """Γ = 1e4: measured envelope growth rates vs the abscissa of A_cl∞ (Eq. 18)."""
    nus, res = fig5_batch
    acl = asymptotic_closed_loop(_design(), PLANT)

    def abscissa(nu):
        return np.linalg.eigvals(acl.matrix(nu, nu)).real.max()

    nu_crit = brentq(abscissa, 1.0, 1.3, xtol=1e-10)
    assert nu_crit == pytest.approx(1.1767, abs=1e-4)        # exact; paper prints 1.175
    pred = np.array([abscissa(nu) for nu in nus])
    # (measured 2026: -0.31835, -0.27316, -0.000229, 0.036930; pred -0.31855, -0.27333,
    #  -0.000230, 0.036942)
    assert res.growth_rate[0] < -0.2                         # Fig. 5: nu = 0.01 fast decay
    assert res.growth_rate[3] > 0.02                         # Fig. 5: nu = 1.5 unstable
    assert abs(res.growth_rate[2]) < 0.005                   # Fig. 5: nu = 1.175 neutral
    assert np.allclose(res.growth_rate, pred, atol=1e-3)
    # the gains settle: frozen-gain loop has the asymptotic spectrum
    assert np.allclose(res.frozen_abscissa, pred, atol=1e-3)
    assert not res.diverged.any()
    assert res.max_abs_output[0] < 15.0 and res.final_gain_norm[0] < 50.0


def test_baseline_lqg_unstable_without_ltr_stable_with_ltr():
    """Γ = 0 (no adaptation): Fig. 3 (unstable) and Fig. 8 (LTR rho = 1e-4, stable)."""
    rates = {}
    for rho in (None, 1e-4):
        des = _design(rho)
        res = simulate(des, PLANT, t_final=30.0, x0=[10.0, -1.0], gamma_x=0.0, gamma_y=0.0)
        F0 = asymptotic_closed_loop(des, PLANT).F_0
        exact = np.linalg.eigvals(F0).real.max()
        assert res.growth_rate[0] == pytest.approx(exact, abs=0.01)
        assert res.frozen_abscissa[0] == pytest.approx(exact, abs=1e-12)
        assert np.all(res.K_x == 0)
        rates[rho] = res.growth_rate[0]
    assert rates[None] > 0.2 and rates[1e-4] < -0.5
    assert np.allclose(_design().L.ravel(), [8.3, 4.7], atol=0.05)
    assert np.allclose(_design(1e-4).L.ravel(), [117, 16], atol=1.0)


def _scalar(nu, tau, **kw):
    des = design_ocm(SCALAR, Q_lqr=I1, R_lqr=I1, Q_est=I1, R_est=I1, Q_lyap=I1)
    return simulate(des, SCALAR, t_final=2.0, x0=[1.0], gamma_x=1e6, gamma_y=1e6,
                    nu_x=nu, delay=tau, record_every=3, **kw)


def test_scalar_delay_mrac_vs_ocm():
    """Fig. 2: MRAC regulates at tau = 0, goes unstable at tau = 1 ms; OCM nu = 1 is stable."""
    mrac = _scalar(0.0, 0.0)
    assert not mrac.diverged[0] and mrac.growth_rate[0] < -1.0
    assert mrac.state_norm[0, -1] < 0.1
    mrac_d = _scalar(0.0, 1e-3)
    assert mrac_d.diverged[0] and mrac_d.diverged_time[0] < 0.5
    mrac_d2 = _scalar(0.0, 1e-3, dt=1e-3 / 6)                 # not a step-size artefact
    assert mrac_d2.diverged[0] and mrac_d2.diverged_time[0] < 0.5
    ocm_d = _scalar(1.0, 1e-3)
    assert not ocm_d.diverged[0] and ocm_d.growth_rate[0] < -1.0
    assert round(1e-3 / ocm_d.dt) * ocm_d.dt == pytest.approx(1e-3, rel=1e-12)
    # the delayed input: the plant gets u(t - tau), zero before tau (samples are tau apart;
    # u_applied is the command the integrator applied, equal to u(t - tau) to O(h))
    assert ocm_d.t[1] == pytest.approx(1e-3, rel=1e-12)
    assert np.all(ocm_d.u_applied[0, 0] == 0)
    du = np.abs(ocm_d.u_applied[0, 1:] - ocm_d.u[0, :-1]).max()
    assert du < 3e-3 * np.abs(ocm_d.u).max()


def _four_input(limits, **kw):
    """A 4-input, 4-state system whose commands exceed the limits."""
    A = np.array([[0.5, 1.0, 0.0, 0.0], [0.0, -0.3, 1.0, 0.0],
                  [0.0, 0.0, 0.2, 1.0], [-1.0, 0.0, 0.0, -0.5]])
    mdl = LinearModel.from_matrices(A, np.eye(4), np.eye(4)[:2])
    I4 = np.eye(4)
    des = design_ocm(mdl, Q_lqr=I4, R_lqr=I4, Q_est=I4, R_est=np.eye(2), Q_lyap=I4)
    plant = perturb(mdl, delta_A=0.05, delta_B=-0.05)
    return simulate(des, plant, t_final=2.0, x0=[20.0, -15.0, 10.0, 5.0], gamma_x=10.0,
                    gamma_y=10.0, nu_x=0.5, limits=limits, **kw)


def test_limits_absolute_and_eq33_difference_chain():
    lim = eq33_limits(4, absolute=35.0, relative=2.0)
    assert np.array_equal(lim.lower, [-35, -np.inf, -np.inf, -np.inf])
    res = _four_input(lim)
    u, ua = res.u[0], res.u_applied[0]
    assert np.abs(u[:, 1:]).max() > 2.0                       # the limits are active
    assert np.abs(ua[:, 0]).max() <= 35.0
    assert np.abs(ua[:, 1:]).max() <= 2.0
    assert np.array_equal(ua, lim.apply(u))
    pos = lim.positions(ua)                                   # flap deflections (Eq. 33)
    assert np.array_equal(pos[:, 1], ua[:, 0] + ua[:, 1])
    assert np.all(np.abs(np.diff(pos, axis=1)) <= 2.0 + 1e-12)
    assert np.all(np.isfinite(res.x))


def test_limits_position_chain_and_bounds():
    lim = InputLimits.build(4, bound=[30.0, 30.0, 30.0, 30.0],
                            chains=[RelativeChain((0, 1, 2, 3), (2.0, 2.0, 2.0))])
    res = _four_input(lim)
    u, ua = res.u[0], res.u_applied[0]
    assert np.abs(np.diff(u, axis=1)).max() > 2.0              # commands violate the chain
    assert np.abs(ua).max() <= 30.0
    assert np.all(np.abs(np.diff(ua, axis=1)) <= 2.0 * (1 + 1e-15) + 1e-12)
    # unconstrained channels pass through unchanged
    free = InputLimits.build(4, upper=[np.inf, 1.0, np.inf, np.inf])
    v = np.array([[5.0, 5.0, -7.0, 0.5]])
    assert np.array_equal(free.apply(v), [[5.0, 1.0, -7.0, 0.5]])


def test_limits_with_delay_respected_in_applied_input():
    lim = InputLimits.build(4, bound=5.0)
    res = _four_input(lim, delay=0.01)
    assert np.abs(res.u[0]).max() > 5.0
    assert np.abs(res.u_applied[0]).max() <= 5.0
    assert np.all(res.u_applied[0, res.t < 0.01 - 1e-12] == 0)


def test_feedthrough_linear_vs_rk4_and_limits():
    """D_p ≠ D_c with K_y: the algebraic loop is solved the same way by both flows."""
    mdl = LinearModel.from_matrices(MODEL.A, MODEL.B, MODEL.C, [[0.2]])
    plant = perturb(mdl, delta_A=0.05, delta_B=-0.05, delta_C=-0.05, delta_D=0.5)
    des = design_ocm(mdl, Q_lqr=I2, R_lqr=I1, Q_est=I2, R_est=I1, Q_lyap=I2)
    kw = dict(t_final=3.0, x0=[10.0, -1.0], gamma_x=1e3, gamma_y=1e3, nu_x=0.1)
    a = simulate(des, plant, method="linear", **kw)
    b = simulate(des, plant, method="rk4", **kw)
    assert np.allclose(a.x, b.x, rtol=1e-8, atol=1e-8 * np.abs(a.x).max())
    y = plant.C @ a.x[0].T + plant.D @ a.u_applied[0].T
    assert np.allclose(a.y[0], y.T)
    c = simulate(des, plant, limits=InputLimits.build(1, bound=20.0), **kw)
    assert np.abs(c.u_applied).max() <= 20.0 < np.abs(c.u).max()


def test_tracking_command_drives_reference_model():
    """x_ref' = A_ref x_ref + B_ref r: closed-form step response of the scalar reference."""
    des = design_ocm(SCALAR, Q_lqr=I1, R_lqr=I1, Q_est=I1, R_est=I1, Q_lyap=I1)
    a_ref = des.A_ref[0, 0]
    cmd = Command.step(2.0, [[1.0]], t_start=0.0, K_ff=[[-a_ref / 3.0]], B_obs=None)
    res = simulate(des, SCALAR, t_final=3.0, x0=[0.0], gamma_x=100.0, nu_x=1.0, command=cmd)
    exact = 2.0 / -a_ref * (1 - np.exp(a_ref * res.t))
    assert np.allclose(res.x_ref[0, :, 0], exact, atol=1e-8)
    assert np.allclose(res.e, res.x_ref - res.x_hat)
    d = Command.doublet(1.0, 0.5, [[1.0]], t_start=1.0).evaluate([0.9, 1.0, 1.4, 1.5, 1.9, 2.0])
    assert np.array_equal(d[:, 0], [0, 1, 1, -1, -1, 0])
    s = Command.samples([0.0, 1.0], [0.0, 2.0], [[1.0]]).evaluate([-1.0, 0.5, 3.0])
    assert np.array_equal(s[:, 0], [0.0, 1.0, 2.0])


def test_divergence_is_detected_and_truncated():
    res = simulate(_design(), PLANT, t_final=30.0, x0=[10.0, -1.0], gamma_x=0.0,
                   divergence_threshold=100.0)
    assert res.diverged[0]
    t_d = res.diverged_time[0]
    assert 2.0 < t_d < 15.0 and res.diverged_norm[0] > 100.0
    assert np.all(np.isnan(res.x[0, res.t > t_d]))
    assert np.all(np.isfinite(res.x[0, res.t < t_d - res.dt]))
    assert res.growth_rate[0] > 0.2


def test_growth_rate_of_exponential_envelope():
    t = np.linspace(0, 20, 4001)
    v = np.exp(-0.3 * t) * (1.5 + np.cos(7 * t))
    assert growth_rate(t, v) == pytest.approx(-0.3, abs=5e-3)


def test_frozen_gain_loop_at_asymptotic_gain_is_eq18_block():
    des = _design()
    acl = asymptotic_closed_loop(des, PLANT)
    K = -des.K_ad(1.0)          # K_x x̂ = K_ad∞ e with e = -x̂ (Eq. 15), s = 1
    F = frozen_gain_closed_loop(des, PLANT, K)[0]
    assert np.allclose(F, acl.reduced(1.0))


@pytest.mark.parametrize("kw", [
    dict(gamma_x=-1.0),
    dict(gamma_x=[1.0, -1.0]),
    dict(gamma_x=[[1.0, 0.5], [0.0, 1.0]]),                   # not symmetric
    dict(gamma_x=[[1.0, 2.0], [2.0, 1.0]]),                   # indefinite
    dict(gamma_x=np.eye(3)),                                  # wrong shape
    dict(gamma_x=1.0, gamma_y=-1.0),
    dict(gamma_x=1.0, delay=-0.01),
    dict(gamma_x=1.0, nu_x=-0.1),
    dict(gamma_x=1.0, gamma_scale=[1.0, -2.0]),
    dict(gamma_x=1.0, nu_x=[0.1, 0.2], gamma_scale=[1.0, 2.0, 3.0]),
])
def test_bad_input_raises_design_error(kw):
    with pytest.raises(DesignError):
        simulate(_design(), PLANT, t_final=1.0, x0=[1.0, 0.0], **kw)


def test_batch_of_plants_equals_single_runs():
    plants = [perturb(MODEL, delta_B=db) for db in (-0.05, -0.15)]
    kw = dict(t_final=2.0, x0=[10.0, -1.0], gamma_x=1e4, gamma_y=1e4, nu_x=0.5, dt=1e-3)
    both = simulate(_design(), plants, **kw)
    for i, plant in enumerate(plants):
        one = simulate(_design(), plant, **kw)
        assert np.allclose(one.x[0], both.x[i], rtol=1e-12, atol=1e-12)
        assert np.allclose(one.frozen_eigenvalues[0], both.frozen_eigenvalues[i])


def test_fig5_run_matches_an_independent_stiff_ode_solver():
    """Independent check: the Fig. 5 loop (Γ = 1e4, ν = 0.1) written as one ODE (plant, observer,
    K_x, K_y of Eqs. 6-7) and integrated by scipy's LSODA (rtol 1e-10) agrees with the
    splitting integrator at t = 30 s."""
    from scipy.integrate import solve_ivp
    m = LinearModel.from_matrices([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])
    d = design_ocm(m, Q_lqr=np.eye(2), R_lqr=np.eye(1), Q_est=np.eye(2), R_est=np.eye(1),
                   Q_lyap=np.eye(2))
    p = perturb(m, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
    B, C = m.B, m.C
    Mx = np.linalg.inv(d.A_ref).T @ d.P @ B
    nu, gamma = 0.1, 1e4

    def rhs(t, z):
        x, xh, Kx, Ky = z[:2], z[2:4], z[4:6].reshape(1, 2), z[6:7].reshape(1, 1)
        eps = p.C @ x - C @ xh
        u = d.K_lqr @ xh + Kx @ xh + Ky @ eps
        e = -xh                                           # regulator: x_ref = 0
        dKx = (B.T @ (d.P @ e + nu * Mx @ (Kx @ xh)))[:, None] * xh[None, :] * gamma
        dKy = (B.T @ (d.P @ e + nu * Mx @ (Ky @ eps))) * eps * gamma
        return np.concatenate([p.A @ x + p.B @ u, m.A @ xh + B @ u + d.L @ eps,
                               dKx.ravel(), dKy.ravel()])

    z0 = np.zeros(7)
    z0[:2] = [10.0, -1.0]
    ref = solve_ivp(rhs, (0, 30.0), z0, method="LSODA", rtol=1e-10, atol=1e-12).y[:, -1]
    r = simulate(d, p, t_final=30.0, x0=[10.0, -1.0], gamma_x=gamma * np.eye(2),
                 gamma_y=gamma * np.eye(1), nu_x=nu, nu_y=nu, step_safety=0.25)
    np.testing.assert_allclose(r.x[0, -1], ref[:2], rtol=1e-4)
    np.testing.assert_allclose(r.K_x[0, -1].ravel(), ref[4:6], rtol=1e-4)
    np.testing.assert_allclose(r.K_y[0, -1].ravel(), ref[6:7], rtol=1e-4)


@pytest.mark.parametrize("method", ["fixed", "adaptive"])
def test_diverged_member_has_no_samples_after_it_stopped(method):
    """Fig. 5 loop with τ = 20 ms: ν = 0.01 diverges, ν = 0.5 does not.  After the stop every
    per-sample output of the diverged member is NaN — also ``u_applied``, which with a delay
    is read from the input history (once it carried the stale history's growth, 1e61)."""
    r = _fig5(np.array([0.01, 0.5]), t_final=3.0, delay=0.02, divergence_threshold=1e3,
              method=method)
    assert r.diverged.tolist() == [True, False]
    after = r.t > r.diverged_time[0] + 1e-9
    assert after.any()
    for name in ("x", "x_hat", "u", "u_applied", "y", "K_x"):
        a = getattr(r, name)
        assert np.isnan(a[0][after]).all(), name
        assert np.isfinite(a[1]).all(), name


def _growth_rate_reference(t, norm, fraction=0.5, n_windows=200):
    """growth_rate as first written: np.array_split windows and a per-window argmax (the
    vectorised window maxima must pick the same samples)."""
    t, v = np.asarray(t, float), np.asarray(norm, float)
    ok = np.isfinite(v)
    t, v = t[ok], v[ok]
    sel = np.flatnonzero(t >= t[-1] - fraction * (t[-1] - t[0]))
    t, lv = t[sel], np.log(np.maximum(v[sel], 1e-280))
    groups = np.array_split(np.arange(len(t)), min(n_windows, len(t)))
    pick = np.unique(np.concatenate([[0], [g[np.argmax(lv[g])] for g in groups], [len(t) - 1]]))
    hull = []
    for k in pick:
        while len(hull) >= 2 and ((lv[hull[-1]] - lv[hull[-2]]) * (t[k] - t[hull[-2]])
                                  <= (lv[k] - lv[hull[-2]]) * (t[hull[-1]] - t[hull[-2]])):
            hull.pop()
        hull.append(k)
    mid = 0.5 * (t[0] + t[-1])
    for i, j in zip(hull[:-1], hull[1:]):
        if t[j] >= mid:
            return (lv[j] - lv[i]) / (t[j] - t[i])
    return float("nan")


@pytest.mark.parametrize("n, windows", [(10_001, 200), (999, 200), (150, 200), (7, 3),
                                        (2_000, 1)])
def test_growth_rate_window_maxima_unchanged(n, windows):
    """Vectorised window maxima give exactly the rate of the per-window loop, with ties
    (a plateau: the first maximum wins) and non-finite samples."""
    rng = np.random.default_rng(n)
    t = np.linspace(0.0, 10.0, n)
    norm = np.exp(0.3 * t) * (1.5 + np.sin(7 * t)) * rng.uniform(0.5, 1.0, n)
    norm[n // 3: n // 3 + 5] = norm[n // 3]                 # a tie inside a window
    norm[::97] = np.nan
    assert growth_rate(t, norm, n_windows=windows) == _growth_rate_reference(t, norm,
                                                                             n_windows=windows)
